//! Data shared by the benches.

/// Deterministic, roughly white samples (a 64-bit LCG from `seed`; no dependency), with the
/// last channel made to depend on the others, as an output does.
pub fn noise(channels: usize, rows: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut state = seed;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut data: Vec<Vec<f64>> = (0..channels)
        .map(|_| (0..rows).map(|_| next()).collect())
        .collect();
    for n in 0..rows {
        let sum: f64 = data[..channels - 1].iter().map(|c| c[n]).sum();
        data[channels - 1][n] += 0.5 * sum;
    }
    data
}
