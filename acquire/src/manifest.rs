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
//! # optional: another tool's layout
//! bits = [11, 11]           # per axis (default ceil(log2 size))
//! bit_order = "lsb"         # capture order: "msb" (default) or "lsb" first
//! code = "binary"           # or "gray" (default)
//! inverses = false          # default true; without, bits are read against (white + black)/2
//! # optional: file names saying what each frame is (see `graycode::FrameNames`)
//! names = "cap_{axis:x|y}_{bit:lsb}{inverse:|_inv}.png"
//! white = "white.png"       # with `names`, when white/black are captured
//! black = "black.png"
//! # optional instead of `order`: every frame with its role
//! # [[graycode.frame]]
//! # file = "w.png"
//! # role = "white"
//! ```

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::graycode::{BitOrder, Code, FrameRole, LayoutOrder};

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
    /// Bits per axis (columns, rows); default ceil(log2 size).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bits: Option<[u32; 2]>,
    /// Capture order of the bits.
    #[serde(default, skip_serializing_if = "is_default")]
    pub bit_order: BitOrder,
    /// Gray or plain binary coding.
    #[serde(default, skip_serializing_if = "is_default")]
    pub code: Code,
    /// Whether each pattern is followed by its inverse.
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub inverses: bool,
    /// A file-name template with `{axis}`, `{bit}` and `{inverse}` fields
    /// naming each pattern frame (see `graycode::FrameNames`); overrides
    /// `order` and `files`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub names: Option<String>,
    /// With `names`: the white and black frames' files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub white: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub black: Option<PathBuf>,
    /// Image files in capture order; empty means the folder's images in name order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<PathBuf>,
    /// Explicit frame list (file + role); overrides `order` and `files`.
    #[serde(default, skip_serializing_if = "Vec::is_empty", rename = "frame")]
    pub frames: Vec<FrameEntry>,
}

impl GrayCodeManifest {
    /// The manifest table describing `layout`, frames in layout order
    /// (the folder's images in name order until `files` is set).
    pub fn from_layout(layout: &crate::GrayCodeLayout) -> Self {
        use crate::graycode::Axis;
        let bits = [layout.bits(Axis::Column), layout.bits(Axis::Row)];
        let min = [layout.min_bits(Axis::Column), layout.min_bits(Axis::Row)];
        Self {
            projector: [layout.projector_width, layout.projector_height],
            order: layout.order,
            rows: layout.rows,
            white_black: layout.white_black,
            centred: layout.centred,
            bits: (bits != min).then_some(bits),
            bit_order: layout.bit_order,
            code: layout.code,
            inverses: layout.inverses,
            names: None,
            white: None,
            black: None,
            files: Vec::new(),
            frames: Vec::new(),
        }
    }
}

fn yes() -> bool {
    true
}

fn is_true(b: &bool) -> bool {
    *b
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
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
/// contrast_threshold = 0.2      # optional: Imax − Imin, 0–1 scale (default: chosen from the sweep)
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
/// Regions (optional): two object-free boxes (or rows: boxes one pixel
/// tall work but give fewer crossings) on the desk for the desk + lamp
/// configuration, or one box on each of two planes (desk + wall) for the
/// two-plane one. Without any, triangulation chooses them on the
/// calibration's reference planes from the decoded shadow times.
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
    /// configuration) or one on each of two planes; empty: chosen
    /// automatically.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub regions: Vec<ReferenceRegion>,
    /// Minimum Imax − Imin on a 0–1 scale; `None`: chosen from the sweep's
    /// contrast histogram.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contrast_threshold: Option<f64>,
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
