//! Channel conversions (CC blocks): the numeric ones applied per the ASAM rules, the tables checked.

use super::*;

/// A sample value conversion (CC block), as ASAM MDF 4.1 defines it.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Conversion {
    /// Physical = raw.
    Identity,
    /// Physical = offset + factor · raw.
    Linear { offset: f64, factor: f64 },
    /// Physical = (p1 x² + p2 x + p3) / (p4 x² + p5 x + p6).
    Rational([f64; 6]),
    /// Value to value with interpolation (CC type 4): keys ascending; between two keys the
    /// straight line through their values, below the first key the first value, above the
    /// last key the last value.
    Interpolated { keys: Vec<f64>, values: Vec<f64> },
    /// Value to value without interpolation (CC type 5): the value of the nearest key (of the
    /// lower one when `x` lies half-way), the end values beyond the ends.
    Nearest { keys: Vec<f64>, values: Vec<f64> },
    /// Value range to value (CC type 6): the value of the first range `[lower, upper]` that
    /// holds `x` (upper bound included for integer raw values, excluded for float ones),
    /// else `default`.
    Ranges {
        lower: Vec<f64>,
        upper: Vec<f64>,
        values: Vec<f64>,
        default: f64,
        float_raw: bool,
    },
}

impl Conversion {
    pub(super) fn apply(&self, x: f64) -> f64 {
        match self {
            Conversion::Identity => x,
            Conversion::Linear { offset, factor } => factor * x + offset,
            Conversion::Rational([p1, p2, p3, p4, p5, p6]) => {
                let x2 = x * x;
                (p1 * x2 + p2 * x + p3) / (p4 * x2 + p5 * x + p6)
            }
            Conversion::Interpolated { keys, values } => {
                let last = keys.len() - 1;
                if x <= keys[0] {
                    return values[0];
                }
                if x >= keys[last] {
                    return values[last];
                }
                // The first key above x: keys[i - 1] <= x < keys[i].
                let i = keys.partition_point(|&k| k <= x);
                let (k0, k1) = (keys[i - 1], keys[i]);
                let (v0, v1) = (values[i - 1], values[i]);
                // The slope first, as numpy.interp (and so asammdf) rounds it.
                (v1 - v0) / (k1 - k0) * (x - k0) + v0
            }
            Conversion::Nearest { keys, values } => {
                let last = keys.len() - 1;
                if x <= keys[0] {
                    return values[0];
                }
                if x >= keys[last] {
                    return values[last];
                }
                // keys[i - 1] < x <= keys[i].
                let i = keys.partition_point(|&k| k < x);
                if x - keys[i - 1] <= keys[i] - x {
                    values[i - 1]
                } else {
                    values[i]
                }
            }
            Conversion::Ranges {
                lower,
                upper,
                values,
                default,
                float_raw,
            } => lower
                .iter()
                .zip(upper)
                .position(|(&lo, &hi)| lo <= x && if *float_raw { x < hi } else { x <= hi })
                .map_or(*default, |i| values[i]),
        }
    }
}

/// A value-to-value table's keys must ascend and every entry be finite.
pub(super) fn check_table(src: &Source, cc: &Block, keys: &[f64], values: &[f64]) -> Result<()> {
    if let Some(bad) = keys.iter().chain(values).find(|v| !v.is_finite()) {
        return Err(src.corrupt(
            cc.data_at(24),
            format!("a value-to-value table holds {bad}"),
        ));
    }
    if let Some(i) = keys.windows(2).position(|w| w[1] <= w[0]) {
        return Err(src.corrupt(
            cc.data_at(24 + 16 * (i + 1)),
            format!(
                "a value-to-value table's keys must ascend, but key {} ({}) follows {}",
                i + 1,
                keys[i + 1],
                keys[i]
            ),
        ));
    }
    Ok(())
}

/// The CN's conversion (or why it is not applied) and the conversion's unit; `data_type`
/// is the channel's `cn_data_type` (range tables treat float and integer raw values apart).
pub(super) fn conversion(
    src: &mut Source,
    cn: &Block,
    data_type: u8,
) -> Result<(std::result::Result<Conversion, String>, String)> {
    let Some(at) = src.link(cn.link_at(4), cn.link(4), "conversion (CC)")? else {
        return Ok((Ok(Conversion::Identity), String::new()));
    };
    let cc = src.block(at, &[b"##CC"], "conversion (CC)")?;
    cc.need(src, 4, 24)?;
    let unit = src.text(cc.link_at(1), cc.link(1), "conversion unit")?;
    let cc_type = cc.u8(0);
    let values = usize::from(cc.u16(6));
    if cc.data.len() < 24 + 8 * values {
        return Err(src.corrupt(
            cc.at,
            format!(
                "the CC block states {values} values but holds {} data bytes",
                cc.data.len()
            ),
        ));
    }
    let value = |i: usize| cc.f64(24 + 8 * i);
    let need = |n: usize| {
        if values < n {
            Err(src.corrupt(
                cc.data_at(6),
                format!(
                    "a conversion of type {cc_type} needs {n} values, the CC block has {values}"
                ),
            ))
        } else {
            Ok(())
        }
    };
    let conv = match cc_type {
        0 => Ok(Conversion::Identity),
        1 => {
            need(2)?;
            Ok(Conversion::Linear {
                offset: value(0),
                factor: value(1),
            })
        }
        2 => {
            need(6)?;
            Ok(Conversion::Rational([
                value(0),
                value(1),
                value(2),
                value(3),
                value(4),
                value(5),
            ]))
        }
        4 | 5 => {
            need(2)?;
            Ok(value_table(src, &cc, cc_type, values)?)
        }
        6 => {
            need(1)?;
            Ok(range_table(src, &cc, values, data_type)?)
        }
        t => Err(not_numeric(t)),
    };
    Ok((conv, unit))
}

/// A value-to-value table of `values` values (key, value pairs), interpolated (CC type 4) or
/// not (type 5).
fn value_table(src: &Source, cc: &Block, cc_type: u8, values: usize) -> Result<Conversion> {
    if !values.is_multiple_of(2) {
        return Err(src.corrupt(
            cc.data_at(6),
            format!(
                "a value-to-value table (CC type {cc_type}) of {values} values (key, value pairs)"
            ),
        ));
    }
    let value = |i: usize| cc.f64(24 + 8 * i);
    let keys: Vec<f64> = (0..values / 2).map(|i| value(2 * i)).collect();
    let results: Vec<f64> = (0..values / 2).map(|i| value(2 * i + 1)).collect();
    check_table(src, cc, &keys, &results)?;
    Ok(if cc_type == 4 {
        Conversion::Interpolated {
            keys,
            values: results,
        }
    } else {
        Conversion::Nearest {
            keys,
            values: results,
        }
    })
}

/// A value-range-to-value table (CC type 6) of `values` values: (lower, upper, value) per
/// range, then the default; `data_type` says whether the raw values are floating point.
fn range_table(src: &Source, cc: &Block, values: usize, data_type: u8) -> Result<Conversion> {
    if values % 3 != 1 {
        return Err(src.corrupt(
            cc.data_at(6),
            format!(
                "a value-range-to-value table (CC type 6) of {values} values (3 per range and a default)"
            ),
        ));
    }
    let value = |i: usize| cc.f64(24 + 8 * i);
    let ranges = values / 3;
    let lower: Vec<f64> = (0..ranges).map(|i| value(3 * i)).collect();
    let upper: Vec<f64> = (0..ranges).map(|i| value(3 * i + 1)).collect();
    let results: Vec<f64> = (0..ranges).map(|i| value(3 * i + 2)).collect();
    let all = lower.iter().chain(&upper).chain(&results);
    if let Some(bad) = all
        .chain([value(values - 1)].iter())
        .find(|v| !v.is_finite())
    {
        return Err(src.corrupt(
            cc.data_at(24),
            format!("a value-range-to-value table (CC type 6) holds {bad}"),
        ));
    }
    Ok(Conversion::Ranges {
        lower,
        upper,
        values: results,
        default: value(values - 1),
        float_raw: matches!(data_type, 4 | 5),
    })
}

/// Why a conversion of CC type `t` gives no numbers (the channel is skipped, saying so).
fn not_numeric(t: u8) -> String {
    let what = match t {
        3 => "algebraic conversion (CC type 3): formulas are not evaluated",
        7 => "value-to-text conversion (CC type 7): a channel of states, not numbers",
        8 => "value-range-to-text conversion (CC type 8): a channel of states, not numbers",
        9 => "text-to-value conversion (CC type 9)",
        10 => "text-to-text conversion (CC type 10)",
        11 => "bit-field-to-text conversion (CC type 11): a channel of states, not numbers",
        _ => "unknown conversion type",
    };
    if t > 11 {
        format!("{what} {t}")
    } else {
        what.to_string()
    }
}
