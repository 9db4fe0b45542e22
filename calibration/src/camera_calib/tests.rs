use super::*;

/// Deterministic Gaussian noise (splitmix64 + Box–Muller).
pub struct Noise(u64);
impl Noise {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    fn next_u(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub fn gauss(&mut self) -> f64 {
        let (a, b) = (self.next_u(), self.next_u());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }
}

pub fn truth_camera() -> Camera {
    Camera::new(640, 480, 812.5, 809.0, 327.3, 236.8).with_distortion(Distortion {
        k1: -0.21,
        k2: 0.09,
        p1: 0.0012,
        p2: -0.0007,
        k3: 0.0,
        ..Default::default()
    })
}

/// Board poses seen from varied angles, the board filling much of the image.
pub fn board_poses(board: &BoardSpec, n: usize) -> Vec<Pose> {
    let cx = (board.cols - 1) as f64 * board.square / 2.0;
    let cy = (board.rows - 1) as f64 * board.square / 2.0;
    (0..n)
        .map(|i| {
            let a = i as f64 * 2.0 * std::f64::consts::PI / n as f64;
            let tilt = Vector3::new(
                0.45 * a.cos(),
                0.45 * a.sin(),
                0.2 * (i as f64 - n as f64 / 2.0) / n as f64,
            );
            let rot = Rotation3::new(tilt);
            let dist = 330.0 + 35.0 * (i % 3) as f64;
            let shift = Vector3::new(40.0 * (a * 2.0).sin(), 28.0 * (a * 3.0).cos(), dist);
            let t = shift - rot * Vector3::new(cx, cy, 0.0);
            Pose::new(*rot.matrix(), t)
        })
        .collect()
}

pub fn synth_views(
    cam: &Camera,
    board: &BoardSpec,
    poses: &[Pose],
    sigma: f64,
    seed: u64,
) -> Vec<ViewObservation> {
    let mut noise = Noise::new(seed);
    poses
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let obj = board.object_points();
            let img = obj
                .iter()
                .map(|x| {
                    let px = cam.project(&p.apply(x)).unwrap();
                    Point2::new(px.x + sigma * noise.gauss(), px.y + sigma * noise.gauss())
                })
                .collect();
            ViewObservation {
                name: format!("view{i}"),
                object_points: obj,
                image_points: img,
            }
        })
        .collect()
}

/// Largest difference over the image between two cameras' distortion
/// displacement fields (pixel minus its undistorted pixel, each through
/// its own K).
pub fn max_displacement_diff(a: &Camera, b: &Camera) -> f64 {
    let disp = |c: &Camera, px: Point2<f64>| {
        let n = c.undistort(px).unwrap();
        px - Point2::new(c.fx * n.x + c.skew * n.y + c.cx, c.fy * n.y + c.cy)
    };
    let mut worst: f64 = 0.0;
    for v in (0..a.height).step_by(8).chain([a.height - 1]) {
        for u in (0..a.width).step_by(8).chain([a.width - 1]) {
            let px = Point2::new(u as f64, v as f64);
            worst = worst.max((disp(a, px) - disp(b, px)).norm());
        }
    }
    worst
}

#[test]
fn recovers_synthetic_camera_within_issue_bounds() {
    let truth = truth_camera();
    let board = BoardSpec::new(9, 6, 25.0).unwrap();
    let poses = board_poses(&board, 12);
    // Sub-pixel corner noise of a good detector on a sharp render.
    let sigma = 0.05;
    let views = synth_views(&truth, &board, &poses, sigma, 42);
    let cal = CameraCalibrator {
        fix_k3: true,
        ..Default::default()
    };
    let r = cal.calibrate(&views, (640, 480)).unwrap();
    let c = r.camera;
    assert!(
        (c.fx / truth.fx - 1.0).abs() < 0.002,
        "fx {} vs {}",
        c.fx,
        truth.fx
    );
    assert!(
        (c.fy / truth.fy - 1.0).abs() < 0.002,
        "fy {} vs {}",
        c.fy,
        truth.fy
    );
    assert!(
        (c.cx - truth.cx).abs() < 1.0 && (c.cy - truth.cy).abs() < 1.0,
        "{c:?} {:?}",
        r.std
    );
    let d = max_displacement_diff(&truth, &c);
    assert!(d < 0.1, "distortion displacement differs by {d} px");
    // RMS per point of 2-D Gaussian noise is σ√2 (less the fitted dof).
    let expect = sigma * 2f64.sqrt();
    assert!(
        (r.rms - expect).abs() < 0.1 * expect,
        "rms {} vs {}",
        r.rms,
        expect
    );
    assert!(r.outliers.is_empty());
    // The uncertainties are of the right size: the truth within 4σ.
    assert!(
        (c.fx - truth.fx).abs() < 4.0 * r.std.fx + 1e-9,
        "{} ± {}",
        c.fx,
        r.std.fx
    );
    assert!(r.std.fx > 0.0 && r.std.fx < 5.0);
    for (p, q) in r.poses.iter().zip(&poses) {
        assert!((p.translation - q.translation).norm() < 1.0);
    }
}

#[test]
fn exact_data_gives_exact_camera() {
    let truth = truth_camera();
    let board = BoardSpec::new(8, 6, 30.0).unwrap();
    let views = synth_views(&truth, &board, &board_poses(&board, 6), 0.0, 1);
    let r = CameraCalibrator::default()
        .calibrate(&views, (640, 480))
        .unwrap();
    assert!(r.rms < 1e-6, "rms {}", r.rms);
    assert!((r.camera.fx - truth.fx).abs() < 1e-4);
    assert!((r.camera.distortion.k1 - truth.distortion.k1).abs() < 1e-6);
}

#[test]
fn options_fix_parameters() {
    let truth = Camera::new(640, 480, 800.0, 800.0, 320.0, 240.0).with_distortion(Distortion {
        k1: -0.1,
        ..Default::default()
    });
    let board = BoardSpec::new(9, 6, 25.0).unwrap();
    let views = synth_views(&truth, &board, &board_poses(&board, 5), 0.1, 3);
    let cal = CameraCalibrator {
        fix_k3: true,
        fix_aspect: true,
        zero_tangential: true,
        ..Default::default()
    };
    let r = cal.calibrate(&views, (640, 480)).unwrap();
    let d = r.camera.distortion;
    assert_eq!((d.k3, d.p1, d.p2), (0.0, 0.0, 0.0));
    assert_eq!(r.camera.fx, r.camera.fy);
    assert_eq!(r.std.distortion[4], 0.0);
    assert!((r.camera.fx - 800.0).abs() < 2.0);
}

/// A wide-angle camera of each non-default model is recovered by
/// calibrating with that model (started from a Brown–Conrady solve).
#[test]
fn rational_and_fisheye_cameras_are_recovered() {
    let board = BoardSpec::new(9, 6, 25.0).unwrap();
    let poses = board_poses(&board, 12);
    for (model, coeffs) in [
        (DistortionModel::Fisheye, vec![0.03, -0.015, 0.004, -0.0005]),
        (
            DistortionModel::Rational,
            vec![0.3, -0.05, 0.0008, -0.0004, 0.002, 0.55, -0.02, 0.005],
        ),
    ] {
        let truth = Camera::new(640, 480, 330.0, 331.0, 321.0, 238.0)
            .with_distortion(Distortion::from_coefficients(model, &coeffs));
        let views = synth_views(&truth, &board, &poses, 0.05, 8);
        let cal = CameraCalibrator {
            model,
            ..Default::default()
        };
        let r = cal.calibrate(&views, (640, 480)).unwrap();
        let c = r.camera;
        assert_eq!(c.distortion.model, model);
        assert!(
            (c.fx / truth.fx - 1.0).abs() < 0.003,
            "{model:?}: fx {} vs {}",
            c.fx,
            truth.fx
        );
        assert!(
            (c.fy / truth.fy - 1.0).abs() < 0.003,
            "{model:?}: fy {}",
            c.fy
        );
        assert!(
            (c.cx - truth.cx).abs() < 1.0 && (c.cy - truth.cy).abs() < 1.0,
            "{c:?}"
        );
        assert!(r.rms < 0.05 * 2f64.sqrt() * 1.1, "{model:?}: rms {}", r.rms);
        // Both distort every direction well inside the cone the views
        // cover alike (at its rim and outside, noise and the weakly
        // pinned θ⁶, θ⁸ terms take over).
        let reach = poses
            .iter()
            .flat_map(|p| board.object_points().into_iter().map(move |x| p.apply(&x)))
            .map(|p| p.coords.xy().norm().atan2(p.z))
            .fold(0.0, f64::max);
        let mut worst: f64 = 0.0;
        for t in 1..=8 {
            for f in 0..16 {
                let (theta, phi) = (
                    0.75 * reach * t as f64 / 8.0,
                    f as f64 * std::f64::consts::FRAC_PI_8,
                );
                let x = Vector2::new(theta.tan() * phi.cos(), theta.tan() * phi.sin());
                // The distortion curves alone, in the truth's pixels.
                let e = (truth.distortion.apply(x) - c.distortion.apply(x)) * truth.fx;
                worst = worst.max(e.norm());
            }
        }
        assert!(worst < 0.3, "{model:?}: projections differ by {worst} px");
    }
}

#[test]
fn too_few_views_is_an_error() {
    let truth = truth_camera();
    let board = BoardSpec::new(9, 6, 25.0).unwrap();
    let views = synth_views(&truth, &board, &board_poses(&board, 2), 0.0, 1);
    let e = CameraCalibrator::default()
        .calibrate(&views, (640, 480))
        .unwrap_err();
    assert!(e.to_string().contains("at least 3"), "{e}");
}

#[test]
fn outlier_view_is_flagged() {
    let truth = truth_camera();
    let board = BoardSpec::new(9, 6, 25.0).unwrap();
    let mut views = synth_views(&truth, &board, &board_poses(&board, 8), 0.1, 5);
    // Corrupt one view: shift half its corners by 3 px.
    for p in views[3].image_points.iter_mut().step_by(2) {
        p.x += 3.0;
    }
    let r = CameraCalibrator::default()
        .calibrate(&views, (640, 480))
        .unwrap();
    assert_eq!(r.outliers, vec![3], "{:?}", r.view_rms);
}
