//! Projector–camera calibration from Gray-code captures of a board
//! (D. Moreno and G. Taubin, "Simple, accurate, and robust projector-camera
//! calibration", 3DIMPVT 2012): each board corner's projector coordinate
//! comes from a local homography fitted to the decoded camera pixels around
//! it (their §3.2 — local, so lens distortion does not bias it); the
//! projector is then calibrated like a camera, and finally camera,
//! projector and their relative pose are refined together (their §3.3, a
//! stereo calibration) over all views.

use genscan_acquire::graycode::{
    CodeMaps, FrameRole, FrameSource, GrayCodeDecoder, GrayCodeLayout,
};
use nalgebra::{Matrix3, Point2, Point3, Vector3};

use crate::camera_calib::{
    pose_from6, pose_to6, push_residuals, CameraCalibration, CameraCalibrator, IntrinsicMask,
    IntrinsicsStd, ViewObservation,
};
use crate::lm::{LeastSquares, LevenbergMarquardt};
use crate::zhang::{apply_h, homography};
use crate::{CalibError, Calibration, CalibrationView, Camera, Pose, Projector};

/// Settings of the projector–camera calibration.
#[derive(Debug, Clone, Copy)]
pub struct ProcamCalibrator {
    pub camera: CameraCalibrator,
    pub projector: CameraCalibrator,
    /// Half size (camera pixels) of the window around each corner whose
    /// decoded pixels feed the local homography.
    pub window_half: usize,
    /// A corner is used for the projector only if at least this fraction
    /// of its window decoded.
    pub min_decoded_fraction: f64,
    pub solver: LevenbergMarquardt,
}

impl Default for ProcamCalibrator {
    fn default() -> Self {
        Self {
            camera: CameraCalibrator::default(),
            projector: CameraCalibrator::default(),
            window_half: 24,
            min_decoded_fraction: 0.2,
            solver: LevenbergMarquardt::default(),
        }
    }
}

/// One board pose: its corners in the camera and, where decoded, in the
/// projector.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcamView {
    pub name: String,
    pub object_points: Vec<Point3<f64>>,
    pub camera_points: Vec<Point2<f64>>,
    pub projector_points: Vec<Option<Point2<f64>>>,
}

/// The projector coordinate of each camera corner by a local homography
/// (Moreno & Taubin §3.2). `None` where too little of the window decoded or
/// the fit is degenerate.
pub fn projector_corners(
    codes: &CodeMaps,
    corners: &[Point2<f64>],
    half: usize,
    min_fraction: f64,
) -> Vec<Option<Point2<f64>>> {
    let rows = match &codes.row {
        Some(r) => r,
        None => return vec![None; corners.len()],
    };
    let (w, h) = (codes.width as i64, codes.height as i64);
    let hw = half as i64;
    corners
        .iter()
        .map(|c| {
            let (cx, cy) = (c.x.round() as i64, c.y.round() as i64);
            let mut cam = Vec::new();
            let mut proj = Vec::new();
            for y in (cy - hw).max(0)..=(cy + hw).min(h - 1) {
                for x in (cx - hw).max(0)..=(cx + hw).min(w - 1) {
                    let i = (y * w + x) as usize;
                    let (col, row) = (codes.column[i], rows[i]);
                    if col.is_finite() && row.is_finite() {
                        cam.push(Point2::new(x as f64, y as f64));
                        proj.push(Point2::new(col as f64, row as f64));
                    }
                }
            }
            let total = ((2 * hw + 1) * (2 * hw + 1)) as f64;
            if (cam.len() as f64) < min_fraction * total || cam.len() < 16 {
                return None;
            }
            let hm = homography(&cam, &proj).ok()?;
            let p = apply_h(&hm, *c);
            (p.x.is_finite() && p.y.is_finite()).then_some(p)
        })
        .collect()
}

/// One board pose from its Gray-code capture: the board's corners found in
/// the white frame, the capture decoded, each corner mapped into the
/// projector. Returns the view and the camera image size.
#[allow(clippy::too_many_arguments)]
pub fn view_from_capture(
    name: &str,
    layout: &GrayCodeLayout,
    frames: &dyn FrameSource,
    board: &crate::camera_calib::BoardSpec,
    detector: &crate::checkerboard::CheckerboardDetector,
    decoder: &GrayCodeDecoder,
    window_half: usize,
    min_fraction: f64,
) -> Result<(ProcamView, (u32, u32)), CalibError> {
    if !layout.white_black || !frames.has(FrameRole::White) {
        return Err(CalibError::Input(format!(
            "{name}: the capture has no all-white frame to find the board in"
        )));
    }
    let white = frames.load(FrameRole::White)?;
    let size = (white.width, white.height);
    let found = detector.detect(&white, board, &frames.label(FrameRole::White))?;
    drop(white);
    let codes = decoder.decode(layout, frames)?;
    if codes.row.is_none() {
        return Err(CalibError::Input(format!(
            "{name}: the capture has column codes only; projector calibration needs row codes too"
        )));
    }
    let pp = projector_corners(&codes, &found.corners, window_half, min_fraction);
    Ok((
        ProcamView {
            name: name.to_string(),
            object_points: board.object_points(),
            camera_points: found.corners,
            projector_points: pp,
        },
        size,
    ))
}

/// The result of a projector–camera calibration.
#[derive(Debug, Clone)]
pub struct ProcamCalibration {
    pub camera: Camera,
    pub projector: Camera,
    /// `T_proj_cam`: X_p = R·X_c + T.
    pub pose: Pose,
    /// `T_cam_board` per view.
    pub board_poses: Vec<Pose>,
    pub names: Vec<String>,
    /// For each view of the result, its index among the views given: the
    /// views both separate calibrations kept (with an
    /// [`crate::camera_calib::OutlierRejection`] configured, what either
    /// dropped — whole views and single corners, listed in
    /// `camera_alone.dropped` and `projector_alone.dropped` — stays out of
    /// the joint refinement too).
    pub view_indices: Vec<usize>,
    pub rms_camera: f64,
    pub rms_projector: f64,
    /// Over the camera and projector points together.
    pub rms: f64,
    pub view_rms_camera: Vec<f64>,
    pub view_rms_projector: Vec<f64>,
    pub std_camera: IntrinsicsStd,
    pub std_projector: IntrinsicsStd,
    /// 1-σ of T's components.
    pub std_translation: Vector3<f64>,
    /// Corners with a projector coordinate, per view.
    pub projector_corners: Vec<usize>,
    pub iterations: usize,
    /// The separate camera and projector calibrations the joint one started from.
    pub camera_alone: CameraCalibration,
    pub projector_alone: CameraCalibration,
}

impl ProcamCalibration {
    pub fn to_calibration(&self) -> Calibration {
        let mut c = Calibration::new(self.camera);
        c.projector = Some(Projector {
            intrinsics: self.projector,
            pose: self.pose,
        });
        c.rms = Some(self.rms);
        c.views = self
            .names
            .iter()
            .zip(&self.board_poses)
            .zip(&self.view_rms_camera)
            .map(|((n, p), r)| CalibrationView {
                name: n.clone(),
                pose: *p,
                rms: Some(*r),
            })
            .collect();
        c
    }
}

/// The joint refinement over the views and corners both separate
/// calibrations kept: per view the camera's and the projector's
/// correspondences.
struct Joint<'a> {
    cam: &'a IntrinsicMask,
    proj: &'a IntrinsicMask,
    cam_views: &'a [ViewObservation],
    proj_views: &'a [ViewObservation],
}

impl Joint<'_> {
    fn split<'p>(&self, p: &'p [f64]) -> (Camera, Camera, Pose, &'p [f64]) {
        let (nc, np) = (self.cam.len(), self.proj.len());
        let qc = self.cam.camera(&p[..nc]);
        let qp = self.proj.camera(&p[nc..nc + np]);
        let t = pose_from6(&p[nc + np..nc + np + 6]);
        (qc, qp, t, &p[nc + np + 6..])
    }
}

impl LeastSquares for Joint<'_> {
    fn num_params(&self) -> usize {
        self.cam.len() + self.proj.len() + 6 + 6 * self.cam_views.len()
    }

    fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
        out.clear();
        let (qc, qp, t_pc, poses) = self.split(p);
        for (v, (cv, pv)) in self.cam_views.iter().zip(self.proj_views).enumerate() {
            let t_cb = pose_from6(&poses[6 * v..6 * v + 6]);
            push_residuals(&qc, &t_cb, &cv.object_points, &cv.image_points, out);
            let t_pb = t_pc.compose(&t_cb);
            push_residuals(&qp, &t_pb, &pv.object_points, &pv.image_points, out);
        }
    }
}

fn mean_pose(poses: &[Pose]) -> Pose {
    let mut r = Matrix3::zeros();
    let mut t = Vector3::zeros();
    for p in poses {
        r += p.rotation;
        t += p.translation;
    }
    let svd = r.svd(true, true);
    let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v"));
    let mut rot = u * vt;
    if rot.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        rot = u2 * vt;
    }
    Pose::new(rot, t / poses.len() as f64)
}

fn rms_of(r: &[f64]) -> f64 {
    if r.is_empty() {
        return 0.0;
    }
    (r.iter().map(|v| v * v).sum::<f64>() / (r.len() / 2) as f64).sqrt()
}

impl ProcamCalibrator {
    pub fn calibrate(
        &self,
        views: &[ProcamView],
        camera_size: (u32, u32),
        projector_size: (u32, u32),
    ) -> Result<ProcamCalibration, CalibError> {
        if views.len() < 3 {
            return Err(CalibError::Input(format!(
                "projector–camera calibration needs at least 3 board poses, got {}",
                views.len()
            )));
        }
        let cam_views: Vec<ViewObservation> = views
            .iter()
            .map(|v| ViewObservation {
                name: v.name.clone(),
                object_points: v.object_points.clone(),
                image_points: v.camera_points.clone(),
            })
            .collect();
        let pidx: Vec<Vec<usize>> = views
            .iter()
            .map(|v| {
                (0..v.projector_points.len())
                    .filter(|&i| v.projector_points[i].is_some())
                    .collect()
            })
            .collect();
        let proj_views: Vec<ViewObservation> = views
            .iter()
            .zip(&pidx)
            .map(|(v, idx)| ViewObservation {
                name: v.name.clone(),
                object_points: idx.iter().map(|&i| v.object_points[i]).collect(),
                image_points: idx
                    .iter()
                    .map(|&i| v.projector_points[i].expect("filtered"))
                    .collect(),
            })
            .collect();
        for pv in &proj_views {
            if pv.object_points.len() < 6 {
                return Err(CalibError::Input(format!(
                    "{}: only {} board corners have a decoded projector coordinate (need ≥ 6): is the board lit by the patterns?",
                    pv.name,
                    pv.object_points.len()
                )));
            }
        }
        let cam = self.camera.calibrate(&cam_views, camera_size)?;
        let proj = self.projector.calibrate(&proj_views, projector_size)?;
        let kept = kept_views(&cam, &proj, views.len());
        if kept.len() < 3 {
            return Err(CalibError::Input(format!(
                "after leaving out the outliers only {} board poses remain in both the camera and the projector calibration (need ≥ 3)",
                kept.len()
            )));
        }
        let pose_of = |r: &CameraCalibration, v: usize| {
            let k = r
                .view_indices
                .iter()
                .position(|&i| i == v)
                .expect("kept view");
            r.poses[k]
        };
        let rel: Vec<Pose> = kept
            .iter()
            .map(|&v| pose_of(&proj, v).compose(&pose_of(&cam, v).inverse()))
            .collect();
        let t0 = mean_pose(&rel);
        let joint_cam = without_dropped(&cam_views, &kept, &cam);
        let joint_proj = without_dropped(&proj_views, &kept, &proj);

        let cmask = IntrinsicMask::new(&self.camera, &cam.camera);
        let pmask = IntrinsicMask::new(&self.projector, &proj.camera);
        let problem = Joint {
            cam: &cmask,
            proj: &pmask,
            cam_views: &joint_cam,
            proj_views: &joint_proj,
        };
        let mut start = cmask.pack_camera(&cam.camera);
        start.extend(pmask.pack_camera(&proj.camera));
        start.extend_from_slice(&pose_to6(&t0));
        for &v in &kept {
            start.extend_from_slice(&pose_to6(&pose_of(&cam, v)));
        }
        let rep = self.solver.solve(&problem, &start);
        let (camera, projector, pose, poses) = problem.split(&rep.params);
        camera.validate("calibrated camera")?;
        projector.validate("calibrated projector")?;
        let board_poses: Vec<Pose> = (0..kept.len())
            .map(|v| pose_from6(&poses[6 * v..6 * v + 6]))
            .collect();

        let mut row = 0;
        let (mut rc, mut rp) = (Vec::new(), Vec::new());
        let (mut vrc, mut vrp) = (Vec::new(), Vec::new());
        for (cv, pv) in joint_cam.iter().zip(&joint_proj) {
            let nc = 2 * cv.image_points.len();
            let np = 2 * pv.image_points.len();
            let a = &rep.residuals[row..row + nc];
            let b = &rep.residuals[row + nc..row + nc + np];
            vrc.push(rms_of(a));
            vrp.push(rms_of(b));
            rc.extend_from_slice(a);
            rp.extend_from_slice(b);
            row += nc + np;
        }
        let sd = rep.std_devs();
        let (nc, np) = (cmask.len(), pmask.len());
        let std_camera: IntrinsicsStd = cmask.expand_std(&sd[..nc]);
        let std_projector = pmask.expand_std(&sd[nc..nc + np]);
        // σ of T from the covariance of (rvec, t): t's own block.
        let std_translation = Vector3::new(sd[nc + np + 3], sd[nc + np + 4], sd[nc + np + 5]);
        Ok(ProcamCalibration {
            camera,
            projector,
            pose,
            board_poses,
            names: kept.iter().map(|&v| views[v].name.clone()).collect(),
            view_indices: kept,
            rms_camera: rms_of(&rc),
            rms_projector: rms_of(&rp),
            rms: rms_of(&rep.residuals),
            view_rms_camera: vrc,
            view_rms_projector: vrp,
            std_camera,
            std_projector,
            std_translation,
            projector_corners: joint_proj.iter().map(|v| v.image_points.len()).collect(),
            iterations: rep.iterations,
            camera_alone: cam,
            projector_alone: proj,
        })
    }
}

/// The views (indices among `n` given) that neither calibration dropped.
fn kept_views(cam: &CameraCalibration, proj: &CameraCalibration, n: usize) -> Vec<usize> {
    (0..n)
        .filter(|v| cam.view_indices.contains(v) && proj.view_indices.contains(v))
        .collect()
}

/// `views[kept]` without the single corners `r`'s rejection dropped.
fn without_dropped(
    views: &[ViewObservation],
    kept: &[usize],
    r: &CameraCalibration,
) -> Vec<ViewObservation> {
    kept.iter()
        .map(|&v| {
            let gone: Vec<usize> = r
                .dropped
                .iter()
                .filter(|d| d.view == v)
                .filter_map(|d| d.corner)
                .collect();
            let view = &views[v];
            let keep = |i: &usize| !gone.contains(i);
            let idx: Vec<usize> = (0..view.image_points.len()).filter(keep).collect();
            ViewObservation {
                name: view.name.clone(),
                object_points: idx.iter().map(|&i| view.object_points[i]).collect(),
                image_points: idx.iter().map(|&i| view.image_points[i]).collect(),
            }
        })
        .collect()
}

/// How well a given rig (camera, projector and `T_proj_cam`, all held
/// fixed) explains board views: only each board's pose is fitted. Judges a
/// calibration on data it was not fitted to, e.g. a published one on our
/// correspondences.
#[derive(Debug, Clone)]
pub struct RigReprojection {
    /// Over the camera and projector points together (as
    /// [`ProcamCalibration::rms`]).
    pub rms: f64,
    pub rms_camera: f64,
    pub rms_projector: f64,
    /// `T_cam_board` per view, fitted.
    pub board_poses: Vec<Pose>,
}

struct FixedRig<'a> {
    qc: Camera,
    qp: Camera,
    t_pc: Pose,
    view: &'a ProcamView,
}

impl LeastSquares for FixedRig<'_> {
    fn num_params(&self) -> usize {
        6
    }

    fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
        out.clear();
        let t_cb = pose_from6(p);
        let v = self.view;
        push_residuals(&self.qc, &t_cb, &v.object_points, &v.camera_points, out);
        let t_pb = self.t_pc.compose(&t_cb);
        for (x, m) in v.object_points.iter().zip(&v.projector_points) {
            if let Some(m) = m {
                push_residuals(&self.qp, &t_pb, &[*x], &[*m], out);
            }
        }
    }
}

/// Fits each view's board pose with the rig fixed and reports the
/// reprojection errors (see [`RigReprojection`]).
pub fn evaluate_rig(
    camera: &Camera,
    projector: &Camera,
    t_proj_cam: &Pose,
    views: &[ProcamView],
    solver: &LevenbergMarquardt,
) -> Result<RigReprojection, CalibError> {
    let (qc, qp) = (*camera, *projector);
    let (mut rc, mut rp) = (Vec::new(), Vec::new());
    let mut board_poses = Vec::new();
    for v in views {
        // Start: the board's homography to undistorted normalised camera
        // coordinates gives its pose with K = I.
        let plane: Vec<Point2<f64>> = v.object_points.iter().map(|p| p.xy()).collect();
        let norm = v
            .camera_points
            .iter()
            .map(|c| camera.undistort(*c).map(Point2::from))
            .collect::<Result<Vec<_>, _>>()?;
        let bad = |m: &str| CalibError::InvalidModel {
            what: format!("view `{}`", v.name),
            message: m.to_string(),
        };
        let h = homography(&plane, &norm).map_err(|e| bad(&e.to_string()))?;
        let start = crate::zhang::pose_from_homography(&Matrix3::identity(), &h)
            .ok_or_else(|| bad("no pose from its homography"))?;
        let problem = FixedRig {
            qc,
            qp,
            t_pc: *t_proj_cam,
            view: v,
        };
        let rep = solver.solve(&problem, &pose_to6(&start));
        let nc = 2 * v.camera_points.len();
        rc.extend_from_slice(&rep.residuals[..nc]);
        rp.extend_from_slice(&rep.residuals[nc..]);
        board_poses.push(pose_from6(&rep.params));
    }
    let all: Vec<f64> = rc.iter().chain(&rp).copied().collect();
    Ok(RigReprojection {
        rms: rms_of(&all),
        rms_camera: rms_of(&rc),
        rms_projector: rms_of(&rp),
        board_poses,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera_calib::tests::{board_poses, Noise};
    use crate::camera_calib::BoardSpec;
    use crate::Distortion;

    fn rig() -> (Camera, Camera, Pose) {
        let cam = Camera::new(640, 480, 800.0, 801.0, 322.0, 241.0).with_distortion(Distortion {
            k1: -0.15,
            k2: 0.05,
            ..Default::default()
        });
        // A projector with lens shift (principal point below its image).
        let proj =
            Camera::new(800, 600, 1400.0, 1400.0, 400.0, 700.0).with_distortion(Distortion {
                k1: 0.02,
                ..Default::default()
            });
        // Projector 150 mm to the camera's right, turned 12° towards it.
        let t_cam_proj = Pose::from_axis_angle(
            Vector3::new(0.0, -0.21, 0.0),
            Vector3::new(150.0, -10.0, 5.0),
        );
        (cam, proj, t_cam_proj.inverse())
    }

    /// Exact corner coordinates through both models, with noise: the math
    /// of the joint refinement against truth.
    #[test]
    fn recovers_synthetic_procam_rig() {
        let (cam, proj, t_pc) = rig();
        let board = BoardSpec::new(9, 7, 20.0).unwrap();
        let mut noise = Noise::new(11);
        let views: Vec<ProcamView> = board_poses(&board, 6)
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let obj = board.object_points();
                let mut n = |v: f64| v + 0.05 * noise.gauss();
                let cp = obj
                    .iter()
                    .map(|x| cam.project(&p.apply(x)).unwrap())
                    .map(|q| Point2::new(n(q.x), n(q.y)))
                    .collect();
                let pp = obj
                    .iter()
                    .map(|x| proj.project(&t_pc.apply(&p.apply(x))).unwrap())
                    .map(|q| Some(Point2::new(n(q.x), n(q.y))))
                    .collect();
                ProcamView {
                    name: format!("v{i}"),
                    object_points: obj,
                    camera_points: cp,
                    projector_points: pp,
                }
            })
            .collect();
        let cal = ProcamCalibrator {
            camera: CameraCalibrator {
                fix_k3: true,
                zero_tangential: true,
                ..Default::default()
            },
            projector: CameraCalibrator {
                fix_k3: true,
                zero_tangential: true,
                ..Default::default()
            },
            ..Default::default()
        };
        let r = cal.calibrate(&views, (640, 480), (800, 600)).unwrap();
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        assert!(
            rel(r.projector.fx, proj.fx) < 0.005,
            "proj fx {}",
            r.projector.fx
        );
        assert!(
            rel(r.projector.fy, proj.fy) < 0.005,
            "proj fy {}",
            r.projector.fy
        );
        assert!(
            (r.projector.cy - proj.cy).abs() < 0.005 * proj.fy,
            "proj cy {}",
            r.projector.cy
        );
        assert!(rel(r.camera.fx, cam.fx) < 0.002);
        let dt = (r.pose.translation - t_pc.translation).norm();
        assert!(
            dt < 0.5,
            "translation off by {dt} mm: {} vs {}",
            r.pose.translation,
            t_pc.translation
        );
        assert!(r.rms < 0.1, "rms {}", r.rms);
    }

    /// The real captures (5 poses, 9×7 corners): RMS no worse than the
    /// published 0.857 px; T against the published one, with the published
    /// rig judged on our correspondences.
    #[test]
    #[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
    fn real_procam_captures() {
        let root = crate::shared_data("procam-chessboard");
        let root = root.as_path();
        let layout = GrayCodeLayout::opencv(1024, 768);
        let board = BoardSpec::new(9, 7, 75.0).unwrap();
        let det = crate::checkerboard::CheckerboardDetector::default();
        let cal = ProcamCalibrator::default();
        let mut views = Vec::new();
        let mut size = (0, 0);
        for i in 0..5 {
            let dir = root.join(format!("capture_{i}"));
            let frames =
                genscan_acquire::graycode::FileFrames::in_name_order(&layout, &dir).unwrap();
            let (v, s) = view_from_capture(
                &format!("capture_{i}"),
                &layout,
                &frames,
                &board,
                &det,
                &GrayCodeDecoder::default(),
                cal.window_half,
                cal.min_decoded_fraction,
            )
            .unwrap();
            size = s;
            views.push(v);
        }
        let show = |what: &str, r: &ProcamCalibration| {
            let t = r.pose.translation;
            eprintln!(
                "{what}: rms {:.4} (camera {:.4}, projector {:.4}); cam f ({:.1}, {:.1}) c ({:.1}, {:.1}); proj f ({:.1} ± {:.1}, {:.1}) c ({:.1}, {:.1} ± {:.1}) k {:?}; T ({:.2}, {:.2}, {:.2}) ± ({:.2}, {:.2}, {:.2})",
                r.rms, r.rms_camera, r.rms_projector, r.camera.fx, r.camera.fy, r.camera.cx,
                r.camera.cy, r.projector.fx, r.std_projector.fx, r.projector.fy, r.projector.cx,
                r.projector.cy, r.std_projector.cy, r.projector.distortion, t.x, t.y, t.z,
                r.std_translation.x, r.std_translation.y, r.std_translation.z
            );
        };
        let r = cal.calibrate(&views, size, (1024, 768)).unwrap();
        show("real procam", &r);
        assert!(r.rms <= 0.857, "rms {}", r.rms);
        assert!(r.projector_corners.iter().all(|&n| n == 63));
        let t = r.pose.translation;

        // The published rig (calibration_result.xml). Its projector was
        // calibrated at twice the pattern resolution (see the structured-
        // light notes): halve its focal lengths and principal point to put
        // it in our decoded coordinates; distortion is unit-free.
        let published = crate::read_calibration_with(
            &root.join("calibration_result.xml"),
            &crate::ImportOptions {
                image_size: Some(size),
                projector_size: Some((2048, 1536)),
            },
        )
        .unwrap();
        let pp = published.projector.unwrap();
        let mut pub_proj = pp.intrinsics;
        pub_proj.width = 1024;
        pub_proj.height = 768;
        pub_proj.fx /= 2.0;
        pub_proj.fy /= 2.0;
        pub_proj.cx /= 2.0;
        pub_proj.cy /= 2.0;
        let tp = pp.pose.translation;
        let theirs =
            evaluate_rig(&published.camera, &pub_proj, &pp.pose, &views, &cal.solver).unwrap();
        let mine = evaluate_rig(&r.camera, &r.projector, &r.pose, &views, &cal.solver).unwrap();
        eprintln!(
            "on our correspondences: published rig rms {:.4} (camera {:.4}, projector {:.4}), ours {:.4} (camera {:.4}, projector {:.4})",
            theirs.rms, theirs.rms_camera, theirs.rms_projector, mine.rms, mine.rms_camera, mine.rms_projector
        );
        // Were the 2× pixels centred differently (x₂ = 2·x + 0.5), the
        // principal point would sit a quarter pixel lower: no better.
        let mut shifted = pub_proj;
        shifted.cx -= 0.25;
        shifted.cy -= 0.25;
        let theirs2 =
            evaluate_rig(&published.camera, &shifted, &pp.pose, &views, &cal.solver).unwrap();
        eprintln!(
            "published rig, other pixel-centre convention: rms {:.4}",
            theirs2.rms
        );
        assert!(theirs2.rms > 1.5 * r.rms);
        // Fitting only the board poses reproduces our joint optimum.
        assert!(
            (mine.rms - r.rms).abs() < 1e-3 * r.rms,
            "{} vs {}",
            mine.rms,
            r.rms
        );
        // The published rig explains our correspondences worse than ours.
        assert!(
            theirs.rms > 1.5 * r.rms,
            "published {} vs ours {}",
            theirs.rms,
            r.rms
        );
        // Its projector principal point sits near the bottom of the image
        // (lens shift); so does ours, without being constrained.
        assert!(pub_proj.cy > 0.8 * 768.0 && r.projector.cy > 0.8 * 768.0);

        // x and y agree; z does not (measured −241.4 ± 5.2 mm vs −100.8, 27 σ
        // by our covariance). Five nearly fronto-parallel boards at ~3.4 m
        // leave the projector's distance and focal length nearly
        // interchangeable: f/Z agrees to 0.1 % while f differs by 4.4 %, and
        // the principal points differ too (cy 855 vs 679 of 768, both below
        // the middle: lens shift). The published solution sits elsewhere
        // along that valley; on our data it costs 0.594 px against our
        // 0.263 px, so our correspondences do not support it.
        assert!((t.x - tp.x).abs() < 0.025 * tp.norm(), "T {t}");
        assert!((t.y - tp.y).abs() < 0.025 * tp.norm(), "T {t}");
        let zc: f64 = r.board_poses.iter().map(|p| p.translation.z).sum::<f64>() / 5.0;
        let z_ours = zc + t.z;
        let z_pub = zc + tp.z;
        eprintln!(
            "T z {:.1} ± {:.1} vs published {:.1} ({:.1} σ); projector distance {:.0} vs {:.0} mm, fx/Z {:.4} vs {:.4}",
            t.z, r.std_translation.z, tp.z, (t.z - tp.z) / r.std_translation.z,
            z_ours, z_pub, r.projector.fx / z_ours, pub_proj.fx / z_pub
        );
        let fz = (r.projector.fx / z_ours) / (pub_proj.fx / z_pub) - 1.0;
        let f = r.projector.fx / pub_proj.fx - 1.0;
        assert!(
            fz.abs() < 0.01 && fz.abs() < 0.5 * f.abs(),
            "f/Z {fz} vs f {f}"
        );

        // Projector distortion is not the cause: with k1, k2 only, z moves
        // by less than its σ.
        let simple = ProcamCalibrator {
            projector: CameraCalibrator {
                fix_k3: true,
                zero_tangential: true,
                ..Default::default()
            },
            ..cal
        };
        let r2 = simple.calibrate(&views, size, (1024, 768)).unwrap();
        show("projector k1 k2 only", &r2);
        assert!((r2.pose.translation.z - t.z).abs() < r.std_translation.z);
    }

    #[test]
    fn local_homography_maps_corner_exactly_for_planar_codes() {
        // Codes from an exact homography: the corner maps through it.
        let h = Matrix3::new(1.1, 0.05, 10.0, -0.02, 0.95, 5.0, 1e-5, 2e-5, 1.0);
        let (w, hh) = (120u32, 90u32);
        let mut col = vec![f32::NAN; (w * hh) as usize];
        let mut row = vec![f32::NAN; (w * hh) as usize];
        for y in 0..hh {
            for x in 0..w {
                let p = apply_h(&h, Point2::new(x as f64, y as f64));
                col[(y * w + x) as usize] = p.x as f32;
                row[(y * w + x) as usize] = p.y as f32;
            }
        }
        let codes = CodeMaps {
            width: w,
            height: hh,
            column: col,
            row: Some(row),
            confidence: vec![1.0; (w * hh) as usize],
            contrast: vec![1.0; (w * hh) as usize],
            luminance: vec![1.0; (w * hh) as usize],
            stats: Default::default(),
        };
        let c = Point2::new(60.3, 44.7);
        let got = projector_corners(&codes, &[c, Point2::new(-100.0, -100.0)], 10, 0.2);
        let want = apply_h(&h, c);
        assert!(
            (got[0].unwrap() - want).norm() < 1e-3,
            "{:?} vs {want}",
            got[0]
        );
        assert!(got[1].is_none());
    }
}
