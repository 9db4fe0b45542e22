//! Opening a capture folder: its manifest (`capture.toml` or `capture.json`)
//! and its image files.

use std::path::{Path, PathBuf};

use crate::manifest::{CaptureManifest, MANIFEST_FORMAT, MANIFEST_VERSION};
use crate::{frames, AcquireError};

/// Manifest file names looked for, in order.
pub const MANIFEST_NAMES: &[&str] = &["capture.toml", "capture.json"];

/// A capture folder with its manifest.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    pub dir: PathBuf,
    /// Where the manifest was read from.
    pub manifest_path: PathBuf,
    pub manifest: CaptureManifest,
}

impl Capture {
    /// Reads the manifest of a capture folder. The error names the folder
    /// when no manifest is present and the file and key when it is malformed.
    pub fn open(dir: &Path) -> Result<Self, AcquireError> {
        if !dir.is_dir() {
            return Err(AcquireError::Io {
                path: dir.to_path_buf(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "not a folder"),
            });
        }
        let path = MANIFEST_NAMES
            .iter()
            .map(|n| dir.join(n))
            .find(|p| p.is_file())
            .ok_or_else(|| AcquireError::Manifest {
                path: dir.to_path_buf(),
                message: format!(
                    "no manifest ({}) in this folder",
                    MANIFEST_NAMES.join(" or ")
                ),
            })?;
        let manifest = read_manifest(&path)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest_path: path,
            manifest,
        })
    }

    /// The folder's image files in name order.
    pub fn images_in_name_order(&self) -> Result<Vec<PathBuf>, AcquireError> {
        frames::list_images(&self.dir)
    }
}

impl Capture {
    /// The Gray-code layout and frames of this capture: the manifest's
    /// explicit frame list when it has one, else its `files` (or the folder's
    /// images in name order) paired with the layout's frame order. The error
    /// names what is missing.
    pub fn graycode_frames(
        &self,
    ) -> Result<(crate::GrayCodeLayout, crate::FileFrames), AcquireError> {
        let g = self
            .manifest
            .graycode
            .as_ref()
            .ok_or_else(|| AcquireError::Manifest {
                path: self.manifest_path.clone(),
                message: "not a Gray-code capture (no [graycode] table)".into(),
            })?;
        let layout = crate::GrayCodeLayout {
            projector_width: g.projector[0],
            projector_height: g.projector[1],
            order: g.order,
            rows: g.rows,
            white_black: g.white_black,
            centred: g.centred,
            bits: g.bits.map_or([None, None], |b| [Some(b[0]), Some(b[1])]),
            bit_order: g.bit_order,
            code: g.code,
            inverses: g.inverses,
        };
        layout.validate().map_err(|e| AcquireError::Manifest {
            path: self.manifest_path.clone(),
            message: e.to_string(),
        })?;
        let in_manifest = |e: AcquireError| AcquireError::Manifest {
            path: self.manifest_path.clone(),
            message: e.to_string(),
        };
        let frames = if let Some(template) = &g.names {
            let names = crate::graycode::FrameNames::parse(template).map_err(in_manifest)?;
            let mut ff = names
                .frames(&layout, &frames::list_images(&self.dir)?)
                .map_err(in_manifest)?;
            if layout.white_black {
                for (role, file, key) in [
                    (crate::FrameRole::White, &g.white, "white"),
                    (crate::FrameRole::Black, &g.black, "black"),
                ] {
                    let file = file.as_ref().ok_or_else(|| AcquireError::Manifest {
                        path: self.manifest_path.clone(),
                        message: format!(
                            "`names` covers the patterns; say which file is the {key} frame \
                             (`{key} = \"…\"`) or set white_black = false"
                        ),
                    })?;
                    ff.files.insert(role, self.dir.join(file));
                }
            }
            crate::graycode::check_complete(&layout, &ff)?;
            ff
        } else if !g.frames.is_empty() {
            let mut files = std::collections::HashMap::new();
            for f in &g.frames {
                if files.insert(f.role, self.dir.join(&f.file)).is_some() {
                    return Err(AcquireError::Manifest {
                        path: self.manifest_path.clone(),
                        message: format!(
                            "frame role `{}` is listed twice (second time for {})",
                            crate::graycode::describe_role(f.role),
                            f.file.display()
                        ),
                    });
                }
            }
            let ff = crate::FileFrames { files };
            crate::graycode::check_complete(&layout, &ff)?;
            ff
        } else if !g.files.is_empty() {
            crate::FileFrames::in_order(
                &layout,
                g.files.iter().map(|f| self.dir.join(f)).collect(),
            )?
        } else {
            crate::FileFrames::in_name_order(&layout, &self.dir)?
        };
        refuse_repeated_files(&self.manifest_path, &frames)?;
        for p in frames.files.values() {
            if !p.is_file() {
                return Err(AcquireError::Manifest {
                    path: self.manifest_path.clone(),
                    message: format!("frame file {} does not exist", p.display()),
                });
            }
        }
        Ok((layout, frames))
    }
}

/// Refuses a frame list that names one file for two roles (so another frame
/// is missing while the capture still decodes, badly), naming both roles.
fn refuse_repeated_files(manifest: &Path, frames: &crate::FileFrames) -> Result<(), AcquireError> {
    let mut by_file: Vec<(&PathBuf, crate::FrameRole)> =
        frames.files.iter().map(|(r, p)| (p, *r)).collect();
    let role = |r: crate::FrameRole| crate::graycode::describe_role(r);
    by_file.sort_by(|a, b| a.0.cmp(b.0).then_with(|| role(a.1).cmp(&role(b.1))));
    for pair in by_file.windows(2) {
        if pair[0].0 == pair[1].0 {
            return Err(AcquireError::Manifest {
                path: manifest.to_path_buf(),
                message: format!(
                    "{} is listed twice, as the {} and the {} frame; each frame needs its own file",
                    pair[0].0.display(),
                    role(pair[0].1),
                    role(pair[1].1)
                ),
            });
        }
    }
    Ok(())
}

/// A TOML parse error of `text` on one line: `line L, column C: reason`
/// (the parser's own message spans several lines with a source excerpt).
pub fn toml_error_line(text: &str, e: &toml::de::Error) -> String {
    let reason = e.message().trim().replace('\n', "; ");
    match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.chars().rev().take_while(|&c| c != '\n').count() + 1;
            format!("line {line}, column {column}: {reason}")
        }
        None => reason,
    }
}

/// Parses and checks a manifest file (TOML or JSON by extension).
pub fn read_manifest(path: &Path) -> Result<CaptureManifest, AcquireError> {
    let text = std::fs::read_to_string(path).map_err(|source| AcquireError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |message: String| AcquireError::Manifest {
        path: path.to_path_buf(),
        message,
    };
    let m: CaptureManifest = if path.extension().is_some_and(|e| e == "json") {
        serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?
    } else {
        toml::from_str(&text).map_err(|e| bad(toml_error_line(&text, &e)))?
    };
    if m.format != MANIFEST_FORMAT || m.version != MANIFEST_VERSION {
        return Err(AcquireError::UnsupportedVersion {
            path: path.to_path_buf(),
            expected: format!("{MANIFEST_FORMAT} version {MANIFEST_VERSION}"),
            found: format!("{} version {}", m.format, m.version),
        });
    }
    match m.kind {
        crate::CaptureKind::Graycode if m.graycode.is_none() => {
            return Err(bad("kind = \"graycode\" needs a [graycode] table".into()))
        }
        crate::CaptureKind::Shadow if m.shadow.is_none() => {
            return Err(bad("kind = \"shadow\" needs a [shadow] table".into()))
        }
        _ => {}
    }
    Ok(m)
}

/// Writes a manifest as TOML, atomically (temp file + rename).
pub fn write_manifest(path: &Path, m: &CaptureManifest) -> Result<(), AcquireError> {
    let text = toml::to_string_pretty(m).map_err(|e| AcquireError::Manifest {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    crate::atomic::write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graycode::{Axis, FrameRole, LayoutOrder};
    use crate::manifest::{FrameEntry, GrayCodeManifest};
    use crate::CaptureKind;

    fn sample() -> CaptureManifest {
        CaptureManifest {
            format: MANIFEST_FORMAT.into(),
            version: MANIFEST_VERSION,
            kind: CaptureKind::Graycode,
            graycode: Some(GrayCodeManifest {
                projector: [1024, 768],
                order: LayoutOrder::Opencv,
                rows: true,
                white_black: true,
                centred: false,
                bits: None,
                bit_order: Default::default(),
                code: Default::default(),
                inverses: true,
                names: None,
                white: None,
                black: None,
                files: vec![],
                frames: vec![
                    FrameEntry {
                        file: "w.png".into(),
                        role: FrameRole::White,
                    },
                    FrameEntry {
                        file: "c3i.png".into(),
                        role: FrameRole::Pattern {
                            axis: Axis::Column,
                            bit: 3,
                            inverse: true,
                        },
                    },
                ],
            }),
            shadow: None,
        }
    }

    #[test]
    fn manifest_round_trips_through_toml_and_json() {
        let dir = tempfile::tempdir().unwrap();
        let m = sample();
        let p = dir.path().join("capture.toml");
        write_manifest(&p, &m).unwrap();
        assert_eq!(read_manifest(&p).unwrap(), m);
        let pj = dir.path().join("capture.json");
        std::fs::write(&pj, serde_json::to_string(&m).unwrap()).unwrap();
        assert_eq!(read_manifest(&pj).unwrap(), m);
        let c = Capture::open(dir.path()).unwrap();
        assert_eq!(c.manifest_path, p);
    }

    #[test]
    fn bad_manifests_name_the_problem() {
        let dir = tempfile::tempdir().unwrap();
        let e = Capture::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("no manifest"), "{e}");
        let p = dir.path().join("capture.toml");
        std::fs::write(
            &p,
            "format = \"genscan-capture\"\nversion = 9\nkind = \"shadow\"\n",
        )
        .unwrap();
        let e = read_manifest(&p).unwrap_err().to_string();
        assert!(e.contains("version 9"), "{e}");
        std::fs::write(
            &p,
            "format = \"genscan-capture\"\nversion = 1\nkind = \"graycode\"\nbogus = 1\n",
        )
        .unwrap();
        let e = read_manifest(&p).unwrap_err().to_string();
        assert!(e.contains("bogus"), "{e}");
    }
}
