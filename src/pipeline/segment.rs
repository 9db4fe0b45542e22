//! Separating the object from its support. A range image of an object on a
//! desk holds the desk (and maybe a back wall); the fit must see the
//! object's points only. The segmenter removes the dominant support planes
//! found by RANSAC (each refined by least squares, its noise measured by
//! the MAD of its inliers so the cut adapts to the scanner), keeps what lies
//! on the camera's side of them, and of that keeps the largest connected
//! cluster (points closer than a few sample spacings are connected), which
//! drops stray points and fragments of other objects.

use std::collections::VecDeque;

use genscan_calibration::{Plane, ReferencePlane};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Point3, Vector3};
use serde::Serialize;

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

/// SplitMix64: a tiny deterministic generator for RANSAC samples.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Least-squares plane through points as (unit normal, offset).
fn fit_plane(pts: &[Point3<f64>]) -> Option<(Vector3<f64>, f64)> {
    genscan_calibration::Plane::fit(pts).map(|(p, _)| (p.normal, p.offset))
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median distance to the nearest other point over a subsample.
fn median_spacing(points: &[[f64; 3]], tree: &ImmutableKdTree<f64, 3>) -> f64 {
    let stride = (points.len() / 2000).max(1);
    let mut d: Vec<f64> = points
        .iter()
        .step_by(stride)
        .filter_map(|p| {
            tree.query(p)
                .nearest_n::<SquaredEuclidean<f64>>(std::num::NonZeroUsize::new(2).expect("2"))
                .execute()
                .into_iter()
                .map(|r| r.distance.sqrt())
                .find(|&d| d > 0.0)
        })
        .collect();
    median(&mut d)
}

impl Segmenter {
    /// Segments `points` (camera frame; the camera is at the origin).
    /// `reference` planes from the calibration are only compared with.
    pub fn segment(
        &self,
        points: &[Point3<f64>],
        reference: &[ReferencePlane],
    ) -> Result<Segmentation, String> {
        let n = points.len();
        if n < 10 {
            return Err(format!(
                "{n} points: too few to separate the object from the desk"
            ));
        }
        let coords: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        let tree: ImmutableKdTree<f64, 3> =
            ImmutableKdTree::new_from_slice(&coords).map_err(|e| format!("kd-tree: {e:?}"))?;
        let spacing = median_spacing(&coords, &tree).max(1e-12);
        let mut label = vec![0u8; n];
        let mut planes = Vec::new();
        let mut rng = SplitMix(self.seed);
        for _ in 0..self.max_planes {
            let idx: Vec<usize> = (0..n).filter(|&i| label[i] == 0).collect();
            if idx.len() < 3 {
                break;
            }
            // RANSAC on a subsample with a coarse gate of a few spacings.
            let gate = 3.0 * spacing;
            let stride = (idx.len() / 4000).max(1);
            let sub: Vec<&Point3<f64>> = idx.iter().step_by(stride).map(|&i| &points[i]).collect();
            let mut best: Option<(usize, Vector3<f64>, f64)> = None;
            for _ in 0..self.ransac_iterations {
                let a = sub[rng.below(sub.len())];
                let b = sub[rng.below(sub.len())];
                let c = sub[rng.below(sub.len())];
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
            let Some((_, mut nrm, mut d)) = best else {
                break;
            };
            // Refine by least squares on the gated inliers, twice.
            let mut inl: Vec<usize> = Vec::new();
            for _ in 0..2 {
                inl = idx
                    .iter()
                    .copied()
                    .filter(|&i| (nrm.dot(&points[i].coords) - d).abs() < gate)
                    .collect();
                let ps: Vec<Point3<f64>> = inl.iter().map(|&i| points[i]).collect();
                if let Some((n2, d2)) = fit_plane(&ps) {
                    nrm = n2;
                    d = d2;
                }
            }
            if (inl.len() as f64) < self.min_plane_fraction * n as f64 {
                break;
            }
            // The camera (origin) on the positive side: n·0 − d > 0.
            if d > 0.0 {
                nrm = -nrm;
                d = -d;
            }
            let mut res: Vec<f64> = inl
                .iter()
                .map(|&i| nrm.dot(&points[i].coords) - d)
                .collect();
            let med = median(&mut res.clone());
            let mut dev: Vec<f64> = res.iter_mut().map(|r| (*r - med).abs()).collect();
            let sigma = 1.4826 * median(&mut dev);
            let threshold = (self.plane_sigma_factor * sigma).max(0.25 * spacing);
            let mut inliers = 0;
            for &i in &idx {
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
            planes.push(SupportPlane {
                normal: [nrm.x, nrm.y, nrm.z],
                offset: d,
                inliers,
                sigma,
                threshold,
                matches,
            });
        }
        // Connected clusters of what is left.
        let rest: Vec<usize> = (0..n).filter(|&i| label[i] == 0).collect();
        let rest_coords: Vec<[f64; 3]> = rest.iter().map(|&i| coords[i]).collect();
        let mut clusters: Vec<Vec<usize>> = Vec::new();
        let mut radius = 0.0;
        if !rest.is_empty() {
            let rtree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&rest_coords)
                .map_err(|e| format!("kd-tree: {e:?}"))?;
            radius =
                self.cluster_spacing_factor * median_spacing(&rest_coords, &rtree).max(spacing);
            let mut comp = vec![usize::MAX; rest.len()];
            for s in 0..rest.len() {
                if comp[s] != usize::MAX {
                    continue;
                }
                let id = clusters.len();
                let mut members = vec![s];
                comp[s] = id;
                let mut queue = VecDeque::from([s]);
                while let Some(k) = queue.pop_front() {
                    let nb = rtree
                        .query(&rest_coords[k])
                        .within::<SquaredEuclidean<f64>>(radius * radius)
                        .execute();
                    for r in nb {
                        let j = r.item as usize;
                        if comp[j] == usize::MAX {
                            comp[j] = id;
                            members.push(j);
                            queue.push_back(j);
                        }
                    }
                }
                clusters.push(members);
            }
        }
        // Largest first; ties by first member so the order is deterministic.
        clusters.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
        let mut keep = vec![false; n];
        let largest = clusters.first().map_or(0, Vec::len) as f64;
        let mut kept_clusters = 0;
        for (c, members) in clusters.iter().enumerate() {
            let kept = c == 0
                || self
                    .also_keep
                    .is_some_and(|f| members.len() as f64 >= f * largest);
            kept_clusters += kept as usize;
            for &j in members {
                if kept {
                    keep[rest[j]] = true;
                } else {
                    label[rest[j]] = 3;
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
}
