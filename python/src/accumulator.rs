//! `miso._miso.Accumulator`: a [`WelchAccumulator`] fed blocks of rows from Python.

use crate::analysis;
use crate::args::WelchArgs;
use crate::error::{detached, fail, Res};
use miso_pipeline::ChannelKey;
use miso_spectral::{WelchAccumulator, WelchState};
use numpy::{PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyInt};

/// Streaming Welch sums of a fixed number of channels (the Python class `miso.Accumulator`
/// wraps it with names and conveniences).
#[pyclass(module = "miso._miso", name = "Accumulator")]
pub struct Accumulator {
    pub inner: WelchAccumulator,
}

/// A channel as Python names it: an int is a 0-based position, anything else its text.
fn channel_key(key: &Bound<'_, PyAny>) -> PyResult<ChannelKey> {
    if key.is_instance_of::<PyInt>() && !key.is_instance_of::<PyBool>() {
        return Ok(ChannelKey::Position(key.extract()?));
    }
    Ok(ChannelKey::Key(key.str()?.to_string()))
}

/// A copy of `accumulator` that finishes, merges and continues to the same bits.
pub fn duplicate(accumulator: &WelchAccumulator) -> Res<WelchAccumulator> {
    Ok(accumulator.state().into_accumulator()?)
}

/// A block's samples as the accumulator takes them: interleaved rows, or whole columns.
enum Layout<'a> {
    Rows(&'a [f64]),
    Columns(Vec<&'a [f64]>),
}

impl Layout<'_> {
    fn push(&self, accumulator: &mut WelchAccumulator) -> Res<()> {
        match self {
            Layout::Rows(frames) => accumulator.push_interleaved(frames)?,
            Layout::Columns(columns) => accumulator.push_channels(columns)?,
        }
        Ok(())
    }
}

#[pymethods]
impl Accumulator {
    /// An empty accumulator of `channels` channels sampled at `fs` Hz.
    #[new]
    fn new(py: Python<'_>, fs: f64, channels: usize, welch: WelchArgs) -> PyResult<Self> {
        let inner = detached(py, || Ok(welch.plan(fs)?.accumulator(channels)?))?;
        Ok(Accumulator { inner })
    }

    /// Add the next rows: a float64 array of shape `(rows, channels)`, of any layout.
    fn push(&mut self, py: Python<'_>, block: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let [rows, channels] = [block.shape()[0], block.shape()[1]];
        if channels != self.inner.channels() {
            return Err(fail(format!(
                "a block of {channels} columns for an accumulator of {} channels",
                self.inner.channels()
            ))
            .into());
        }
        let copy;
        let layout = match block.as_slice() {
            Ok(frames) if block.is_c_contiguous() => Layout::Rows(frames),
            Ok(data) if rows > 0 => Layout::Columns(data.chunks_exact(rows).collect()),
            Ok(_) => Layout::Rows(&[]),
            Err(_) => {
                copy = block.as_array().as_standard_layout().into_owned();
                Layout::Rows(copy.as_slice().expect("standard layout is contiguous"))
            }
        };
        let inner = &mut self.inner;
        Ok(detached(py, move || layout.push(inner))?)
    }

    /// Add the estimate of another record (left unchanged): the segment-weighted mean.
    fn merge(&mut self, py: Python<'_>, other: PyRef<'_, Accumulator>) -> PyResult<()> {
        let inner = &mut self.inner;
        let theirs = &other.inner;
        Ok(detached(py, move || {
            inner.check_mergeable(theirs)?;
            inner.merge(duplicate(theirs)?)?;
            Ok(())
        })?)
    }

    /// An independent copy.
    fn copy(&self, py: Python<'_>) -> PyResult<Self> {
        let inner = &self.inner;
        Ok(Accumulator {
            inner: detached(py, move || duplicate(inner))?,
        })
    }

    /// The state as `WelchState::to_bytes` writes it (what `spectral accumulate` saves).
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let bytes = py.detach(|| self.inner.state().to_bytes());
        PyBytes::new(py, &bytes)
    }

    /// An accumulator from `WelchState::to_bytes` bytes.
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: &[u8]) -> PyResult<Self> {
        // A state file of `spectral accumulate` (channel names around the Welch state), or the
        // bare Welch state of `to_bytes`.
        let inner = detached(py, || {
            let state = match miso_spectral::state_file::StateFile::is_state_file(data) {
                true => miso_spectral::state_file::StateFile::from_bytes(data)?.state,
                false => WelchState::from_bytes(data)?,
            };
            Ok(state.into_accumulator()?)
        })?;
        Ok(Accumulator { inner })
    }

    /// `(frequencies, G)` of what was pushed so far (the accumulator goes on).
    fn spectral_matrix<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyAny>)> {
        let inner = &self.inner;
        let matrix = detached(py, move || Ok(duplicate(inner)?.finish()?))?;
        analysis::matrix_arrays(py, matrix)
    }

    /// The inputs and the output (channel indices) that `inputs` and `output` name among
    /// the channels `names` (each an int, a 0-based position, or a str, a name or a 1-based
    /// number; `None`: the defaults), by the pipeline's rule, the command line's.
    #[pyo3(signature = (names, inputs=None, output=None, source="<accumulator>"))]
    fn choose(
        &self,
        names: Vec<String>,
        inputs: Option<Vec<Bound<'_, PyAny>>>,
        output: Option<Bound<'_, PyAny>>,
        source: &str,
    ) -> PyResult<(Vec<usize>, usize)> {
        let inputs = inputs
            .map(|keys| keys.iter().map(channel_key).collect::<PyResult<Vec<_>>>())
            .transpose()?;
        let output = output.as_ref().map(channel_key).transpose()?;
        Ok(
            miso_pipeline::coherence_of_channels(
                source,
                &names,
                inputs.as_deref(),
                output.as_ref(),
            )
            .map_err(crate::error::Fail::from)?,
        )
    }

    /// Condition `inputs` and `output` (channel indices) of what was pushed so far; `names`
    /// are the inputs' names for the table.
    #[pyo3(signature = (inputs, output, names, level, source=None))]
    fn analyse<'py>(
        &self,
        py: Python<'py>,
        inputs: Vec<usize>,
        output: usize,
        names: Vec<String>,
        level: f64,
        source: Option<String>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let inner = &self.inner;
        let analysed = detached(py, move || {
            analysis::check_level(level)?;
            let matrix = duplicate(inner)?.finish()?;
            analysis::analyse(matrix, &inputs, output, level, source.as_deref())
        })?;
        analysis::to_dict(py, analysed, &names)
    }

    /// Number of channels.
    #[getter]
    fn channels(&self) -> usize {
        self.inner.channels()
    }

    /// Segments averaged if the estimate finished now: those summed, and the whole segments
    /// still waiting in the stream.
    #[getter]
    fn segments(&self, py: Python<'_>) -> usize {
        py.detach(|| {
            let state = self.inner.state();
            let waiting = self.inner.settings().segments_in(state.pending_samples());
            self.inner.segments() + waiting
        })
    }

    /// Samples per channel received.
    #[getter]
    fn samples(&self) -> usize {
        self.inner.samples()
    }

    /// The Welch settings (fs, nperseg, noverlap, nfft, window, …).
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        analysis::settings_dict(py, self.inner.settings())
    }
}
