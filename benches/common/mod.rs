//! Data shared by the benches.

/// Deterministic, roughly white samples ([`miso_testkit::noise`] from `seed`), with the last
/// channel made to depend on the others, as an output does.
pub fn noise(channels: usize, rows: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut data = miso_testkit::noise(channels, rows, seed);
    for n in 0..rows {
        let sum: f64 = data[..channels - 1].iter().map(|c| c[n]).sum();
        data[channels - 1][n] += 0.5 * sum;
    }
    data
}
