//! Separating the object from its support. A range image of an object on a
//! desk holds the desk (and maybe a back wall); the fit must see the
//! object's points only. The segmenter removes the dominant support planes
//! found by RANSAC (each refined by least squares, its noise measured by
//! the MAD of its inliers so the cut adapts to the scanner), keeps what lies
//! on the viewer's side of them, and of that keeps the largest connected
//! cluster (points closer than a few sample spacings are connected), which
//! drops stray points and fragments of other objects.
//!
//! ```
//! use genscan_reconstruct::segment::Segmenter;
//! use nalgebra::Point3;
//! // A desk at z = 500 (the camera looks along +z) and a patch above it.
//! let mut points = Vec::new();
//! for i in 0..60 {
//!     for j in 0..60 {
//!         points.push(Point3::new(i as f64 * 2.0, j as f64 * 2.0, 500.0));
//!     }
//! }
//! for i in 0..15 {
//!     for j in 0..15 {
//!         points.push(Point3::new(40.0 + i as f64, 40.0 + j as f64, 480.0));
//!     }
//! }
//! let s = Segmenter::default().segment(&points, &[]).unwrap();
//! assert_eq!((s.planes.len(), s.kept), (1, 225));
//! ```

use std::collections::VecDeque;

use genscan_calibration::{Plane, ReferencePlane};
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::spatial::{median_spacing_in, PointIndex};
use crate::ReconstructError;

/// Where the points were seen from, which decides a support plane's side.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Viewpoint {
    /// A single view in its camera's frame (camera at the origin): the
    /// object is on the camera's side of its support.
    #[default]
    Camera,
    /// A cloud from anywhere (merged views, another tool's file): the object
    /// is on the side of the plane where most other points are, and a plane
    /// counts as a support only if it reaches beyond what stands on it, so
    /// an object's own flat face (a box's side) is never taken away.
    Unknown,
}

/// Segmentation settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Segmenter {
    /// At most this many support planes are removed (desk, wall).
    pub max_planes: usize,
    /// A plane is a support only if its inliers are at least this fraction
    /// of all points (an object's own flat parts are smaller).
    pub min_plane_fraction: f64,
    /// RANSAC hypotheses per plane.
    pub ransac_iterations: usize,
    /// Points within this many noise σ of a support plane belong to it.
    pub plane_sigma_factor: f64,
    /// Points closer than this many median spacings are connected.
    pub cluster_spacing_factor: f64,
    /// Seed of the RANSAC samples (the result is deterministic).
    pub seed: u64,
    /// Also keep every cluster at least this fraction of the largest (the
    /// pieces of an object seen from views that do not overlap); None keeps
    /// the largest only.
    pub also_keep: Option<f64>,
    /// Where the points were seen from.
    pub viewpoint: Viewpoint,
    /// With [`Viewpoint::Unknown`]: a plane is a support only if at least
    /// this fraction of its inliers lie outside the footprint (bounding
    /// rectangle in the plane) of the points on its object side.
    pub min_support_margin: f64,
}

impl Default for Segmenter {
    fn default() -> Self {
        Segmenter {
            max_planes: 2,
            min_plane_fraction: 0.2,
            ransac_iterations: 400,
            plane_sigma_factor: 4.0,
            cluster_spacing_factor: 3.0,
            seed: 1,
            also_keep: None,
            viewpoint: Viewpoint::Camera,
            min_support_margin: 0.25,
        }
    }
}

/// One removed support plane.
#[derive(Debug, Clone, Serialize)]
pub struct SupportPlane {
    /// Normal (toward the camera) and offset: n·x = d, camera frame.
    pub normal: [f64; 3],
    pub offset: f64,
    pub inliers: usize,
    /// Robust noise σ of the plane's inliers (1.4826·MAD).
    pub sigma: f64,
    /// The distance below which points were removed as part of the plane.
    pub threshold: f64,
    /// The calibration's reference plane closest to it, with the angle
    /// between their normals in degrees and the offset difference.
    pub matches: Option<(String, f64, f64)>,
}

/// What the segmenter did.
#[derive(Debug, Clone, Serialize)]
pub struct Segmentation {
    /// Per input point: kept as the object's.
    #[serde(skip)]
    pub keep: Vec<bool>,
    /// Per input point: 0 object, 1 support plane, 2 behind a plane,
    /// 3 small cluster (for the report's picture).
    #[serde(skip)]
    pub label: Vec<u8>,
    pub points: usize,
    pub planes: Vec<SupportPlane>,
    pub behind_planes: usize,
    /// Connected clusters above the planes, largest first (sizes).
    pub clusters: Vec<usize>,
    pub cluster_radius: f64,
    pub kept: usize,
    /// How many of `clusters` (the first ones) were kept.
    pub kept_clusters: usize,
}

impl Segmentation {
    /// One line describing it, for the stage log and the report.
    pub fn summary(&self, unit: &str) -> String {
        let planes: Vec<String> = self
            .planes
            .iter()
            .map(|p| {
                let m = match &p.matches {
                    Some((name, a, d)) => {
                        format!(", {a:.2}° and {d:.2} {unit} from the calibration's `{name}`")
                    }
                    None => String::new(),
                };
                format!(
                    "plane of {} points (σ {:.3} {unit}, cut at {:.3} {unit}{m})",
                    p.inliers, p.sigma, p.threshold
                )
            })
            .collect();
        format!(
            "kept {} of {} points: removed {}; {} behind; {} of {} clusters (link {:.2} {unit}){}",
            self.kept,
            self.points,
            if planes.is_empty() {
                "no support plane".to_string()
            } else {
                planes.join(", ")
            },
            self.behind_planes,
            if self.kept_clusters > 1 {
                format!("the {} largest", self.kept_clusters)
            } else {
                "largest".to_string()
            },
            self.clusters.len(),
            self.cluster_radius,
            if self.clusters.len() > self.kept_clusters {
                format!(
                    ", dropped {} points in the others",
                    self.clusters[self.kept_clusters..].iter().sum::<usize>()
                )
            } else {
                String::new()
            }
        )
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

impl Segmenter {
    /// Segments `points` (seen from [`Segmenter::viewpoint`]).
    /// `reference` planes from the calibration are only compared with.
    pub fn segment(
        &self,
        points: &[Point3<f64>],
        reference: &[ReferencePlane],
    ) -> Result<Segmentation, ReconstructError> {
        let n = points.len();
        if n < 10 {
            return Err(ReconstructError::Empty(format!(
                "{n} points: too few to separate the object from its support"
            )));
        }
        let index = PointIndex::new(points, "cloud")?;
        let spacing = median_spacing_in(&index, points, (n / 2000).max(1))?.max(1e-12);
        let mut label = vec![0u8; n];
        let mut planes = Vec::new();
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        for _ in 0..self.max_planes {
            let idx: Vec<usize> = (0..n).filter(|&i| label[i] == 0).collect();
            let Some((nrm, d, inl)) = self.find_plane(points, &idx, spacing, &mut rng) else {
                break;
            };
            if (inl.len() as f64) < self.min_plane_fraction * n as f64 {
                break;
            }
            let (nrm, d) = match self.viewpoint {
                // The camera (origin) on the positive side: n·0 − d > 0.
                Viewpoint::Camera if d > 0.0 => (-nrm, -d),
                Viewpoint::Camera => (nrm, d),
                Viewpoint::Unknown => {
                    match support_side(points, &idx, &inl, nrm, d, self.min_support_margin) {
                        Some(side) => (side * nrm, side * d),
                        // An object's own face: it and everything after stay.
                        None => break,
                    }
                }
            };
            planes.push(self.cut(points, &idx, nrm, d, spacing, reference, &mut label));
        }
        let rest: Vec<usize> = (0..n).filter(|&i| label[i] == 0).collect();
        let (clusters, radius) = self.clusters(points, &rest, spacing)?;
        let mut keep = vec![false; n];
        let largest = clusters.first().map_or(0, Vec::len) as f64;
        let mut kept_clusters = 0;
        for (c, members) in clusters.iter().enumerate() {
            let kept = c == 0
                || self
                    .also_keep
                    .is_some_and(|f| members.len() as f64 >= f * largest);
            kept_clusters += kept as usize;
            for &i in members {
                if kept {
                    keep[i] = true;
                } else {
                    label[i] = 3;
                }
            }
        }
        let kept = keep.iter().filter(|&&k| k).count();
        Ok(Segmentation {
            keep,
            behind_planes: label.iter().filter(|&&l| l == 2).count(),
            label,
            points: n,
            planes,
            clusters: clusters.iter().map(Vec::len).collect(),
            cluster_radius: radius,
            kept,
            kept_clusters,
        })
    }

    /// The dominant plane among the points `idx`: RANSAC on a subsample with
    /// a coarse gate of a few spacings, refined twice by least squares on the
    /// gated inliers. Returns the plane (n·x = d) and its inliers.
    fn find_plane(
        &self,
        points: &[Point3<f64>],
        idx: &[usize],
        spacing: f64,
        rng: &mut ChaCha8Rng,
    ) -> Option<(Vector3<f64>, f64, Vec<usize>)> {
        if idx.len() < 3 {
            return None;
        }
        let gate = 3.0 * spacing;
        let stride = (idx.len() / 4000).max(1);
        let sub: Vec<&Point3<f64>> = idx.iter().step_by(stride).map(|&i| &points[i]).collect();
        let mut best: Option<(usize, Vector3<f64>, f64)> = None;
        for _ in 0..self.ransac_iterations {
            let mut pick = || sub[rng.random_range(0..sub.len())];
            let (a, b, c) = (pick(), pick(), pick());
            let nrm = (b - a).cross(&(c - a));
            if nrm.norm() < 1e-12 {
                continue;
            }
            let nrm = nrm.normalize();
            let d = nrm.dot(&a.coords);
            let count = sub
                .iter()
                .filter(|p| (nrm.dot(&p.coords) - d).abs() < gate)
                .count();
            if best.as_ref().is_none_or(|b| count > b.0) {
                best = Some((count, nrm, d));
            }
        }
        let (_, mut nrm, mut d) = best?;
        let mut inl: Vec<usize> = Vec::new();
        for _ in 0..2 {
            inl = idx
                .iter()
                .copied()
                .filter(|&i| (nrm.dot(&points[i].coords) - d).abs() < gate)
                .collect();
            let ps: Vec<Point3<f64>> = inl.iter().map(|&i| points[i]).collect();
            if let Some((p, _)) = Plane::fit(&ps) {
                nrm = p.normal;
                d = p.offset;
            }
        }
        Some((nrm, d, inl))
    }

    /// Labels the points of `idx` on the plane (its noise measured by the
    /// MAD of the signed distances, cut at a few σ) as 1 and those behind it
    /// as 2, and describes the plane.
    #[allow(clippy::too_many_arguments)]
    fn cut(
        &self,
        points: &[Point3<f64>],
        idx: &[usize],
        nrm: Vector3<f64>,
        d: f64,
        spacing: f64,
        reference: &[ReferencePlane],
        label: &mut [u8],
    ) -> SupportPlane {
        let gate = 3.0 * spacing;
        let mut res: Vec<f64> = idx
            .iter()
            .map(|&i| nrm.dot(&points[i].coords) - d)
            .filter(|r| r.abs() < gate)
            .collect();
        let med = median(&mut res.clone());
        let mut dev: Vec<f64> = res.iter_mut().map(|r| (*r - med).abs()).collect();
        let sigma = 1.4826 * median(&mut dev);
        let threshold = (self.plane_sigma_factor * sigma).max(0.25 * spacing);
        let mut inliers = 0;
        for &i in idx {
            let s = nrm.dot(&points[i].coords) - d;
            if s.abs() <= threshold {
                label[i] = 1;
                inliers += 1;
            } else if s < 0.0 {
                label[i] = 2;
            }
        }
        let matches = reference
            .iter()
            .map(|r| {
                let (rn, rd) = oriented(&r.plane);
                (
                    r.name.clone(),
                    rn.dot(&nrm).clamp(-1.0, 1.0).acos().to_degrees(),
                    (rd - d).abs(),
                )
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        SupportPlane {
            normal: [nrm.x, nrm.y, nrm.z],
            offset: d,
            inliers,
            sigma,
            threshold,
            matches,
        }
    }

    /// Connected clusters of the points `rest` (indices into `points`),
    /// largest first (ties by first member, so the order is deterministic),
    /// and the link radius used.
    fn clusters(
        &self,
        points: &[Point3<f64>],
        rest: &[usize],
        spacing: f64,
    ) -> Result<(Vec<Vec<usize>>, f64), ReconstructError> {
        if rest.is_empty() {
            return Ok((Vec::new(), 0.0));
        }
        let pts: Vec<Point3<f64>> = rest.iter().map(|&i| points[i]).collect();
        let index = PointIndex::new(&pts, "cloud")?;
        let own = median_spacing_in(&index, &pts, (pts.len() / 2000).max(1)).unwrap_or(0.0);
        let radius = self.cluster_spacing_factor * own.max(spacing);
        let mut comp = vec![usize::MAX; pts.len()];
        let mut clusters: Vec<Vec<usize>> = Vec::new();
        for s in 0..pts.len() {
            if comp[s] != usize::MAX {
                continue;
            }
            let id = clusters.len();
            let mut members = vec![s];
            comp[s] = id;
            let mut queue = VecDeque::from([s]);
            while let Some(k) = queue.pop_front() {
                for j in index.within(&pts[k], radius) {
                    if comp[j] == usize::MAX {
                        comp[j] = id;
                        members.push(j);
                        queue.push_back(j);
                    }
                }
            }
            clusters.push(members);
        }
        clusters.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
        let clusters = clusters
            .into_iter()
            .map(|m| m.into_iter().map(|j| rest[j]).collect())
            .collect();
        Ok((clusters, radius))
    }
}

/// For a cloud seen from anywhere: the sign (±1) that puts the object side
/// of the plane n·x = d positive (the side holding most of the points of
/// `idx` off the plane), or `None` when the plane is not a support: fewer
/// than `margin` of its `inliers` lie outside the bounding rectangle, in the
/// plane, of the points on the object side (a box's face is covered by the
/// box; a desk reaches beyond what stands on it).
fn support_side(
    points: &[Point3<f64>],
    idx: &[usize],
    inliers: &[usize],
    nrm: Vector3<f64>,
    d: f64,
    margin: f64,
) -> Option<f64> {
    let mut on = vec![false; points.len()];
    for &i in inliers {
        on[i] = true;
    }
    let off: Vec<usize> = idx.iter().copied().filter(|&i| !on[i]).collect();
    let above = off
        .iter()
        .filter(|&&i| nrm.dot(&points[i].coords) > d)
        .count();
    let side = if 2 * above >= off.len() { 1.0 } else { -1.0 };
    let object: Vec<usize> = off
        .into_iter()
        .filter(|&i| side * (nrm.dot(&points[i].coords) - d) > 0.0)
        .collect();
    if object.is_empty() {
        return None;
    }
    // Two axes in the plane.
    let e1 = nrm
        .cross(&Vector3::x())
        .try_normalize(1e-6)
        .unwrap_or_else(|| nrm.cross(&Vector3::y()).normalize());
    let e2 = nrm.cross(&e1);
    let coords = |i: usize| (points[i].coords.dot(&e1), points[i].coords.dot(&e2));
    let (mut lo, mut hi) = (
        (f64::INFINITY, f64::INFINITY),
        (f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for &i in &object {
        let (a, b) = coords(i);
        lo = (lo.0.min(a), lo.1.min(b));
        hi = (hi.0.max(a), hi.1.max(b));
    }
    let outside = inliers
        .iter()
        .filter(|&&i| {
            let (a, b) = coords(i);
            a < lo.0 || a > hi.0 || b < lo.1 || b > hi.1
        })
        .count();
    (outside as f64 >= margin * inliers.len() as f64).then_some(side)
}

/// A plane's normal and offset with the camera on its positive side.
fn oriented(p: &Plane) -> (Vector3<f64>, f64) {
    if p.offset > 0.0 {
        (-p.normal, -p.offset)
    } else {
        (p.normal, p.offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_on_a_plane_is_kept_and_the_plane_and_a_stray_cluster_go() {
        let mut pts = Vec::new();
        // The desk: z = 500 (camera looks along +z), 100 × 100 grid.
        for i in 0..100 {
            for j in 0..100 {
                pts.push(Point3::new(
                    i as f64 * 2.0 - 100.0,
                    j as f64 * 2.0 - 100.0,
                    500.0,
                ));
            }
        }
        // The object: a 20 × 20 patch 30 above the desk, toward the camera.
        for i in 0..20 {
            for j in 0..20 {
                pts.push(Point3::new(
                    i as f64,
                    j as f64,
                    470.0 - 0.02 * (i * j) as f64,
                ));
            }
        }
        // A stray blob far away.
        for i in 0..5 {
            pts.push(Point3::new(-80.0 + i as f64, -80.0, 440.0));
        }
        let s = Segmenter::default().segment(&pts, &[]).unwrap();
        assert_eq!(s.planes.len(), 1);
        assert_eq!(s.kept, 400, "{}", s.summary("mm"));
        assert!(s.keep[10_000] && !s.keep[0] && !s.keep[pts.len() - 1]);
        assert!(s.planes[0].normal[2] < -0.99, "normal toward the camera");
    }

    /// A closed box: six faces sampled on a grid of step `h`.
    fn box_points(size: [f64; 3], h: f64) -> Vec<Point3<f64>> {
        let mut pts = Vec::new();
        let steps = |l: f64| (0..=(l / h).round() as usize).map(move |k| k as f64 * h);
        for a in steps(size[0]) {
            for b in steps(size[1]) {
                pts.push(Point3::new(a, b, 0.0));
                pts.push(Point3::new(a, b, size[2]));
            }
            for c in steps(size[2]) {
                pts.push(Point3::new(a, 0.0, c));
                pts.push(Point3::new(a, size[1], c));
            }
        }
        for b in steps(size[1]) {
            for c in steps(size[2]) {
                pts.push(Point3::new(0.0, b, c));
                pts.push(Point3::new(size[0], b, c));
            }
        }
        pts
    }

    #[test]
    fn a_flat_box_seen_from_anywhere_keeps_its_faces() {
        // Its top and bottom faces hold over 20 % of the points each.
        let pts = box_points([60.0, 40.0, 8.0], 1.0);
        let seg = Segmenter {
            viewpoint: Viewpoint::Unknown,
            ..Segmenter::default()
        };
        let s = seg.segment(&pts, &[]).unwrap();
        assert!(s.planes.is_empty(), "{}", s.summary("mm"));
        assert_eq!(s.kept, pts.len());
        // Seen as a camera's view, the same face would be cut away.
        let s = Segmenter::default().segment(&pts, &[]).unwrap();
        assert!(!s.planes.is_empty());
    }

    #[test]
    fn a_desk_seen_from_anywhere_is_removed_on_either_side() {
        // A box standing on a desk, in a frame turned away from any camera:
        // the desk is z = 0 and the box is above it, or below it after a
        // flip; both times the desk goes and the box stays.
        for flip in [1.0, -1.0] {
            let mut pts: Vec<Point3<f64>> = Vec::new();
            for i in 0..120 {
                for j in 0..120 {
                    pts.push(Point3::new(i as f64 - 60.0, j as f64 - 60.0, 0.0));
                }
            }
            let object: Vec<Point3<f64>> = box_points([20.0, 20.0, 20.0], 1.0)
                .into_iter()
                .filter(|p| p.z > 0.5)
                .map(|p| Point3::new(p.x - 10.0, p.y - 10.0, p.z + 0.5))
                .collect();
            let n_object = object.len();
            pts.extend(object);
            let turn = nalgebra::Rotation3::from_euler_angles(0.3, -0.5, 0.9);
            let pts: Vec<Point3<f64>> = pts
                .iter()
                .map(|p| turn * Point3::new(p.x, p.y, flip * p.z) + Vector3::new(5.0, 7.0, 300.0))
                .collect();
            let seg = Segmenter {
                viewpoint: Viewpoint::Unknown,
                ..Segmenter::default()
            };
            let s = seg.segment(&pts, &[]).unwrap();
            assert_eq!(s.planes.len(), 1, "{}", s.summary("mm"));
            assert_eq!(s.kept, n_object, "{}", s.summary("mm"));
            assert_eq!(s.behind_planes, 0);
        }
    }
}
