//! Small helpers shared by the subcommands.

use std::path::Path;

/// Parses `WxH` (e.g. `1024x768`).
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("1024x768").unwrap(), (1024, 768));
        assert!(parse_size("1024").is_err());
        assert!(parse_size("0x5").is_err());
    }
}
