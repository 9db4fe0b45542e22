//! Cleaning range images and clouds: confidence threshold, clip box,
//! depth-discontinuity edges, statistical outliers and voxel downsampling.

use std::collections::BTreeMap;

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use crate::spatial::PointIndex;
use crate::{PointCloud, RangeImage, ReconstructError};

/// Removes range pixels whose confidence is below `min`. Returns how many
/// pixels lost their data.
pub fn filter_confidence(range: &mut RangeImage, min: f32) -> usize {
    let mut removed = 0;
    for (p, c) in range.points.iter_mut().zip(range.confidence.iter_mut()) {
        // NaN confidence counts as too low.
        if p[0].is_finite() && (c.is_nan() || *c < min) {
            *p = [f32::NAN; 3];
            *c = 0.0;
            removed += 1;
        }
    }
    removed
}

/// An axis-aligned box; points outside are removed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClipBox {
    pub min: Point3<f64>,
    pub max: Point3<f64>,
}

impl ClipBox {
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        (0..3).all(|k| p[k] >= self.min[k] && p[k] <= self.max[k])
    }

    /// The points of `cloud` inside the box.
    pub fn apply(&self, cloud: &PointCloud) -> PointCloud {
        let keep: Vec<usize> = (0..cloud.len())
            .filter(|&i| self.contains(&cloud.points[i]))
            .collect();
        cloud.select(&keep)
    }

    /// Removes range pixels outside the box; returns how many.
    pub fn apply_range(&self, range: &mut RangeImage) -> usize {
        let mut removed = 0;
        for i in 0..range.len() {
            let p = range.points[i];
            if p[0].is_finite()
                && !self.contains(&Point3::new(p[0] as f64, p[1] as f64, p[2] as f64))
            {
                range.points[i] = [f32::NAN; 3];
                range.confidence[i] = 0.0;
                removed += 1;
            }
        }
        removed
    }
}

/// Removes the pixels on either side of a depth discontinuity (mixed pixels
/// at silhouettes, where a scanner reports points between foreground and
/// background).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscontinuityFilter {
    /// A 4-neighbour farther than this fraction of the pixel's range marks a
    /// discontinuity.
    pub max_jump_ratio: f64,
    /// Pixels within this many pixels of a discontinuity are removed as well.
    pub grow: u32,
}

impl Default for DiscontinuityFilter {
    fn default() -> Self {
        Self {
            max_jump_ratio: 0.02,
            grow: 1,
        }
    }
}

impl DiscontinuityFilter {
    /// Which pixels touch a depth jump (row-major).
    pub fn edges(&self, range: &RangeImage) -> Vec<bool> {
        let (w, h) = (range.width as usize, range.height as usize);
        let point = |i: usize| -> Option<Vector3<f64>> {
            let p = range.points[i];
            p[0].is_finite()
                .then(|| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64))
        };
        let mut edge: Vec<bool> = (0..w * h)
            .into_par_iter()
            .map(|i| {
                let Some(p) = point(i) else { return false };
                let (x, y) = (i % w, i / w);
                let limit = self.max_jump_ratio * p.norm();
                let mut nb = [None; 4];
                if x > 0 {
                    nb[0] = Some(i - 1);
                }
                if x + 1 < w {
                    nb[1] = Some(i + 1);
                }
                if y > 0 {
                    nb[2] = Some(i - w);
                }
                if y + 1 < h {
                    nb[3] = Some(i + w);
                }
                nb.iter()
                    .flatten()
                    .any(|&j| point(j).is_some_and(|q| (q - p).norm() > limit))
            })
            .collect();
        for _ in 0..self.grow {
            let prev = edge.clone();
            for i in 0..w * h {
                if prev[i] {
                    continue;
                }
                let (x, y) = (i % w, i / w);
                edge[i] = (x > 0 && prev[i - 1])
                    || (x + 1 < w && prev[i + 1])
                    || (y > 0 && prev[i - w])
                    || (y + 1 < h && prev[i + w]);
            }
        }
        edge
    }

    /// Removes the edge pixels; returns how many had data.
    pub fn apply(&self, range: &mut RangeImage) -> usize {
        let edges = self.edges(range);
        let mut removed = 0;
        for (i, e) in edges.into_iter().enumerate() {
            if e && range.points[i][0].is_finite() {
                range.points[i] = [f32::NAN; 3];
                range.confidence[i] = 0.0;
                removed += 1;
            }
        }
        removed
    }
}

/// Statistical outlier removal: a point whose mean distance to its `k`
/// nearest neighbours exceeds the cloud's mean of that quantity by more than
/// `std_ratio` standard deviations is removed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatisticalOutlierFilter {
    pub k: usize,
    pub std_ratio: f64,
}

impl Default for StatisticalOutlierFilter {
    fn default() -> Self {
        Self {
            k: 16,
            std_ratio: 2.0,
        }
    }
}

impl StatisticalOutlierFilter {
    /// Indices of the points that are kept.
    pub fn inliers(&self, cloud: &PointCloud) -> Result<Vec<usize>, ReconstructError> {
        cloud.validate("cloud")?;
        if cloud.len() <= self.k {
            return Err(ReconstructError::Empty(format!(
                "outlier filter with k = {} needs more points than that, the cloud has {}",
                self.k,
                cloud.len()
            )));
        }
        let index = PointIndex::new(&cloud.points, "cloud")?;
        let mean_d: Vec<f64> = cloud
            .points
            .par_iter()
            .map(|p| {
                let nn = index.nearest_n(p, self.k + 1);
                // The point itself is among them (distance 0): skip one zero.
                let s: f64 = nn.iter().skip(1).map(|&(_, d2)| d2.sqrt()).sum();
                s / (nn.len() - 1).max(1) as f64
            })
            .collect();
        let n = mean_d.len() as f64;
        let mean = mean_d.iter().sum::<f64>() / n;
        let var = mean_d.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n;
        let limit = mean + self.std_ratio * var.sqrt();
        Ok((0..cloud.len()).filter(|&i| mean_d[i] <= limit).collect())
    }

    /// The cloud without its outliers.
    pub fn apply(&self, cloud: &PointCloud) -> Result<PointCloud, ReconstructError> {
        Ok(cloud.select(&self.inliers(cloud)?))
    }
}

/// The integer voxel of a point.
pub(crate) fn voxel_key(p: &Point3<f64>, size: f64) -> (i64, i64, i64) {
    (
        (p.x / size).floor() as i64,
        (p.y / size).floor() as i64,
        (p.z / size).floor() as i64,
    )
}

/// Voxel-grid fusion and downsampling: every occupied voxel of edge `size`
/// becomes one point, the weighted mean of the points in it (weights are
/// the points' confidences, or 1 without them). Normals are averaged after
/// flipping each to agree with the voxel's first one; colours averaged;
/// confidence is the voxel's mean. The output is ordered by voxel, so it does
/// not depend on thread count or input order within a voxel beyond the
/// stable sort.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VoxelGrid {
    pub size: f64,
    /// Weight points by their confidence (else every point counts 1).
    pub use_confidence: bool,
    /// Each voxel keeps its member nearest to the voxel's mean, with that
    /// member's own attributes, instead of the mean: the points stay on the
    /// surface (a shell thinner than a voxel keeps its two sides rather than
    /// being averaged into its middle).
    pub keep_points: bool,
}

impl VoxelGrid {
    pub fn new(size: f64) -> Self {
        Self {
            size,
            use_confidence: true,
            keep_points: false,
        }
    }

    /// A cloud at an even density for the fitter: the paper's Φ (eq. 4)
    /// weighs every data point alike, so a perspective scan's denser near
    /// side would otherwise pull the fit. A voxel grid (one averaged point
    /// per cell) whose size grows until at most `max` (at least 100) points
    /// remain, and that size; a cloud already small enough is kept as it is.
    /// `keep_points` as in [`VoxelGrid::keep_points`].
    pub fn even_sample(
        cloud: &PointCloud,
        max: usize,
        keep_points: bool,
    ) -> Result<(PointCloud, Option<f64>), ReconstructError> {
        let max = max.max(100);
        if cloud.len() <= max {
            return Ok((cloud.clone(), None));
        }
        let grid = |size| VoxelGrid {
            keep_points,
            ..VoxelGrid::new(size)
        };
        let spacing = crate::spatial::median_spacing(&cloud.points, 1)?;
        let mut size = spacing * (cloud.len() as f64 / max as f64).sqrt();
        for _ in 0..8 {
            let c = grid(size).downsample(cloud)?;
            if c.len() <= max {
                return Ok((c, Some(size)));
            }
            size *= (c.len() as f64 / max as f64).sqrt().max(1.05);
        }
        Ok((grid(size).downsample(cloud)?, Some(size)))
    }

    /// Fuses several clouds (already in one frame) into one.
    pub fn fuse(&self, clouds: &[&PointCloud]) -> Result<PointCloud, ReconstructError> {
        if !(self.size > 0.0 && self.size.is_finite()) {
            return Err(ReconstructError::Invalid(format!(
                "voxel size must be a positive number, got {}",
                self.size
            )));
        }
        let mut all = PointCloud::default();
        if let Some(c) = clouds.first() {
            all.unit = c.unit.clone();
        }
        for (k, c) in clouds.iter().enumerate() {
            c.validate(&format!("cloud {k}"))?;
            all.append(c);
        }
        if all.is_empty() {
            return Err(ReconstructError::Empty(
                "nothing to fuse: every cloud is empty".into(),
            ));
        }
        let mut order: Vec<((i64, i64, i64), usize)> = all
            .points
            .par_iter()
            .enumerate()
            .map(|(i, p)| (voxel_key(p, self.size), i))
            .collect();
        order.par_sort(); // (key, index): a total order, so deterministic.
        let mut groups: BTreeMap<(i64, i64, i64), (usize, usize)> = BTreeMap::new();
        let mut start = 0;
        while start < order.len() {
            let key = order[start].0;
            let mut end = start;
            while end < order.len() && order[end].0 == key {
                end += 1;
            }
            groups.insert(key, (start, end));
            start = end;
        }
        let (with_n, with_c, with_q) = (
            !all.normals.is_empty(),
            !all.colors.is_empty(),
            !all.confidence.is_empty(),
        );
        let mut out = PointCloud {
            unit: all.unit.clone(),
            ..Default::default()
        };
        for (_, (a, b)) in groups {
            let members = &order[a..b];
            let weight = |i: usize| -> f64 {
                if self.use_confidence && with_q {
                    (all.confidence[i] as f64).max(1e-6)
                } else {
                    1.0
                }
            };
            let (mut sw, mut sp) = (0.0, Vector3::zeros());
            let (mut sn, mut sc, mut sq) = (Vector3::zeros(), [0.0f64; 3], 0.0f64);
            let n0 = with_n.then(|| all.normals[members[0].1]);
            for &(_, i) in members {
                let w = weight(i);
                sw += w;
                sp += all.points[i].coords * w;
                if let Some(n0) = n0 {
                    let n = all.normals[i];
                    sn += if n.dot(&n0) < 0.0 { -n } else { n } * w;
                }
                if with_c {
                    for (s, &c) in sc.iter_mut().zip(&all.colors[i]) {
                        *s += c as f64 * w;
                    }
                }
                if with_q {
                    sq += all.confidence[i] as f64;
                }
            }
            if self.keep_points {
                let mean = Point3::from(sp / sw);
                let (_, i) = members
                    .iter()
                    .map(|&(_, i)| ((all.points[i] - mean).norm_squared(), i))
                    .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                    .expect("a voxel has members");
                out.points.push(all.points[i]);
                if with_n {
                    out.normals.push(all.normals[i]);
                }
                if with_c {
                    out.colors.push(all.colors[i]);
                }
                if with_q {
                    out.confidence.push(all.confidence[i]);
                }
                continue;
            }
            out.points.push(Point3::from(sp / sw));
            if with_n {
                let len = sn.norm();
                out.normals.push(if len > 0.0 {
                    sn / len
                } else {
                    n0.unwrap_or_default()
                });
            }
            if with_c {
                out.colors
                    .push(sc.map(|v| (v / sw).round().clamp(0.0, 255.0) as u8));
            }
            if with_q {
                out.confidence.push((sq / members.len() as f64) as f32);
            }
        }
        Ok(out)
    }

    /// Downsamples one cloud.
    pub fn downsample(&self, cloud: &PointCloud) -> Result<PointCloud, ReconstructError> {
        self.fuse(&[cloud])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Scene;

    #[test]
    fn confidence_and_clip_box_remove_what_they_should() {
        let (mut r, _) = Scene::default().view(80, 60, 0.0, 0.0, 1);
        let before = r.valid_count();
        let low = r
            .confidence
            .iter()
            .zip(&r.points)
            .filter(|(c, p)| p[0].is_finite() && **c < 0.5)
            .count();
        assert_eq!(filter_confidence(&mut r, 0.5), low);
        assert_eq!(r.valid_count(), before - low);
        let b = ClipBox {
            min: Point3::new(-1e9, -1e9, 0.0),
            max: Point3::new(0.0, 1e9, 1e9),
        };
        let c = b.apply(&r.to_cloud());
        assert!(!c.is_empty() && c.points.iter().all(|p| p.x <= 0.0));
        b.apply_range(&mut r);
        assert_eq!(r.valid_count(), c.len());
    }

    #[test]
    fn discontinuity_filter_marks_silhouette_steps_only() {
        // Two planes at 500 and 600 mm, the step at column 20.
        let mut r = RangeImage::empty(40, 10);
        for y in 0..10 {
            for x in 0..40 {
                let z = if x < 20 { 500.0 } else { 600.0 };
                let i = r.index(x, y);
                r.points[i] = [(x as f32 - 20.0) * z / 100.0, y as f32 * z / 100.0, z];
                r.confidence[i] = 1.0;
            }
        }
        let f = DiscontinuityFilter {
            max_jump_ratio: 0.05,
            grow: 0,
        };
        let e = f.edges(&r);
        for y in 0..10 {
            for x in 0..40 {
                assert_eq!(e[r.index(x, y)], x == 19 || x == 20, "pixel {x},{y}");
            }
        }
        assert_eq!(DiscontinuityFilter { grow: 1, ..f }.apply(&mut r), 40);
    }

    #[test]
    fn statistical_filter_removes_far_points() {
        let mut pts: Vec<Point3<f64>> = (0..400)
            .map(|i| Point3::new((i % 20) as f64, (i / 20) as f64, 0.0))
            .collect();
        pts.push(Point3::new(10.0, 10.0, 50.0));
        pts.push(Point3::new(-40.0, 3.0, 0.0));
        let kept = StatisticalOutlierFilter::default()
            .inliers(&PointCloud::from_points(pts))
            .unwrap();
        assert!(kept.len() >= 390 && !kept.contains(&400) && !kept.contains(&401));
        assert!(StatisticalOutlierFilter::default()
            .inliers(&PointCloud::default())
            .is_err());
    }

    #[test]
    fn voxel_fusion_is_a_weighted_mean_per_voxel() {
        let mut a = PointCloud::from_points(vec![
            Point3::new(0.1, 0.1, 0.1),
            Point3::new(0.3, 0.1, 0.1),
            Point3::new(5.5, 0.0, 0.0),
        ]);
        a.confidence = vec![1.0, 3.0, 1.0];
        let out = VoxelGrid::new(1.0).fuse(&[&a]).unwrap();
        assert_eq!(out.len(), 2);
        assert!((out.points[0].x - 0.25).abs() < 1e-12);
        let unweighted = VoxelGrid {
            use_confidence: false,
            ..VoxelGrid::new(1.0)
        }
        .downsample(&a)
        .unwrap();
        assert!((unweighted.points[0].x - 0.2).abs() < 1e-12);
        assert!(VoxelGrid::new(0.0).fuse(&[&a]).is_err());
        assert!(VoxelGrid::new(1.0).fuse(&[&PointCloud::default()]).is_err());
        // Keeping points: the weighted mean is 0.25, nearest is the second.
        let kept = VoxelGrid {
            keep_points: true,
            ..VoxelGrid::new(1.0)
        }
        .downsample(&a)
        .unwrap();
        assert_eq!(kept.points, vec![a.points[1], a.points[2]]);
        assert_eq!(kept.confidence, vec![3.0, 1.0]);
    }

    #[test]
    fn an_even_sample_keeps_a_thin_shell_on_its_two_sides() {
        // Two sheets 0.2 apart, far closer than the voxel the sample needs.
        let pts: Vec<Point3<f64>> = (0..200)
            .flat_map(|i| (0..100).map(move |j| (i, j)))
            .flat_map(|(i, j)| {
                let (x, y) = (i as f64 * 0.1, j as f64 * 0.1);
                [Point3::new(x, y, 0.0), Point3::new(x, y, 0.2)]
            })
            .collect();
        let cloud = PointCloud::from_points(pts);
        let (kept, size) = VoxelGrid::even_sample(&cloud, 3000, true).unwrap();
        assert!(kept.len() <= 3000 && size.unwrap() > 0.2);
        assert!(kept.points.iter().all(|p| p.z == 0.0 || p.z == 0.2));
        let (mean, _) = VoxelGrid::even_sample(&cloud, 3000, false).unwrap();
        assert!(mean.points.iter().any(|p| p.z > 0.01 && p.z < 0.19));
    }
}
