//! Camera calibration from views of a planar target: Zhang's closed form for
//! a start, then Levenberg–Marquardt over intrinsics, distortion and every
//! view's pose, minimising the pixel reprojection error.

use nalgebra::{DMatrix, DVector, Matrix3, Point2, Point3, Rotation3, Vector2, Vector3};

use crate::lm::{LeastSquares, LevenbergMarquardt};
pub use crate::outliers::{Dropped, OutlierRejection};
use crate::zhang::{focal_with_center, homography, intrinsics_closed_form, pose_from_homography};
use crate::{CalibError, Calibration, CalibrationView, Camera, Distortion, DistortionModel, Pose};

/// A checkerboard's inner-corner grid: `cols × rows` corners, `square` apart
/// (in the calibration's length unit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardSpec {
    pub cols: usize,
    pub rows: usize,
    pub square: f64,
}

impl BoardSpec {
    pub fn new(cols: usize, rows: usize, square: f64) -> Result<Self, CalibError> {
        if cols < 2 || rows < 2 || !(square.is_finite() && square > 0.0) {
            return Err(CalibError::InvalidModel {
                what: "board".into(),
                message: format!(
                    "{cols}x{rows} inner corners with square {square}: need at least 2x2 corners and a positive square size"
                ),
            });
        }
        Ok(Self { cols, rows, square })
    }

    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Corner `i = r·cols + c` sits at (c·square, r·square, 0) on the board.
    pub fn object_points(&self) -> Vec<Point3<f64>> {
        (0..self.rows)
            .flat_map(|r| {
                (0..self.cols)
                    .map(move |c| Point3::new(c as f64 * self.square, r as f64 * self.square, 0.0))
            })
            .collect()
    }
}

/// One view's correspondences: board points (z = 0) and their pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewObservation {
    pub name: String,
    pub object_points: Vec<Point3<f64>>,
    pub image_points: Vec<Point2<f64>>,
}

/// Settings for [`CameraCalibrator::calibrate`].
#[derive(Debug, Clone, Copy)]
pub struct CameraCalibrator {
    /// The lens model fitted (OpenCV's default Brown–Conrady, its
    /// `CALIB_RATIONAL_MODEL`, or `cv::fisheye`).
    pub model: DistortionModel,
    /// Keep k3 at 0 (usual for narrow lenses; Bouguet's default; for the
    /// fisheye model its θ⁷ term, as `fisheye::CALIB_FIX_K3`).
    pub fix_k3: bool,
    /// Keep fy/fx at the start value's ratio... of 1 (square pixels).
    pub fix_aspect: bool,
    /// Keep p1 = p2 = 0 (the fisheye model has none).
    pub zero_tangential: bool,
    /// A view is flagged as an outlier when its RMS exceeds this many times
    /// the median view RMS.
    pub outlier_factor: f64,
    /// Drop corners and views far outside the residuals' robust spread and
    /// solve again (see [`OutlierRejection`]); `None` solves once with
    /// every point.
    pub rejection: Option<OutlierRejection>,
    pub solver: LevenbergMarquardt,
}

impl Default for CameraCalibrator {
    fn default() -> Self {
        Self {
            model: DistortionModel::BrownConrady,
            fix_k3: false,
            fix_aspect: false,
            zero_tangential: false,
            outlier_factor: 3.0,
            rejection: None,
            solver: LevenbergMarquardt::default(),
        }
    }
}

/// One-sigma uncertainties of the intrinsics (0 for fixed parameters).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IntrinsicsStd {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// In the order of the model's OpenCV distortion vector
    /// ([`crate::DistortionModel::coefficient_names`]); unused slots 0.
    pub distortion: [f64; 8],
}

/// The result of a camera calibration.
#[derive(Debug, Clone)]
pub struct CameraCalibration {
    pub camera: Camera,
    /// `T_cam_board` per view.
    pub poses: Vec<Pose>,
    pub names: Vec<String>,
    /// sqrt(Σ|residual|² / points), as OpenCV's `calibrateCamera` returns.
    pub rms: f64,
    pub view_rms: Vec<f64>,
    pub std: IntrinsicsStd,
    /// Indices of views whose RMS is far above the others'.
    pub outliers: Vec<usize>,
    /// For each view of the result, its index among the views given (views
    /// dropped by the outlier rejection are missing).
    pub view_indices: Vec<usize>,
    /// What the outlier rejection left out, and why.
    pub dropped: Vec<Dropped>,
    pub iterations: usize,
    /// Per view, per point residual (projected − observed), pixels.
    pub residuals: Vec<Vec<Vector2<f64>>>,
}

impl CameraCalibration {
    /// A rig file with this camera and its views.
    pub fn to_calibration(&self) -> Calibration {
        let mut c = Calibration::new(self.camera);
        c.rms = Some(self.rms);
        c.views = self
            .names
            .iter()
            .zip(&self.poses)
            .zip(&self.view_rms)
            .map(|((n, p), r)| CalibrationView {
                name: n.clone(),
                pose: *p,
                rms: Some(*r),
            })
            .collect();
        c
    }
}

/// Intrinsics as one vector: fx, fy, cx, cy, then the model's OpenCV
/// distortion vector (5, 8 or 4 numbers; the slots after it stay 0).
pub(crate) const NQ: usize = 12;
pub(crate) type Params = [f64; NQ];
const FX: usize = 0;
const FY: usize = 1;

/// Intrinsics `q` of `model` → camera.
pub(crate) fn camera_from_params(size: (u32, u32), model: DistortionModel, q: &[f64]) -> Camera {
    Camera::new(size.0, size.1, q[0], q[1], q[2], q[3])
        .with_distortion(Distortion::from_coefficients(model, &q[4..]))
}

pub(crate) fn params_from_camera(c: &Camera) -> Params {
    let mut q = [0.0; NQ];
    q[..4].copy_from_slice(&[c.fx, c.fy, c.cx, c.cy]);
    for (slot, v) in q[4..].iter_mut().zip(c.distortion.coefficients()) {
        *slot = v;
    }
    q
}

/// Pose from 6 parameters (axis-angle, translation).
pub(crate) fn pose_from6(p: &[f64]) -> Pose {
    Pose::from_axis_angle(
        Vector3::new(p[0], p[1], p[2]),
        Vector3::new(p[3], p[4], p[5]),
    )
}

pub(crate) fn pose_to6(p: &Pose) -> [f64; 6] {
    let r = Rotation3::from_matrix_unchecked(p.rotation).scaled_axis();
    let t = p.translation;
    [r.x, r.y, r.z, t.x, t.y, t.z]
}

/// Projects board points through `pose` and `cam` (its skew is taken as
/// 0, as calibration fits none), pushing (u − u_obs, v − v_obs). Points
/// behind the camera get a large but finite residual so the solver backs
/// away from them.
pub(crate) fn push_residuals(
    cam: &Camera,
    pose: &Pose,
    obj: &[Point3<f64>],
    img: &[Point2<f64>],
    out: &mut Vec<f64>,
) {
    let d = &cam.distortion;
    for (x, m) in obj.iter().zip(img) {
        let p = pose.apply(x);
        if p.z <= 1e-9 {
            out.push(1e6);
            out.push(1e6);
            continue;
        }
        let n = d.apply(Vector2::new(p.x / p.z, p.y / p.z));
        out.push(cam.fx * n.x + cam.cx - m.x);
        out.push(cam.fy * n.y + cam.cy - m.y);
    }
}

/// Which intrinsics the solver moves, and how fixed ones are tied.
#[derive(Debug, Clone)]
pub(crate) struct IntrinsicMask {
    free: Vec<usize>,
    aspect: Option<f64>,
    base: Params,
    model: DistortionModel,
    size: (u32, u32),
}

impl IntrinsicMask {
    /// The free intrinsics of `cal`'s model around `base` (a camera of
    /// that model).
    pub fn new(cal: &CameraCalibrator, base: &Camera) -> Self {
        let model = cal.model;
        let names = model.coefficient_names();
        let fixed = |name: &str| {
            (cal.fix_k3 && name == "k3") || (cal.zero_tangential && (name == "p1" || name == "p2"))
        };
        let mut free: Vec<usize> = (0..4).collect();
        free.extend(
            (0..names.len())
                .filter(|&i| !fixed(names[i]))
                .map(|i| 4 + i),
        );
        let mut base_cam = *base;
        base_cam.distortion.model = model;
        let mut base = params_from_camera(&base_cam);
        for (i, name) in names.iter().enumerate() {
            if fixed(name) {
                base[4 + i] = 0.0;
            }
        }
        let aspect = if cal.fix_aspect {
            free.retain(|&i| i != FY);
            Some(base[FY] / base[FX])
        } else {
            None
        };
        Self {
            free,
            aspect,
            base,
            model,
            size: (base_cam.width, base_cam.height),
        }
    }

    pub fn len(&self) -> usize {
        self.free.len()
    }

    pub fn expand(&self, p: &[f64]) -> Params {
        let mut q = self.base;
        for (k, &i) in self.free.iter().enumerate() {
            q[i] = p[k];
        }
        if let Some(a) = self.aspect {
            q[FY] = q[FX] * a;
        }
        q
    }

    /// The camera of free parameters `p`.
    pub fn camera(&self, p: &[f64]) -> Camera {
        camera_from_params(self.size, self.model, &self.expand(p))
    }

    pub fn pack(&self, q: &Params) -> Vec<f64> {
        self.free.iter().map(|&i| q[i]).collect()
    }

    /// The free parameters of `cam`.
    pub fn pack_camera(&self, cam: &Camera) -> Vec<f64> {
        let mut c = *cam;
        c.distortion.model = self.model;
        self.pack(&params_from_camera(&c))
    }

    /// Standard deviations of all intrinsics from those of the free ones.
    pub fn expand_std(&self, s: &[f64]) -> IntrinsicsStd {
        let mut out = [0.0; NQ];
        for (k, &i) in self.free.iter().enumerate() {
            out[i] = s[k];
        }
        if let Some(a) = self.aspect {
            out[FY] = out[FX] * a;
        }
        let mut distortion = [0.0; 8];
        distortion.copy_from_slice(&out[4..]);
        IntrinsicsStd {
            fx: out[0],
            fy: out[1],
            cx: out[2],
            cy: out[3],
            distortion,
        }
    }
}

struct CameraProblem<'a> {
    mask: &'a IntrinsicMask,
    views: &'a [ViewObservation],
}

impl CameraProblem<'_> {
    fn view_residuals(&self, cam: &Camera, p6: &[f64], v: usize, out: &mut Vec<f64>) {
        let vw = &self.views[v];
        push_residuals(
            cam,
            &pose_from6(p6),
            &vw.object_points,
            &vw.image_points,
            out,
        );
    }
}

impl LeastSquares for CameraProblem<'_> {
    fn num_params(&self) -> usize {
        self.mask.len() + 6 * self.views.len()
    }

    fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
        out.clear();
        let cam = self.mask.camera(&p[..self.mask.len()]);
        let ni = self.mask.len();
        for v in 0..self.views.len() {
            self.view_residuals(&cam, &p[ni + 6 * v..ni + 6 * v + 6], v, out);
        }
    }

    /// JᵀJ is block-arrow shaped: the intrinsics touch every row, a
    /// view's pose only that view's rows. Each view's Jacobian (analytic,
    /// over the intrinsics and its 6 pose parameters, only on its own
    /// points; see [`jacobian`]) is formed alone and its normal-equation
    /// blocks are added in, never the mostly-zero full Jacobian.
    fn normal_equations(&self, p: &[f64], r: &[f64]) -> (DMatrix<f64>, DVector<f64>) {
        let ni = self.mask.len();
        let n = p.len();
        let mut jtj = DMatrix::zeros(n, n);
        let mut g = DVector::zeros(n);
        let mut row = 0;
        for v in 0..self.views.len() {
            let m = 2 * self.views[v].object_points.len();
            let p6 = &p[ni + 6 * v..ni + 6 * v + 6];
            let jv = self
                .mask
                .view_jacobian(&p[..ni], p6, &self.views[v].object_points);
            let rv = DVector::from_column_slice(&r[row..row + m]);
            let a = jv.tr_mul(&jv);
            let b = jv.tr_mul(&rv);
            // Local column k maps to global column `at(k)`.
            let at = |k: usize| if k < ni { k } else { ni + 6 * v + (k - ni) };
            for c in 0..ni + 6 {
                g[at(c)] += b[c];
                for k in 0..ni + 6 {
                    jtj[(at(k), at(c))] += a[(k, c)];
                }
            }
            row += m;
        }
        (jtj, g)
    }

    fn damped_step(
        &self,
        jtj: &DMatrix<f64>,
        g: &DVector<f64>,
        lambda: f64,
    ) -> Option<DVector<f64>> {
        jacobian::schur_step(self.mask.len(), self.views.len(), jtj, g, lambda)
    }
}

/// Zhang's closed form (falling back to a principal point at the image
/// centre when the views do not determine it) and each view's pose.
pub fn initial_guess(
    views: &[ViewObservation],
    size: (u32, u32),
) -> Result<(Camera, Vec<Pose>), CalibError> {
    let hs = views
        .iter()
        .map(|v| {
            let plane: Vec<Point2<f64>> = v
                .object_points
                .iter()
                .map(|p| Point2::new(p.x, p.y))
                .collect();
            homography(&plane, &v.image_points).map_err(|e| CalibError::InvalidModel {
                what: format!("view `{}`", v.name),
                message: e.to_string(),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let (w, h) = (size.0 as f64, size.1 as f64);
    let plausible = |k: &[f64; 4]| {
        k[0] > 0.05 * w && k[1] > 0.05 * w && k[0] < 100.0 * w && (k[0] / k[1] - 1.0).abs() < 0.5
            // Projectors often have lens shift: the principal point may sit
            // outside the image, but not absurdly far.
            && k[2] > -w && k[2] < 2.0 * w && k[3] > -h && k[3] < 2.0 * h
    };
    let centre = ((w - 1.0) / 2.0, (h - 1.0) / 2.0);
    let k = intrinsics_closed_form(&hs)
        .filter(|k| views.len() >= 3 && plausible(k))
        .or_else(|| focal_with_center(&hs, centre))
        .ok_or_else(|| CalibError::InvalidModel {
            what: "calibration".into(),
            message: "the views do not determine the focal length (are all boards parallel to the image?)".into(),
        })?;
    let cam = Camera::new(size.0, size.1, k[0], k[1], k[2], k[3]);
    let km: Matrix3<f64> = cam.k();
    let poses = hs
        .iter()
        .zip(views)
        .map(|(h, v)| {
            pose_from_homography(&km, h).ok_or_else(|| CalibError::InvalidModel {
                what: format!("view `{}`", v.name),
                message: "no pose from its homography".into(),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((cam, poses))
}

impl CameraCalibrator {
    /// Calibrates from at least 3 views (each ≥ 4 points), with the outlier
    /// rejection when one is configured.
    pub fn calibrate(
        &self,
        views: &[ViewObservation],
        size: (u32, u32),
    ) -> Result<CameraCalibration, CalibError> {
        match &self.rejection {
            Some(rej) => rej.calibrate(self, views, size),
            None => self.solve(views, size),
        }
    }

    /// One solve over every point of every view.
    pub(crate) fn solve(
        &self,
        views: &[ViewObservation],
        size: (u32, u32),
    ) -> Result<CameraCalibration, CalibError> {
        self.solve_from(views, size, None)
    }

    /// One solve, from `warm` (a camera of the model and one pose per
    /// view: the previous solve of a rejection round, whose optimum moved
    /// only by the points dropped) or else from [`Self::start`].
    pub(crate) fn solve_from(
        &self,
        views: &[ViewObservation],
        size: (u32, u32),
        warm: Option<(Camera, Vec<Pose>)>,
    ) -> Result<CameraCalibration, CalibError> {
        check_views(views)?;
        let (cam0, poses0) = match warm {
            Some(w) if w.1.len() == views.len() => w,
            _ => self.start(views, size)?,
        };
        let mask = IntrinsicMask::new(self, &cam0);
        let problem = CameraProblem { mask: &mask, views };
        let mut start = mask.pack_camera(&cam0);
        for p in &poses0 {
            start.extend_from_slice(&pose_to6(p));
        }
        let rep = self.solver.solve(&problem, &start);
        let ni = mask.len();
        let camera = mask.camera(&rep.params[..ni]);
        camera.validate("calibrated camera")?;
        let poses: Vec<Pose> = (0..views.len())
            .map(|v| pose_from6(&rep.params[ni + 6 * v..ni + 6 * v + 6]))
            .collect();
        let mut residuals = Vec::with_capacity(views.len());
        let mut view_rms = Vec::with_capacity(views.len());
        let mut row = 0;
        let mut total = 0.0;
        let mut count = 0usize;
        for v in views {
            let n = v.object_points.len();
            let res: Vec<Vector2<f64>> = (0..n)
                .map(|i| Vector2::new(rep.residuals[row + 2 * i], rep.residuals[row + 2 * i + 1]))
                .collect();
            row += 2 * n;
            let ss: f64 = res.iter().map(|r| r.norm_squared()).sum();
            total += ss;
            count += n;
            view_rms.push((ss / n as f64).sqrt());
            residuals.push(res);
        }
        let rms = (total / count as f64).sqrt();
        let std = mask.expand_std(&rep.std_devs()[..ni]);
        let outliers = outlier_views(&view_rms, self.outlier_factor);
        Ok(CameraCalibration {
            camera,
            poses,
            names: views.iter().map(|v| v.name.clone()).collect(),
            rms,
            view_rms,
            std,
            outliers,
            view_indices: (0..views.len()).collect(),
            dropped: Vec::new(),
            iterations: rep.iterations,
            residuals,
        })
    }

    /// The camera and poses the solve starts from. Brown–Conrady and
    /// rational: Zhang's closed form, no distortion (as OpenCV; the
    /// Brown–Conrady optimum is no start for the rational model: there its
    /// gradient almost vanishes, k4–k6 entering as the numerator's terms
    /// do). Fisheye, whose undistorted model is not the pinhole Zhang
    /// assumes: a Brown–Conrady solve with the same settings, its radial
    /// curve refitted by the fisheye polynomial over the radii the views
    /// cover.
    fn start(
        &self,
        views: &[ViewObservation],
        size: (u32, u32),
    ) -> Result<(Camera, Vec<Pose>), CalibError> {
        if self.model == DistortionModel::Fisheye {
            let bc = CameraCalibrator {
                model: DistortionModel::BrownConrady,
                rejection: None,
                ..*self
            }
            .solve(views, size)?;
            let mut cam = bc.camera;
            cam.distortion = fisheye_like(&bc.camera, views, self.fix_k3);
            return Ok((cam, bc.poses));
        }
        let (mut cam0, poses0) = initial_guess(views, size)?;
        if self.fix_aspect {
            // Square pixels unless told otherwise.
            let f = 0.5 * (cam0.fx + cam0.fy);
            cam0.fx = f;
            cam0.fy = f;
        }
        Ok((cam0, poses0))
    }
}

/// At least 3 views, each of ≥ 4 matching points on z = 0.
fn check_views(views: &[ViewObservation]) -> Result<(), CalibError> {
    if views.len() < 3 {
        return Err(CalibError::InvalidModel {
            what: "calibration".into(),
            message: format!("needs at least 3 usable views, got {}", views.len()),
        });
    }
    for v in views {
        if v.object_points.len() != v.image_points.len() || v.object_points.len() < 4 {
            return Err(CalibError::InvalidModel {
                what: format!("view `{}`", v.name),
                message: format!(
                    "needs ≥ 4 matching points, has {} board and {} image points",
                    v.object_points.len(),
                    v.image_points.len()
                ),
            });
        }
        if v.object_points.iter().any(|p| p.z != 0.0) {
            return Err(CalibError::InvalidModel {
                what: format!("view `{}`", v.name),
                message: "board points must lie on z = 0".into(),
            });
        }
    }
    Ok(())
}

/// Fisheye coefficients whose radial curve θd(θ) matches `cam`'s
/// (Brown–Conrady, tangential terms ignored) in the least-squares sense
/// over the undistorted radii of the observed corners: with θ = atan r and
/// r_d the Brown–Conrady distorted radius, θd = r_d and
/// r_d − θ = k1 θ³ + k2 θ⁵ + k3 θ⁷ + k4 θ⁹ is linear in the k's.
fn fisheye_like(cam: &Camera, views: &[ViewObservation], fix_k3: bool) -> Distortion {
    let r_max = views
        .iter()
        .flat_map(|v| &v.image_points)
        .filter_map(|p| cam.undistort(*p).ok())
        .map(|n| n.norm())
        .fold(0.0, f64::max)
        .max(1e-3);
    let d = cam.distortion;
    let cols: Vec<usize> = (0..4).filter(|&i| !(fix_k3 && i == 2)).collect();
    let n = cols.len();
    let mut ata = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut atb = nalgebra::DVector::<f64>::zeros(n);
    for s in 1..=64 {
        let r = r_max * s as f64 / 64.0;
        let r2 = r * r;
        let rd = r * (1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3)));
        let theta = r.atan();
        let row: Vec<f64> = cols.iter().map(|&i| theta.powi(2 * i as i32 + 3)).collect();
        for a in 0..n {
            atb[a] += row[a] * (rd - theta);
            for b in 0..n {
                ata[(a, b)] += row[a] * row[b];
            }
        }
    }
    let mut k = [0.0; 4];
    if let Some(x) = ata.cholesky().map(|c| c.solve(&atb)) {
        for (a, &i) in cols.iter().enumerate() {
            k[i] = x[a];
        }
    }
    Distortion::from_coefficients(DistortionModel::Fisheye, &k)
}

/// Views whose RMS exceeds `factor` × the median view RMS (and 0.1 px, so
/// a perfect synthetic set flags nothing).
pub fn outlier_views(view_rms: &[f64], factor: f64) -> Vec<usize> {
    let mut s = view_rms.to_vec();
    s.sort_by(f64::total_cmp);
    let med = if s.is_empty() { 0.0 } else { s[s.len() / 2] };
    view_rms
        .iter()
        .enumerate()
        .filter(|(_, r)| **r > factor * med && **r > 0.1)
        .map(|(i, _)| i)
        .collect()
}

mod jacobian;
#[cfg(test)]
pub(crate) mod tests;
