//! What the fuzz targets share: reading a record from the bytes in memory to its end, and an
//! allocator with a bound.
//!
//! A reader may fail on any input (every failure is a `ReadError`); what it must not do is
//! panic, abort, hang or allocate without bound. The helpers here therefore ignore errors
//! and check only what every batch promises (one column per name, each as long as the
//! batch's rows or empty).

use miso_records::{Format, OpenOptions, ReadOptions, RecordSource};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;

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

/// `bytes` as a file of `format` named `name`, read from memory through
/// [`miso_records::read`] to its end.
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

/// Most channels of one file the lenient read takes one by one.
const LENIENT_CHANNELS: usize = 16;

/// Read each channel of the record `open` gives on its own (opened afresh for each, so
/// that channels of any rate are read), up to [`LENIENT_CHANNELS`] of them, to the end.
fn drain_each_channel(open: impl Fn() -> miso_records::Result<Box<dyn RecordSource>>) {
    let Ok(first) = open() else { return };
    let _ = first.file_info();
    let channels = first.info().names.len();
    drop(first);
    for channel in 0..channels.min(LENIENT_CHANNELS) {
        if let Ok(mut source) = open() {
            if source.select(&[channel]).is_ok() {
                drain_source(source.as_mut());
            }
        }
    }
}

/// A rig-format target: `bytes` as a file of `format`, read from memory
/// ([`miso_records::read`]) to the end: as the binary reads it (every channel selected,
/// which must share one rate, whole files only), and leniently (`allow_truncated`,
/// non-finite samples kept: a cut final block dropped), each channel on its own, whatever
/// its rate.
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
    let name = Path::new(match format {
        Format::Tdms => "fuzz.tdms",
        Format::Mdf4 => "fuzz.mf4",
        Format::Mat => "fuzz.mat",
        _ => "fuzz.uff",
    });
    let options = |read| OpenOptions {
        format: Some(format),
        read,
        ..OpenOptions::default()
    };
    let read = |read: ReadOptions| {
        let input = std::io::Cursor::new(bytes.to_vec());
        miso_records::read(name, input, &options(read))
    };
    if let Ok(mut source) = read(strict) {
        drain_source(source.as_mut());
    }
    drain_each_channel(|| read(lenient.clone()));
}
