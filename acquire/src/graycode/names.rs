//! File-name templates that say what each Gray-code frame is, so another
//! tool's capture is described in one line instead of one entry per frame.
//!
//! A template is literal text with three fields:
//!
//! - `{axis}` — `column` or `row`; `{axis:X|Y}` spells them `X` and `Y`.
//! - `{bit}` — the bit number, 0 = the most significant (coarsest);
//!   `{bit:lsb}` counts from the least significant; `{bit:msb1}` and
//!   `{bit:lsb1}` count from 1. Any zero padding is accepted.
//! - `{inverse}` — `0` for a pattern, `1` for its inverse; `{inverse:N|I}`
//!   spells them `N` and `I` (either may be empty).
//!
//! For example `cap_{axis:x|y}_{bit:lsb}{inverse:|_inv}.png` names
//! `cap_y_3_inv.png` the inverse of row bit 3 counted from the LSB.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::layout::axis_name;
use super::{Axis, FileFrames, FrameRole, GrayCodeLayout};
use crate::AcquireError;

#[derive(Debug, Clone, PartialEq)]
enum Part {
    Text(String),
    Axis([String; 2]),
    Bit { from_lsb: bool, first: u32 },
    Inverse([String; 2]),
}

/// A parsed file-name template.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameNames {
    parts: Vec<Part>,
}

fn bad(template: &str, message: impl Into<String>) -> AcquireError {
    AcquireError::Layout(format!(
        "file-name template `{template}`: {}",
        message.into()
    ))
}

fn two(
    template: &str,
    field: &str,
    spec: Option<&str>,
    default: [&str; 2],
) -> Result<[String; 2], AcquireError> {
    match spec {
        None => Ok(default.map(String::from)),
        Some(s) => match s.split_once('|') {
            Some((a, b)) if a != b => Ok([a.to_string(), b.to_string()]),
            _ => Err(bad(
                template,
                format!("`{{{field}:{s}}}` needs two different spellings, as `{{{field}:A|B}}`"),
            )),
        },
    }
}

impl FrameNames {
    /// Parses a template; the error names what is wrong with it.
    pub fn parse(template: &str) -> Result<Self, AcquireError> {
        let mut parts = Vec::new();
        let mut rest = template;
        while !rest.is_empty() {
            let Some(open) = rest.find('{') else {
                parts.push(Part::Text(rest.to_string()));
                break;
            };
            if open > 0 {
                parts.push(Part::Text(rest[..open].to_string()));
            }
            let close = rest[open..]
                .find('}')
                .ok_or_else(|| bad(template, "a `{` without its `}`"))?
                + open;
            let field = &rest[open + 1..close];
            let (name, spec) = match field.split_once(':') {
                Some((n, s)) => (n, Some(s)),
                None => (field, None),
            };
            parts.push(match name {
                "axis" => Part::Axis(two(template, "axis", spec, ["column", "row"])?),
                "inverse" => Part::Inverse(two(template, "inverse", spec, ["0", "1"])?),
                "bit" => {
                    let (from_lsb, first) = match spec {
                        None | Some("msb") => (false, 0),
                        Some("lsb") => (true, 0),
                        Some("msb1") => (false, 1),
                        Some("lsb1") => (true, 1),
                        Some(s) => {
                            return Err(bad(
                                template,
                                format!("`{{bit:{s}}}`: expected msb, lsb, msb1 or lsb1"),
                            ))
                        }
                    };
                    Part::Bit { from_lsb, first }
                }
                other => {
                    return Err(bad(
                        template,
                        format!("unknown field `{{{other}}}` (expected axis, bit, inverse)"),
                    ))
                }
            });
            rest = &rest[close + 1..];
        }
        let count = |f: fn(&Part) -> bool| parts.iter().filter(|p| f(p)).count();
        if count(|p| matches!(p, Part::Bit { .. })) != 1 {
            return Err(bad(template, "needs exactly one `{bit}`"));
        }
        if count(|p| matches!(p, Part::Axis(_))) > 1 || count(|p| matches!(p, Part::Inverse(_))) > 1
        {
            return Err(bad(
                template,
                "`{axis}` and `{inverse}` may appear once each",
            ));
        }
        Ok(Self { parts })
    }

    /// The role a file name stands for under `layout`, or `None` when the
    /// name does not fit the template. A fitting name whose bit or axis the
    /// layout lacks is an error.
    pub fn role(
        &self,
        name: &str,
        layout: &GrayCodeLayout,
    ) -> Result<Option<FrameRole>, AcquireError> {
        let mut found = Found::default();
        if !matches(&self.parts, name, &mut found) {
            return Ok(None);
        }
        let has_axis = self.parts.iter().any(|p| matches!(p, Part::Axis(_)));
        let axis = match found.axis {
            Some(a) => a,
            None if !has_axis => Axis::Column,
            None => return Ok(None),
        };
        if axis == Axis::Row && !layout.rows {
            return Err(AcquireError::Layout(format!(
                "{name} names a row frame but the layout projects columns only"
            )));
        }
        let n = layout.bits(axis);
        let (raw, from_lsb, first) = found.bit.expect("a template has a bit");
        let k = raw.checked_sub(first).filter(|k| *k < n).ok_or_else(|| {
            AcquireError::Layout(format!(
                "{name} names {} bit {raw} but the layout has {n} {} bits (numbered from {first})",
                axis_name(axis),
                axis_name(axis)
            ))
        })?;
        let bit = if from_lsb { n - 1 - k } else { k };
        Ok(Some(FrameRole::Pattern {
            axis,
            bit,
            inverse: found.inverse.unwrap_or(false),
        }))
    }

    /// Pairs the images in `files` with roles by their names. Files whose
    /// names do not fit are skipped; two files for one role are an error.
    pub fn frames(
        &self,
        layout: &GrayCodeLayout,
        files: &[PathBuf],
    ) -> Result<FileFrames, AcquireError> {
        let mut out: HashMap<FrameRole, PathBuf> = HashMap::new();
        for f in files {
            let name = f.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            if let Some(role) = self.role(name, layout)? {
                if let Some(prev) = out.insert(role, f.clone()) {
                    return Err(AcquireError::Layout(format!(
                        "{} and {} both name {}",
                        file_name(&prev),
                        name,
                        super::describe_role(role)
                    )));
                }
            }
        }
        Ok(FileFrames { files: out })
    }
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

#[derive(Debug, Clone, Copy, Default)]
struct Found {
    axis: Option<Axis>,
    bit: Option<(u32, bool, u32)>,
    inverse: Option<bool>,
}

/// Whether `s` fits `parts`, filling `found` (backtracking over the
/// alternatives and digit runs; templates have a handful of parts).
fn matches(parts: &[Part], s: &str, found: &mut Found) -> bool {
    let Some((first, rest)) = parts.split_first() else {
        return s.is_empty();
    };
    match first {
        Part::Text(t) => s
            .strip_prefix(t.as_str())
            .is_some_and(|r| matches(rest, r, found)),
        Part::Axis(names) | Part::Inverse(names) => {
            for (i, spelling) in names.iter().enumerate() {
                if let Some(r) = s.strip_prefix(spelling.as_str()) {
                    let mut f = *found;
                    if matches!(first, Part::Axis(_)) {
                        f.axis = Some(if i == 0 { Axis::Column } else { Axis::Row });
                    } else {
                        f.inverse = Some(i == 1);
                    }
                    if matches(rest, r, &mut f) {
                        *found = f;
                        return true;
                    }
                }
            }
            false
        }
        Part::Bit { from_lsb, first } => {
            let digits = s.bytes().take_while(u8::is_ascii_digit).count().min(9);
            for len in (1..=digits).rev() {
                let mut f = *found;
                f.bit = Some((s[..len].parse().expect("digits"), *from_lsb, *first));
                if matches(rest, &s[len..], &mut f) {
                    *found = f;
                    return true;
                }
            }
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout() -> GrayCodeLayout {
        let mut l = GrayCodeLayout::opencv(1280, 800);
        l.bits = [Some(11), Some(11)];
        l
    }

    #[test]
    fn names_map_to_roles() {
        let t = FrameNames::parse("cap_{axis:x|y}_{bit:lsb}{inverse:|_inv}.png").unwrap();
        let l = layout();
        let role = |n: &str| t.role(n, &l).unwrap();
        assert_eq!(
            role("cap_y_3_inv.png"),
            Some(FrameRole::Pattern {
                axis: Axis::Row,
                bit: 7,
                inverse: true
            })
        );
        assert_eq!(
            role("cap_x_010.png"),
            Some(FrameRole::Pattern {
                axis: Axis::Column,
                bit: 0,
                inverse: false
            })
        );
        assert_eq!(role("white.png"), None);
        assert_eq!(role("cap_z_3.png"), None);
        let e = t.role("cap_x_11.png", &l).unwrap_err().to_string();
        assert!(
            e.contains("cap_x_11.png names column bit 11 but the layout has 11 column bits"),
            "{e}"
        );
        // Digits next to digits: the bit is the run the rest of the name allows.
        let t = FrameNames::parse("f{bit:msb1}0{inverse}.jpg").unwrap();
        assert_eq!(
            t.role("f1101.jpg", &l).unwrap(),
            Some(FrameRole::Pattern {
                axis: Axis::Column,
                bit: 10,
                inverse: true
            })
        );
    }

    #[test]
    fn bad_templates_are_explained() {
        for (t, want) in [
            ("a{axis}.png", "exactly one `{bit}`"),
            ("{bit}{colour}", "unknown field `{colour}`"),
            ("{bit:mid}", "expected msb, lsb"),
            ("{bit}{axis:x}", "two different spellings"),
            ("{bit", "without its `}`"),
        ] {
            let e = FrameNames::parse(t).unwrap_err().to_string();
            assert!(e.contains(want), "{t}: {e}");
        }
    }
}
