//! A seeded sweep of random board views through the detector, photographed
//! the way a phone does it: tilts up to 60°, any in-plane turn, boards cut
//! by the image edge, barrel distortion, uneven light and vignetting,
//! slight defocus, sensor noise and JPEG (quality 85). A grid that is found
//! must be labelled right: every corner at its own true position.

use image::codecs::jpeg::JpegEncoder;
use image::DynamicImage;
use nalgebra::{Point2, Rotation3, Vector3};
use rayon::prelude::*;

use crate::camera_calib::tests::Noise;
use crate::camera_calib::BoardSpec;
use crate::checkerboard::tests::render_board_sampled;
use crate::checkerboard::{frame_to_gray8, CheckerboardDetector};
use crate::saddle::Plane;
use crate::{Camera, Distortion, Pose};
use genscan_acquire::frames::Frame;

fn camera() -> Camera {
    Camera::new(320, 240, 260.0, 260.0, 161.3, 118.2).with_distortion(Distortion {
        k1: -0.18,
        k2: 0.04,
        ..Default::default()
    })
}

/// A random pose: board centre somewhere around the optical axis (its edge
/// may leave the image), tilted up to 60° about a random in-plane axis.
fn random_pose(b: &BoardSpec, n: &mut Noise) -> Pose {
    let mut u = || 0.5 + 0.5 * (n.gauss() / 3.0).clamp(-1.0, 1.0);
    let tilt = 60f64.to_radians() * u();
    let axis_angle = std::f64::consts::TAU * u();
    let spin = std::f64::consts::TAU * u();
    let tilt_rot = Rotation3::new(Vector3::new(axis_angle.cos(), axis_angle.sin(), 0.0) * tilt);
    let rot = tilt_rot * Rotation3::new(Vector3::new(0.0, 0.0, spin));
    let dist = 300.0 + 250.0 * u();
    let centre = Vector3::new(
        (b.cols - 1) as f64 * b.square / 2.0,
        (b.rows - 1) as f64 * b.square / 2.0,
        0.0,
    );
    let shift = Vector3::new(1.2 * dist * (u() - 0.5), 0.9 * dist * (u() - 0.5), dist);
    Pose::new(*rot.matrix(), shift - rot * centre)
}

/// Uneven light, vignetting, defocus, noise, then JPEG at quality 85.
fn photograph(f: &Frame, n: &mut Noise) -> Frame {
    let (w, h) = (f.width as usize, f.height as usize);
    let blurred = Plane::from_frame(f).blur(0.5 + 0.3 * n.gauss().abs());
    let (gx, gy) = (0.5 * n.gauss(), 0.5 * n.gauss());
    let mut out = f.clone();
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = (x as f64 / w as f64 - 0.5, y as f64 / h as f64 - 0.5);
            let light = (0.75 + 0.25 * (gx * dx + gy * dy)).clamp(0.35, 1.0);
            let vignette = 1.0 - 0.8 * (dx * dx + dy * dy);
            let v = blurred.data[y * w + x] as f64 * light * vignette + 0.01 * n.gauss();
            out.data[y * w + x] = v.clamp(0.0, 1.0) as f32;
        }
    }
    let gray = frame_to_gray8(&out);
    let mut jpeg = Vec::new();
    JpegEncoder::new_with_quality(&mut jpeg, 85)
        .encode_image(&DynamicImage::ImageLuma8(gray))
        .unwrap();
    let back = image::load_from_memory_with_format(&jpeg, image::ImageFormat::Jpeg)
        .unwrap()
        .to_luma8();
    out.data = back.as_raw().iter().map(|&b| b as f32 / 255.0).collect();
    out
}

/// One view: (all corners visible, found, labelled right when found).
fn one(seed: u64) -> (bool, bool, bool) {
    let cam = camera();
    let b = BoardSpec::new(7, 6, 25.0).unwrap();
    let mut n = Noise::new(seed);
    let pose = random_pose(&b, &mut n);
    let truth: Vec<Option<Point2<f64>>> = b
        .object_points()
        .iter()
        .map(|p| cam.project(&pose.apply(p)).ok())
        .collect();
    let visible = truth
        .iter()
        .all(|t| t.is_some_and(|t| t.x > 3.0 && t.y > 3.0 && t.x < 316.0 && t.y < 236.0));
    let frame = photograph(&render_board_sampled(&cam, &pose, &b, 2), &mut n);
    match CheckerboardDetector::default().detect(&frame, &b, "sweep") {
        Err(_) => (visible, false, true),
        Ok(d) => {
            let truth: Vec<Point2<f64>> = truth.iter().map(|t| t.expect("found")).collect();
            // Labelled right: each corner nearer its own true corner than
            // any other (a wrong order or a shifted grid moves corners by
            // whole squares).
            let right = d.corners.iter().enumerate().all(|(i, c)| {
                let own = (c - truth[i]).norm();
                truth
                    .iter()
                    .enumerate()
                    .all(|(j, t)| j == i || (c - t).norm() > own)
            });
            let worst = d
                .corners
                .iter()
                .zip(&truth)
                .map(|(c, t)| (c - t).norm())
                .fold(0.0, f64::max);
            if worst > 1.0 {
                eprintln!("sweep view {seed}: worst corner {worst:.2} px off");
            }
            (visible, true, right)
        }
    }
}

#[test]
fn phone_like_views_are_found_and_never_mislabelled() {
    let runs: Vec<(u64, (bool, bool, bool))> = (0..200u64)
        .into_par_iter()
        .map(|s| (s, one(1000 + s)))
        .collect();
    let visible = runs.iter().filter(|r| r.1 .0).count();
    let found_visible = runs.iter().filter(|r| r.1 .0 && r.1 .1).count();
    let wrong: Vec<u64> = runs.iter().filter(|r| !r.1 .2).map(|r| r.0).collect();
    let missed: Vec<u64> = runs
        .iter()
        .filter(|r| r.1 .0 && !r.1 .1)
        .map(|r| r.0)
        .collect();
    eprintln!(
        "sweep: {visible} of 200 views fully visible, found in {found_visible}; missed {missed:?}; mislabelled {wrong:?}"
    );
    assert!(wrong.is_empty(), "mislabelled grids in views {wrong:?}");
    assert!(
        found_visible as f64 >= 0.95 * visible as f64,
        "found in {found_visible} of {visible} fully visible views; missed {missed:?}"
    );
    assert!(
        (100..200).contains(&visible),
        "the sweep should mostly show whole boards, some cut by the edge"
    );
}
