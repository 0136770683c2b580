//! TDMS data types, property values and their text, time stamps, object paths.

use super::*;

/// A sample type this reader decodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum DataType {
    I8,
    I16,
    I32,
    I64,
    U8,
    U16,
    U32,
    U64,
    F32,
    F64,
}

impl DataType {
    pub(super) fn from_code(code: u32) -> Option<DataType> {
        Some(match code {
            1 => DataType::I8,
            2 => DataType::I16,
            3 => DataType::I32,
            4 => DataType::I64,
            5 => DataType::U8,
            6 => DataType::U16,
            7 => DataType::U32,
            8 => DataType::U64,
            9 | 0x19 => DataType::F32,
            10 | 0x1A => DataType::F64,
            _ => return None,
        })
    }

    pub(super) fn width(self) -> usize {
        match self {
            DataType::I8 | DataType::U8 => 1,
            DataType::I16 | DataType::U16 => 2,
            DataType::I32 | DataType::U32 | DataType::F32 => 4,
            DataType::I64 | DataType::U64 | DataType::F64 => 8,
        }
    }

    pub(super) fn name(self) -> &'static str {
        match self {
            DataType::I8 => "i8",
            DataType::I16 => "i16",
            DataType::I32 => "i32",
            DataType::I64 => "i64",
            DataType::U8 => "u8",
            DataType::U16 => "u16",
            DataType::U32 => "u32",
            DataType::U64 => "u64",
            DataType::F32 => "f32",
            DataType::F64 => "f64",
        }
    }
}

/// The name of a TDMS data type code, for messages.
pub(super) fn type_code_name(code: u32) -> String {
    match code {
        0 => "void".into(),
        0x0B | 0x1B => "extended float".into(),
        0x20 => "string".into(),
        0x21 => "boolean".into(),
        0x44 => "time stamp".into(),
        0x4F => "fixed point".into(),
        0x08_000C => "complex f32".into(),
        0x10_000D => "complex f64".into(),
        DAQMX_TYPE => "DAQmx raw".into(),
        _ => match DataType::from_code(code) {
            Some(t) => t.name().into(),
            None => format!("unknown (0x{code:X})"),
        },
    }
}

/// A property value.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Value {
    Void,
    Int(i64),
    Uint(u64),
    Float(f64),
    Text(String),
    Bool(bool),
    /// Seconds since 1904-01-01 00:00 UTC and 2^-64 fractions of a second.
    Time(i64, u64),
    Complex(f64, f64),
}

impl Value {
    pub(super) fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Int(v) => Some(v as f64),
            Value::Uint(v) => Some(v as f64),
            Value::Float(v) => Some(v),
            _ => None,
        }
    }

    pub(super) fn as_u64(&self) -> Option<u64> {
        match *self {
            Value::Int(v) => u64::try_from(v).ok(),
            Value::Uint(v) => Some(v),
            Value::Float(v) if v >= 0.0 && v.fract() == 0.0 && v < 1.8e19 => Some(v as u64),
            _ => None,
        }
    }

    pub(super) fn as_str(&self) -> Option<&str> {
        match self {
            Value::Text(s) => Some(s),
            _ => None,
        }
    }

    pub(super) fn render(&self) -> String {
        match self {
            Value::Void => String::new(),
            Value::Int(v) => v.to_string(),
            Value::Uint(v) => v.to_string(),
            Value::Float(v) => v.to_string(),
            Value::Text(s) => s.clone(),
            Value::Bool(b) => b.to_string(),
            Value::Time(secs, frac) => render_time(*secs, *frac),
            Value::Complex(re, im) => format!("{re}{im:+}i"),
        }
    }
}

/// A TDMS time stamp as ISO 8601 UTC, to the microsecond.
pub(super) fn render_time(secs: i64, frac: u64) -> String {
    // 1904-01-01 is 2 082 844 800 s before 1970-01-01.
    let micros = ((u128::from(frac) * 1_000_000 + (1u128 << 63)) >> 64) as u64;
    let (secs, micros) = if micros >= 1_000_000 {
        (secs.checked_add(1), 0)
    } else {
        (Some(secs), micros)
    };
    let Some(unix) = secs.and_then(|s| s.checked_sub(2_082_844_800)) else {
        return format!("{secs:?} s since 1904", secs = secs.unwrap_or(i64::MAX));
    };
    let sod = unix.rem_euclid(86_400);
    let (year, month, day) = civil_from_days(unix.div_euclid(86_400));
    let (h, m, s) = (sod / 3600, sod / 60 % 60, sod % 60);
    if micros == 0 {
        format!("{year:04}-{month:02}-{day:02}T{h:02}:{m:02}:{s:02}Z")
    } else {
        format!("{year:04}-{month:02}-{day:02}T{h:02}:{m:02}:{s:02}.{micros:06}Z")
    }
}

/// What a path names.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Kind {
    Root,
    Group(String),
    Channel(String, String),
}

/// Parse `/`, `/'group'` or `/'group'/'channel'` (a quote inside a name is doubled).
pub(super) fn parse_path(path: &str) -> Option<Kind> {
    if path == "/" {
        return Some(Kind::Root);
    }
    let mut parts = Vec::new();
    let mut chars = path.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '/' || chars.next() != Some('\'') {
            return None;
        }
        let mut name = String::new();
        loop {
            match chars.next()? {
                '\'' if chars.peek() == Some(&'\'') => {
                    chars.next();
                    name.push('\'');
                }
                '\'' => break,
                c => name.push(c),
            }
        }
        parts.push(name);
    }
    let mut parts = parts.into_iter();
    match (parts.next(), parts.next(), parts.next()) {
        (Some(g), None, None) => Some(Kind::Group(g)),
        (Some(g), Some(c), None) => Some(Kind::Channel(g, c)),
        _ => None,
    }
}
