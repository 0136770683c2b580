//! What the fuzz targets share: a scratch file for the readers that open a path, and reading
//! a record to its end.
//!
//! A reader may fail on any input (every failure is a `ReadError`); what it must not do is
//! panic, abort, hang or allocate without bound. The helpers here therefore ignore errors
//! and check only what every batch promises (one column per name, each as long as the
//! batch's rows or empty).

use miso_records::{Format, OpenOptions, ReadOptions, RecordSource, Recording};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The largest single allocation a target may make: 512 MB.
///
/// Every target links [`Bounded`] as its allocator, which fails any larger request. Code that
/// asks fallibly (`try_reserve`) then sees an out-of-memory error, as on a small machine;
/// code that allocates unchecked aborts with "memory allocation of N bytes failed", which the
/// fuzzer reports as a crash (an input that makes a reader or the plan allocate without
/// bound). Below this, libFuzzer's `-rss_limit_mb=2048` bounds what is used in all.
pub const MAX_ALLOCATION: usize = 512 << 20;

/// The system allocator, failing requests above [`MAX_ALLOCATION`].
pub struct Bounded;

// SAFETY: every request is passed to `System` unchanged or refused with a null pointer, which
// the `GlobalAlloc` contract allows; `dealloc` only ever sees what `System` handed out.
unsafe impl GlobalAlloc for Bounded {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() > MAX_ALLOCATION {
            return std::ptr::null_mut();
        }
        System.alloc(layout)
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if layout.size() > MAX_ALLOCATION {
            return std::ptr::null_mut();
        }
        System.alloc_zeroed(layout)
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > MAX_ALLOCATION {
            return std::ptr::null_mut();
        }
        System.realloc(ptr, layout, new_size)
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static ALLOCATOR: Bounded = Bounded;

/// The sampling rate given to readers whose file may state none.
pub const FS: f64 = 1000.0;

/// Write `bytes` to this process's scratch file (in `/dev/shm` where it exists, so that the
/// input never touches a disk) and return its path. The same file is overwritten for every
/// input; the name carries the process id so that parallel fuzzers (`-jobs`, `-fork`) do not
/// share it.
pub fn scratch_file(bytes: &[u8], extension: &str) -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let base = if Path::new("/dev/shm").is_dir() {
            PathBuf::from("/dev/shm")
        } else {
            std::env::temp_dir()
        };
        let dir = base.join(format!("miso-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("cannot make the scratch directory");
        dir
    });
    let path = dir.join(format!("input.{extension}"));
    std::fs::write(&path, bytes).expect("cannot write the scratch file");
    path
}

/// Read `source` batch by batch until its end or its first error, checking each batch's
/// shape. Returns the rows read.
pub fn drain_source(source: &mut dyn RecordSource) -> usize {
    let names = source.info().names.len();
    let mut rows = 0;
    while let Ok(Some(pieces)) = source.next_batch() {
        for piece in pieces {
            assert_eq!(
                piece.columns.len(),
                names,
                "a batch has {} columns for {names} names",
                piece.columns.len()
            );
            for (c, column) in piece.columns.iter().enumerate() {
                assert!(
                    column.is_empty() || column.len() == piece.rows(),
                    "column {c} has {} values in a piece of {} rows",
                    column.len(),
                    piece.rows()
                );
            }
            rows += piece.rows();
        }
    }
    // Asked again after the end (or an error), a source must answer, not panic.
    let _ = source.next_batch();
    let _ = source.warnings();
    rows
}

/// Open `path` as `format` through [`miso_records::open`] (the way the `spectral` binary reads
/// files) and read it to its end.
pub fn open_and_drain(path: &Path, format: Format, options: OpenOptions) {
    let options = OpenOptions {
        format: Some(format),
        ..options
    };
    if let Ok(mut source) = miso_records::open(path, &options) {
        drain_source(source.as_mut());
    }
}

/// `bytes` as a file of `format` named `name`, read from memory through
/// [`miso_records::read`] (no scratch file) to its end.
pub fn read_and_drain(name: &str, bytes: &[u8], format: Format, options: OpenOptions) {
    let options = OpenOptions {
        format: Some(format),
        ..options
    };
    let input = std::io::Cursor::new(bytes.to_vec());
    if let Ok(mut source) = miso_records::read(Path::new(name), input, &options) {
        drain_source(source.as_mut());
    }
}

/// Read every channel of `recording` block by block until its end or its first error.
pub fn drain_recording(recording: &mut dyn Recording) {
    let channels: Vec<usize> = (0..recording.info().channels.len()).collect();
    let mut out = vec![Vec::new(); channels.len()];
    while let Ok(true) = recording.next_block(&channels, &mut out) {
        // Keep memory constant, as a consumer would.
        for samples in &mut out {
            samples.clear();
        }
    }
    let _ = recording.warnings();
}

/// A rig-format target: `bytes` as a file of `format`, read twice to the end:
/// through [`miso_records::open`] (as the binary reads it: every channel selected, which must
/// share one rate, whole files only), and through the format's own reader with
/// `allow_truncated` (every channel, whatever its rate, a cut final block dropped). TDMS,
/// MDF 4 and UFF are read from the bytes in memory ([`miso_records::read`],
/// [`miso_records::read_recording`]); MATLAB files, read from a path only, from a scratch
/// file.
pub fn rig_target(bytes: &[u8], format: Format) {
    let strict = ReadOptions {
        fs: Some(FS),
        allow_truncated: false,
        allow_non_finite: false,
    };
    let lenient = ReadOptions {
        fs: Some(FS),
        allow_truncated: true,
        allow_non_finite: true,
    };
    let options = OpenOptions {
        format: Some(format),
        read: strict,
        ..OpenOptions::default()
    };
    let name = Path::new(match format {
        Format::Tdms => "fuzz.tdms",
        Format::Mdf4 => "fuzz.mf4",
        _ => "fuzz.uff",
    });
    let recording = if format == Format::Mat {
        let path = scratch_file(bytes, format.name());
        open_and_drain(&path, format, options);
        miso_records::open_recording(&path, format, &lenient)
    } else {
        let input = std::io::Cursor::new(bytes.to_vec());
        if let Ok(mut source) = miso_records::read(name, input, &options) {
            drain_source(source.as_mut());
        }
        let input = std::io::Cursor::new(bytes.to_vec());
        miso_records::read_recording(name, input, format, &lenient)
    };
    if let Ok(mut recording) = recording {
        let _ = recording.info().clone();
        drain_recording(recording.as_mut());
    }
}
