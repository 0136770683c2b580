//! The per-bin result table of a MISO analysis: named columns, in the order that
//! `spectral coherence -o` writes them and the Python package's `to_pandas()` returns them.

use crate::stats::Reliability;
use crate::Miso;
use std::borrow::Cow;

/// A column of the per-bin table: its name and values (borrowed where the analysis holds
/// them already).
pub type Column<'a> = (String, Cow<'a, [f64]>);

/// Columns of the per-bin table: name and values, in order; `names` are the inputs' names in
/// conditioning order.
///
/// The contract's columns first (`frequency_hz, output_psd, ordinary_<X>…, partial_<X>…,
/// multiple`), then the statistics of each (`_lo`/`_hi` confidence limits, significance
/// levels, normalised random errors, bias-corrected values), then the other conditioned
/// quantities.
pub fn columns<'a>(
    miso: &'a Miso,
    reliability: &'a Reliability,
    names: &'a [String],
) -> Vec<Column<'a>> {
    let r = reliability;
    let mut columns: Vec<Column<'a>> = vec![
        ("frequency_hz".into(), Cow::Borrowed(&miso.frequencies)),
        ("output_psd".into(), Cow::Borrowed(&miso.output_psd)),
    ];
    let per_input = |columns: &mut Vec<Column<'a>>, pattern: &str, values: &'a [Vec<f64>]| {
        for (name, values) in names.iter().zip(values) {
            columns.push((pattern.replace("{}", name), Cow::Borrowed(values)));
        }
    };
    per_input(&mut columns, "ordinary_{}", &miso.ordinary);
    per_input(&mut columns, "partial_{}", &miso.partial);
    columns.push(("multiple".into(), Cow::Borrowed(&miso.multiple)));
    for (name, lo, hi) in [
        ("ordinary", &r.ordinary_lo, &r.ordinary_hi),
        ("partial", &r.partial_lo, &r.partial_hi),
    ] {
        for (input, (lo, hi)) in names.iter().zip(lo.iter().zip(hi)) {
            columns.push((format!("{name}_{input}_lo"), Cow::Borrowed(lo)));
            columns.push((format!("{name}_{input}_hi"), Cow::Borrowed(hi)));
        }
    }
    columns.push(("multiple_lo".into(), Cow::Borrowed(&r.multiple_lo)));
    columns.push(("multiple_hi".into(), Cow::Borrowed(&r.multiple_hi)));
    columns.push((
        "significance_ordinary".into(),
        Cow::Borrowed(&r.ordinary_significance),
    ));
    per_input(&mut columns, "significance_{}", &r.partial_significance);
    columns.push((
        "significance_multiple".into(),
        Cow::Borrowed(&r.multiple_significance),
    ));
    columns.push(("averages".into(), Cow::Borrowed(&r.averages_per_bin)));
    per_input(&mut columns, "ordinary_{}_random_error", &r.ordinary_error);
    per_input(&mut columns, "partial_{}_random_error", &r.partial_error);
    columns.push((
        "multiple_random_error".into(),
        Cow::Borrowed(&r.multiple_error),
    ));
    columns.push((
        "output_psd_random_error".into(),
        Cow::Borrowed(&r.output_psd_error),
    ));
    per_input(
        &mut columns,
        "partial_{}_bias_corrected",
        &r.partial_bias_corrected,
    );
    columns.push((
        "multiple_bias_corrected".into(),
        Cow::Borrowed(&r.multiple_bias_corrected),
    ));
    per_input(
        &mut columns,
        "partial_all_others_{}",
        &miso.partial_all_others,
    );
    per_input(
        &mut columns,
        "partial_all_others_{}_lo",
        &r.partial_all_others_lo,
    );
    per_input(
        &mut columns,
        "partial_all_others_{}_hi",
        &r.partial_all_others_hi,
    );
    columns.push((
        "significance_all_others".into(),
        Cow::Borrowed(&r.partial_all_others_significance),
    ));
    per_input(
        &mut columns,
        "conditioned_psd_{}",
        &miso.conditioned_input_psd,
    );
    per_input(
        &mut columns,
        "coherent_output_psd_{}",
        &miso.coherent_output_psd,
    );
    per_input(
        &mut columns,
        "coherent_output_psd_{}_random_error",
        &r.coherent_output_error,
    );
    for (i, name) in names.iter().enumerate() {
        let frf = &miso.conditioned_frf[i];
        columns.push((
            format!("frf_{name}_re"),
            Cow::Owned(frf.iter().map(|c| c.re).collect()),
        ));
        columns.push((
            format!("frf_{name}_im"),
            Cow::Owned(frf.iter().map(|c| c.im).collect()),
        ));
        columns.push((
            format!("frf_{name}_magnitude_random_error"),
            Cow::Borrowed(&r.frf_magnitude_error[i]),
        ));
        columns.push((
            format!("frf_{name}_phase_sd_rad"),
            Cow::Borrowed(&r.frf_phase_error_rad[i]),
        ));
    }
    columns.push(("noise_psd".into(), Cow::Borrowed(&miso.noise_psd)));
    columns.push((
        "noise_psd_random_error".into(),
        Cow::Borrowed(&r.noise_psd_error),
    ));
    columns
}
