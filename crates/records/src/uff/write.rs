//! Writing Universal File dataset 58 (ASCII) and 58b (binary) functions of a uniform
//! abscissa: frequency response functions (function type 4) and coherences (type 6), or any
//! other function type with real or complex double ordinates.
//!
//! Each dataset is written as
//!
//! ```text
//!     -1
//!     58                                    (58b: I6,A1,I6,I6,I12,I12,I6,I6,I12,I12 with
//! ID line 1 … ID line 5 (80 columns each)    byte order 1 = little endian, format 2 = IEEE
//! record 6  (2(I5,I10),2(1X,10A1,I10,I4))    754, 11 ASCII lines, data bytes, zeros)
//! record 7  (3I10,3E13.5)
//! records 8–11 (I10,3I5,2(1X,20A1))
//! data: 4E20.12 per line (complex: re, im of 2 values), or little-endian f64 in 58b
//!     -1
//! ```
//!
//! Record 6 holds the function type, the function identification number (1, 2, … in the
//! file), version 0, load case 0, then the response and the reference: entity name, node
//! and direction (0 scalar, 1–3 ±X ±Y ±Z, 4–6 rotations, negative for the minus sense).
//! Record 7: ordinate type (4 real double, 6 complex double), the number of values, even
//! spacing (1), abscissa minimum and increment (E13.5: 6 significant digits), z-axis 0.
//! Record 8, the abscissa: specific data type 18 (frequency), label `Frequency`, unit `Hz`;
//! record 9, the ordinate numerator, and 10, its denominator: data type 0 (unknown), the
//! labels and units given (`NONE` where empty); record 11, the z axis: `NONE`.
//!
//! Values are written in E20.12 (13 significant digits); a NaN as `NaN`, right-aligned in its
//! field. The binary form holds the doubles exactly.
//!
//! ```
//! use miso_records::uff::{write_function, Dof, Function, Ordinates};
//! let values = [[1.0, 0.5], [0.25, -2.0], [3.0, 0.0]];
//! let function = Function {
//!     function_type: 4,
//!     id_lines: ["y/x".into(), "Response: y  Reference: x".into(), String::new(), String::new(), String::new()],
//!     response: Dof { node: 2, direction: 3 },
//!     reference: Dof { node: 1, direction: 3 },
//!     abscissa_min: 0.0,
//!     abscissa_increment: 0.5,
//!     ordinates: Ordinates::Complex(&values),
//!     numerator: ("Response".into(), "m/s^2".into()),
//!     denominator: ("Reference".into(), "N".into()),
//! };
//! let mut text = Vec::new();
//! write_function(&mut text, &function, 1, false).unwrap();
//! let text = String::from_utf8(text).unwrap();
//! assert!(text.starts_with("    -1\n    58\ny/x"));
//! assert!(text.contains("  1.000000000000E+00  5.000000000000E-01  2.500000000000E-01 -2.000000000000E+00\n"));
//! ```

use std::io::{self, Write};

/// A node and direction of record 6.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dof {
    /// Node number.
    pub node: i64,
    /// Direction: 0 scalar, ±1 X, ±2 Y, ±3 Z, ±4 to ±6 rotations about X, Y, Z.
    pub direction: i32,
}

/// The values of a function.
#[derive(Debug, Clone, Copy)]
pub enum Ordinates<'a> {
    /// Real doubles (ordinate type 4).
    Real(&'a [f64]),
    /// Complex doubles, `[re, im]` (ordinate type 6).
    Complex(&'a [[f64; 2]]),
}

impl Ordinates<'_> {
    fn len(&self) -> usize {
        match self {
            Ordinates::Real(v) => v.len(),
            Ordinates::Complex(v) => v.len(),
        }
    }

    fn data_type(&self) -> i32 {
        match self {
            Ordinates::Real(_) => 4,
            Ordinates::Complex(_) => 6,
        }
    }

    /// The doubles in file order (re, im of each complex value).
    fn doubles(&self) -> Vec<f64> {
        match self {
            Ordinates::Real(v) => v.to_vec(),
            Ordinates::Complex(v) => v.iter().flatten().copied().collect(),
        }
    }
}

/// One function of a uniform abscissa.
#[derive(Debug, Clone)]
pub struct Function<'a> {
    /// Function type of record 6 (4 frequency response function, 6 coherence, 1 time
    /// response, …).
    pub function_type: i32,
    /// ID lines 1 to 5 (cut at 80 columns; `NONE` where empty).
    pub id_lines: [String; 5],
    /// Response node and direction.
    pub response: Dof,
    /// Reference node and direction.
    pub reference: Dof,
    /// First abscissa value (Hz).
    pub abscissa_min: f64,
    /// Abscissa increment (Hz).
    pub abscissa_increment: f64,
    /// The values.
    pub ordinates: Ordinates<'a>,
    /// Label and unit of the ordinate (numerator), record 9.
    pub numerator: (String, String),
    /// Label and unit of the ordinate denominator, record 10.
    pub denominator: (String, String),
}

/// A field of `width` columns: `text` cut, left-aligned, `NONE` where empty.
fn field(text: &str, width: usize) -> String {
    let text = if text.trim().is_empty() { "NONE" } else { text };
    let cut: String = text.chars().take(width).collect();
    format!("{cut:<width$}")
}

/// `value` in Fortran's `E<width>.<decimals>` as C's `%E` writes it: `-1.234560E+03`; NaN
/// and infinities as `NaN`, `inf`, `-inf`.
pub fn fortran_e(value: f64, width: usize, decimals: usize) -> String {
    if !value.is_finite() {
        let text = if value.is_nan() {
            "NaN"
        } else if value > 0.0 {
            "inf"
        } else {
            "-inf"
        };
        return format!("{text:>width$}");
    }
    let text = format!("{value:.decimals$E}");
    let (mantissa, exponent) = text.split_once('E').expect("an E in {:E}");
    let exponent: i32 = exponent.parse().expect("an integer exponent");
    let sign = if exponent < 0 { '-' } else { '+' };
    let body = format!("{mantissa}E{sign}{:02}", exponent.abs());
    format!("{body:>width$}")
}

/// Records 8–11: specific data type, the exponents 0, label and unit.
fn axis_line(data_type: i32, label: &str, unit: &str) -> String {
    format!(
        "{data_type:>10}{:>5}{:>5}{:>5} {} {}\n",
        0,
        0,
        0,
        field(label, 20),
        field(unit, 20)
    )
}

/// Write `function` as dataset 58 (`binary`: 58b) with identification number `id`.
pub fn write_function(
    out: &mut dyn Write,
    function: &Function,
    id: usize,
    binary: bool,
) -> io::Result<()> {
    let doubles = function.ordinates.doubles();
    let mut header = String::new();
    for line in &function.id_lines {
        header.push_str(field(line, 80).trim_end());
        header.push('\n');
    }
    header.push_str(&format!(
        "{:>5}{:>10}{:>5}{:>10} {}{:>10}{:>4} {}{:>10}{:>4}\n",
        function.function_type,
        id,
        0,
        0,
        field("NONE", 10),
        function.response.node,
        function.response.direction,
        field("NONE", 10),
        function.reference.node,
        function.reference.direction,
    ));
    header.push_str(&format!(
        "{:>10}{:>10}{:>10}{}{}{}\n",
        function.ordinates.data_type(),
        function.ordinates.len(),
        1,
        fortran_e(function.abscissa_min, 13, 5),
        fortran_e(function.abscissa_increment, 13, 5),
        fortran_e(0.0, 13, 5),
    ));
    header.push_str(&axis_line(18, "Frequency", "Hz"));
    header.push_str(&axis_line(0, &function.numerator.0, &function.numerator.1));
    header.push_str(&axis_line(
        0,
        &function.denominator.0,
        &function.denominator.1,
    ));
    header.push_str(&axis_line(0, "NONE", "NONE"));
    out.write_all(b"    -1\n")?;
    if binary {
        let bytes = doubles.len() * 8;
        writeln!(
            out,
            "{:>6}b{:>6}{:>6}{:>12}{:>12}{:>6}{:>6}{:>12}{:>12}",
            58, 1, 2, 11, bytes, 0, 0, 0, 0
        )?;
        out.write_all(header.as_bytes())?;
        let mut data = Vec::with_capacity(bytes);
        for value in &doubles {
            data.extend_from_slice(&value.to_le_bytes());
        }
        out.write_all(&data)?;
        out.write_all(b"\n")?;
    } else {
        out.write_all(b"    58\n")?;
        out.write_all(header.as_bytes())?;
        let mut text = String::new();
        for line in doubles.chunks(4) {
            text.clear();
            for &value in line {
                text.push_str(&fortran_e(value, 20, 12));
            }
            text.push('\n');
            out.write_all(text.as_bytes())?;
        }
    }
    out.write_all(b"    -1\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fortran_fields_have_their_width_and_a_two_digit_exponent() {
        assert_eq!(fortran_e(1234.5, 13, 5), "  1.23450E+03");
        assert_eq!(fortran_e(-0.000125, 13, 5), " -1.25000E-04");
        assert_eq!(fortran_e(0.0, 20, 12), "  0.000000000000E+00");
        assert_eq!(fortran_e(1e-300, 20, 12), " 1.000000000000E-300");
        assert_eq!(fortran_e(f64::NAN, 20, 12), "                 NaN");
    }
}
