//! Data already in memory: the spectral matrix of an array, and the analysis of channels
//! (DataFrame columns, dict values) as the pipeline's analysis request of a table.

use crate::analysis;
use crate::args::{definitions, WelchArgs};
use crate::error::{detached, fail, request_error, Res};
use miso_pipeline::request::{AnalysisRequest, Choice, Data, SharedFrames, Table};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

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
    // Column-major and row-major data are used in place; anything else is copied into
    // columns.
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
        if rows > 0 && channels > 0 && !column_major {
            // Row-major frames, read in place.
            let mut accumulator = plan.accumulator(channels)?;
            let all: Vec<usize> = (0..channels).collect();
            accumulator.push_frames(data, channels, &all)?;
            return Ok(accumulator.finish()?);
        }
        let columns: Vec<&[f64]> = if rows == 0 {
            vec![&[]; channels]
        } else {
            data.chunks_exact(rows).collect()
        };
        Ok(plan.spectral_matrix(&columns)?)
    })?;
    analysis::matrix_arrays(py, matrix)
}

/// In-memory samples as Python hands them over: one 1-D float64 array per column (a
/// DataFrame's or a dict's columns, the column views of a column-major array), or a
/// row-major 2-D array of shape `(rows, channels)`, which the analysis reads in place.
#[derive(FromPyObject)]
pub enum ColumnsArg<'py> {
    /// A C-contiguous `(rows, channels)` array.
    Frames(PyReadonlyArray2<'py, f64>),
    /// One array per column.
    Columns(Vec<PyReadonlyArray1<'py, f64>>),
}

/// The samples of a [`ColumnsArg`], borrowed (to be read with the interpreter released).
pub enum Samples<'a> {
    /// One slice per column.
    Columns(Vec<&'a [f64]>),
    /// Row-major frames of `channels` samples, and the array that holds them.
    Frames {
        data: &'a [f64],
        channels: usize,
        array: Py<PyArray2<f64>>,
    },
}

/// The samples of a C-contiguous float64 array, shared with a table that reads them in
/// place: the array is kept alive as long as they are.
struct ArrayFrames {
    _array: Py<PyArray2<f64>>,
    data: *const f64,
    len: usize,
}

// SAFETY: `data` points into the buffer of the array `_array` keeps alive; the table only
// reads it, as the slices of the arrays borrowed read-only for the call are read by the
// analysis with the interpreter released.
unsafe impl Send for ArrayFrames {}
// SAFETY: as for `Send`: shared references only read the buffer.
unsafe impl Sync for ArrayFrames {}

impl AsRef<[f64]> for ArrayFrames {
    fn as_ref(&self) -> &[f64] {
        // SAFETY: `data` and `len` are the pointer and length of the C-contiguous slice of
        // the array `_array` holds (taken by `column_slices` from its read-only borrow), and
        // the reference keeps the array, and so its buffer, alive and unresized (numpy
        // refuses to resize an array that is referenced).
        unsafe { std::slice::from_raw_parts(self.data, self.len) }
    }
}

/// The samples of `columns`, checked against `names` (one name per column).
pub fn column_slices<'a>(columns: &'a ColumnsArg<'_>, names: &[String]) -> Res<Samples<'a>> {
    let (samples, count) = match columns {
        ColumnsArg::Frames(x) => {
            let channels = x.shape()[1];
            let data = x
                .as_slice()
                .ok()
                .filter(|_| x.is_c_contiguous())
                .ok_or_else(|| fail("the array of samples is not C-contiguous"))?;
            let array = x.as_unbound().clone_ref(x.py());
            let frames = Samples::Frames {
                data,
                channels,
                array,
            };
            (frames, channels)
        }
        ColumnsArg::Columns(columns) => {
            let slices: Vec<&[f64]> = columns
                .iter()
                .map(|c| c.as_slice().map_err(|e| fail(e.to_string())))
                .collect::<Res<_>>()?;
            let count = slices.len();
            (Samples::Columns(slices), count)
        }
    };
    if names.len() != count {
        return Err(fail("names must name every column"));
    }
    Ok(samples)
}

/// In-memory samples as a request's data: `stated_fs` is the rate of a recording read
/// earlier, used where the columns have no time column.
pub fn table_data(
    samples: Samples<'_>,
    names: Vec<String>,
    source: String,
    stated_fs: Option<f64>,
) -> Data {
    let mut table = match samples {
        Samples::Columns(slices) => {
            Table::new(source, names, slices.iter().map(|c| c.to_vec()).collect())
        }
        Samples::Frames { channels: 0, .. } => Table::new(source, names, Vec::new()),
        Samples::Frames {
            data,
            channels,
            array,
        } => {
            let frames = ArrayFrames {
                _array: array,
                data: data.as_ptr(),
                len: data.len(),
            };
            Table::of_frames(source, names, SharedFrames(Arc::new(frames)), channels)
        }
    };
    if table.time.is_none() {
        table.stated_rate = stated_fs;
    }
    Data::Columns(Arc::new(table))
}

/// Analyse in-memory columns as the command line's `coherence` analyses a file: the table
/// `columns` named `names` (a column named `time_s`, `time` or `t` is the time column, whose
/// row `r` is reported as line `r`), the inputs and output chosen by `inputs` and `output`
/// (names or 1-based numbers; by default the last data column and all the others), with the
/// derived channels `derive` (`(name, expression)` pairs). `stated_fs` is the rate of a recording read
/// earlier, used where neither `fs` nor a time column tells one.
#[pyfunction]
#[pyo3(signature = (columns, names, source, fs, welch, level, inputs=None, output=None, derive=Vec::new(), stated_fs=None))]
#[allow(clippy::too_many_arguments)]
pub fn analyse_table<'py>(
    py: Python<'py>,
    columns: ColumnsArg<'py>,
    names: Vec<String>,
    source: String,
    fs: Option<f64>,
    welch: WelchArgs,
    level: f64,
    inputs: Option<Vec<String>>,
    output: Option<String>,
    derive: Vec<(String, String)>,
    stated_fs: Option<f64>,
) -> PyResult<(Vec<String>, Bound<'py, PyDict>, Vec<String>)> {
    let slices = column_slices(&columns, &names)?;
    let (chosen, analysed) = detached(py, || {
        analysis::check_level(level)?;
        let request = AnalysisRequest {
            data: table_data(slices, names, source, stated_fs),
            open: Default::default(),
            derive: definitions(&derive),
            choice: Choice::Coherence {
                inputs,
                outputs: output.map(|key| vec![key]),
            },
            welch: welch.request(fs)?,
            names: None,
            rename: Vec::new(),
        };
        let estimate = request.estimate().map_err(request_error)?;
        let chosen: Vec<String> = estimate.names().iter().map(|n| n.to_string()).collect();
        let warnings = estimate.warnings.clone();
        Ok((chosen, (analysis::conclude(estimate, level)?, warnings)))
    })?;
    let (analysed, warnings) = analysed;
    let q = chosen.len() - 1;
    let dict = analysis::to_dict(py, analysed, &chosen[..q])?;
    Ok((chosen, dict, warnings))
}
