//! Triangle meshes.

use crate::PointCloud;

/// A triangle mesh: vertices (with their optional attributes) and
/// counter-clockwise index triples.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriangleMesh {
    pub vertices: PointCloud,
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// Checks attribute lengths and that every index names a vertex.
    pub fn validate(&self) -> Result<(), String> {
        self.vertices.check_lengths()?;
        let n = self.vertices.len();
        for (i, t) in self.triangles.iter().enumerate() {
            if let Some(&k) = t.iter().find(|&&k| k as usize >= n) {
                return Err(format!("triangle {i} names vertex {k} of {n}"));
            }
        }
        Ok(())
    }
}
