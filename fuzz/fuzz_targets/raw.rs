//! Raw interleaved samples: the first byte chooses the layout, the rest is the file.
//!
//! First byte: bit 0 picks `f32` (0) or `f64` (1); bits 1–7 are the channel count (0–127;
//! 0 must be refused). The rest is read from memory through `miso_records::read` (as
//! `miso_records::open` reads a file) with `--fs` given, to the end.
#![no_main]

use libfuzzer_sys::fuzz_target;
use miso_records::{Format, OpenOptions, ReadOptions};

fuzz_target!(|bytes: &[u8]| {
    let Some((&layout, file)) = bytes.split_first() else {
        return;
    };
    let format = if layout & 1 == 0 {
        Format::F32
    } else {
        Format::F64
    };
    let options = OpenOptions {
        channels: Some(usize::from(layout >> 1)),
        read: ReadOptions {
            fs: Some(miso_fuzz::FS),
            allow_truncated: false,
            allow_non_finite: false,
        },
        ..OpenOptions::default()
    };
    miso_fuzz::read_and_drain("fuzz.raw", file, format, options);
});
