//! `miso._miso`: the compiled part of the `miso` Python package.
//!
//! A thin layer over the `spectral` and `records` crates: it converts arguments and results
//! between Python and Rust, checks what the crates cannot (array layouts, option spellings),
//! and turns every failure into `miso.MisoError` with the one-line message the `spectral`
//! command line prints for the same mistake. The computations run with the interpreter
//! detached (other Python threads go on), and a panic is caught and reported as a
//! `MisoError`, never unwound into Python.
//!
//! Everything user-facing (defaults, column choice for in-memory data, pandas, Dask) is in the
//! Python package `miso`; the functions here are its private building blocks.

use pyo3::prelude::*;

mod accumulator;
mod analysis;
mod args;
mod error;
mod memory;
mod stream;

pyo3::create_exception!(
    miso,
    MisoError,
    pyo3::exceptions::PyValueError,
    "Bad input to miso: the message is the one the `spectral` command line prints."
);

/// The extension module.
#[pymodule]
fn _miso(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MisoError", m.py().get_type::<MisoError>())?;
    m.add_class::<accumulator::Accumulator>()?;
    m.add_function(wrap_pyfunction!(memory::spectral_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(memory::analyse_table, m)?)?;
    m.add_function(wrap_pyfunction!(memory::columns, m)?)?;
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
