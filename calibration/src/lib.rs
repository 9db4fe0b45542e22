//! # genscan-calibration
//!
//! The geometry of a scanning rig: a [`Camera`] (pinhole with Brown–Conrady
//! distortion), an optional [`Projector`] (a camera model plus its pose
//! relative to the camera), an optional [`Lamp`] (a point light), named
//! reference [`Plane`]s, all gathered in a [`Calibration`].
//!
//! Conventions (DESIGN §3): camera frame as OpenCV (x right, y down,
//! z forward); pixel (0,0) is the centre of the top-left pixel; lengths in
//! millimetres unless the file says otherwise; a pose `T_a_b` maps points of
//! frame b into frame a.
//!
//! ```
//! use genscan_calibration::{Camera, Distortion};
//! use nalgebra::Point3;
//!
//! let cam = Camera::new(640, 480, 800.0, 800.0, 319.5, 239.5)
//!     .with_distortion(Distortion { k1: -0.2, k2: 0.05, ..Default::default() });
//! let px = cam.project(&Point3::new(10.0, -5.0, 500.0)).unwrap();
//! let ray = cam.unproject(px).unwrap();
//! let back = cam.project(&Point3::from(ray * 500.0 / ray.z)).unwrap();
//! assert!((back - px).norm() < 1e-9);
//! ```
//!
//! Files: [`read_calibration`] / [`write_calibration`] read and write the
//! genscan `*.calib.json` and OpenCV FileStorage `.yml`/`.xml` by extension
//! ([`file`]). Procedures: [`checkerboard`] (board corners), [`camera_calib`]
//! (Zhang + Levenberg–Marquardt), [`procam`] (projector by local
//! homographies, joint refinement), [`lamp`] (pencil shots), [`planes`] and
//! [`fiducial`] (reference planes).
//!
//! ```
//! use genscan_calibration::camera_calib::{BoardSpec, CameraCalibrator, ViewObservation};
//! use genscan_calibration::{Camera, Pose};
//! use nalgebra::Vector3;
//!
//! // Views of a 9×6 board through a known camera...
//! let truth = Camera::new(640, 480, 800.0, 800.0, 320.0, 240.0);
//! let board = BoardSpec::new(9, 6, 25.0).unwrap();
//! let views: Vec<ViewObservation> = (0..4)
//!     .map(|i| {
//!         let a = i as f64 * 1.6;
//!         let pose = Pose::from_axis_angle(
//!             Vector3::new(0.4 * a.cos(), 0.4 * a.sin(), 0.1),
//!             Vector3::new(-100.0, -60.0, 450.0),
//!         );
//!         let obj = board.object_points();
//!         let img = obj.iter().map(|p| truth.project(&pose.apply(p)).unwrap()).collect();
//!         ViewObservation { name: format!("v{i}"), object_points: obj, image_points: img }
//!     })
//!     .collect();
//! // ...give the camera back.
//! let cal = CameraCalibrator { fix_k3: true, ..Default::default() };
//! let r = cal.calibrate(&views, (640, 480)).unwrap();
//! assert!((r.camera.fx - 800.0).abs() < 1e-3 && r.rms < 1e-6);
//! ```
#![forbid(unsafe_code)]

mod board_grid;
mod camera;
pub mod camera_calib;
pub mod checkerboard;
mod error;
pub mod fiducial;
pub mod file;
pub mod lamp;
pub mod lm;
mod outliers;
mod plane;
pub mod planes;
mod pose;
pub mod procam;
mod rig;
mod saddle;
pub mod views;
pub mod zhang;

pub use camera::{Camera, Distortion, DistortionModel};
pub use error::CalibError;
pub use file::{
    read_calibration, read_calibration_with, write_calibration, FileKind, ImportOptions,
};
pub use plane::Plane;
pub use pose::Pose;
pub use rig::{metres_per_unit, Calibration, CalibrationView, Lamp, Projector, ReferencePlane};

/// A folder of the shared real data (`../shared/data` beside the project).
/// Tests that call it carry
/// `#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]`; the
/// build script sets `shared_data` only when the folder is there.
#[cfg(test)]
pub(crate) fn shared_data(sub: &str) -> std::path::PathBuf {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data")
        .join(sub);
    assert!(p.exists(), "{} is absent", p.display());
    p
}
