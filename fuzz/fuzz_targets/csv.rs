//! The bytes as CSV text through `CsvStream`, laid out as the first byte says, read to the
//! end; the time column, if there is one, goes through the uniform-sampling check as
//! `spectral` does it.
//!
//! First byte:
//! * bits 0–1: the delimiter: told from the header, `,`, `;` or tab;
//! * bits 2–3: lines skipped before the header (0–3);
//! * bit 4: header lines, 1 or 2 (names, then units);
//! * bit 5: the text arrives a few bytes per `read` (as from a slow pipe) instead of at once;
//! * bits 6–7: the comment character: none, `#`, `%` or `;` (which may also be the
//!   delimiter).
#![no_main]

use libfuzzer_sys::fuzz_target;
use miso_records::Source;
use miso_records::{CsvOptions, CsvStream};
use miso_records::{RecordSource, UniformTime};
use std::io::Read;
use std::path::Path;

/// Hands out its text at most 7 bytes per call.
struct Trickle(std::io::Cursor<Vec<u8>>);

impl Read for Trickle {
    fn read(&mut self, buffer: &mut [u8]) -> std::io::Result<usize> {
        let n = buffer.len().min(7);
        self.0.read(&mut buffer[..n])
    }
}

fuzz_target!(|bytes: &[u8]| {
    let Some((&layout, text)) = bytes.split_first() else {
        return;
    };
    let options = CsvOptions {
        delimiter: [None, Some(b','), Some(b';'), Some(b'\t')][usize::from(layout & 3)],
        skip_rows: usize::from((layout >> 2) & 3),
        header_rows: 1 + usize::from((layout >> 4) & 1),
        comment: [None, Some(b'#'), Some(b'%'), Some(b';')][usize::from(layout >> 6)],
        // Told from the first data line, as by default.
        decimal: None,
        memory_map: false,
    };
    let text = std::io::Cursor::new(text.to_vec());
    let reader: Box<dyn Read + Send> = if layout & 0x20 != 0 {
        Box::new(Trickle(text))
    } else {
        Box::new(text)
    };
    let source = Source::new(Path::new("fuzz.csv"));
    let Ok(mut stream) = CsvStream::from_reader_with(source, reader, options) else {
        return;
    };
    let info = CsvStream::info(&stream);
    let Some(time) = RecordSource::time_column(&stream) else {
        miso_fuzz::drain_source(&mut stream);
        return;
    };
    let mut clock = UniformTime::new(info.source.clone(), info.names[time].clone(), time);
    let mut uniform = true;
    while let Ok(Some(pieces)) = stream.next_batch() {
        for piece in pieces {
            assert_eq!(piece.columns.len(), info.names.len());
            for column in &piece.columns {
                assert_eq!(column.len(), piece.rows());
            }
            if uniform {
                uniform = clock.push_rows(&piece.columns[time], &piece.lines).is_ok();
            }
        }
    }
    if uniform {
        let _ = clock.finish();
    }
    let _ = RecordSource::warnings(&stream);
});
