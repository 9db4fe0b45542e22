//! Gray-code structured light end to end: `genscan patterns`, `decode
//! graycode` and `triangulate`, on pattern folders, synthetic renders with
//! ground truth (genscan-datasets) and the real procam-chessboard captures.

use std::path::{Path, PathBuf};

use genscan_acquire::graycode::read_codes_exr;
use genscan_datasets::{presets, render_kind, truth::Truth, Kind, Scene};
use genscan_reconstruct::io::read_range_exr;
use nalgebra::{DMatrix, DVector, Point3, Vector3};

use crate::util::{fails, ok, shared_data};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

// ---------------------------------------------------------------- patterns

#[test]
fn pattern_folder_decodes_to_its_own_pixels() {
    // Projecting the patterns straight into a "camera" of the projector's
    // size: every pixel must decode to exactly its own column and row, with
    // the manifest template and without it, for every layout option.
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &[&str])] = &[
        ("opencv", &[]),
        ("genscan", &["--centred"]),
        ("opencv", &["--columns-only", "--no-white-black"]),
    ];
    for (k, (layout, extra)) in cases.iter().enumerate() {
        let out = dir.path().join(format!("p{k}"));
        let mut args = vec![
            "patterns",
            "--projector",
            "50x20",
            "--layout",
            layout,
            "--out",
            s(&out),
        ];
        args.extend_from_slice(extra);
        let msg = ok(&args);
        assert!(msg.contains("capture.toml"), "{msg}");
        let codes = dir.path().join(format!("c{k}.exr"));
        ok(&["decode", "graycode", s(&out), "-o", s(&codes)]);
        check_identity(&codes, !extra.contains(&"--columns-only"));
        // Manifest-less: the same folder's images in name order.
        std::fs::remove_file(out.join("capture.toml")).unwrap();
        let codes2 = dir.path().join(format!("d{k}.exr"));
        let mut args = vec![
            "decode",
            "graycode",
            s(&out),
            "--layout",
            layout,
            "--projector",
            "50x20",
            "-o",
            s(&codes2),
        ];
        args.extend_from_slice(extra);
        ok(&args);
        check_identity(&codes2, !extra.contains(&"--columns-only"));
        assert!(PathBuf::from(format!(
            "{}",
            dir.path().join(format!("d{k}.col.png")).display()
        ))
        .is_file());
    }
}

fn check_identity(codes: &Path, rows: bool) {
    let c = read_codes_exr(codes).unwrap();
    assert_eq!((c.width, c.height), (50, 20));
    assert_eq!(c.row.is_some(), rows);
    for y in 0..20 {
        for x in 0..50 {
            let cx = c.column_at(x, y).unwrap();
            assert!((cx - x as f32).abs() < 1e-3, "col at {x},{y}: {cx}");
            if rows {
                let cy = c.row_at(x, y).unwrap();
                assert!((cy - y as f32).abs() < 1e-3, "row at {x},{y}: {cy}");
            }
        }
    }
}

// ---------------------------------------------------------------- bad input

fn write_gray(p: &Path, w: u32, h: u32, v: u8) {
    image::GrayImage::from_pixel(w, h, image::Luma([v]))
        .save(p)
        .unwrap();
}

#[test]
fn bad_captures_fail_with_clear_messages() {
    let dir = tempfile::tempdir().unwrap();
    let pat = dir.path().join("pat");
    ok(&["patterns", "--projector", "40x30", "--out", s(&pat)]);
    let out = dir.path().join("codes.exr");
    let decode = |d: &Path| fails(&["decode", "graycode", s(d), "-o", s(&out)]);

    // A frame of another size.
    let f5 = pat.join("graycode_05.png");
    let keep = std::fs::read(&f5).unwrap();
    write_gray(&f5, 41, 30, 0);
    let e = decode(&pat);
    assert!(
        e.contains("graycode_05.png") && e.contains("41x30") && e.contains("40x30"),
        "{e}"
    );

    // A 16-bit frame among 8-bit ones.
    image::ImageBuffer::<image::Luma<u16>, _>::from_pixel(40, 30, image::Luma([0u16]))
        .save(&f5)
        .unwrap();
    let e = decode(&pat);
    assert!(e.contains("graycode_05.png") && e.contains("16-bit"), "{e}");
    std::fs::write(&f5, &keep).unwrap();

    // Missing frames for the layout.
    std::fs::remove_file(pat.join("graycode_07.png")).unwrap();
    let e = decode(&pat);
    assert!(
        e.contains("23 images, the layout needs 24 (1 too few)"),
        "{e}"
    );
    let e = fails(&[
        "decode",
        "graycode",
        s(&pat),
        "--layout",
        "opencv",
        "--projector",
        "40x30",
        "-o",
        s(&out),
    ]);
    assert!(e.contains("needs 24"), "{e}");
    assert!(!out.exists());

    // An all-dark capture.
    let dark = dir.path().join("dark");
    std::fs::create_dir(&dark).unwrap();
    for k in 0..24 {
        // Patterns flat at 3, the white frame (22) one level above black (23).
        write_gray(
            &dark.join(format!("f{k:02}.png")),
            40,
            30,
            3 + (k == 22) as u8,
        );
    }
    let e = fails(&[
        "decode",
        "graycode",
        s(&dark),
        "--layout",
        "opencv",
        "--projector",
        "40x30",
        "-o",
        s(&out),
    ]);
    assert!(e.contains("no pixel passes the contrast threshold"), "{e}");
    assert!(e.contains("best contrast 0.0039"), "{e}");

    // Manifest-less without --projector, and a bad layout name.
    let e = fails(&[
        "decode",
        "graycode",
        s(&dark),
        "--layout",
        "opencv",
        "-o",
        s(&out),
    ]);
    assert!(e.contains("--projector"), "{e}");
    let e = fails(&[
        "decode",
        "graycode",
        s(&dark),
        "--layout",
        "zigzag",
        "--projector",
        "4x4",
        "-o",
        s(&out),
    ]);
    assert!(e.contains("zigzag"), "{e}");
}

#[test]
fn calibration_of_another_camera_size_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = small_scene("plane", 64, 48, true);
    scene.seed = 3;
    let cap = dir.path().join("cap");
    render_kind(Kind::Graycode, &scene, &cap).unwrap();
    let mut calib = genscan_calibration::read_calibration(&cap.join("rig.calib.json")).unwrap();
    calib.camera.width = 80;
    let wrong = dir.path().join("wrong.calib.json");
    genscan_calibration::write_calibration(&wrong, &calib).unwrap();
    let out = dir.path().join("r.exr");
    let e = fails(&["triangulate", s(&cap), "--calib", s(&wrong), "-o", s(&out)]);
    assert!(e.contains("80x48") && e.contains("64x48"), "{e}");
    assert!(!out.exists());
}

// ---------------------------------------------------------------- synthetic

/// A preset at a small size. The projector is shrunk with the camera so its
/// finest stripes stay resolvable (the real 1280-wide projector on a 320-wide
/// camera would put four stripes in one pixel).
fn small_scene(preset: &str, w: u32, h: u32, noisy: bool) -> Scene {
    let mut s = presets::scene(preset).unwrap().with_size(w, h);
    if let Some(p) = s.projector.as_mut() {
        p.size = [(w as f64 * 0.8) as u32, (w as f64 * 0.5) as u32];
    }
    if !noisy {
        // 8-bit quantisation stays: the renderer's 16-bit PNGs are
        // byte-swapped at the time of writing (reported to datasets).
        s.camera.read_noise = 0.0;
        s.camera.shot_noise = 0.0;
    }
    s
}

/// Pixels the projector lights and the camera sees, away from the edges of
/// the lit area and from depth edges (a pixel straddling either is only
/// partly lit, or sees two surfaces at once, and its truth at the pixel
/// centre is not what the pixel measures): the pixel and its 8 neighbours
/// have true projector coordinates and depths within 1 % of each other and,
/// when `object` is given, show that object.
fn interior(t: &Truth, object: Option<u32>) -> Vec<bool> {
    let (w, h) = (t.width as i64, t.height as i64);
    let lit = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && x < w
            && y < h
            && t.projector(x as u32, y as u32).is_some()
            && object.is_none_or(|o| t.object(x as u32, y as u32) == o)
    };
    let depth = |x: i64, y: i64| t.depth[(y * w + x) as usize] as f64;
    (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            (-1..=1).all(|dy| {
                (-1..=1).all(|dx| {
                    lit(x + dx, y + dy)
                        && (depth(x + dx, y + dy) - depth(x, y)).abs() < 0.01 * depth(x, y)
                })
            })
        })
        .collect()
}

struct DecodeScore {
    decoded: f64,
    within_one: f64,
    gross: f64,
    rms_col: f64,
}

fn decode_score(t: &Truth, codes: &Path, mask: &[bool]) -> DecodeScore {
    let c = read_codes_exr(codes).unwrap();
    let (mut n, mut dec, mut near, mut gross, mut s2) = (0usize, 0usize, 0usize, 0usize, 0.0);
    for (i, &m) in mask.iter().enumerate() {
        if !m {
            continue;
        }
        n += 1;
        let (x, y) = (i as u32 % t.width, i as u32 / t.width);
        let [tc, tr] = t.projector(x, y).unwrap();
        let (Some(cc), Some(cr)) = (c.column_at(x, y), c.row_at(x, y)) else {
            continue;
        };
        dec += 1;
        let (ec, er) = (cc as f64 - tc, cr as f64 - tr);
        if ec.abs() <= 1.0 && er.abs() <= 1.0 {
            near += 1;
        } else {
            gross += 1;
        }
        s2 += ec * ec;
    }
    DecodeScore {
        decoded: dec as f64 / n as f64,
        within_one: near as f64 / dec as f64,
        gross: gross as f64 / dec as f64,
        rms_col: (s2 / dec as f64).sqrt(),
    }
}

fn render(dir: &Path, scene: &Scene) -> (PathBuf, Truth) {
    let cap = dir.join("cap");
    render_kind(Kind::Graycode, scene, &cap).unwrap();
    let t = Truth::read(&cap).unwrap();
    (cap, t)
}

#[test]
fn synthetic_plane_decodes_and_triangulates_to_sub_pixel_accuracy() {
    for noisy in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let (cap, truth) = render(dir.path(), &small_scene("plane", 320, 240, noisy));
        let mask = interior(&truth, None);
        let lit = mask.iter().filter(|&&m| m).count();
        assert!(lit > 20_000, "only {lit} lit pixels");

        let sub = dir.path().join("sub.exr");
        let int = dir.path().join("int.exr");
        ok(&["decode", "graycode", s(&cap), "-o", s(&sub), "--no-png"]);
        ok(&[
            "decode",
            "graycode",
            s(&cap),
            "-o",
            s(&int),
            "--no-png",
            "--no-subpixel",
        ]);
        let si = decode_score(&truth, &int, &mask);
        let ss = decode_score(&truth, &sub, &mask);
        eprintln!(
            "plane noisy={noisy}: decoded {:.4}, within one {:.4}, gross {:.5}; column RMS \
             integer {:.3}, sub-pixel {:.3} projector px",
            ss.decoded, ss.within_one, ss.gross, si.rms_col, ss.rms_col
        );
        for sc in [&si, &ss] {
            assert!(sc.decoded >= 0.995, "decoded {}", sc.decoded);
            assert!(sc.within_one >= 0.995, "within one {}", sc.within_one);
            assert!(sc.gross < 0.0005, "gross {}", sc.gross);
        }
        let limit = if noisy { 0.2 } else { 0.1 };
        assert!(ss.rms_col <= limit, "column RMS {} > {limit}", ss.rms_col);

        // Triangulated distance to the true plane (fitted to the truth points).
        let calib = cap.join("rig.calib.json");
        let plane = fit_plane(&masked_points(&truth_points(&truth), &mask));
        let mut rms = Vec::new();
        for extra in [&[][..], &["--no-subpixel"][..]] {
            let out = dir.path().join("range.exr");
            let mut args = vec!["triangulate", s(&cap), "--calib", s(&calib), "-o", s(&out)];
            args.extend_from_slice(extra);
            ok(&args);
            let r = read_range_exr(&out).unwrap();
            let pts: Vec<Point3<f64>> = (0..mask.len())
                .filter(|&i| mask[i])
                .filter_map(|i| r.get(i as u32 % r.width, i as u32 / r.width))
                .collect();
            assert!(
                pts.len() as f64 >= 0.99 * lit as f64,
                "{} of {lit}",
                pts.len()
            );
            let d2: f64 = pts
                .iter()
                .map(|p| (plane.0.dot(&p.coords) - plane.1).powi(2))
                .sum();
            rms.push((d2 / pts.len() as f64).sqrt());
        }
        eprintln!(
            "plane noisy={noisy}: RMS distance to the true plane: sub-pixel {:.4} mm, integer {:.4} mm",
            rms[0], rms[1]
        );
        assert!(
            rms[0] <= rms[1] / 3.0,
            "sub-pixel {} vs integer {}",
            rms[0],
            rms[1]
        );
    }
}

/// RMS distance (and count) of each triangulated pixel of `mask` to its
/// true surface point, triangulating `cap` with `calib`.
fn point_error(cap: &Path, calib: &Path, truth: &Truth, mask: &[bool], out: &Path) -> (f64, usize) {
    ok(&["triangulate", s(cap), "--calib", s(calib), "-o", s(out)]);
    let r = read_range_exr(out).unwrap();
    let want = truth_points(truth);
    let d: Vec<f64> = (0..mask.len())
        .filter(|&i| mask[i])
        .filter_map(|i| {
            let got = r.get(i as u32 % r.width, i as u32 / r.width)?;
            Some((got - want[i]?).norm())
        })
        .collect();
    let rms = (d.iter().map(|e| e * e).sum::<f64>() / d.len() as f64).sqrt();
    (rms, d.len())
}

/// The lens models beyond Brown–Conrady through the stage that
/// undistorts both devices' rays: a Gray-code capture rendered with a
/// fisheye camera and a projector of OpenCV's rational model, triangulated
/// with the rig file the capture carries (whose models it names), lands on
/// the true surface pixel by pixel as closely as the same scene through
/// distortion-free lenses does; triangulated as if both lenses were
/// distortion-free, it does not.
#[test]
fn fisheye_camera_and_rational_projector_triangulate_to_the_truth() {
    use genscan_calibration::{read_calibration, write_calibration, Distortion, DistortionModel};
    let dir = tempfile::tempdir().unwrap();
    let plain_scene = small_scene("plane", 320, 240, false);
    let (plain_cap, plain_truth) = render(&dir.path().join("plain"), &plain_scene);
    let (baseline, _) = point_error(
        &plain_cap,
        &plain_cap.join("rig.calib.json"),
        &plain_truth,
        &interior(&plain_truth, None),
        &dir.path().join("plain.exr"),
    );
    let mut scene = plain_scene;
    scene.camera.distortion = Distortion {
        k1: 0.08,
        k2: -0.03,
        k3: 0.01,
        k4: -0.002,
        model: DistortionModel::Fisheye,
        ..Default::default()
    };
    let projector = scene
        .projector
        .as_mut()
        .expect("the plane preset has a projector");
    projector.distortion = Distortion {
        k1: -0.12,
        k2: 0.03,
        p1: 0.001,
        k4: 0.06,
        k5: -0.01,
        model: DistortionModel::Rational,
        ..Default::default()
    };
    let (cap, truth) = render(&dir.path().join("lens"), &scene);
    let calib = cap.join("rig.calib.json");
    let rig = read_calibration(&calib).unwrap();
    assert_eq!(rig.camera.distortion.model, DistortionModel::Fisheye);
    let proj = rig.projector.expect("a projector in the rig");
    assert_eq!(proj.intrinsics.distortion.model, DistortionModel::Rational);
    let mask = interior(&truth, None);
    let lit = mask.iter().filter(|&&m| m).count();
    let out = dir.path().join("range.exr");
    let (with_models, n) = point_error(&cap, &calib, &truth, &mask, &out);
    let mut plain = rig.clone();
    plain.camera.distortion = Distortion::default();
    if let Some(p) = plain.projector.as_mut() {
        p.intrinsics.distortion = Distortion::default();
    }
    let plain_path = dir.path().join("plain.calib.json");
    write_calibration(&plain_path, &plain).unwrap();
    let (without, _) = point_error(&cap, &plain_path, &truth, &mask, &out);
    eprintln!(
        "fisheye camera, rational projector: {n} of {lit} pixels triangulated, RMS error {with_models:.4} mm \
         (distortion-free lenses {baseline:.4} mm); distortion ignored {without:.3} mm"
    );
    assert!(n as f64 >= 0.99 * lit as f64, "{n} of {lit}");
    assert!(
        with_models <= 1.5 * baseline,
        "RMS error {with_models} mm vs {baseline} mm without distortion"
    );
    assert!(without > 10.0 * with_models, "{without} vs {with_models}");
}

#[test]
fn synthetic_sphere_radius_is_recovered() {
    let dir = tempfile::tempdir().unwrap();
    let (cap, truth) = render(dir.path(), &small_scene("sphere-on-desk", 320, 240, true));
    let sphere_id = 2; // desk 1, then the objects in order
    let mask = interior(&truth, Some(sphere_id));
    let truth_pts = masked_points(&truth_points(&truth), &mask);
    assert!(truth_pts.len() > 3000, "{} sphere pixels", truth_pts.len());
    let (_, r_true) = fit_sphere(&truth_pts);
    assert!((r_true - 60.0).abs() < 1e-3, "truth radius {r_true}");
    let codes = dir.path().join("codes.exr");
    ok(&["decode", "graycode", s(&cap), "-o", s(&codes), "--no-png"]);
    let sc = decode_score(&truth, &codes, &interior(&truth, None));
    assert!(
        sc.decoded >= 0.995 && sc.within_one >= 0.995 && sc.gross < 0.0005,
        "decoded {} within one {} gross {}",
        sc.decoded,
        sc.within_one,
        sc.gross
    );
    let out = dir.path().join("range.exr");
    let ply = dir.path().join("cloud.ply");
    ok(&[
        "triangulate",
        s(&cap),
        "--calib",
        s(&cap.join("rig.calib.json")),
        "-o",
        s(&out),
        "--ply",
        s(&ply),
    ]);
    let r = read_range_exr(&out).unwrap();
    let pts: Vec<Point3<f64>> = (0..mask.len())
        .filter(|&i| mask[i])
        .filter_map(|i| r.get(i as u32 % r.width, i as u32 / r.width))
        .collect();
    let (_, radius) = fit_sphere(&pts);
    eprintln!(
        "sphere: {} points, fitted radius {radius:.4} mm (true 60)",
        pts.len()
    );
    assert!((radius - 60.0).abs() <= 0.06, "radius {radius}");
    let cloud = genscan_reconstruct::io::read_ply(&ply).unwrap();
    assert_eq!(cloud.len(), r.valid_count());
}

fn truth_points(t: &Truth) -> Vec<Option<Point3<f64>>> {
    (0..t.width * t.height)
        .map(|i| t.point(i % t.width, i / t.width))
        .collect()
}

fn masked_points(p: &[Option<Point3<f64>>], mask: &[bool]) -> Vec<Point3<f64>> {
    p.iter()
        .zip(mask)
        .filter(|(_, &m)| m)
        .filter_map(|(p, _)| *p)
        .collect()
}

/// Least-squares plane n·x = d (|n| = 1).
fn fit_plane(pts: &[Point3<f64>]) -> (Vector3<f64>, f64) {
    let (p, _) = genscan_calibration::Plane::fit(pts).expect("points spanning a plane");
    (p.normal, p.offset)
}

fn plane_rms(pts: &[Point3<f64>]) -> f64 {
    genscan_calibration::Plane::fit(pts)
        .expect("points spanning a plane")
        .1
}

/// Sphere by the algebraic fit, then Gauss–Newton on the geometric distance.
fn fit_sphere(pts: &[Point3<f64>]) -> (Point3<f64>, f64) {
    let n = pts.len();
    let mut a = DMatrix::zeros(n, 4);
    let mut b = DVector::zeros(n);
    for (i, p) in pts.iter().enumerate() {
        a[(i, 0)] = 2.0 * p.x;
        a[(i, 1)] = 2.0 * p.y;
        a[(i, 2)] = 2.0 * p.z;
        a[(i, 3)] = 1.0;
        b[i] = p.coords.norm_squared();
    }
    let x = a.clone().svd(true, true).solve(&b, 1e-12).unwrap();
    let mut c = Vector3::new(x[0], x[1], x[2]);
    let mut r = (x[3] + c.norm_squared()).sqrt();
    for _ in 0..10 {
        let mut j = DMatrix::zeros(n, 4);
        let mut res = DVector::zeros(n);
        for (i, p) in pts.iter().enumerate() {
            let d = p.coords - c;
            let l = d.norm();
            res[i] = l - r;
            let g = -d / l;
            j[(i, 0)] = g.x;
            j[(i, 1)] = g.y;
            j[(i, 2)] = g.z;
            j[(i, 3)] = -1.0;
        }
        let step = j.svd(true, true).solve(&res, 1e-12).unwrap();
        c -= Vector3::new(step[0], step[1], step[2]);
        r -= step[3];
    }
    (Point3::from(c), r)
}

// ---------------------------------------------------------------- real data

/// The printed board of each procam-chessboard view: the 9 × 7 inner
/// corners found by `cv2.findChessboardCorners` in the white frame, grown by
/// one square (bench/opencv_graycode.py computes the same), as a polygon.
const BOARDS: [[[f64; 2]; 4]; 5] = [
    [
        [254.3, 202.0],
        [955.4, 202.6],
        [956.1, 768.0],
        [239.9, 761.2],
    ],
    [
        [840.6, 814.1],
        [379.0, 774.8],
        [445.0, 191.9],
        [909.6, 107.4],
    ],
    [[68.1, 102.5], [754.7, 170.2], [788.0, 776.6], [90.3, 791.8]],
    [
        [380.6, 219.6],
        [1093.1, 235.8],
        [1097.6, 789.9],
        [343.9, 769.7],
    ],
    [
        [1054.9, 1.6],
        [1018.6, 781.2],
        [457.4, 761.0],
        [508.0, 37.8],
    ],
];
/// Lower bounds on the fraction of board pixels triangulated and upper
/// bounds on the plane-fit RMS (the board's units), a little outside what
/// this decoder measured (the black squares reflect too little light for
/// the finest stripes: about half of each board is white squares and
/// decodes; OpenCV's decoder at black threshold 40 keeps 30–45 %).
// Measured: 81.6 / 51.9 / 52.4 / 53.9 / 53.4 % and RMS 2.54 / 0.98 / 1.69 /
// 2.60 / 1.49 (at about 3.7 m; the integer decoder gives 1.5-2x these).
const BOARD_MIN_FRACTION: [f64; 5] = [0.78, 0.49, 0.49, 0.50, 0.50];
const BOARD_MAX_RMS: [f64; 5] = [3.0, 1.3, 2.0, 3.0, 1.8];
/// Upper bounds on the 99.9th percentile of the distance to the plane: the
/// error tail. The default decoder's pinhole filling keeps it where the
/// strict decoder has it (measured 10.5 / 4.4 / 7.1 / 11.0 / 8.2, without
/// the filling 10.3 / 4.4 / 7.1 / 10.9 / 8.0); the opt-in code slack of one
/// stripe lengthens it to 13.2 / 7.6 / 11.8 / 18.1 / 16.4.
const BOARD_MAX_P999: [f64; 5] = [11.5, 5.0, 8.0, 12.0, 9.0];

fn inside(poly: &[[f64; 2]; 4], x: f64, y: f64) -> bool {
    // Convex polygon: same side of every edge.
    let mut sign = 0.0;
    for k in 0..4 {
        let [ax, ay] = poly[k];
        let [bx, by] = poly[(k + 1) % 4];
        let c = (bx - ax) * (y - ay) - (by - ay) * (x - ax);
        if sign == 0.0 {
            sign = c.signum();
        } else if c.signum() != sign && c != 0.0 {
            return false;
        }
    }
    true
}

#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
#[test]
fn procam_chessboard_views_decode_and_triangulate_to_planes() {
    let data = shared_data("procam-chessboard");
    let calib = data.join("calibration_result.xml");
    let dir = tempfile::tempdir().unwrap();
    for (v, board) in BOARDS.iter().enumerate() {
        let cap = data.join(format!("capture_{v}"));
        let out = dir.path().join(format!("r{v}.exr"));
        // The rig was calibrated with projector coordinates at twice the
        // patterns' resolution.
        ok(&[
            "triangulate",
            s(&cap),
            "--layout",
            "opencv",
            "--projector",
            "1024x768",
            "--calib",
            s(&calib),
            "--projector-scale",
            "2",
            "-o",
            s(&out),
        ]);
        let r = read_range_exr(&out).unwrap();
        let (mut n, mut pts) = (0usize, Vec::new());
        for y in 0..r.height {
            for x in 0..r.width {
                if inside(board, x as f64, y as f64) {
                    n += 1;
                    if let Some(p) = r.get(x, y) {
                        pts.push(p);
                    }
                }
            }
        }
        let frac = pts.len() as f64 / n as f64;
        let rms = plane_rms(&pts);
        let (normal, offset) = fit_plane(&pts);
        let mut dist: Vec<f64> = pts
            .iter()
            .map(|p| (normal.dot(&p.coords) - offset).abs())
            .collect();
        dist.sort_by(f64::total_cmp);
        let p999 = dist[(dist.len() - 1) * 999 / 1000];
        eprintln!(
            "procam capture_{v}: {:.1} % of board pixels triangulated, plane RMS {rms:.3}, \
             p99.9 {p999:.3}",
            100.0 * frac
        );
        assert!(frac > BOARD_MIN_FRACTION[v], "capture_{v}: {frac}");
        assert!(rms < BOARD_MAX_RMS[v], "capture_{v}: plane RMS {rms}");
        assert!(p999 < BOARD_MAX_P999[v], "capture_{v}: p99.9 {p999}");
    }
}
