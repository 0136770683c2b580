//! Writing to the standard streams and to output files without panicking, and the one-line
//! error of a failed write.
//!
//! Nothing here uses `print!`, which panics when stdout is closed or full. A failed write
//! becomes a [`WriteError`] naming its target (`<stdout>`, `<stderr>` or a file). A reader
//! that goes away early (`spectral simulate -o - | head`) is not a failure: Rust ignores
//! SIGPIPE, so the write returns `EPIPE`, and `main` ends the program quietly with status 0
//! (see [`is_closed_stream`]), as `head`'s users expect and as ripgrep does.

use std::fmt;
use std::io::{self, Write};

/// A write to a named target failed.
#[derive(Debug)]
pub struct WriteError {
    /// `<stdout>`, `<stderr>` or the file's path as given.
    pub target: String,
    /// What went wrong.
    pub kind: io::ErrorKind,
    /// The system's description, without the `(os error N)` suffix.
    pub reason: String,
}

impl WriteError {
    /// The error of a write to `target`.
    pub fn new(target: impl Into<String>, error: &io::Error) -> Self {
        WriteError {
            target: target.into(),
            kind: error.kind(),
            reason: describe(error),
        }
    }

    fn is_standard_stream(&self) -> bool {
        self.target == STDOUT || self.target == STDERR
    }
}

impl fmt::Display for WriteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: cannot write: {}", self.target, self.reason)
    }
}

impl std::error::Error for WriteError {}

/// The name of standard output in messages.
pub const STDOUT: &str = "<stdout>";
/// The name of standard error in messages.
pub const STDERR: &str = "<stderr>";

/// `error`'s text without the `(os error N)` that `io::Error` appends.
pub fn describe(error: &io::Error) -> String {
    let text = error.to_string();
    match error.raw_os_error() {
        Some(code) => text
            .strip_suffix(&format!(" (os error {code})"))
            .map_or(text.clone(), str::to_string),
        None => text,
    }
}

/// Whether `error` is a standard stream whose reader has gone (`EPIPE`): the program then
/// ends quietly with status 0.
pub fn is_closed_stream(error: &anyhow::Error) -> bool {
    error.chain().any(|cause| {
        cause.downcast_ref::<WriteError>().is_some_and(|write| {
            write.is_standard_stream() && write.kind == io::ErrorKind::BrokenPipe
        })
    })
}

/// A writer that remembers its first failure, so that the error reported is the system's,
/// named after the target, whatever context the code filling it added.
pub struct Tracked<W> {
    inner: W,
    failure: Option<io::Error>,
}

impl<W: Write> Tracked<W> {
    /// Track writes to `inner`.
    pub fn new(inner: W) -> Self {
        Tracked {
            inner,
            failure: None,
        }
    }

    /// The first write or flush error, if any.
    pub fn failure(&self) -> Option<&io::Error> {
        self.failure.as_ref()
    }

    fn note<T>(&mut self, result: io::Result<T>) -> io::Result<T> {
        if let Err(error) = &result {
            if self.failure.is_none() && error.kind() != io::ErrorKind::Interrupted {
                self.failure = Some(io::Error::new(error.kind(), describe(error)));
            }
        }
        result
    }
}

impl<W: Write> Write for Tracked<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let result = self.inner.write(buf);
        self.note(result)
    }

    fn flush(&mut self) -> io::Result<()> {
        let result = self.inner.flush();
        self.note(result)
    }
}

/// Which standard stream a summary goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Standard output.
    Stdout,
    /// Standard error (when the data itself goes to stdout).
    Stderr,
}

/// Write `text` to `stream` and flush it.
pub fn print(stream: Stream, text: &str) -> anyhow::Result<()> {
    let result = match stream {
        Stream::Stdout => {
            let mut out = io::stdout().lock();
            out.write_all(text.as_bytes()).and_then(|()| out.flush())
        }
        Stream::Stderr => {
            let mut out = io::stderr().lock();
            out.write_all(text.as_bytes()).and_then(|()| out.flush())
        }
    };
    result.map_err(|error| {
        let name = match stream {
            Stream::Stdout => STDOUT,
            Stream::Stderr => STDERR,
        };
        WriteError::new(name, &error).into()
    })
}

/// Write a summary to stdout, or to stderr when the data went to stdout (`to_stdout`).
pub fn summary(to_stdout: bool, text: &str) -> anyhow::Result<()> {
    print(
        if to_stdout {
            Stream::Stderr
        } else {
            Stream::Stdout
        },
        text,
    )
}
