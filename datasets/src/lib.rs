//! # genscan-datasets
//!
//! Synthetic scenes rendered as the very files a real capture writes, with
//! ground truth, so every stage is tested without hardware (DESIGN §5.5).
//!
//! A small ray caster over analytic primitives and BVH-accelerated triangle
//! meshes ([`shape`], [`mesh`]); a pinhole camera with distortion
//! (genscan-calibration's `Camera`, n×n stratified rays per pixel); a
//! projector casting Gray-code patterns with blur, gamma and black level and
//! occluded by the scene; a lamp with a radius (penumbrae by area sampling)
//! and a stick whose shadow sweeps the scene, motion-blurred over each
//! exposure; Lambertian shading with albedo textures and ambient light; shot
//! and read noise from a per-pixel counter hash; 8/16-bit quantisation and
//! saturation.
//!
//! Every render writes a capture folder (images, `capture.toml`,
//! `rig.calib.json`) plus `truth.exr` (see [`truth`]) and `truth.json`.
//!
//! ```
//! use genscan_datasets::{presets, render_kind, truth::Truth, Kind};
//!
//! let dir = tempfile::tempdir().unwrap();
//! let mut scene = presets::scene("sphere-on-desk").unwrap().with_size(64, 48);
//! scene.graycode.rows = false;
//! render_kind(Kind::Graycode, &scene, dir.path()).unwrap();
//! let truth = Truth::read(dir.path()).unwrap();
//! let centre = truth.point(32, 24).unwrap();
//! assert!(centre.z > 0.0);
//! assert!(dir.path().join("graycode_00.png").is_file());
//! ```
#![forbid(unsafe_code)]

pub mod board_photo;
pub mod capture;
mod error;
pub mod mesh;
pub mod presets;
pub mod preview;
pub mod render;
pub mod scene;
pub mod sensor;
pub mod shape;
pub mod superquadric_protocol;
pub mod texture;
pub mod truth;
pub mod world;

use std::path::Path;

pub use capture::RenderSummary;
pub use error::DatasetError;
pub use presets::Kind;
pub use scene::Scene;
pub use truth::Truth;
pub use world::World;

/// Renders a scene as the given kind of capture into `dir`.
pub fn render_kind(kind: Kind, scene: &Scene, dir: &Path) -> Result<RenderSummary, DatasetError> {
    match kind {
        Kind::Graycode => capture::render_graycode_capture(scene, dir),
        Kind::Shadow => capture::render_shadow_capture(scene, dir),
        Kind::Checkerboard => capture::render_checkerboard_views(scene, dir),
        Kind::ProcamBoard => capture::render_procam_board(scene, dir),
        Kind::Pencil => capture::render_pencil_shots(scene, dir),
        Kind::Turntable => capture::render_turntable(scene, dir),
    }
}
