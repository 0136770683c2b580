//! Conditioning and statistics of a finished estimate, handed to Python as a dict of arrays.

use crate::error::{request_error, Context, Res};
use miso_pipeline::request::Estimate;
use miso_spectral::stats::Reliability;
use miso_spectral::{Complex64, Miso, SpectralError, SpectralMatrix};
use numpy::{PyArray1, PyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::sync::Arc;

/// Everything computed for one analysis.
pub struct Analysed {
    pub matrix: Arc<SpectralMatrix>,
    pub miso: Miso,
    pub reliability: Reliability,
}

/// Refuse a confidence level outside (0, 1) before any work, with the message
/// [`Reliability::compute`] would give.
pub fn check_level(level: f64) -> Res<()> {
    if level > 0.0 && level < 1.0 {
        Ok(())
    } else {
        Err(SpectralError::Probability {
            what: "confidence level",
            value: level,
        })
        .context("--level")
    }
}

/// Condition `inputs` and `output` (channels of `matrix`) and compute the reliability at
/// `level`; `source` (if any) prefixes the conditioning's errors, as on the command line.
pub fn analyse(
    matrix: SpectralMatrix,
    inputs: &[usize],
    output: usize,
    level: f64,
    source: Option<&str>,
) -> Res<Analysed> {
    let miso = match source {
        Some(source) => Miso::analyse(&matrix, inputs, output).context(source)?,
        None => Miso::analyse(&matrix, inputs, output)?,
    };
    let reliability = Reliability::compute(&miso, matrix.settings(), level).context("--level")?;
    Ok(Analysed {
        matrix: Arc::new(matrix),
        miso,
        reliability,
    })
}

/// An analysis request's estimate averaged, and its one output conditioned on its inputs in
/// the order given, at `level`.
pub fn conclude(estimate: Estimate, level: f64) -> Res<Analysed> {
    let finished = estimate.finish().map_err(request_error)?;
    let output = finished
        .coherence(level)
        .map_err(request_error)?
        .swap_remove(0);
    Ok(Analysed {
        matrix: Arc::clone(&finished.matrix),
        miso: output.miso,
        reliability: output.reliability,
    })
}

fn array<'py>(py: Python<'py>, values: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, values)
}

fn arrays<'py>(py: Python<'py>, values: &[Vec<f64>]) -> PyResult<Bound<'py, PyList>> {
    PyList::new(py, values.iter().map(|v| array(py, v)))
}

fn complex_arrays<'py>(py: Python<'py>, values: &[Vec<Complex64>]) -> PyResult<Bound<'py, PyList>> {
    PyList::new(py, values.iter().map(|v| PyArray1::from_slice(py, v)))
}

/// Welch settings of an estimate, as a dict.
pub fn settings_dict<'py>(
    py: Python<'py>,
    settings: &miso_spectral::WelchSettings,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("fs", settings.fs)?;
    d.set_item("nperseg", settings.nperseg)?;
    d.set_item("noverlap", settings.noverlap)?;
    d.set_item("nfft", settings.nfft)?;
    d.set_item("window", settings.window_kind.to_string())?;
    d.set_item(
        "symmetric_window",
        settings.symmetry == miso_spectral::Symmetry::Symmetric,
    )?;
    d.set_item("detrend", format!("{:?}", settings.detrend).to_lowercase())?;
    d.set_item("scaling", format!("{:?}", settings.scaling).to_lowercase())?;
    Ok(d)
}

/// The frequencies and the `(bins, p, p)` matrix, whose storage numpy takes over (no copy).
pub fn matrix_arrays<'py>(
    py: Python<'py>,
    matrix: SpectralMatrix,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyAny>)> {
    let frequencies = array(py, matrix.frequencies());
    let g = PyArray3::from_owned_array(py, matrix.into_array());
    Ok((frequencies, g.into_any()))
}

/// The analysis as a dict: the per-bin table's columns (`miso_spectral::table::columns`, in
/// order), the conditioned quantities and the reliability, per input in conditioning order.
pub fn to_dict<'py>(
    py: Python<'py>,
    analysed: Analysed,
    names: &[String],
) -> PyResult<Bound<'py, PyDict>> {
    let d = dict_of(py, &analysed, names)?;
    let Analysed {
        miso, reliability, ..
    } = analysed;
    let summary = Summary {
        miso,
        reliability,
        names: names.to_vec(),
    };
    d.set_item("summary", Bound::new(py, summary)?)?;
    Ok(d)
}

/// The analysis's per-input summary over a band, computed by the pipeline library from the
/// conditioning it holds (what `spectral coherence` prints).
#[pyclass(module = "miso._miso", frozen)]
pub struct Summary {
    miso: Miso,
    reliability: Reliability,
    names: Vec<String>,
}

/// One summary row: `(input, ordinary min, mean, max, partial min, mean, max,
/// significance level, significant bins, bins)`.
type SummaryRow = (String, f64, f64, f64, f64, f64, f64, f64, usize, usize);

#[pymethods]
impl Summary {
    /// The rows over the band `lo ≤ f ≤ hi` Hz: one per input in conditioning order, then
    /// `multiple` (its partial columns NaN).
    fn rows(&self, lo: f64, hi: f64) -> Vec<SummaryRow> {
        let summary = miso_pipeline::summary::BandSummary::new(
            &self.miso,
            &self.reliability,
            &self.names,
            (lo, hi),
        );
        let bins = summary.bins.len();
        let mut rows: Vec<SummaryRow> = summary
            .inputs
            .iter()
            .map(|i| {
                (
                    i.name.clone(),
                    i.ordinary.min,
                    i.ordinary.mean,
                    i.ordinary.max,
                    i.partial.min,
                    i.partial.mean,
                    i.partial.max,
                    i.significance_level,
                    i.significant_bins,
                    bins,
                )
            })
            .collect();
        let m = summary.multiple;
        rows.push((
            "multiple".to_string(),
            m.min,
            m.mean,
            m.max,
            f64::NAN,
            f64::NAN,
            f64::NAN,
            summary.multiple_significance_level,
            summary.multiple_significant_bins,
            bins,
        ));
        rows
    }
}

/// The arrays of [`to_dict`].
fn dict_of<'py>(
    py: Python<'py>,
    analysed: &Analysed,
    names: &[String],
) -> PyResult<Bound<'py, PyDict>> {
    let (m, r) = (&analysed.miso, &analysed.reliability);
    let d = PyDict::new(py);
    let table = miso_spectral::table::columns(m, r, names);
    let columns = PyList::empty(py);
    for (name, values) in &table {
        columns.append((name, array(py, values)))?;
    }
    d.set_item("columns", columns)?;
    d.set_item("settings", settings_dict(py, analysed.matrix.settings())?)?;
    d.set_item("samples", analysed.matrix.samples())?;
    d.set_item("segments", m.segments)?;
    d.set_item("frequency_hz", array(py, &m.frequencies))?;
    d.set_item("output_psd", array(py, &m.output_psd))?;
    d.set_item("ordinary", arrays(py, &m.ordinary)?)?;
    d.set_item("partial", arrays(py, &m.partial)?)?;
    d.set_item("partial_all_others", arrays(py, &m.partial_all_others)?)?;
    d.set_item("multiple", array(py, &m.multiple))?;
    d.set_item(
        "conditioned_input_psd",
        arrays(py, &m.conditioned_input_psd)?,
    )?;
    d.set_item(
        "conditioned_output_psd",
        arrays(py, &m.conditioned_output_psd)?,
    )?;
    d.set_item("frf", complex_arrays(py, &m.conditioned_frf)?)?;
    d.set_item("coherent_output_psd", arrays(py, &m.coherent_output_psd)?)?;
    d.set_item("noise_psd", array(py, &m.noise_psd))?;
    let w = &m.warnings;
    let warnings = PyDict::new(py);
    warnings.set_item("degenerate_input_bins", w.degenerate_input_bins.clone())?;
    warnings.set_item("undefined_ordinary_bins", w.undefined_ordinary_bins.clone())?;
    warnings.set_item("no_power_bins", w.no_power_bins.clone())?;
    warnings.set_item("noise_free_output_bins", w.noise_free_output_bins)?;
    warnings.set_item("zero_output_bins", w.zero_output_bins)?;
    warnings.set_item("rounded_to_one", w.rounded_to_one)?;
    warnings.set_item("singular_bins", w.singular_bins)?;
    d.set_item("warnings", warnings)?;
    let s = PyDict::new(py);
    s.set_item("level", r.level)?;
    s.set_item("alpha", r.alpha)?;
    s.set_item("equivalent_averages", r.equivalent_averages)?;
    s.set_item("averages_per_bin", array(py, &r.averages_per_bin))?;
    for (key, values) in [
        ("ordinary_lo", &r.ordinary_lo),
        ("ordinary_hi", &r.ordinary_hi),
        ("partial_lo", &r.partial_lo),
        ("partial_hi", &r.partial_hi),
        ("partial_all_others_lo", &r.partial_all_others_lo),
        ("partial_all_others_hi", &r.partial_all_others_hi),
        ("partial_significance", &r.partial_significance),
        ("ordinary_random_error", &r.ordinary_error),
        ("partial_random_error", &r.partial_error),
        ("frf_magnitude_random_error", &r.frf_magnitude_error),
        ("frf_phase_sd_rad", &r.frf_phase_error_rad),
        ("coherent_output_psd_random_error", &r.coherent_output_error),
        ("ordinary_bias_corrected", &r.ordinary_bias_corrected),
        ("partial_bias_corrected", &r.partial_bias_corrected),
    ] {
        s.set_item(key, arrays(py, values)?)?;
    }
    for (key, values) in [
        ("multiple_lo", &r.multiple_lo),
        ("multiple_hi", &r.multiple_hi),
        ("ordinary_significance", &r.ordinary_significance),
        (
            "partial_all_others_significance",
            &r.partial_all_others_significance,
        ),
        ("multiple_significance", &r.multiple_significance),
        ("multiple_random_error", &r.multiple_error),
        ("output_psd_random_error", &r.output_psd_error),
        ("noise_psd_random_error", &r.noise_psd_error),
        ("multiple_bias_corrected", &r.multiple_bias_corrected),
    ] {
        s.set_item(key, array(py, values))?;
    }
    d.set_item("statistics", s)?;
    Ok(d)
}
