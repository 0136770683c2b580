//! The channels of the study: the paper's four inputs and the responses analysed on them,
//! and the nonlinear frame-velocity inputs of the heat flux.

use miso_sim::channels;

/// The paper's letters of the four inputs (Fig. 9, Tables 6 and 7), in its order.
pub(super) const LETTERS: [&str; 4] = ["B", "C", "D", "E"];

/// Channels streamed into the spectral estimate: the four inputs, then the responses.
pub(super) const CHANNELS: [&str; 7] = [
    channels::FRAME_Z,
    channels::FRAME_ROLL,
    channels::INERTIAL_FORCE,
    channels::ENGINE_TORQUE,
    channels::HEAT_FLUX,
    channels::MOUNT_DEFORMATION[0],
    channels::MOUNT_FORCE[0],
];

/// The responses analysed, as channel index and a description.
pub(super) const RESPONSES: [(usize, &str); 3] = [
    (4, "heat flux P = Σ F_i·Δ'_i (eq. 12), the paper's output"),
    (5, "deformation Δ_1 of mount 1 (eq. 6), a linear response"),
    (6, "force F_1 of mount 1 (eq. 4 + 5), nearly linear"),
];

/// Channels of the nonlinear analysis of the heat flux, streamed into a second spectral
/// estimate: the frame-velocity terms from forward differences (the conditioning order of
/// that analysis: nonlinear terms first), the inertial force and torque, the heat flux, then
/// the same frame-velocity terms from central differences.
///
/// With `u_z = diff(frame_z_m)`, `u_φ = diff(frame_roll_rad)` (forward differences, the
/// frame velocity of each step) and `b_i` the mounts' lever arms: `u_z²`, `u_φ²` and
/// `Σ_i |u_z − b_i·u_φ|³`, the cube of the frame's velocity at each mount.
pub(super) const NONLINEAR_CHANNELS: [&str; 9] = [
    "frame_z_rate_sq",
    "frame_roll_rate_sq",
    "frame_rate_cube_sum",
    channels::INERTIAL_FORCE,
    channels::ENGINE_TORQUE,
    channels::HEAT_FLUX,
    "frame_z_rate_sq_central",
    "frame_roll_rate_sq_central",
    "frame_rate_cube_sum_central",
];

/// The nonlinear analysis's inputs (forward differences) in conditioning order, its output,
/// and the inputs with central differences.
pub(super) const NONLINEAR_INPUTS: [usize; 5] = [0, 1, 2, 3, 4];
pub(super) const NONLINEAR_OUTPUT: usize = 5;
pub(super) const NONLINEAR_CENTRAL_INPUTS: [usize; 5] = [6, 7, 8, 3, 4];

/// Definitions of the nonlinear inputs, as `spectral coherence --derive` writes them (the
/// cube with the lever arms of the run's parameters).
pub(super) fn nonlinear_definitions(b: &[f64; 4]) -> [String; 5] {
    let (z, roll) = (channels::FRAME_Z, channels::FRAME_ROLL);
    let cube = b
        .iter()
        .map(|b| {
            if *b < 0.0 {
                format!("abs(diff({z}) + {}*diff({roll}))^3", -b)
            } else {
                format!("abs(diff({z}) - {b}*diff({roll}))^3")
            }
        })
        .collect::<Vec<_>>()
        .join(" + ");
    [
        format!("diff({z})^2"),
        format!("diff({roll})^2"),
        cube,
        channels::INERTIAL_FORCE.to_string(),
        channels::ENGINE_TORQUE.to_string(),
    ]
}
