//! Which instruction set the per-bin arithmetic of the Welch sums and the conditioning runs
//! with on this CPU.

use crate::kernels::Kernels;

/// The instruction set the cross-spectral products and the conditioning use on this CPU
/// (their own vector kernels; faer picks its kernels by the same features), as they detect
/// it at run time: `"avx512f"`, `"avx2"` (with FMA) or `"portable"` (plain Rust, whatever
/// the target).
///
/// ```
/// assert!(["avx512f", "avx2", "portable"].contains(&miso_spectral::simd_level()));
/// ```
pub fn simd_level() -> &'static str {
    Kernels::detect().name()
}
