//! CSV parsing throughput in MB/s: the streaming reader (`CsvStream`, parse only), on a
//! 6-column file like the reference workload
//! (time + 4 inputs + output, 9 significant digits without an exponent, as the compare
//! script's `%.9g` writes them), on one thread and on all; and the same file with the
//! values at full precision (the shortest round trip, 16 and 17 digits, as pandas'
//! `to_csv()` and Python's `repr` write doubles).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use std::io::Write;

const ROWS: usize = 262_144;

/// How the five signal columns are written.
#[derive(Clone, Copy)]
enum Digits {
    /// Rounded to 9 significant digits, then written shortest: `-1.23456789`.
    Nine,
    /// Every digit of the double, shortest round trip: `-1.2345678901234567`.
    Full,
}

fn write_workload(path: &std::path::Path, digits: Digits) -> u64 {
    let mut out = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    writeln!(out, "time_s,frame_z,roll,force,torque,heat_flux").unwrap();
    let mut lcg = miso_testkit::Lcg::new(7);
    let mut next = move || lcg.uniform() * 4.0 - 2.0;
    for n in 0..ROWS {
        write!(out, "{}", n as f64 / 10_000.0).unwrap();
        for _ in 0..5 {
            match digits {
                Digits::Nine => {
                    let rounded: f64 = format!("{:.8e}", next()).parse().unwrap();
                    write!(out, ",{rounded}").unwrap();
                }
                // `{:?}` writes an exponent for small magnitudes, as `repr` does.
                Digits::Full => write!(out, ",{:?}", next()).unwrap(),
            }
        }
        writeln!(out).unwrap();
    }
    out.flush().unwrap();
    drop(out);
    std::fs::metadata(path).unwrap().len()
}

fn stream_rows(path: &std::path::Path) -> usize {
    let mut stream = miso_records::CsvStream::open(path).unwrap();
    let mut rows = 0;
    while let Some(pieces) = stream.next_batch().unwrap() {
        rows += pieces.iter().map(|p| p.rows()).sum::<usize>();
    }
    rows
}

fn csv_parsing(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let available = std::thread::available_parallelism().map_or(1, |n| n.get());
    for (name, digits) in [("csv", Digits::Nine), ("csv_full_precision", Digits::Full)] {
        let path = dir.path().join(format!("{name}.csv"));
        let bytes = write_workload(&path, digits);
        let mut group = c.benchmark_group(name);
        group.sample_size(20);
        group.throughput(Throughput::Bytes(bytes));
        for threads in [1, available] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            group.bench_function(BenchmarkId::new("stream", threads), |b| {
                b.iter(|| pool.install(|| black_box(stream_rows(&path))))
            });
        }
        group.finish();
    }
}

criterion_group!(benches, csv_parsing);
criterion_main!(benches);
