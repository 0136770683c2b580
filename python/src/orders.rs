//! Engine speed from a tacho (`spectral rpm-map --tacho`, `spectral orders --tacho`).

use crate::error::{detached, Class, Fail};
use miso_orders::OrderError;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

/// An order-analysis error as its `miso` exception: bad samples are a `DataError`, bad
/// arguments an `OptionError`.
fn order_fail(err: OrderError) -> Fail {
    let class = match err {
        OrderError::TooFewPulses { .. }
        | OrderError::ConstantTacho { .. }
        | OrderError::NonFinite { .. }
        | OrderError::NonFiniteData { .. }
        | OrderError::NonPositiveSpeed { .. }
        | OrderError::Length { .. }
        | OrderError::TooShort { .. } => Class::Data,
        _ => Class::Option,
    };
    let sample = match err {
        OrderError::NonFinite { sample, .. } | OrderError::NonPositiveSpeed { sample, .. } => {
            Some(sample as u64)
        }
        _ => None,
    };
    Fail {
        sample,
        ..Fail::new(class, format!("tacho: {err}"))
    }
}

/// Speed in rpm at every sample of the tacho `x` sampled at `fs` Hz with `pulses_per_rev`
/// pulses per revolution ([`miso_orders::tacho_rpm`]: rising-edge crossings of `level`,
/// by default halfway between the tacho's extremes, interpolated between samples).
#[pyfunction]
#[pyo3(signature = (x, fs, pulses_per_rev, level=None))]
pub fn tacho_rpm<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    fs: f64,
    pulses_per_rev: u32,
    level: Option<f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let samples = x
        .as_slice()
        .map_err(|e| Fail::new(Class::Option, e.to_string()))?;
    let rpm = detached(py, || {
        if !(fs.is_finite() && fs > 0.0) {
            return Err(Fail {
                option: Some("fs"),
                ..Fail::new(
                    Class::Option,
                    format!("fs must be a positive number of Hz, got {fs}"),
                )
            });
        }
        miso_orders::tacho_rpm(samples, fs, pulses_per_rev, level).map_err(order_fail)
    })?;
    Ok(PyArray1::from_vec(py, rpm))
}
