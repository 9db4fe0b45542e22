//! The capture manifest: `capture.toml` (or `capture.json`) beside the
//! images. It states the kind of capture and which frame is which.
//!
//! ```toml
//! format = "genscan-capture"
//! version = 1
//! kind = "graycode"
//!
//! [graycode]
//! projector = [1024, 768]
//! order = "opencv"          # or "genscan"
//! rows = true
//! white_black = true
//! centred = false
//! # optional: the image files in capture order (default: the folder's
//! # images in name order)
//! files = ["graycode_00.png", "..."]
//! # optional instead of `order`: every frame with its role
//! # [[graycode.frame]]
//! # file = "w.png"
//! # role = "white"
//! ```

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::graycode::{FrameRole, LayoutOrder};

/// The manifest's format name.
pub const MANIFEST_FORMAT: &str = "genscan-capture";
/// The manifest version this build writes and reads.
pub const MANIFEST_VERSION: u32 = 1;

/// Kind of capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CaptureKind {
    Graycode,
    Shadow,
}

/// The whole manifest file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaptureManifest {
    pub format: String,
    pub version: u32,
    pub kind: CaptureKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub graycode: Option<GrayCodeManifest>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shadow: Option<ShadowManifest>,
}

/// One explicitly listed frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameEntry {
    pub file: PathBuf,
    #[serde(flatten)]
    pub role: FrameRole,
}

/// The Gray-code part of a manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrayCodeManifest {
    /// Projector width and height in pixels.
    pub projector: [u32; 2],
    #[serde(default)]
    pub order: LayoutOrder,
    #[serde(default = "yes")]
    pub rows: bool,
    #[serde(default = "yes")]
    pub white_black: bool,
    #[serde(default)]
    pub centred: bool,
    /// Image files in capture order; empty means the folder's images in name order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<PathBuf>,
    /// Explicit frame list (file + role); overrides `order` and `files`.
    #[serde(default, skip_serializing_if = "Vec::is_empty", rename = "frame")]
    pub frames: Vec<FrameEntry>,
}

fn yes() -> bool {
    true
}

/// An axis-aligned pixel box, inclusive bounds: x0..=x1, y0..=y1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PixelBox {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

/// A region in which the shadow edge is located each frame, on a known
/// plane: `plane` names a reference plane of the calibration ("desk",
/// "wall", …).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceRegion {
    pub name: String,
    pub plane: String,
    #[serde(flatten)]
    pub area: PixelBox,
}

/// The shadow-sweep part of a manifest (`[shadow]` table). Field names are
/// stable: the synthetic renderer (genscan-datasets) writes them too.
///
/// ```toml
/// [shadow]
/// frames = [60, 150]            # 0-based, inclusive, into `files` (or the folder's images)
/// contrast_threshold = 0.2      # Imax − Imin, 0–1 scale
/// max_enter_leave_distance = 20.0   # optional, calibration units (default 2)
/// clip = [5, 5, 5, 553.8, 298.2, 353.2]   # optional [xmin, ymin, zmin, xmax, ymax, zmax]
/// clip_frame = "desk"           # optional: the clip box is in this fiducial rectangle's frame
/// fiducials = "fiducials.toml"  # optional: reference planes from fiducial corners
///
/// [[shadow.regions]]
/// name = "wall-box"
/// plane = "wall"                # a reference plane of the calibration (or of `fiducials`)
/// x0 = 112
/// y0 = 3
/// x1 = 400
/// y1 = 144
/// ```
///
/// Regions: two object-free boxes (or rows: boxes one pixel tall work but
/// give fewer crossings) on the desk for the desk + lamp configuration, or
/// one box on each of two planes (desk + wall) for the two-plane one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShadowManifest {
    /// Image files in capture order; empty means the folder's images in name order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<PathBuf>,
    /// First and last frame index (inclusive, 0-based into `files`) to use.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<[usize; 2]>,
    /// Reference regions for the shadow line: two on the desk (desk + lamp
    /// configuration) or one on each of two planes.
    pub regions: Vec<ReferenceRegion>,
    /// Minimum Imax − Imin on a 0–1 scale.
    pub contrast_threshold: f64,
    /// Optional clip box in the camera frame [xmin, ymin, zmin, xmax, ymax, zmax] (calibration units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip: Option<[f64; 6]>,
    /// The frame of `clip` when not the camera's: the name (`plane`) of a
    /// fiducial rectangle, whose frame has its origin at the bottom-left
    /// corner, x along the bottom edge, y along the left edge.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_frame: Option<String>,
    /// Largest distance between a pixel's entering- and leaving-edge points
    /// (calibration units) before it is rejected; default 5.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_enter_leave_distance: Option<f64>,
    /// A fiducial file (relative to the capture folder) whose rectangles
    /// define reference planes (genscan-calibration `fiducial` format).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fiducials: Option<PathBuf>,
}
