//! Meshing a range image: triangles over the pixel grid, or a Delaunay
//! triangulation of the valid pixels in the image plane (spade) when they
//! are scattered. Either way a triangle is dropped when one of its edges is
//! longer than the limit (holes and depth discontinuities must not be
//! bridged) or when it is seen at a grazing angle (a silhouette "curtain").

use nalgebra::{Point3, Vector3};
use spade::{DelaunayTriangulation, HasPosition, Triangulation};

use crate::normals::GridNormals;
use crate::{PointCloud, RangeImage, ReconstructError, TriangleMesh};

/// How the triangles are formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MeshMethod {
    /// Grid for dense images, Delaunay when fewer than half the valid pixels
    /// have a valid right or lower neighbour.
    #[default]
    Auto,
    Grid,
    Delaunay,
}

/// Range image → triangle mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeMesher {
    pub method: MeshMethod,
    /// Longest edge kept (length units of the image); `None`: `edge_factor`
    /// times the median edge length.
    pub max_edge: Option<f64>,
    pub edge_factor: f64,
    /// Triangles whose normal is more than this many degrees from the
    /// viewing ray are dropped.
    pub max_view_angle_deg: f64,
    /// Give the vertices grid normals.
    pub normals: bool,
}

impl Default for RangeMesher {
    fn default() -> Self {
        Self {
            method: MeshMethod::Auto,
            max_edge: None,
            edge_factor: 5.0,
            max_view_angle_deg: 85.0,
            normals: true,
        }
    }
}

struct Pixel {
    pos: spade::Point2<f64>,
    vertex: u32,
}

impl HasPosition for Pixel {
    type Scalar = f64;
    fn position(&self) -> spade::Point2<f64> {
        self.pos
    }
}

impl RangeMesher {
    /// Meshes a range image. Vertices are the valid pixels (row-major order)
    /// in the camera frame; triangles wind counter-clockwise seen from the
    /// camera, so their normals face it.
    pub fn mesh(&self, range: &RangeImage) -> Result<TriangleMesh, ReconstructError> {
        range.validate().map_err(ReconstructError::Invalid)?;
        let (w, h) = (range.width as usize, range.height as usize);
        let mut vertex_of = vec![u32::MAX; w * h];
        let mut cloud = PointCloud {
            unit: range.unit.clone(),
            ..Default::default()
        };
        let grid_normals = self.normals.then(|| GridNormals::default().estimate(range));
        for i in 0..w * h {
            let p = range.points[i];
            if p[0].is_finite() {
                vertex_of[i] = cloud.points.len() as u32;
                cloud
                    .points
                    .push(Point3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                cloud.confidence.push(range.confidence[i]);
                if let Some(g) = &grid_normals {
                    // Fall back to the viewing direction where the grid has no normal.
                    let v = -Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64).normalize();
                    cloud.normals.push(g[i].unwrap_or(v));
                }
            }
        }
        if cloud.is_empty() {
            return Err(ReconstructError::Empty(format!(
                "range image ({}x{}) has no pixel with data to mesh",
                range.width, range.height
            )));
        }
        let method = match self.method {
            MeshMethod::Auto => {
                let mut linked = 0usize;
                for i in 0..w * h {
                    if vertex_of[i] == u32::MAX {
                        continue;
                    }
                    let (x, y) = (i % w, i / w);
                    if (x + 1 < w && vertex_of[i + 1] != u32::MAX)
                        || (y + 1 < h && vertex_of[i + w] != u32::MAX)
                    {
                        linked += 1;
                    }
                }
                if linked * 2 >= cloud.len() {
                    MeshMethod::Grid
                } else {
                    MeshMethod::Delaunay
                }
            }
            m => m,
        };
        let candidates = match method {
            MeshMethod::Delaunay => delaunay_triangles(&vertex_of, w)?,
            _ => grid_triangles(&vertex_of, w, h),
        };
        let pts = &cloud.points;
        let edge = |a: u32, b: u32| (pts[a as usize] - pts[b as usize]).norm();
        let max_edge = match self.max_edge {
            Some(m) => m,
            None => {
                let mut e: Vec<f64> = candidates
                    .iter()
                    .map(|t| edge(t[0], t[1]).min(edge(t[1], t[2])).min(edge(t[2], t[0])))
                    .collect();
                if e.is_empty() {
                    f64::INFINITY
                } else {
                    let mid = e.len() / 2;
                    let (_, m, _) = e.select_nth_unstable_by(mid, f64::total_cmp);
                    *m * self.edge_factor
                }
            }
        };
        let cos_limit = self.max_view_angle_deg.to_radians().cos();
        let mut triangles = Vec::with_capacity(candidates.len());
        for t in candidates {
            let [a, b, c] = t.map(|k| pts[k as usize]);
            if edge(t[0], t[1]) > max_edge
                || edge(t[1], t[2]) > max_edge
                || edge(t[2], t[0]) > max_edge
            {
                continue;
            }
            let n = (b - a).cross(&(c - a));
            let len = n.norm();
            if len.is_nan() || len <= 0.0 {
                continue;
            }
            let centroid = (a.coords + b.coords + c.coords) / 3.0;
            let to_cam = -centroid.normalize();
            let cos = n.dot(&to_cam) / len;
            if cos.abs() < cos_limit {
                continue;
            }
            triangles.push(if cos > 0.0 { t } else { [t[0], t[2], t[1]] });
        }
        Ok(TriangleMesh {
            vertices: cloud,
            triangles,
        })
    }
}

/// Two triangles per 2×2 block of valid pixels (split along the shorter
/// diagonal is not needed on a grid: the split is fixed so the result is
/// deterministic), one where exactly three are valid.
fn grid_triangles(v: &[u32], w: usize, h: usize) -> Vec<[u32; 3]> {
    let none = u32::MAX;
    let mut out = Vec::new();
    for y in 0..h.saturating_sub(1) {
        for x in 0..w.saturating_sub(1) {
            let i = y * w + x;
            let (a, b, c, d) = (v[i], v[i + 1], v[i + w], v[i + w + 1]);
            match (a != none, b != none, c != none, d != none) {
                (true, true, true, true) => {
                    out.push([a, c, b]);
                    out.push([b, c, d]);
                }
                (true, true, true, false) => out.push([a, c, b]),
                (true, true, false, true) => out.push([a, d, b]),
                (true, false, true, true) => out.push([a, c, d]),
                (false, true, true, true) => out.push([b, c, d]),
                _ => {}
            }
        }
    }
    out
}

fn delaunay_triangles(v: &[u32], w: usize) -> Result<Vec<[u32; 3]>, ReconstructError> {
    let pixels: Vec<Pixel> = v
        .iter()
        .enumerate()
        .filter(|(_, &k)| k != u32::MAX)
        .map(|(i, &k)| Pixel {
            pos: spade::Point2::new((i % w) as f64, (i / w) as f64),
            vertex: k,
        })
        .collect();
    if pixels.len() < 3 {
        return Ok(Vec::new());
    }
    let dt = DelaunayTriangulation::<Pixel>::bulk_load_stable(pixels)
        .map_err(|e| ReconstructError::Invalid(format!("Delaunay triangulation failed: {e:?}")))?;
    Ok(dt
        .inner_faces()
        .map(|f| f.vertices().map(|p| p.data().vertex))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Scene;

    #[test]
    fn grid_mesh_of_a_scene_hugs_the_surface_and_faces_the_camera() {
        let scene = Scene::default();
        let (r, pose) = scene.view(120, 90, 30.0, 0.0, 3);
        let m = RangeMesher::default().mesh(&r).unwrap();
        assert_eq!(m.vertices.len(), r.valid_count());
        assert!(
            m.triangles.len() > r.valid_count(),
            "{} triangles",
            m.triangles.len()
        );
        m.validate().unwrap();
        let world = pose.inverse();
        let mut worst: f64 = 0.0;
        for t in &m.triangles {
            let [a, b, c] = t.map(|k| m.vertices.points[k as usize]);
            let n = (b - a).cross(&(c - a));
            assert!(n.dot(&-a.coords) > 0.0, "winding faces the camera");
            // Triangle centroids lie near the surface (no bridged gaps).
            let centroid = Point3::from((a.coords + b.coords + c.coords) / 3.0);
            worst = worst.max(scene.distance(&world.apply(&centroid)));
        }
        assert!(
            worst < 2.0,
            "a triangle bridges a gap: centroid {worst} mm off the surface"
        );
    }

    #[test]
    fn delaunay_meshes_scattered_pixels() {
        let scene = Scene::default();
        let (mut r, _) = scene.view(120, 90, 0.0, 0.0, 3);
        // Keep a scattered quarter of the pixels.
        for i in 0..r.len() {
            // A hash of the index: scattered, not a regular pattern.
            let hash = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 60;
            if !hash.is_multiple_of(4) {
                r.points[i] = [f32::NAN; 3];
            }
        }
        let auto = RangeMesher::default().mesh(&r).unwrap();
        let dt = RangeMesher {
            method: MeshMethod::Delaunay,
            ..Default::default()
        }
        .mesh(&r)
        .unwrap();
        assert_eq!(auto, dt, "auto picks Delaunay for scattered pixels");
        assert!(
            dt.triangles.len() > r.valid_count(),
            "{}",
            dt.triangles.len()
        );
        let grid = RangeMesher {
            method: MeshMethod::Grid,
            ..Default::default()
        }
        .mesh(&r)
        .unwrap();
        assert!(grid.triangles.len() < dt.triangles.len() / 4);
    }

    #[test]
    fn all_nan_image_is_an_error() {
        let e = RangeMesher::default()
            .mesh(&RangeImage::empty(5, 5))
            .unwrap_err();
        assert!(e.to_string().contains("no pixel with data"), "{e}");
    }
}
