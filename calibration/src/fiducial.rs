//! Reference planes from four fiducial corners of a rectangle of known size
//! (DESIGN §5.2), so a shadow scan runs without a checkerboard.
//!
//! The rectangle's frame: origin at the bottom-left corner, x along the
//! bottom edge (bottom-left → bottom-right), y along the left edge
//! (bottom-left → top-left), z = x × y. Corners are given in the order
//! bottom-left, bottom-right, top-right, top-left (as the pixels of
//! `shared/data/shadow-two-plane-lowres/README.md`).
//!
//! Method: undistort the corners, the homography from the rectangle to the
//! normalised image plane (DLT, exact for four points), Zhang's
//! decomposition `[r1 r2 t] ∝ H` with the rotation projected onto SO(3),
//! then Levenberg–Marquardt on the six pose parameters minimising the pixel
//! reprojection error through the full (distorted) camera model.
//!
//! A fiducial file (TOML or JSON) lists rectangles:
//!
//! ```toml
//! [[rectangle]]
//! plane = "wall"                 # the reference plane's name
//! size = [558.8, 303.2125]       # width (bottom edge), height (left edge)
//! corners = [[110, 181], [417, 178], [422, 15], [94, 23]]   # BL, BR, TR, TL
//! ```
//!
//! ```
//! use genscan_calibration::{Camera, Pose};
//! use genscan_calibration::fiducial::FiducialRectangle;
//! use nalgebra::{Point3, Vector3};
//!
//! let cam = Camera::new(640, 480, 800.0, 800.0, 320.0, 240.0);
//! let pose = Pose::from_axis_angle(Vector3::new(2.2, 0.1, 0.0), Vector3::new(-100.0, 50.0, 600.0));
//! let (w, h) = (200.0, 120.0);
//! let corners = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)].map(|(x, y)| {
//!     let p = cam.project(&pose.apply(&Point3::new(x, y, 0.0))).unwrap();
//!     [p.x, p.y]
//! });
//! let rect = FiducialRectangle { plane: "desk".into(), size: [w, h], corners };
//! let fit = rect.solve(&cam).unwrap();
//! assert!((fit.pose.translation - pose.translation).norm() < 1e-6);
//! assert!(fit.rms < 1e-6);
//! ```

use std::path::Path;

use nalgebra::{Matrix3, Point2, Point3, SMatrix, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::{CalibError, Camera, Plane, Pose, ReferencePlane};

/// A rectangle of known size seen by the camera at four corner pixels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FiducialRectangle {
    /// Name of the reference plane it defines ("desk", "wall", …).
    pub plane: String,
    /// Width (bottom edge) and height (left edge) in calibration units.
    pub size: [f64; 2],
    /// Corner pixels: bottom-left, bottom-right, top-right, top-left.
    pub corners: [[f64; 2]; 4],
}

/// The solved pose of a fiducial rectangle.
#[derive(Debug, Clone, PartialEq)]
pub struct FiducialFit {
    pub plane_name: String,
    /// `T_cam_rect`: rectangle coordinates (x, y, 0) into the camera frame.
    pub pose: Pose,
    /// The rectangle's plane in the camera frame (normal = the frame's z).
    pub plane: Plane,
    /// RMS reprojection error of the four corners, pixels.
    pub rms: f64,
}

impl FiducialFit {
    pub fn reference_plane(&self) -> ReferencePlane {
        ReferencePlane {
            name: self.plane_name.clone(),
            plane: self.plane,
        }
    }
}

/// The contents of a fiducial file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FiducialSet {
    #[serde(rename = "rectangle")]
    pub rectangles: Vec<FiducialRectangle>,
}

/// Reads a fiducial file (TOML, or JSON by extension `.json`).
pub fn read_fiducials(path: &Path) -> Result<FiducialSet, CalibError> {
    let text = std::fs::read_to_string(path).map_err(|source| CalibError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let json = path.extension().is_some_and(|e| e == "json");
    let set: FiducialSet = if json {
        serde_json::from_str(&text).map_err(|e| CalibError::Parse {
            path: path.to_path_buf(),
            format: "fiducial JSON",
            message: e.to_string(),
        })?
    } else {
        toml::from_str(&text).map_err(|e| CalibError::Parse {
            path: path.to_path_buf(),
            format: "fiducial TOML",
            message: genscan_acquire::toml_error_line(&text, &e),
        })?
    };
    if set.rectangles.is_empty() {
        return Err(CalibError::MissingField {
            path: path.to_path_buf(),
            field: "rectangle".into(),
        });
    }
    for (i, r) in set.rectangles.iter().enumerate() {
        r.validate().map_err(|e| CalibError::InvalidField {
            path: path.to_path_buf(),
            field: format!("rectangle[{i}]"),
            expected: "a rectangle of positive size with four distinct, finite corners".into(),
            found: e.to_string(),
        })?;
    }
    Ok(set)
}

/// The rectangle's corner in its own frame.
fn object_corner(size: [f64; 2], i: usize) -> Point3<f64> {
    let [w, h] = size;
    match i {
        0 => Point3::new(0.0, 0.0, 0.0),
        1 => Point3::new(w, 0.0, 0.0),
        2 => Point3::new(w, h, 0.0),
        _ => Point3::new(0.0, h, 0.0),
    }
}

impl FiducialRectangle {
    fn invalid(&self, message: String) -> CalibError {
        CalibError::InvalidModel {
            what: format!("fiducial rectangle `{}`", self.plane),
            message,
        }
    }

    /// Checks size and corners: positive finite size, finite corners, and a
    /// convex quadrilateral (no three corners collinear).
    pub fn validate(&self) -> Result<(), CalibError> {
        if !self.size.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(self.invalid(format!("size {:?} must be positive", self.size)));
        }
        if !self.corners.iter().flatten().all(|v| v.is_finite()) {
            return Err(self.invalid("corners must be finite".into()));
        }
        let c = self.corners.map(|p| Vector2::new(p[0], p[1]));
        let mut sign = 0.0;
        for i in 0..4 {
            let (a, b, d) = (c[i], c[(i + 1) % 4], c[(i + 2) % 4]);
            let cross = (b - a).perp(&(d - b));
            let scale = (b - a).norm() * (d - b).norm();
            if cross.abs() <= 1e-6 * scale.max(1e-12) {
                return Err(self.invalid(format!(
                    "corners {:?} are degenerate (three nearly collinear)",
                    self.corners
                )));
            }
            if sign != 0.0 && cross.signum() != sign {
                return Err(self.invalid(format!(
                    "corners {:?} do not form a convex quadrilateral in the order bottom-left, bottom-right, top-right, top-left",
                    self.corners
                )));
            }
            sign = cross.signum();
        }
        Ok(())
    }

    /// Solves the rectangle's pose and plane in the camera frame.
    pub fn solve(&self, camera: &Camera) -> Result<FiducialFit, CalibError> {
        self.validate()?;
        let m: Vec<Vector2<f64>> = self
            .corners
            .iter()
            .map(|p| camera.undistort(Point2::new(p[0], p[1])))
            .collect::<Result<_, _>>()?;
        let [w, h] = self.size;
        // DLT with the rectangle scaled to the unit square (conditioning).
        let mut a = SMatrix::<f64, 8, 9>::zeros();
        for (i, mi) in m.iter().enumerate() {
            let o = object_corner([1.0, 1.0], i);
            let (x, y) = (o.x, o.y);
            let (u, v) = (mi.x, mi.y);
            let r = 2 * i;
            a.row_mut(r)
                .copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u]);
            a.row_mut(r + 1)
                .copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v]);
        }
        let ata = a.transpose() * a;
        let eig = ata.symmetric_eigen();
        let (imin, _) =
            eig.eigenvalues
                .iter()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |b, (i, &v)| if v < b.1 { (i, v) } else { b },
                );
        let hv = eig.eigenvectors.column(imin);
        let hs = Matrix3::new(
            hv[0], hv[1], hv[2], hv[3], hv[4], hv[5], hv[6], hv[7], hv[8],
        );
        // Undo the scaling: H maps (X/w, Y/h, 1), so H·diag(1/w, 1/h, 1).
        let hm = hs * Matrix3::new(1.0 / w, 0.0, 0.0, 0.0, 1.0 / h, 0.0, 0.0, 0.0, 1.0);
        let (h1, h2, h3) = (hm.column(0), hm.column(1), hm.column(2));
        let mut lambda = 2.0 / (h1.norm() + h2.norm());
        if h3[2] * lambda < 0.0 {
            lambda = -lambda; // the rectangle is in front of the camera
        }
        let r1 = h1 * lambda;
        let r2 = h2 * lambda;
        let r3 = r1.cross(&r2);
        let rr = Matrix3::from_columns(&[r1, r2, r3]);
        let svd = rr.svd(true, true);
        let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
        let mut rot = u * vt;
        if rot.determinant() < 0.0 {
            rot = -rot;
        }
        let t = h3 * lambda;
        let pose = Pose::new(rot, Vector3::new(t[0], t[1], t[2]));
        let pose = self.refine(camera, pose)?;
        let rms = self.rms(camera, &pose).ok_or_else(|| {
            self.invalid("the solved rectangle is not in front of the camera".into())
        })?;
        let normal = pose.rotation.column(2).into_owned();
        let plane = Plane::from_point_normal(&Point3::from(pose.translation), &normal)?;
        Ok(FiducialFit {
            plane_name: self.plane.clone(),
            pose,
            plane,
            rms,
        })
    }

    fn residuals(&self, camera: &Camera, pose: &Pose) -> Option<SVector<f64, 8>> {
        let mut r = SVector::<f64, 8>::zeros();
        for i in 0..4 {
            let p = camera
                .project(&pose.apply(&object_corner(self.size, i)))
                .ok()?;
            r[2 * i] = p.x - self.corners[i][0];
            r[2 * i + 1] = p.y - self.corners[i][1];
        }
        Some(r)
    }

    fn rms(&self, camera: &Camera, pose: &Pose) -> Option<f64> {
        self.residuals(camera, pose)
            .map(|r| (r.norm_squared() / 4.0).sqrt())
    }

    /// Levenberg–Marquardt over (rotation increment, translation), with
    /// forward-difference Jacobians: 8 residuals, 6 unknowns.
    fn refine(&self, camera: &Camera, start: Pose) -> Result<Pose, CalibError> {
        let apply = |p: &Pose, d: &SVector<f64, 6>| -> Pose {
            let dr = Pose::from_axis_angle(Vector3::new(d[0], d[1], d[2]), Vector3::zeros());
            Pose::new(
                dr.rotation * p.rotation,
                p.translation + Vector3::new(d[3], d[4], d[5]),
            )
        };
        let mut pose = start;
        let Some(mut r) = self.residuals(camera, &pose) else {
            return Err(self.invalid("the initial pose puts a corner behind the camera".into()));
        };
        let mut mu = 1e-3;
        let scale = pose.translation.norm().max(1.0);
        for _ in 0..100 {
            let mut j = SMatrix::<f64, 8, 6>::zeros();
            for k in 0..6 {
                let mut d = SVector::<f64, 6>::zeros();
                let step = if k < 3 { 1e-7 } else { 1e-7 * scale };
                d[k] = step;
                let Some(rk) = self.residuals(camera, &apply(&pose, &d)) else {
                    return Ok(pose);
                };
                j.set_column(k, &((rk - r) / step));
            }
            let jtj = j.transpose() * j;
            let g = j.transpose() * r;
            let mut improved = false;
            for _ in 0..10 {
                let mut a = jtj;
                for k in 0..6 {
                    a[(k, k)] += mu * jtj[(k, k)].max(1e-12);
                }
                let Some(delta) = a.lu().solve(&(-g)) else {
                    mu *= 10.0;
                    continue;
                };
                let cand = apply(&pose, &delta);
                if let Some(rc) = self.residuals(camera, &cand) {
                    if rc.norm_squared() < r.norm_squared() {
                        let done =
                            r.norm_squared() - rc.norm_squared() < 1e-18 + 1e-14 * r.norm_squared();
                        pose = cand;
                        r = rc;
                        mu = (mu * 0.3).max(1e-12);
                        improved = !done;
                        break;
                    }
                }
                mu *= 10.0;
            }
            if !improved {
                break;
            }
        }
        Ok(pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Distortion;
    use proptest::prelude::*;

    fn cam() -> Camera {
        Camera::new(512, 384, 1029.09, 1028.77, 287.37, 204.93).with_distortion(Distortion {
            k1: -0.1483,
            k2: 0.2151,
            p1: 0.00451,
            p2: 0.00488,
            k3: 0.0,
            ..Default::default()
        })
    }

    fn corners_of(cam: &Camera, pose: &Pose, size: [f64; 2]) -> [[f64; 2]; 4] {
        [0, 1, 2, 3].map(|i| {
            let p = cam.project(&pose.apply(&object_corner(size, i))).unwrap();
            [p.x, p.y]
        })
    }

    #[test]
    fn recovers_a_tilted_board_under_distortion() {
        let c = cam();
        let pose = Pose::from_axis_angle(
            Vector3::new(-1.9, 0.15, -0.05),
            Vector3::new(-250.0, 120.0, 1100.0),
        );
        let size = [558.8, 303.2125];
        let rect = FiducialRectangle {
            plane: "desk".into(),
            size,
            corners: corners_of(&c, &pose, size),
        };
        let fit = rect.solve(&c).unwrap();
        assert!(fit.rms < 1e-6, "{}", fit.rms);
        assert!((fit.pose.translation - pose.translation).norm() < 1e-5);
        assert!((fit.pose.rotation - pose.rotation).abs().max() < 1e-8);
        // The plane contains every corner.
        for i in 0..4 {
            let p = pose.apply(&object_corner(size, i));
            assert!(fit.plane.signed_distance(&p).abs() < 1e-6);
        }
    }

    #[test]
    fn degenerate_corners_are_rejected() {
        let r = FiducialRectangle {
            plane: "wall".into(),
            size: [10.0, 5.0],
            corners: [[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [0.0, 10.0]],
        };
        let e = r.solve(&cam()).unwrap_err().to_string();
        assert!(e.contains("wall") && e.contains("collinear"), "{e}");
        let r = FiducialRectangle {
            plane: "wall".into(),
            size: [10.0, 5.0],
            corners: [[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]],
        };
        assert!(r.validate().is_err());
        let r = FiducialRectangle {
            plane: "wall".into(),
            size: [-1.0, 5.0],
            corners: [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]],
        };
        assert!(r.validate().is_err());
    }

    #[test]
    fn fiducial_file_round_trips_and_reports_bad_fields() {
        let dir = tempfile::tempdir().unwrap();
        let set = FiducialSet {
            rectangles: vec![FiducialRectangle {
                plane: "wall".into(),
                size: [558.8, 303.2125],
                corners: [[110.0, 181.0], [417.0, 178.0], [422.0, 15.0], [94.0, 23.0]],
            }],
        };
        let p = dir.path().join("f.toml");
        std::fs::write(&p, toml::to_string(&set).unwrap()).unwrap();
        assert_eq!(read_fiducials(&p).unwrap(), set);
        let pj = dir.path().join("f.json");
        std::fs::write(&pj, serde_json::to_string(&set).unwrap()).unwrap();
        assert_eq!(read_fiducials(&pj).unwrap(), set);
        std::fs::write(
            &p,
            "[[rectangle]]\nplane = \"w\"\nsize = [1.0, 0.0]\ncorners = [[0,0],[1,0],[1,1],[0,1]]\n",
        )
        .unwrap();
        let e = read_fiducials(&p).unwrap_err().to_string();
        assert!(e.contains("rectangle[0]") && e.contains("f.toml"), "{e}");
    }

    proptest! {
        #[test]
        fn solved_plane_contains_the_true_corners(
            rx in -3.0f64..-2.2, ry in -0.3f64..0.3, tz in 600.0f64..1500.0, tx in -150.0f64..50.0,
        ) {
            let c = cam();
            let size = [300.0, 200.0];
            let pose = Pose::from_axis_angle(Vector3::new(rx, ry, 0.05), Vector3::new(tx, 40.0, tz));
            let corners = corners_of(&c, &pose, size);
            prop_assume!(corners.iter().all(|p| c.contains(Point2::new(p[0], p[1]))));
            let rect = FiducialRectangle { plane: "p".into(), size, corners };
            prop_assume!(rect.validate().is_ok());
            let fit = rect.solve(&c).unwrap();
            for i in 0..4 {
                let p = pose.apply(&object_corner(size, i));
                prop_assert!(fit.plane.signed_distance(&p).abs() < 1e-5);
            }
        }
    }
}
