//! The bytes as a WAV file, opened through `miso_records::open` and read to the end.
#![no_main]

use libfuzzer_sys::fuzz_target;
use miso_records::{Format, OpenOptions};

fuzz_target!(|bytes: &[u8]| {
    let path = miso_fuzz::scratch_file(bytes, "wav");
    miso_fuzz::open_and_drain(&path, Format::Wav, OpenOptions::default());
});
