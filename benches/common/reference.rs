//! The reference workload and its kernel (cross-spectral matrix + ordered
//! conditioning, data in memory), shared by the `welch` bench and the `thread_ratio` example.
//!
//! The includer declares `mod common;` (for [`noise`](super::common::noise)) at its root.

use miso_spectral::{Miso, WelchConfig};

/// Rows of the generated workload.
pub const ROWS: usize = 524_288;
/// Segment length of the reference analysis.
pub const NPERSEG: usize = 8192;
/// Seed of the generated workload (and of the other bench data).
pub const SEED: u64 = 0x2545_f491_4f6c_dd1d;

/// The reference workload: inputs then output, without the time column.
///
/// `MISO_REFERENCE_CSV=path` reads it from that CSV (the compare script passes the workload it
/// generated); otherwise `ROWS × 5` samples are made here.
pub fn reference() -> Vec<Vec<f64>> {
    match std::env::var_os("MISO_REFERENCE_CSV") {
        Some(path) => {
            let mut stream =
                miso_records::CsvStream::open(std::path::Path::new(&path)).expect("reference CSV");
            let time = stream.info().time_column();
            let mut columns = vec![Vec::new(); stream.names().len()];
            while let Some(pieces) = stream.next_batch().expect("reference CSV") {
                for piece in pieces {
                    for (column, part) in columns.iter_mut().zip(&piece.columns) {
                        column.extend_from_slice(part);
                    }
                }
            }
            columns
                .into_iter()
                .enumerate()
                .filter(|&(c, _)| Some(c) != time)
                .map(|(_, column)| column)
                .collect()
        }
        None => super::common::noise(5, ROWS, SEED),
    }
}

/// The kernel: the plan, the matrix of all channels, and the conditioning of the inputs (all
/// channels but the last, in order) against the last.
pub fn kernel(data: &[Vec<f64>]) -> Miso {
    let welch = WelchConfig::new(10_000.0, NPERSEG)
        .overlap_fraction(0.5)
        .build()
        .unwrap();
    let channels: Vec<&[f64]> = data.iter().map(Vec::as_slice).collect();
    let g = welch.spectral_matrix(&channels).unwrap();
    let q = data.len() - 1;
    let order: Vec<usize> = (0..q).collect();
    Miso::analyse(&g, &order, q).unwrap()
}
