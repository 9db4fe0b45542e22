//! Ground truth against independent geometry, and the rendered images
//! against the truth.

use std::path::Path;

use genscan_acquire::{Axis, FrameRole, GrayCodeLayout};
use genscan_calibration::file::read_calibration;
use genscan_datasets::render::StickSweep;
use genscan_datasets::{presets, render_kind, Kind, Truth, World};
use nalgebra::{Point2, Point3, Vector3};

fn load(path: &Path) -> Vec<f32> {
    genscan_acquire::load_frame(path).unwrap().data
}

#[test]
fn plane_and_sphere_depth_equal_the_analytic_values() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = presets::scene("sphere-on-desk")
        .unwrap()
        .with_size(160, 120);
    scene.graycode.rows = false;
    render_kind(Kind::Graycode, &scene, dir.path()).unwrap();
    let truth = Truth::read(dir.path()).unwrap();
    let calib = read_calibration(&dir.path().join("rig.calib.json")).unwrap();
    let desk = calib.plane("desk").unwrap();
    let world = World::new(&scene).unwrap();
    let centre = world.cam_pose.apply(&Point3::new(0.0, 0.0, 60.0));
    let (mut n_desk, mut n_sphere) = (0, 0);
    let mut worst: f64 = 0.0;
    for v in 0..truth.height {
        for u in 0..truth.width {
            let ray = calib
                .camera
                .unproject(Point2::new(u as f64, v as f64))
                .unwrap();
            let id = truth.object(u, v);
            let expected = match id {
                1 => {
                    n_desk += 1;
                    desk.intersect_point(&Point3::origin(), &ray).unwrap().z
                }
                2 => {
                    // |s·d − c|² = r²: the nearer root.
                    n_sphere += 1;
                    let b = ray.dot(&centre.coords);
                    let c = centre.coords.norm_squared() - 60.0 * 60.0;
                    let s = b - (b * b - c).sqrt();
                    (ray * s).z
                }
                _ => continue,
            };
            let d = truth.depth[(v * truth.width + u) as usize] as f64;
            worst = worst.max(((d - expected) / expected).abs());
        }
    }
    assert!(n_desk > 5000 && n_sphere > 500, "{n_desk} {n_sphere}");
    assert!(worst <= 1e-6, "worst relative depth error {worst:e}");
}

#[test]
fn projector_truth_is_the_projection_and_the_images_show_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = presets::scene("sphere-on-desk")
        .unwrap()
        .with_size(160, 120);
    scene.graycode.rows = false;
    render_kind(Kind::Graycode, &scene, dir.path()).unwrap();
    let truth = Truth::read(dir.path()).unwrap();
    let calib = read_calibration(&dir.path().join("rig.calib.json")).unwrap();
    let proj = calib.projector.unwrap();
    let mut worst: f64 = 0.0;
    let mut valid = Vec::new();
    for v in 0..truth.height {
        for u in 0..truth.width {
            if let Some([c, r]) = truth.projector(u, v) {
                let x = truth.point(u, v).unwrap();
                let p = proj.intrinsics.project(&proj.pose.apply(&x)).unwrap();
                worst = worst.max((p.x - c).abs()).max((p.y - r).abs());
                valid.push((u, v, c));
            }
        }
    }
    assert!(valid.len() > 8000, "{}", valid.len());
    assert!(
        worst < 2e-3,
        "worst projector coordinate error {worst:e} px"
    );
    // Every column bit: where the true column is clear of a stripe edge (the
    // pixel footprint spans ~2 projector columns here), the pattern frame is
    // brighter than its inverse exactly when the layout lights that column.
    let layout = GrayCodeLayout {
        rows: false,
        ..GrayCodeLayout::opencv(1280, 800)
    };
    let frames = layout.frames();
    let (mut checked, mut wrong) = (0, 0);
    for (i, role) in frames.iter().enumerate() {
        let FrameRole::Pattern {
            axis: Axis::Column,
            bit,
            inverse: false,
        } = *role
        else {
            continue;
        };
        let a = load(&dir.path().join(format!("graycode_{i:02}.png")));
        let b = load(&dir.path().join(format!("graycode_{:02}.png", i + 1)));
        for &(u, v, c) in &valid {
            let col = c.round() as u32;
            let lit = |x: f64| layout.is_lit(*role, (x.round().clamp(0.0, 1279.0)) as u32, 0);
            // The pixel's footprint in projector columns (from its
            // neighbours), which must all see the same surface, lit.
            let mut reach: f64 = 0.0;
            let mut edge = false;
            for dv in -1i32..=1 {
                for du in -1i32..=1 {
                    let (uu, vv) = (u as i32 + du, v as i32 + dv);
                    if uu < 0 || vv < 0 || uu >= truth.width as i32 || vv >= truth.height as i32 {
                        edge = true;
                        continue;
                    }
                    let (uu, vv) = (uu as u32, vv as u32);
                    match truth.projector(uu, vv) {
                        Some([cc, _]) if truth.object(uu, vv) == truth.object(u, v) => {
                            reach = reach.max((cc - c).abs())
                        }
                        _ => edge = true,
                    }
                }
            }
            // Blur (camera 0.4 px, projector 0.6 px) widens it further.
            let margin = (reach * 1.5 + 2.0).ceil() as i32;
            if edge || col >= 1280 || (-margin..=margin).any(|k| lit(c + k as f64) != lit(c)) {
                continue;
            }
            let k = (v * truth.width + u) as usize;
            checked += 1;
            if (a[k] > b[k]) != lit(c) {
                wrong += 1;
            }
        }
        let _ = bit;
    }
    assert!(checked > 10000, "{checked}");
    assert_eq!(
        wrong, 0,
        "{wrong} of {checked} bits disagree with the truth"
    );
}

#[test]
fn shadow_times_are_when_the_shadow_plane_passes_and_the_frames_show_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = presets::scene("desk-lamp-shadow")
        .unwrap()
        .with_size(160, 120);
    scene.stick.as_mut().unwrap().frames = 60;
    render_kind(Kind::Shadow, &scene, dir.path()).unwrap();
    let truth = Truth::read(dir.path()).unwrap();
    let world = World::new(&scene).unwrap();
    let sweep = StickSweep::from_spec(scene.stick.as_ref().unwrap());
    let lamp = world.lamp.as_ref().unwrap().position;
    let to_world = world.cam_pose.inverse();
    let (w, h) = (truth.width as usize, truth.height as usize);
    // Geometry: at t_enter and t_leave the stick's axis is one radius from
    // the plane through the lamp, the point and the axis direction (the
    // shadow edge plane passes the point); halfway it is in that plane.
    let mut worst: f64 = 0.0;
    let mut pixels = Vec::new();
    for v in 0..h as u32 {
        for u in 0..w as u32 {
            let Some([a, b]) = truth.shadow_times(u, v) else {
                continue;
            };
            let x = to_world.apply(&truth.point(u, v).unwrap());
            let n: Vector3<f64> = (x - lamp).cross(&sweep.axis).normalize();
            let dist = |t: f64| n.dot(&(sweep.centre(t) - lamp));
            worst = worst
                .max((dist(a).abs() - sweep.radius).abs())
                .max((dist(b).abs() - sweep.radius).abs())
                .max(dist(0.5 * (a + b)).abs());
            assert!(dist(a) * dist(b) < 0.0, "edges on opposite sides");
            pixels.push((u, v, a, b));
        }
    }
    assert!(pixels.len() > 8000, "{}", pixels.len());
    assert!(worst < 1e-3, "worst edge-plane distance error {worst:e} mm");
    // Images: the sub-frame time where each pixel's intensity falls through
    // (Imin + Imax)/2 is the true entering time.
    let n = 60;
    let mut series = vec![0f32; w * h * n];
    for f in 0..n {
        let img = load(&dir.path().join(format!("{:06}.png", f + 1)));
        for (k, &val) in img.iter().enumerate() {
            series[k * n + f] = val;
        }
    }
    let mut errs = Vec::new();
    for &(u, v, a, _) in &pixels {
        let k = v as usize * w + u as usize;
        if truth.object_id[k] != 1.0 {
            continue;
        }
        let s = &series[k * n..(k + 1) * n];
        let (lo, hi) = s
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
        if hi - lo < 0.15 {
            continue;
        }
        let mid = 0.5 * (lo + hi);
        if let Some(f) = (0..n - 1).find(|&f| s[f] >= mid && s[f + 1] < mid) {
            let t = f as f32 + (s[f] - mid) / (s[f] - s[f + 1]);
            errs.push((t as f64 - a).abs());
        }
    }
    errs.sort_by(f64::total_cmp);
    assert!(errs.len() > 5000, "{}", errs.len());
    let median = errs[errs.len() / 2];
    let p95 = errs[errs.len() * 95 / 100];
    assert!(
        median < 0.08 && p95 < 0.25,
        "median {median}, 95% {p95} frames"
    );
}

#[test]
fn checkerboard_corner_truth_is_the_projection_of_the_board_corners() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = presets::scene("checkerboard-12-views")
        .unwrap()
        .with_size(320, 240);
    scene.board.as_mut().unwrap().views = 3;
    render_kind(Kind::Checkerboard, &scene, dir.path()).unwrap();
    let calib = read_calibration(&dir.path().join("rig.calib.json")).unwrap();
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("truth.json")).unwrap())
            .unwrap();
    let views = truth["views"].as_array().unwrap();
    assert_eq!(views.len(), 3);
    assert_eq!(calib.views.len(), 3);
    let (cols, rows, sq) = (9, 6, 25.0);
    for (view, cv) in views.iter().zip(&calib.views) {
        let img = load(&dir.path().join(view["image"].as_str().unwrap()));
        let px = view["corners_px"].as_array().unwrap();
        assert_eq!(px.len(), cols * rows);
        for j in 0..rows {
            for i in 0..cols {
                let c = Point3::new(
                    (i as f64 - (cols as f64 - 1.0) / 2.0) * sq,
                    (j as f64 - (rows as f64 - 1.0) / 2.0) * sq,
                    0.0,
                );
                let p = calib.camera.project(&cv.pose.apply(&c)).unwrap();
                let t = &px[j * cols + i];
                let (tu, tv) = (t[0].as_f64().unwrap(), t[1].as_f64().unwrap());
                assert!((p.x - tu).abs() < 1e-9 && (p.y - tv).abs() < 1e-9);
                // The image around the corner: diagonal neighbours alike,
                // adjacent quadrants differ (a checkerboard X-junction).
                let probe = |du: f64, dv: f64| {
                    let x = (tu + du).round() as usize;
                    let y = (tv + dv).round() as usize;
                    img[y * 320 + x]
                };
                let d = 3.0;
                let (a, b, c2, e) = (probe(-d, -d), probe(d, -d), probe(d, d), probe(-d, d));
                assert!(
                    (a - c2).abs() < 0.2 && (b - e).abs() < 0.2,
                    "{a} {b} {c2} {e}"
                );
                assert!((a - b).abs() > 0.25, "corner contrast {a} vs {b}");
            }
        }
    }
}

#[test]
fn procam_corner_truth_is_the_projection_into_camera_and_projector() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = presets::scene("procam-board-5-views")
        .unwrap()
        .with_size(160, 120);
    scene.board.as_mut().unwrap().views = 2;
    scene.graycode.rows = false;
    let summary = render_kind(Kind::ProcamBoard, &scene, dir.path()).unwrap();
    assert_eq!(summary.captures.len(), 2);
    let calib = read_calibration(&dir.path().join("rig.calib.json")).unwrap();
    let proj = calib.projector.unwrap();
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("truth.json")).unwrap())
            .unwrap();
    for (view, cv) in truth["views"].as_array().unwrap().iter().zip(&calib.views) {
        let sub = dir.path().join(view["capture"].as_str().unwrap());
        assert!(sub.join("capture.toml").is_file() && sub.join("graycode_21.png").is_file());
        let pp = view["corners_projector_px"].as_array().unwrap();
        let t = Truth::read(&sub).unwrap();
        for (k, c) in pp.iter().enumerate() {
            let (i, j) = ((k % 9) as f64, (k / 9) as f64);
            let x = cv
                .pose
                .apply(&Point3::new((i - 4.0) * 30.0, (j - 3.0) * 30.0, 0.0));
            let p = proj.intrinsics.project(&proj.pose.apply(&x)).unwrap();
            assert!((p.x - c[0].as_f64().unwrap()).abs() < 1e-9);
            assert!((p.y - c[1].as_f64().unwrap()).abs() < 1e-9);
            // The capture's per-pixel truth agrees at the nearest pixel.
            let q = calib.camera.project(&x).unwrap();
            let (u, v) = (q.x.round() as u32, q.y.round() as u32);
            if let Some([col, _]) = t.projector(u, v) {
                assert!((col - p.x).abs() < 12.0, "{col} vs {}", p.x);
            }
        }
    }
}

#[test]
fn turntable_poses_carry_the_object_between_views() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = presets::scene("turntable-6").unwrap().with_size(96, 72);
    scene.graycode.rows = false;
    scene.turntable.as_mut().unwrap().views = 3;
    render_kind(Kind::Turntable, &scene, dir.path()).unwrap();
    let tt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("turntable.json")).unwrap())
            .unwrap();
    for view in tt["views"].as_array().unwrap() {
        let sub = dir.path().join(view["capture"].as_str().unwrap());
        let t = Truth::read(&sub).unwrap();
        let pose: genscan_calibration::Pose =
            serde_json::from_value(view["pose_cam_objects"][1].clone()).unwrap();
        let to0: genscan_calibration::Pose =
            serde_json::from_value(view["pose_view0_view"].clone()).unwrap();
        let first: genscan_calibration::Pose =
            serde_json::from_value(tt["first_view_object_poses"][1].clone()).unwrap();
        let (mut n, mut worst) = (0, 0.0f64);
        for v in 0..t.height {
            for u in 0..t.width {
                // Object id 3 is the sphere (desk 1, box 2).
                if t.object(u, v) != 3 {
                    continue;
                }
                let x = t.point(u, v).unwrap();
                n += 1;
                worst = worst.max(((x - Point3::from(pose.translation)).norm() - 25.0).abs());
                // Carried to view 0, the point lies on view 0's sphere.
                let x0 = to0.apply(&x);
                worst = worst.max(((x0 - Point3::from(first.translation)).norm() - 25.0).abs());
            }
        }
        assert!(n > 10, "{n}");
        assert!(worst < 1e-3, "{worst}");
    }
}

#[test]
fn pencil_shots_show_the_shadow_between_base_and_tip() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = presets::scene("pencil-8-shots")
        .unwrap()
        .with_size(320, 240);
    scene.pencil.as_mut().unwrap().shots = 3;
    render_kind(Kind::Pencil, &scene, dir.path()).unwrap();
    let text = std::fs::read_to_string(dir.path().join("pencil.toml")).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    assert_eq!(v["height"].as_float(), Some(80.0));
    let shots = v["shot"].as_array().unwrap();
    assert_eq!(shots.len(), 3);
    let calib = read_calibration(&dir.path().join("rig.calib.json")).unwrap();
    let lamp = calib.lamp.unwrap().position;
    let desk = calib.plane("desk").unwrap();
    for s in shots {
        let img = load(&dir.path().join(s["image"].as_str().unwrap()));
        let p = |k: &str| {
            let a = s[k].as_array().unwrap();
            Point2::new(a[0].as_float().unwrap(), a[1].as_float().unwrap())
        };
        let (base, tip) = (p("base"), p("tip"));
        // Geometry: the base and the shadow tip, on the desk, are collinear
        // (seen from above) with the lamp: the pencil's top lies on the line
        // lamp → shadow tip at height 80 above the base.
        let on_desk = |q: Point2<f64>| {
            let r = calib.camera.unproject(q).unwrap();
            desk.intersect_point(&Point3::origin(), &r).unwrap()
        };
        let (b3, t3) = (on_desk(base), on_desk(tip));
        let up = if desk.normal.dot(&(lamp - b3)) > 0.0 {
            desk.normal
        } else {
            -desk.normal
        };
        let top = b3 + up * 80.0;
        let dir = (t3 - lamp).normalize();
        let off = (top - lamp) - dir * (top - lamp).dot(&dir);
        assert!(
            off.norm() < 1e-4,
            "pencil top {} mm off the lamp–tip line",
            off.norm()
        );
        // Image: darker along the shadow than beside it.
        let at = |q: Point2<f64>| img[q.y.round() as usize * 320 + q.x.round() as usize];
        let d = tip - base;
        let nrm = nalgebra::Vector2::new(-d.y, d.x).normalize() * 12.0;
        let (mut inside, mut beside) = (0.0, 0.0);
        for k in 4..=7 {
            let q = base + d * (k as f64 / 10.0);
            inside += at(q);
            beside += 0.5 * (at(q + nrm) + at(q - nrm));
        }
        assert!(inside < beside * 0.6, "shadow {inside} vs beside {beside}");
    }
}
