//! `genscan show` pictures that read at a glance, and `genscan convert` to
//! glTF binary.

use std::path::Path;

use genscan_reconstruct::io::{write_mesh_ply, write_ply, PlyFormat};
use genscan_reconstruct::{PointCloud, TriangleMesh};
use nalgebra::Point3;

use crate::util::ok;

/// Background of genscan's pictures.
const BACKGROUND: [u8; 3] = [238, 240, 243];

/// A sphere of `n` points (Fibonacci spiral), radius 30, centred at `c`.
fn sphere(n: usize, c: Point3<f64>) -> Vec<Point3<f64>> {
    (0..n)
        .map(|i| {
            let a = i as f64 * 2.399963;
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            c + 30.0 * nalgebra::Vector3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect()
}

/// The fraction of pixels far from the background, and the mean contrast
/// (largest channel difference) of those pixels.
fn coverage(png: &Path) -> (f64, f64) {
    let img = image::open(png).unwrap().to_rgb8();
    let mut n = 0;
    let mut contrast = 0.0;
    for p in img.pixels() {
        let d = (0..3)
            .map(|k| (p.0[k] as i32 - BACKGROUND[k] as i32).abs())
            .max()
            .unwrap();
        if d > 30 {
            n += 1;
            contrast += d as f64;
        }
    }
    let total = (img.width() * img.height()) as f64;
    (n as f64 / total, contrast / n.max(1) as f64)
}

/// `genscan show IN -o OUT` at 160×120.
fn show_small(input: &std::path::Path, png: &std::path::Path) {
    ok(&[
        "show",
        input.to_str().unwrap(),
        "-o",
        png.to_str().unwrap(),
        "--size",
        "160x120",
    ]);
}

#[test]
fn a_cloud_without_normals_stands_out_and_fills_the_picture() {
    let d = tempfile::tempdir().unwrap();
    let ply = d.path().join("sphere.ply");
    write_ply(
        &ply,
        &PointCloud::from_points(sphere(20_000, Point3::new(0.0, 0.0, 400.0))),
        PlyFormat::default(),
    )
    .unwrap();
    let png = d.path().join("sphere.png");
    show_small(&ply, &png);
    let (covered, contrast) = coverage(&png);
    // The sphere's disc fills the picture's height: π/4 · 3/4 of it.
    assert!(covered > 0.4, "only {:.0} % covered", 100.0 * covered);
    assert!(contrast > 80.0, "contrast {contrast:.0} of 255");
}

#[test]
fn a_mesh_off_the_axis_is_seen_from_its_camera_and_framed() {
    let d = tempfile::tempdir().unwrap();
    // A ball far off the camera's axis (an object near the edge of the
    // camera's picture).
    let c = Point3::new(150.0, -60.0, 500.0);
    let pts = sphere(400, c);
    let hull = spiral_triangles(&pts);
    let mesh = TriangleMesh {
        vertices: PointCloud::from_points(pts),
        triangles: hull,
    };
    let ply = d.path().join("mesh.ply");
    write_mesh_ply(&ply, &mesh, PlyFormat::default()).unwrap();
    let png = d.path().join("mesh.png");
    show_small(&ply, &png);
    let (covered, _) = coverage(&png);
    assert!(covered > 0.4, "only {:.0} % covered", 100.0 * covered);
    // GLB from the same mesh: valid glTF, same vertex and index counts.
    let glb = d.path().join("mesh.glb");
    ok(&["convert", ply.to_str().unwrap(), glb.to_str().unwrap()]);
    let bytes = std::fs::read(&glb).unwrap();
    let doc = gltf::Gltf::from_slice(&bytes).expect("GLB validates");
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    assert_eq!(prim.mode(), gltf::mesh::Mode::Triangles);
    assert_eq!(prim.get(&gltf::Semantic::Positions).unwrap().count(), 400);
    assert_eq!(prim.indices().unwrap().count(), mesh.triangles.len() * 3);
}

/// Triangles over points of a Fibonacci spiral: each point with later
/// points a Fibonacci number of steps on, its near neighbours on the
/// sphere (a surface to ray-cast, not a clean mesh).
fn spiral_triangles(pts: &[Point3<f64>]) -> Vec<[u32; 3]> {
    let n = pts.len() as u32;
    let mut t = Vec::new();
    for i in 0..n {
        for (a, b) in [(8, 13), (13, 21), (5, 8)] {
            if i + b < n {
                t.push([i, i + a, i + b]);
            }
        }
    }
    t
}
