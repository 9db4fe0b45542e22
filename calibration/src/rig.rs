use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::{CalibError, Camera, Plane, Pose};

/// A projector: a camera model (its image is the pattern) plus its pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Projector {
    pub intrinsics: Camera,
    /// `T_proj_cam`: maps camera-frame points into the projector frame
    /// (X_p = R·X_c + T, as OpenCV's `stereoCalibrate`).
    pub pose: Pose,
}

impl Projector {
    /// The projector's optical centre in the camera frame.
    pub fn center_in_camera(&self) -> Point3<f64> {
        self.pose.inverse().apply(&Point3::origin())
    }
}

/// A point light (desk lamp), in the camera frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lamp {
    pub position: Point3<f64>,
    /// 1-σ uncertainty of the position, when it was calibrated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std: Option<Vector3<f64>>,
}

/// A named reference plane (desk, back wall) in the camera frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferencePlane {
    pub name: String,
    pub plane: Plane,
}

/// A whole rig: the camera and whatever else was calibrated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    pub camera: Camera,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projector: Option<Projector>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lamp: Option<Lamp>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub planes: Vec<ReferencePlane>,
    /// Length unit of every length in the rig ("mm" unless a file says otherwise).
    pub unit: String,
    /// Per-view poses (`T_cam_board`) and RMS reprojection errors, when the
    /// calibration came from views.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub views: Vec<CalibrationView>,
    /// Overall RMS reprojection error in pixels, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms: Option<f64>,
}

/// One calibration view's pose and error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationView {
    pub name: String,
    pub pose: Pose,
    /// The view's RMS reprojection error (px), when the file that gave the
    /// view records one (Bouguet's toolbox keeps only poses per view).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms: Option<f64>,
}

impl Calibration {
    pub fn new(camera: Camera) -> Self {
        Self {
            camera,
            projector: None,
            lamp: None,
            planes: Vec::new(),
            unit: "mm".into(),
            views: Vec::new(),
            rms: None,
        }
    }

    pub fn plane(&self, name: &str) -> Option<&Plane> {
        self.planes
            .iter()
            .find(|p| p.name == name)
            .map(|p| &p.plane)
    }

    /// Checks every model invariant: finite numbers, positive focal
    /// lengths, sizes > 0, rotations orthonormal with det +1 within 1e-6.
    pub fn validate(&self) -> Result<(), CalibError> {
        if metres_per_unit(&self.unit).is_none() {
            return Err(CalibError::InvalidModel {
                what: "unit".into(),
                message: format!(
                    "{:?} is not a length unit genscan knows (m, cm, mm, um, in, ft)",
                    self.unit
                ),
            });
        }
        self.camera.validate("camera")?;
        if let Some(p) = &self.projector {
            p.intrinsics.validate("projector")?;
            check_pose(&p.pose, "projector pose")?;
        }
        if let Some(l) = &self.lamp {
            if !l.position.iter().all(|v| v.is_finite()) {
                return Err(CalibError::InvalidModel {
                    what: "lamp".into(),
                    message: format!("position {:?} is not finite", l.position),
                });
            }
        }
        for rp in &self.planes {
            let n = rp.plane.normal.norm();
            if !n.is_finite() || (n - 1.0).abs() > 1e-6 || !rp.plane.offset.is_finite() {
                return Err(CalibError::InvalidModel {
                    what: format!("plane `{}`", rp.name),
                    message: "normal must be a finite unit vector and offset finite".into(),
                });
            }
        }
        for v in &self.views {
            check_pose(&v.pose, &format!("view `{}` pose", v.name))?;
        }
        Ok(())
    }
}

/// Metres per unit for the length units genscan files state; `None` for
/// a unit it does not know.
pub fn metres_per_unit(unit: &str) -> Option<f64> {
    Some(match unit {
        "m" => 1.0,
        "cm" => 0.01,
        "mm" => 0.001,
        "um" | "µm" => 1e-6,
        "in" => 0.0254,
        "ft" => 0.3048,
        _ => return None,
    })
}

fn check_pose(p: &Pose, what: &str) -> Result<(), CalibError> {
    if !p
        .rotation
        .iter()
        .chain(p.translation.iter())
        .all(|v| v.is_finite())
    {
        return Err(CalibError::InvalidModel {
            what: what.into(),
            message: "has non-finite entries".into(),
        });
    }
    let (e, d) = p.orthonormality();
    if e > 1e-6 || (d - 1.0).abs() > 1e-6 {
        return Err(CalibError::InvalidModel {
            what: what.into(),
            message: format!(
                "rotation is not orthonormal with det +1 (|RᵀR − I| = {e:.2e}, det = {d:.6})"
            ),
        });
    }
    Ok(())
}
