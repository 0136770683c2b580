//! Helpers shared by the spectral integration tests: the seeded generator, FIR filtering and a
//! naive complex matrix inverse (written independently of the library's own).
#![allow(dead_code)]
#![allow(clippy::needless_range_loop)] // the matrix helpers index as the formulas do

use miso_spectral::{Complex64, SpectralMatrix, WelchConfig};

/// The seeded generator of the tests (SplitMix64 with Box–Muller normals).
pub use miso_testkit::SplitMix as Rng;

/// The spectral matrix of `data` (one record per channel) at `fs` Hz: Welch with `nperseg`
/// and the default options.
pub fn matrix_of(fs: f64, data: &[Vec<f64>], nperseg: usize) -> SpectralMatrix {
    let channels: Vec<&[f64]> = data.iter().map(Vec::as_slice).collect();
    WelchConfig::new(fs, nperseg)
        .build()
        .unwrap()
        .spectral_matrix(&channels)
        .unwrap()
}

/// Causal FIR filter `y[n] = Σ_m h[m]·x[n − m]` (zero initial state).
pub fn fir(h: &[f64], x: &[f64]) -> Vec<f64> {
    (0..x.len())
        .map(|n| {
            h.iter()
                .enumerate()
                .filter(|(m, _)| *m <= n)
                .map(|(m, c)| c * x[n - m])
                .sum()
        })
        .collect()
}

/// Frequency response `H(f) = Σ_m h[m]·e^{−i2πfm/fs}` of an FIR filter.
pub fn fir_response(h: &[f64], f: f64, fs: f64) -> Complex64 {
    h.iter()
        .enumerate()
        .map(|(m, &c)| Complex64::from_polar(c, -2.0 * std::f64::consts::PI * f * m as f64 / fs))
        .sum()
}

pub fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + y).collect()
}

pub fn scaled(a: &[f64], s: f64) -> Vec<f64> {
    a.iter().map(|x| x * s).collect()
}

/// Inverse of a small complex matrix by the adjugate (cofactor expansion), `n ≤ 6`.
pub fn naive_inverse(m: &[Vec<Complex64>]) -> Vec<Vec<Complex64>> {
    let n = m.len();
    let det = determinant(m);
    let mut inverse = vec![vec![Complex64::new(0.0, 0.0); n]; n];
    for i in 0..n {
        for j in 0..n {
            let minor = minor(m, j, i);
            let sign = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
            inverse[i][j] = determinant(&minor) * sign / det;
        }
    }
    inverse
}

fn minor(m: &[Vec<Complex64>], row: usize, column: usize) -> Vec<Vec<Complex64>> {
    m.iter()
        .enumerate()
        .filter(|(r, _)| *r != row)
        .map(|(_, values)| {
            values
                .iter()
                .enumerate()
                .filter(|(c, _)| *c != column)
                .map(|(_, v)| *v)
                .collect()
        })
        .collect()
}

pub fn determinant(m: &[Vec<Complex64>]) -> Complex64 {
    match m.len() {
        0 => Complex64::new(1.0, 0.0),
        1 => m[0][0],
        n => (0..n)
            .map(|c| {
                let sign = if c % 2 == 0 { 1.0 } else { -1.0 };
                m[0][c] * determinant(&minor(m, 0, c)) * sign
            })
            .sum(),
    }
}

/// `f` run on a pool of its own of `threads` threads.
pub fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}
