//! Which instruction set the product stage of the Welch sums runs with on this CPU.

use crate::products::Isa;

/// The instruction set the cross-spectral products use on this CPU, as they detect it at run
/// time: `"avx512f"`, `"avx2"` or `"portable"` (plain Rust, whatever the target).
///
/// ```
/// assert!(["avx512f", "avx2", "portable"].contains(&miso_spectral::simd_level()));
/// ```
pub fn simd_level() -> &'static str {
    match Isa::detect() {
        Isa::Portable => "portable",
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => "avx2",
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => "avx512f",
    }
}
