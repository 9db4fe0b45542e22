//! Where decoder frames come from: files on disk (a capture folder) or
//! frames already in memory (tests, benchmarks, renderers). The decoder asks
//! for frames by role, in the order it needs them, so it can stream.

use std::collections::HashMap;
use std::path::PathBuf;

use rayon::prelude::*;

use super::{FrameRole, GrayCodeLayout};
use crate::{frames, AcquireError, Frame};

/// A Gray-code capture's frames, addressable by role.
pub trait FrameSource: Sync {
    /// Whether the capture holds a frame with this role.
    fn has(&self, role: FrameRole) -> bool;
    /// Loads the frame with this role.
    fn load(&self, role: FrameRole) -> Result<Frame, AcquireError>;
    /// A name for the frame in messages (its file name).
    fn label(&self, role: FrameRole) -> String;
}

/// Checks that a source holds every frame a layout needs; the error lists
/// the missing roles.
pub fn check_complete(layout: &GrayCodeLayout, src: &dyn FrameSource) -> Result<(), AcquireError> {
    let missing: Vec<String> = layout
        .frames()
        .into_iter()
        .filter(|r| !src.has(*r))
        .map(describe_role)
        .collect();
    if missing.is_empty() {
        return Ok(());
    }
    let shown: Vec<&str> = missing.iter().take(6).map(|s| s.as_str()).collect();
    Err(AcquireError::MissingFrames {
        expected: layout.frames().len(),
        missing: format!(
            "{}{}",
            shown.join(", "),
            if missing.len() > 6 {
                format!(" and {} more", missing.len() - 6)
            } else {
                String::new()
            }
        ),
    })
}

/// A role in words: "white", "column bit 3 inverse".
pub fn describe_role(r: FrameRole) -> String {
    match r {
        FrameRole::White => "white".into(),
        FrameRole::Black => "black".into(),
        FrameRole::Pattern { axis, bit, inverse } => format!(
            "{} bit {bit}{}",
            match axis {
                super::Axis::Column => "column",
                super::Axis::Row => "row",
            },
            if inverse { " inverse" } else { "" }
        ),
    }
}

/// A layout in words: "a 1280x800 projector: 11 column bits, 11 row bits,
/// each with its inverse, white, black".
pub fn describe_layout(l: &GrayCodeLayout) -> String {
    let mut s = format!(
        "a {}x{} projector: {} column bits",
        l.projector_width,
        l.projector_height,
        l.bits(super::Axis::Column)
    );
    if l.rows {
        s.push_str(&format!(", {} row bits", l.bits(super::Axis::Row)));
    }
    s.push_str(if l.inverses {
        ", each with its inverse"
    } else {
        " without inverses"
    });
    if l.white_black {
        s.push_str(", white, black");
    }
    s
}

/// Frames as image files, one per role.
#[derive(Debug, Clone, PartialEq)]
pub struct FileFrames {
    pub files: HashMap<FrameRole, PathBuf>,
}

impl FileFrames {
    /// Pairs image files, in capture order, with the layout's frame roles.
    /// The counts must match exactly.
    pub fn in_order(layout: &GrayCodeLayout, files: Vec<PathBuf>) -> Result<Self, AcquireError> {
        let roles = layout.frames();
        if files.len() != roles.len() {
            let dir = files
                .first()
                .and_then(|p| p.parent())
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "capture".into());
            return Err(AcquireError::FrameCount {
                dir,
                images: files.len(),
                needs: roles.len(),
                layout: describe_layout(layout),
            });
        }
        Ok(Self {
            files: roles.into_iter().zip(files).collect(),
        })
    }

    /// The images of a folder in name order, paired with the layout's roles.
    pub fn in_name_order(
        layout: &GrayCodeLayout,
        dir: &std::path::Path,
    ) -> Result<Self, AcquireError> {
        let files = frames::list_images(dir)?;
        if files.is_empty() {
            return Err(AcquireError::MissingFrames {
                expected: layout.frames().len(),
                missing: format!("{} holds no images", dir.display()),
            });
        }
        Self::in_order(layout, files)
    }
}

impl FrameSource for FileFrames {
    fn has(&self, role: FrameRole) -> bool {
        self.files.contains_key(&role)
    }

    fn load(&self, role: FrameRole) -> Result<Frame, AcquireError> {
        let p = self
            .files
            .get(&role)
            .ok_or_else(|| AcquireError::MissingFrames {
                expected: 1,
                missing: describe_role(role),
            })?;
        frames::load_frame(p)
    }

    fn label(&self, role: FrameRole) -> String {
        self.files
            .get(&role)
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| describe_role(role))
    }
}

/// Frames held in memory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MemoryFrames {
    pub frames: HashMap<FrameRole, Frame>,
}

impl MemoryFrames {
    /// Renders an idealised capture: camera pixel (x, y) sees the projector
    /// point `map(x, y)` (continuous projector pixel coordinates, pixel
    /// centres at integers). Each camera pixel averages `samples`² sub-pixel
    /// looks (so stripe edges fall between pixels as in a real camera); lit
    /// projector pixels give 0.8, unlit 0.1, points off the projector 0.1.
    pub fn render<F>(layout: &GrayCodeLayout, width: u32, height: u32, samples: u32, map: F) -> Self
    where
        F: Fn(f64, f64) -> (f64, f64) + Sync,
    {
        let s = samples.max(1);
        let frames = layout
            .frames()
            .into_par_iter()
            .map(|role| {
                let mut data = vec![0f32; width as usize * height as usize];
                for (i, v) in data.iter_mut().enumerate() {
                    let (x, y) = ((i % width as usize) as f64, (i / width as usize) as f64);
                    let mut lit = 0u32;
                    for sy in 0..s {
                        for sx in 0..s {
                            let dx = (sx as f64 + 0.5) / s as f64 - 0.5;
                            let dy = (sy as f64 + 0.5) / s as f64 - 0.5;
                            let (u, v) = map(x + dx, y + dy);
                            let (pu, pv) = ((u + 0.5).floor(), (v + 0.5).floor());
                            if pu >= 0.0
                                && pv >= 0.0
                                && pu < layout.projector_width as f64
                                && pv < layout.projector_height as f64
                                && layout.is_lit(role, pu as u32, pv as u32)
                            {
                                lit += 1;
                            }
                        }
                    }
                    *v = 0.1 + 0.7 * lit as f32 / (s * s) as f32;
                }
                (
                    role,
                    Frame {
                        width,
                        height,
                        bit_depth: 16,
                        data,
                    },
                )
            })
            .collect();
        Self { frames }
    }
}

impl FrameSource for MemoryFrames {
    fn has(&self, role: FrameRole) -> bool {
        self.frames.contains_key(&role)
    }

    fn load(&self, role: FrameRole) -> Result<Frame, AcquireError> {
        self.frames
            .get(&role)
            .cloned()
            .ok_or_else(|| AcquireError::MissingFrames {
                expected: 1,
                missing: describe_role(role),
            })
    }

    fn label(&self, role: FrameRole) -> String {
        format!("frame `{}`", describe_role(role))
    }
}
