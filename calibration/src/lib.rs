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
#![forbid(unsafe_code)]

mod camera;
pub mod camera_calib;
pub mod checkerboard;
mod error;
pub mod fiducial;
pub mod file;
pub mod lamp;
pub mod lm;
mod plane;
pub mod planes;
mod pose;
pub mod procam;
mod rig;
pub mod views;
pub mod zhang;

pub use camera::{Camera, Distortion};
pub use error::CalibError;
pub use file::{read_calibration, read_calibration_with, write_calibration, FileKind, ImportOptions};
pub use plane::Plane;
pub use pose::Pose;
pub use rig::{Calibration, CalibrationView, Lamp, Projector, ReferencePlane};
