//! What drives the heat: the heat flux analysed on the nonlinear frame-velocity inputs, and
//! its CSV files.

use super::channels::{
    NONLINEAR_CENTRAL_INPUTS, NONLINEAR_CHANNELS, NONLINEAR_INPUTS, NONLINEAR_OUTPUT,
};
use super::simulation::Run;
use super::tables::finite_range;
use crate::render::analysis::Analysis;
use crate::render::output::push_float;
use anyhow::{Context, Result};
use miso_spectral::Miso;
use std::fmt::Write as _;
use std::io::Write;
use std::sync::Arc;

/// The heat flux analysed on the nonlinear frame-velocity inputs of one run.
pub(super) struct Sources {
    pub(super) run: usize,
    /// Inputs from forward differences, in the order of [`NONLINEAR_INPUTS`].
    pub(super) forward: Miso,
    /// The same with central differences ([`NONLINEAR_CENTRAL_INPUTS`]).
    pub(super) central: Miso,
    /// Per input: its coherent output spectrum integrated over the band, as a fraction of
    /// the output spectrum integrated over the band.
    pub(super) shares: Vec<f64>,
    /// The noise spectrum's fraction, likewise.
    pub(super) noise_share: f64,
    /// Min, mean and max of the multiple coherence over the band (forward differences).
    pub(super) multiple: (f64, f64, f64),
    /// The same with central differences.
    pub(super) central_multiple: (f64, f64, f64),
    /// The shares of the inputs and of the noise with central differences.
    pub(super) central_shares: Vec<f64>,
    pub(super) central_noise_share: f64,
    /// What the two conditionings flagged.
    pub(super) warnings: Vec<String>,
}

/// Min, mean and max of the finite values of `values` at bins `from..`.
pub(super) fn band_stats(values: &[f64], from: usize) -> (f64, f64, f64) {
    let (lo, hi, n) = finite_range(values, from);
    let sum: f64 = values[from..].iter().filter(|v| v.is_finite()).sum();
    (lo, if n == 0 { f64::NAN } else { sum / n as f64 }, hi)
}

/// `spectra` integrated over the bins `from..` as fractions of `total` integrated so
/// (equal bin widths: sums).
pub(super) fn band_shares(spectra: &[Vec<f64>], total: &[f64], from: usize) -> Vec<f64> {
    let total: f64 = total[from..].iter().sum();
    spectra
        .iter()
        .map(|spectrum| spectrum[from..].iter().sum::<f64>() / total)
        .collect()
}

/// The heat flux on the nonlinear inputs: conditioning order [`NONLINEAR_INPUTS`] (the
/// frame-velocity terms first, then the inertial force and the torque), and the same with
/// central differences. The band is every bin above 0 Hz, as for Tables 6 and 7.
pub(super) fn analyse_sources(r: usize, run: &Run) -> Result<Sources> {
    let forward = Miso::analyse(&run.nonlinear, &NONLINEAR_INPUTS, NONLINEAR_OUTPUT)
        .with_context(|| format!("{} run, nonlinear inputs", run.name))?;
    let central = Miso::analyse(&run.nonlinear, &NONLINEAR_CENTRAL_INPUTS, NONLINEAR_OUTPUT)
        .with_context(|| format!("{} run, nonlinear inputs (central differences)", run.name))?;
    // What the conditioning flagged, in the words of `spectral coherence`.
    let flagged = |miso: Miso, inputs: &[usize]| {
        let analysis = Analysis {
            input_names: inputs
                .iter()
                .map(|&i| NONLINEAR_CHANNELS[i].to_string())
                .collect(),
            output_name: NONLINEAR_CHANNELS[NONLINEAR_OUTPUT].to_string(),
            matrix: Arc::clone(&run.nonlinear),
            miso,
            record_warnings: Vec::new(),
            input_channels: inputs.to_vec(),
            auto_order: false,
            order_ranges: None,
            principal: None,
            derived: Vec::new(),
        };
        let lines = crate::render::report::warning_lines(&analysis);
        (analysis.miso, lines)
    };
    let (forward, mut warnings) = flagged(forward, &NONLINEAR_INPUTS);
    let (central, central_warnings) = flagged(central, &NONLINEAR_CENTRAL_INPUTS);
    warnings.extend(
        central_warnings
            .into_iter()
            .map(|line| format!("{line} (central differences)")),
    );
    let shares = band_shares(&forward.coherent_output_psd, &forward.output_psd, 1);
    let noise_share = band_shares(
        std::slice::from_ref(&forward.noise_psd),
        &forward.output_psd,
        1,
    )[0];
    let central_shares = band_shares(&central.coherent_output_psd, &central.output_psd, 1);
    let central_noise_share = band_shares(
        std::slice::from_ref(&central.noise_psd),
        &central.output_psd,
        1,
    )[0];
    Ok(Sources {
        run: r,
        multiple: band_stats(&forward.multiple, 1),
        central_multiple: band_stats(&central.multiple, 1),
        forward,
        central,
        shares,
        noise_share,
        central_shares,
        central_noise_share,
        warnings,
    })
}

/// Per-bin values of the nonlinear analysis: the output spectrum, each input's coherent
/// output spectrum, the noise spectrum, and the multiple coherence with forward and with
/// central differences.
pub(super) fn write_sources_csv(sources: &Sources, w: &mut dyn Write) -> Result<()> {
    let miso = &sources.forward;
    let mut header = String::from("frequency_hz,output_psd");
    for &i in &NONLINEAR_INPUTS {
        let _ = write!(header, ",coherent_output_psd_{}", NONLINEAR_CHANNELS[i]);
    }
    header.push_str(",noise_psd,multiple,multiple_central");
    writeln!(w, "{header}")?;
    for k in 0..miso.frequencies.len() {
        let mut line = String::new();
        push_float(&mut line, miso.frequencies[k]);
        for value in std::iter::once(miso.output_psd[k])
            .chain(miso.coherent_output_psd.iter().map(|c| c[k]))
            .chain([
                miso.noise_psd[k],
                miso.multiple[k],
                sources.central.multiple[k],
            ])
        {
            line.push(',');
            push_float(&mut line, value);
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}

/// The band-integrated shares of every run: one row per input and one for the noise.
pub(super) fn write_shares_csv(
    runs: &[Run],
    sources: &[Sources],
    definitions: &[String; 5],
    w: &mut dyn Write,
) -> Result<()> {
    writeln!(
        w,
        "mounts,input,definition,share,share_central,multiple_min,multiple_mean,multiple_max,\
         multiple_central_min,multiple_central_mean,multiple_central_max"
    )?;
    for source in sources {
        let name = runs[source.run].name;
        let rows = NONLINEAR_INPUTS
            .iter()
            .enumerate()
            .map(|(i, &channel)| {
                (
                    NONLINEAR_CHANNELS[channel],
                    definitions[i].as_str(),
                    source.shares[i],
                    source.central_shares[i],
                )
            })
            .chain(std::iter::once((
                "noise",
                "not explained by the inputs",
                source.noise_share,
                source.central_noise_share,
            )));
        for (input, definition, share, central) in rows {
            let mut line = format!("{name},{input},\"{definition}\"");
            let (m, c) = (source.multiple, source.central_multiple);
            for value in [share, central, m.0, m.1, m.2, c.0, c.1, c.2] {
                line.push(',');
                push_float(&mut line, value);
            }
            writeln!(w, "{line}")?;
        }
    }
    Ok(())
}
