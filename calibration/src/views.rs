//! From image files to board observations: load each image, find the
//! board, keep what was found and list what was not.

use std::path::{Path, PathBuf};

use genscan_acquire::frames::load_frame;
use nalgebra::Point2;
use rayon::prelude::*;

use crate::camera_calib::{BoardSpec, ViewObservation};
use crate::checkerboard::CheckerboardDetector;
use crate::CalibError;

/// Boards found in a set of images.
#[derive(Debug, Clone)]
pub struct DetectedViews {
    /// Image size (of every view kept: the size most images share).
    pub size: (u32, u32),
    /// Views where the board was found, in input order.
    pub views: Vec<ViewObservation>,
    /// The image each view came from.
    pub paths: Vec<PathBuf>,
    /// Images skipped, with the reason.
    pub skipped: Vec<(PathBuf, SkipReason)>,
}

/// A short name for an image in reports: its file name, with the parent
/// folder when the file names alone would be ambiguous (capture_0/white.png).
pub fn view_name(p: &Path) -> String {
    let file = p
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    match p.parent().and_then(|d| d.file_name()) {
        Some(d) => format!("{}/{file}", d.to_string_lossy()),
        None => file,
    }
}

/// Why an image gave no view.
#[derive(Debug, Clone, PartialEq)]
pub enum SkipReason {
    /// The board was not found (the detector's message).
    NotFound(String),
    /// The image's size differs from the size most images share.
    OtherSize {
        size: (u32, u32),
        majority: (u32, u32),
    },
}

impl std::fmt::Display for SkipReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SkipReason::NotFound(why) => f.write_str(why),
            SkipReason::OtherSize { size, majority } => write!(
                f,
                "image is {}x{}, but the other images are {}x{} (one camera at one resolution is calibrated at a time)",
                size.0, size.1, majority.0, majority.1
            ),
        }
    }
}

/// Loads every image (in parallel, at most one per thread in memory), finds
/// the board and returns the views in input order. Images where the board
/// is not found, and images whose size differs from the size most images
/// share (ties: the first image's), are skipped and listed.
pub fn detect_views(
    paths: &[PathBuf],
    board: &BoardSpec,
    detector: &CheckerboardDetector,
) -> Result<DetectedViews, CalibError> {
    if paths.is_empty() {
        return Err(CalibError::Input("no images given".into()));
    }
    type One = Result<((u32, u32), Result<Vec<Point2<f64>>, String>), CalibError>;
    let results: Vec<One> = paths
        .par_iter()
        .map(|p| {
            let frame = load_frame(p).map_err(|e| CalibError::Image {
                path: p.clone(),
                message: e.to_string(),
            })?;
            let size = (frame.width, frame.height);
            let found = detector
                .detect(&frame, board, &p.display().to_string())
                .map(|d| d.corners)
                .map_err(|e| e.to_string());
            Ok((size, found))
        })
        .collect::<Vec<_>>();
    let results = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let size = majority_size(results.iter().map(|r| r.0));
    let mut out = DetectedViews {
        size,
        views: Vec::new(),
        paths: Vec::new(),
        skipped: Vec::new(),
    };
    for (p, (s, found)) in paths.iter().zip(results) {
        if s != size {
            out.skipped.push((
                p.clone(),
                SkipReason::OtherSize {
                    size: s,
                    majority: size,
                },
            ));
            continue;
        }
        match found {
            Ok(corners) => {
                out.views.push(ViewObservation {
                    name: view_name(p),
                    object_points: board.object_points(),
                    image_points: corners,
                });
                out.paths.push(p.clone());
            }
            Err(why) => out.skipped.push((p.clone(), SkipReason::NotFound(why))),
        }
    }
    Ok(out)
}

/// The most common size; on a tie the one seen first.
fn majority_size(sizes: impl Iterator<Item = (u32, u32)>) -> (u32, u32) {
    let mut counts: Vec<((u32, u32), usize)> = Vec::new();
    for s in sizes {
        match counts.iter_mut().find(|c| c.0 == s) {
            Some(c) => c.1 += 1,
            None => counts.push((s, 1)),
        }
    }
    // max_by_key keeps the last maximum; reversing keeps the first seen.
    counts
        .iter()
        .rev()
        .max_by_key(|c| c.1)
        .map(|c| c.0)
        .unwrap_or((0, 0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera_calib::CameraCalibrator;

    fn lowres() -> Vec<PathBuf> {
        let d = crate::shared_data("shadow-two-plane-lowres/calib");
        (1..=10).map(|i| d.join(format!("{i:06}.jpg"))).collect()
    }

    /// The ten real views agree with Bouguet's toolbox result in the
    /// dataset's README within its stated (3σ) uncertainty:
    /// fc = (1029.09, 1028.77) ± (17.07, 18.26), cc = (287.37, 204.93) ± (27.41, 22.81).
    #[test]
    #[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
    fn real_lowres_views_match_bouguet() {
        let paths = lowres();
        let board = BoardSpec::new(8, 6, 30.0).unwrap();
        let v = detect_views(&paths, &board, &CheckerboardDetector::default()).unwrap();
        assert_eq!(v.views.len(), 10, "skipped: {:?}", v.skipped);
        assert_eq!(v.size, (512, 384));
        // Bouguet's run estimated k1 k2 p1 p2 with k3 fixed at 0.
        let cal = CameraCalibrator {
            fix_k3: true,
            ..Default::default()
        };
        let r = cal.calibrate(&v.views, v.size).unwrap();
        let c = r.camera;
        eprintln!(
            "lowres: rms {:.4} fc ({:.2}, {:.2}) ± ({:.2}, {:.2}) cc ({:.2}, {:.2}) ± ({:.2}, {:.2}) kc {:?}",
            r.rms, c.fx, c.fy, r.std.fx, r.std.fy, c.cx, c.cy, r.std.cx, r.std.cy, c.distortion
        );
        assert!((c.fx - 1029.09).abs() < 17.07, "fx {}", c.fx);
        assert!((c.fy - 1028.77).abs() < 18.26, "fy {}", c.fy);
        assert!((c.cx - 287.37).abs() < 27.41, "cx {}", c.cx);
        assert!((c.cy - 204.93).abs() < 22.81, "cy {}", c.cy);
        // Bouguet's pixel error std ≈ (0.087, 0.080) px, i.e. RMS ≈ 0.12 px.
        assert!(r.rms < 0.2, "rms {}", r.rms);
    }

    #[test]
    #[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
    fn missing_board_and_other_sizes_are_skipped() {
        let mut paths = lowres();
        let board = BoardSpec::new(8, 6, 30.0).unwrap();
        // A frame of the shadow sweep has no board.
        let sweep = paths[0].parent().unwrap().join("../frames/000100.jpg");
        paths.truncate(3);
        paths.push(sweep.clone());
        let v = detect_views(&paths, &board, &CheckerboardDetector::default()).unwrap();
        assert_eq!(v.views.len(), 3);
        assert_eq!(v.skipped.len(), 1);
        let why = v.skipped[0].1.to_string();
        assert!(
            why.contains("000100.jpg") && why.contains("8x6"),
            "{:?}",
            v.skipped
        );
        // An image of another size is skipped and named, not a refusal.
        let other = crate::shared_data("procam-chessboard/capture_0/graycode_40.png");
        paths.insert(1, other.clone());
        let v = detect_views(&paths, &board, &CheckerboardDetector::default()).unwrap();
        assert_eq!(v.size, (512, 384));
        assert_eq!(v.views.len(), 3);
        assert_eq!(v.skipped[0].0, other);
        let why = v.skipped[0].1.to_string();
        assert!(
            why.contains("1280x1024") && why.contains("512x384"),
            "{why}"
        );
    }

    #[test]
    fn majority_size_prefers_the_most_common_then_the_first() {
        let s = |v: &[(u32, u32)]| majority_size(v.iter().copied());
        assert_eq!(s(&[(1, 1), (2, 2), (2, 2)]), (2, 2));
        assert_eq!(s(&[(1, 1), (2, 2)]), (1, 1));
        assert_eq!(s(&[(3, 3), (1, 1), (1, 1), (3, 3)]), (3, 3));
    }
}
