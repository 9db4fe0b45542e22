//! A reader and writer for OpenCV FileStorage: YAML (`%YAML:1.0` or
//! `%YAML 1.2` headers, block and flow maps and sequences, empty ones on the
//! key's line or the next, quoted and plain scalars, `!!opencv-matrix`,
//! `!!opencv-nd-matrix`, `!!binary` base64 data) and XML (`<opencv_storage>`,
//! `type_id="opencv-matrix"`, `<_>` sequence items mixed with text items,
//! `type_id="binary"` base64 data).
//!
//! Generic YAML crates reject the `%YAML:1.0` directive (no space) that
//! OpenCV writes, and FileStorage XML is not a generic XML data model either,
//! so both are parsed here into one small [`Node`] tree.
//!
//! Both parsers are linear in the input size and refuse nesting deeper than
//! [`MAX_DEPTH`] with an error naming the line: a FileStorage file nests a
//! handful of levels, and a bounded tree also bounds the recursion of its
//! own drop.

mod matrix;
mod write;
mod xml;
mod yaml;

pub(crate) use matrix::Mat;
pub(crate) use write::{write_xml, write_yaml};
pub(crate) use xml::parse_xml;
pub(crate) use yaml::parse_yaml;

/// The deepest nesting of maps, sequences and matrices accepted.
pub(crate) const MAX_DEPTH: usize = 100;

/// One FileStorage value.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Node {
    /// A scalar as written (numbers are parsed on use); `quoted` marks strings.
    Scalar {
        text: String,
        quoted: bool,
    },
    Seq(Vec<Node>),
    /// A map, in file order (FileStorage keys are unique; the first wins).
    Map(Vec<(String, Node)>),
    Mat(Mat),
    /// Base64 data (`!!binary`, `type_id="binary"`), decoded.
    Binary(Vec<u8>),
}

impl Node {
    pub fn scalar(text: impl Into<String>) -> Node {
        Node::Scalar {
            text: text.into(),
            quoted: false,
        }
    }

    pub fn string(text: impl Into<String>) -> Node {
        Node::Scalar {
            text: text.into(),
            quoted: true,
        }
    }

    pub fn real(v: f64) -> Node {
        Node::scalar(fmt_f64(v))
    }
}

/// Shortest text that parses back to the same f64 bits, always with an
/// exponent so OpenCV reads it as a real, and OpenCV's spellings of the
/// non-finite values.
pub(crate) fn fmt_f64(v: f64) -> String {
    if v.is_nan() {
        ".nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { ".Inf" } else { "-.Inf" }.into()
    } else {
        format!("{v:e}")
    }
}

/// Parses a FileStorage number (including `.nan`, `.inf`, `-.Inf`).
pub(crate) fn parse_f64(s: &str) -> Option<f64> {
    let t = s.trim();
    let body = t.trim_start_matches(['+', '-']);
    if body.starts_with('.') && body[1..].starts_with(|c: char| c.is_ascii_alphabetic())
        || body.starts_with(['i', 'I', 'n', 'N'])
    {
        let neg = t.starts_with('-');
        return match body.trim_start_matches('.').to_ascii_lowercase().as_str() {
            "nan" if t.len() == body.len() => Some(f64::NAN),
            "inf" if neg => Some(f64::NEG_INFINITY),
            "inf" => Some(f64::INFINITY),
            _ => None,
        };
    }
    // Reject Rust-only spellings like "infinity" that parse() would accept.
    if !t.starts_with(|c: char| c.is_ascii_digit() || "+-.".contains(c)) {
        return None;
    }
    t.parse().ok()
}

/// Decodes base64 text (whitespace between groups allowed).
pub(crate) fn decode_base64(text: &str, line: usize) -> Result<Vec<u8>, String> {
    use base64::Engine;
    let compact: String = text.chars().filter(|c| !c.is_whitespace()).collect();
    base64::engine::general_purpose::STANDARD
        .decode(compact.as_bytes())
        .map_err(|e| format!("line {line}: bad base64 data ({e})"))
}

/// The error for nesting beyond [`MAX_DEPTH`].
pub(crate) fn too_deep(line: usize) -> String {
    format!(
        "line {line}: nested deeper than {MAX_DEPTH} levels (FileStorage files nest a few levels; \
         is this file corrupt?)"
    )
}

#[cfg(test)]
mod tests;
