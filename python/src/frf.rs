//! System frequency responses (`spectral frf`): an [`FrfRecord`] of a file or of in-memory
//! columns, handed to Python as a class whose table and UFF datasets the pipeline library
//! writes.

use crate::args::{definitions, FileArg, ReadArgs, WelchArgs};
use crate::error::{detached, fail, request_error, Res};
use crate::memory::{column_slices, table_data, ColumnsArg};
use crate::stream::file_request;
use miso_pipeline::frf::{columns, write_uff, UffOptions, PARTS};
use miso_pipeline::request::{AnalysisRequest, Choice};
use miso_pipeline::FrfRecord;
use miso_records::uff::Dof;
use miso_spectral::Estimator;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

/// The FRFs of one pass (with the units the recording states, for the UFF).
#[pyclass(module = "miso._miso", frozen)]
pub struct FrfEstimate {
    estimate: FrfRecord,
}

fn estimator(name: &str) -> Res<Estimator> {
    match name.to_ascii_lowercase().as_str() {
        "h1" => Ok(Estimator::H1),
        "h2" => Ok(Estimator::H2),
        "hv" => Ok(Estimator::Hv),
        _ => Err(fail(format!(
            "estimator must be 'h1', 'h2' or 'hv', got {name:?}"
        ))),
    }
}

/// Stream `request`'s record through the FRF estimate.
fn estimate(
    request: &AnalysisRequest,
    inputs: &[String],
    outputs: &[String],
    estimator: Estimator,
    level: f64,
) -> Res<FrfRecord> {
    let mut record = request.open_record(None).map_err(request_error)?;
    let config = request.welch.config();
    Ok(miso_pipeline::stream_frf(
        &mut *record,
        inputs,
        outputs,
        &config,
        request.welch.fs,
        estimator,
        level,
    )?)
}

/// `spectral frf FILE --inputs … --outputs …`.
#[pyfunction]
#[pyo3(signature = (file, read, welch, inputs, outputs, estimator_name, level, derive=Vec::new()))]
#[allow(clippy::too_many_arguments)]
pub fn frf_file(
    py: Python<'_>,
    file: FileArg,
    read: ReadArgs,
    welch: WelchArgs,
    inputs: Vec<String>,
    outputs: Vec<String>,
    estimator_name: String,
    level: f64,
    derive: Vec<(String, String)>,
) -> PyResult<FrfEstimate> {
    let estimator = estimator(&estimator_name)?;
    let result = detached(py, || {
        let choice = Choice::Spectra { columns: None };
        let request = file_request(file, &read, &welch, definitions(&derive), choice)?;
        let estimate = estimate(&request, &inputs, &outputs, estimator, level)?;
        Ok(FrfEstimate { estimate })
    })?;
    Ok(result)
}

/// The FRFs of in-memory columns named `names` (a column named `time_s`, `time` or `t` is
/// the time column), as [`frf_file`].
#[pyfunction]
#[pyo3(signature = (columns, names, source, fs, welch, inputs, outputs, estimator_name, level, derive=Vec::new(), stated_fs=None))]
#[allow(clippy::too_many_arguments)]
pub fn frf_table<'py>(
    py: Python<'py>,
    columns: ColumnsArg<'py>,
    names: Vec<String>,
    source: String,
    fs: Option<f64>,
    welch: WelchArgs,
    inputs: Vec<String>,
    outputs: Vec<String>,
    estimator_name: String,
    level: f64,
    derive: Vec<(String, String)>,
    stated_fs: Option<f64>,
) -> PyResult<FrfEstimate> {
    let estimator = estimator(&estimator_name)?;
    let slices = column_slices(&columns, &names)?;
    let result = detached(py, || {
        let request = AnalysisRequest {
            derive: definitions(&derive),
            welch: welch.request(fs)?,
            ..AnalysisRequest::new(table_data(slices, names, source, stated_fs))
        };
        let estimate = estimate(&request, &inputs, &outputs, estimator, level)?;
        Ok(FrfEstimate { estimate })
    })?;
    Ok(result)
}

#[pymethods]
impl FrfEstimate {
    /// The input names, in the order given.
    #[getter]
    fn inputs(&self) -> Vec<String> {
        self.estimate.input_names.clone()
    }

    /// The output names, in the order given.
    #[getter]
    fn outputs(&self) -> Vec<String> {
        self.estimate.output_names.clone()
    }

    /// `{source, estimator, segments, averages, level, warnings, singular_input_bins,
    /// singular_estimator_bins, zero_output_bins}`.
    fn info(&self, py: Python<'_>) -> PyResult<Py<pyo3::types::PyDict>> {
        let frf = &self.estimate.frf;
        let d = pyo3::types::PyDict::new(py);
        d.set_item("source", self.estimate.record.source.to_string())?;
        d.set_item("estimator", frf.estimator.name())?;
        d.set_item("segments", frf.segments)?;
        d.set_item("averages", frf.equivalent_averages)?;
        d.set_item("level", frf.level)?;
        d.set_item("warnings", &self.estimate.warnings)?;
        d.set_item("singular_input_bins", frf.warnings.singular_input_bins)?;
        d.set_item(
            "singular_estimator_bins",
            frf.warnings.singular_estimator_bins,
        )?;
        d.set_item("zero_output_bins", frf.warnings.zero_output_bins)?;
        Ok(d.unbind())
    }

    /// `[(name, array)]`: `frequency_hz`, then the CSV's columns in its order.
    fn columns<'py>(&self, py: Python<'py>) -> Vec<(String, Bound<'py, PyArray1<f64>>)> {
        columns(&self.estimate)
            .into_iter()
            .map(|(name, values)| (name, PyArray1::from_vec(py, values.into_owned())))
            .collect()
    }

    /// The parts of each FRF's columns, in order.
    #[staticmethod]
    fn parts() -> Vec<&'static str> {
        PARTS.to_vec()
    }

    /// The Universal File: one dataset 58 (58b with `binary`) per (output, input), function
    /// type 4, then with `with_coherence` one of type 6 per output; `nodes` gives
    /// `(name, node, direction)` (by default a channel is node `position + 1`, direction 0).
    #[pyo3(signature = (binary=false, with_coherence=false, nodes=Vec::new()))]
    fn uff_bytes<'py>(
        &self,
        py: Python<'py>,
        binary: bool,
        with_coherence: bool,
        nodes: Vec<(String, i64, i32)>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let known = |name: &String| {
            self.estimate.input_names.contains(name) || self.estimate.output_names.contains(name)
        };
        if let Some((name, _, _)) = nodes.iter().find(|(name, _, _)| !known(name)) {
            return Err(fail(format!(
                "nodes: '{name}' is not among the inputs and outputs"
            ))
            .into());
        }
        if let Some((_, _, direction)) = nodes.iter().find(|(_, _, d)| !(-6..=6).contains(d)) {
            return Err(fail(format!("nodes: direction {direction} is not in -6..=6")).into());
        }
        let options = UffOptions {
            binary,
            with_coherence,
            nodes: nodes
                .into_iter()
                .map(|(name, node, direction)| (name, Dof { node, direction }))
                .collect(),
            units: self.estimate.units.clone(),
        };
        let mut bytes = Vec::new();
        write_uff(&self.estimate, &options, &mut bytes)
            .map_err(|err| fail(format!("cannot write the UFF: {err}")))?;
        Ok(PyBytes::new(py, &bytes))
    }
}
