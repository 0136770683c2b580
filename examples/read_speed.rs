//! Reading speed of each reader: `cargo run --release --example read_speed -- FILE...`
//! opens each file with the reader its extension names (as `spectral` does), reads every
//! channel to the end through `RecordSource::next_batch`, and prints the file's size, the
//! samples read and the median of 5 reads in MB/s (file size over wall time, page cache
//! warm). benches/compare/readers.py writes the files with each format's own writer.

use miso_records::{OpenOptions, RecordSource};
use std::path::Path;
use std::time::Instant;

/// Every sample of every channel, read once; the samples read.
fn drain(path: &Path) -> usize {
    let options = OpenOptions::default();
    let mut record: Box<dyn RecordSource> =
        miso_records::open(path, &options).expect("readable file");
    let all: Vec<usize> = (0..record.info().names.len()).collect();
    record.select(&all).expect("channels share a rate");
    let mut samples = 0;
    while let Some(pieces) = record.next_batch().expect("a valid file") {
        for piece in pieces {
            samples += piece.columns.iter().map(Vec::len).sum::<usize>();
        }
    }
    samples
}

fn main() {
    println!("file,bytes,samples,median_s,mb_per_s");
    for name in std::env::args().skip(1) {
        let path = Path::new(&name);
        let bytes = std::fs::metadata(path).expect("file exists").len();
        let mut times = Vec::new();
        let mut samples = 0;
        for _ in 0..5 {
            let start = Instant::now();
            samples = drain(path);
            times.push(start.elapsed().as_secs_f64());
        }
        times.sort_by(f64::total_cmp);
        let median = times[2];
        println!(
            "{name},{bytes},{samples},{median:.4},{:.0}",
            bytes as f64 / median / 1e6
        );
    }
}
