//! The scene description: a versioned TOML or JSON file (`format =
//! "genscan-scene"`, `version = 1`), every table `deny_unknown_fields` so a
//! misspelt key is an error, not a silent default.
//!
//! The world frame is the desk's: z up, the desk is `z = 0`, lengths in
//! millimetres. Cameras and projectors are placed by `eye`, `target` and `up`.
//!
//! ```toml
//! format = "genscan-scene"
//! version = 1
//! seed = 7
//! ambient = 0.05
//!
//! [camera]
//! size = [320, 240]
//! fov_deg = 50.0
//! eye = [0.0, -420.0, 380.0]
//! target = [0.0, 20.0, 0.0]
//!
//! [desk]
//! albedo = 0.6
//!
//! [[object]]
//! name = "ball"
//! position = [0.0, 0.0, 60.0]
//! shape = { kind = "sphere", radius = 60.0 }
//! ```

use std::path::{Path, PathBuf};

use genscan_acquire::graycode::{BitOrder, Code};
use genscan_acquire::LayoutOrder;
use genscan_calibration::{Camera, Distortion, Pose};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::texture::Texture;
use crate::DatasetError;

/// The scene file's format name.
pub const SCENE_FORMAT: &str = "genscan-scene";
/// The scene file version this build reads and writes.
pub const SCENE_VERSION: u32 = 1;

fn one() -> f64 {
    1.0
}
fn eight() -> u8 {
    8
}
fn two() -> u32 {
    2
}
fn up_z() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
fn yes() -> bool {
    true
}

/// A whole scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub format: String,
    pub version: u32,
    /// Seed of every random choice (noise, board poses, jitter).
    #[serde(default)]
    pub seed: u64,
    /// Uniform ambient irradiance (on the same scale as the lights).
    #[serde(default)]
    pub ambient: f64,
    /// Radiance of rays that hit nothing.
    #[serde(default)]
    pub background: f64,
    pub camera: CameraSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projector: Option<ProjectorSpec>,
    #[serde(default)]
    pub graycode: GrayCodeSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lamp: Option<LampSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stick: Option<StickSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub desk: Option<DeskSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall: Option<WallSpec>,
    #[serde(default, rename = "object", skip_serializing_if = "Vec::is_empty")]
    pub objects: Vec<ObjectSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub board: Option<BoardSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pencil: Option<PencilSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turntable: Option<TurntableSpec>,
}

/// The camera: intrinsics (by field of view or explicitly), distortion,
/// placement and sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    pub size: [u32; 2],
    /// Horizontal field of view; gives fx = fy and a centred principal point
    /// when `fx` is absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cy: Option<f64>,
    #[serde(default)]
    pub distortion: Distortion,
    pub eye: [f64; 3],
    pub target: [f64; 3],
    #[serde(default = "up_z")]
    pub up: [f64; 3],
    /// Linear gain from scene radiance to the sensor's 0–1 range.
    #[serde(default = "one")]
    pub exposure: f64,
    /// 8 or 16.
    #[serde(default = "eight")]
    pub bit_depth: u8,
    /// Encoding gamma: stored = linear^(1/gamma).
    #[serde(default = "one")]
    pub gamma: f64,
    /// Gaussian read noise σ on the 0–1 scale.
    #[serde(default)]
    pub read_noise: f64,
    /// Shot noise: σ = shot_noise · √signal (signal on the 0–1 scale).
    #[serde(default)]
    pub shot_noise: f64,
    /// Lens blur: Gaussian σ in pixels.
    #[serde(default)]
    pub blur: f64,
    /// n: n×n stratified rays per pixel.
    #[serde(default = "two")]
    pub supersampling: u32,
    /// Frames stored as baseline JPEG of this quality (1–100, 8-bit only)
    /// instead of PNG, as a phone or webcam writes them: block artefacts
    /// and quantised detail a decoder must cope with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jpeg_quality: Option<u8>,
    /// Frame-to-frame exposure flicker: each frame's gain is multiplied by
    /// `1 + flicker · g`, g a standard normal number per frame (mains-lit
    /// rooms, auto-exposure hunting). Zero for a steady exposure.
    #[serde(default)]
    pub flicker: f64,
}

/// The projector: intrinsics, placement and optics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProjectorSpec {
    pub size: [u32; 2],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cy: Option<f64>,
    #[serde(default)]
    pub distortion: Distortion,
    pub eye: [f64; 3],
    pub target: [f64; 3],
    #[serde(default = "up_z")]
    pub up: [f64; 3],
    /// Pattern blur (defocus): Gaussian σ in projector pixels.
    #[serde(default)]
    pub blur: f64,
    /// Pixel value → emitted light: black + (1 − black)·value^gamma.
    #[serde(default = "one")]
    pub gamma: f64,
    /// Light emitted for a black pixel, as a fraction of white.
    #[serde(default)]
    pub black_level: f64,
    /// Irradiance of a white pixel at `reference_distance`, facing it.
    #[serde(default = "one")]
    pub brightness: f64,
    /// Distance at which `brightness` holds (inverse-square fall-off).
    #[serde(default = "reference_distance")]
    pub reference_distance: f64,
}

fn reference_distance() -> f64 {
    500.0
}

/// Which Gray-code sequence to project.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrayCodeSpec {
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
    /// Capture order of the bits: "msb" (default) or "lsb" first.
    #[serde(default)]
    pub bit_order: BitOrder,
    /// "gray" (default) or "binary".
    #[serde(default)]
    pub code: Code,
    #[serde(default = "yes")]
    pub inverses: bool,
}

impl Default for GrayCodeSpec {
    fn default() -> Self {
        Self {
            order: LayoutOrder::Opencv,
            rows: true,
            white_black: true,
            centred: false,
            bits: None,
            bit_order: BitOrder::Msb,
            code: Code::Gray,
            inverses: true,
        }
    }
}

/// A desk lamp: a sphere of light. A radius > 0 gives penumbrae, found by
/// sampling the lamp's disc.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LampSpec {
    pub position: [f64; 3],
    #[serde(default)]
    pub radius: f64,
    #[serde(default = "one")]
    pub brightness: f64,
    #[serde(default = "reference_distance")]
    pub reference_distance: f64,
    /// Points sampled on the lamp's disc when radius > 0 (1..=32).
    #[serde(default = "lamp_samples")]
    pub samples: u32,
}

fn lamp_samples() -> u32 {
    16
}

/// The stick whose shadow sweeps the scene: a thin cylinder translated at
/// constant speed from `start` (its centre at frame 0) to `end` (its centre
/// at the last frame). Frame i's exposure is centred on time t = i and lasts
/// `exposure` frame periods; the shadow is integrated over it (motion blur).
/// The stick is held out of the camera's view (camera rays ignore it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StickSpec {
    pub radius: f64,
    pub length: f64,
    /// Axis direction (any length).
    pub direction: [f64; 3],
    pub start: [f64; 3],
    pub end: [f64; 3],
    pub frames: u32,
    #[serde(default = "exposure")]
    pub exposure: f64,
    /// Axis direction at the last frame, when the stick also turns: the
    /// axis rotates from `direction` to this, by an angle growing as the
    /// square of the time (a hand tilting the stick more and more). A stick
    /// kept parallel to itself casts shadow planes that all share the line
    /// through the lamp along it, and so does one turning uniformly while
    /// it moves (to first order).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_direction: Option<[f64; 3]>,
    /// Uneven sweep speed, as a hand moves: the speed along the path is
    /// `v · (1 + a · cos(2π t / P))`, `a` this relative amplitude (0–0.9)
    /// and P a third of the sweep. Zero for a uniform sweep.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub speed_variation: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn exposure() -> f64 {
    0.9
}

/// The desk: the plane z = 0 of the world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeskSpec {
    #[serde(default = "desk_albedo")]
    pub albedo: f64,
    /// Finite size [x, y] centred on the origin; infinite when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub texture: Option<Texture>,
}

fn desk_albedo() -> f64 {
    0.6
}

/// A back wall: the vertical plane y = `distance`, facing −y (the camera).
/// Its texture's u runs along world x and v along world z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    pub distance: f64,
    #[serde(default = "desk_albedo")]
    pub albedo: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub texture: Option<Texture>,
}

/// An object: a shape with a pose (world frame) and an albedo or texture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    pub shape: ShapeSpec,
    /// The object's local origin in the world.
    pub position: [f64; 3],
    /// Rotation as an axis-angle vector in degrees (world ← local).
    #[serde(default)]
    pub rotation_deg: [f64; 3],
    #[serde(default = "object_albedo")]
    pub albedo: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub texture: Option<Texture>,
}

fn object_albedo() -> f64 {
    0.75
}

impl ObjectSpec {
    /// `T_world_object`.
    pub fn pose(&self) -> Pose {
        Pose::from_axis_angle(
            Vector3::from(self.rotation_deg).map(f64::to_radians),
            Vector3::from(self.position),
        )
    }
}

/// Shape kinds and their parameters (local frame; see [`crate::shape`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum ShapeSpec {
    /// A rectangle in local z = 0.
    Plane {
        size: [f64; 2],
    },
    Sphere {
        radius: f64,
    },
    /// Around local z, centred on the origin.
    Cylinder {
        radius: f64,
        height: f64,
    },
    Box {
        size: [f64; 3],
    },
    Torus {
        major: f64,
        minor: f64,
    },
    /// A PLY or OBJ file (relative paths are relative to the scene file).
    Mesh {
        file: PathBuf,
        #[serde(default = "one")]
        scale: f64,
    },
    /// One of genscan-fit's truth generative models ("spoon", "banana",
    /// "bowl"), tessellated on a `resolution = [nu, nv]` grid.
    Generative {
        name: String,
        #[serde(default = "model_resolution")]
        resolution: [u32; 2],
    },
    /// A fitted model file (`*.model.json` from genscan-fit), tessellated.
    Model {
        file: PathBuf,
        #[serde(default = "model_resolution")]
        resolution: [u32; 2],
    },
}

fn model_resolution() -> [u32; 2] {
    [96, 64]
}

/// A calibration board (checkerboard and procam-board renders) and how its
/// seeded random poses are drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardSpec {
    /// Inner corners [cols, rows].
    pub corners: [u32; 2],
    pub square: f64,
    pub views: u32,
    /// Distance range of the board centre from the camera.
    pub distance: [f64; 2],
    /// Largest tilt of the board normal away from the viewing axis.
    #[serde(default = "tilt")]
    pub max_tilt_deg: f64,
    /// Pixels every corner keeps from the image border.
    #[serde(default = "margin")]
    pub margin_px: f64,
    /// Share of the image width and height over which board centres are
    /// drawn, around the image centre: 0.4 keeps boards in the middle, 1.0
    /// lets them reach the image corners, as a distortion calibration needs.
    #[serde(default = "centre_spread")]
    pub centre_spread: f64,
    /// 0: poses drawn at random. N > 0: each view keeps, of N random
    /// candidates, the one that best covers the image parts earlier views
    /// left empty (what a user is told to do for a distortion calibration).
    #[serde(default)]
    pub coverage_candidates: u32,
}

fn tilt() -> f64 {
    35.0
}
fn centre_spread() -> f64 {
    0.4
}
fn margin() -> f64 {
    8.0
}

/// Pencil shots for lamp calibration: a pencil of `height` standing on the
/// desk at `shots` seeded places inside `area` = [xmin, ymin, xmax, ymax].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PencilSpec {
    pub height: f64,
    #[serde(default = "pencil_radius")]
    pub radius: f64,
    pub shots: u32,
    pub area: [f64; 4],
}

fn pencil_radius() -> f64 {
    3.5
}

/// A turntable: the objects rotate about the vertical axis through `center`
/// by `step_deg` per view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurntableSpec {
    pub views: u32,
    #[serde(default)]
    pub center: [f64; 2],
    pub step_deg: f64,
}

fn finite(field: &str, v: &[f64]) -> Result<(), DatasetError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(DatasetError::invalid(field, format!("{v:?} is not finite")))
    }
}

fn in_range(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), DatasetError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(DatasetError::invalid(
            field,
            format!("{v} must be in {lo}..={hi}"),
        ))
    }
}

fn positive(field: &str, v: f64) -> Result<(), DatasetError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(DatasetError::invalid(field, format!("{v} must be > 0")))
    }
}

/// Intrinsics from a size and either a field of view or explicit numbers.
fn intrinsics(
    field: &str,
    size: [u32; 2],
    fov: Option<f64>,
    f: [Option<f64>; 4],
    d: Distortion,
) -> Result<Camera, DatasetError> {
    let [w, h] = size;
    if w == 0 || h == 0 {
        return Err(DatasetError::invalid(
            format!("{field}.size"),
            format!("{w}x{h} must be positive"),
        ));
    }
    let fx = match (f[0], fov) {
        (Some(fx), _) => fx,
        (None, Some(fov)) => {
            in_range(&format!("{field}.fov_deg"), fov, 1.0, 170.0)?;
            (w as f64 / 2.0) / (fov.to_radians() / 2.0).tan()
        }
        (None, None) => {
            return Err(DatasetError::invalid(
                field,
                "give either fov_deg or fx (with optional fy, cx, cy)",
            ))
        }
    };
    let cam = Camera::new(
        w,
        h,
        fx,
        f[1].unwrap_or(fx),
        f[2].unwrap_or((w as f64 - 1.0) / 2.0),
        f[3].unwrap_or((h as f64 - 1.0) / 2.0),
    )
    .with_distortion(d);
    cam.validate(field)?;
    Ok(cam)
}

fn look_at(
    field: &str,
    eye: [f64; 3],
    target: [f64; 3],
    up: [f64; 3],
) -> Result<Pose, DatasetError> {
    finite(&format!("{field}.eye"), &eye)?;
    finite(&format!("{field}.target"), &target)?;
    finite(&format!("{field}.up"), &up)?;
    let z = Vector3::from(target) - Vector3::from(eye);
    let upv = Vector3::from(up);
    if z.norm() < 1e-9 || z.normalize().cross(&upv).norm() < 1e-6 * upv.norm().max(1e-300) {
        return Err(DatasetError::invalid(
            field,
            "eye and target must differ and the view direction must not be parallel to up",
        ));
    }
    Ok(Pose::look_at(Point3::from(eye), Point3::from(target), upv))
}

impl CameraSpec {
    /// The intrinsic model.
    pub fn camera(&self) -> Result<Camera, DatasetError> {
        intrinsics(
            "camera",
            self.size,
            self.fov_deg,
            [self.fx, self.fy, self.cx, self.cy],
            self.distortion,
        )
    }

    /// `T_cam_world`.
    pub fn pose(&self) -> Result<Pose, DatasetError> {
        look_at("camera", self.eye, self.target, self.up)
    }
}

impl ProjectorSpec {
    pub fn camera(&self) -> Result<Camera, DatasetError> {
        intrinsics(
            "projector",
            self.size,
            self.fov_deg,
            [self.fx, self.fy, self.cx, self.cy],
            self.distortion,
        )
    }

    /// `T_proj_world`.
    pub fn pose(&self) -> Result<Pose, DatasetError> {
        look_at("projector", self.eye, self.target, self.up)
    }
}

impl Scene {
    /// An empty scene with the given camera (ambient light only).
    pub fn new(camera: CameraSpec) -> Self {
        Self {
            format: SCENE_FORMAT.into(),
            version: SCENE_VERSION,
            seed: 0,
            ambient: 0.0,
            background: 0.0,
            camera,
            projector: None,
            graycode: GrayCodeSpec::default(),
            lamp: None,
            stick: None,
            desk: None,
            wall: None,
            objects: Vec::new(),
            board: None,
            pencil: None,
            turntable: None,
        }
    }

    /// Reads a scene file (TOML, or JSON by extension). Relative mesh paths
    /// are resolved against the file's folder. The scene is validated.
    pub fn read(path: &Path) -> Result<Self, DatasetError> {
        let text = std::fs::read_to_string(path).map_err(DatasetError::io(path))?;
        let bad = |message: String| DatasetError::SceneParse {
            path: path.to_path_buf(),
            message,
        };
        let mut s: Scene = if path.extension().is_some_and(|e| e == "json") {
            serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?
        } else {
            toml::from_str(&text).map_err(|e| bad(genscan_acquire::toml_error_line(&text, &e)))?
        };
        if s.format != SCENE_FORMAT || s.version != SCENE_VERSION {
            return Err(DatasetError::UnsupportedVersion {
                path: path.to_path_buf(),
                expected: format!("{SCENE_FORMAT} version {SCENE_VERSION}"),
                found: format!("{} version {}", s.format, s.version),
            });
        }
        let base = path.parent().unwrap_or(Path::new("."));
        for o in &mut s.objects {
            if let ShapeSpec::Mesh { file, .. } | ShapeSpec::Model { file, .. } = &mut o.shape {
                if file.is_relative() {
                    *file = base.join(&*file);
                }
            }
        }
        s.validate().map_err(|e| bad(e.to_string()))?;
        Ok(s)
    }

    /// The scene as TOML text.
    pub fn to_toml(&self) -> Result<String, DatasetError> {
        toml::to_string_pretty(self).map_err(|e| DatasetError::Encode {
            path: PathBuf::from("<scene>"),
            message: e.to_string(),
        })
    }

    /// Sets the camera image size, keeping the field of view: explicit
    /// intrinsics are scaled with the image (pixel centres preserved).
    pub fn with_size(mut self, width: u32, height: u32) -> Self {
        let c = &mut self.camera;
        let sx = width as f64 / c.size[0] as f64;
        let sy = height as f64 / c.size[1] as f64;
        c.fx = c.fx.map(|v| v * sx);
        c.fy = c.fy.map(|v| v * sy);
        c.cx = c.cx.map(|v| (v + 0.5) * sx - 0.5);
        c.cy = c.cy.map(|v| (v + 0.5) * sy - 0.5);
        c.size = [width, height];
        self
    }

    /// Checks everything a renderer relies on: numbers in range, objects in
    /// front of the camera, the lamp outside every object and above the
    /// desk, at least one frame.
    pub fn validate(&self) -> Result<(), DatasetError> {
        let c = &self.camera;
        let cam = c.camera()?;
        let pose = c.pose()?;
        if c.bit_depth != 8 && c.bit_depth != 16 {
            return Err(DatasetError::invalid(
                "camera.bit_depth",
                format!("{} must be 8 or 16", c.bit_depth),
            ));
        }
        positive("camera.exposure", c.exposure)?;
        in_range("camera.gamma", c.gamma, 0.1, 10.0)?;
        in_range("camera.read_noise", c.read_noise, 0.0, 1.0)?;
        in_range("camera.shot_noise", c.shot_noise, 0.0, 1.0)?;
        in_range("camera.flicker", c.flicker, 0.0, 0.5)?;
        if let Some(q) = c.jpeg_quality {
            if !(1..=100).contains(&q) || c.bit_depth != 8 {
                return Err(DatasetError::invalid(
                    "camera.jpeg_quality",
                    format!(
                        "{q} must be 1–100, with an 8-bit camera (bit_depth is {})",
                        c.bit_depth
                    ),
                ));
            }
        }
        in_range("camera.blur", c.blur, 0.0, 50.0)?;
        if !(1..=8).contains(&c.supersampling) {
            return Err(DatasetError::invalid(
                "camera.supersampling",
                format!("{} must be in 1..=8 (rays per pixel = n²)", c.supersampling),
            ));
        }
        let _ = cam;
        in_range("ambient", self.ambient, 0.0, 100.0)?;
        in_range("background", self.background, 0.0, 100.0)?;
        if let Some(p) = &self.projector {
            p.camera()?;
            p.pose()?;
            in_range("projector.blur", p.blur, 0.0, 50.0)?;
            in_range("projector.gamma", p.gamma, 0.1, 10.0)?;
            in_range("projector.black_level", p.black_level, 0.0, 1.0)?;
            in_range("projector.brightness", p.brightness, 0.0, 1e6)?;
            positive("projector.reference_distance", p.reference_distance)?;
        }
        if let Some(d) = &self.desk {
            in_range("desk.albedo", d.albedo, 0.0, 1.0)?;
            if let Some(s) = d.size {
                positive("desk.size[0]", s[0])?;
                positive("desk.size[1]", s[1])?;
            }
            if let Some(t) = &d.texture {
                t.validate("desk.texture")?;
            }
        }
        if let Some(w) = &self.wall {
            finite("wall.distance", &[w.distance])?;
            in_range("wall.albedo", w.albedo, 0.0, 1.0)?;
            if let Some(t) = &w.texture {
                t.validate("wall.texture")?;
            }
        }
        let mut shapes = Vec::with_capacity(self.objects.len());
        for (i, o) in self.objects.iter().enumerate() {
            let field = format!(
                "object[{i}]{}",
                o.name
                    .as_ref()
                    .map(|n| format!(" `{n}`"))
                    .unwrap_or_default()
            );
            finite(&format!("{field}.position"), &o.position)?;
            finite(&format!("{field}.rotation_deg"), &o.rotation_deg)?;
            in_range(&format!("{field}.albedo"), o.albedo, 0.0, 1.0)?;
            if let Some(t) = &o.texture {
                t.validate(&format!("{field}.texture"))?;
            }
            let shape = crate::world::build_shape(&o.shape).map_err(|e| match e {
                DatasetError::InvalidScene { field: f, message } => {
                    DatasetError::invalid(format!("{field}.shape.{f}"), message)
                }
                other => other,
            })?;
            // Behind the camera: the object's bounding-sphere centre in the
            // camera frame must have z > 0.
            let b = shape.bounds();
            let centre_w = o.pose().apply(&b.center());
            let centre_c = pose.apply(&centre_w);
            if centre_c.z <= 0.0 {
                return Err(DatasetError::invalid(
                    field,
                    format!(
                        "is behind the camera (its centre is at z = {:.1} mm in the camera frame; z must be > 0)",
                        centre_c.z
                    ),
                ));
            }
            shapes.push((field, o.pose(), shape));
        }
        if let Some(l) = &self.lamp {
            finite("lamp.position", &l.position)?;
            in_range("lamp.radius", l.radius, 0.0, 1e4)?;
            in_range("lamp.brightness", l.brightness, 0.0, 1e6)?;
            positive("lamp.reference_distance", l.reference_distance)?;
            if !(1..=32).contains(&l.samples) {
                return Err(DatasetError::invalid(
                    "lamp.samples",
                    format!("{} must be in 1..=32", l.samples),
                ));
            }
            let p = Point3::from(l.position);
            if self.desk.is_some() && p.z <= l.radius {
                return Err(DatasetError::invalid(
                    "lamp.position",
                    format!(
                        "z = {} is not above the desk (z = 0) by more than the lamp radius",
                        p.z
                    ),
                ));
            }
            for (field, pose, shape) in &shapes {
                let local = pose.inverse().apply(&p);
                if shape.contains(&local) {
                    return Err(DatasetError::invalid(
                        "lamp.position",
                        format!("{:?} is inside {field}", l.position),
                    ));
                }
            }
        }
        if let Some(s) = &self.stick {
            if s.frames == 0 {
                return Err(DatasetError::invalid(
                    "stick.frames",
                    "0 frames: a shadow sweep needs at least 2",
                ));
            }
            if s.frames < 2 {
                return Err(DatasetError::invalid(
                    "stick.frames",
                    format!("{} frame: a shadow sweep needs at least 2", s.frames),
                ));
            }
            positive("stick.radius", s.radius)?;
            positive("stick.length", s.length)?;
            in_range("stick.exposure", s.exposure, 1e-3, 1.0)?;
            in_range("stick.speed_variation", s.speed_variation, 0.0, 0.9)?;
            finite("stick.start", &s.start)?;
            finite("stick.end", &s.end)?;
            let d = Vector3::from(s.direction);
            if !(d.norm() > 0.0 && d.norm().is_finite()) {
                return Err(DatasetError::invalid(
                    "stick.direction",
                    "must be a non-zero vector",
                ));
            }
            if let Some(e) = s.end_direction {
                let e = Vector3::from(e);
                if !(e.norm() > 0.0 && e.norm().is_finite()) || e.dot(&d) <= 0.0 {
                    return Err(DatasetError::invalid(
                        "stick.end_direction",
                        "must be a non-zero vector within 90° of stick.direction",
                    ));
                }
            }
            let v = Vector3::from(s.end) - Vector3::from(s.start);
            if v.norm() == 0.0 || d.normalize().cross(&v.normalize()).norm() < 1e-6 {
                return Err(DatasetError::invalid(
                    "stick.end",
                    "the stick must move, across its own axis (start ≠ end, motion not along the axis)",
                ));
            }
        }
        if let Some(b) = &self.board {
            if b.corners[0] < 2 || b.corners[1] < 2 {
                return Err(DatasetError::invalid(
                    "board.corners",
                    format!("{:?}: need at least 2×2 inner corners", b.corners),
                ));
            }
            positive("board.square", b.square)?;
            if b.views == 0 {
                return Err(DatasetError::invalid(
                    "board.views",
                    "0 views: need at least 1",
                ));
            }
            positive("board.distance[0]", b.distance[0])?;
            if b.distance[1]
                .partial_cmp(&b.distance[0])
                .is_none_or(|o| o.is_lt())
            {
                return Err(DatasetError::invalid(
                    "board.distance",
                    format!("{:?} must be [near, far] with near ≤ far", b.distance),
                ));
            }
            in_range("board.max_tilt_deg", b.max_tilt_deg, 0.0, 80.0)?;
            in_range("board.margin_px", b.margin_px, 0.0, 1e4)?;
            in_range("board.centre_spread", b.centre_spread, 0.001, 1.0)?;
        }
        if let Some(p) = &self.pencil {
            positive("pencil.height", p.height)?;
            positive("pencil.radius", p.radius)?;
            if p.shots == 0 {
                return Err(DatasetError::invalid(
                    "pencil.shots",
                    "0 shots: need at least 1",
                ));
            }
            finite("pencil.area", &p.area)?;
            if !(p.area[2] > p.area[0] && p.area[3] > p.area[1]) {
                return Err(DatasetError::invalid(
                    "pencil.area",
                    format!(
                        "{:?} must be [xmin, ymin, xmax, ymax] with min < max",
                        p.area
                    ),
                ));
            }
        }
        if let Some(t) = &self.turntable {
            if t.views == 0 {
                return Err(DatasetError::invalid(
                    "turntable.views",
                    "0 views: need at least 1",
                ));
            }
            finite("turntable.center", &t.center)?;
            finite("turntable.step_deg", &[t.step_deg])?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_round_trips_through_toml() {
        let s = crate::presets::scene("sphere-on-desk").unwrap();
        let text = s.to_toml().unwrap();
        let back: Scene = toml::from_str(&text).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn unknown_fields_are_rejected_with_their_name() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.toml");
        let mut text = crate::presets::scene("plane").unwrap().to_toml().unwrap();
        text = text.replace("[camera]", "[camera]\nfocal = 3");
        std::fs::write(&p, text).unwrap();
        let e = Scene::read(&p).unwrap_err().to_string();
        assert!(e.contains("s.toml") && e.contains("focal"), "{e}");
    }
}
