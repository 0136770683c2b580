//! Text and metadata: the HD start time, MD blocks' XML (elements, properties, escapes).

use super::*;

/// `hd_start_time_ns` as ISO 8601: UTC (`Z`), with the file's offset where it gives one, or
/// marked as local time.
pub(super) fn format_start_time(ns: u64, flags: u8, offset_min: i64) -> String {
    let local = flags & 1 != 0;
    let offsets = flags & 2 != 0 && !local;
    let shift = if offsets { offset_min * 60 } else { 0 };
    let secs = (ns / 1_000_000_000) as i64 + shift;
    let frac = ns % 1_000_000_000;
    let (y, m, d) = civil_from_days(secs.div_euclid(86_400));
    let sod = secs.rem_euclid(86_400);
    let mut s = format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}",
        sod / 3600,
        sod / 60 % 60,
        sod % 60
    );
    if frac != 0 {
        let digits = format!("{frac:09}");
        s.push('.');
        s.push_str(digits.trim_end_matches('0'));
    }
    if local {
        s.push_str(" (local time)");
    } else if offsets && offset_min != 0 {
        let sign = if offset_min < 0 { '-' } else { '+' };
        let a = offset_min.abs();
        s.push_str(&format!("{sign}{:02}:{:02}", a / 60, a % 60));
    } else {
        s.push('Z');
    }
    s
}

/// The text of an MD block: its `<TX>` element, or the whole text when it has none.
pub(super) fn md_text(xml: &str) -> String {
    match xml_element(xml, "TX") {
        Some(tx) => xml_unescape(tx).trim().to_string(),
        None => xml.trim().to_string(),
    }
}

/// The content of the first `<tag …>…</tag>` (or `""` for `<tag/>`) in `xml`.
pub(super) fn xml_element<'a>(xml: &'a str, tag: &str) -> Option<&'a str> {
    let open = format!("<{tag}");
    let mut rest = xml;
    while let Some(i) = rest.find(&open) {
        let after = &rest[i + open.len()..];
        match after.chars().next() {
            Some('>') => {
                let body = &after[1..];
                let close = format!("</{tag}>");
                return body.find(&close).map(|j| &body[..j]);
            }
            Some(c) if c == '/' || c.is_whitespace() => {
                let end = after.find('>')?;
                if after[..end].ends_with('/') {
                    return Some("");
                }
                let body = &after[end + 1..];
                let close = format!("</{tag}>");
                return body.find(&close).map(|j| &body[..j]);
            }
            _ => rest = after,
        }
    }
    None
}

/// The `<e name="key">value</e>` properties of an MD comment, in order.
pub(super) fn xml_properties(xml: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = xml;
    while let Some(i) = rest.find("<e ") {
        rest = &rest[i + 3..];
        let Some(end) = rest.find('>') else { break };
        let attrs = &rest[..end];
        let body = &rest[end + 1..];
        if attrs.ends_with('/') {
            rest = body;
            continue;
        }
        let Some(close) = body.find("</e>") else {
            break;
        };
        if let Some(name) = xml_attribute(attrs, "name") {
            let value = xml_unescape(&body[..close]).trim().to_string();
            if !value.is_empty() {
                out.push((name, value));
            }
        }
        rest = &body[close..];
    }
    out
}

/// The value of attribute `name` in an element's attribute text.
pub(super) fn xml_attribute(attrs: &str, name: &str) -> Option<String> {
    let mut rest = attrs;
    while let Some(i) = rest.find(name) {
        let before_ok = i == 0 || rest[..i].ends_with(char::is_whitespace);
        let after = rest[i + name.len()..].trim_start();
        if before_ok {
            if let Some(v) = after.strip_prefix('=') {
                let v = v.trim_start();
                let quote = v.chars().next()?;
                if quote == '"' || quote == '\'' {
                    let v = &v[1..];
                    let end = v.find(quote)?;
                    return Some(xml_unescape(&v[..end]));
                }
            }
        }
        rest = &rest[i + name.len()..];
    }
    None
}

/// `&lt;` `&gt;` `&amp;` `&quot;` `&apos;` and numeric character references, decoded.
pub(super) fn xml_unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        rest = &rest[i..];
        let Some(end) = rest.find(';').filter(|&e| e <= 12) else {
            out.push('&');
            rest = &rest[1..];
            continue;
        };
        let entity = &rest[1..end];
        let decoded = match entity {
            "lt" => Some('<'),
            "gt" => Some('>'),
            "amp" => Some('&'),
            "quot" => Some('"'),
            "apos" => Some('\''),
            _ => entity
                .strip_prefix("#x")
                .or_else(|| entity.strip_prefix("#X"))
                .and_then(|h| u32::from_str_radix(h, 16).ok())
                .or_else(|| entity.strip_prefix('#').and_then(|d| d.parse().ok()))
                .and_then(char::from_u32),
        };
        match decoded {
            Some(c) => {
                out.push(c);
                rest = &rest[end + 1..];
            }
            None => {
                out.push('&');
                rest = &rest[1..];
            }
        }
    }
    out.push_str(rest);
    out
}
