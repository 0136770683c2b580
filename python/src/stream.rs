//! Files: streamed into a Welch accumulator exactly as `spectral coherence` and `spectral
//! spectra` stream them (the same column choice, rate rules, checks and messages), or read
//! whole into memory.
//!
//! The command line's streaming loop lives in its binary, out of reach of a library; the few
//! lines of it are repeated here over the same `records` and `spectral` calls.

use crate::analysis;
use crate::args::{ReadArgs, WelchArgs};
use crate::error::{detached, fail, Context, Res};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use records::{Piece, RecordInfo, RecordSource, UniformTime};
use spectral::WelchAccumulator;

/// A record streamed through a Welch plan, not yet averaged.
struct Streamed {
    record: RecordInfo,
    accumulator: WelchAccumulator,
    warnings: Vec<String>,
}

/// Refuse a bad `--fs`, and a record with no way to tell its rate, before reading.
fn check_rate(fs: Option<f64>, record: &dyn RecordSource) -> Res<()> {
    if let Some(fs) = fs {
        if !(fs.is_finite() && fs > 0.0) {
            return Err(fail(format!(
                "--fs must be a positive number of Hz, got {fs}"
            )));
        }
    } else if record.time_column().is_none() && record.stated_rate().is_none() {
        return Err(record.missing_rate().into());
    }
    Ok(())
}

/// The sampling rate once the record is read: `--fs`, the time column's or the stated one,
/// two of them agreeing to 0.1 %.
fn final_rate(
    source: &str,
    fs: Option<f64>,
    measured: Option<(f64, String)>,
    record: &dyn RecordSource,
) -> Res<f64> {
    match (fs, measured) {
        (Some(fs), Some((measured, what))) => {
            if (fs - measured).abs() > 1e-3 * measured {
                return Err(fail(format!(
                    "{source}: --fs {fs} Hz disagrees with {what} ({measured} Hz)"
                )));
            }
            Ok(fs)
        }
        (None, Some((measured, _))) => Ok(measured),
        (Some(fs), None) => Ok(fs),
        (None, None) => Err(record.missing_rate().into()),
    }
}

/// Stream channels `order` of `record` through the plan, as `WelchOptions::stream` of the
/// command line does: batches read on their own thread, a time column checked row by row
/// and its rate applied at the end, refusing a record shorter than a segment.
fn stream(
    record: &mut dyn RecordSource,
    order: &[usize],
    fs: Option<f64>,
    welch: &WelchArgs,
) -> Res<Streamed> {
    record.select(order)?;
    check_rate(fs, record)?;
    let header = record.info();
    let source = header.source.to_string();
    let time = record.time_column();
    let stated = record.stated_rate();
    if let (Some(fs), Some((stated, what))) = (fs, &stated) {
        if (fs - stated).abs() > 1e-3 * stated {
            return Err(fail(format!(
                "{source}: --fs {fs} Hz disagrees with {what} ({stated} Hz)"
            )));
        }
    }
    let plan = welch.plan(fs.or(stated.as_ref().map(|s| s.0)).unwrap_or(1.0))?;
    let mut accumulator = plan.accumulator(order.len()).context(&source)?;
    let mut clock =
        time.map(|c| UniformTime::new(header.source.clone(), header.names[c].clone(), c));
    std::thread::scope(|scope| -> Res<()> {
        let (sender, batches) = std::sync::mpsc::sync_channel::<records::Result<Vec<Piece>>>(1);
        let (recycle, returned) = std::sync::mpsc::channel::<Vec<Piece>>();
        let reader = &mut *record;
        scope.spawn(move || loop {
            let spare = returned.try_recv().unwrap_or_default();
            let batch = match reader.next_owned_batch(spare) {
                Ok(Some(batch)) => Ok(batch),
                Ok(None) => break,
                Err(error) => Err(error),
            };
            let failed = batch.is_err();
            if sender.send(batch).is_err() || failed {
                break;
            }
        });
        for batch in batches {
            let batch = batch?;
            for piece in &batch {
                if let (Some(clock), Some(c)) = (clock.as_mut(), time) {
                    clock.push_rows(&piece.columns[c], &piece.lines)?;
                }
                let channels: Vec<&[f64]> =
                    order.iter().map(|&c| piece.columns[c].as_slice()).collect();
                accumulator.push_channels(&channels).context(&source)?;
            }
            let _ = recycle.send(batch);
        }
        Ok(())
    })?;
    let warnings = record.warnings();
    let info = record.info();
    let measured = match (&clock, stated) {
        (Some(clock), _) => Some((
            clock.finish()?,
            format!(
                "the time column '{}'",
                header.names[time.expect("a clock has a time column")]
            ),
        )),
        (None, stated) => stated,
    };
    let fs = final_rate(&source, fs, measured, record)?;
    accumulator.set_sample_rate(fs).context(&source)?;
    let rows = info.rows();
    if rows < welch.nperseg {
        return Err(fail(format!(
            "{source}: {rows} samples, fewer than one segment of --nperseg {}",
            welch.nperseg
        )));
    }
    Ok(Streamed {
        record: info,
        accumulator,
        warnings,
    })
}

/// The inputs and output of `spectral coherence FILE [--inputs …] [--output …]`: by default
/// the last data column is the output and the others, in file order, the inputs.
fn coherence_columns(
    record: &dyn RecordSource,
    inputs: Option<&[String]>,
    output: Option<&str>,
) -> Res<(Vec<usize>, usize)> {
    let header = record.info();
    let source = &header.source;
    let time = record.time_column();
    let data_columns: Vec<usize> = (0..header.names.len())
        .filter(|&c| Some(c) != time)
        .collect();
    let output_column = match output {
        Some(key) => record.column(key)?,
        None => *data_columns
            .last()
            .ok_or_else(|| fail(format!("{source}: no data column besides the time column")))?,
    };
    let input_columns: Vec<usize> = match inputs {
        Some(keys) => keys
            .iter()
            .map(|key| record.column(key.trim()))
            .collect::<records::Result<_>>()?,
        None => data_columns
            .iter()
            .copied()
            .filter(|&c| c != output_column)
            .collect(),
    };
    if input_columns.is_empty() {
        return Err(fail(format!(
            "{source}: no input columns: the file needs at least one column besides the output"
        )));
    }
    for &column in input_columns.iter().chain([&output_column]) {
        if Some(column) == time && (inputs.is_some() || output.is_some()) {
            return Err(fail(format!(
                "{source}: column '{}' is the time column and cannot be analysed",
                header.names[column]
            )));
        }
    }
    for (position, &column) in input_columns.iter().enumerate() {
        if column == output_column || input_columns[..position].contains(&column) {
            return Err(fail(format!(
                "{source}: column '{}' is used twice among the inputs and the output",
                header.names[column]
            )));
        }
    }
    Ok((input_columns, output_column))
}

/// The columns of `spectral spectra FILE [--columns …]`: by default all but the time column.
fn spectra_columns(record: &dyn RecordSource, keys: Option<&[String]>) -> Res<Vec<usize>> {
    let header = record.info();
    let source = &header.source;
    let time = record.time_column();
    let columns: Vec<usize> = match keys {
        Some(keys) => {
            let mut columns = Vec::with_capacity(keys.len());
            for key in keys {
                let column = record.column(key.trim())?;
                if Some(column) == time {
                    return Err(fail(format!(
                        "{source}: column '{}' is the time column and cannot be analysed",
                        header.names[column]
                    )));
                }
                if columns.contains(&column) {
                    return Err(fail(format!(
                        "{source}: column '{}' is listed twice in --columns",
                        header.names[column]
                    )));
                }
                columns.push(column);
            }
            columns
        }
        None => (0..header.names.len())
            .filter(|&c| Some(c) != time)
            .collect(),
    };
    if columns.is_empty() {
        return Err(fail(format!(
            "{source}: no column to analyse besides the time column"
        )));
    }
    Ok(columns)
}

/// What the caller learns of a streamed record besides its sums.
struct Info {
    source: String,
    rows: usize,
    warnings: Vec<String>,
}

impl Info {
    fn of(streamed: &Streamed) -> Info {
        Info {
            source: streamed.record.source.to_string(),
            rows: streamed.record.rows(),
            warnings: streamed.warnings.clone(),
        }
    }

    fn to_dict<'py>(&self, py: Python<'py>, names: Vec<String>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("source", &self.source)?;
        d.set_item("names", names)?;
        d.set_item("rows", self.rows)?;
        d.set_item("warnings", &self.warnings)?;
        Ok(d)
    }
}

/// The state bytes of a file's estimate with its record closed: the segments still held
/// back summed, the samples short of a segment dropped (no segment spans two files). Much
/// smaller than the open state, and what a merge makes of it anyway.
fn closed_state(accumulator: WelchAccumulator, welch: &WelchArgs) -> Res<Vec<u8>> {
    let mut closed = welch
        .plan(accumulator.settings().fs)?
        .accumulator(accumulator.channels())?;
    closed.merge(accumulator)?;
    Ok(closed.state().to_bytes())
}

/// Run `work` on a pool of its own of `threads` threads (`None`: the global pool). The
/// results do not depend on the thread count; a worker of a cluster that runs one file per
/// thread uses one, so that its processes do not compete for the cores.
fn in_pool<T: Send>(threads: Option<usize>, work: impl FnOnce() -> Res<T> + Send) -> Res<T> {
    match threads {
        None => work(),
        Some(threads) => rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .build()
            .map_err(|err| fail(format!("cannot start {threads} threads: {err}")))?
            .install(work),
    }
}

/// `spectral coherence FILE`: open, choose the columns, stream inputs then output. With
/// `level`, condition at once and return the analysis; without, return the closed state bytes
/// (for merging with other files); `threads` as [`in_pool`]. Returns `(info, analysis or state)`; `info` has the
/// source, the names (inputs then output), the rows and the reader's warnings.
#[pyfunction]
#[pyo3(signature = (path, read, welch, inputs=None, output=None, level=None, threads=None))]
#[allow(clippy::too_many_arguments)]
pub fn stream_coherence<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    read: ReadArgs,
    welch: WelchArgs,
    inputs: Option<Vec<String>>,
    output: Option<String>,
    level: Option<f64>,
    threads: Option<usize>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyAny>)> {
    enum Outcome {
        Analysed(Box<analysis::Analysed>),
        State(Vec<u8>),
    }
    let (info, names, outcome) = detached(py, || {
        in_pool(threads, || {
            let mut record = records::open(&path, &read.open_options()?)?;
            check_rate(read.fs, &*record)?;
            let (input_columns, output_column) =
                coherence_columns(&*record, inputs.as_deref(), output.as_deref())?;
            if let Some(level) = level {
                analysis::check_level(level)?;
            }
            let header = record.info();
            let source = header.source.to_string();
            let q = input_columns.len();
            let order: Vec<usize> = input_columns
                .iter()
                .copied()
                .chain([output_column])
                .collect();
            let streamed = stream(&mut *record, &order, read.fs, &welch)?;
            let rows = streamed.record.rows();
            let settings = streamed.accumulator.settings();
            let segments = settings.segments_in(rows);
            if segments < q + 1 {
                return Err(fail(format!(
                "{source}: {rows} samples give {segments} segments of {} (overlap {}); {q} inputs need at least {} averages: use a smaller --nperseg or a longer record",
                welch.nperseg,
                settings.noverlap,
                q + 1
            )));
            }
            let names: Vec<String> = order.iter().map(|&c| header.names[c].clone()).collect();
            let info = Info::of(&streamed);
            let outcome = match level {
                Some(level) => {
                    let matrix = streamed.accumulator.finish().context(&source)?;
                    let inputs: Vec<usize> = (0..q).collect();
                    let analysed = analysis::analyse(matrix, &inputs, q, level, Some(&source))?;
                    Outcome::Analysed(Box::new(analysed))
                }
                None => Outcome::State(closed_state(streamed.accumulator, &welch)?),
            };
            Ok((info, names, outcome))
        })
    })?;
    let q = names.len() - 1;
    let result = match &outcome {
        Outcome::Analysed(analysed) => analysis::to_dict(py, analysed, &names[..q])?.into_any(),
        Outcome::State(bytes) => PyBytes::new(py, bytes).into_any(),
    };
    Ok((info.to_dict(py, names)?, result))
}

/// `spectral spectra FILE [--columns …]` up to the sums: `(info, closed state bytes)`; `threads`
/// as [`in_pool`].
#[pyfunction]
#[pyo3(signature = (path, read, welch, columns=None, threads=None))]
pub fn stream_columns<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    read: ReadArgs,
    welch: WelchArgs,
    columns: Option<Vec<String>>,
    threads: Option<usize>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyBytes>)> {
    let (info, names, bytes) = detached(py, || {
        in_pool(threads, || {
            let mut record = records::open(&path, &read.open_options()?)?;
            check_rate(read.fs, &*record)?;
            let order = spectra_columns(&*record, columns.as_deref())?;
            let header = record.info();
            let streamed = stream(&mut *record, &order, read.fs, &welch)?;
            let names: Vec<String> = order.iter().map(|&c| header.names[c].clone()).collect();
            Ok((
                Info::of(&streamed),
                names,
                closed_state(streamed.accumulator, &welch)?,
            ))
        })
    })?;
    Ok((info.to_dict(py, names)?, PyBytes::new(py, &bytes)))
}

/// A whole file in memory: `{source, format, names, units, columns, time, time_name, fs,
/// warnings}`, `columns` one float64 array per data channel (the time column apart).
#[pyfunction]
pub fn read_file<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    read: ReadArgs,
) -> PyResult<Bound<'py, PyDict>> {
    struct Read {
        source: String,
        format: &'static str,
        names: Vec<String>,
        units: Vec<String>,
        columns: Vec<Vec<f64>>,
        time: Option<(String, Vec<f64>)>,
        fs: Option<f64>,
        warnings: Vec<String>,
    }
    let read = detached(py, || {
        let options = read.open_options()?;
        let format = options.format_of(&path)?;
        let mut record = records::open(&path, &options)?;
        let fs = read.checked_fs()?;
        let header = record.info();
        let source = header.source.to_string();
        let time = record.time_column();
        let data: Vec<usize> = (0..header.names.len())
            .filter(|&c| Some(c) != time)
            .collect();
        let all: Vec<usize> = (0..header.names.len()).collect();
        record.select(&all)?;
        let stated = record.stated_rate();
        let mut clock =
            time.map(|c| UniformTime::new(header.source.clone(), header.names[c].clone(), c));
        let mut columns: Vec<Vec<f64>> = vec![Vec::new(); header.names.len()];
        while let Some(pieces) = record.next_batch()? {
            for piece in pieces {
                if let (Some(clock), Some(c)) = (clock.as_mut(), time) {
                    clock.push_rows(&piece.columns[c], &piece.lines)?;
                }
                for (column, values) in columns.iter_mut().zip(&piece.columns) {
                    column.extend_from_slice(values);
                }
            }
        }
        let measured = match (&clock, stated) {
            (Some(clock), _) => Some((
                clock.finish()?,
                format!(
                    "the time column '{}'",
                    header.names[time.expect("a clock has a time column")]
                ),
            )),
            (None, stated) => stated,
        };
        let fs = match (fs, measured) {
            (None, None) => None,
            (fs, measured) => Some(final_rate(&source, fs, measured, &*record)?),
        };
        let units = if format.is_rig() {
            let info = records::describe(&path, &options)?;
            data.iter()
                .map(|&c| {
                    info.channels
                        .get(c)
                        .map(|ch| ch.unit.clone())
                        .unwrap_or_default()
                })
                .collect()
        } else {
            vec![String::new(); data.len()]
        };
        let time = time.map(|c| (header.names[c].clone(), std::mem::take(&mut columns[c])));
        let warnings = record.warnings();
        let names = data.iter().map(|&c| header.names[c].clone()).collect();
        let columns = data
            .iter()
            .map(|&c| std::mem::take(&mut columns[c]))
            .collect();
        Ok(Read {
            source,
            format: format.name(),
            names,
            units,
            columns,
            time,
            fs,
            warnings,
        })
    })?;
    let d = PyDict::new(py);
    d.set_item("source", read.source)?;
    d.set_item("format", read.format)?;
    d.set_item("names", read.names)?;
    d.set_item("units", read.units)?;
    d.set_item(
        "columns",
        PyList::new(
            py,
            read.columns.into_iter().map(|c| PyArray1::from_vec(py, c)),
        )?,
    )?;
    match read.time {
        Some((name, values)) => {
            d.set_item("time_name", name)?;
            d.set_item("time", PyArray1::from_vec(py, values))?;
        }
        None => {
            d.set_item("time_name", py.None())?;
            d.set_item("time", py.None())?;
        }
    }
    d.set_item("fs", read.fs)?;
    d.set_item("warnings", read.warnings)?;
    Ok(d)
}
