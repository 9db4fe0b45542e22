//! Nearest-neighbour search over 3-D points (kiddo).
//!
//! Scanned clouds are grid-quantised: the Stanford bunny repeats the same
//! coordinate on one axis hundreds of times. kiddo's mutable tree splits
//! buckets on one axis and panics when more points than a bucket holds share
//! that coordinate (kiddo issues #78, #279, #475). The immutable tree is
//! built once from a slice with balanced median splits and variable-size
//! arena leaves, so equal coordinates are harmless; a test below feeds it
//! thousands of identical points.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;

use crate::ReconstructError;

/// A kd-tree over a fixed set of points; queries return indices into that set.
pub struct PointIndex {
    tree: ImmutableKdTree<f64, 3>,
    len: usize,
}

impl PointIndex {
    /// Builds the index. Fails on an empty set or a non-finite coordinate;
    /// `what` names the set in the message.
    pub fn new(points: &[Point3<f64>], what: &str) -> Result<Self, ReconstructError> {
        if points.is_empty() {
            return Err(ReconstructError::Empty(format!(
                "{what} has no points to search"
            )));
        }
        let mut coords = Vec::with_capacity(points.len());
        for (i, p) in points.iter().enumerate() {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(ReconstructError::Invalid(format!(
                    "{what}: point {i} has a non-finite coordinate {:?}",
                    p.coords.as_slice()
                )));
            }
            coords.push([p.x, p.y, p.z]);
        }
        let tree = ImmutableKdTree::new_from_slice(&coords).map_err(|e| {
            ReconstructError::Invalid(format!("{what}: cannot build a kd-tree: {e:?}"))
        })?;
        Ok(Self {
            tree,
            len: points.len(),
        })
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The nearest point: (index, squared distance).
    pub fn nearest(&self, q: &Point3<f64>) -> (usize, f64) {
        let r = self
            .tree
            .query(&[q.x, q.y, q.z])
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        (r.item as usize, r.distance)
    }

    /// The `k` nearest points, nearest first: (index, squared distance).
    pub fn nearest_n(&self, q: &Point3<f64>, k: usize) -> Vec<(usize, f64)> {
        let k = NonZeroUsize::new(k.min(self.len).max(1)).unwrap_or(NonZeroUsize::MIN);
        self.tree
            .query(&[q.x, q.y, q.z])
            .nearest_n::<SquaredEuclidean<f64>>(k)
            .execute()
            .into_iter()
            .map(|r| (r.item as usize, r.distance))
            .collect()
    }
}

impl PointIndex {
    /// The points within `radius` of `q` (unordered): their indices.
    pub fn within(&self, q: &Point3<f64>, radius: f64) -> Vec<usize> {
        self.tree
            .query(&[q.x, q.y, q.z])
            .within::<SquaredEuclidean<f64>>(radius * radius)
            .execute()
            .into_iter()
            .map(|r| r.item as usize)
            .collect()
    }
}

/// Median distance from each point to its nearest other point (a scale for
/// defaults such as voxel sizes). Uses every `stride`-th point.
pub fn median_spacing(points: &[Point3<f64>], stride: usize) -> Result<f64, ReconstructError> {
    if points.len() < 2 {
        return Err(ReconstructError::Empty(
            "need at least two points to measure their spacing".into(),
        ));
    }
    let index = PointIndex::new(points, "cloud")?;
    median_spacing_in(&index, points, stride)
}

/// [`median_spacing`] with the points' index already built.
pub fn median_spacing_in(
    index: &PointIndex,
    points: &[Point3<f64>],
    stride: usize,
) -> Result<f64, ReconstructError> {
    let mut d: Vec<f64> = points
        .iter()
        .step_by(stride.max(1))
        .filter_map(|p| {
            index
                .nearest_n(p, 2)
                .into_iter()
                .map(|(_, d2)| d2.sqrt())
                .find(|&d| d > 0.0)
        })
        .collect();
    if d.is_empty() {
        return Err(ReconstructError::Invalid(
            "all points coincide: the cloud has no spacing".into(),
        ));
    }
    d.sort_by(f64::total_cmp);
    Ok(d[d.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copes_with_thousands_of_equal_coordinates() {
        let mut pts = vec![Point3::new(1.0, 2.0, 3.0); 5000];
        // A grid-quantised plane: many equal x and z values.
        for i in 0..100 {
            for j in 0..100 {
                pts.push(Point3::new(i as f64 * 0.5, 7.0, (j / 10) as f64));
            }
        }
        let index = PointIndex::new(&pts, "test").unwrap();
        let (i, d2) = index.nearest(&Point3::new(1.0, 2.0, 3.1));
        assert!(i < 5000 && (d2 - 0.01).abs() < 1e-12);
        let nn = index.nearest_n(&Point3::new(10.0, 7.0, 4.0), 4);
        assert_eq!(nn.len(), 4);
        assert!(nn[0].1 == 0.0 && nn.windows(2).all(|w| w[0].1 <= w[1].1));
    }

    #[test]
    fn nearest_matches_brute_force() {
        let pts: Vec<Point3<f64>> = (0..500)
            .map(|i| {
                let t = i as f64;
                Point3::new((t * 0.37).sin() * 10.0, (t * 0.11).cos() * 5.0, t * 0.01)
            })
            .collect();
        let index = PointIndex::new(&pts, "test").unwrap();
        for k in 0..50 {
            let q = Point3::new(k as f64 * 0.3 - 7.0, 1.0, 2.0);
            let best = pts
                .iter()
                .map(|p| (p - q).norm_squared())
                .fold(f64::INFINITY, f64::min);
            assert!((index.nearest(&q).1 - best).abs() < 1e-12);
        }
    }

    #[test]
    fn empty_and_nan_sets_are_errors() {
        assert!(PointIndex::new(&[], "empty cloud").is_err());
        let e = PointIndex::new(&[Point3::new(f64::NAN, 0.0, 0.0)], "c")
            .err()
            .unwrap();
        assert!(e.to_string().contains("non-finite"));
    }
}
