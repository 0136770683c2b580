//! The bytes as a WAV file, read from memory through `miso_records::read` (as `miso_records::open`
//! reads a file) to the end.
#![no_main]

use libfuzzer_sys::fuzz_target;
use miso_records::{Format, OpenOptions};

fuzz_target!(|bytes: &[u8]| {
    miso_fuzz::read_and_drain("fuzz.wav", bytes, Format::Wav, OpenOptions::default());
});
