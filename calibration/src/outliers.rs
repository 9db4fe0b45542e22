//! Outlier rejection around the camera solve: solve, drop the corners and
//! views whose residuals lie far above the robust spread of all residuals
//! (median + k·σ, σ = 1.4826·MAD, the normal-consistent median absolute
//! deviation), solve again, until nothing more is dropped.
//!
//! A single misplaced corner (a detector that latched onto the wrong
//! saddle) shows as one large residual in an otherwise good view: it is
//! dropped alone. A mislabelled grid (wrong order, shifted by a row) cannot
//! be fitted by any pose, so many of its corners stand out: the whole view
//! goes. A view whose RMS alone stands out (blur, a bent board) goes last,
//! one at a time, since one bad view inflates every other view's error.

use crate::camera_calib::{CameraCalibration, CameraCalibrator, ViewObservation};
use crate::{CalibError, Camera, Pose};

/// Settings of the rejection loop.
#[derive(Debug, Clone, Copy)]
pub struct OutlierRejection {
    /// A corner is dropped when its residual exceeds median + `k`·σ of all
    /// corners' residual lengths...
    pub corner_sigmas: f64,
    /// ...and this many pixels (so near-exact data drops nothing).
    pub min_corner_px: f64,
    /// A view losing more than this share of its corners is dropped whole:
    /// its grid is mislabelled or its board badly bent.
    pub max_corner_share: f64,
    /// A view is dropped when its RMS exceeds median + `k`·σ of the view
    /// RMSs, twice the median, and `min_view_px`.
    pub view_sigmas: f64,
    pub min_view_px: f64,
    /// Solves at most this many times.
    pub max_rounds: usize,
}

impl Default for OutlierRejection {
    fn default() -> Self {
        Self {
            corner_sigmas: 6.0,
            min_corner_px: 0.5,
            max_corner_share: 0.1,
            view_sigmas: 6.0,
            min_view_px: 0.3,
            max_rounds: 8,
        }
    }
}

/// A corner or view the rejection left out.
#[derive(Debug, Clone, PartialEq)]
pub struct Dropped {
    /// Index of the view among those given, and its name.
    pub view: usize,
    pub name: String,
    /// The corner's index in the view's points; `None`: the whole view.
    pub corner: Option<usize>,
    /// The residual (corner: its length; view: its RMS) and the limit it
    /// exceeded, pixels.
    pub residual: f64,
    pub limit: f64,
    /// Why, in words.
    pub reason: String,
}

/// Median of a non-empty slice (sorted copy).
fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Median and normal-consistent robust σ (1.4826·MAD).
fn robust_spread(v: &[f64]) -> (f64, f64) {
    let m = median(v);
    let dev: Vec<f64> = v.iter().map(|x| (x - m).abs()).collect();
    (m, 1.4826 * median(&dev))
}

impl OutlierRejection {
    pub(crate) fn calibrate(
        &self,
        cal: &CameraCalibrator,
        views: &[ViewObservation],
        size: (u32, u32),
    ) -> Result<CameraCalibration, CalibError> {
        // Kept corner indices per view; `None` for a dropped view.
        let mut kept: Vec<Option<Vec<usize>>> = views
            .iter()
            .map(|v| Some((0..v.image_points.len()).collect()))
            .collect();
        let mut dropped = Vec::new();
        let mut suspect = vec![false; views.len()];
        // Each round starts from the last one's camera and the poses of
        // the views it keeps.
        let mut warm: Option<(Camera, Vec<(usize, Pose)>)> = None;
        for round in 0.. {
            let (subset, index) = subset(views, &kept);
            let start = warm.take().map(|(cam, poses)| {
                let kept_poses = poses
                    .into_iter()
                    .filter(|(v, _)| index.contains(v))
                    .map(|(_, p)| p)
                    .collect();
                (cam, kept_poses)
            });
            let mut r = cal.solve_from(&subset, size, start)?;
            let more = round + 1 < self.max_rounds
                && (self.drop_corners(&r, views, &index, &mut kept, &mut suspect, &mut dropped)
                    || self.drop_view(&r, views, &index, &mut kept, &mut dropped));
            if !more {
                r.view_indices = index;
                r.dropped = dropped;
                return Ok(r);
            }
            warm = Some((r.camera, index.iter().copied().zip(r.poses).collect()));
        }
        unreachable!("the loop returns")
    }

    /// Drops corners above the limit. A view with most of its corners
    /// above goes whole (no pose explains it: a mislabelled grid), and
    /// then nothing else this round, since it distorted every residual.
    /// A view with more than a few is first `suspect`: only its worst
    /// corner goes (one far-off corner drags the view's pose and so its
    /// other corners); if it still has too many after the next solve, the
    /// whole view goes. Whether anything was dropped.
    fn drop_corners(
        &self,
        r: &CameraCalibration,
        views: &[ViewObservation],
        index: &[usize],
        kept: &mut [Option<Vec<usize>>],
        suspect: &mut [bool],
        dropped: &mut Vec<Dropped>,
    ) -> bool {
        let all: Vec<f64> = r.residuals.iter().flatten().map(|e| e.norm()).collect();
        let (m, s) = robust_spread(&all);
        let limit = (m + self.corner_sigmas * s).max(self.min_corner_px);
        let bad: Vec<Vec<(usize, f64)>> = index
            .iter()
            .enumerate()
            .map(|(k, &v)| {
                let ids = kept[v].as_ref().expect("kept view");
                r.residuals[k]
                    .iter()
                    .zip(ids)
                    .map(|(e, &i)| (i, e.norm()))
                    .filter(|(_, e)| *e > limit)
                    .collect()
            })
            .collect();
        let shares: Vec<f64> = (0..index.len())
            .map(|k| bad[k].len() as f64 / views[index[k]].image_points.len() as f64)
            .collect();
        let share = |k: usize| shares[k];
        let whole: Vec<usize> = (0..index.len())
            .filter(|&k| share(k) > 0.5 || (share(k) > self.max_corner_share && suspect[index[k]]))
            .collect();
        if !whole.is_empty() && index.len() - whole.len() >= 3 {
            for k in whole {
                let v = index[k];
                dropped.push(Dropped {
                    view: v,
                    name: views[v].name.clone(),
                    corner: None,
                    residual: r.view_rms[k],
                    limit,
                    reason: format!(
                        "{} of its {} corners are more than {limit:.2} px off: a mislabelled grid or a bent board",
                        bad[k].len(),
                        views[v].image_points.len()
                    ),
                });
                kept[v] = None;
            }
            return true;
        }
        let mut any = false;
        for (k, mut bad) in bad.into_iter().enumerate() {
            let v = index[k];
            if bad.is_empty() {
                continue;
            }
            any = true;
            if share(k) > self.max_corner_share {
                suspect[v] = true;
                bad.sort_by(|a, b| b.1.total_cmp(&a.1));
                bad.truncate(1);
            }
            let ids = kept[v].as_mut().expect("kept view");
            for (i, e) in bad {
                ids.retain(|&j| j != i);
                dropped.push(Dropped {
                    view: v,
                    name: views[v].name.clone(),
                    corner: Some(i),
                    residual: e,
                    limit,
                    reason: format!(
                        "{e:.2} px off, above {limit:.2} px (median {m:.3} + {}σ, σ {s:.3})",
                        self.corner_sigmas
                    ),
                });
            }
        }
        any
    }

    /// Drops the worst view when its RMS is above the view limit.
    fn drop_view(
        &self,
        r: &CameraCalibration,
        views: &[ViewObservation],
        index: &[usize],
        kept: &mut [Option<Vec<usize>>],
        dropped: &mut Vec<Dropped>,
    ) -> bool {
        if index.len() <= 3 {
            return false;
        }
        let (m, s) = robust_spread(&r.view_rms);
        let limit = (m + self.view_sigmas * s)
            .max(2.0 * m)
            .max(self.min_view_px);
        let Some((k, rms)) = r
            .view_rms
            .iter()
            .copied()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(&b.1))
        else {
            return false;
        };
        if rms <= limit {
            return false;
        }
        let v = index[k];
        dropped.push(Dropped {
            view: v,
            name: views[v].name.clone(),
            corner: None,
            residual: rms,
            limit,
            reason: format!(
                "RMS {rms:.3} px, above {limit:.3} px (median view RMS {m:.3} + {}σ, σ {s:.3})",
                self.view_sigmas
            ),
        });
        kept[v] = None;
        true
    }
}

/// The views (and their input indices) still kept, with their kept corners.
fn subset(
    views: &[ViewObservation],
    kept: &[Option<Vec<usize>>],
) -> (Vec<ViewObservation>, Vec<usize>) {
    let mut out = Vec::new();
    let mut index = Vec::new();
    for (v, (view, ids)) in views.iter().zip(kept).enumerate() {
        let Some(ids) = ids else { continue };
        out.push(ViewObservation {
            name: view.name.clone(),
            object_points: ids.iter().map(|&i| view.object_points[i]).collect(),
            image_points: ids.iter().map(|&i| view.image_points[i]).collect(),
        });
        index.push(v);
    }
    (out, index)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera_calib::tests::{board_poses, synth_views, truth_camera};
    use crate::camera_calib::BoardSpec;

    fn robust() -> CameraCalibrator {
        CameraCalibrator {
            fix_k3: true,
            rejection: Some(OutlierRejection::default()),
            ..Default::default()
        }
    }

    #[test]
    fn clean_views_drop_nothing() {
        let truth = truth_camera();
        let board = BoardSpec::new(9, 6, 25.0).unwrap();
        let views = synth_views(&truth, &board, &board_poses(&board, 10), 0.1, 11);
        let r = robust().calibrate(&views, (640, 480)).unwrap();
        assert!(r.dropped.is_empty(), "{:?}", r.dropped);
        assert_eq!(r.view_indices, (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn a_wrong_corner_and_a_mislabelled_view_are_dropped() {
        let truth = truth_camera();
        let board = BoardSpec::new(9, 6, 25.0).unwrap();
        let mut views = synth_views(&truth, &board, &board_poses(&board, 10), 0.1, 12);
        // One corner latched 12 px off.
        views[2].image_points[17].x += 12.0;
        // One grid mislabelled: its fourth row shifted by a column (a
        // reflected or turned grid is no error: a pose fits it).
        let pts = views[6].image_points.clone();
        for c in 0..9 {
            let from = if c < 8 {
                pts[3 * 9 + c + 1]
            } else {
                pts[3 * 9 + 8]
            };
            views[6].image_points[3 * 9 + c] = from;
        }
        let r = robust().calibrate(&views, (640, 480)).unwrap();
        let corners: Vec<(usize, Option<usize>)> =
            r.dropped.iter().map(|d| (d.view, d.corner)).collect();
        assert_eq!(corners, vec![(6, None), (2, Some(17))], "{:?}", r.dropped);
        assert!(!r.view_indices.contains(&6));
        assert!(r.rms < 0.2, "rms {}", r.rms);
        assert!(
            (r.camera.fx / truth.fx - 1.0).abs() < 0.003,
            "fx {}",
            r.camera.fx
        );
    }

    #[test]
    fn robust_spread_of_known_values() {
        let (m, s) = robust_spread(&[1.0, 2.0, 3.0, 4.0, 100.0]);
        assert_eq!(m, 3.0);
        assert!((s - 1.4826).abs() < 1e-12);
    }
}
