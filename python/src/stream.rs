//! Files: streamed into a Welch accumulator by the pipeline `spectral coherence` and
//! `spectral spectra` use (the same column choice, rate rules, checks and messages), or read
//! whole into memory.

use crate::analysis;
use crate::args::{definitions, FileArg, ReadArgs, WelchArgs};
use crate::error::{detached, fail, request_error, Res};
use miso_pipeline::request::{AnalysisRequest, Choice, Estimate};
use miso_records::UniformTime;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

/// What the caller learns of a streamed record besides its sums.
struct Info {
    source: String,
    names: Vec<String>,
    rows: usize,
    warnings: Vec<String>,
    /// The channels left out of the default choice (their length or rate differs).
    left_out: Vec<String>,
}

impl Info {
    fn of(estimate: &Estimate) -> Info {
        Info {
            source: estimate.record.source.to_string(),
            names: estimate.names().iter().map(|n| n.to_string()).collect(),
            rows: estimate.record.rows(),
            warnings: estimate.warnings.clone(),
            left_out: estimate
                .default
                .iter()
                .flat_map(|d| d.left_out.iter().map(|c| c.name.clone()))
                .collect(),
        }
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("source", &self.source)?;
        d.set_item("names", &self.names)?;
        d.set_item("rows", self.rows)?;
        d.set_item("warnings", &self.warnings)?;
        d.set_item("left_out", &self.left_out)?;
        Ok(d)
    }
}

/// The state bytes of a file's estimate with its record closed: the segments still held
/// back summed, the samples short of a segment dropped (no segment spans two files). Much
/// smaller than the open state, and what a merge makes of it anyway. A state file's chosen
/// channels are all of its channels.
fn closed_state(estimate: Estimate) -> Res<Vec<u8>> {
    if estimate
        .channels
        .iter()
        .copied()
        .ne(0..estimate.record.names.len())
    {
        return Err(fail(format!(
            "{}: a state's channels cannot be chosen when it is accumulated: merge whole states",
            estimate.record.source
        )));
    }
    let accumulator = estimate.accumulator;
    let mut closed = accumulator
        .state()
        .plan()?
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

/// The analysis request of a file (a recording or a state of `spectral accumulate`).
pub fn file_request(
    file: FileArg,
    read: &ReadArgs,
    welch: &WelchArgs,
    derive: Vec<String>,
    choice: Choice,
) -> Res<AnalysisRequest> {
    Ok(AnalysisRequest {
        data: file.0,
        open: read.open_options()?,
        derive,
        choice,
        welch: welch.request(read.fs)?,
        names: None,
        rename: Vec::new(),
    })
}

/// `spectral coherence FILE`: open (a recording or a state file), choose the columns, stream
/// inputs then output, with the derived channels `derive` (`(name, expression)` pairs). With `level`,
/// condition at once and return the analysis; without, return the closed state bytes (for
/// merging with other files); `threads` as [`in_pool`]. Returns `(info, analysis or state)`;
/// `info` has the source, the names (inputs then output), the rows, the reader's warnings
/// and the channels left out of the default choice.
#[pyfunction]
#[pyo3(signature = (file, read, welch, inputs=None, output=None, level=None, threads=None, derive=Vec::new()))]
#[allow(clippy::too_many_arguments)]
pub fn stream_coherence<'py>(
    py: Python<'py>,
    file: FileArg,
    read: ReadArgs,
    welch: WelchArgs,
    inputs: Option<Vec<String>>,
    output: Option<String>,
    level: Option<f64>,
    threads: Option<usize>,
    derive: Vec<(String, String)>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyAny>)> {
    enum Outcome {
        Analysed(Box<analysis::Analysed>),
        State(Vec<u8>),
    }
    let (info, outcome) = detached(py, || {
        in_pool(threads, || {
            if let Some(level) = level {
                analysis::check_level(level)?;
            }
            let choice = Choice::Coherence {
                inputs,
                outputs: output.map(|key| vec![key]),
            };
            let request = file_request(file, &read, &welch, definitions(&derive), choice)?;
            let estimate = request.estimate().map_err(request_error)?;
            let info = Info::of(&estimate);
            let outcome = match level {
                Some(level) => Outcome::Analysed(Box::new(analysis::conclude(estimate, level)?)),
                None => Outcome::State(closed_state(estimate)?),
            };
            Ok((info, outcome))
        })
    })?;
    let q = info.names.len() - 1;
    let result = match outcome {
        Outcome::Analysed(analysed) => {
            analysis::to_dict(py, *analysed, &info.names[..q])?.into_any()
        }
        Outcome::State(bytes) => PyBytes::new(py, &bytes).into_any(),
    };
    Ok((info.to_dict(py)?, result))
}

/// `spectral spectra FILE [--columns …]` up to the sums: `(info, closed state bytes)`; `threads`
/// as [`in_pool`], `derive` as [`stream_coherence`].
#[pyfunction]
#[pyo3(signature = (file, read, welch, columns=None, threads=None, derive=Vec::new()))]
pub fn stream_columns<'py>(
    py: Python<'py>,
    file: FileArg,
    read: ReadArgs,
    welch: WelchArgs,
    columns: Option<Vec<String>>,
    threads: Option<usize>,
    derive: Vec<(String, String)>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyBytes>)> {
    let (info, bytes) = detached(py, || {
        in_pool(threads, || {
            let request = file_request(
                file,
                &read,
                &welch,
                definitions(&derive),
                Choice::Spectra { columns },
            )?;
            let estimate = request.estimate().map_err(request_error)?;
            Ok((Info::of(&estimate), closed_state(estimate)?))
        })
    })?;
    Ok((info.to_dict(py)?, PyBytes::new(py, &bytes)))
}

/// A whole file in memory: `{source, format, names, units, columns, time, time_name, fs,
/// warnings}`, `columns` one float64 array per data channel (the time column apart).
#[pyfunction]
pub fn read_file<'py>(
    py: Python<'py>,
    file: FileArg,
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
        let name = file.0.file_name().expect("a file argument names a file");
        let format = options.format_of(name)?;
        let mut record = file
            .0
            .open_file(&options)
            .expect("a file argument is a file")?;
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
            (fs, measured) => Some(miso_pipeline::final_rate(&*record, fs, measured)?),
        };
        let units = if format.is_rig() {
            // The info the reader read at the open: the file is parsed once.
            let info = record.file_info();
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
