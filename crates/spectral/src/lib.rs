//! Welch auto- and cross-spectra, Bendat–Piersol ordered conditioning and coherence
//! statistics for multiple-input / single-output (MISO) systems.
//!
//! The pieces, in the order data flows through them:
//!
//! 1. [`Window`]: scipy-compatible data windows.
//! 2. [`WelchConfig`] → [`Welch`]: parameters validated once into a plan (window, scaling,
//!    FFT plan); [`WelchAccumulator`] streams chunks of any size. Its
//!    [`state`](WelchAccumulator::state) is a [`WelchState`] that can be saved (JSON or the
//!    binary form [`WelchState::to_bytes`]), loaded and continued, and
//!    [`merge`](WelchAccumulator::merge) adds the estimate of another record.
//! 3. [`SpectralMatrix`]: the one-sided Hermitian matrix `G(f)` of all channels, identical to
//!    `scipy.signal.csd` for every pair.
//! 4. [`Miso`]: ordered conditioning of the inputs and the output; ordinary, partial and
//!    multiple coherence, conditioned FRFs, coherent output and noise spectra.
//! 5. [`Principal`]: principal (virtual) inputs, the eigen-decomposition of the input matrix
//!    ([`eigen`]), whose virtual coherences add up to the multiple coherence in any order.
//! 6. [`order`]: help with the conditioning order: [`order::auto_order`] by ordinary
//!    coherence, [`order::order_ranges`] over every order.
//!
//! ```
//! use miso_spectral::{Miso, WelchConfig};
//! // y = x1 + x2 + noise, with x2 partly made of x1.
//! // Seeded white noise in [-0.5, 0.5) (the workspace's test signals).
//! let mut lcg = miso_testkit::Lcg::new(1);
//! let mut noise = move || lcg.centred();
//! let x1: Vec<f64> = (0..8192).map(|_| noise()).collect();
//! let x2: Vec<f64> = x1.iter().map(|v| 0.5 * v + noise()).collect();
//! let y: Vec<f64> = x1.iter().zip(&x2).map(|(a, b)| a + b + 0.1 * noise()).collect();
//! let welch = WelchConfig::new(1.0, 256).build().unwrap();
//! let g = welch.spectral_matrix(&[&x1, &x2, &y]).unwrap();
//! let miso = Miso::analyse(&g, &[0, 1], 2).unwrap();
//! assert!(miso.multiple[10] > 0.95);
//! ```
//!
//! # Merged records
//!
//! Records estimated apart (in other processes, from saved states) merge into one estimate,
//! the segment-weighted mean of theirs: no segment spans two records, and
//!
//! ```text
//! G_ij(f) = c(f) · (Σ_records Σ_segments conj(X_i,s(f))·X_j,s(f)) / (Σ_records n_s)
//!         = Σ_records n_s,r · G_ij,r(f) / Σ_records n_s,r      (to rounding)
//! ```
//!
//! with `c(f)` the density or spectrum scale (see [`WelchConfig`]) and `n_s,r` the segments
//! of record `r`.
//! The sums are added in merge order, so the bits depend on the records and that order
//! alone, not on threads or chunking.
//!
//! ```
//! use miso_spectral::{WelchConfig, WelchState};
//! let welch = WelchConfig::new(100.0, 64).build().unwrap();
//! let a: Vec<f64> = (0..1000).map(|n| (0.3 * n as f64).sin()).collect();
//! let b: Vec<f64> = (0..700).map(|n| (0.3 * n as f64).cos()).collect();
//! let mut first = welch.accumulator(1).unwrap();
//! first.push_channels(&[&a]).unwrap();
//! // Saved by one process, loaded by another.
//! let mut second = welch.accumulator(1).unwrap();
//! second.push_channels(&[&b]).unwrap();
//! let bytes = second.state().to_bytes();
//! let loaded = WelchState::from_bytes(&bytes).unwrap().into_accumulator().unwrap();
//! first.merge(loaded).unwrap();
//! let g = first.finish().unwrap();
//! assert_eq!(g.segments(), 30 + 20);
//! ```
#![deny(missing_docs)]

mod cpu;
pub mod eigen;
mod error;
pub mod frf;
mod kernels;
mod miso;
pub mod order;
mod principal;
mod products;
pub mod state_file;
pub mod stats;
pub mod table;
mod welch;
pub mod window;

pub use cpu::simd_level;
pub use error::SpectralError;
pub use frf::{Estimator, Frf, FrfWarnings};
pub use miso::{Extent, Miso, MisoWarnings, DEGENERATE_RELATIVE, NO_POWER_RELATIVE};
pub use ndarray;
pub use num_complex::Complex64;
pub use principal::{
    principal_bin, InputScaling, Principal, PrincipalBin, PrincipalWarnings,
    EIGEN_DEGENERATE_RELATIVE,
};
pub use welch::{
    all_finite_parallel, columns_of_frames, first_non_finite, first_non_finite_in_frames,
    panel_segments, require_averages, Detrend, NonFinite, Scaling, SegmentTransform,
    SpectralMatrix, Welch, WelchAccumulator, WelchConfig, WelchSettings, WelchState, MAX_FFT_LEN,
    SAMPLE_RATE_TOLERANCE, STATE_FORMAT_VERSION, STATE_MAGIC,
};
pub use window::{Symmetry, Window};
