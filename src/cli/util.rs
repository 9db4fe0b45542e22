//! Small helpers shared by the subcommands.

use std::path::Path;

/// The largest side a `WxH` option accepts.
pub const MAX_SIDE: u32 = 16384;
/// The most pixels a `WxH` option accepts (8192 × 8192): an image this size
/// takes 256 MB as f32, so every renderer and decoder stays bounded.
pub const MAX_PIXELS: u64 = 1 << 26;

/// Parses `WxH` (e.g. `1024x768`), at most [`MAX_SIDE`] a side and
/// [`MAX_PIXELS`] in all.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WIDTHxHEIGHT such as 1024x768, found `{s}`"))?;
    let w: u32 = w
        .trim()
        .parse()
        .map_err(|_| format!("bad width in `{s}`"))?;
    let h: u32 = h
        .trim()
        .parse()
        .map_err(|_| format!("bad height in `{s}`"))?;
    if w == 0 || h == 0 {
        return Err(format!("size `{s}` must be positive"));
    }
    if w > MAX_SIDE || h > MAX_SIDE || w as u64 * h as u64 > MAX_PIXELS {
        return Err(format!(
            "size `{s}` is too large: at most {MAX_SIDE} a side and {MAX_PIXELS} pixels (8192x8192)"
        ));
    }
    Ok((w, h))
}

/// Parses a length unit for `--unit`: one word such as `mm` or `m` (it is
/// stored in PLY headers as `comment unit WORD`).
pub fn parse_unit(s: &str) -> Result<String, String> {
    let s = s.trim();
    if s.is_empty() || s.split_whitespace().count() != 1 {
        return Err(format!("{s:?}: expected one word such as mm or m"));
    }
    Ok(s.to_string())
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder,
/// then a rename, so an interrupted run never leaves a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    genscan_acquire::write_atomic_with(path, |w| w.write_all(bytes))
}

/// One output of a command: the flag that named it, the path and the file
/// extensions written there (empty: any).
pub type Output<'a> = (&'a str, &'a Path, &'a [&'a str]);

/// Checks every output of a command before the work (folder exists, not a
/// folder, a supported extension, not one of `inputs`) and defers their
/// writes until [`genscan_acquire::PendingOutputs::commit`], so a command
/// that fails leaves every file as it was.
pub fn outputs<'a>(
    list: &[Output],
    inputs: impl IntoIterator<Item = &'a Path>,
) -> Result<genscan_acquire::PendingOutputs, genscan_acquire::AcquireError> {
    let mut set = genscan_acquire::OutputSet::new();
    for (what, path, extensions) in list {
        set.file(path, what, extensions)?;
    }
    set.refuse_inputs(inputs)?;
    set.begin()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("1024x768").unwrap(), (1024, 768));
        assert!(parse_size("1024").is_err());
        assert!(parse_size("0x5").is_err());
        assert!(parse_size("100000x100000").is_err());
        assert!(parse_size("16384x4096").is_ok());
        assert!(parse_size("16384x16384").is_err());
    }
}
