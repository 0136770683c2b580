//! The paper's Table 5 and the energies quoted with Fig. 5, and its Tables 6 and 7.

/// Classic mounts, heat amount at 52 s, J (text with Fig. 5).
pub(super) const CLASSIC_ENERGY_J: f64 = 4.85e8;
/// Hydraulic mounts, heat amount at 52 s, J.
pub(super) const HYDRAULIC_ENERGY_J: f64 = 2.37e10;
/// Classic mounts, "effective value of heat flux", W (Table 5).
pub(super) const CLASSIC_EFFECTIVE_W: f64 = 8.261e6;
/// Hydraulic mounts, "effective value of heat flux", W (Table 5).
pub(super) const HYDRAULIC_EFFECTIVE_W: f64 = 3.639e8;
/// Table 6 (mechanical mounts): min and max partial coherence of B, C, D, E.
pub(super) const TABLE6: [(f64, f64); 4] =
    [(0.308, 0.843), (0.230, 0.869), (0.661, 1.0), (0.541, 0.956)];
/// Table 7 (hydraulic mounts).
pub(super) const TABLE7: [(f64, f64); 4] =
    [(0.252, 0.741), (0.216, 0.897), (0.721, 1.0), (0.600, 0.839)];
