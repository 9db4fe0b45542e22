//! Shadow sweeps end to end: synthetic renders (genscan-datasets) against
//! their ground truth, the real two-plane sample, and bad input through the
//! binary.

use std::path::{Path, PathBuf};

use genscan_acquire::Capture;
use genscan_calibration::Calibration;
use genscan_datasets::{presets, Kind, Truth};
use genscan_reconstruct::shadow::{ShadowRegion, ShadowScan, ShadowScanner};

use crate::util::{fails, ok, shared_data};

/// Renders a shadow preset at 320×240 into `dir`.
fn render(preset: &str, noise_free: bool, dir: &Path) {
    let mut scene = presets::scene_for(Kind::Shadow, preset)
        .unwrap()
        .with_size(320, 240);
    if noise_free {
        scene.camera.read_noise = 0.0;
        scene.camera.shot_noise = 0.0;
    }
    genscan_datasets::render_kind(Kind::Shadow, &scene, dir).unwrap();
}

/// A rendered capture's frames, manifest regions (none: the renderer
/// leaves them to the scanner), calibration and contrast threshold.
pub(crate) fn open(dir: &Path) -> (Vec<PathBuf>, Vec<ShadowRegion>, Calibration, f64) {
    let c = Capture::open(dir).unwrap();
    let m = c.manifest.shadow.clone().unwrap();
    let files = m.files.iter().map(|f| dir.join(f)).collect();
    let regions = m
        .regions
        .iter()
        .map(|r| ShadowRegion {
            name: r.name.clone(),
            plane: r.plane.clone(),
            area: r.area,
        })
        .collect();
    let calib = genscan_calibration::read_calibration(&dir.join("rig.calib.json")).unwrap();
    let thr = m
        .contrast_threshold
        .expect("the renderer states its threshold");
    (files, regions, calib, thr)
}

/// The object-free boxes the renderer placed with its truth masks
/// (truth.json `reference_boxes`): the reference against which the
/// automatic regions are judged.
pub(crate) fn truth_boxes(dir: &Path) -> Vec<ShadowRegion> {
    let tj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let u = |b: &serde_json::Value, k: &str| b[k].as_u64().unwrap() as u32;
    tj["reference_boxes"]
        .as_array()
        .expect("reference_boxes in truth.json")
        .iter()
        .map(|b| ShadowRegion {
            name: b["name"].as_str().unwrap().into(),
            plane: b["plane"].as_str().unwrap().into(),
            area: genscan_acquire::manifest::PixelBox {
                x0: u(b, "x0"),
                y0: u(b, "y0"),
                x1: u(b, "x1"),
                y1: u(b, "y1"),
            },
        })
        .collect()
}

pub(crate) struct Accuracy {
    pub(crate) rms: f64,
    /// RMS over the points within 5 mm of the truth (gross errors excluded).
    pub(crate) rms_inliers: f64,
    pub(crate) distance: f64,
    pub(crate) far_fraction: f64,
    pub(crate) coverage: f64,
    pub(crate) points: usize,
}

/// The ids of the truth's objects other than the desk and the wall.
pub(crate) fn object_ids(dir: &Path) -> Vec<u32> {
    let tj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    tj["objects"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|o| !matches!(o["name"].as_str(), Some("desk") | Some("wall")))
        .map(|o| o["id"].as_u64().unwrap() as u32)
        .collect()
}

/// Errors of every reconstructed point against the true surface point of
/// its pixel (the error along the ray, which bounds the distance to the
/// surface), and coverage of the pixels whose true shadow times lie inside
/// the sweep. The camera–object distance is the mean distance of the
/// objects' (sphere, cylinder) pixels.
pub(crate) fn accuracy(scan: &ShadowScan, truth: &Truth, objects: &[u32]) -> Accuracy {
    let r = &scan.range;
    let frames = scan.decoding.times.frames as f64;
    let (mut ss, mut n, mut far, mut ss_in) = (0.0, 0usize, 0usize, 0.0);
    let (mut swept, mut covered) = (0usize, 0usize);
    let (mut dsum, mut dn) = (0.0, 0usize);
    for v in 0..r.height {
        for u in 0..r.width {
            let t = truth.point(u, v);
            if let Some(t) = t {
                if objects.contains(&truth.object(u, v)) {
                    dsum += t.coords.norm();
                    dn += 1;
                }
            }
            if let Some([te, tl]) = truth.shadow_times(u, v) {
                if te > 1.0 && tl < frames - 2.0 {
                    swept += 1;
                    covered += r.get(u, v).is_some() as usize;
                }
            }
            if let (Some(p), Some(t)) = (r.get(u, v), t) {
                let e = (p - t).norm();
                ss += e * e;
                n += 1;
                far += (e > 5.0) as usize;
                if e <= 5.0 {
                    ss_in += e * e;
                }
            }
        }
    }
    Accuracy {
        rms: (ss / n.max(1) as f64).sqrt(),
        rms_inliers: (ss_in / (n - far).max(1) as f64).sqrt(),
        distance: dsum / dn.max(1) as f64,
        far_fraction: far as f64 / n.max(1) as f64,
        coverage: covered as f64 / swept.max(1) as f64,
        points: n,
    }
}

fn scan_preset(
    preset: &str,
    noise_free: bool,
) -> (ShadowScan, Truth, Calibration, PathBuf, tempfile::TempDir) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("cap");
    render(preset, noise_free, &dir);
    let (scan, truth, calib, _) = scan_folder(&dir);
    (scan, truth, calib, dir, tmp)
}

/// Scans a rendered capture folder with the default scanner at the
/// manifest's contrast threshold (regions chosen automatically, the
/// manifest having none); with its truth, calibration and the regions used.
pub(crate) fn scan_folder(dir: &Path) -> (ShadowScan, Truth, Calibration, Vec<ShadowRegion>) {
    let (files, regions, calib, thr) = open(dir);
    let scan = scanner(thr).scan_files(&files, &regions, &calib).unwrap();
    let truth = Truth::read(dir).unwrap();
    let used = scan.regions.clone();
    (scan, truth, calib, used)
}

fn scanner(thr: f64) -> ShadowScanner {
    let mut s = ShadowScanner::default();
    s.decoder.contrast_threshold = thr as f32;
    s.triangulator.contrast_threshold = thr as f32;
    s
}

/// The same render scanned with the truth-placed boxes: the automatic
/// regions' RMS error must match theirs within 0.02 % of the distance.
fn assert_regions_match_truth_boxes(scan: &ShadowScan, dir: &Path) {
    let (files, _, calib, thr) = open(dir);
    let boxes = truth_boxes(dir);
    let by_truth = scanner(thr).scan_files(&files, &boxes, &calib).unwrap();
    let truth = Truth::read(dir).unwrap();
    let ids = object_ids(dir);
    let (a, b) = (
        accuracy(scan, &truth, &ids),
        accuracy(&by_truth, &truth, &ids),
    );
    let diff = 100.0 * (a.rms_inliers - b.rms_inliers) / b.distance;
    eprintln!(
        "regions {:?} (automatic) vs {:?} (truth): RMS {:.4} vs {:.4} mm, difference {diff:+.4} % of {:.0} mm; coverage {:.2} vs {:.2} %",
        scan.regions.iter().map(|r| (&r.name, r.area)).collect::<Vec<_>>(),
        boxes.iter().map(|r| (&r.name, r.area)).collect::<Vec<_>>(),
        a.rms_inliers,
        b.rms_inliers,
        b.distance,
        100.0 * a.coverage,
        100.0 * b.coverage
    );
    assert!(
        scan.found.is_some(),
        "the regions were not chosen automatically"
    );
    assert!(
        diff <= 0.02,
        "automatic regions worse by {diff:.4} % of the distance"
    );
}

/// Checks a render against its truth: RMS distance ≤ `rms_bound` % of the
/// camera–object distance over the points within 5 mm of the truth, fewer
/// than 0.1 % of the points off by more than that, and coverage ≥ 95 % of
/// the pixels the shadow passes and the lamp lights.
fn check(preset: &str, noise_free: bool, rms_bound: f64) -> Accuracy {
    check_scan(preset, noise_free, rms_bound).0
}

/// Mean and RMS of the decoded minus the true entering and leaving times
/// (frames) over the pixels timed within 2 frames of the truth.
fn timing_errors(scan: &ShadowScan, truth: &Truth) -> [(f64, f64); 2] {
    let tm = &scan.decoding.times;
    let mut d = [Vec::new(), Vec::new()];
    for v in 0..tm.height {
        for u in 0..tm.width {
            let i = (v * tm.width + u) as usize;
            if let Some(t) = truth.shadow_times(u, v) {
                for (k, got) in [tm.t_enter[i], tm.t_leave[i]].into_iter().enumerate() {
                    let e = got as f64 - t[k];
                    if e.abs() < 2.0 && t[k] > 1.0 && t[k] < tm.frames as f64 - 2.0 {
                        d[k].push(e);
                    }
                }
            }
        }
    }
    d.map(|v| {
        let n = v.len().max(1) as f64;
        (
            v.iter().sum::<f64>() / n,
            (v.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        )
    })
}

/// The lamp estimated from the sweep's planes against the rig's true lamp:
/// the error as a fraction of the lamp's distance, and whether the planes
/// determined it.
/// Asserts that the sweep determined the lamp, within `bound` of its
/// distance (relative).
fn assert_lamp_within(scan: &ShadowScan, dir: &Path, bound: f64) {
    let (err, determined) = lamp_error(scan, dir);
    assert!(determined, "lamp undetermined");
    assert!(
        err < bound,
        "lamp off by {:.3} % of its distance (≤ {:.1} % wanted)",
        100.0 * err,
        100.0 * bound
    );
}

fn lamp_error(scan: &ShadowScan, dir: &Path) -> (f64, bool) {
    let lamp = true_lamp(dir);
    let est = scan.planes.lamp_estimate.expect("a lamp estimate");
    let err = (est.position - lamp).norm() / lamp.coords.norm();
    eprintln!(
        "lamp: true {lamp:?}, estimated {:?} from {} planes ({:.3} % of its distance; normal spread {:.4} rad)",
        est.position,
        est.planes,
        100.0 * err,
        est.spread
    );
    (err, est.determined)
}

fn check_scan(
    preset: &str,
    noise_free: bool,
    rms_bound: f64,
) -> (Accuracy, ShadowScan, PathBuf, tempfile::TempDir) {
    let (scan, truth, _, dir, tmp) = scan_preset(preset, noise_free);
    let a = accuracy(&scan, &truth, &object_ids(&dir));
    let [(me, re), (ml, rl)] = timing_errors(&scan, &truth);
    eprintln!(
        "{preset} (noise-free: {noise_free}): times vs truth: entering mean {me:+.4} RMS {re:.4}, leaving mean {ml:+.4} RMS {rl:.4} frames"
    );
    let rel = 100.0 * a.rms / a.distance;
    let rel_in = 100.0 * a.rms_inliers / a.distance;
    eprintln!(
        "{preset}: regions {:?}; truth-placed boxes {:?}",
        scan.regions
            .iter()
            .map(|r| (&r.name, r.area))
            .collect::<Vec<_>>(),
        truth_boxes(&dir)
            .iter()
            .map(|r| (&r.name, r.area))
            .collect::<Vec<_>>()
    );
    eprintln!(
        "{preset} (noise-free: {noise_free}): {} points, RMS {:.4} mm at {:.0} mm = {rel:.4} % (within 5 mm: {:.4} mm = {rel_in:.4} %), {:.4} % off by > 5 mm, coverage {:.2} %",
        a.points,
        a.rms,
        a.distance,
        a.rms_inliers,
        100.0 * a.far_fraction,
        100.0 * a.coverage
    );
    assert!(
        rel_in <= rms_bound,
        "{preset}: RMS {rel_in:.4} % of distance > {rms_bound} %"
    );
    assert!(
        a.far_fraction < 0.001,
        "{preset}: {:.4} % of points off by > 5 mm",
        100.0 * a.far_fraction
    );
    assert!(
        a.coverage >= 0.95,
        "{preset}: coverage {:.2} %",
        100.0 * a.coverage
    );
    (a, scan, dir, tmp)
}

#[test]
fn desk_lamp_sweep_is_accurate_noise_free() {
    check("desk-lamp-shadow", true, 0.03);
}

#[test]
fn desk_lamp_sweep_is_accurate_with_noise() {
    let (_, scan, dir, _tmp) = check_scan("desk-lamp-shadow", false, 0.05);
    assert_regions_match_truth_boxes(&scan, &dir);
}

#[test]
fn two_plane_sweep_is_accurate_and_recovers_the_lamp() {
    let (scan, truth, calib, dir, _tmp) = scan_preset("two-plane-shadow", true);
    assert!(
        calib.lamp.is_none(),
        "the scanner must not be told the lamp"
    );
    let a = accuracy(&scan, &truth, &object_ids(&dir));
    let rel_in = 100.0 * a.rms_inliers / a.distance;
    eprintln!(
        "two-plane (noise-free): {} points, RMS {:.4} mm, within 5 mm {:.4} mm = {rel_in:.4} %, {:.4} % off by > 5 mm, coverage {:.2} %",
        a.points,
        a.rms,
        a.rms_inliers,
        100.0 * a.far_fraction,
        100.0 * a.coverage
    );
    assert!(rel_in <= 0.03, "RMS {rel_in:.4} %");
    assert!(a.far_fraction < 0.001);
    assert!(a.coverage >= 0.95, "coverage {:.2} %", 100.0 * a.coverage);
    // Frames in which only one of the two regions sees the entering edge:
    // their planes come from that line and the estimated lamp, and the
    // pixels the shadow enters then are covered too.
    let regions = &scan.decoding.regions;
    let one: Vec<bool> = (0..scan.decoding.times.frames)
        .map(|k| regions.iter().filter(|r| r.enter[k].is_some()).count() == 1)
        .collect();
    let (mut swept, mut covered) = (0usize, 0usize);
    for v in 0..truth.height {
        for u in 0..truth.width {
            if let Some([te, _]) = truth.shadow_times(u, v) {
                let k = te.floor() as usize;
                if te > 1.0 && k + 1 < one.len() && one[k] && one[k + 1] {
                    swept += 1;
                    covered += scan.range.get(u, v).is_some() as usize;
                }
            }
        }
    }
    let c1 = covered as f64 / swept.max(1) as f64;
    eprintln!(
        "{} frames with one region's line; coverage of their {swept} pixels {:.2} %",
        one.iter().filter(|&&b| b).count(),
        100.0 * c1
    );
    assert!(
        swept > 1000 && c1 >= 0.95,
        "{swept} pixels, {:.2} %",
        100.0 * c1
    );
    // The rig's true lamp (the renderer's truth). The preset's stick tilts
    // more and more as it moves, so the shadow planes share no line and
    // their common point is the lamp.
    assert_lamp_within(&scan, &dir, 0.01);
}

#[test]
fn two_plane_sweep_is_accurate_with_noise() {
    let (_, scan, dir, _tmp) = check_scan("two-plane-shadow", false, 0.05);
    assert_regions_match_truth_boxes(&scan, &dir);
    // The robust shadow/lit levels keep noise from biasing the times, so
    // the lamp comes out within 1 % at default noise too. The lamp is
    // sensitive to small changes of the levels: the margin is thin.
    assert_lamp_within(&scan, &dir, 0.01);
}

#[test]
fn one_region_with_the_lamp_still_covers_the_sweep() {
    // Only the far desk region: the lamp supplies the missing constraint.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("cap");
    render("desk-lamp-shadow", true, &dir);
    let (files, _, calib, thr) = open(&dir);
    let mut s = ShadowScanner::default();
    s.decoder.contrast_threshold = thr as f32;
    let one = vec![truth_boxes(&dir)[0].clone()];
    let scan = s.scan_files(&files, &one, &calib).unwrap();
    let truth = Truth::read(&dir).unwrap();
    let a = accuracy(&scan, &truth, &object_ids(&dir));
    let rel_in = 100.0 * a.rms_inliers / a.distance;
    eprintln!(
        "one region: RMS {:.4} mm, within 5 mm {:.4} mm = {rel_in:.4} %, {:.4} % off by > 5 mm, coverage {:.2} %",
        a.rms,
        a.rms_inliers,
        100.0 * a.far_fraction,
        100.0 * a.coverage
    );
    assert!(rel_in <= 0.03, "RMS {rel_in:.4} %");
    assert!(a.far_fraction < 0.001);
    assert!(a.coverage >= 0.95, "coverage {:.2} %", 100.0 * a.coverage);
    // Only one region: every plane came from the lamp and one line.
    assert_eq!(scan.decoding.regions.len(), 1);
}

#[test]
fn cli_decodes_and_triangulates_a_shadow_capture() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("cap");
    render("desk-lamp-shadow", false, &dir);
    let cap = dir.to_str().unwrap();
    let out = tmp.path().join("times.exr");
    let s = ok(&["decode", "shadow", cap, "-o", out.to_str().unwrap()]);
    assert!(s.contains("no reference regions in the manifest"), "{s}");
    let t = genscan_acquire::shadow::read_times_exr(&out).unwrap();
    assert!(t.counts().2 > 10_000);
    assert!(tmp.path().join("times-time.png").is_file());
    assert!(tmp.path().join("times-contrast.png").is_file());
    let range = tmp.path().join("range.exr");
    let ply = tmp.path().join("cloud.ply");
    let prev = tmp.path().join("preview.png");
    let calib = dir.join("rig.calib.json");
    let s = ok(&[
        "triangulate",
        cap,
        "--calib",
        calib.to_str().unwrap(),
        "-o",
        range.to_str().unwrap(),
        "--ply",
        ply.to_str().unwrap(),
        "--preview",
        prev.to_str().unwrap(),
    ]);
    assert!(s.contains("points from"), "{s}");
    // The regions were chosen on the desk, printed and drawn.
    assert!(s.contains("chosen on plane `desk`"), "{s}");
    let r = genscan_reconstruct::io::read_range_exr(&range).unwrap();
    assert!(r.valid_count() > 10_000);
    assert!(ply.is_file() && prev.is_file());
    assert!(tmp.path().join("preview-regions.png").is_file());
}

/// Writes a shadow capture of `n` frames of a band moving right on a
/// plain background, with the given region boxes.
fn tiny_capture(dir: &Path, n: usize, regions: &str) {
    std::fs::create_dir_all(dir).unwrap();
    let (w, h) = (64u32, 48u32);
    for k in 0..n {
        let front = 4.0 + 2.0 * k as f64;
        let img = image::GrayImage::from_fn(w, h, |x, _| {
            let x = x as f64;
            let c = ((front - x + 0.5).clamp(0.0, 1.0) * (x + 0.5 - (front - 8.0)).clamp(0.0, 1.0))
                as f32;
            image::Luma([(220.0 - 180.0 * c) as u8])
        });
        img.save(dir.join(format!("{k:03}.png"))).unwrap();
    }
    std::fs::write(
        dir.join("capture.toml"),
        format!(
            "format = \"genscan-capture\"\nversion = 1\nkind = \"shadow\"\n[shadow]\ncontrast_threshold = 0.2\n{regions}"
        ),
    )
    .unwrap();
    std::fs::write(
        dir.join("rig.calib.json"),
        r#"{"format":"genscan-calibration","version":1,"unit":"mm",
"camera":{"width":64,"height":48,"fx":60.0,"fy":60.0,"cx":31.5,"cy":23.5},
"lamp":{"position":[0.0,-100.0,0.0]},
"planes":[{"name":"desk","plane":{"normal":[0.0,0.0,-1.0],"offset":-500.0}}]}"#,
    )
    .unwrap();
}

const DESK_ROWS: &str =
    "[[shadow.regions]]\nname = \"top\"\nplane = \"desk\"\nx0 = 0\ny0 = 0\nx1 = 63\ny1 = 5\n";

#[test]
fn bad_shadow_input_is_reported() {
    let tmp = tempfile::tempdir().unwrap();
    // Fewer than 3 frames.
    let d = tmp.path().join("two");
    tiny_capture(&d, 2, DESK_ROWS);
    let out = tmp.path().join("t.exr");
    let e = fails(&[
        "decode",
        "shadow",
        d.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        e.contains("at least 3 frames") && e.contains("found 2"),
        "{e}"
    );
    // Reference rows outside the image.
    let d = tmp.path().join("outside");
    tiny_capture(
        &d,
        10,
        "[[shadow.regions]]\nname = \"low\"\nplane = \"desk\"\nx0 = 0\ny0 = 40\nx1 = 63\ny1 = 60\n",
    );
    let e = fails(&[
        "decode",
        "shadow",
        d.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        e.contains("`low`") && e.contains("outside the 64×48 image"),
        "{e}"
    );
    // No shadow edge in a region: the band never reaches x ≥ 40 in 10 frames.
    let d = tmp.path().join("noedge");
    tiny_capture(
        &d,
        10,
        "[[shadow.regions]]\nname = \"far-right\"\nplane = \"desk\"\nx0 = 40\ny0 = 0\nx1 = 63\ny1 = 5\n",
    );
    let e = fails(&[
        "decode",
        "shadow",
        d.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        e.contains("`far-right`") && e.contains("no shadow edge") && e.contains("frames 0–9"),
        "{e}"
    );
    // Lamp on the desk plane.
    let d = tmp.path().join("lamp");
    tiny_capture(&d, 20, DESK_ROWS);
    std::fs::write(
        d.join("rig.calib.json"),
        r#"{"format":"genscan-calibration","version":1,"unit":"mm",
"camera":{"width":64,"height":48,"fx":60.0,"fy":60.0,"cx":31.5,"cy":23.5},
"lamp":{"position":[100.0,-100.0,500.0]},
"planes":[{"name":"desk","plane":{"normal":[0.0,0.0,-1.0],"offset":-500.0}}]}"#,
    )
    .unwrap();
    let r = tmp.path().join("r.exr");
    let e = fails(&[
        "triangulate",
        d.to_str().unwrap(),
        "--calib",
        d.join("rig.calib.json").to_str().unwrap(),
        "-o",
        r.to_str().unwrap(),
    ]);
    assert!(e.contains("lies on reference plane `desk`"), "{e}");
    // A region on a plane the calibration lacks.
    let d = tmp.path().join("noplane");
    tiny_capture(
        &d,
        20,
        "[[shadow.regions]]\nname = \"top\"\nplane = \"wall\"\nx0 = 0\ny0 = 0\nx1 = 63\ny1 = 5\n",
    );
    let e = fails(&[
        "triangulate",
        d.to_str().unwrap(),
        "--calib",
        d.join("rig.calib.json").to_str().unwrap(),
        "-o",
        r.to_str().unwrap(),
    ]);
    assert!(e.contains("plane `wall`"), "{e}");
}

#[test]
fn never_shadowed_pixels_get_no_point_and_no_error() {
    // 20 frames: the band's front reaches x = 42; pixels beyond are never
    // shadowed and simply get no point.
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("cap");
    tiny_capture(&d, 20, DESK_ROWS);
    let r = tmp.path().join("r.exr");
    let out = ok(&[
        "triangulate",
        d.to_str().unwrap(),
        "--calib",
        d.join("rig.calib.json").to_str().unwrap(),
        "-o",
        r.to_str().unwrap(),
    ]);
    eprintln!("{out}");
    let range = genscan_reconstruct::io::read_range_exr(&r).unwrap();
    for y in 0..48 {
        assert!(range.get(60, y).is_none());
        assert!(range.get(62, y).is_none());
    }
    assert!(range.get(20, 20).is_some());
}

/// The real two-plane sample as a capture folder under `tmp`: frames 61–151
/// of the sample, `[shadow]` fields `body`, the README's fiducial corners
/// and Bouguet's calibration of the camera. Returns the folder and the
/// calibration file.
fn real_capture(tmp: &Path, body: &str) -> (PathBuf, PathBuf) {
    let data = shared_data("shadow-two-plane-lowres");
    let cap = tmp.join("cap");
    std::fs::create_dir_all(&cap).unwrap();
    let files: Vec<String> = (1..=200)
        .map(|i| format!("\"{}\"", data.join(format!("frames/{i:06}.jpg")).display()))
        .collect();
    std::fs::write(
        cap.join("capture.toml"),
        format!(
            "format = \"genscan-capture\"\nversion = 1\nkind = \"shadow\"\n[shadow]\nfiles = [{}]\n\
             frames = [60, 150]\nfiducials = \"fiducials.toml\"\n{body}",
            files.join(", ")
        ),
    )
    .unwrap();
    // Corners from the sample's README (bottom-left, bottom-right,
    // top-right, top-left), rectangle 558.8 × 303.2125 mm.
    std::fs::write(
        cap.join("fiducials.toml"),
        "[[rectangle]]\nplane = \"wall\"\nsize = [558.8, 303.2125]\ncorners = [[110, 181], [417, 178], [422, 15], [94, 23]]\n\
         [[rectangle]]\nplane = \"desk\"\nsize = [558.8, 303.2125]\ncorners = [[74, 352], [442, 351], [421, 249], [106, 254]]\n",
    )
    .unwrap();
    // Bouguet's calibration of this camera (README: fc, cc, kc).
    let calib = cap.join("rig.calib.json");
    std::fs::write(
        &calib,
        r#"{"format":"genscan-calibration","version":1,"unit":"mm",
"camera":{"width":512,"height":384,"fx":1029.09,"fy":1028.77,"cx":287.37,"cy":204.93,
"distortion":{"k1":-0.1483,"k2":0.2151,"p1":0.00451,"p2":0.00488,"k3":0.0}}}"#,
    )
    .unwrap();
    (cap, calib)
}

/// Both boards flat (RMS ≤ 1 mm to a best-fit plane) over the README's
/// object-free boxes.
fn assert_boards_flat(r: &genscan_reconstruct::RangeImage) {
    for (name, x0, y0, x1, y1) in [("wall", 112, 3, 400, 144), ("desk", 98, 333, 415, 378)] {
        let pts: Vec<nalgebra::Point3<f64>> = (y0..=y1)
            .flat_map(|y| (x0..=x1).map(move |x| (x, y)))
            .filter_map(|(x, y)| r.get(x, y))
            .collect();
        assert!(pts.len() > 5000, "{name}: {} points", pts.len());
        let rms = plane_rms(&pts);
        eprintln!(
            "{name} board: {} points, RMS {rms:.3} mm to its plane",
            pts.len()
        );
        assert!(rms <= 1.0, "{name} board RMS {rms:.3} mm");
    }
}

/// The real sample with only its frames, fiducials and calibration: the
/// regions and the contrast threshold are chosen from the images.
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
#[test]
fn real_two_plane_sample_needs_no_regions() {
    let tmp = tempfile::tempdir().unwrap();
    let (cap, calib) = real_capture(tmp.path(), "max_enter_leave_distance = 20.0\n");
    let range = tmp.path().join("boards.exr");
    let prev = tmp.path().join("boards.png");
    let s = ok(&[
        "triangulate",
        cap.to_str().unwrap(),
        "--calib",
        calib.to_str().unwrap(),
        "-o",
        range.to_str().unwrap(),
        "--preview",
        prev.to_str().unwrap(),
    ]);
    eprintln!("{s}");
    assert!(
        s.contains("chosen from the sweep's contrast histogram"),
        "{s}"
    );
    for plane in ["wall", "desk"] {
        assert!(
            s.contains(&format!("chosen on plane `{plane}`")),
            "no region on {plane}: {s}"
        );
    }
    let r = genscan_reconstruct::io::read_range_exr(&range).unwrap();
    assert_boards_flat(&r);
    // The bust's pixels (about 10 000) are triangulated too.
    let bust = (150..330)
        .flat_map(|x| (150..300).map(move |y| (x, y)))
        .filter(|&(x, y)| r.get(x, y).is_some())
        .count();
    assert!(bust > 6000, "{bust} points around the bust");
}

/// The real sample: fiducial reference planes, two boards and a bust.
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
#[test]
fn real_two_plane_sample_reconstructs_the_bust() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = |clip: &str| {
        format!(
            "contrast_threshold = 0.196\nmax_enter_leave_distance = 20.0\n{clip}\
             [[shadow.regions]]\nname = \"wall-box\"\nplane = \"wall\"\nx0 = 112\ny0 = 3\nx1 = 400\ny1 = 144\n\
             [[shadow.regions]]\nname = \"desk-box\"\nplane = \"desk\"\nx0 = 98\ny0 = 333\nx1 = 415\ny1 = 378\n"
        )
    };
    let (cap, calib) = real_capture(tmp.path(), &manifest(""));
    let range = tmp.path().join("boards.exr");
    let s = ok(&[
        "triangulate",
        cap.to_str().unwrap(),
        "--calib",
        calib.to_str().unwrap(),
        "-o",
        range.to_str().unwrap(),
    ]);
    eprintln!("{s}");
    let angle: f64 = s
        .lines()
        .find(|l| l.starts_with("angle between"))
        .and_then(|l| l.split(": ").nth(1))
        .and_then(|v| v.split('°').next())
        .and_then(|v| v.parse().ok())
        .expect("angle line");
    assert!((80.0..100.0).contains(&angle), "boards at {angle}°");
    assert_boards_flat(&genscan_reconstruct::io::read_range_exr(&range).unwrap());
    // The bust alone, clipped to the box above the horizontal board.
    real_capture(
        tmp.path(),
        &manifest("clip = [5.0, 5.0, 5.0, 553.8, 298.2, 353.2]\nclip_frame = \"desk\"\n"),
    );
    let bust = tmp.path().join("bust.exr");
    let ply = tmp.path().join("bust.ply");
    let prev = tmp.path().join("bust.png");
    ok(&[
        "triangulate",
        cap.to_str().unwrap(),
        "--calib",
        calib.to_str().unwrap(),
        "-o",
        bust.to_str().unwrap(),
        "--ply",
        ply.to_str().unwrap(),
        "--preview",
        prev.to_str().unwrap(),
    ]);
    let b = genscan_reconstruct::io::read_range_exr(&bust).unwrap();
    // The bust covers a good part of the image centre (about 10 000 px).
    assert!(b.valid_count() > 6000, "{} bust points", b.valid_count());
    assert!(ply.is_file() && prev.is_file());
}

/// The true lamp position of a render (camera frame), from truth.json.
fn true_lamp(dir: &Path) -> nalgebra::Point3<f64> {
    let tj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let p = &tj["lamp_in_camera"]["position"];
    nalgebra::Point3::new(
        p[0].as_f64().unwrap(),
        p[1].as_f64().unwrap(),
        p[2].as_f64().unwrap(),
    )
}

/// RMS distance of points to their best-fit (total least squares) plane.
pub(crate) fn plane_rms(pts: &[nalgebra::Point3<f64>]) -> f64 {
    genscan_calibration::Plane::fit(pts)
        .expect("points spanning a plane")
        .1
}

#[test]
fn regions_that_cannot_be_found_are_named() {
    // No regions in the manifest, and the calibration's only plane lies
    // behind the camera: no pixel sees it.
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("cap");
    tiny_capture(&d, 20, "");
    let calib = d.join("rig.calib.json");
    let text = std::fs::read_to_string(&calib)
        .unwrap()
        .replace("\"offset\":-500.0", "\"offset\":500.0");
    std::fs::write(&calib, text).unwrap();
    let r = tmp.path().join("r.exr");
    let e = fails(&[
        "triangulate",
        d.to_str().unwrap(),
        "--calib",
        calib.to_str().unwrap(),
        "-o",
        r.to_str().unwrap(),
    ]);
    assert!(
        e.contains("no reference regions could be chosen automatically")
            && e.contains("plane `desk`"),
        "{e}"
    );
    assert!(!r.exists());
}
