//! The OpenEXR header as bytes, for the two things the `exr` crate leaves
//! to its caller: a fixed attribute order when writing (its attribute map
//! iterates in a random order, so the same image would give different
//! bytes from run to run), and a size check before reading (it allocates
//! what the data window claims, so a 60000 × 60000 window in a few KB
//! would exhaust memory).
//!
//! A header (OpenEXR file layout, single part) is the magic number, a
//! 4-byte version field, then attributes `name\0 type\0 size:i32 value`
//! ended by an empty name; the order of attributes carries no meaning.

/// The most pixels a genscan reader accepts in one EXR image (8192 × 8192).
pub const MAX_EXR_PIXELS: u64 = 1 << 26;

/// Deflate, the strongest EXR compression, packs at most about 1032:1.
const MAX_COMPRESSION_RATIO: u64 = 1032;

const MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];
/// Version-field flag of multi-part files (several headers).
const MULTIPART: u32 = 0x1000;

/// One attribute of a header: its name and the byte range it occupies.
struct Attribute<'a> {
    name: &'a [u8],
    kind: &'a [u8],
    value: &'a [u8],
    range: std::ops::Range<usize>,
}

fn c_string(bytes: &[u8], pos: usize) -> Option<(&[u8], usize)> {
    let rest = bytes.get(pos..)?;
    let n = rest.iter().position(|&b| b == 0)?;
    Some((&rest[..n], pos + n + 1))
}

/// The attributes of the first header and the offset of its end marker;
/// `None` when the bytes are not a well-formed EXR header.
fn attributes(bytes: &[u8]) -> Option<(Vec<Attribute<'_>>, usize)> {
    if bytes.get(..4)? != MAGIC {
        return None;
    }
    let mut pos = 8;
    let mut list = Vec::new();
    loop {
        let start = pos;
        let (name, next) = c_string(bytes, pos)?;
        if name.is_empty() {
            return Some((list, start));
        }
        let (kind, next) = c_string(bytes, next)?;
        let size = i32::from_le_bytes(bytes.get(next..next + 4)?.try_into().ok()?);
        let size = usize::try_from(size).ok()?;
        let value = bytes.get(next + 4..next.checked_add(4 + size)?)?;
        pos = next + 4 + size;
        list.push(Attribute {
            name,
            kind,
            value,
            range: start..pos,
        });
    }
}

/// Puts the header attributes of an encoded single-part EXR file in name
/// order, in place. The header keeps its length, so the chunk offsets that
/// follow it stay right. Multi-part or malformed bytes are left as they are.
pub fn sort_exr_attributes(bytes: &mut [u8]) {
    let Some(version) = bytes.get(4..8) else {
        return;
    };
    if u32::from_le_bytes([version[0], version[1], version[2], version[3]]) & MULTIPART != 0 {
        return;
    }
    let Some((mut list, end)) = attributes(bytes) else {
        return;
    };
    list.sort_by(|a, b| a.name.cmp(b.name));
    let sorted: Vec<u8> = list
        .iter()
        .flat_map(|a| bytes[a.range.clone()].to_vec())
        .collect();
    bytes[8..end].copy_from_slice(&sorted);
}

/// Checks an EXR file's data window against the file's size before anything
/// is decoded: at most [`MAX_EXR_PIXELS`] pixels, and no more pixel data
/// than the file could hold compressed. `Err` says what is wrong.
pub fn check_exr_size(bytes: &[u8]) -> Result<(), String> {
    let (list, _) = attributes(bytes).ok_or("not an OpenEXR file (bad or truncated header)")?;
    let get = |name: &[u8]| list.iter().find(|a| a.name == name);
    let window = get(b"dataWindow")
        .filter(|a| a.kind == b"box2i" && a.value.len() == 16)
        .ok_or("the header has no dataWindow")?;
    let v: Vec<i64> = window
        .value
        .chunks(4)
        .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]) as i64)
        .collect();
    let (w, h) = (v[2] - v[0] + 1, v[3] - v[1] + 1);
    if w <= 0 || h <= 0 {
        return Err(format!("the data window is empty ({w} × {h} pixels)"));
    }
    let pixels = w as u64 * h as u64;
    if pixels > MAX_EXR_PIXELS {
        return Err(format!(
            "the data window is {w} × {h} pixels; at most {MAX_EXR_PIXELS} (8192 × 8192) are read"
        ));
    }
    let per_pixel: u64 = get(b"channels")
        .map(|c| channel_bytes(c.value))
        .unwrap_or(4)
        .max(1);
    let uncompressed = get(b"compression").is_some_and(|c| c.value == [0]);
    let ratio = if uncompressed {
        1
    } else {
        MAX_COMPRESSION_RATIO
    };
    let need = pixels * per_pixel;
    if need > ratio * bytes.len() as u64 {
        return Err(format!(
            "the data window is {w} × {h} pixels ({need} bytes of samples), more than the \
             {}-byte file can hold (truncated, or a damaged header)",
            bytes.len()
        ));
    }
    Ok(())
}

/// Bytes per pixel of a `chlist` value: name, type (0 uint, 1 half, 2
/// float), linear flag, 3 reserved bytes, x and y sampling.
fn channel_bytes(mut v: &[u8]) -> u64 {
    let mut total = 0;
    while let Some(n) = v.iter().position(|&b| b == 0) {
        if n == 0 || v.len() < n + 1 + 16 {
            break;
        }
        let t = &v[n + 1..n + 5];
        total += match i32::from_le_bytes([t[0], t[1], t[2], t[3]]) {
            1 => 2,
            _ => 4,
        };
        v = &v[n + 1 + 16..];
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A header with the given attributes and end marker, then `body`.
    fn header(attrs: &[(&str, &str, Vec<u8>)], body: &[u8]) -> Vec<u8> {
        let mut b = MAGIC.to_vec();
        b.extend(2u32.to_le_bytes());
        for (name, kind, value) in attrs {
            b.extend(name.as_bytes());
            b.push(0);
            b.extend(kind.as_bytes());
            b.push(0);
            b.extend((value.len() as i32).to_le_bytes());
            b.extend(value);
        }
        b.push(0);
        b.extend(body);
        b
    }

    fn window(w: i32, h: i32) -> Vec<u8> {
        [0, 0, w - 1, h - 1]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect()
    }

    #[test]
    fn attributes_are_sorted_in_place_and_the_body_kept() {
        let mut a = header(
            &[
                ("unit", "string", b"mm".to_vec()),
                ("camera", "string", b"{}".to_vec()),
            ],
            b"BODY",
        );
        let b = header(
            &[
                ("camera", "string", b"{}".to_vec()),
                ("unit", "string", b"mm".to_vec()),
            ],
            b"BODY",
        );
        sort_exr_attributes(&mut a);
        assert_eq!(a, b);
    }

    #[test]
    fn a_data_window_larger_than_the_file_is_refused_before_decoding() {
        let big = header(&[("dataWindow", "box2i", window(60000, 60000))], &[]);
        let e = check_exr_size(&big).unwrap_err();
        assert!(e.contains("60000 × 60000"), "{e}");
        // Within the pixel limit but far more than a small file can hold.
        let mut none = header(
            &[
                ("compression", "compression", vec![0]),
                ("dataWindow", "box2i", window(4000, 4000)),
            ],
            &[0; 100],
        );
        assert!(check_exr_size(&none).unwrap_err().contains("file can hold"));
        none.truncate(10);
        assert!(check_exr_size(&none).is_err());
        let ok = header(&[("dataWindow", "box2i", window(4, 4))], &[0; 64]);
        check_exr_size(&ok).unwrap();
    }
}
