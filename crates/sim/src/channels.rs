//! The names of the simulator's channels, with their units, defined once: the columns that
//! `spectral simulate` writes and the channels `spectral reproduce` analyses. Each is the
//! [`Sample`](crate::Sample) field of the same name.

/// Time, s.
pub const TIME: &str = "time_s";
/// Frame vertical displacement Z0, m.
pub const FRAME_Z: &str = "frame_z_m";
/// Frame roll φ0, rad.
pub const FRAME_ROLL: &str = "frame_roll_rad";
/// Inertial force F_in, N.
pub const INERTIAL_FORCE: &str = "inertial_force_n";
/// Engine torque reaction M_t, N·m.
pub const ENGINE_TORQUE: &str = "engine_torque_nm";
/// Heat flux of the four mounts, W.
pub const HEAT_FLUX: &str = "heat_flux_w";
/// Powertrain bounce Z, m.
pub const BODY_Z: &str = "body_z_m";
/// Powertrain roll φ, rad.
pub const BODY_ROLL: &str = "body_roll_rad";
/// Heat amount: the mount work up to the end of the step, J.
pub const HEAT_ENERGY: &str = "heat_energy_j";

/// Engine speed, rpm (true speed; written for a run-up).
pub const ENGINE_SPEED: &str = "engine_speed_rpm";
/// Once-per-revolution tacho pulse, V (written for a run-up).
pub const TACHO: &str = "tacho_v";

/// The four excitations, in the paper's order (its inputs B, C, D, E).
pub const INPUTS: [&str; 4] = [FRAME_Z, FRAME_ROLL, INERTIAL_FORCE, ENGINE_TORQUE];

/// Deformation Δ_i of mounts 1 to 4, m.
pub const MOUNT_DEFORMATION: [&str; 4] = [
    "mount1_deformation_m",
    "mount2_deformation_m",
    "mount3_deformation_m",
    "mount4_deformation_m",
];
/// Force F_i of mounts 1 to 4, N.
pub const MOUNT_FORCE: [&str; 4] = [
    "mount1_force_n",
    "mount2_force_n",
    "mount3_force_n",
    "mount4_force_n",
];
/// Heat flux F_i·Δ'_i of mounts 1 to 4, W.
pub const MOUNT_HEAT_FLUX: [&str; 4] = [
    "mount1_heat_flux_w",
    "mount2_heat_flux_w",
    "mount3_heat_flux_w",
    "mount4_heat_flux_w",
];

/// The columns of `spectral simulate`: time, the four inputs, the heat flux; with `extra`,
/// then the body's bounce and roll, every mount's deformation, force and heat flux, and the
/// heat amount.
pub fn columns(extra: bool) -> Vec<&'static str> {
    columns_with(extra, false)
}

/// [`columns`], then, with `run_up`, the engine speed and the tacho.
pub fn columns_with(extra: bool, run_up: bool) -> Vec<&'static str> {
    let mut names = vec![TIME];
    names.extend(INPUTS);
    names.push(HEAT_FLUX);
    if extra {
        names.extend([BODY_Z, BODY_ROLL]);
        names.extend(MOUNT_DEFORMATION);
        names.extend(MOUNT_FORCE);
        names.extend(MOUNT_HEAT_FLUX);
        names.push(HEAT_ENERGY);
    }
    if run_up {
        names.extend([ENGINE_SPEED, TACHO]);
    }
    names
}
