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
    if let Some((_, p, _)) = g.iter().find(|(k, _, _)| k == preset) {
        return p.clone();
    }
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join(kind);
    ok(&["synth", kind, "--preset", preset, "--out", &s(&out)]);
    g.push((preset.to_string(), out.clone(), d));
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
    // Every 4th pixel and the last row and column.
    let steps = |a: u32, b: u32| (a..=b).step_by(4).chain(std::iter::once(b));
    let mut worst: f64 = 0.0;
    for v in steps(area.1, area.3) {
        for u in steps(area.0, area.2) {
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

/// The intrinsics bars: fx, fy within 0.2 %, cx, cy within 1 px.
fn assert_intrinsics_match(c: &Camera, truth: &Camera) {
    assert!(
        (c.fx / truth.fx - 1.0).abs() < 0.002 && (c.fy / truth.fy - 1.0).abs() < 0.002,
        "fx {} fy {} vs truth {} {}",
        c.fx,
        c.fy,
        truth.fx,
        truth.fy
    );
    assert!(
        (c.cx - truth.cx).abs() < 1.0 && (c.cy - truth.cy).abs() < 1.0,
        "{c:?} vs truth cx {} cy {}",
        truth.cx,
        truth.cy
    );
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
    assert_intrinsics_match(&c, &truth);
    // This preset keeps its boards in the middle: outside their corners'
    // bounding box the distortion is extrapolated (over a pixel off at the
    // image corners). The whole image is checked on the coverage preset
    // (`distortion_over_the_whole_image_from_coverage_views`).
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
    eprintln!(
        "12 views: fx {:+.3} %, fy {:+.3} %, cx {:+.2} px, cy {:+.2} px, distortion {seen:.3} px inside the boards' area",
        100.0 * (c.fx / truth.fx - 1.0),
        100.0 * (c.fy / truth.fy - 1.0),
        c.cx - truth.cx,
        c.cy - truth.cy
    );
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

/// `--model rational|fisheye`: the summary names the model and its
/// coefficients, the OpenCV file carries OpenCV's vector (8 or 4 numbers)
/// and the model's name, and reads back to the same camera; the truth's
/// intrinsics come back through either model. A model name that is not one
/// is refused with the choices.
#[test]
fn lens_models_from_the_command_line() {
    let dir = render("checkerboard", "checkerboard-12-views");
    let truth = read_calibration(&dir.join("rig.calib.json"))
        .unwrap()
        .camera;
    let t = tempfile::tempdir().unwrap();
    for (model, n) in [("rational", 8), ("fisheye", 4)] {
        let out = t.path().join(format!("{model}.yml"));
        let (stdout, got) = calibrate_cb(
            &["--board", "9x6", "--square", "25", "--model", model],
            &out,
        );
        assert!(
            stdout.contains(&format!("{model} distortion: k1 = ")),
            "{stdout}"
        );
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(
            text.contains(&format!("cols: {n}"))
                && text.contains(&format!("distortion_model: \"{model}\"")),
            "{text}"
        );
        assert_eq!(got.camera.distortion.model.name(), model);
        assert_eq!(got.camera.distortion.coefficients().len(), n);
        // Loose bars: the preset's boards stay in the middle, where the
        // extra terms of either model are barely pinned down.
        assert!(
            (got.camera.fx / truth.fx - 1.0).abs() < 0.005,
            "{model}: fx {} vs {}",
            got.camera.fx,
            truth.fx
        );
    }
    let imgs = images(&dir, "view_");
    let o = s(&t.path().join("x.calib.json"));
    let mut args = vec!["calibrate", "camera", imgs[0].as_str()];
    args.extend_from_slice(&[
        "--board", "9x6", "--square", "25", "--model", "kannala", "-o", &o,
    ]);
    let e = fails(&args);
    assert!(e.contains("kannala") && e.contains("fisheye"), "{e}");
}

/// The views a user is told to take (boards into the image corners,
/// tilted): the distortion over the whole image, and the RMS against the
/// corner noise the renders really carry.
#[test]
fn distortion_over_the_whole_image_from_coverage_views() {
    let dir = render("checkerboard", "checkerboard-coverage-24-views");
    let truth = read_calibration(&dir.join("rig.calib.json"))
        .unwrap()
        .camera;
    let imgs = images(&dir, "view_");
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("cam.calib.json");
    let mut args: Vec<&str> = vec!["calibrate", "camera"];
    args.extend(imgs.iter().map(String::as_str));
    let o = s(&out);
    args.extend_from_slice(&["--board", "21x15", "--square", "10", "--fix-k3", "-o", &o]);
    let stdout = ok(&args);
    assert!(stdout.contains("from 24 of 24 images"), "{stdout}");
    let got = read_calibration(&out).unwrap();
    let c = got.camera;
    assert_intrinsics_match(&c, &truth);
    let whole = displacement_diff(&truth, &c, (0, 0, truth.width - 1, truth.height - 1));
    // Interior: 64 px in from the borders, about where the outermost
    // corners of the views reach.
    let inner = displacement_diff(&truth, &c, (64, 64, truth.width - 65, truth.height - 65));
    eprintln!(
        "coverage views: fx {:+.3} %, fy {:+.3} %, cx {:+.2} px, cy {:+.2} px; distortion displacement vs truth: whole image {whole:.4} px, 64 px in {inner:.4} px",
        100.0 * (c.fx / truth.fx - 1.0),
        100.0 * (c.fy / truth.fy - 1.0),
        c.cx - truth.cx,
        c.cy - truth.cy
    );
    // The bar, 0.1 px over every pixel, image corners included
    // (measured 0.026 px, 0.011 px 64 px in; seeds 2–5 give 0.057, 0.070,
    // 0.038, 0.048 px). The extreme image corners lie 35–55 px beyond the nearest
    // board corner of any view, so they are extrapolated; the dense board
    // (315 corners a view) keeps that extrapolation steady, where a 15x11
    // board of 15 mm squares left 0.12–0.18 px.
    assert!(
        inner < 0.05,
        "distortion off by {inner} px 64 px in from the borders"
    );
    assert!(
        whole < 0.1,
        "distortion off by {whole} px over the whole image"
    );

    // The rendered corner noise: our detected corners against the true
    // ones (matched by nearest, as the orders may differ by a half turn).
    let tj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let board = genscan_calibration::camera_calib::BoardSpec::new(21, 15, 10.0).unwrap();
    let det = genscan_calibration::checkerboard::CheckerboardDetector::default();
    let (mut sum, mut n) = (0.0, 0usize);
    for v in tj["views"].as_array().unwrap() {
        let name = v["image"].as_str().unwrap();
        let frame = genscan_acquire::frames::load_frame(&dir.join(name)).unwrap();
        let found = det.detect(&frame, &board, name).unwrap();
        let truth_px: Vec<Point2<f64>> = v["corners_px"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| Point2::new(c[0].as_f64().unwrap(), c[1].as_f64().unwrap()))
            .collect();
        for p in &found.corners {
            let d = truth_px
                .iter()
                .map(|q| (p - q).norm())
                .fold(f64::MAX, f64::min);
            sum += d * d;
            n += 1;
        }
    }
    let noise = (sum / n as f64).sqrt();
    let rms = got.rms.unwrap();
    eprintln!("calibration RMS {rms:.4} px, detected corners vs truth {noise:.4} px RMS");
    // The fit absorbs a little of the noise (2·n observations, 8 + 6·24
    // parameters) and nothing more: a model error would push it above.
    assert!(
        rms > 0.85 * noise && rms < 1.02 * noise,
        "rms {rms} vs noise {noise}"
    );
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

/// A photo showing two boards of the size given is skipped with a line
/// saying so (which one to use is not the detector's to guess); the
/// calibration goes on with the other views.
#[test]
fn a_photo_with_two_boards_is_skipped_and_named() {
    let dir = render("checkerboard", "checkerboard-12-views");
    let imgs = images(&dir, "view_");
    let t = tempfile::tempdir().unwrap();
    // Two views at half size side by side on a grey sheet of the same size.
    let half = |p: &str| {
        image::open(p)
            .unwrap()
            .resize_exact(320, 240, image::imageops::FilterType::Triangle)
            .to_luma8()
    };
    let mut both = image::GrayImage::from_pixel(640, 480, image::Luma([150]));
    image::imageops::overlay(&mut both, &half(&imgs[0]), 0, 120);
    image::imageops::overlay(&mut both, &half(&imgs[5]), 320, 120);
    let two = t.path().join("two_boards.png");
    both.save(&two).unwrap();
    let tw = s(&two);
    let o = s(&t.path().join("e.calib.json"));
    let mut args: Vec<&str> = vec!["calibrate", "camera"];
    args.extend(imgs[1..5].iter().map(String::as_str));
    args.push(&tw);
    args.extend_from_slice(&["--board", "9x6", "--square", "25", "--fix-k3", "-o", &o]);
    let out = crate::util::run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(
        stdout.contains("from 4 of 5 images") && stdout.contains("two_boards.png"),
        "{stdout}"
    );
    assert!(
        stderr.contains("two_boards.png") && stderr.contains("2 9x6 checkerboards in view"),
        "{stderr}"
    );
}

#[test]
fn images_of_another_size_are_skipped_and_named() {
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
    let out = crate::util::run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(
        stdout.contains("from 3 of 4 images")
            && stdout.contains("skipped (other image size)")
            && stdout.contains("small.png"),
        "{stdout}"
    );
    assert!(
        stderr.contains("small.png") && stderr.contains("320x240") && stderr.contains("640x480"),
        "{stderr}"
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
    eprintln!(
        "procam synthetic: projector fx {:+.3} %, fy {:+.3} %, cx {:+.2} px, cy {:+.2} px; translation off by {dt:.3} mm; rms {:.4}",
        100.0 * (p.intrinsics.fx / tp.intrinsics.fx - 1.0),
        100.0 * (p.intrinsics.fy / tp.intrinsics.fy - 1.0),
        p.intrinsics.cx - tp.intrinsics.cx,
        p.intrinsics.cy - tp.intrinsics.cy,
        got.rms.unwrap()
    );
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
    eprintln!(
        "lamp off by {err:.2} mm = {:.3} % of its distance {:.1} mm (σ {:?})",
        100.0 * err / lamp.coords.norm(),
        lamp.coords.norm(),
        got.std
    );
    assert!(err < 0.01 * lamp.coords.norm(), "lamp off by {err} mm");
    assert!(got.std.is_some());
    // The file holds exact pixels; a detector or careful clicking is off
    // by a fraction of a pixel: seeded noise of 0.25 px RMS per axis (with
    // 0.5 px this rig's 8 shots put the lamp 1.7 % off, 1.8 σ).
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut gauss = || {
        // Sum of 12 uniforms − 6: unit variance, deterministic.
        (0..12)
            .map(|_| {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64
            })
            .sum::<f64>()
            - 6.0
    };
    let noisy: String = std::fs::read_to_string(dir.join("pencil.toml"))
        .unwrap()
        .lines()
        .map(|l| match l.split_once(" = [") {
            Some((k @ ("base" | "tip"), rest)) => {
                let v: Vec<f64> = rest
                    .trim_end_matches(']')
                    .split(',')
                    .map(|x| x.trim().parse::<f64>().unwrap() + 0.25 * gauss())
                    .collect();
                format!("{k} = [{}, {}]\n", v[0], v[1])
            }
            _ => format!("{l}\n"),
        })
        .collect();
    let noisy_file = t.path().join("noisy.toml");
    std::fs::write(&noisy_file, noisy).unwrap();
    let o2 = t.path().join("noisy.calib.json");
    ok(&[
        "calibrate",
        "lamp",
        "--calib",
        &s(&input),
        "--pencil",
        &s(&noisy_file),
        "-o",
        &s(&o2),
    ]);
    let got = read_calibration(&o2).unwrap().lamp.unwrap();
    let err = (got.position - lamp).norm();
    eprintln!(
        "with 0.25 px pixel noise: lamp off by {err:.2} mm = {:.3} % (σ {:?})",
        100.0 * err / lamp.coords.norm(),
        got.std
    );
    assert!(
        err < 0.01 * lamp.coords.norm(),
        "noisy: lamp off by {err} mm"
    );
    // The stated uncertainty is honest.
    let sigma = got.std.unwrap().norm();
    assert!(
        err < 3.0 * sigma && sigma < 0.01 * lamp.coords.norm(),
        "σ {sigma} mm, error {err} mm"
    );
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
