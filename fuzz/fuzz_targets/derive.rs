//! The derived-channel expressions: the bytes (as text) are split at newlines into
//! definitions `NAME=EXPR` over a small fixed record (channels `x`, `y`, `z`), parsed, and,
//! when every one parses, evaluated over the whole record. A parse error must be an error
//! value with a position inside the expression; evaluation may refuse non-finite values but
//! never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use miso_records::derive::Derived;
use miso_records::{CsvOptions, CsvStream};
use miso_records::{RecordSource, Source};
use std::path::Path;

/// 64 rows of three channels, as CSV text.
fn record() -> Box<dyn RecordSource> {
    let mut text = String::from("x,y,z\n");
    for k in 0..64 {
        let t = f64::from(k) * 0.1;
        text.push_str(&format!(
            "{},{},{}\n",
            t.sin(),
            t.cos() - 0.5,
            f64::from(k % 5) - 2.0
        ));
    }
    let reader = Box::new(std::io::Cursor::new(text.into_bytes()));
    let source = Source::new(Path::new("fuzz.csv"));
    Box::new(
        CsvStream::from_reader_with(source, reader, CsvOptions::default()).expect("a valid CSV"),
    )
}

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    let definitions: Vec<&str> = text.lines().take(8).collect();
    if definitions.is_empty() {
        return;
    }
    match Derived::new(record(), &definitions, Some(100.0)) {
        Ok(mut derived) => {
            miso_fuzz::drain_source(&mut derived);
        }
        Err(err) => {
            let length = err.expression.chars().count();
            assert!(err.position >= 1 && err.position <= length + 1, "{err}");
        }
    }
});
