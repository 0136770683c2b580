//! Data already in memory: the spectral matrix of an array, and the analysis of channels
//! (DataFrame columns, dict values) with the command line's rules for the sampling rate.

use crate::analysis;
use crate::args::WelchArgs;
use crate::error::{detached, fail, Class, Fail, Res};
use miso_records::{Source, UniformTime};
use miso_spectral::SpectralError;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use std::path::Path;

/// `(frequencies, G)` of the columns of `x`, shape `(samples, channels)`: `G[k, i, j]` is
/// `scipy.signal.csd(x[:, i], x[:, j])[1][k]`.
#[pyfunction]
pub fn spectral_matrix<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    fs: f64,
    welch: WelchArgs,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyAny>)> {
    let [rows, channels] = [x.shape()[0], x.shape()[1]];
    let copy;
    // Column-major data is used in place; anything else is copied into columns.
    let (data, column_major) = match x.as_slice() {
        Ok(data) => (data, x.is_fortran_contiguous()),
        Err(_) => {
            copy = x
                .as_array()
                .reversed_axes()
                .as_standard_layout()
                .into_owned();
            (copy.as_slice().expect("standard layout"), true)
        }
    };
    let matrix = detached(py, move || {
        let plan = welch.plan(fs)?;
        let transposed: Vec<Vec<f64>>;
        let columns: Vec<&[f64]> = if rows == 0 {
            vec![&[]; channels]
        } else if column_major {
            data.chunks_exact(rows).collect()
        } else {
            transposed = deinterleave(data, channels);
            transposed.iter().map(Vec::as_slice).collect()
        };
        Ok(plan.spectral_matrix(&columns)?)
    })?;
    analysis::matrix_arrays(py, matrix)
}

/// The columns of row-major `(rows, channels)` samples, copied in parallel by blocks of rows.
fn deinterleave(data: &[f64], channels: usize) -> Vec<Vec<f64>> {
    const ROWS: usize = 4096;
    let rows = data.len() / channels;
    let mut columns: Vec<Vec<f64>> = (0..channels).map(|_| vec![0.0; rows]).collect();
    // Per block of rows, the part of every column it fills.
    let mut blocks: Vec<Vec<&mut [f64]>> = (0..rows.div_ceil(ROWS)).map(|_| Vec::new()).collect();
    for column in &mut columns {
        for (block, part) in blocks.iter_mut().zip(column.chunks_mut(ROWS)) {
            block.push(part);
        }
    }
    blocks
        .into_par_iter()
        .enumerate()
        .for_each(|(b, mut parts)| {
            let frames = &data[b * ROWS * channels..];
            for (r, frame) in frames
                .chunks_exact(channels)
                .take(parts[0].len())
                .enumerate()
            {
                for (part, &value) in parts.iter_mut().zip(frame) {
                    part[r] = value;
                }
            }
        });
    columns
}

/// The columns of a row-major `(rows, channels)` array, as float64 arrays.
#[pyfunction]
pub fn columns<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
) -> PyResult<Vec<Bound<'py, PyArray1<f64>>>> {
    let channels = x.shape()[1];
    let data = x
        .as_slice()
        .ok()
        .filter(|_| x.is_c_contiguous())
        .ok_or_else(|| fail("columns: the array is not C-contiguous"))?;
    let columns = if channels == 0 {
        Vec::new()
    } else {
        py.detach(|| deinterleave(data, channels))
    };
    Ok(columns
        .into_iter()
        .map(|c| PyArray1::from_vec(py, c))
        .collect())
}

/// The sampling rate of in-memory channels: `fs`, the time column's, or both if they agree
/// to 0.1 % (then `fs`), as the command line decides it for a CSV.
fn rate(
    source: &str,
    fs: Option<f64>,
    time: Option<(&[f64], &str, usize)>,
    rows: usize,
) -> Res<f64> {
    miso_pipeline::check_given_rate(fs)?;
    let Some((times, name, column)) = time else {
        return fs.ok_or_else(|| {
            miso_records::ReadError::file(
                Path::new(source),
                miso_records::ErrorKind::NoRate(
                    "no time column (time_s, time or t) to tell the sampling rate".to_string(),
                ),
            )
            .into()
        });
    };
    if times.len() != rows {
        return Err(fail(format!(
            "{source}: the time column '{name}' has {} rows, the channels {rows}",
            times.len()
        )));
    }
    let mut clock = UniformTime::new(Source::new(Path::new(source)), name.to_string(), column);
    let lines: Vec<u64> = (0..times.len() as u64).collect();
    clock.push_rows(times, &lines)?;
    let measured = (clock.finish()?, format!("the time column '{name}'"));
    let rate = miso_pipeline::agree_rates(source, fs, Some(measured))?;
    Ok(rate.expect("a measured rate"))
}

/// Analyse in-memory channels (inputs in conditioning order, then the output): the
/// command line's `coherence` on a table that is already read. `names` has every channel's
/// name (inputs, then output); `time` is the time column (its name and 0-based index in the
/// table), whose row `r` is reported as line `r`.
#[pyfunction]
#[pyo3(signature = (channels, names, source, fs, welch, level, time=None, time_name=None, time_column=0))]
#[allow(clippy::too_many_arguments)]
pub fn analyse_channels<'py>(
    py: Python<'py>,
    channels: Vec<PyReadonlyArray1<'py, f64>>,
    names: Vec<String>,
    source: String,
    fs: Option<f64>,
    welch: WelchArgs,
    level: f64,
    time: Option<PyReadonlyArray1<'py, f64>>,
    time_name: Option<String>,
    time_column: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let slices: Vec<&[f64]> = channels
        .iter()
        .map(|c| c.as_slice().map_err(|e| fail(e.to_string())))
        .collect::<Res<_>>()?;
    let times = match &time {
        Some(t) => Some(t.as_slice().map_err(|e| fail(e.to_string()))?),
        None => None,
    };
    if names.len() != slices.len() || slices.len() < 2 {
        return Err(fail("names must name every channel, inputs then output").into());
    }
    let q = slices.len() - 1;
    let time_name = time_name.unwrap_or_else(|| "time_s".to_string());
    let analysed = detached(py, || {
        analysis::check_level(level)?;
        let rows = slices[0].len();
        let fs = rate(
            &source,
            fs,
            times.map(|t| (t, time_name.as_str(), time_column)),
            rows,
        )?;
        let plan = welch.plan(fs)?;
        plan.settings()
            .check_length(rows, q)
            .map_err(|err| Fail::from(err).context_of(&source))?;
        let matrix = plan.spectral_matrix(&slices).map_err(|err| match err {
            SpectralError::NonFinite {
                channel,
                sample,
                value,
            } => Fail {
                channel: Some(names[channel].clone()),
                line: Some(sample as u64),
                sample: Some(sample as u64),
                ..Fail::new(
                    Class::Data,
                    format!(
                        "{source}: column '{}', row {sample}: value {value} is not finite (NaN and Inf are not data)",
                        names[channel]
                    ),
                )
                .at(&source)
            },
            other => Fail::from(other).context_of(&source),
        })?;
        let inputs: Vec<usize> = (0..q).collect();
        analysis::analyse(matrix, &inputs, q, level, Some(&source))
    })?;
    analysis::to_dict(py, &analysed, &names[..q])
}
