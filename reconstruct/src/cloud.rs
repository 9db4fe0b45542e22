use genscan_calibration::Pose;
use nalgebra::{Point3, Vector3};

use crate::ReconstructError;

/// A point cloud with optional per-point attributes. Attribute vectors are
/// either empty or as long as `points`.
#[derive(Debug, Clone, PartialEq)]
pub struct PointCloud {
    pub points: Vec<Point3<f64>>,
    pub normals: Vec<Vector3<f64>>,
    pub colors: Vec<[u8; 3]>,
    pub confidence: Vec<f32>,
    pub unit: String,
}

impl Default for PointCloud {
    fn default() -> Self {
        Self {
            points: Vec::new(),
            normals: Vec::new(),
            colors: Vec::new(),
            confidence: Vec::new(),
            unit: "mm".into(),
        }
    }
}

impl PointCloud {
    pub fn from_points(points: Vec<Point3<f64>>) -> Self {
        Self {
            points,
            ..Default::default()
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Checks that every attribute vector is empty or matches `points`.
    pub fn check_lengths(&self) -> Result<(), String> {
        let n = self.points.len();
        for (name, len) in [
            ("normals", self.normals.len()),
            ("colors", self.colors.len()),
            ("confidence", self.confidence.len()),
        ] {
            if len != 0 && len != n {
                return Err(format!("{name} has {len} entries for {n} points"));
            }
        }
        Ok(())
    }
}

impl PointCloud {
    /// The points at `indices`, with their attributes.
    pub fn select(&self, indices: &[usize]) -> PointCloud {
        PointCloud {
            points: indices.iter().map(|&i| self.points[i]).collect(),
            normals: if self.normals.is_empty() {
                Vec::new()
            } else {
                indices.iter().map(|&i| self.normals[i]).collect()
            },
            colors: if self.colors.is_empty() {
                Vec::new()
            } else {
                indices.iter().map(|&i| self.colors[i]).collect()
            },
            confidence: if self.confidence.is_empty() {
                Vec::new()
            } else {
                indices.iter().map(|&i| self.confidence[i]).collect()
            },
            unit: self.unit.clone(),
        }
    }

    /// The cloud moved by `pose` (points and normals).
    pub fn transformed(&self, pose: &Pose) -> PointCloud {
        PointCloud {
            points: self.points.iter().map(|p| pose.apply(p)).collect(),
            normals: self.normals.iter().map(|n| pose.apply_vector(n)).collect(),
            ..self.clone()
        }
    }

    /// Appends `other` (same unit expected). Attributes present in only one
    /// of the two clouds are dropped, so lengths stay consistent.
    pub fn append(&mut self, other: &PointCloud) {
        if other.is_empty() {
            return;
        }
        let first = self.is_empty();
        fn join<T: Clone>(mine: &mut Vec<T>, theirs: &[T], first: bool) {
            if theirs.is_empty() || (!first && mine.is_empty()) {
                mine.clear();
            } else {
                mine.extend_from_slice(theirs);
            }
        }
        join(&mut self.normals, &other.normals, first);
        join(&mut self.colors, &other.colors, first);
        join(&mut self.confidence, &other.confidence, first);
        self.points.extend_from_slice(&other.points);
    }

    /// Axis-aligned bounds (min, max), or `None` when empty.
    pub fn bounds(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        let first = *self.points.first()?;
        Some(
            self.points
                .iter()
                .fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))),
        )
    }

    /// Checks lengths and that every coordinate is finite; `what` names the
    /// cloud in the message.
    pub fn validate(&self, what: &str) -> Result<(), ReconstructError> {
        self.check_lengths()
            .map_err(|m| ReconstructError::Invalid(format!("{what}: {m}")))?;
        if let Some(i) = self
            .points
            .iter()
            .position(|p| !p.iter().all(|v| v.is_finite()))
        {
            return Err(ReconstructError::Invalid(format!(
                "{what}: point {i} has a non-finite coordinate {:?}",
                self.points[i]
            )));
        }
        Ok(())
    }
}
