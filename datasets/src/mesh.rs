//! Triangle meshes: loaded from PLY (ply-rs) or OBJ (tobj), or made by
//! tessellating anything; ray-cast through a bounding volume hierarchy from
//! the `bvh` crate (surface-area heuristic), which uses our nalgebra 0.35.

use std::path::Path;

use bvh::aabb::{Aabb, Bounded};
use bvh::bounding_hierarchy::BHShape;
use bvh::bvh::Bvh;
use nalgebra::{Point3, Vector3};

use crate::shape::{Bounds, LocalHit, Ray, Shape};
use crate::DatasetError;

/// One triangle as the BVH sees it: its vertex indices and node slot.
#[derive(Debug, Clone)]
struct Tri {
    v: [u32; 3],
    aabb: Aabb<f64, 3>,
    node: usize,
}

impl Bounded<f64, 3> for Tri {
    fn aabb(&self) -> Aabb<f64, 3> {
        self.aabb
    }
}

impl BHShape<f64, 3> for Tri {
    fn set_bh_node_index(&mut self, index: usize) {
        self.node = index;
    }
    fn bh_node_index(&self) -> usize {
        self.node
    }
}

/// A triangle mesh with its BVH. Triangles are two-sided; `contains` uses
/// ray parity, so it is meaningful for closed (watertight) meshes only.
#[derive(Debug)]
pub struct TriMesh {
    pub vertices: Vec<Point3<f64>>,
    pub triangles: Vec<[u32; 3]>,
    tris: Vec<Tri>,
    bvh: Bvh<f64, 3>,
    bounds: Bounds,
}

impl TriMesh {
    /// Builds the mesh and its BVH. Fails on an empty mesh, a non-finite
    /// vertex or an index out of range; degenerate triangles are dropped.
    pub fn new(vertices: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>) -> Result<Self, String> {
        if vertices.is_empty() || triangles.is_empty() {
            return Err(format!(
                "mesh has {} vertices and {} triangles; both must be > 0",
                vertices.len(),
                triangles.len()
            ));
        }
        if let Some(i) = vertices
            .iter()
            .position(|v| !v.iter().all(|c| c.is_finite()))
        {
            return Err(format!("vertex {i} is not finite: {:?}", vertices[i]));
        }
        let n = vertices.len() as u32;
        let mut tris = Vec::with_capacity(triangles.len());
        let mut kept = Vec::with_capacity(triangles.len());
        for (k, t) in triangles.iter().enumerate() {
            if let Some(&bad) = t.iter().find(|&&i| i >= n) {
                return Err(format!(
                    "triangle {k} uses vertex {bad}, but there are only {n}"
                ));
            }
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            if (b - a).cross(&(c - a)).norm() <= 1e-18 {
                continue;
            }
            let mut aabb = Aabb::empty();
            for p in [a, b, c] {
                aabb.grow_mut(&p);
            }
            kept.push(*t);
            tris.push(Tri {
                v: *t,
                aabb,
                node: 0,
            });
        }
        if tris.is_empty() {
            return Err("every triangle is degenerate (zero area)".into());
        }
        let bvh = Bvh::build(&mut tris);
        let mut min = vertices[0];
        let mut max = vertices[0];
        for v in &vertices {
            min = min.inf(v);
            max = max.sup(v);
        }
        Ok(Self {
            vertices,
            triangles: kept,
            tris,
            bvh,
            bounds: Bounds { min, max },
        })
    }

    /// Loads a PLY (ASCII or binary) or OBJ file, scaled by `scale`.
    pub fn load(path: &Path, scale: f64) -> Result<Self, DatasetError> {
        let err = |message: String| DatasetError::Mesh {
            path: path.to_path_buf(),
            message,
        };
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        let (v, t) = match ext.as_deref() {
            Some("ply") => read_ply(path).map_err(err)?,
            Some("obj") => read_obj(path).map_err(err)?,
            other => {
                return Err(err(format!(
                    "unknown mesh extension {other:?}; expected .ply or .obj"
                )))
            }
        };
        let v = v.into_iter().map(|p| p * scale).collect();
        Self::new(v, t).map_err(err)
    }

    /// The exact intersection with one triangle (Möller–Trumbore, two-sided).
    fn hit_triangle(&self, ray: &Ray, t: &[u32; 3]) -> Option<(f64, Vector3<f64>)> {
        let [a, b, c] = t.map(|i| self.vertices[i as usize]);
        let e1 = b - a;
        let e2 = c - a;
        let p = ray.dir.cross(&e2);
        let det = e1.dot(&p);
        if det.abs() < 1e-14 * e1.norm() * e2.norm() {
            return None;
        }
        let inv = 1.0 / det;
        let s = ray.origin - a;
        let u = s.dot(&p) * inv;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = s.cross(&e1);
        let v = ray.dir.dot(&q) * inv;
        if v < 0.0 || u + v > 1.0 {
            return None;
        }
        let tt = e2.dot(&q) * inv;
        let mut n = e1.cross(&e2).normalize();
        if n.dot(&ray.dir) > 0.0 {
            n = -n;
        }
        Some((tt, n))
    }
}

impl Shape for TriMesh {
    fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<LocalHit> {
        let bray = bvh::ray::Ray::new(ray.origin, ray.dir);
        let mut best: Option<(f64, Vector3<f64>)> = None;
        for tri in self.bvh.traverse_iterator(&bray, &self.tris) {
            if let Some((t, n)) = self.hit_triangle(ray, &tri.v) {
                if t > t_min && t < t_max && best.is_none_or(|b| t < b.0) {
                    best = Some((t, n));
                }
            }
        }
        best.map(|(t, normal)| {
            let p = ray.at(t);
            LocalHit {
                t,
                normal,
                uv: [p.x, p.y],
            }
        })
    }

    fn contains(&self, p: &Point3<f64>) -> bool {
        if !(0..3).all(|i| p[i] > self.bounds.min[i] && p[i] < self.bounds.max[i]) {
            return false;
        }
        // Parity of crossings along an arbitrary, irrational-ish direction.
        let ray = Ray::new(*p, Vector3::new(0.5773, 0.5802, 0.5744));
        let bray = bvh::ray::Ray::new(ray.origin, ray.dir);
        let crossings = self
            .bvh
            .traverse_iterator(&bray, &self.tris)
            .filter(|tri| {
                self.hit_triangle(&ray, &tri.v)
                    .is_some_and(|(t, _)| t > 0.0)
            })
            .count();
        crossings % 2 == 1
    }

    fn bounds(&self) -> Bounds {
        self.bounds
    }

    fn kind(&self) -> &'static str {
        "mesh"
    }
}

type RawMesh = (Vec<Point3<f64>>, Vec<[u32; 3]>);

/// Fan-triangulates a polygon's vertex list.
fn fan(poly: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..poly.len().saturating_sub(1) {
        out.push([poly[0], poly[k], poly[k + 1]]);
    }
}

fn read_ply(path: &Path) -> Result<RawMesh, String> {
    use ply_rs::ply::Property;
    let f = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let mut r = std::io::BufReader::new(f);
    let parser = ply_rs::parser::Parser::<ply_rs::ply::DefaultElement>::new();
    let ply = parser.read_ply(&mut r).map_err(|e| e.to_string())?;
    let scalar = |p: &Property| -> Option<f64> {
        Some(match *p {
            Property::Float(v) => v as f64,
            Property::Double(v) => v,
            Property::Int(v) => v as f64,
            Property::UInt(v) => v as f64,
            Property::Short(v) => v as f64,
            Property::UShort(v) => v as f64,
            Property::Char(v) => v as f64,
            Property::UChar(v) => v as f64,
            _ => return None,
        })
    };
    let verts = ply.payload.get("vertex").ok_or("no `vertex` element")?;
    let mut v = Vec::with_capacity(verts.len());
    for (i, e) in verts.iter().enumerate() {
        let c = |k: &str| {
            e.get(k)
                .and_then(scalar)
                .ok_or_else(|| format!("vertex {i} has no numeric `{k}`"))
        };
        v.push(Point3::new(c("x")?, c("y")?, c("z")?));
    }
    let mut t = Vec::new();
    if let Some(faces) = ply.payload.get("face") {
        for (i, e) in faces.iter().enumerate() {
            let list = e
                .get("vertex_indices")
                .or_else(|| e.get("vertex_index"))
                .ok_or_else(|| format!("face {i} has no vertex_indices"))?;
            let idx: Vec<u32> = match list {
                Property::ListInt(l) => l.iter().map(|&x| x.max(0) as u32).collect(),
                Property::ListUInt(l) => l.clone(),
                Property::ListUChar(l) => l.iter().map(|&x| x as u32).collect(),
                Property::ListChar(l) => l.iter().map(|&x| x.max(0) as u32).collect(),
                Property::ListShort(l) => l.iter().map(|&x| x.max(0) as u32).collect(),
                Property::ListUShort(l) => l.iter().map(|&x| x as u32).collect(),
                _ => return Err(format!("face {i}: vertex_indices is not an integer list")),
            };
            fan(&idx, &mut t);
        }
    }
    if t.is_empty() {
        return Err("PLY file has no faces (a point cloud cannot be rendered)".into());
    }
    Ok((v, t))
}

fn read_obj(path: &Path) -> Result<RawMesh, String> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(path, &opts).map_err(|e| e.to_string())?;
    let mut v = Vec::new();
    let mut t = Vec::new();
    for m in models {
        let base = v.len() as u32;
        let p = &m.mesh.positions;
        for c in p.chunks_exact(3) {
            v.push(Point3::new(c[0] as f64, c[1] as f64, c[2] as f64));
        }
        for c in m.mesh.indices.chunks_exact(3) {
            t.push([base + c[0], base + c[1], base + c[2]]);
        }
    }
    Ok((v, t))
}

/// A closed triangulated UV sphere (for tests and as a tessellation example).
pub fn uv_sphere(radius: f64, n_lat: u32, n_lon: u32) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
    let mut v = vec![Point3::new(0.0, 0.0, radius)];
    for i in 1..n_lat {
        let th = std::f64::consts::PI * i as f64 / n_lat as f64;
        for j in 0..n_lon {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / n_lon as f64;
            v.push(Point3::new(
                radius * th.sin() * ph.cos(),
                radius * th.sin() * ph.sin(),
                radius * th.cos(),
            ));
        }
    }
    v.push(Point3::new(0.0, 0.0, -radius));
    let south = v.len() as u32 - 1;
    let ring = |i: u32, j: u32| 1 + (i - 1) * n_lon + (j % n_lon);
    let mut t = Vec::new();
    for j in 0..n_lon {
        t.push([0, ring(1, j), ring(1, j + 1)]);
        t.push([south, ring(n_lat - 1, j + 1), ring(n_lat - 1, j)]);
    }
    for i in 1..n_lat - 1 {
        for j in 0..n_lon {
            t.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
            t.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
        }
    }
    (v, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mesh_sphere_matches_analytic_within_tessellation_error() {
        let (v, t) = uv_sphere(10.0, 48, 96);
        let m = TriMesh::new(v, t).unwrap();
        let mut worst: f64 = 0.0;
        for k in 0..50 {
            let a = k as f64 * 0.1;
            let o = Point3::new(40.0 * a.cos(), 40.0 * a.sin(), 3.0 * (a * 0.7).sin());
            let ray = Ray::new(o, Point3::origin() - o);
            let h = m.intersect(&ray, 0.0, f64::MAX).unwrap();
            worst = worst.max((ray.at(h.t).coords.norm() - 10.0).abs());
        }
        // Sag of a 48×96 tessellation, across a quad's diagonal:
        // r·(1 − cos(√2·π/96)) ≈ 1.07e-2.
        assert!(worst < 1.1e-2, "{worst}");
        assert!(m.contains(&Point3::new(1.0, 2.0, 3.0)));
        assert!(!m.contains(&Point3::new(11.0, 0.0, 0.0)));
    }

    #[test]
    fn ply_and_obj_files_load() {
        let dir = tempfile::tempdir().unwrap();
        let ply = dir.path().join("t.ply");
        std::fs::write(
            &ply,
            "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
             element face 1\nproperty list uchar int vertex_indices\nend_header\n\
             0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
        )
        .unwrap();
        let m = TriMesh::load(&ply, 10.0).unwrap();
        assert_eq!(m.triangles.len(), 2);
        let h = m
            .intersect(
                &Ray::new(Point3::new(5.0, 5.0, 10.0), -Vector3::z()),
                0.0,
                f64::MAX,
            )
            .unwrap();
        assert!((h.t - 10.0).abs() < 1e-12);
        let obj = dir.path().join("t.obj");
        std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        assert_eq!(TriMesh::load(&obj, 1.0).unwrap().triangles.len(), 1);
        let bad = dir.path().join("t.stl");
        std::fs::write(&bad, "x").unwrap();
        assert!(TriMesh::load(&bad, 1.0)
            .unwrap_err()
            .to_string()
            .contains("t.stl"));
    }
}
