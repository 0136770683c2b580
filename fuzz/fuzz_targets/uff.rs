//! The bytes as a universal file (dataset 58 or 58b), read to the end (see `miso_fuzz::rig_target`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use miso_records::Format;

fuzz_target!(|bytes: &[u8]| {
    miso_fuzz::rig_target(bytes, Format::Uff);
});
