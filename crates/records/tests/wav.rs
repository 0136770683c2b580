//! The WAV reader against files written by scipy and soundfile (tests/data/rig/wav, written
//! by tests/data/rig/generate_wav.py) and the values the writers' own readers give back.

use crate::common::{read_twin, rig_fixture};
use miso_records::WavStream;
use miso_records::{OpenOptions, RecordSource};

/// Every sample of the WAV fixture `name`, channel by channel, and its sample type.
fn read_all(name: &str) -> (String, Vec<Vec<f64>>) {
    let mut stream = WavStream::open(&rig_fixture("wav", name), &OpenOptions::default()).unwrap();
    assert_eq!(stream.rate_hz(), 8000);
    let kind = stream.sample_type().name();
    let mut columns = vec![Vec::new(); stream.info().names.len()];
    while let Some(pieces) = stream.next_batch().unwrap() {
        for piece in pieces {
            for (column, values) in columns.iter_mut().zip(&piece.columns) {
                column.extend_from_slice(values);
            }
        }
    }
    (kind, columns)
}

#[test]
fn scipy_and_soundfile_files_read_sample_for_sample() {
    for (name, kind) in [
        ("scipy_f64", "f64"),
        ("scipy_f32", "f32"),
        ("scipy_i16", "i16"),
        ("sf_f64", "f64"),
        ("sf_i16", "i16"),
        ("sf_i32", "i32"),
        ("sf_f64_ext", "f64"),
        ("sf_f32_ext", "f32"),
        ("sf_i24_ext", "i24"),
    ] {
        let (got_kind, columns) = read_all(&format!("{name}.wav"));
        assert_eq!(got_kind, kind, "{name}");
        let (names, twin) = read_twin(&rig_fixture("wav", &format!("{name}.csv")));
        assert_eq!(names, ["ch1", "ch2", "ch3"]);
        assert_eq!(columns.len(), 3, "{name}");
        for (c, (got, want)) in columns.iter().zip(&twin).enumerate() {
            assert_eq!(got.len(), 300, "{name} channel {c}");
            for (n, (g, w)) in got.iter().zip(want).enumerate() {
                assert_eq!(g.to_bits(), w.to_bits(), "{name} channel {c} frame {n}");
            }
        }
    }
}

#[test]
fn float64_keeps_more_than_float32_resolution() {
    // The f64 file is not the f32 one widened: the reader does not go through f32.
    let (_, wide) = read_all("scipy_f64.wav");
    let (_, narrow) = read_all("scipy_f32.wav");
    let differing = wide[0]
        .iter()
        .zip(&narrow[0])
        .filter(|(a, b)| a != b)
        .count();
    assert!(differing > 250, "{differing}");
    assert!(wide[0]
        .iter()
        .zip(&narrow[0])
        .all(|(a, b)| (a - b).abs() < 1e-7));
}
