//! `miso._miso`: the compiled part of the `miso` Python package.
//!
//! A thin layer over the `spectral` and `records` crates: it converts arguments and results
//! between Python and Rust, checks what the crates cannot (array layouts, option spellings),
//! and turns every failure into a subclass of `miso.MisoError` for its kind, with the
//! one-line message of the `spectral` command line (options named as keyword arguments) and
//! the position as attributes (`error.rs`). The computations run with the interpreter
//! detached (other Python threads go on), and a panic is caught and reported as a
//! `miso.InternalError`, never unwound into Python.
//!
//! Everything user-facing (defaults, column choice for in-memory data, pandas, Dask) is in the
//! Python package `miso`; the functions here are its private building blocks.

use pyo3::prelude::*;

mod accumulator;
mod analysis;
mod args;
mod error;
mod frf;
mod memory;
mod orders;
mod stream;

pyo3::create_exception!(
    miso,
    MisoError,
    pyo3::exceptions::PyValueError,
    "Bad input to miso (the base of its errors, never raised itself): a one-line message, and\n\
     the file and position as attributes `path`, `line`, `column`, `offset`, `channel`,\n\
     `sample` and `option` (None where unknown)."
);
pyo3::create_exception!(
    miso,
    FormatError,
    MisoError,
    "A file that is malformed, of another format, or in a variant of it that is not supported."
);
pyo3::create_exception!(
    miso,
    TruncatedError,
    FormatError,
    "A file that ends inside a block (an interrupted recording): `allow_truncated=True` reads\n\
     the complete samples before the cut."
);
pyo3::create_exception!(
    miso,
    ChannelError,
    MisoError,
    "A channel (column) that does not exist, is named twice, or cannot be analysed."
);
pyo3::create_exception!(
    miso,
    OptionError,
    MisoError,
    "An option whose value is wrong, that does not fit the file, or that the file needs and\n\
     was not given (`option` names the keyword)."
);
pyo3::create_exception!(
    miso,
    DataError,
    MisoError,
    "Samples that cannot be analysed: not finite, or too few for the Welch settings."
);
pyo3::create_exception!(
    miso,
    InternalError,
    MisoError,
    "A fault of miso itself, not of the input: please report it."
);

/// `name(bases…)`, a class made at import as `class name(*bases): __doc__ = doc` would make
/// it (an exception class with two bases, which `create_exception!` cannot make).
fn subclass<'py>(
    m: &Bound<'py, PyModule>,
    name: &str,
    bases: Vec<Bound<'py, PyAny>>,
    doc: &str,
) -> PyResult<()> {
    let py = m.py();
    let namespace = pyo3::types::PyDict::new(py);
    namespace.set_item("__doc__", doc)?;
    namespace.set_item("__module__", "miso")?;
    let bases = pyo3::types::PyTuple::new(py, bases)?;
    let class = py
        .import("builtins")?
        .getattr("type")?
        .call1((name, bases, namespace))?;
    m.add(name, class)
}

/// The extension module.
#[pymodule]
fn _miso(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    // Every error has the position attributes; `None` until a raise sets them.
    let base = py.get_type::<MisoError>();
    for name in [
        "path", "line", "column", "offset", "channel", "sample", "option",
    ] {
        base.setattr(name, py.None())?;
    }
    m.add("MisoError", base)?;
    m.add("FormatError", py.get_type::<FormatError>())?;
    m.add("TruncatedError", py.get_type::<TruncatedError>())?;
    m.add("ChannelError", py.get_type::<ChannelError>())?;
    m.add("OptionError", py.get_type::<OptionError>())?;
    m.add("DataError", py.get_type::<DataError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    subclass(
        m,
        "FileError",
        vec![
            py.get_type::<MisoError>().into_any(),
            py.get_type::<pyo3::exceptions::PyOSError>().into_any(),
        ],
        "A file the operating system would not open or read (an OSError).",
    )?;
    subclass(
        m,
        "MissingFileError",
        vec![
            m.getattr("FileError")?,
            py.get_type::<pyo3::exceptions::PyFileNotFoundError>()
                .into_any(),
        ],
        "A file that does not exist (a FileNotFoundError).",
    )?;
    m.add_class::<analysis::Summary>()?;
    m.add_class::<frf::FrfEstimate>()?;
    m.add_function(wrap_pyfunction!(orders::tacho_rpm, m)?)?;
    m.add_function(wrap_pyfunction!(orders::rpm_map, m)?)?;
    m.add_function(wrap_pyfunction!(orders::orders, m)?)?;
    m.add_function(wrap_pyfunction!(frf::frf_file, m)?)?;
    m.add_function(wrap_pyfunction!(frf::frf_table, m)?)?;
    m.add_class::<accumulator::Accumulator>()?;
    m.add_function(wrap_pyfunction!(memory::spectral_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(memory::analyse_table, m)?)?;
    m.add_function(wrap_pyfunction!(stream::stream_coherence, m)?)?;
    m.add_function(wrap_pyfunction!(stream::stream_columns, m)?)?;
    m.add_function(wrap_pyfunction!(stream::read_file, m)?)?;
    m.add(
        "STATE_MAGIC",
        pyo3::types::PyBytes::new(m.py(), &miso_spectral::STATE_MAGIC),
    )?;
    m.add("STATE_FORMAT_VERSION", miso_spectral::STATE_FORMAT_VERSION)?;
    Ok(())
}
