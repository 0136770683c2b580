//! Model parameters: the paper's Tables 1-4 and the assumptions it leaves open.
//!
//! The canonical file is `data/fap1314.toml` in the repository; every key is required and
//! unknown keys are rejected (`deny_unknown_fields`), so a typo is an error naming the key.

use crate::SimError;
use serde::Deserialize;

/// All parameters of the model, one field per table of `data/fap1314.toml`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Table 1 rows that the 2-DOF model does not use.
    pub vehicle: Vehicle,
    /// Powertrain mass and roll inertia (Table 1).
    pub powertrain: Powertrain,
    /// Mount coordinates (Table 2).
    pub mounts: MountPositions,
    /// Elastic characteristic of every mount (Table 3, eq. 4).
    pub stiffness: Stiffness,
    /// Damping characteristics (Table 4, eq. 5).
    pub damping: Damping,
    /// Engine torque (eq. 10) and second-order inertial force (eq. 8, 9).
    pub engine: Engine,
    /// Frame excitations (eq. 11 and the roll excitation).
    pub excitation: Excitation,
    /// Time step, number of steps and which mounts are hydraulic.
    pub simulation: Simulation,
}

/// Table 1 values outside the 2-DOF bounce/roll model (kept for completeness).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// Maximum engine power, kW.
    pub max_engine_power_kw: f64,
    /// Maximum engine speed, rpm.
    pub max_engine_speed_rpm: f64,
    /// Vehicle mass, kg.
    pub vehicle_mass_kg: f64,
    /// Pitch moment of inertia I_y of the powertrain, kg·m².
    pub pitch_inertia_kg_m2: f64,
    /// Yaw moment of inertia I_z of the powertrain, kg·m².
    pub yaw_inertia_kg_m2: f64,
}

/// Rigid powertrain (Table 1).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Powertrain {
    /// Mass M of the powertrain, kg (eq. 2).
    pub mass_kg: f64,
    /// Roll moment of inertia I_x, kg·m² (eq. 3).
    pub roll_inertia_kg_m2: f64,
}

/// Mount coordinates (a_i, b_i, c_i) relative to the centre of gravity (Table 2).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountPositions {
    /// Longitudinal coordinates a_i, m (unused by the 2-DOF model).
    pub a_m: [f64; 4],
    /// Lateral coordinates b_i, m: the roll lever arms of eq. 6/7.
    pub b_m: [f64; 4],
    /// Vertical coordinates c_i, m (unused by the 2-DOF model).
    pub c_m: [f64; 4],
}

/// Elastic force `F_c = c1·Δ + c2·Δ² + c3·Δ³` (eq. 4, Table 3), the same for every mount.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stiffness {
    /// Linear stiffness c1, N/m.
    pub c1_n_per_m: f64,
    /// Quadratic stiffness c2, N/m².
    pub c2_n_per_m2: f64,
    /// Cubic stiffness c3, N/m³.
    pub c3_n_per_m3: f64,
}

/// Damping of both mount types (Table 4).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Damping {
    /// Classic (rubber-metal) mounts.
    pub classic: DampingCoefficients,
    /// Hydraulic mounts.
    pub hydraulic: DampingCoefficients,
}

/// Damping force `F_a = k1·Δ' + k2·Δ'²·sign(Δ')` (eq. 5).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DampingCoefficients {
    /// Linear damping k1, N·s/m.
    pub k1_n_s_per_m: f64,
    /// Quadratic damping k2, N·s²/m².
    pub k2_n_s2_per_m2: f64,
}

/// Engine excitations: torque reaction (eq. 10) and 2nd-order inertial force (eq. 8, 9).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Engine {
    /// Engine torque M_e, N·m.
    pub torque_nm: f64,
    /// Final drive ratio i_0.
    pub final_drive_ratio: f64,
    /// Gearbox ratio i_m.
    pub gearbox_ratio: f64,
    /// Constant factor of eq. 10 (0.95).
    pub torque_base_factor: f64,
    /// Factor of the uniform random number in eq. 10 (0.1).
    pub torque_random_factor: f64,
    /// Engine speed, rpm (ω = 2π·rpm/60 in eq. 8).
    pub speed_rpm: f64,
    /// Reduced mass of the piston group m_r, kg.
    pub reduced_mass_kg: f64,
    /// Crank radius r, m.
    pub crank_radius_m: f64,
    /// Crank ratio λ = r/l.
    pub crank_ratio: f64,
    /// Attack point (a_E, b_E, c_E) of the inertial force relative to the CG, m (eq. 9).
    pub attack_point_m: [f64; 3],
    /// Tilt γ of the inertial force from the vertical, rad (eq. 9).
    pub gamma_rad: f64,
}

/// Frame excitations.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Excitation {
    /// Amplitude of `Z0 = A·(rnd − 0.5)`, m (eq. 11: 0.01 m).
    pub frame_z_amplitude_m: f64,
    /// Amplitude of `φ0 = A·(rnd' − 0.5)`, rad (assumed).
    pub frame_roll_amplitude_rad: f64,
}

/// Integration settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
    /// RK4 time step, s. The heat scales roughly as dt⁻² (the frame velocity is a finite
    /// difference of white noise).
    pub dt_s: f64,
    /// Number of RK4 steps.
    pub steps: u64,
    /// Mounts (1-4) that are hydraulic in the hydraulic variant.
    pub hydraulic_mounts: Vec<u8>,
}

/// The parameter file shipped with the repository (`data/fap1314.toml`).
pub const DEFAULT_TOML: &str = include_str!("../../../data/fap1314.toml");

impl Params {
    /// Parse and validate parameters from TOML text.
    ///
    /// A missing or unknown key, a wrong type or a physically meaningless value is an error
    /// whose message names the key (and the line, for syntax and key errors).
    pub fn from_toml_str(text: &str) -> Result<Self, SimError> {
        let params: Params = toml::from_str(text).map_err(|err| {
            let line = err
                .span()
                .map(|span| 1 + text[..span.start.min(text.len())].matches('\n').count());
            let message = err.message().trim().to_string();
            SimError::Parse { message, line }
        })?;
        params.validate()?;
        Ok(params)
    }

    /// The parameters of `data/fap1314.toml` (the paper's tables and the assumptions).
    pub fn fap1314() -> Self {
        Self::from_toml_str(DEFAULT_TOML).expect("the built-in parameter file is valid")
    }

    /// Check every value the model uses for range and finiteness.
    pub fn validate(&self) -> Result<(), SimError> {
        fn positive(name: &str, value: f64) -> Result<(), SimError> {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(SimError::invalid(
                    name,
                    format!("must be positive, got {value}"),
                ))
            }
        }
        fn non_negative(name: &str, value: f64) -> Result<(), SimError> {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(SimError::invalid(
                    name,
                    format!("must be finite and >= 0, got {value}"),
                ))
            }
        }
        fn finite(name: &str, value: f64) -> Result<(), SimError> {
            if value.is_finite() {
                Ok(())
            } else {
                Err(SimError::invalid(
                    name,
                    format!("must be finite, got {value}"),
                ))
            }
        }
        positive("powertrain.mass_kg", self.powertrain.mass_kg)?;
        positive(
            "powertrain.roll_inertia_kg_m2",
            self.powertrain.roll_inertia_kg_m2,
        )?;
        for (name, values) in [
            ("mounts.a_m", &self.mounts.a_m),
            ("mounts.b_m", &self.mounts.b_m),
            ("mounts.c_m", &self.mounts.c_m),
        ] {
            for &value in values {
                finite(name, value)?;
            }
        }
        positive("stiffness.c1_n_per_m", self.stiffness.c1_n_per_m)?;
        finite("stiffness.c2_n_per_m2", self.stiffness.c2_n_per_m2)?;
        finite("stiffness.c3_n_per_m3", self.stiffness.c3_n_per_m3)?;
        for (name, damping) in [
            ("damping.classic", &self.damping.classic),
            ("damping.hydraulic", &self.damping.hydraulic),
        ] {
            non_negative(&format!("{name}.k1_n_s_per_m"), damping.k1_n_s_per_m)?;
            non_negative(&format!("{name}.k2_n_s2_per_m2"), damping.k2_n_s2_per_m2)?;
        }
        let engine = &self.engine;
        finite("engine.torque_nm", engine.torque_nm)?;
        finite("engine.final_drive_ratio", engine.final_drive_ratio)?;
        finite("engine.gearbox_ratio", engine.gearbox_ratio)?;
        finite("engine.torque_base_factor", engine.torque_base_factor)?;
        finite("engine.torque_random_factor", engine.torque_random_factor)?;
        non_negative("engine.speed_rpm", engine.speed_rpm)?;
        non_negative("engine.reduced_mass_kg", engine.reduced_mass_kg)?;
        non_negative("engine.crank_radius_m", engine.crank_radius_m)?;
        non_negative("engine.crank_ratio", engine.crank_ratio)?;
        for &value in &engine.attack_point_m {
            finite("engine.attack_point_m", value)?;
        }
        finite("engine.gamma_rad", engine.gamma_rad)?;
        non_negative(
            "excitation.frame_z_amplitude_m",
            self.excitation.frame_z_amplitude_m,
        )?;
        non_negative(
            "excitation.frame_roll_amplitude_rad",
            self.excitation.frame_roll_amplitude_rad,
        )?;
        check_dt(self.simulation.dt_s, "simulation.dt_s")?;
        check_steps(self.simulation.steps, "simulation.steps")?;
        mount_mask(
            &self.simulation.hydraulic_mounts,
            "simulation.hydraulic_mounts",
        )?;
        Ok(())
    }
}

/// Mount type: which row of Table 4 a mount's damping comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MountKind {
    /// Rubber-metal mount (Table 4, "mechanical").
    Classic,
    /// Hydraulic mount (Table 4, "hydraulic").
    Hydraulic,
}

/// Mount types from a list of hydraulic mounts (numbers 1-4); the others are classic.
///
/// `name` names the option or key in the error of an out-of-range or repeated number.
pub fn mount_mask(hydraulic: &[u8], name: &str) -> Result<[MountKind; 4], SimError> {
    let mut mounts = [MountKind::Classic; 4];
    for &number in hydraulic {
        if !(1..=4).contains(&number) {
            return Err(SimError::invalid(
                name,
                format!("mount numbers are 1 to 4, got {number}"),
            ));
        }
        let slot = &mut mounts[usize::from(number - 1)];
        if *slot == MountKind::Hydraulic {
            return Err(SimError::invalid(
                name,
                format!("mount {number} is listed twice"),
            ));
        }
        *slot = MountKind::Hydraulic;
    }
    Ok(mounts)
}

pub(crate) fn check_dt(dt_s: f64, name: &str) -> Result<(), SimError> {
    if dt_s.is_finite() && dt_s > 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(
            name,
            format!("the time step must be positive, got {dt_s}"),
        ))
    }
}

pub(crate) fn check_steps(steps: u64, name: &str) -> Result<(), SimError> {
    if steps == 0 {
        Err(SimError::invalid(
            name,
            "the number of steps must be at least 1",
        ))
    } else {
        Ok(())
    }
}
