use nalgebra::{Point3, Vector3};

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
