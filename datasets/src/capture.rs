//! Capture folders written exactly as real ones are read: images, the
//! manifest (`capture.toml`, via genscan-acquire), the true calibration
//! (`rig.calib.json`, via genscan-calibration), and the ground truth
//! (`truth.exr`, `truth.json`), with PNG previews in `preview/`.

use std::path::{Path, PathBuf};

use genscan_acquire::capture::write_manifest;
use genscan_acquire::manifest::{
    CaptureManifest, GrayCodeManifest, PixelBox, ShadowManifest, MANIFEST_FORMAT, MANIFEST_VERSION,
};
use genscan_acquire::{CaptureKind, FrameRole, GrayCodeLayout};
use genscan_calibration::{Calibration, CalibrationView, Pose};
use nalgebra::{Point3, Rotation3, Vector3};
use rand::{RngExt, SeedableRng};
use serde_json::json;

use crate::preview::{write_false_colour, write_grey_preview};
use crate::render::{compute_truth, render_graycode, render_shadow, render_still, StickSweep};
use crate::scene::Scene;
use crate::sensor::{mix64, Sensor};
use crate::shape::{CylinderShape, PlaneShape};
use crate::texture::Texture;
use crate::truth::{write_json, Truth, TRUTH_EXR, TRUTH_JSON};
use crate::world::{Object, World};
use crate::DatasetError;

/// The calibration file's name in every capture folder.
pub const RIG_CALIB: &str = "rig.calib.json";
/// The pencil-shot description's name.
pub const PENCIL_FILE: &str = "pencil.toml";

/// What a render wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSummary {
    pub dir: PathBuf,
    /// Capture folders written (the folder itself, or one per view).
    pub captures: Vec<PathBuf>,
    /// Images written in all.
    pub images: usize,
}

fn make_dir(dir: &Path) -> Result<(), DatasetError> {
    std::fs::create_dir_all(dir).map_err(DatasetError::io(dir))
}

fn pose_json(p: &Pose) -> serde_json::Value {
    serde_json::to_value(p).unwrap_or_default()
}

/// Objects with ids, names, kinds, parameters and poses (world and camera).
fn objects_json(world: &World) -> serde_json::Value {
    world
        .objects
        .iter()
        .map(|o| {
            json!({
                "id": o.id,
                "name": o.name,
                "kind": o.kind,
                "params": o.params,
                "albedo": o.albedo,
                "texture": o.texture,
                "pose_world_object": pose_json(&o.pose),
                "pose_cam_object": pose_json(&world.cam_pose.compose(&o.pose)),
            })
        })
        .collect()
}

fn truth_json(
    world: &World,
    scene: &Scene,
    kind: &str,
    extra: serde_json::Value,
) -> serde_json::Value {
    let mut v = json!({
        "format": "genscan-truth",
        "version": 1,
        "unit": "mm",
        "kind": kind,
        "frames": "camera frame as OpenCV; pose_a_b maps frame b into frame a",
        "pose_cam_world": pose_json(&world.cam_pose),
        "objects": objects_json(world),
        "lamp_in_camera": world.lamp.as_ref().map(|l| {
            let p = world.cam_pose.apply(&l.position);
            json!({"position": [p.x, p.y, p.z], "radius": l.radius})
        }),
        "projector_pose_proj_cam": world.projector.as_ref().map(|p| pose_json(&p.pose.compose(&world.cam_pose.inverse()))),
        "scene": scene,
    });
    if let (Some(m), serde_json::Value::Object(e)) = (v.as_object_mut(), extra) {
        m.extend(e);
    }
    v
}

fn write_calib(dir: &Path, calib: &Calibration) -> Result<(), DatasetError> {
    genscan_calibration::file::write_calibration(&dir.join(RIG_CALIB), calib)?;
    Ok(())
}

fn write_truth_previews(dir: &Path, truth: &Truth) -> Result<(), DatasetError> {
    let pv = dir.join("preview");
    make_dir(&pv)?;
    write_false_colour(
        &pv.join("depth.png"),
        truth.width,
        truth.height,
        &truth.depth,
    )
}

/// Image names for n frames: `{prefix}00.{ext}` … with at least two digits.
fn names(prefix: &str, n: usize, first: usize, min_digits: usize, ext: &str) -> Vec<String> {
    let digits = ((n + first).max(1) as f64).log10().floor() as usize + 1;
    let digits = digits.max(min_digits);
    (0..n)
        .map(|i| format!("{prefix}{:0digits$}.{ext}", i + first))
        .collect()
}

/// The Gray-code layout a scene asks for.
pub fn graycode_layout(scene: &Scene) -> Result<GrayCodeLayout, DatasetError> {
    let p = scene.projector.as_ref().ok_or(DatasetError::Missing {
        renderer: "Gray-code",
        what: "a [projector]",
    })?;
    let g = scene.graycode;
    let layout = GrayCodeLayout {
        projector_width: p.size[0],
        projector_height: p.size[1],
        order: g.order,
        rows: g.rows,
        white_black: g.white_black,
        centred: g.centred,
        bits: g.bits.map_or([None, None], |b| [Some(b[0]), Some(b[1])]),
        bit_order: g.bit_order,
        code: g.code,
        inverses: g.inverses,
    };
    layout.validate()?;
    Ok(layout)
}

/// Renders one Gray-code capture of `world` into `dir` (images
/// `graycode_00.png` … in layout order, manifest, calibration, truth,
/// previews) and returns its truth.
pub fn write_graycode_folder(
    world: &World,
    scene: &Scene,
    sensor: &Sensor,
    dir: &Path,
    extra: serde_json::Value,
) -> Result<Truth, DatasetError> {
    make_dir(dir)?;
    let layout = graycode_layout(scene)?;
    let roles = layout.frames();
    let files = names("graycode_", roles.len(), 0, 2, sensor.frame_extension());
    let (w, h, bits) = (sensor.width, sensor.height, sensor.bit_depth);
    let mut preview: Option<Vec<u16>> = None;
    render_graycode(
        world,
        sensor,
        scene.camera.supersampling,
        &layout,
        |i, role, values| {
            sensor.write_frame(&dir.join(&files[i]), &values)?;
            // The white frame if there is one, else the first pattern.
            if role == FrameRole::White || preview.is_none() {
                preview = Some(values);
            }
            Ok(())
        },
    )?;
    let manifest = CaptureManifest {
        format: MANIFEST_FORMAT.into(),
        version: MANIFEST_VERSION,
        kind: CaptureKind::Graycode,
        graycode: Some(GrayCodeManifest {
            files: files.iter().map(PathBuf::from).collect(),
            ..GrayCodeManifest::from_layout(&layout)
        }),
        shadow: None,
    };
    write_manifest(&dir.join("capture.toml"), &manifest)?;
    write_calib(dir, &world.calibration(true))?;
    let truth = compute_truth(world, None);
    truth.write_exr(&dir.join(TRUTH_EXR))?;
    let mut extra = extra;
    if let serde_json::Value::Object(m) = &mut extra {
        m.insert(
            "layout".into(),
            serde_json::to_value(layout).unwrap_or_default(),
        );
    }
    write_json(
        &dir.join(TRUTH_JSON),
        &truth_json(world, scene, "graycode", extra),
    )?;
    write_truth_previews(dir, &truth)?;
    let pv = dir.join("preview");
    if let Some(v) = preview {
        write_grey_preview(&pv.join("white.png"), w, h, bits, &v)?;
    }
    write_false_colour(&pv.join("proj_col.png"), w, h, &truth.proj_col)?;
    Ok(truth)
}

/// `genscan synth graycode`: one Gray-code capture.
pub fn render_graycode_capture(scene: &Scene, dir: &Path) -> Result<RenderSummary, DatasetError> {
    let world = World::new(scene)?;
    let sensor = Sensor::from_spec(&scene.camera, scene.seed);
    write_graycode_folder(&world, scene, &sensor, dir, json!({}))?;
    Ok(RenderSummary {
        dir: dir.to_path_buf(),
        captures: vec![dir.to_path_buf()],
        images: graycode_layout(scene)?.frames().len(),
    })
}

/// Finds an object-free band of rows on one plane where the shadow passes:
/// the first band (from the top, or from the bottom) whose longest run of
/// clean columns spans at least a quarter of the image.
fn clean_box(truth: &Truth, object_id: u32, from_top: bool) -> Option<PixelBox> {
    let (w, h) = (truth.width as usize, truth.height as usize);
    // Two pixels from the border, where blur and distortion are kindest.
    let m = 2usize;
    if w < 4 * m || h < 4 * m + 4 {
        return None;
    }
    let band = (h / 12).max(4).min(h - 2 * m);
    let clean = |x: usize, y: usize| {
        let i = y * w + x;
        x >= m
            && x < w - m
            && truth.object_id[i] as u32 == object_id
            && truth.shadow_enter[i].is_finite()
            && truth.albedo[i] >= 0.3
    };
    let starts: Vec<usize> = if from_top {
        (m..=h - band - m).collect()
    } else {
        (m..=h - band - m).rev().collect()
    };
    for y0 in starts {
        let (mut best, mut run_start, mut best_start) = (0usize, 0usize, 0usize);
        let mut run = 0usize;
        for x in 0..w {
            if (y0..y0 + band).all(|y| clean(x, y)) {
                if run == 0 {
                    run_start = x;
                }
                run += 1;
                if run > best {
                    best = run;
                    best_start = run_start;
                }
            } else {
                run = 0;
            }
        }
        if best >= w / 4 && best >= 2 {
            return Some(PixelBox {
                x0: best_start as u32,
                y0: y0 as u32,
                x1: (best_start + best - 1) as u32,
                y1: (y0 + band - 1) as u32,
            });
        }
    }
    None
}

/// `genscan synth shadow`: a shadow sweep. With a wall the capture is the
/// two-plane configuration (regions on desk and wall, no lamp in the
/// calibration); without, desk + lamp (two regions on the desk, the lamp in
/// the calibration).
pub fn render_shadow_capture(scene: &Scene, dir: &Path) -> Result<RenderSummary, DatasetError> {
    let world = World::new(scene)?;
    let stick = scene.stick.as_ref().ok_or(DatasetError::Missing {
        renderer: "shadow",
        what: "a [stick]",
    })?;
    let desk = world.desk.ok_or(DatasetError::Missing {
        renderer: "shadow",
        what: "a [desk]",
    })?;
    let sweep = StickSweep::from_spec(stick);
    let sensor = Sensor::from_spec(&scene.camera, scene.seed);
    make_dir(dir)?;
    let truth = compute_truth(&world, Some(&sweep));
    // Object-free boxes placed with the truth masks, for scoring only (in
    // truth.json): the manifest gives no regions, so triangulation chooses
    // them from the images as it must for a real capture.
    let desk_id = world.objects[desk].id;
    let boxes: Vec<(&str, &str, Option<PixelBox>)> = match world.wall {
        Some(wall) => vec![
            (
                "wall",
                "wall",
                clean_box(&truth, world.objects[wall].id, true),
            ),
            ("desk", "desk", clean_box(&truth, desk_id, false)),
        ],
        None => {
            let top = clean_box(&truth, desk_id, true);
            let bottom =
                clean_box(&truth, desk_id, false).filter(|b| top.is_none_or(|t| b.y0 > t.y1));
            vec![("desk-top", "desk", top), ("desk-bottom", "desk", bottom)]
        }
    };
    let reference_boxes: Vec<serde_json::Value> = boxes
        .iter()
        .filter_map(|(name, plane, b)| {
            b.map(|b| json!({"name": name, "plane": plane, "x0": b.x0, "y0": b.y0, "x1": b.x1, "y1": b.y1}))
        })
        .collect();
    let n = stick.frames as usize;
    let files = names("", n, 1, 6, sensor.frame_extension());
    let (w, h, bits) = (sensor.width, sensor.height, sensor.bit_depth);
    let pv = dir.join("preview");
    make_dir(&pv)?;
    render_shadow(
        &world,
        &sensor,
        scene.camera.supersampling,
        &sweep,
        |i, values| {
            sensor.write_frame(&dir.join(&files[i]), &values)?;
            if i == n / 2 {
                write_grey_preview(&pv.join("middle.png"), w, h, bits, &values)?;
            }
            Ok(())
        },
    )?;
    let manifest = CaptureManifest {
        format: MANIFEST_FORMAT.into(),
        version: MANIFEST_VERSION,
        kind: CaptureKind::Shadow,
        graycode: None,
        shadow: Some(ShadowManifest {
            files: files.iter().map(PathBuf::from).collect(),
            frames: None,
            regions: Vec::new(),
            contrast_threshold: Some(0.08),
            clip: None,
            clip_frame: None,
            max_enter_leave_distance: None,
            fiducials: None,
        }),
    };
    write_manifest(&dir.join("capture.toml"), &manifest)?;
    write_calib(dir, &world.calibration(world.wall.is_none()))?;
    truth.write_exr(&dir.join(TRUTH_EXR))?;
    let to_cam = |p: Point3<f64>| {
        let c = world.cam_pose.apply(&p);
        [c.x, c.y, c.z]
    };
    let axis_c = world.cam_pose.apply_vector(&sweep.axis);
    let axis_end = world.cam_pose.apply_vector(&sweep.axis_at(n as f64 - 1.0));
    let extra = json!({
        "time_unit": "frame index, 0-based into the manifest's files; frame i is exposed over [i - e/2, i + e/2]",
        "stick": {
            "radius": sweep.radius,
            "length": 2.0 * sweep.half_length,
            "axis_in_camera": [axis_c.x, axis_c.y, axis_c.z],
            "axis_at_last_frame_in_camera": [axis_end.x, axis_end.y, axis_end.z],
            "centre_at_first_frame_in_camera": to_cam(sweep.centre(0.0)),
            "centre_at_last_frame_in_camera": to_cam(sweep.centre(n as f64 - 1.0)),
            "exposure": sweep.exposure,
        },
        "shadow_times": "lamp centre; enter/leave = the stick's near/far tangent plane through the lamp centre passes the point",
        "reference_boxes": reference_boxes,
    });
    write_json(
        &dir.join(TRUTH_JSON),
        &truth_json(&world, scene, "shadow", extra),
    )?;
    write_truth_previews(dir, &truth)?;
    write_false_colour(&pv.join("shadow_enter.png"), w, h, &truth.shadow_enter)?;
    Ok(RenderSummary {
        dir: dir.to_path_buf(),
        captures: vec![dir.to_path_buf()],
        images: n,
    })
}

/// The board as an object: a plane with a printed board texture and a
/// white margin of one square around the squares.
fn board_object(corners: [u32; 2], square: f64, pose: Pose) -> Object {
    let size = [
        (corners[0] as f64 + 3.0) * square,
        (corners[1] as f64 + 3.0) * square,
    ];
    let tex = Texture::Board {
        corners,
        square,
        dark: 0.05,
        light: 0.85,
    };
    Object::new(
        "board",
        std::sync::Arc::new(PlaneShape {
            half: [size[0] / 2.0, size[1] / 2.0],
        }),
        pose,
        0.85,
        Some(tex),
    )
    .with_params(json!({"kind": "board", "corners": corners, "square": square, "size": size}))
}

/// Draws seeded board poses (`T_cam_board`) with every corner inside the
/// camera image (and the projector's, when `projector` is set).
fn board_poses(
    scene: &Scene,
    world: &World,
    need_projector: bool,
) -> Result<Vec<Pose>, DatasetError> {
    let b = scene.board.as_ref().ok_or(DatasetError::Missing {
        renderer: "board",
        what: "a [board]",
    })?;
    let tex = Texture::Board {
        corners: b.corners,
        square: b.square,
        dark: 0.0,
        light: 1.0,
    };
    let corners = tex.board_corners().unwrap_or_default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(mix64(scene.seed ^ 0xB0A4D));
    let cam = &world.camera;
    let (w, h) = (cam.width as f64, cam.height as f64);
    let inside = |m: &genscan_calibration::Camera, p: &Point3<f64>, margin: f64| match m.project(p)
    {
        Ok(px) => {
            px.x >= margin
                && px.y >= margin
                && px.x <= m.width as f64 - 1.0 - margin
                && px.y <= m.height as f64 - 1.0 - margin
        }
        Err(_) => false,
    };
    // One seeded draw: a pose whose board and corners are all in view, or
    // None when the draw misses.
    let draw = |rng: &mut rand_chacha::ChaCha8Rng| -> Option<Pose> {
        let tilt = rng.random_range(0.0..=b.max_tilt_deg).to_radians();
        let dir = rng.random_range(0.0..std::f64::consts::TAU);
        let spin = rng.random_range(-15f64..15.0).to_radians();
        let dist = rng.random_range(b.distance[0]..=b.distance[1]);
        let (lo, hi) = (0.5 - b.centre_spread / 2.0, 0.5 + b.centre_spread / 2.0);
        let (u, v) = (
            rng.random_range(lo * w..hi * w),
            rng.random_range(lo * h..hi * h),
        );
        let Ok(ray) = cam.unproject(nalgebra::Point2::new(u, v)) else {
            return None;
        };
        let centre = ray * (dist / ray.z);
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), spin)
            * Rotation3::new(Vector3::new(dir.cos(), dir.sin(), 0.0) * tilt);
        let pose = Pose::new(*r.matrix(), centre);
        // The whole board, white margin included, must be in the camera's
        // view: corner detectors need the quiet zone around the squares.
        let half = [
            (b.corners[0] as f64 + 3.0) * b.square / 2.0,
            (b.corners[1] as f64 + 3.0) * b.square / 2.0,
        ];
        let outline_in = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .iter()
            .all(|(sx, sy)| {
                inside(
                    cam,
                    &pose.apply(&Point3::new(sx * half[0], sy * half[1], 0.0)),
                    1.0,
                )
            });
        let all_in = outline_in
            && corners.iter().all(|c| {
                let p = pose.apply(&Point3::new(c[0], c[1], 0.0));
                inside(cam, &p, b.margin_px)
                    && (!need_projector
                        || world.projector.as_ref().is_some_and(|pr| {
                            let pw = world.cam_pose.inverse().apply(&p);
                            inside(&pr.model, &pr.pose.apply(&pw), b.margin_px)
                        }))
            });
        all_in.then_some(pose)
    };
    let mut poses = Vec::new();
    let tries = 20_000;
    if b.coverage_candidates == 0 {
        for _ in 0..tries {
            if poses.len() == b.views as usize {
                break;
            }
            if let Some(pose) = draw(&mut rng) {
                poses.push(pose);
            }
        }
    } else {
        // Greedy coverage, as a user is told to calibrate: of several
        // candidate poses keep the one whose corners best fill the parts of
        // the image no earlier view reached (least sum of squared distances
        // from a probe grid to its nearest corner).
        let (sx, sy) = ((w - 1.0) / 16.0, (h - 1.0) / 12.0);
        let probes: Vec<nalgebra::Point2<f64>> = (0..=12)
            .flat_map(|j| {
                (0..=16).map(move |i| nalgebra::Point2::new(i as f64 * sx, j as f64 * sy))
            })
            .collect();
        let mut near = vec![f64::INFINITY; probes.len()];
        let mut left = tries.max(20 * b.views as usize * b.coverage_candidates as usize);
        while poses.len() < b.views as usize && left > 0 {
            let mut best: Option<(f64, Pose, Vec<f64>)> = None;
            let mut got = 0;
            while got < b.coverage_candidates && left > 0 {
                left -= 1;
                let Some(pose) = draw(&mut rng) else {
                    continue;
                };
                got += 1;
                let px: Vec<nalgebra::Point2<f64>> = corners
                    .iter()
                    .filter_map(|c| cam.project(&pose.apply(&Point3::new(c[0], c[1], 0.0))).ok())
                    .collect();
                let nn: Vec<f64> = probes
                    .iter()
                    .zip(&near)
                    .map(|(q, &d)| px.iter().map(|p| (p - q).norm()).fold(d, f64::min))
                    .collect();
                let score: f64 = nn.iter().map(|d| d * d).sum();
                if best.as_ref().is_none_or(|(s, _, _)| score < *s) {
                    best = Some((score, pose, nn));
                }
            }
            if let Some((_, pose, nn)) = best {
                poses.push(pose);
                near = nn;
            }
        }
    }
    if poses.len() < b.views as usize {
        return Err(DatasetError::Placement {
            what: format!("{} board poses in view", b.views),
            tries,
            message: format!(
                "found only {}; bring board.distance closer to what the camera{} sees",
                poses.len(),
                if need_projector { " and projector" } else { "" }
            ),
        });
    }
    Ok(poses)
}

/// Board corners (board frame, z = 0).
fn board_corner_points(scene: &Scene) -> Vec<Point3<f64>> {
    let b = scene.board.as_ref().expect("checked by board_poses");
    Texture::Board {
        corners: b.corners,
        square: b.square,
        dark: 0.0,
        light: 1.0,
    }
    .board_corners()
    .unwrap_or_default()
    .into_iter()
    .map(|c| Point3::new(c[0], c[1], 0.0))
    .collect()
}

/// `genscan synth checkerboard`: views of a board at seeded random poses,
/// with the true corner pixels in truth.json and the poses in the
/// calibration.
pub fn render_checkerboard_views(scene: &Scene, dir: &Path) -> Result<RenderSummary, DatasetError> {
    let base = World::new(scene)?;
    let poses = board_poses(scene, &base, false)?;
    let b = scene.board.as_ref().expect("checked");
    make_dir(dir)?;
    let pv = dir.join("preview");
    make_dir(&pv)?;
    let files = names(
        "view_",
        poses.len(),
        0,
        2,
        Sensor::from_spec(&scene.camera, 0).frame_extension(),
    );
    let corners = board_corner_points(scene);
    let mut views = Vec::new();
    let mut calib = base.calibration(false);
    calib.planes.clear();
    for (i, pose_cb) in poses.iter().enumerate() {
        let mut world = base.clone();
        let t_world_board = world.cam_pose.inverse().compose(pose_cb);
        world.add(board_object(b.corners, b.square, t_world_board));
        let sensor = Sensor::from_spec(&scene.camera, mix64(scene.seed ^ (i as u64 + 1)));
        let values = render_still(&world, &sensor, scene.camera.supersampling, 0);
        sensor.write_frame(&dir.join(&files[i]), &values)?;
        if i == 0 {
            write_grey_preview(
                &pv.join("view_00.png"),
                sensor.width,
                sensor.height,
                sensor.bit_depth,
                &values,
            )?;
        }
        let px: Vec<[f64; 2]> = corners
            .iter()
            .map(|c| {
                let p = world
                    .camera
                    .project(&pose_cb.apply(c))
                    .expect("corners are in view");
                [p.x, p.y]
            })
            .collect();
        views.push(
            json!({"image": files[i], "pose_cam_board": pose_json(pose_cb), "corners_px": px}),
        );
        calib.views.push(CalibrationView {
            name: files[i].clone(),
            pose: *pose_cb,
            rms: Some(0.0),
        });
    }
    calib.rms = Some(0.0);
    write_calib(dir, &calib)?;
    let v = json!({
        "format": "genscan-truth",
        "version": 1,
        "unit": "mm",
        "kind": "checkerboard",
        "board": {"corners": b.corners, "square": b.square,
                  "corner_order": "row-major from the board's (-x, -y) corner; corner (i, j) at ((i - (cols-1)/2)·square, (j - (rows-1)/2)·square, 0)"},
        "camera": base.camera,
        "views": views,
        "scene": scene,
    });
    write_json(&dir.join(TRUTH_JSON), &v)?;
    Ok(RenderSummary {
        dir: dir.to_path_buf(),
        captures: vec![dir.to_path_buf()],
        images: poses.len(),
    })
}

/// `genscan synth procam-board`: per board pose a Gray-code capture
/// (`capture_0` …) of the board, with true camera and projector corner
/// coordinates in the top-level truth.json.
pub fn render_procam_board(scene: &Scene, dir: &Path) -> Result<RenderSummary, DatasetError> {
    let base = World::new(scene)?;
    let poses = board_poses(scene, &base, true)?;
    let b = scene.board.as_ref().expect("checked");
    make_dir(dir)?;
    let corners = board_corner_points(scene);
    let mut views = Vec::new();
    let mut captures = Vec::new();
    let mut calib = base.calibration(false);
    calib.planes.clear();
    let per_capture = graycode_layout(scene)?.frames().len();
    for (i, pose_cb) in poses.iter().enumerate() {
        let mut world = base.clone();
        let t_world_board = world.cam_pose.inverse().compose(pose_cb);
        world.add(board_object(b.corners, b.square, t_world_board));
        let sensor = Sensor::from_spec(&scene.camera, mix64(scene.seed ^ (i as u64 + 1)));
        let sub = dir.join(format!("capture_{i}"));
        let cam_px: Vec<[f64; 2]> = corners
            .iter()
            .map(|c| {
                let p = world.camera.project(&pose_cb.apply(c)).expect("in view");
                [p.x, p.y]
            })
            .collect();
        let proj = world.projector.as_ref().expect("checked by board_poses");
        let proj_px: Vec<[f64; 2]> = corners
            .iter()
            .map(|c| {
                let pw = t_world_board.apply(c);
                let p = proj.model.project(&proj.pose.apply(&pw)).expect("in view");
                [p.x, p.y]
            })
            .collect();
        let extra = json!({"board_pose_cam_board": pose_json(pose_cb), "corners_px": cam_px, "corners_projector_px": proj_px});
        write_graycode_folder(&world, scene, &sensor, &sub, extra)?;
        views.push(
            json!({"capture": format!("capture_{i}"), "pose_cam_board": pose_json(pose_cb),
                          "corners_px": cam_px, "corners_projector_px": proj_px}),
        );
        calib.views.push(CalibrationView {
            name: format!("capture_{i}"),
            pose: *pose_cb,
            rms: Some(0.0),
        });
        captures.push(sub);
    }
    write_calib(dir, &calib)?;
    let v = json!({
        "format": "genscan-truth",
        "version": 1,
        "unit": "mm",
        "kind": "procam-board",
        "board": {"corners": b.corners, "square": b.square},
        "views": views,
        "scene": scene,
    });
    write_json(&dir.join(TRUTH_JSON), &v)?;
    Ok(RenderSummary {
        dir: dir.to_path_buf(),
        images: captures.len() * per_capture,
        captures,
    })
}

/// `genscan synth pencil`: shots of a pencil standing on the desk, lit by
/// the lamp, with the true base and shadow-tip pixels in `pencil.toml`.
pub fn render_pencil_shots(scene: &Scene, dir: &Path) -> Result<RenderSummary, DatasetError> {
    let base = World::new(scene)?;
    let spec = scene.pencil.as_ref().ok_or(DatasetError::Missing {
        renderer: "pencil",
        what: "a [pencil]",
    })?;
    let lamp = base.lamp.as_ref().ok_or(DatasetError::Missing {
        renderer: "pencil",
        what: "a [lamp]",
    })?;
    if base.desk.is_none() {
        return Err(DatasetError::Missing {
            renderer: "pencil",
            what: "a [desk]",
        });
    }
    if lamp.position.z <= spec.height {
        return Err(DatasetError::invalid(
            "pencil.height",
            format!(
                "{} must be below the lamp (z = {})",
                spec.height, lamp.position.z
            ),
        ));
    }
    make_dir(dir)?;
    let pv = dir.join("preview");
    make_dir(&pv)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(mix64(scene.seed ^ 0x9E4C11));
    let files = names(
        "shot_",
        spec.shots as usize,
        0,
        2,
        Sensor::from_spec(&scene.camera, 0).frame_extension(),
    );
    let cam = &base.camera;
    let to_px = |p: &Point3<f64>| {
        cam.project(&base.cam_pose.apply(p)).ok().filter(|px| {
            px.x >= 2.0
                && px.y >= 2.0
                && px.x <= cam.width as f64 - 3.0
                && px.y <= cam.height as f64 - 3.0
        })
    };
    let mut toml_text = format!(
        "# Pencil shots for lamp calibration (Bouguet & Perona): a pencil of known\n\
         # height stands on the desk; base and tip are the true pixels of its foot\n\
         # and of its tip's shadow on the desk.\n\
         format = \"genscan-pencil\"\nversion = 1\nunit = \"mm\"\nheight = {:?}\n",
        spec.height
    );
    let mut shots = Vec::new();
    let tries = 10_000;
    let mut attempts = 0;
    while shots.len() < spec.shots as usize {
        attempts += 1;
        if attempts > tries {
            return Err(DatasetError::Placement {
                what: format!(
                    "{} pencil places with base and shadow tip in view",
                    spec.shots
                ),
                tries,
                message: "make pencil.area smaller or nearer the image centre".into(),
            });
        }
        let x = rng.random_range(spec.area[0]..=spec.area[2]);
        let y = rng.random_range(spec.area[1]..=spec.area[3]);
        let foot = Point3::new(x, y, 0.0);
        let tip = Point3::new(x, y, spec.height);
        let l = lamp.position;
        let shadow_tip = l + (tip - l) * (l.z / (l.z - tip.z));
        let (Some(bp), Some(tp)) = (to_px(&foot), to_px(&shadow_tip)) else {
            continue;
        };
        // The shadow tip must be visible: not hidden by the pencil itself.
        let mut world = base.clone();
        world.add(
            Object::new(
                "pencil",
                std::sync::Arc::new(CylinderShape {
                    radius: spec.radius,
                    height: spec.height,
                }),
                Pose::new(
                    nalgebra::Matrix3::identity(),
                    Vector3::new(x, y, spec.height / 2.0),
                ),
                0.8,
                None,
            )
            .with_params(json!({"kind": "cylinder", "radius": spec.radius, "height": spec.height})),
        );
        let seen = world
            .camera_ray(tp.x, tp.y)
            .and_then(|r| world.intersect(&r, f64::INFINITY))
            .is_some_and(|h| Some(h.object) == world.desk && (h.point - shadow_tip).norm() < 1.0);
        if !seen {
            continue;
        }
        let i = shots.len();
        let sensor = Sensor::from_spec(&scene.camera, mix64(scene.seed ^ (i as u64 + 1)));
        let values = render_still(&world, &sensor, scene.camera.supersampling, 0);
        sensor.write_frame(&dir.join(&files[i]), &values)?;
        if i == 0 {
            write_grey_preview(
                &pv.join("shot_00.png"),
                sensor.width,
                sensor.height,
                sensor.bit_depth,
                &values,
            )?;
        }
        toml_text.push_str(&format!(
            "\n[[shot]]\nimage = \"{}\"\nbase = [{:.9}, {:.9}]\ntip = [{:.9}, {:.9}]\n",
            files[i], bp.x, bp.y, tp.x, tp.y
        ));
        let c = |p: &Point3<f64>| {
            let q = base.cam_pose.apply(p);
            [q.x, q.y, q.z]
        };
        shots.push(json!({"image": files[i], "base_px": [bp.x, bp.y], "tip_px": [tp.x, tp.y],
                          "base_in_camera": c(&foot), "tip_in_camera": c(&tip), "shadow_tip_in_camera": c(&shadow_tip)}));
    }
    crate::sensor::write_atomic(&dir.join(PENCIL_FILE), toml_text.as_bytes())?;
    write_calib(dir, &base.calibration(true))?;
    let extra = json!({"pencil": {"height": spec.height, "radius": spec.radius}, "shots": shots});
    write_json(
        &dir.join(TRUTH_JSON),
        &truth_json(&base, scene, "pencil", extra),
    )?;
    Ok(RenderSummary {
        dir: dir.to_path_buf(),
        captures: vec![dir.to_path_buf()],
        images: shots.len(),
    })
}

/// `genscan synth turntable`: the objects rotated about the vertical axis
/// through the turntable centre by known angles, one Gray-code capture per
/// view (`view_00` …), poses in `turntable.json`.
pub fn render_turntable(scene: &Scene, dir: &Path) -> Result<RenderSummary, DatasetError> {
    let t = scene.turntable.as_ref().ok_or(DatasetError::Missing {
        renderer: "turntable",
        what: "a [turntable]",
    })?;
    make_dir(dir)?;
    let centre = Vector3::new(t.center[0], t.center[1], 0.0);
    let mut captures = Vec::new();
    let mut views = Vec::new();
    let per_capture = graycode_layout(scene)?.frames().len();
    let cam_pose = scene.camera.pose()?;
    let mut first_poses: Vec<Pose> = Vec::new();
    for i in 0..t.views as usize {
        let angle = (t.step_deg * i as f64).to_radians();
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), angle);
        let mut s = scene.clone();
        for o in &mut s.objects {
            let r0 = Rotation3::new(Vector3::from(o.rotation_deg).map(f64::to_radians));
            let r = rz * r0;
            o.rotation_deg = (r.scaled_axis().map(f64::to_degrees)).into();
            let p = centre + rz * (Vector3::from(o.position) - centre);
            o.position = p.into();
        }
        s.validate()?;
        let world = World::new(&s)?;
        let sensor = Sensor::from_spec(&s.camera, mix64(scene.seed ^ (i as u64 + 1)));
        let name = format!("view_{i:02}");
        let sub = dir.join(&name);
        // T_world_table(i): rotation by angle about the axis.
        let table = Pose::new(*rz.matrix(), centre - rz * centre);
        let cam_table = cam_pose.compose(&table);
        let object_poses: Vec<Pose> = s
            .objects
            .iter()
            .map(|o| cam_pose.compose(&o.pose()))
            .collect();
        if i == 0 {
            first_poses = object_poses.clone();
        }
        // Maps this view's camera-frame points onto view 0's.
        let to_first = cam_pose
            .compose(&table.inverse())
            .compose(&cam_pose.inverse());
        let extra = json!({"turntable": {"view": i, "angle_deg": t.step_deg * i as f64,
            "pose_cam_table": pose_json(&cam_table), "pose_view0_view": pose_json(&to_first)}});
        write_graycode_folder(&world, &s, &sensor, &sub, extra)?;
        views.push(json!({"capture": name, "angle_deg": t.step_deg * i as f64,
            "pose_cam_table": pose_json(&cam_table),
            "pose_view0_view": pose_json(&to_first),
            "pose_cam_objects": object_poses.iter().map(pose_json).collect::<Vec<_>>()}));
        captures.push(sub);
    }
    let axis_c = cam_pose.apply_vector(&Vector3::z());
    let point_c = cam_pose.apply(&Point3::from(centre));
    let v = json!({
        "format": "genscan-turntable",
        "version": 1,
        "unit": "mm",
        "axis_in_camera": {"point": [point_c.x, point_c.y, point_c.z], "direction": [axis_c.x, axis_c.y, axis_c.z]},
        "step_deg": t.step_deg,
        "views": views,
        "first_view_object_poses": first_poses.iter().map(pose_json).collect::<Vec<_>>(),
    });
    write_json(&dir.join("turntable.json"), &v)?;
    Ok(RenderSummary {
        dir: dir.to_path_buf(),
        images: captures.len() * per_capture,
        captures,
    })
}
