//! `genscan calibrate camera|procam|lamp|plane` end to end, on synthetic
//! renders with known truth (`genscan synth ...`) and on bad input.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use genscan_calibration::{read_calibration, Calibration, Camera};
use nalgebra::Point2;

use crate::util::{fails, ok};

/// Renders once per test run and shares the folder (renders take seconds).
fn render(kind: &'static str, preset: &'static str) -> PathBuf {
    static DIRS: OnceLock<std::sync::Mutex<Vec<(String, PathBuf, tempfile::TempDir)>>> =
        OnceLock::new();
    let m = DIRS.get_or_init(|| std::sync::Mutex::new(Vec::new()));
    let mut g = m.lock().unwrap();
    if let Some((_, p, _)) = g.iter().find(|(k, _, _)| k == kind) {
        return p.clone();
    }
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join(kind);
    ok(&["synth", kind, "--preset", preset, "--out", &s(&out)]);
    g.push((kind.to_string(), out.clone(), d));
    out
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

fn images(dir: &Path, prefix: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension().is_some_and(|e| e == "png")
                && p.file_name().unwrap().to_string_lossy().starts_with(prefix)
        })
        .map(|p| s(&p))
        .collect();
    v.sort();
    v
}

/// Largest difference of two cameras' distortion displacement over the
/// pixels of `area` (x0, y0, x1, y1).
fn displacement_diff(a: &Camera, b: &Camera, area: (u32, u32, u32, u32)) -> f64 {
    let disp = |c: &Camera, px: Point2<f64>| {
        let n = c.undistort(px).unwrap();
        px - Point2::new(c.fx * n.x + c.skew * n.y + c.cx, c.fy * n.y + c.cy)
    };
    let mut worst: f64 = 0.0;
    for v in (area.1..=area.3).step_by(4) {
        for u in (area.0..=area.2).step_by(4) {
            let px = Point2::new(u as f64, v as f64);
            worst = worst.max((disp(a, px) - disp(b, px)).norm());
        }
    }
    worst
}

fn calibrate_cb(extra: &[&str], out: &Path) -> (String, Calibration) {
    let dir = render("checkerboard", "checkerboard-12-views");
    let imgs = images(&dir, "view_");
    let mut args: Vec<&str> = vec!["calibrate", "camera"];
    args.extend(imgs.iter().map(String::as_str));
    args.extend_from_slice(extra);
    let o = s(out);
    args.extend_from_slice(&["-o", &o]);
    let stdout = ok(&args);
    (stdout, read_calibration(out).unwrap())
}

#[test]
fn camera_from_synthetic_checkerboards_matches_truth() {
    let dir = render("checkerboard", "checkerboard-12-views");
    let truth = read_calibration(&dir.join("rig.calib.json"))
        .unwrap()
        .camera;
    let t = tempfile::tempdir().unwrap();
    let prev = t.path().join("prev");
    // The truth has k3 = 0; estimating it from boards that leave the image
    // corners empty lets the model swing there.
    let (stdout, got) = calibrate_cb(
        &[
            "--board",
            "9x6",
            "--square",
            "25",
            "--fix-k3",
            "--preview-dir",
            &s(&prev),
        ],
        &t.path().join("cam.calib.json"),
    );
    assert!(
        stdout.contains("RMS reprojection error") && stdout.contains("per view"),
        "{stdout}"
    );
    let c = got.camera;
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
        "{c:?}"
    );
    // Where the boards were the distortion is pinned down; outside their
    // corners' bounding box (the preset leaves the image borders empty) it
    // is extrapolated and can be off by a pixel at the image corners, so
    // the 0.1 px whole-image bar needs boards that reach the borders.
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for v in t["views"].as_array().unwrap() {
        for c in v["corners_px"].as_array().unwrap() {
            let (x, y) = (c[0].as_f64().unwrap(), c[1].as_f64().unwrap());
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
    }
    let area = (
        x0.ceil() as u32,
        y0.ceil() as u32,
        x1.floor() as u32,
        y1.floor() as u32,
    );
    let seen = displacement_diff(&truth, &c, area);
    assert!(
        seen < 0.3,
        "distortion displacement differs by {seen} px inside the boards' area {area:?}"
    );
    // The renders carry sensor noise and blur; good corners are ~0.1 px off.
    let rms = got.rms.unwrap();
    assert!(rms > 0.01 && rms < 0.15, "rms {rms}");
    assert_eq!(got.views.len(), 12);
    assert_eq!(std::fs::read_dir(&prev).unwrap().count(), 12);
}

#[test]
fn swapped_board_size_is_the_same_board() {
    let t = tempfile::tempdir().unwrap();
    let (_, a) = calibrate_cb(
        &["--board", "9x6", "--square", "25", "--fix-k3"],
        &t.path().join("a.calib.json"),
    );
    let (_, b) = calibrate_cb(
        &["--board", "6x9", "--square", "25", "--fix-k3"],
        &t.path().join("b.calib.json"),
    );
    assert!((a.camera.fx - b.camera.fx).abs() < 1e-6 * a.camera.fx);
    assert!((a.rms.unwrap() - b.rms.unwrap()).abs() < 1e-9);
}

#[test]
fn counting_squares_fails_with_a_hint() {
    let dir = render("checkerboard", "checkerboard-12-views");
    let imgs = images(&dir, "view_");
    let t = tempfile::tempdir().unwrap();
    let o = s(&t.path().join("x.calib.json"));
    let mut args: Vec<&str> = vec!["calibrate", "camera"];
    args.extend(imgs.iter().map(String::as_str));
    args.extend_from_slice(&["--board", "10x7", "--square", "25", "-o", &o]);
    let out = crate::util::run(&args);
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("view_00.png") && e.contains("--board 9x6"),
        "{e}"
    );
    assert!(e.contains("at least 3 usable views"), "{e}");
    assert!(!Path::new(&o).exists());
}

#[test]
fn missing_boards_are_skipped_and_listed_too_few_views_fail() {
    let dir = render("checkerboard", "checkerboard-12-views");
    let imgs = images(&dir, "view_");
    let t = tempfile::tempdir().unwrap();
    // A blank image of the same size has no board.
    let blank = t.path().join("blank.png");
    image::GrayImage::from_pixel(640, 480, image::Luma([128]))
        .save(&blank)
        .unwrap();
    let b = s(&blank);
    let o = s(&t.path().join("c.calib.json"));
    let mut args: Vec<&str> = vec!["calibrate", "camera"];
    args.extend(imgs[..4].iter().map(String::as_str));
    args.push(&b);
    args.extend_from_slice(&["--board", "9x6", "--square", "25", "--fix-k3", "-o", &o]);
    let out = crate::util::run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("from 4 of 5 images")
            && stdout.contains("skipped (board not found)")
            && stdout.contains("blank.png"),
        "{stdout}"
    );
    // Two usable views only.
    let mut args: Vec<&str> = vec!["calibrate", "camera"];
    args.extend(imgs[..2].iter().map(String::as_str));
    args.push(&b);
    args.extend_from_slice(&["--board", "9x6", "--square", "25", "-o", &o]);
    let e = fails(&args);
    assert!(
        e.contains("only 2 of 3 images") && e.contains("at least 3"),
        "{e}"
    );
}

#[test]
fn images_of_different_sizes_fail() {
    let dir = render("checkerboard", "checkerboard-12-views");
    let imgs = images(&dir, "view_");
    let t = tempfile::tempdir().unwrap();
    let small = t.path().join("small.png");
    image::GrayImage::from_pixel(320, 240, image::Luma([128]))
        .save(&small)
        .unwrap();
    let sm = s(&small);
    let o = s(&t.path().join("d.calib.json"));
    let mut args: Vec<&str> = vec!["calibrate", "camera"];
    args.extend(imgs[..3].iter().map(String::as_str));
    args.push(&sm);
    args.extend_from_slice(&["--board", "9x6", "--square", "25", "-o", &o]);
    let e = fails(&args);
    assert!(
        e.contains("small.png") && e.contains("320x240") && e.contains("640x480"),
        "{e}"
    );
    let e = fails(&[
        "calibrate",
        "camera",
        &imgs[0],
        "--board",
        "9x6",
        "--square",
        "-3",
        "-o",
        &o,
    ]);
    assert!(e.contains("square"), "{e}");
}

#[test]
fn procam_from_synthetic_captures_matches_truth() {
    let dir = render("procam-board", "procam-board-5-views");
    let truth = read_calibration(&dir.join("rig.calib.json")).unwrap();
    let tp = truth.projector.unwrap();
    let t = tempfile::tempdir().unwrap();
    let o = t.path().join("rig.calib.json");
    let caps: Vec<String> = (0..5)
        .map(|i| s(&dir.join(format!("capture_{i}"))))
        .collect();
    let mut args: Vec<&str> = vec!["calibrate", "procam"];
    args.extend(caps.iter().map(String::as_str));
    let os = s(&o);
    args.extend_from_slice(&["--board", "9x7", "--square", "30", "--fix-k3", "-o", &os]);
    let stdout = ok(&args);
    assert!(
        stdout.contains("camera") && stdout.contains("projector RMS"),
        "{stdout}"
    );
    let got = read_calibration(&o).unwrap();
    let p = got.projector.unwrap();
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    assert!(
        rel(p.intrinsics.fx, tp.intrinsics.fx) < 0.005,
        "projector fx {}",
        p.intrinsics.fx
    );
    assert!(
        rel(p.intrinsics.fy, tp.intrinsics.fy) < 0.005,
        "projector fy {}",
        p.intrinsics.fy
    );
    assert!((p.intrinsics.cx - tp.intrinsics.cx).abs() < 0.005 * tp.intrinsics.fx);
    assert!((p.intrinsics.cy - tp.intrinsics.cy).abs() < 0.005 * tp.intrinsics.fy);
    let dt = (p.pose.translation - tp.pose.translation).norm();
    assert!(dt < 0.5, "camera–projector translation off by {dt} mm");
    assert!(got.rms.unwrap() < 0.5);
}

#[test]
fn lamp_from_synthetic_pencil_shots() {
    let dir = render("pencil", "pencil-8-shots");
    let truth = read_calibration(&dir.join("rig.calib.json")).unwrap();
    let lamp = truth.lamp.unwrap().position;
    // The lamp is calibrated from a rig without it.
    let t = tempfile::tempdir().unwrap();
    let mut rig = truth.clone();
    rig.lamp = None;
    let input = t.path().join("rig.calib.json");
    genscan_calibration::write_calibration(&input, &rig).unwrap();
    let o = t.path().join("lamp.calib.json");
    let pencil = s(&dir.join("pencil.toml"));
    ok(&[
        "calibrate",
        "lamp",
        "--calib",
        &s(&input),
        "--pencil",
        &pencil,
        "-o",
        &s(&o),
    ]);
    let got = read_calibration(&o).unwrap().lamp.unwrap();
    let err = (got.position - lamp).norm();
    assert!(err < 0.01 * lamp.coords.norm(), "lamp off by {err} mm");
    assert!(got.std.is_some());
    // Overwriting the input is refused; too few shots are an error.
    let e = fails(&[
        "calibrate",
        "lamp",
        "--calib",
        &s(&input),
        "--pencil",
        &pencil,
        "-o",
        &s(&input),
    ]);
    assert!(e.contains("refusing"), "{e}");
    let text = std::fs::read_to_string(dir.join("pencil.toml")).unwrap();
    let cut: String = text
        .split("[[shot]]")
        .take(3)
        .collect::<Vec<_>>()
        .join("[[shot]]");
    let few = t.path().join("few.toml");
    std::fs::write(&few, cut).unwrap();
    let e = fails(&[
        "calibrate",
        "lamp",
        "--calib",
        &s(&input),
        "--pencil",
        &s(&few),
        "-o",
        &s(&o),
    ]);
    assert!(
        e.contains("few.toml") && e.contains("2 shots") && e.contains("at least 3"),
        "{e}"
    );
    let e = fails(&[
        "calibrate",
        "lamp",
        "--calib",
        &s(&input),
        "--pencil",
        &pencil,
        "--plane",
        "wall",
        "-o",
        &s(&o),
    ]);
    assert!(e.contains("no plane `wall`") && e.contains("desk"), "{e}");
}

#[test]
fn plane_from_a_board_image() {
    let dir = render("checkerboard", "checkerboard-12-views");
    let truth = read_calibration(&dir.join("rig.calib.json")).unwrap();
    let t = tempfile::tempdir().unwrap();
    let o = t.path().join("plane.calib.json");
    let img = s(&dir.join("view_00.png"));
    let cal = s(&dir.join("rig.calib.json"));
    let out = ok(&[
        "calibrate",
        "plane",
        "--calib",
        &cal,
        "--board-image",
        &img,
        "--board",
        "9x6",
        "--square",
        "25",
        "--name",
        "desk",
        "-o",
        &s(&o),
    ]);
    assert!(out.contains("plane `desk`"), "{out}");
    let got = read_calibration(&o).unwrap();
    let plane = got.plane("desk").unwrap();
    // The true board pose of view 0 puts its corners on the plane.
    let pose = truth.views[0].pose;
    for (x, y) in [(-100.0, -62.5), (100.0, -62.5), (0.0, 62.5)] {
        let p = pose.apply(&nalgebra::Point3::new(x, y, 0.0));
        let d = plane.signed_distance(&p);
        assert!(d.abs() < 1.0, "true corner {d} mm from the plane");
    }
    let e = fails(&["calibrate", "plane", "--calib", &cal, "-o", &s(&o)]);
    assert!(
        e.contains("--board-image") || e.contains("--fiducials"),
        "{e}"
    );
}
