//! The bytes as an NI TDMS file, read to the end (see `miso_fuzz::rig_target`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use miso_records::Format;

fuzz_target!(|bytes: &[u8]| {
    miso_fuzz::rig_target(bytes, Format::Tdms);
});
