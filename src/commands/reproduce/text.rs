//! Numbers as the report and the terminal summary write them.

/// α as written by a person: `0.05`, not `0.050000000000000044`.
pub(super) fn alpha_text(alpha: f64) -> String {
    let text = format!("{alpha:.4}");
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// `value` with 4 significant digits in scientific notation.
pub(super) fn sci(value: f64) -> String {
    if value.is_nan() {
        "–".into()
    } else if value != 0.0 && (value.abs() >= 1e4 || value.abs() < 1e-2) {
        format!("{value:.3e}")
    } else {
        format!("{value:.4}")
    }
}

pub(super) fn ratio_text(ours: f64, paper: f64) -> String {
    let ratio = ours / paper;
    if !ratio.is_finite() {
        "–".into()
    } else if (ratio - 1.0).abs() < 0.005 {
        "= paper".into()
    } else if (0.5..2.0).contains(&ratio) {
        format!("{:+.1} %", 100.0 * (ratio - 1.0))
    } else {
        format!("{ratio:.2}×")
    }
}

/// A fraction as a percentage with enough digits to be read (at least 2 significant ones).
pub(super) fn percent(fraction: f64) -> String {
    let value = 100.0 * fraction;
    if !value.is_finite() {
        "–".into()
    } else if value.abs() >= 10.0 {
        // 99.96 % is not "100.0 %".
        let text = format!("{value:.1}");
        if text == "100.0" && value < 100.0 {
            format!("{value:.2} %")
        } else {
            format!("{text} %")
        }
    } else if value.abs() >= 0.1 {
        format!("{value:.2} %")
    } else {
        format!("{value:.1e} %")
    }
}
