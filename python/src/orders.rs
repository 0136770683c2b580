//! Run-ups: engine speed from a tacho (`spectral rpm-map --tacho`, `spectral orders
//! --tacho`), the rpm map (`spectral rpm-map`) and order tracking (`spectral orders`) of a
//! file or of in-memory columns, computed by [`miso_pipeline::runup`].

use crate::args::{definitions, FileArg, ReadArgs, WelchArgs};
use crate::error::{detached, request_error, Class, Fail, Res};
use crate::memory::{column_slices, table_data, ColumnsArg};
use crate::stream::file_request;
use miso_orders::{Amplitude, OrderError, OrderRequest, RpmMapRequest, Speed};
use miso_pipeline::request::{AnalysisRequest, Choice, Data};
use miso_pipeline::runup::{MapDomain, OrdersJob, RpmMapJob, RunupError, SpeedChannel};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyAny;

/// The exception class of an order-analysis error: bad samples are a `DataError`, bad
/// arguments an `OptionError`.
fn order_class(err: &OrderError) -> Class {
    match err {
        OrderError::TooFewPulses { .. }
        | OrderError::ConstantTacho { .. }
        | OrderError::NonFinite { .. }
        | OrderError::NonFiniteData { .. }
        | OrderError::NonPositiveSpeed { .. }
        | OrderError::Length { .. }
        | OrderError::TooShort { .. } => Class::Data,
        OrderError::Spectral(error) => Fail::from(error.clone()).class,
        _ => Class::Option,
    }
}

/// The sample an order-analysis error is about, if one.
fn order_sample(err: &OrderError) -> Option<u64> {
    match *err {
        OrderError::NonFinite { sample, .. }
        | OrderError::NonPositiveSpeed { sample, .. }
        | OrderError::NonFiniteData { sample, .. } => Some(sample as u64),
        _ => None,
    }
}

/// An order-analysis error of the tacho as its `miso` exception.
fn order_fail(err: OrderError) -> Fail {
    let class = order_class(&err);
    let sample = match err {
        OrderError::NonFinite { sample, .. } | OrderError::NonPositiveSpeed { sample, .. } => {
            Some(sample as u64)
        }
        _ => None,
    };
    Fail::new(class, format!("tacho: {err}")).with_sample(sample)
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
            return Err(Fail::new(
                Class::Option,
                format!("fs must be a positive number of Hz, got {fs}"),
            )
            .with_option(Some("fs")));
        }
        miso_orders::tacho_rpm(samples, fs, pulses_per_rev, level).map_err(order_fail)
    })?;
    Ok(PyArray1::from_vec(py, rpm))
}

/// A run-up's error as its `miso` exception, with the file (and the speed channel) it is
/// about.
fn runup_fail(err: RunupError) -> Fail {
    match err {
        RunupError::Request(error) => request_error(error),
        RunupError::Pipeline(error) => error.into(),
        RunupError::Speed { file, speed, error } => {
            Fail::new(order_class(&error), format!("{file}: {speed}: {error}"))
                .at(&file)
                .with_sample(order_sample(&error))
        }
        RunupError::Order { file, error } => {
            Fail::new(order_class(&error), format!("{file}: {error}"))
                .at(&file)
                .with_sample(order_sample(&error))
        }
        RunupError::Bins(error) => {
            Fail::new(Class::Option, error.to_string()).with_option(Some("rpm_step"))
        }
    }
}

fn option_fail(option: &'static str, message: String) -> Fail {
    Fail::new(Class::Option, message).with_option(Some(option))
}

/// The speed keywords: `(key, pulses_per_rev, tacho_level)`, pulses `None` for a speed
/// channel in rpm.
type SpeedArgs = (String, Option<u32>, Option<f64>);

fn speed_channel((key, pulses, level): SpeedArgs) -> Res<SpeedChannel> {
    let speed = match pulses {
        None => Speed::Rpm,
        Some(0) => {
            return Err(option_fail(
                "pulses_per_rev",
                "pulses_per_rev must be at least 1".into(),
            ))
        }
        Some(pulses_per_rev) => {
            if let Some(level) = level.filter(|l| !l.is_finite()) {
                return Err(option_fail(
                    "tacho_level",
                    format!("tacho_level must be a finite number, got {level}"),
                ));
            }
            Speed::Tacho {
                pulses_per_rev,
                level,
            }
        }
    };
    Ok(SpeedChannel { key, speed })
}

/// `rpm_step` and `rpm_range` checked as the command line checks `--rpm-step`, `--rpm-range`.
fn bins(rpm_step: f64, rpm_range: Option<(f64, f64)>) -> Res<RpmMapRequest> {
    if !(rpm_step.is_finite() && rpm_step > 0.0) {
        return Err(option_fail(
            "rpm_step",
            format!("rpm_step must be a positive number of rpm, got {rpm_step}"),
        ));
    }
    if let Some((lo, hi)) = rpm_range {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(option_fail(
                "rpm_range",
                format!("rpm_range expects (lo, hi) in rpm with lo <= hi, got ({lo}, {hi})"),
            ));
        }
    }
    Ok(RpmMapRequest {
        rpm_step,
        range: rpm_range,
    })
}

/// The data of a run-up: `("file", path or (name, bytes), read)` or `("table", columns, names, source, fs,
/// stated_fs)`, as the request's record with the Welch settings `welch`.
fn record_request(
    data: &Bound<'_, PyAny>,
    welch: &WelchArgs,
    derive: &[(String, String)],
) -> Res<AnalysisRequest> {
    let fail = |e: PyErr| Fail::new(Class::Option, e.to_string());
    let kind: String = data.get_item(0).and_then(|k| k.extract()).map_err(fail)?;
    if kind == "file" {
        let file: FileArg = data.get_item(1).and_then(|k| k.extract()).map_err(fail)?;
        let read: ReadArgs = data.get_item(2).and_then(|k| k.extract()).map_err(fail)?;
        let choice = Choice::Spectra { columns: None };
        return file_request(file, &read, welch, definitions(derive), choice);
    }
    let columns: ColumnsArg<'_> = data.get_item(1).and_then(|k| k.extract()).map_err(fail)?;
    let names: Vec<String> = data.get_item(2).and_then(|k| k.extract()).map_err(fail)?;
    let source: String = data.get_item(3).and_then(|k| k.extract()).map_err(fail)?;
    let fs: Option<f64> = data.get_item(4).and_then(|k| k.extract()).map_err(fail)?;
    let stated_fs: Option<f64> = data.get_item(5).and_then(|k| k.extract()).map_err(fail)?;
    let slices = column_slices(&columns, &names)?;
    let data: Data = table_data(slices, names, source, stated_fs);
    Ok(AnalysisRequest {
        derive: definitions(derive),
        welch: welch.request(fs)?,
        ..AnalysisRequest::new(data)
    })
}

/// A table as `(source, [(name, column)])`: every column but the last as floats, the last
/// (a count) as integers.
type Columns<'py> = (String, Vec<(String, Bound<'py, PyAny>)>);

fn table<'py>(
    py: Python<'py>,
    source: String,
    names: Vec<String>,
    rows: usize,
    row: impl Fn(usize, &mut Vec<f64>) -> usize,
) -> Columns<'py> {
    let floats = names.len() - 1;
    let mut columns = vec![Vec::with_capacity(rows); floats];
    let mut counts = Vec::with_capacity(rows);
    let mut values = Vec::with_capacity(floats);
    for r in 0..rows {
        counts.push(row(r, &mut values) as i64);
        for (column, &value) in columns.iter_mut().zip(&values) {
            column.push(value);
        }
    }
    let mut out: Vec<(String, Bound<'py, PyAny>)> = names
        .iter()
        .take(floats)
        .cloned()
        .zip(columns)
        .map(|(name, column)| (name, PyArray1::from_vec(py, column).into_any()))
        .collect();
    out.push((
        names[floats].clone(),
        PyArray1::from_vec(py, counts).into_any(),
    ));
    (source, out)
}

/// `spectral rpm-map` of `data` (see [`record_request`]): `(source, [(name, column)])` with
/// the CSV's columns in its order. `samples_per_rev` `None` is the time domain.
#[pyfunction]
#[pyo3(signature = (data, welch, inputs, output, speed, rpm_step, rpm_range, samples_per_rev, level, derive=Vec::new()))]
#[allow(clippy::too_many_arguments)]
pub fn rpm_map<'py>(
    py: Python<'py>,
    data: &Bound<'py, PyAny>,
    welch: WelchArgs,
    inputs: Vec<String>,
    output: String,
    speed: SpeedArgs,
    rpm_step: f64,
    rpm_range: Option<(f64, f64)>,
    samples_per_rev: Option<usize>,
    level: f64,
    derive: Vec<(String, String)>,
) -> PyResult<Columns<'py>> {
    let speed = speed_channel(speed)?;
    let bins = bins(rpm_step, rpm_range)?;
    if !(level > 0.0 && level < 1.0) {
        return Err(option_fail(
            "level",
            format!("level must be between 0 and 1, got {level}"),
        )
        .into());
    }
    let domain = match samples_per_rev {
        None => MapDomain::Time,
        Some(n) if n < 4 => {
            return Err(option_fail(
                "samples_per_rev",
                format!("samples_per_rev must be at least 4, got {n}"),
            )
            .into())
        }
        Some(samples_per_rev) => MapDomain::Order { samples_per_rev },
    };
    let record = record_request(data, &welch, &derive)?;
    let job = RpmMapJob {
        record,
        inputs,
        output,
        speed,
        bins,
        domain,
        level,
    };
    let result = detached(py, || job.run().map_err(runup_fail))?;
    Ok(table(
        py,
        result.source.clone(),
        result.columns(),
        result.rows(),
        |r, v| result.row(r, v),
    ))
}

/// `spectral orders` of `data` (see [`record_request`]): `(source, [(name, column)])` with
/// the CSV's columns in its order; `amplitude` is `"rms"` or `"peak"`.
#[pyfunction]
#[pyo3(signature = (data, welch, columns, speed, orders, rpm_step, rpm_range, amplitude, samples_per_rev, revolutions, spectrum, derive=Vec::new()))]
#[allow(clippy::too_many_arguments)]
pub fn orders<'py>(
    py: Python<'py>,
    data: &Bound<'py, PyAny>,
    welch: WelchArgs,
    columns: Vec<String>,
    speed: SpeedArgs,
    orders: Vec<f64>,
    rpm_step: f64,
    rpm_range: Option<(f64, f64)>,
    amplitude: String,
    samples_per_rev: usize,
    revolutions: usize,
    spectrum: bool,
    derive: Vec<(String, String)>,
) -> PyResult<Columns<'py>> {
    let speed = speed_channel(speed)?;
    let bins = bins(rpm_step, rpm_range)?;
    if !(4..=1 << 16).contains(&samples_per_rev) {
        let message = format!("samples_per_rev must be 4 to 65536, got {samples_per_rev}");
        return Err(option_fail("samples_per_rev", message).into());
    }
    if !(1..=1 << 16).contains(&revolutions) {
        let message = format!("revolutions must be 1 to 65536, got {revolutions}");
        return Err(option_fail("revolutions", message).into());
    }
    if let Some(order) = orders.iter().find(|k| !(k.is_finite() && **k >= 0.0)) {
        let message = format!("orders must be non-negative numbers, got {order}");
        return Err(option_fail("orders", message).into());
    }
    if orders.is_empty() && !spectrum {
        let message = "orders: give at least one order (or spectrum=True)".to_string();
        return Err(option_fail("orders", message).into());
    }
    let amplitude = match amplitude.trim().to_ascii_lowercase().as_str() {
        "rms" => Amplitude::Rms,
        "peak" => Amplitude::Peak,
        _ => {
            let message = format!("amplitude must be 'rms' or 'peak', got {amplitude:?}");
            return Err(option_fail("amplitude", message).into());
        }
    };
    let record = record_request(data, &welch, &derive)?;
    let job = OrdersJob {
        record,
        columns,
        speed,
        cuts: OrderRequest {
            orders,
            rpm_step: bins.rpm_step,
            range: bins.range,
            revolutions,
            amplitude,
        },
        labels: Vec::new(),
        samples_per_rev,
        spectrum,
    };
    let result = detached(py, || job.run().map_err(runup_fail))?;
    Ok(table(
        py,
        result.source.clone(),
        result.columns(),
        result.rows(),
        |r, v| result.row(r, v),
    ))
}
