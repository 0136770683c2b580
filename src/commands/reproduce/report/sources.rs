//! What drives the heat: the report's section on the heat flux with the nonlinear
//! frame-velocity inputs.

use super::ReportInputs;
use crate::commands::reproduce::channels::{NONLINEAR_CHANNELS, NONLINEAR_INPUTS};
use crate::commands::reproduce::text::percent;
use std::fmt::Write as _;

/// The report's section on the heat flux with the nonlinear frame-velocity inputs.
pub(super) fn markdown(c: &ReportInputs<'_>) -> String {
    [inputs(c), derivative(c), shares(c), per_run(c)].concat()
}

/// The heading, why nonlinear inputs, and the table of their definitions.
fn inputs(c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let p = c.params;
    let fs = 1.0 / p.simulation.dt_s;
    let b = p.mounts.b_m;
    let sum_b: f64 = b.iter().sum();
    let sum_b2: f64 = b.iter().map(|b| b * b).sum();
    let d = c.definitions;
    let _ = writeln!(
        s,
        "## What drives the heat: the heat flux on nonlinear frame-velocity inputs\n"
    );
    let _ = writeln!(
        s,
        "The heat flux is not linear in any excitation, so Tables 6/7 cannot say which one \
         drives it; conditioning on inputs that are the right *functions* of the excitations \
         can. The damping power of mount i is k1·Δ'_i² + k2·|Δ'_i|³ (eq. 5 times Δ'_i), and \
         the body cannot follow the {:.0} Hz frame input, so the deformation rate \
         Δ'_i = Z' − Z0' − b_i(φ' − φ0') is nearly the frame's velocity at the mount, \
         −(Z0' − b_i·φ0'). With u_z = diff(frame_z_m) and u_φ = diff(frame_roll_rad), the \
         inputs, in the conditioning order (nonlinear terms first, then the two other \
         excitations as they are; the method and the order are explained in \
         docs/reverse-path.md in the miso repository):\n",
        fs
    );
    let _ = writeln!(
        s,
        "| # | input | definition (`spectral coherence --derive`) | what it stands for |"
    );
    let _ = writeln!(s, "|---|---|---|---|");
    let meaning = [
        format!(
            "vertical frame velocity squared; Σ_i b_i = {sum_b} here, so Σ_i (u_z − b_i·u_φ)² = 4·u_z² + {sum_b2:.2}·u_φ² \
             exactly: the k1 part of the heat is a sum of this input and the next"
        ),
        "roll frame velocity squared".to_string(),
        format!(
            "the k2 part: the cube of the frame's velocity at each mount (b = {b:?} m); after the squares it takes \
             only what they do not explain"
        ),
        "D, second-order inertial force, linear".to_string(),
        "E, engine torque reaction, linear".to_string(),
    ];
    for (i, &channel) in NONLINEAR_INPUTS.iter().enumerate() {
        let _ = writeln!(
            s,
            "| {} | `{}` | `{}` | {} |",
            i + 1,
            NONLINEAR_CHANNELS[channel],
            d[i],
            meaning[i]
        );
    }
    let _ = writeln!(
        s,
        "\nThe cube is of the frame's velocity at the mount, not of the mount's deformation rate Δ'_i: an input built from the \
         frame excitation alone keeps the attribution to the excitations, while Δ'_i also holds the body's response to D and E.\n"
    );
    s
}

/// Forward against central differences: the definition of the derivative matters.
fn derivative(c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let fs = 1.0 / c.params.simulation.dt_s;
    let central_text: Vec<String> = c
        .sources
        .iter()
        .map(|source| {
            let m = source.central_multiple;
            format!(
                "{:.3} in the band mean ({:.3}–{:.3}) on {} mounts",
                m.1, m.0, m.2, c.runs[source.run].name
            )
        })
        .collect();
    let _ = writeln!(
        s,
        "**The derivative.** u_z and u_φ are *forward* differences: diff(x)[k] = (x[k+1] − x[k])·fs with fs = {fs} Hz, the \
         last sample repeating the last difference. This is exactly the frame velocity the model applies during step k: the \
         frame displacement is drawn at every step and linear in between (see docs/model.md in the miso repository), so the \
         forward difference at k is the velocity of the step from t_k to t_(k+1). A *central* difference, (x[k+1] − x[k−1])·fs/2 \
         (numpy.gradient; `gradient()` of `--derive`), is the mean of two independent steps' velocities, and its square is \
         neither step's square: with the same three terms from central differences the multiple coherence of this run is {}. \
         The definition of the derivative is part of the result.\n",
        central_text.join(" and ")
    );
    s
}

/// The table of every input's share of the heat-flux power, per run.
fn shares(c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Shares: each input's coherent output spectrum |L_iy|²·G_ii·(i−1)! and the noise spectrum G_yy·5!, integrated over \
         every bin above 0 Hz, as fractions of the heat-flux spectrum integrated so (the heat flux's variance); at every bin \
         they add up to the heat-flux spectrum, so the shares with the noise add up to 1.\n"
    );
    let mut header = String::from("| input |");
    let mut rule = String::from("|---|");
    for source in c.sources {
        let name = c.runs[source.run].name;
        let _ = write!(
            header,
            " {name}: share | {name}: share, central differences |"
        );
        rule.push_str("---:|---:|");
    }
    let _ = writeln!(s, "{header}\n{rule}");
    for (i, &channel) in NONLINEAR_INPUTS.iter().enumerate() {
        let mut line = format!("| {} `{}` |", i + 1, NONLINEAR_CHANNELS[channel]);
        for source in c.sources {
            let _ = write!(
                line,
                " {} | {} |",
                percent(source.shares[i]),
                percent(source.central_shares[i])
            );
        }
        let _ = writeln!(s, "{line}");
    }
    let mut line = String::from("| noise (not explained) |");
    for source in c.sources {
        let _ = write!(
            line,
            " {} | {} |",
            percent(source.noise_share),
            percent(source.central_noise_share)
        );
    }
    let _ = writeln!(s, "{line}");
    let mut line = String::from("| multiple coherence min / mean / max |");
    for source in c.sources {
        let (m, k) = (source.multiple, source.central_multiple);
        let _ = write!(
            line,
            " {:.4} / {:.4} / {:.4} | {:.4} / {:.4} / {:.4} |",
            m.0, m.1, m.2, k.0, k.1, k.2
        );
    }
    let _ = writeln!(s, "{line}\n");
    s
}

/// What drives the heat on each run, and the same analysis as a command.
fn per_run(c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let d = c.definitions;
    let n_d = c.cases.first().map_or(f64::NAN, |case| case.n_d);
    for source in c.sources {
        let run = &c.runs[source.run];
        let sh = &source.shares;
        let under = |x: f64| {
            if x < 0.01 {
                format!("{} (under 1 %)", percent(x))
            } else {
                percent(x)
            }
        };
        let _ = writeln!(
            s,
            "**What drives the heat, {} mounts.** The frame's vertical and roll velocities, through the damping, supply {} \
             and {} of the heat-flux power, and their cubic term at the mounts a further {} (the squares, ordered first, also take \
             the part of the cubic term that goes with them): {} from the frame velocity in all. The inertial force supplies {} \
             and the torque {}: the share that an input unrelated to the heat flux gets by chance is about the noise share \
             divided by n_d = {:.1}, here {}, so neither supplies anything measurable. The five inputs leave {} unexplained, \
             which includes the elastic work Σ(c1Δ_i + c2Δ_i² + c3Δ_i³)·Δ'_i that none of them represents. The multiple \
             coherence is {:.4}–{:.4} over the bins (mean {:.4}), against {:.4} (mean) with central differences.\n",
            run.name,
            percent(sh[0]),
            percent(sh[1]),
            percent(sh[2]),
            percent(sh[0] + sh[1] + sh[2]),
            under(sh[3]),
            under(sh[4]),
            n_d,
            percent(source.noise_share / n_d),
            percent(source.noise_share),
            source.multiple.0,
            source.multiple.2,
            source.multiple.1,
            source.central_multiple.1
        );
        let _ = writeln!(
            s,
            "![coherent output spectra, {0} mounts](sources_heat_flux_{0}.svg)\n",
            run.name
        );
    }
    let _ = writeln!(
        s,
        "Per-bin values: `sources_heat_flux_<mounts>.csv`; the shares and multiple coherences: `sources_heat_flux_shares.csv`. \
         The same analysis of a recording: `spectral coherence FILE --derive 'frame_z_rate_sq={}' --derive \
         'frame_roll_rate_sq={}' --derive 'frame_rate_cube_sum={}' --inputs frame_z_rate_sq,frame_roll_rate_sq,\
         frame_rate_cube_sum,inertial_force_n,engine_torque_nm --output heat_flux_w`.\n",
        d[0], d[1], d[2]
    );
    s
}
