use std::path::PathBuf;

use genscan_calibration::{Camera, Distortion};
use nalgebra::{Point3, Vector3};

use super::*;
use crate::{PointCloud, RangeImage, ReconstructError, TriangleMesh};

fn cloud(normals: bool, colors: bool, confidence: bool) -> PointCloud {
    let n = 57;
    let mut c = PointCloud::default();
    for i in 0..n {
        let t = i as f64 * 0.37;
        c.points.push(Point3::new(
            t.sin() * 101.3,
            t.cos() * -7.25,
            400.0 + t * 1e-3,
        ));
        if normals {
            c.normals
                .push(Vector3::new(t.cos(), 0.5, -t.sin()).normalize());
        }
        if colors {
            c.colors
                .push([(i * 3) as u8, 255 - i as u8, (i * 7 % 256) as u8]);
        }
        if confidence {
            c.confidence.push(i as f32 / n as f32);
        }
    }
    c.unit = "m".into();
    c
}

fn assert_same(a: &PointCloud, b: &PointCloud) {
    assert_eq!(
        a.points, b.points,
        "points must round-trip exactly (double)"
    );
    assert_eq!(a.normals.len(), b.normals.len());
    for (x, y) in a.normals.iter().zip(&b.normals) {
        assert!((x - y).norm() < 1e-6, "{x} vs {y}");
    }
    assert_eq!(a.colors, b.colors);
    assert_eq!(a.confidence, b.confidence);
    assert_eq!(a.unit, b.unit);
}

const FORMATS: [PlyFormat; 3] = [
    PlyFormat::Ascii,
    PlyFormat::BinaryLittleEndian,
    PlyFormat::BinaryBigEndian,
];

#[test]
fn ply_round_trips_every_format_and_property_set() {
    let dir = tempfile::tempdir().unwrap();
    for format in FORMATS {
        for mask in 0..8 {
            let c = cloud(mask & 1 != 0, mask & 2 != 0, mask & 4 != 0);
            let p = dir.path().join(format!("c{mask}.ply"));
            write_ply(&p, &c, format).unwrap();
            let back = read_ply(&p).unwrap();
            assert_same(&c, &back);
        }
    }
}

#[test]
fn mesh_ply_round_trips_and_obj_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = TriangleMesh {
        vertices: cloud(true, false, false),
        triangles: (0..50).map(|i| [i, i + 1, i + 2]).collect(),
    };
    for format in FORMATS {
        let p = dir.path().join("m.ply");
        write_mesh_ply(&p, &mesh, format).unwrap();
        let back = read_ply_mesh(&p).unwrap();
        assert_eq!(back.triangles, mesh.triangles);
        assert_same(&mesh.vertices, &back.vertices);
    }
    let p = dir.path().join("m.obj");
    write_obj(&p, &mesh).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert_eq!(text.lines().filter(|l| l.starts_with("v ")).count(), 57);
    assert_eq!(text.lines().filter(|l| l.starts_with("vn ")).count(), 57);
    assert!(text.contains("\nf 1//1 2//2 3//3\n"));
    let bad = TriangleMesh {
        triangles: vec![[0, 1, 99]],
        ..mesh.clone()
    };
    let e = write_obj(dir.path().join("bad.obj"), &bad).unwrap_err();
    assert!(e.to_string().contains("vertex 99"), "{e}");
    assert!(!dir.path().join("bad.obj").exists());
}

fn range_image(with_camera: bool, with_lum: bool) -> RangeImage {
    let (w, h) = (23u32, 17u32);
    let mut r = RangeImage::empty(w, h);
    for y in 0..h {
        for x in 0..w {
            let i = r.index(x, y);
            if (x + 2 * y) % 5 != 0 {
                r.points[i] = [x as f32 * 0.5 - 3.0, y as f32 * 0.25, 500.0 + x as f32];
                r.confidence[i] = (x * y) as f32 / (w * h) as f32;
            }
        }
    }
    if with_lum {
        r.luminance = Some((0..w * h).map(|i| i as f32 / 1000.0).collect());
    }
    if with_camera {
        r.camera = Some(
            Camera::new(w, h, 30.0, 31.0, 11.0, 8.0).with_distortion(Distortion {
                k1: -0.1,
                ..Default::default()
            }),
        );
    }
    r
}

fn same_range(a: &RangeImage, b: &RangeImage) {
    assert_eq!((a.width, a.height), (b.width, b.height));
    for (p, q) in a.points.iter().zip(&b.points) {
        assert!(p == q || (p[0].is_nan() && q[0].is_nan()), "{p:?} vs {q:?}");
    }
    assert_eq!(a.confidence, b.confidence);
    assert_eq!(a.luminance, b.luminance);
    assert_eq!(a.camera, b.camera);
    assert_eq!(a.light, b.light);
    assert_eq!(a.unit, b.unit);
}

#[test]
fn every_exr_compression_round_trips_exactly_and_deterministically() {
    let dir = tempfile::tempdir().unwrap();
    // Values of every magnitude and sign, so a lossy step would show.
    let mut r = range_image(true, true);
    for (i, p) in r.points.iter_mut().enumerate() {
        if p[0].is_finite() {
            p[1] = (i as f32 * 0.618_034).sin() * 1e4 + 1e-7 * i as f32;
        }
    }
    for c in [
        ExrCompression::Piz,
        ExrCompression::Zip,
        ExrCompression::Rle,
        ExrCompression::None,
    ] {
        let p = dir.path().join("c.exr");
        let bytes_with = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| write_range_exr_with(&p, &r, c).unwrap());
            std::fs::read(&p).unwrap()
        };
        let one = bytes_with(1);
        same_range(&r, &read_range_exr(&p).unwrap());
        assert_eq!(
            one,
            bytes_with(3),
            "{c:?}: bytes depend on the thread count"
        );
    }
}

#[test]
fn exr_round_trips_with_and_without_camera_and_luminance() {
    let dir = tempfile::tempdir().unwrap();
    for (cam, lum) in [(false, false), (true, false), (false, true), (true, true)] {
        let r = range_image(cam, lum);
        let p = dir.path().join("r.exr");
        write_range_exr(&p, &r).unwrap();
        same_range(&r, &read_range_exr(&p).unwrap());
    }
    // With the light its points needed: a lamp, and a projector's cone.
    for light in [
        crate::RangeLight {
            position: [-300.0, 120.5, 40.0],
            direction: None,
            half_fov_deg: None,
        },
        crate::RangeLight {
            position: [95.25, -3.0, 10.0],
            direction: Some([-0.1, 0.0, 1.0]),
            half_fov_deg: Some(21.5),
        },
    ] {
        let mut r = range_image(true, true);
        r.light = Some(light);
        let p = dir.path().join("lit.exr");
        write_range_exr(&p, &r).unwrap();
        same_range(&r, &read_range_exr(&p).unwrap());
    }
}

#[test]
fn exr_refuses_a_bad_light() {
    let dir = tempfile::tempdir().unwrap();
    let mut r = range_image(true, false);
    r.light = Some(crate::RangeLight {
        position: [0.0, f64::NAN, 1.0],
        direction: None,
        half_fov_deg: None,
    });
    let p = dir.path().join("dark.exr");
    let e = write_range_exr(&p, &r).unwrap_err();
    assert!(e.to_string().contains("light position"), "{e}");
    assert!(!p.exists(), "no half-written output");
}

#[test]
fn exr_rejects_inconsistent_images_and_garbage() {
    let dir = tempfile::tempdir().unwrap();
    let mut r = range_image(false, false);
    r.confidence.pop();
    let p = dir.path().join("bad.exr");
    let e = write_range_exr(&p, &r).unwrap_err();
    assert!(e.to_string().contains("confidence"), "{e}");
    assert!(!p.exists(), "no half-written output");
    std::fs::write(&p, b"not an exr").unwrap();
    let e = read_range_exr(&p).unwrap_err();
    assert!(e.to_string().contains("bad.exr"), "{e}");
}

#[test]
fn all_nan_range_image_round_trips_as_no_data() {
    let dir = tempfile::tempdir().unwrap();
    let r = RangeImage::empty(8, 6);
    let p = dir.path().join("nan.exr");
    write_range_exr(&p, &r).unwrap();
    let back = read_range_exr(&p).unwrap();
    assert_eq!(back.valid_count(), 0);
    assert!(back.to_cloud().is_empty());
}

fn write(dir: &std::path::Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn ply_errors_name_the_file_and_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    // Fewer vertices than the header says.
    let p = write(
        dir.path(),
        "short.ply",
        b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 1 1\n",
    );
    let e = read_ply(&p).unwrap_err().to_string();
    assert!(
        e.contains("short.ply") && e.contains("vertex entry 2 of 3"),
        "{e}"
    );
    // More vertices than the header says.
    let p = write(
        dir.path(),
        "long.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 1 1\n",
    );
    let e = read_ply(&p).unwrap_err().to_string();
    assert!(
        e.contains("long.ply") && e.contains("wrong element count"),
        "{e}"
    );
    // Truncated binary body.
    let c = cloud(true, true, false);
    let p = dir.path().join("trunc.ply");
    write_ply(&p, &c, PlyFormat::BinaryBigEndian).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() - 10]).unwrap();
    let e = read_ply(&p).unwrap_err().to_string();
    assert!(
        e.contains("trunc.ply") && e.contains("truncated binary body"),
        "{e}"
    );
    assert!(e.contains("vertex entry 56"), "{e}");
    // Not a PLY file; no header end; unknown type.
    let p = write(dir.path(), "x.ply", b"solid stl\n");
    assert!(read_ply(&p).unwrap_err().to_string().contains("not a PLY"));
    let p = write(
        dir.path(),
        "y.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\n",
    );
    assert!(read_ply(&p).unwrap_err().to_string().contains("end_header"));
    let p = write(
        dir.path(),
        "z.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n1\n",
    );
    let e = read_ply(&p).unwrap_err().to_string();
    assert!(e.contains("line 4") && e.contains("quad"), "{e}");
    // A face naming a vertex that does not exist.
    let p = write(
        dir.path(),
        "f.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n3 0 1 2\n",
    );
    let e = read_ply(&p).unwrap_err().to_string();
    assert!(
        e.contains("face entry 0") && e.contains("vertex index 1"),
        "{e}"
    );
    // Missing file.
    let e = read_ply(dir.path().join("absent.ply")).unwrap_err();
    assert!(matches!(e, ReconstructError::Io { .. }));
}

#[test]
fn ply_skips_unknown_elements_and_properties() {
    let dir = tempfile::tempdir().unwrap();
    let text = b"ply\r\nformat ascii 1.0\r\ncomment unit mm\r\nobj_info whatever 1\r\nelement camera 1\r\nproperty float view_x\r\nproperty list uchar float junk\r\nelement vertex 2\r\nproperty uchar flag\r\nproperty float x\r\nproperty float y\r\nproperty list uchar uint extra\r\nproperty float z\r\nproperty float intensity\r\nelement material 1\r\nproperty int id\r\nend_header\r\n1.5 2 7 8\r\n1 0.5 1.5 2 9 9 2.5 0.1\r\n0 3 4 0 5 0.2\r\n42\r\n";
    let p = write(dir.path(), "odd.ply", text);
    let c = read_ply(&p).unwrap();
    assert_eq!(
        c.points,
        vec![Point3::new(0.5, 1.5, 2.5), Point3::new(3.0, 4.0, 5.0)]
    );
    assert!(c.normals.is_empty() && c.colors.is_empty() && c.confidence.is_empty());
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
fn reads_stanford_range_scan_with_range_grid() {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../shared/data/bunny-two-scans/bun000.ply"
    );
    let scan = read_ply_scan(p).unwrap();
    assert_eq!(scan.cloud.len(), 40256);
    let grid = scan.grid.expect("range_grid");
    assert_eq!((grid.width, grid.height), (512, 400));
    let filled = grid.cells.iter().filter(|c| c.is_some()).count();
    assert_eq!(filled, 40256, "every vertex sits in one grid cell");
    // Bunny coordinates are in metres, about 0.15 m across.
    let xs: Vec<f64> = scan.cloud.points.iter().map(|p| p.x).collect();
    let span =
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!(span > 0.1 && span < 0.3, "x span {span}");
}

mod prop {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Any finite cloud round-trips exactly through every PLY encoding.
        #[test]
        fn ply_round_trip_any_cloud(
            pts in proptest::collection::vec((-1e6f64..1e6, -1e6f64..1e6, -1e6f64..1e6, 0u8..=255, 0f32..1.0), 1..60),
            fmt in 0usize..3,
        ) {
            let dir = tempfile::tempdir().unwrap();
            let mut c = PointCloud::default();
            for (x, y, z, g, q) in &pts {
                c.points.push(Point3::new(*x, *y, *z));
                c.colors.push([*g, 255 - *g, *g / 2]);
                c.confidence.push(*q);
            }
            let p = dir.path().join("p.ply");
            write_ply(&p, &c, FORMATS[fmt]).unwrap();
            prop_assert_eq!(read_ply(&p).unwrap(), c);
        }

        /// Truncating a binary body anywhere is an error naming the file, never a panic.
        #[test]
        fn truncated_binary_is_always_an_error(cut in 1usize..400, big in any::<bool>()) {
            let dir = tempfile::tempdir().unwrap();
            let p = dir.path().join("t.ply");
            let fmt = if big { PlyFormat::BinaryBigEndian } else { PlyFormat::BinaryLittleEndian };
            write_ply(&p, &cloud(true, true, true), fmt).unwrap();
            let bytes = std::fs::read(&p).unwrap();
            let cut = cut.min(bytes.len() - 1);
            std::fs::write(&p, &bytes[..bytes.len() - cut]).unwrap();
            let e = read_ply(&p).unwrap_err().to_string();
            prop_assert!(e.contains("t.ply"), "{}", e);
        }
    }
}

/// A GLB read back by the `gltf` crate (which validates the document):
/// the primitive's mode, vertex count, positions, normals and indices.
fn read_glb(path: &std::path::Path) -> (gltf::mesh::Mode, Vec<[f32; 3]>, usize, Vec<u32>, f32) {
    let bytes = std::fs::read(path).unwrap();
    let doc = gltf::Gltf::from_slice(&bytes).expect("GLB validates and loads");
    let blob = doc.blob.clone().expect("GLB has its binary chunk");
    assert_eq!(doc.meshes().count(), 1);
    let node = doc.nodes().next().unwrap();
    let scale = node.transform().decomposed().2[0];
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|_| Some(&blob));
    let pos: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    let normals = reader.read_normals().map_or(0, |n| n.count());
    let idx: Vec<u32> = reader
        .read_indices()
        .map(|i| i.into_u32().collect())
        .unwrap_or_default();
    (prim.mode(), pos, normals, idx, scale)
}

#[test]
fn glb_meshes_and_clouds_validate_and_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let mut mesh = TriangleMesh {
        vertices: cloud(true, true, false),
        triangles: (0..50).map(|i| [i, i + 1, i + 2]).collect(),
    };
    mesh.vertices.unit = "mm".into();
    let p = dir.path().join("m.glb");
    write_mesh(&p, &mesh, PlyFormat::default()).unwrap();
    let (mode, pos, normals, idx, scale) = read_glb(&p);
    assert_eq!(mode, gltf::mesh::Mode::Triangles);
    assert_eq!(pos.len(), mesh.vertices.len());
    assert_eq!(normals, mesh.vertices.len());
    assert_eq!(idx, mesh.triangles.concat());
    assert!((scale - 0.001).abs() < 1e-9, "mm → m scale {scale}");
    for (a, b) in pos.iter().zip(&mesh.vertices.points) {
        assert!((a[0] as f64 - b.x).abs() < 1e-4 && (a[2] as f64 - b.z).abs() < 1e-3);
    }
    // A cloud: POINTS, no indices; normals left out when one is missing.
    let mut c = cloud(true, false, true);
    c.normals[3] = Vector3::zeros();
    let p = dir.path().join("c.glb");
    write_glb_cloud(&p, &c, GlbFrame::YUp).unwrap();
    let (mode, pos, normals, idx, scale) = read_glb(&p);
    assert_eq!(mode, gltf::mesh::Mode::Points);
    assert_eq!((pos.len(), normals, idx.len(), scale), (c.len(), 0, 0, 1.0));
    // Bad meshes are refused before anything is written.
    let bad = TriangleMesh {
        triangles: vec![[0, 1, 99]],
        ..mesh.clone()
    };
    let e = write_mesh(dir.path().join("bad.glb"), &bad, PlyFormat::default()).unwrap_err();
    assert!(e.to_string().contains("vertex 99"), "{e}");
    assert!(!dir.path().join("bad.glb").exists());
    let e = write_mesh(dir.path().join("m.stl"), &mesh, PlyFormat::default()).unwrap_err();
    assert!(e.to_string().contains(".glb"), "{e}");
}
