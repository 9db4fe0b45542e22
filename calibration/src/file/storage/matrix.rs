//! `!!opencv-matrix` and `!!opencv-nd-matrix`: element types (`dt`), text
//! and base64 data.

use super::{parse_f64, Node};

/// An OpenCV matrix: `rows × cols` elements of `channels` values each,
/// row-major, as f64 (every OpenCV depth converts exactly). An n-d matrix
/// (`sizes: [a, b, c…]`) is read as `a` rows of `b·c…` columns.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Mat {
    pub rows: usize,
    pub cols: usize,
    /// The element type as written, e.g. `d`, `"3c"`.
    pub dt: String,
    pub data: Vec<f64>,
}

impl Mat {
    /// Values per element (the `3` of `"3c"`).
    #[cfg(test)]
    pub fn channels(&self) -> usize {
        parse_dt(&self.dt).map(|d| d.len()).unwrap_or(1).max(1)
    }
}

/// One element depth of a `dt` string.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Depth {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    U64,
    I64,
    F16,
    F32,
    F64,
    Bool,
}

impl Depth {
    fn from_char(c: char) -> Option<Depth> {
        Some(match c {
            'u' => Depth::U8,
            'c' => Depth::I8,
            'w' => Depth::U16,
            's' => Depth::I16,
            'U' => Depth::U32,
            'i' => Depth::I32,
            'L' => Depth::U64,
            'l' => Depth::I64,
            'h' => Depth::F16,
            'f' => Depth::F32,
            'd' => Depth::F64,
            'b' => Depth::Bool,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Depth::U8 | Depth::I8 | Depth::Bool => 1,
            Depth::U16 | Depth::I16 | Depth::F16 => 2,
            Depth::U32 | Depth::I32 | Depth::F32 => 4,
            Depth::U64 | Depth::I64 | Depth::F64 => 8,
        }
    }

    /// A value read from text, rounded to this depth as OpenCV stores it
    /// (integers are parsed exactly already).
    fn round(self, v: f64) -> f64 {
        match self {
            Depth::F32 => v as f32 as f64,
            Depth::F16 => round_f16(v),
            _ => v,
        }
    }

    /// One little-endian value (OpenCV's base64 byte order).
    fn read(self, b: &[u8]) -> f64 {
        let a = |n: usize| -> [u8; 8] {
            let mut o = [0u8; 8];
            o[..n].copy_from_slice(&b[..n]);
            o
        };
        match self {
            Depth::U8 => b[0] as f64,
            Depth::I8 => b[0] as i8 as f64,
            Depth::Bool => (b[0] != 0) as u8 as f64,
            Depth::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Depth::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Depth::F16 => f16_to_f64(u16::from_le_bytes([b[0], b[1]])),
            Depth::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Depth::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Depth::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Depth::U64 => u64::from_le_bytes(a(8)) as f64,
            Depth::I64 => i64::from_le_bytes(a(8)) as f64,
            Depth::F64 => f64::from_le_bytes(a(8)),
        }
    }
}

/// The nearest IEEE half-precision value (ties away from zero; OpenCV
/// writes halves with enough digits that ties do not occur).
fn round_f16(v: f64) -> f64 {
    if !v.is_finite() || v == 0.0 {
        return v;
    }
    let a = v.abs();
    if a >= 65520.0 {
        return v.signum() * f64::INFINITY;
    }
    // Spacing of halves near `a`: 2^(e − 10), never below the subnormal 2^−24.
    let e = a.log2().floor().max(-14.0);
    let q = 2f64.powi(e as i32 - 10);
    v.signum() * (a / q).round() * q
}

/// IEEE half precision to f64 (exact).
fn f16_to_f64(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = ((h >> 10) & 0x1f) as i32;
    let frac = (h & 0x3ff) as f64;
    sign * match exp {
        0 => frac * 2f64.powi(-24),
        31 if frac == 0.0 => f64::INFINITY,
        31 => f64::NAN,
        e => (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

/// Expands a `dt` string (`d`, `3c`, `2i3f`) into one depth per value of an
/// element.
pub(crate) fn parse_dt(dt: &str) -> Result<Vec<Depth>, String> {
    let mut out = Vec::new();
    let mut count = String::new();
    for c in dt.trim().chars() {
        if c.is_ascii_digit() {
            count.push(c);
            continue;
        }
        let d = Depth::from_char(c).ok_or_else(|| {
            format!("`dt: {dt}`: unknown element type `{c}` (expected u c w s U i L l h f d b)")
        })?;
        let n: usize = if count.is_empty() {
            1
        } else {
            count
                .parse()
                .ok()
                .filter(|n| (1..=512).contains(n))
                .ok_or_else(|| format!("`dt: {dt}`: bad channel count `{count}`"))?
        };
        out.extend(std::iter::repeat_n(d, n));
        count.clear();
    }
    if out.is_empty() || !count.is_empty() {
        return Err(format!("`dt: {dt}` is not an OpenCV element type"));
    }
    Ok(out)
}

/// OpenCV's base64 blocks start with a 24-byte header: the data's `dt`
/// padded with spaces; little-endian values follow.
const BASE64_HEADER: usize = 24;

fn binary_values(bytes: &[u8], line: usize) -> Result<Vec<f64>, String> {
    if bytes.len() < BASE64_HEADER {
        return Err(format!(
            "line {line}: base64 data of {} bytes is shorter than OpenCV's 24-byte header",
            bytes.len()
        ));
    }
    let head = std::str::from_utf8(&bytes[..BASE64_HEADER])
        .map_err(|_| format!("line {line}: base64 header is not text"))?;
    let depths = parse_dt(head.trim_end_matches(['\0', ' ']))
        .map_err(|e| format!("line {line}: base64 header: {e}"))?;
    let elem: usize = depths.iter().map(|d| d.size()).sum();
    let body = &bytes[BASE64_HEADER..];
    if !body.len().is_multiple_of(elem) {
        return Err(format!(
            "line {line}: base64 data holds {} bytes, not a whole number of {elem}-byte elements",
            body.len()
        ));
    }
    let mut out = Vec::with_capacity(body.len() / elem * depths.len());
    for chunk in body.chunks_exact(elem) {
        let mut at = 0;
        for d in &depths {
            out.push(d.read(&chunk[at..]));
            at += d.size();
        }
    }
    Ok(out)
}

/// Builds a matrix from the entries under `!!opencv-matrix` (`nd` for
/// `!!opencv-nd-matrix`).
pub(crate) fn mat_from_map(
    entries: &[(String, Node)],
    line: usize,
    nd: bool,
) -> Result<Mat, String> {
    let at = |m: String| format!("opencv-matrix near line {line}: {m}");
    let get = |k: &str| entries.iter().find(|(n, _)| n == k).map(|(_, v)| v);
    let count = |k: &str, n: &Node| -> Result<usize, String> {
        match n {
            Node::Scalar { text, .. } => text
                .trim()
                .parse()
                .map_err(|_| at(format!("`{k}` must be a count, found `{text}`"))),
            _ => Err(at(format!("`{k}` must be a number"))),
        }
    };
    let (rows, cols) = if nd {
        let sizes: Vec<usize> = match get("sizes") {
            Some(Node::Binary(b)) => binary_values(b, line)?
                .into_iter()
                .map(|v| {
                    (v >= 0.0 && v.fract() == 0.0)
                        .then_some(v as usize)
                        .ok_or_else(|| at(format!("`sizes` must be counts, found {v}")))
                })
                .collect::<Result<_, _>>()?,
            Some(Node::Seq(v)) => v
                .iter()
                .map(|n| count("sizes", n))
                .collect::<Result<_, _>>()?,
            Some(n @ Node::Scalar { .. }) => vec![count("sizes", n)?],
            _ => return Err(at("missing `sizes`".into())),
        };
        let first = sizes.first().copied().unwrap_or(0);
        let rest = sizes
            .iter()
            .skip(1)
            .try_fold(1usize, |a, &b| a.checked_mul(b));
        (first, rest.ok_or_else(|| at("`sizes` overflow".into()))?)
    } else {
        let need = |k: &str| match get(k) {
            Some(n) => count(k, n),
            None => Err(at(format!("missing `{k}`"))),
        };
        (need("rows")?, need("cols")?)
    };
    let dt = match get("dt") {
        Some(Node::Scalar { text, .. }) => text.trim().to_string(),
        _ => return Err(at("missing `dt`".into())),
    };
    let depths = parse_dt(&dt).map_err(at)?;
    let channels = depths.len();
    let data = match get("data") {
        Some(Node::Seq(v)) => {
            let mut data = Vec::with_capacity(v.len());
            for (i, it) in v.iter().enumerate() {
                match it {
                    Node::Scalar { text, .. } => data.push(depths[i % depths.len()].round(
                        parse_f64(text).ok_or_else(|| at(format!("`{text}` is not a number")))?,
                    )),
                    _ => return Err(at("data must hold numbers".into())),
                }
            }
            data
        }
        Some(Node::Scalar { text, .. }) if text.trim().is_empty() => Vec::new(),
        Some(Node::Scalar { text, .. }) => vec![depths[0]
            .round(parse_f64(text).ok_or_else(|| at(format!("`{text}` is not a number")))?)],
        Some(Node::Binary(b)) => binary_values(b, line)?,
        Some(_) => return Err(at("bad `data`".into())),
        None => return Err(at("missing `data`".into())),
    };
    let want = rows
        .checked_mul(cols)
        .and_then(|n| n.checked_mul(channels))
        .ok_or_else(|| at(format!("{rows} × {cols} overflows")))?;
    if data.len() != want {
        return Err(at(format!(
            "rows × cols = {rows} × {cols} ({channels} channel(s)) needs {want} values, data has {}",
            data.len()
        )));
    }
    Ok(Mat {
        rows,
        cols,
        dt,
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dt_strings_expand() {
        assert_eq!(parse_dt("d").unwrap(), vec![Depth::F64]);
        assert_eq!(parse_dt("3c").unwrap(), vec![Depth::I8; 3]);
        assert_eq!(
            parse_dt("2i1f").unwrap(),
            vec![Depth::I32, Depth::I32, Depth::F32]
        );
        assert!(parse_dt("x").unwrap_err().contains("unknown element type"));
        assert!(parse_dt("3").is_err());
        assert!(parse_dt("").is_err());
    }

    #[test]
    fn half_floats_convert_exactly() {
        assert_eq!(f16_to_f64(0x3c00), 1.0);
        assert_eq!(f16_to_f64(0xc000), -2.0);
        assert_eq!(f16_to_f64(0x0001), 2f64.powi(-24));
        assert_eq!(f16_to_f64(0x7c00), f64::INFINITY);
        assert!(f16_to_f64(0x7e00).is_nan());
        for h in (0u16..0x7c00).step_by(7) {
            let v = f16_to_f64(h);
            assert_eq!(round_f16(v), v, "{h:#x}");
            assert_eq!(round_f16(-v), -v, "{h:#x}");
        }
        assert_eq!(round_f16(6.1035e-05), f16_to_f64(0x0400));
    }
}
