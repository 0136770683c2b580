//! Coherence against frequency, and the contributions of the sources to the output.

use super::*;

/// Options of a coherence plot.
#[derive(Debug, Clone, Default)]
pub struct CoherenceOptions {
    /// Logarithmic frequency axis (the DC bin is left out).
    pub log_frequency: bool,
    /// Title prefix, e.g. the file or the case analysed.
    pub title: Option<String>,
    /// A significance level of the ordinary coherence to draw as a dashed line, and its
    /// legend text.
    pub significance: Option<(f64, String)>,
}

/// Ordinary, partial and multiple coherence against frequency, SVG (or PNG by extension).
///
/// Two panels: the ordinary coherence of every input with the output, then the ordered
/// partial coherences with the multiple coherence.
pub fn coherence_plot(path: &Path, analysis: &Analysis, log_frequency: bool) -> Result<()> {
    coherence_plot_with(
        path,
        analysis,
        &CoherenceOptions {
            log_frequency,
            ..CoherenceOptions::default()
        },
    )
}

/// [`coherence_plot`] with a title and a significance level.
pub fn coherence_plot_with(
    path: &Path,
    analysis: &Analysis,
    options: &CoherenceOptions,
) -> Result<()> {
    let miso = &analysis.miso;
    let frequencies = &miso.frequencies;
    let points = |values: &[f64]| -> Vec<(f64, f64)> {
        frequencies
            .iter()
            .copied()
            .zip(values.iter().copied())
            .collect()
    };
    let nyquist = frequencies.last().copied().unwrap_or(1.0);
    let lowest = if options.log_frequency {
        frequencies.get(1).copied().unwrap_or(nyquist / 2.0)
    } else {
        0.0
    };
    let x_range = Some((lowest, nyquist.max(lowest * 2.0)));
    let prefix = options
        .title
        .clone()
        .unwrap_or_else(|| format!("output {}", analysis.output_name));
    let threshold = |panel: &mut Panel| {
        if let Some((level, label)) = &options.significance {
            panel.series.push(Series::dashed(
                label.clone(),
                vec![(lowest.max(f64::MIN_POSITIVE), *level), (nyquist, *level)],
                RGBColor(120, 120, 120),
            ));
        }
    };
    let mut ordinary = Panel {
        title: format!("{prefix}: ordinary coherence"),
        x_label: "frequency (Hz)".into(),
        y_label: "ordinary coherence γ² (-)".into(),
        x_log: options.log_frequency,
        x_range,
        y_range: Some((0.0, 1.05)),
        ..Panel::default()
    };
    for (i, (name, values)) in analysis.input_names.iter().zip(&miso.ordinary).enumerate() {
        ordinary.series.push(Series::new(
            format!("ordinary {name}"),
            points(values),
            colour(i),
        ));
    }
    threshold(&mut ordinary);
    let mut partial = Panel {
        title: format!("{prefix}: ordered partial and multiple coherence"),
        y_label: "partial / multiple coherence γ² (-)".into(),
        ..ordinary.clone()
    };
    partial.series.clear();
    for (i, (name, values)) in analysis.input_names.iter().zip(&miso.partial).enumerate() {
        let label = if i == 0 {
            format!("partial {name}")
        } else {
            format!("partial {name} · {}!", i)
        };
        partial
            .series
            .push(Series::new(label, points(values), colour(i)));
    }
    partial
        .series
        .push(Series::new("multiple", points(&miso.multiple), colour(6)));
    threshold(&mut partial);
    line_plot(path, (SIZE.0, 2 * SIZE.1), &[ordinary, partial])
}

/// What [`sources_plot`] draws: one MISO analysis's coherent output spectra.
#[derive(Debug, Clone)]
pub struct SourcesPlot<'a> {
    /// Title prefix, e.g. the case analysed.
    pub title: String,
    /// y-axis label of the spectra, with the unit, e.g. `heat-flux PSD (W²/Hz)`.
    pub psd_label: String,
    /// Input names in conditioning order (legend text).
    pub input_names: &'a [String],
    /// The analysis.
    pub miso: &'a Miso,
    /// More multiple coherences to draw next to the analysis's own: legend text and values
    /// per bin (the same bins).
    pub other_multiple: Vec<(String, &'a [f64])>,
    /// Logarithmic frequency axis (the DC bin is left out).
    pub log_frequency: bool,
    /// Spectra below this fraction of the output spectrum's peak are not drawn (a line
    /// breaks there), so that a tone's leakage floor does not squeeze the axis.
    pub floor: f64,
}

/// Coherent output spectra against frequency, SVG: which input supplies how much of the
/// output spectrum at each frequency.
///
/// Two panels: the output autospectrum, the coherent output spectrum `|L_iy|²·G_ii·(i−1)!`
/// of each input in conditioning order and the noise spectrum, on a log axis (they add up to
/// the output spectrum at every bin); then the multiple coherence (with `other_multiple`).
pub fn sources_plot(path: &Path, plot: &SourcesPlot<'_>) -> Result<()> {
    let miso = plot.miso;
    let frequencies = &miso.frequencies;
    let nyquist = frequencies.last().copied().unwrap_or(1.0);
    let lowest = if plot.log_frequency {
        frequencies.get(1).copied().unwrap_or(nyquist / 2.0)
    } else {
        0.0
    };
    let x_range = Some((lowest, nyquist.max(lowest * 2.0)));
    let peak = miso
        .output_psd
        .iter()
        .skip(usize::from(plot.log_frequency))
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let floor = peak * plot.floor;
    let points = |values: &[f64], floored: bool| -> Vec<(f64, f64)> {
        frequencies
            .iter()
            .copied()
            .zip(values.iter().map(|&v| {
                // NaN stays NaN; values under the floor become NaN (a break).
                if floored && v.partial_cmp(&floor) == Some(std::cmp::Ordering::Less) {
                    f64::NAN
                } else {
                    v
                }
            }))
            .collect()
    };
    let mut spectra = Panel {
        title: format!("{}: coherent output spectra", plot.title),
        x_label: "frequency (Hz)".into(),
        y_label: plot.psd_label.clone(),
        x_log: plot.log_frequency,
        y_log: true,
        x_range,
        y_range: (peak > 0.0).then_some((floor, 2.0 * peak)),
        ..Panel::default()
    };
    spectra.series.push(Series::new(
        "output spectrum G_yy",
        points(&miso.output_psd, true),
        colour(6),
    ));
    for (i, (name, values)) in plot
        .input_names
        .iter()
        .zip(&miso.coherent_output_psd)
        .enumerate()
    {
        let label = if i == 0 {
            format!("coherent output of {name}")
        } else {
            format!("coherent output of {name} · {i}!")
        };
        spectra
            .series
            .push(Series::new(label, points(values, true), colour(i)));
    }
    spectra.series.push(Series::dashed(
        "noise spectrum (not explained)",
        points(&miso.noise_psd, true),
        colour(7),
    ));
    let mut coherence = Panel {
        title: format!("{}: multiple coherence", plot.title),
        x_label: "frequency (Hz)".into(),
        y_label: "multiple coherence γ² (-)".into(),
        x_log: plot.log_frequency,
        x_range,
        y_range: Some((0.0, 1.05)),
        ..Panel::default()
    };
    coherence.series.push(Series::new(
        "multiple coherence",
        points(&miso.multiple, false),
        colour(6),
    ));
    for (i, (label, values)) in plot.other_multiple.iter().enumerate() {
        coherence.series.push(Series::new(
            label.clone(),
            points(values, false),
            colour(i + 1),
        ));
    }
    line_plot(path, (SIZE.0, 2 * SIZE.1), &[spectra, coherence])
}
