//! Board detection and camera calibration on phone-like photos
//! ([`genscan_datasets::board_photo`]) against their truth: over 200 seeded
//! views the board is found in at least 95 % of those where every corner
//! is visible, no grid is ever mislabelled, and calibrating from the views
//! found gives fx, fy within 0.3 % of the renderer's camera.

use genscan_calibration::camera_calib::{CameraCalibrator, OutlierRejection, ViewObservation};
use genscan_calibration::checkerboard::CheckerboardDetector;
use genscan_datasets::board_photo::{BoardPhoto, BoardPhotos};
use nalgebra::Point2;
use rayon::prelude::*;

/// A detection's verdict against the truth.
struct Outcome {
    seed: u64,
    visible: bool,
    /// The corners found, if any.
    found: Option<Vec<Point2<f64>>>,
    /// Every corner nearer its own true corner than any other (a wrong
    /// order or a grid shifted by a row moves corners by whole squares).
    labelled_right: bool,
}

fn judge(seed: u64, photo: &BoardPhoto, detector: &CheckerboardDetector) -> Outcome {
    let r = BoardPhotos::phone();
    let found = detector.detect(&photo.frame, &r.board, "photo").ok();
    // A corner outside the image cannot be right whatever its label.
    let (w, h) = (photo.frame.width as f64, photo.frame.height as f64);
    if found.is_some()
        && photo
            .corners
            .iter()
            .any(|c| c.is_none_or(|p| p.x < 0.0 || p.y < 0.0 || p.x > w - 1.0 || p.y > h - 1.0))
    {
        return Outcome {
            seed,
            visible: photo.fully_visible,
            found: found.map(|d| d.corners),
            labelled_right: false,
        };
    }
    let labelled_right = found.as_ref().is_none_or(|d| {
        let truth: Vec<Point2<f64>> = photo.corners.iter().map(|t| t.expect("found")).collect();
        d.corners.iter().enumerate().all(|(i, c)| {
            let own = (c - truth[i]).norm();
            truth
                .iter()
                .enumerate()
                .all(|(j, t)| j == i || (c - t).norm() > own)
        })
    });
    Outcome {
        seed,
        visible: photo.fully_visible,
        found: found.map(|d| d.corners),
        labelled_right,
    }
}

#[test]
fn phone_like_photos_are_found_never_mislabelled_and_calibrate_the_camera() {
    let renderer = BoardPhotos::phone();
    let detector = CheckerboardDetector::default();
    let runs: Vec<Outcome> = (0..200u64)
        .into_par_iter()
        .map(|s| judge(s, &renderer.random_view(1000 + s), &detector))
        .collect();
    let visible = runs.iter().filter(|r| r.visible).count();
    let found_visible = runs
        .iter()
        .filter(|r| r.visible && r.found.is_some())
        .count();
    let wrong: Vec<u64> = runs
        .iter()
        .filter(|r| !r.labelled_right)
        .map(|r| r.seed)
        .collect();
    let missed: Vec<u64> = runs
        .iter()
        .filter(|r| r.visible && r.found.is_none())
        .map(|r| r.seed)
        .collect();
    eprintln!(
        "{visible} of 200 views fully visible, found in {found_visible}; missed {missed:?}; mislabelled {wrong:?}"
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

    // Calibrate from the first 40 views found, as a user would from theirs.
    let views: Vec<ViewObservation> = runs
        .iter()
        .filter_map(|r| Some((r.seed, r.found.clone()?)))
        .take(40)
        .map(|(seed, corners)| ViewObservation {
            name: format!("view{seed}"),
            object_points: renderer.board.object_points(),
            image_points: corners,
        })
        .collect();
    let cal = CameraCalibrator {
        rejection: Some(OutlierRejection::default()),
        ..Default::default()
    };
    let size = (renderer.camera.width, renderer.camera.height);
    let r = cal.calibrate(&views, size).unwrap();
    let (c, t) = (r.camera, renderer.camera);
    eprintln!(
        "calibrated from {} views: rms {:.3} px, fx {:.2} ({:+.3} %), fy {:.2} ({:+.3} %), dropped {}",
        r.view_indices.len(),
        r.rms,
        c.fx,
        100.0 * (c.fx / t.fx - 1.0),
        c.fy,
        100.0 * (c.fy / t.fy - 1.0),
        r.dropped.len()
    );
    assert!((c.fx / t.fx - 1.0).abs() < 0.003, "fx {} vs {}", c.fx, t.fx);
    assert!((c.fy / t.fy - 1.0).abs() < 0.003, "fy {} vs {}", c.fy, t.fy);
}

/// Boards cut by the image edge: the outer squares run out of the image,
/// the inner corners stay in (4 px to a square from the edge). Found in
/// at least 95 % of the views whose inner corners are all visible; no
/// grid mislabelled; and never found where an inner corner is outside
/// the image (that would be a partial grid).
///
/// 120 views at 320×240 and 16 at 1280×960 (searched at half size first).
#[test]
fn boards_cut_by_the_image_edge_are_found_and_never_partial() {
    let (small, large) = (BoardPhotos::phone(), BoardPhotos::phone_1280());
    let detector = CheckerboardDetector::default();
    // (verdict, cut by the edge, an inner corner outside the image)
    let runs: Vec<(Outcome, bool, bool)> = (0..136u64)
        .into_par_iter()
        .map(|s| {
            let renderer = if s < 120 { &small } else { &large };
            let (w, h) = (renderer.camera.width as f64, renderer.camera.height as f64);
            let photo = renderer.edge_view(5000 + s);
            let outside = photo.corners.iter().any(|c| {
                c.is_none_or(|p| p.x < 0.0 || p.y < 0.0 || p.x > w - 1.0 || p.y > h - 1.0)
            });
            (judge(s, &photo, &detector), photo.cut_by_edge, outside)
        })
        .collect();
    let cut_visible: Vec<&Outcome> = runs
        .iter()
        .filter(|(r, cut, _)| r.visible && *cut)
        .map(|(r, _, _)| r)
        .collect();
    let found = cut_visible.iter().filter(|r| r.found.is_some()).count();
    let missed: Vec<u64> = cut_visible
        .iter()
        .filter(|r| r.found.is_none())
        .map(|r| r.seed)
        .collect();
    let wrong: Vec<u64> = runs
        .iter()
        .filter(|(r, _, _)| !r.labelled_right)
        .map(|(r, _, _)| r.seed)
        .collect();
    let partial: Vec<u64> = runs
        .iter()
        .filter(|(r, _, outside)| *outside && r.found.is_some())
        .map(|(r, _, _)| r.seed)
        .collect();
    eprintln!(
        "{} of 136 edge views cut by the edge with every inner corner visible, found in {found}; missed {missed:?}; mislabelled {wrong:?}; partial grids reported {partial:?}",
        cut_visible.len()
    );
    assert!(wrong.is_empty(), "mislabelled grids in views {wrong:?}");
    assert!(
        partial.is_empty(),
        "partial grids reported in views {partial:?}"
    );
    assert!(
        cut_visible.len() >= 100,
        "the sweep should mostly show boards cut by the edge with every inner corner in: {}",
        cut_visible.len()
    );
    assert!(
        found as f64 >= 0.95 * cut_visible.len() as f64,
        "found in {found} of {} cut views; missed {missed:?}",
        cut_visible.len()
    );
}

/// Same seed, same photo, whatever the thread count.
#[test]
fn photos_are_deterministic() {
    let r = BoardPhotos::phone();
    let a = r.random_view(7);
    let b = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| r.random_view(7));
    assert_eq!(a.frame.data, b.frame.data);
    assert_eq!(a.corners, b.corners);
}
