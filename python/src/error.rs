//! Failures as the command line words them, and the guard that keeps panics out of Python.

use crate::MisoError;
use pyo3::{PyErr, Python};
use std::fmt::Display;

/// A failure: the one-line message of `spectral: error: …`.
#[derive(Debug)]
pub struct Fail(pub String);

pub type Res<T> = Result<T, Fail>;

impl From<miso_spectral::SpectralError> for Fail {
    fn from(err: miso_spectral::SpectralError) -> Self {
        Fail(err.to_string())
    }
}

impl From<miso_records::ReadError> for Fail {
    fn from(err: miso_records::ReadError) -> Self {
        let mut message = err.to_string();
        // As the command line says it (its flag is `allow_truncated=True` here).
        if matches!(err.kind, miso_records::ErrorKind::Truncated { .. }) {
            message.push_str(" (--allow-truncated analyses them)");
        }
        Fail(message)
    }
}

impl From<miso_pipeline::PipelineError> for Fail {
    fn from(err: miso_pipeline::PipelineError) -> Self {
        match err {
            miso_pipeline::PipelineError::Read(read) => read.into(),
            other => Fail(other.to_string()),
        }
    }
}

impl From<Fail> for PyErr {
    fn from(fail: Fail) -> PyErr {
        MisoError::new_err(fail.0.replace('\n', " "))
    }
}

/// A failure with this message.
pub fn fail(message: impl Into<String>) -> Fail {
    Fail(message.into())
}

/// `context: cause`, as anyhow's alternate form joins a context chain.
pub trait Context<T> {
    fn context(self, context: impl Display) -> Res<T>;
}

impl<T, E: Into<Fail>> Context<T> for Result<T, E> {
    fn context(self, context: impl Display) -> Res<T> {
        self.map_err(|err| Fail(format!("{context}: {}", err.into().0)))
    }
}

/// Run `work` with the interpreter detached, turning a panic into a failure.
pub fn detached<T: Send>(py: Python<'_>, work: impl FnOnce() -> Res<T> + Send) -> Res<T> {
    py.detach(|| guarded(work))
}

/// Run `work`, turning a panic into a failure.
pub fn guarded<T>(work: impl FnOnce() -> Res<T>) -> Res<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)) {
        Ok(result) => result,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(Fail(format!("internal error: {what}")))
        }
    }
}
