use nalgebra::{Matrix2, Matrix3, Point2, Point3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::CalibError;

/// The lens models of OpenCV, each with its coefficients under OpenCV's
/// names (DESIGN §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DistortionModel {
    /// k1 k2 p1 p2 k3: `cv::calibrateCamera`'s default (Bouguet's toolbox
    /// has the same five in the same order).
    #[default]
    BrownConrady,
    /// `CALIB_RATIONAL_MODEL`: the radial factor
    /// (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶), with the
    /// same tangential p1 p2; OpenCV's 8-vector k1 k2 p1 p2 k3 k4 k5 k6.
    Rational,
    /// `cv::fisheye`'s equidistant model: the ray at angle θ to the axis
    /// lands at distorted radius θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸);
    /// OpenCV's 4-vector D = k1 k2 k3 k4 (p1 p2 k5 k6 stay 0).
    Fisheye,
}

impl DistortionModel {
    /// The names used on the command line and in files.
    pub const NAMES: [(&'static str, DistortionModel); 3] = [
        ("brown-conrady", DistortionModel::BrownConrady),
        ("rational", DistortionModel::Rational),
        ("fisheye", DistortionModel::Fisheye),
    ];

    pub fn name(self) -> &'static str {
        Self::NAMES
            .iter()
            .find(|(_, m)| *m == self)
            .map(|(n, _)| *n)
            .expect("every model is named")
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::NAMES.iter().find(|(n, _)| *n == s).map(|(_, m)| *m)
    }

    /// OpenCV's coefficient names in the order of its distortion vector.
    pub fn coefficient_names(self) -> &'static [&'static str] {
        match self {
            DistortionModel::BrownConrady => &["k1", "k2", "p1", "p2", "k3"],
            DistortionModel::Rational => &["k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"],
            DistortionModel::Fisheye => &["k1", "k2", "k3", "k4"],
        }
    }
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn is_default_model(m: &DistortionModel) -> bool {
    *m == DistortionModel::BrownConrady
}

/// Lens distortion: a [`DistortionModel`] and its coefficients, named as
/// OpenCV names them (so for the fisheye model k1…k4 are the θ-polynomial
/// terms and p1 p2 k5 k6 are 0). Brown–Conrady files carry only the five
/// fields they always did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Distortion {
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
    pub k3: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub k4: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub k5: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub k6: f64,
    #[serde(default, skip_serializing_if = "is_default_model")]
    pub model: DistortionModel,
}

impl Distortion {
    /// The five Brown–Conrady terms k1 k2 p1 p2 k3 (the rational model's
    /// numerator and tangential part; for the fisheye model k1 k2 0 0 k3).
    pub fn as_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// Brown–Conrady from OpenCV's vector (missing terms 0).
    pub fn from_slice(c: &[f64]) -> Self {
        Self::from_coefficients(DistortionModel::BrownConrady, c)
    }

    /// OpenCV's distortion vector for the model: 5, 8 or 4 numbers.
    pub fn coefficients(&self) -> Vec<f64> {
        match self.model {
            DistortionModel::BrownConrady => self.as_array().to_vec(),
            DistortionModel::Rational => vec![
                self.k1, self.k2, self.p1, self.p2, self.k3, self.k4, self.k5, self.k6,
            ],
            DistortionModel::Fisheye => vec![self.k1, self.k2, self.k3, self.k4],
        }
    }

    /// From OpenCV's vector for `model` (missing terms 0, extra ignored).
    pub fn from_coefficients(model: DistortionModel, c: &[f64]) -> Self {
        let g = |i: usize| c.get(i).copied().unwrap_or(0.0);
        match model {
            DistortionModel::Fisheye => Self {
                k1: g(0),
                k2: g(1),
                k3: g(2),
                k4: g(3),
                model,
                ..Default::default()
            },
            _ => Self {
                k1: g(0),
                k2: g(1),
                p1: g(2),
                p2: g(3),
                k3: g(4),
                k4: if model == DistortionModel::Rational {
                    g(5)
                } else {
                    0.0
                },
                k5: if model == DistortionModel::Rational {
                    g(6)
                } else {
                    0.0
                },
                k6: if model == DistortionModel::Rational {
                    g(7)
                } else {
                    0.0
                },
                model,
            },
        }
    }

    pub fn is_zero(&self) -> bool {
        [
            self.k1, self.k2, self.p1, self.p2, self.k3, self.k4, self.k5, self.k6,
        ]
        .iter()
        .all(|&c| c == 0.0)
            && self.model != DistortionModel::Fisheye
    }

    /// Distorts normalised image coordinates (x, y) = (X/Z, Y/Z).
    pub fn apply(&self, p: Vector2<f64>) -> Vector2<f64> {
        if self.model == DistortionModel::Fisheye {
            return p * self.fisheye_scale(p.norm()).0;
        }
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = self.radial(r2).0;
        Vector2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// The radial factor of the Brown–Conrady and rational models at r²,
    /// and its derivative by r².
    fn radial(&self, r2: f64) -> (f64, f64) {
        let num = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let dnum = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        if self.model != DistortionModel::Rational {
            return (num, dnum);
        }
        let den = 1.0 + r2 * (self.k4 + r2 * (self.k5 + r2 * self.k6));
        let dden = self.k4 + r2 * (2.0 * self.k5 + 3.0 * r2 * self.k6);
        (num / den, (dnum * den - num * dden) / (den * den))
    }

    /// The fisheye model's factor s(r) = θd / r (θ = atan r) that scales
    /// (x, y), and ds/dr.
    fn fisheye_scale(&self, r: f64) -> (f64, f64) {
        let theta = r.atan();
        let t2 = theta * theta;
        let poly = 1.0 + t2 * (self.k1 + t2 * (self.k2 + t2 * (self.k3 + t2 * self.k4)));
        if r < 1e-8 {
            // s → 1 and ds/dr → 0 at the axis.
            return (poly, 0.0);
        }
        let theta_d = theta * poly;
        let dtheta_d = 1.0
            + t2 * (3.0 * self.k1
                + t2 * (5.0 * self.k2 + t2 * (7.0 * self.k3 + t2 * 9.0 * self.k4)));
        let dtheta_dr = 1.0 / (1.0 + r * r);
        let s = theta_d / r;
        (s, (dtheta_d * dtheta_dr * r - theta_d) / (r * r))
    }

    /// The Jacobian of [`Distortion::apply`] at `p`.
    pub fn jacobian(&self, p: Vector2<f64>) -> Matrix2<f64> {
        let (x, y) = (p.x, p.y);
        if self.model == DistortionModel::Fisheye {
            // d(s(r)·p)/dp = s·I + (s'(r)/r)·p pᵀ.
            let r = p.norm();
            let (s, ds) = self.fisheye_scale(r);
            let c = if r < 1e-8 { 0.0 } else { ds / r };
            return Matrix2::new(s + c * x * x, c * x * y, c * x * y, s + c * y * y);
        }
        let r2 = x * x + y * y;
        let (radial, dr) = self.radial(r2);
        let dxdx = radial + x * dr * 2.0 * x + 2.0 * self.p1 * y + self.p2 * 6.0 * x;
        let dxdy = x * dr * 2.0 * y + 2.0 * self.p1 * x + self.p2 * 2.0 * y;
        let dydx = y * dr * 2.0 * x + self.p1 * 2.0 * x + 2.0 * self.p2 * y;
        let dydy = radial + y * dr * 2.0 * y + self.p1 * 6.0 * y + 2.0 * self.p2 * x;
        Matrix2::new(dxdx, dxdy, dydx, dydy)
    }
}

/// A pinhole camera with lens distortion ([`Distortion`]).
///
/// `u = fx·xd + skew·yd + cx`, `v = fy·yd + cy`, where `(xd, yd)` are the
/// distorted normalised coordinates of `(X/Z, Y/Z)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    #[serde(default)]
    pub skew: f64,
    #[serde(default)]
    pub distortion: Distortion,
}

/// The longest focal length accepted, in multiples of the image's longer
/// side (a field of view of about 0.06°).
const MAX_FOCAL_PER_SIDE: f64 = 1000.0;
/// How far the principal point may lie from the origin, in image sides.
const MAX_CENTRE_OFFSET: f64 = 10.0;
/// The largest distortion coefficient accepted (OpenCV's models stay within
/// a few units; the rational model's can reach the hundreds).
const MAX_DISTORTION: f64 = 1e4;

impl Camera {
    pub fn new(width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            skew: 0.0,
            distortion: Distortion::default(),
        }
    }

    pub fn with_distortion(mut self, d: Distortion) -> Self {
        self.distortion = d;
        self
    }

    /// The intrinsic matrix K.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0,
        )
    }

    /// Checks that every number is finite, focal lengths are positive, the
    /// size is non-zero, and focal lengths, principal point and distortion
    /// are within physical reach. `what` names the camera in the message
    /// ("camera", "projector").
    pub fn validate(&self, what: &str) -> Result<(), CalibError> {
        let bad = |message: String| CalibError::InvalidModel {
            what: what.to_string(),
            message,
        };
        if self.width == 0 || self.height == 0 {
            return Err(bad(format!(
                "size {}x{} must be > 0",
                self.width, self.height
            )));
        }
        let nums = [
            ("fx", self.fx),
            ("fy", self.fy),
            ("cx", self.cx),
            ("cy", self.cy),
            ("skew", self.skew),
            ("k1", self.distortion.k1),
            ("k2", self.distortion.k2),
            ("p1", self.distortion.p1),
            ("p2", self.distortion.p2),
            ("k3", self.distortion.k3),
            ("k4", self.distortion.k4),
            ("k5", self.distortion.k5),
            ("k6", self.distortion.k6),
        ];
        for (name, v) in nums {
            if !v.is_finite() {
                return Err(bad(format!("{name} = {v} is not finite")));
            }
        }
        let d = self.distortion;
        if d.model == DistortionModel::Fisheye && [d.p1, d.p2, d.k5, d.k6].iter().any(|&c| c != 0.0)
        {
            return Err(bad(
                "the fisheye model has only k1 k2 k3 k4; p1 p2 k5 k6 must be 0".into(),
            ));
        }
        if self.fx <= 0.0 || self.fy <= 0.0 {
            return Err(bad(format!(
                "focal lengths must be positive (fx = {}, fy = {})",
                self.fx, self.fy
            )));
        }
        // Beyond these no lens and sensor agree with the image size: the
        // value is a typing or unit error, and would overflow ray arithmetic.
        let side = self.width.max(self.height) as f64;
        let limit = MAX_FOCAL_PER_SIDE * side;
        if self.fx > limit || self.fy > limit {
            return Err(bad(format!(
                "focal lengths fx = {:e}, fy = {:e} exceed {MAX_FOCAL_PER_SIDE} × the image's longer side ({limit} px)",
                self.fx, self.fy
            )));
        }
        let offset = MAX_CENTRE_OFFSET * side;
        if self.cx.abs() > offset || self.cy.abs() > offset || self.skew.abs() > limit {
            return Err(bad(format!(
                "principal point ({}, {}) or skew {} is far outside the {}x{} image",
                self.cx, self.cy, self.skew, self.width, self.height
            )));
        }
        for (name, v) in &nums[5..] {
            if v.abs() > MAX_DISTORTION {
                return Err(bad(format!(
                    "distortion coefficient {name} = {v} is beyond ±{MAX_DISTORTION:e}"
                )));
            }
        }
        Ok(())
    }

    /// Normalised (undistorted) coordinates → pixel.
    pub fn normalized_to_pixel(&self, n: Vector2<f64>) -> Point2<f64> {
        let d = self.distortion.apply(n);
        Point2::new(
            self.fx * d.x + self.skew * d.y + self.cx,
            self.fy * d.y + self.cy,
        )
    }

    /// Projects a point in the camera frame to a pixel. Fails for points with
    /// z ≤ 0.
    pub fn project(&self, p: &Point3<f64>) -> Result<Point2<f64>, CalibError> {
        if p.z.is_nan() || p.z <= 0.0 {
            return Err(CalibError::BehindCamera {
                x: p.x,
                y: p.y,
                z: p.z,
            });
        }
        Ok(self.normalized_to_pixel(Vector2::new(p.x / p.z, p.y / p.z)))
    }

    /// Pixel → undistorted normalised coordinates `(x, y)` with `(x, y, 1)`
    /// the ray direction. Gauss–Newton on the distortion model until the
    /// re-distorted point is within 1e-9 px of the input; fails where the
    /// distortion does not invert (outside its monotonic region).
    pub fn undistort(&self, px: Point2<f64>) -> Result<Vector2<f64>, CalibError> {
        // Distorted normalised coordinates (invert K).
        let yd = (px.y - self.cy) / self.fy;
        let xd = (px.x - self.cx - self.skew * yd) / self.fx;
        let target = Vector2::new(xd, yd);
        if self.distortion.is_zero() {
            return Ok(target);
        }
        // Residual measured in pixels so the tolerance means what it says.
        let to_px = Matrix2::new(self.fx, self.skew, 0.0, self.fy);
        let mut x = target;
        for _ in 0..100 {
            let r = self.distortion.apply(x) - target;
            let r_px = to_px * r;
            if r_px.norm() < 1e-9 {
                return Ok(x);
            }
            let j = self.distortion.jacobian(x);
            let Some(ji) = j.try_inverse() else { break };
            let step = ji * r;
            // Damp steps that would leave the plausible region.
            let step = if step.norm() > 1.0 {
                step / step.norm()
            } else {
                step
            };
            x -= step;
            if !x.iter().all(|v| v.is_finite()) {
                break;
            }
        }
        let r_px = to_px * (self.distortion.apply(x) - target);
        if r_px.norm() < 1e-9 {
            return Ok(x);
        }
        Err(CalibError::NotInvertible {
            u: px.x,
            v: px.y,
            message: format!(
                "residual {:.3e} px after 100 iterations; the distortion model folds over here",
                r_px.norm()
            ),
        })
    }

    /// Pixel → unit ray direction in the camera frame (undistorted).
    pub fn unproject(&self, px: Point2<f64>) -> Result<Vector3<f64>, CalibError> {
        let n = self.undistort(px)?;
        Ok(Vector3::new(n.x, n.y, 1.0).normalize())
    }

    /// Horizontal and vertical field of view in degrees (pinhole, ignoring
    /// distortion).
    pub fn field_of_view_deg(&self) -> (f64, f64) {
        let h = 2.0 * ((self.width as f64 / 2.0) / self.fx).atan();
        let v = 2.0 * ((self.height as f64 / 2.0) / self.fy).atan();
        (h.to_degrees(), v.to_degrees())
    }

    /// Half-angle in degrees, about the optical axis, of the cone through
    /// the image's farthest corner (pinhole, ignoring distortion): what a
    /// visibility test needs to know the camera sees. In (0°, 90°) for a
    /// valid camera.
    pub fn half_diagonal_fov_deg(&self) -> f64 {
        let x = self.cx.max(self.width as f64 - self.cx) / self.fx;
        let y = self.cy.max(self.height as f64 - self.cy) / self.fy;
        x.hypot(y).atan().to_degrees()
    }

    /// Whether a pixel lies inside the image (centres of edge pixels at 0 and
    /// size − 1; the image spans −0.5 .. size − 0.5).
    pub fn contains(&self, px: Point2<f64>) -> bool {
        px.x >= -0.5
            && px.y >= -0.5
            && px.x < self.width as f64 - 0.5
            && px.y < self.height as f64 - 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cone reaches the farthest corner: (320, 240) px from a centred
    /// principal point at f = 500 px is atan(0.8); moving the principal
    /// point left widens it toward the right edge.
    #[test]
    fn half_diagonal_fov_reaches_the_farthest_corner() {
        let c = Camera::new(640, 480, 500.0, 500.0, 320.0, 240.0);
        assert!((c.half_diagonal_fov_deg() - 0.8f64.atan().to_degrees()).abs() < 1e-12);
        let off = Camera::new(640, 480, 500.0, 500.0, 100.0, 240.0);
        let want = (540.0f64 / 500.0).hypot(0.48).atan().to_degrees();
        assert!((off.half_diagonal_fov_deg() - want).abs() < 1e-12);
    }

    fn strong() -> Camera {
        Camera::new(1280, 1024, 1000.0, 1002.0, 641.3, 509.8).with_distortion(Distortion {
            k1: -0.3,
            k2: 0.1,
            p1: 0.001,
            p2: 0.001,
            k3: 0.05,
            ..Default::default()
        })
    }

    fn round_trip_max(cam: &Camera) -> f64 {
        let mut worst: f64 = 0.0;
        for v in (0..cam.height).step_by(7).chain([cam.height - 1]) {
            for u in (0..cam.width).step_by(7).chain([cam.width - 1]) {
                let px = Point2::new(u as f64, v as f64);
                let ray = cam.unproject(px).unwrap();
                let back = cam.project(&Point3::from(ray)).unwrap();
                worst = worst.max((back - px).norm());
            }
        }
        worst
    }

    #[test]
    fn round_trip_strong_distortion_over_whole_image() {
        let e = round_trip_max(&strong());
        assert!(e < 1e-9, "worst round trip {e:e} px");
    }

    #[test]
    fn round_trip_zero_distortion() {
        let mut cam = strong();
        cam.distortion = Distortion::default();
        cam.skew = 0.5;
        let e = round_trip_max(&cam);
        assert!(e < 1e-9, "worst round trip {e:e} px");
    }

    /// Asserts `d`'s Jacobian at `p` matches central differences within `tol`.
    fn assert_jacobian_matches(d: &Distortion, p: Vector2<f64>, tol: f64) {
        let j = d.jacobian(p);
        let h = 1e-7;
        for k in 0..2 {
            let mut e = Vector2::zeros();
            e[k] = h;
            let num = (d.apply(p + e) - d.apply(p - e)) / (2.0 * h);
            for r in 0..2 {
                assert!((num[r] - j[(r, k)]).abs() < tol, "{:?} at {p:?}", d.model);
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        assert_jacobian_matches(&strong().distortion, Vector2::new(0.3, -0.2), 1e-7);
    }

    #[test]
    fn non_invertible_distortion_is_reported() {
        // k1 strongly negative: the radial map folds back at r ≈ 0.58.
        let cam = Camera::new(1000, 1000, 100.0, 100.0, 500.0, 500.0).with_distortion(Distortion {
            k1: -1.0,
            ..Default::default()
        });
        let r = cam.unproject(Point2::new(999.0, 999.0));
        assert!(matches!(r, Err(CalibError::NotInvertible { .. })), "{r:?}");
    }

    proptest::proptest! {
        // Sane distortions (monotonic over the image for these focal lengths):
        // unproject then project returns the pixel to within 1e-9 px.
        #[test]
        fn project_unproject_round_trip(
            // (At f = 700 px the corner of a 640×480 image stays inside the
            // monotonic region of the radial map for every draw here.)
            k1 in -0.3f64..0.3, k2 in -0.05f64..0.1, k3 in -0.02f64..0.05,
            p1 in -0.002f64..0.002, p2 in -0.002f64..0.002,
            f in 700.0f64..1500.0, aspect in 0.95f64..1.05, skew in -0.5f64..0.5,
            u in 0.0f64..639.0, v in 0.0f64..479.0,
        ) {
            let mut cam = Camera::new(640, 480, f, f * aspect, 321.7, 238.2)
                .with_distortion(Distortion { k1, k2, p1, p2, k3, ..Default::default() });
            cam.skew = skew;
            let px = Point2::new(u, v);
            let ray = cam.unproject(px).unwrap();
            proptest::prop_assert!((ray.norm() - 1.0).abs() < 1e-12);
            let back = cam.project(&Point3::from(ray * 3.7)).unwrap();
            proptest::prop_assert!((back - px).norm() < 1e-9, "{:e}", (back - px).norm());
        }

        // And the other way: a point in front of the camera projects to a
        // pixel whose ray passes through the point.
        #[test]
        fn unproject_of_projection_points_at_the_point(
            k1 in -0.3f64..0.3, k2 in -0.1f64..0.1, p1 in -0.002f64..0.002,
            x in -0.3f64..0.3, y in -0.25f64..0.25, z in 0.1f64..100.0,
        ) {
            let cam = Camera::new(640, 480, 800.0, 801.0, 320.0, 240.0)
                .with_distortion(Distortion { k1, k2, p1, p2: -p1, k3: 0.0, ..Default::default() });
            let p = Point3::new(x * z, y * z, z);
            let ray = cam.unproject(cam.project(&p).unwrap()).unwrap();
            proptest::prop_assert!((ray - p.coords.normalize()).norm() < 1e-9);
        }
    }

    fn rational() -> Distortion {
        Distortion::from_coefficients(
            DistortionModel::Rational,
            &[0.1, 0.0, 0.001, -0.0005, 0.0, 0.4, 0.0, 0.0],
        )
    }

    fn fisheye() -> Distortion {
        Distortion::from_coefficients(DistortionModel::Fisheye, &[0.05, -0.02, 0.004, -0.0008])
    }

    #[test]
    fn model_jacobians_match_finite_differences() {
        for d in [rational(), fisheye()] {
            for p in [
                Vector2::new(0.3, -0.2),
                Vector2::new(-0.9, 0.6),
                Vector2::new(1e-9, 0.0),
            ] {
                assert_jacobian_matches(&d, p, 1e-6);
            }
        }
    }

    /// The fisheye model is cv::fisheye's: the point at angle θ off the
    /// axis lands at radius θd = θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸) from
    /// the principal point (in focal lengths), whatever its direction.
    #[test]
    fn fisheye_projects_at_the_equidistant_radius() {
        let d = fisheye();
        let cam = Camera::new(1280, 960, 560.0, 560.0, 640.0, 480.0).with_distortion(d);
        let theta: f64 = 1.2; // 69°: beyond what a pinhole model reaches sanely
        let p = Point3::new(theta.tan() * 0.6, theta.tan() * 0.8, 1.0);
        let px = cam.project(&p).unwrap();
        let t2 = theta * theta;
        let want = theta * (1.0 + t2 * (d.k1 + t2 * (d.k2 + t2 * (d.k3 + t2 * d.k4))));
        let r = ((px.x - 640.0) / 560.0).hypot((px.y - 480.0) / 560.0);
        assert!((r - want).abs() < 1e-12, "{r} vs {want}");
    }

    proptest::proptest! {
        // The fisheye and rational models round-trip pixel → ray → pixel
        // over a wide-angle image (fisheye out to 80° off the axis; the
        // rational barrel r(1 + k1 r²)/(1 + k4 r² + k5 r⁴) stays monotonic
        // over the image for these draws).
        #[test]
        fn fisheye_project_undistort_round_trip(
            k1 in -0.05f64..0.1, k2 in -0.03f64..0.03, k3 in -0.005f64..0.005, k4 in -0.001f64..0.001,
            theta in 0.0f64..1.4, phi in 0.0f64..std::f64::consts::TAU, z in 0.1f64..50.0,
        ) {
            let d = Distortion::from_coefficients(DistortionModel::Fisheye, &[k1, k2, k3, k4]);
            let cam = Camera::new(1280, 960, 400.0, 401.0, 640.0, 480.0).with_distortion(d);
            let p = Point3::new(theta.tan() * phi.cos() * z, theta.tan() * phi.sin() * z, z);
            let px = cam.project(&p).unwrap();
            let ray = cam.unproject(px).unwrap();
            proptest::prop_assert!((ray - p.coords.normalize()).norm() < 1e-9, "{}", (ray - p.coords.normalize()).norm());
            let back = cam.project(&Point3::from(ray * 2.0)).unwrap();
            proptest::prop_assert!((back - px).norm() < 1e-8);
        }

        #[test]
        fn rational_project_undistort_round_trip(
            k4 in 0.2f64..0.6, k5 in -0.01f64..0.0, u in 0.0f64..1279.0, v in 0.0f64..959.0,
        ) {
            let mut d = rational();
            d.k4 = k4;
            d.k5 = k5;
            let cam = Camera::new(1280, 960, 1000.0, 1001.0, 640.0, 480.0).with_distortion(d);
            let px = Point2::new(u, v);
            let ray = cam.unproject(px).unwrap();
            let back = cam.project(&Point3::from(ray * 3.0)).unwrap();
            proptest::prop_assert!((back - px).norm() < 1e-8, "{:e}", (back - px).norm());
        }
    }

    #[test]
    fn behind_camera_is_an_error() {
        assert!(strong().project(&Point3::new(0.0, 0.0, -1.0)).is_err());
        assert!(strong().project(&Point3::new(0.0, 0.0, 0.0)).is_err());
    }

    #[test]
    fn validate_rejects_bad_numbers() {
        let mut c = strong();
        assert!(c.validate("camera").is_ok());
        c.fx = -1.0;
        assert!(c.validate("camera").is_err());
        c.fx = f64::NAN;
        assert!(c.validate("camera").is_err());
        let mut c = strong();
        c.width = 0;
        assert!(c.validate("camera").is_err());
    }
}
