//! Reference planes (desk, back wall) from a checkerboard lying on them,
//! seen by a calibrated camera: the board's pose by homography on the
//! undistorted corners (Zhang §3.1 with K known), refined by
//! Levenberg–Marquardt on the pixel reprojection error; the plane is the
//! board's z = 0 plane, moved by the board's thickness onto the surface it
//! lies on. (Planes from four fiducial corners: see [`crate::fiducial`].)

use nalgebra::{Matrix3, Point2};

use crate::camera_calib::{pose_from6, pose_to6, push_residuals, BoardSpec};
use crate::lm::{LeastSquares, LevenbergMarquardt};
use crate::zhang::{homography, pose_from_homography};
use crate::{CalibError, Camera, Plane, Pose, ReferencePlane};

/// A board's pose and the plane it lies on.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardPlane {
    pub plane: ReferencePlane,
    /// `T_cam_board`.
    pub pose: Pose,
    /// RMS reprojection error of the corners, pixels.
    pub rms: f64,
}

struct PoseProblem<'a> {
    q: Camera,
    obj: &'a [nalgebra::Point3<f64>],
    img: &'a [Point2<f64>],
}

impl LeastSquares for PoseProblem<'_> {
    fn num_params(&self) -> usize {
        6
    }
    fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
        out.clear();
        push_residuals(&self.q, &pose_from6(p), self.obj, self.img, out);
    }
}

/// The pose of a planar target (points with z = 0) seen by a known camera.
pub fn board_pose(
    cam: &Camera,
    obj: &[nalgebra::Point3<f64>],
    img: &[Point2<f64>],
) -> Result<(Pose, f64), CalibError> {
    if obj.len() != img.len() || obj.len() < 4 {
        return Err(CalibError::Input(format!(
            "board pose needs ≥ 4 matching points, got {} and {}",
            obj.len(),
            img.len()
        )));
    }
    let norm: Vec<Point2<f64>> = img
        .iter()
        .map(|p| cam.undistort(*p).map(|n| Point2::new(n.x, n.y)))
        .collect::<Result<_, _>>()?;
    let plane: Vec<Point2<f64>> = obj.iter().map(|p| Point2::new(p.x, p.y)).collect();
    let h = homography(&plane, &norm)?;
    let start = pose_from_homography(&Matrix3::identity(), &h)
        .ok_or_else(|| CalibError::Input("no board pose from its homography".into()))?;
    let q = *cam;
    let problem = PoseProblem { q, obj, img };
    let rep = LevenbergMarquardt::default().solve(&problem, &pose_to6(&start));
    let rms = (rep.sum_squares / obj.len() as f64).sqrt();
    Ok((pose_from6(&rep.params), rms))
}

/// The plane a board of `board` lies on, from its detected corners;
/// `thickness` (same unit) moves the plane from the board's printed face
/// to the surface under it.
pub fn plane_from_board(
    cam: &Camera,
    board: &BoardSpec,
    corners: &[Point2<f64>],
    name: &str,
    thickness: f64,
) -> Result<BoardPlane, CalibError> {
    if !thickness.is_finite() || thickness < 0.0 {
        return Err(CalibError::Input(format!(
            "board thickness must be ≥ 0, got {thickness}"
        )));
    }
    let (pose, rms) = board_pose(cam, &board.object_points(), corners)?;
    let n = pose.rotation.column(2).into_owned();
    let p0 = nalgebra::Point3::from(pose.translation);
    // The face is at z = 0; the surface lies on the side away from the camera.
    let away = if n.dot(&p0.coords) > 0.0 { n } else { -n };
    let plane = Plane::from_point_normal(&(p0 + away * thickness), &away)?;
    Ok(BoardPlane {
        plane: ReferencePlane {
            name: name.to_string(),
            plane,
        },
        pose,
        rms,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Distortion;
    use nalgebra::{Point3, Vector3};

    #[test]
    fn plane_from_exact_corners() {
        let cam = Camera::new(640, 480, 700.0, 700.0, 320.0, 240.0).with_distortion(Distortion {
            k1: -0.1,
            ..Default::default()
        });
        let board = BoardSpec::new(9, 6, 25.0).unwrap();
        let pose = Pose::from_axis_angle(
            Vector3::new(2.4, 0.2, 0.1),
            Vector3::new(-90.0, 40.0, 600.0),
        );
        let px: Vec<Point2<f64>> = board
            .object_points()
            .iter()
            .map(|p| cam.project(&pose.apply(p)).unwrap())
            .collect();
        let r = plane_from_board(&cam, &board, &px, "desk", 3.0).unwrap();
        assert!(r.rms < 1e-6);
        assert!((r.pose.translation - pose.translation).norm() < 1e-6);
        // Every board point is 3 mm in front of the plane (camera side).
        for p in board.object_points() {
            let d = r.plane.plane.signed_distance(&pose.apply(&p));
            assert!((d.abs() - 3.0).abs() < 1e-6, "{d}");
        }
        let origin_side = r.plane.plane.signed_distance(&Point3::origin());
        assert!(
            origin_side.signum()
                == r.plane
                    .plane
                    .signed_distance(&pose.apply(&Point3::origin()))
                    .signum()
        );
    }
}
