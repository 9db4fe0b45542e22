//! Speed of the reconstruct stage: point-to-plane ICP on two 40k-point
//! clouds, normals on a 1280×1024 range image (grid and kNN PCA).
//!
//! The inputs are also written as PLY to `$TMPDIR/genscan-bench/` so
//! `bench/open3d_compare.py` runs Open3D on exactly the same data.

use criterion::{criterion_group, criterion_main, Criterion};
use genscan_calibration::Pose;
use genscan_reconstruct::icp::Icp;
use genscan_reconstruct::io::{write_ply, PlyFormat};
use genscan_reconstruct::normals::{GridNormals, KnnNormals, Orientation};
use genscan_reconstruct::synthetic::Scene;
use genscan_reconstruct::PointCloud;
use nalgebra::{Point3, Vector3};

fn out_dir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join("genscan-bench");
    std::fs::create_dir_all(&d).expect("bench output folder");
    d
}

/// Every k-th point so that exactly `n` remain (deterministic).
fn take(cloud: &PointCloud, n: usize) -> PointCloud {
    let idx: Vec<usize> = (0..n).map(|i| i * cloud.len() / n).collect();
    cloud.select(&idx)
}

fn icp_inputs() -> (PointCloud, PointCloud, Pose) {
    let scene = Scene::default();
    let (a, pa) = scene.view(400, 300, 0.0, 0.05, 1);
    let (b, pb) = scene.view(400, 300, 25.0, 0.05, 2);
    let a = take(&GridNormals::default().cloud(&a).unwrap(), 40_000);
    let b = take(&GridNormals::default().cloud(&b).unwrap(), 40_000);
    // T_a_b, perturbed by 2° and 3 mm.
    let truth = pa.compose(&pb.inverse());
    let d = Pose::from_axis_angle(
        Vector3::new(0.02, -0.025, 0.01).normalize() * 2f64.to_radians(),
        Vector3::new(2.0, -1.5, 1.5),
    );
    (a, b, d.compose(&truth))
}

fn bench_icp(c: &mut Criterion) {
    let (target, source, start) = icp_inputs();
    let dir = out_dir();
    write_ply(
        dir.join("icp_target.ply"),
        &target,
        PlyFormat::BinaryLittleEndian,
    )
    .unwrap();
    write_ply(
        dir.join("icp_source.ply"),
        &source,
        PlyFormat::BinaryLittleEndian,
    )
    .unwrap();
    std::fs::write(
        dir.join("icp_start.json"),
        serde_json::to_string(
            &start
                .rotation
                .iter()
                .chain(start.translation.iter())
                .collect::<Vec<_>>(),
        )
        .unwrap(),
    )
    .unwrap();
    let icp = Icp::default();
    let r = icp.register(&source, &target, &start).unwrap();
    eprintln!(
        "icp 40k/40k: rmse {:.4} mm, {} iterations, converged {}",
        r.rmse, r.iterations, r.converged
    );
    let mut g = c.benchmark_group("icp");
    g.sample_size(10);
    g.bench_function("point_to_plane_40k_40k", |b| {
        b.iter(|| icp.register(&source, &target, &start).unwrap())
    });
    // Single-level, fixed gate: the closest analogue of one Open3D call.
    let single = Icp {
        levels: 1,
        max_distance: Some(10.0),
        symmetric: false,
        ..Default::default()
    };
    g.bench_function("point_to_plane_40k_40k_single_level", |b| {
        b.iter(|| single.register(&source, &target, &start).unwrap())
    });
    g.finish();
}

fn bench_normals(c: &mut Criterion) {
    let scene = Scene {
        orbit_radius: 250.0,
        ..Default::default()
    };
    let (range, _) = scene.view(1280, 1024, 10.0, 0.05, 3);
    let cloud = range.to_cloud();
    eprintln!("normals: 1280x1024 image with {} valid pixels", cloud.len());
    write_ply(
        out_dir().join("normals_1280x1024.ply"),
        &cloud,
        PlyFormat::BinaryLittleEndian,
    )
    .unwrap();
    let mut g = c.benchmark_group("normals");
    g.sample_size(10);
    g.bench_function("grid_1280x1024", |b| {
        b.iter(|| GridNormals::default().estimate(&range))
    });
    g.bench_function("knn16_pca_1280x1024_points", |b| {
        b.iter(|| {
            let mut c = cloud.clone();
            KnnNormals { k: 16 }
                .estimate(&mut c, Orientation::Towards(Point3::origin()))
                .unwrap();
            c
        })
    });
    g.finish();
}

criterion_group!(benches, bench_icp, bench_normals);
criterion_main!(benches);
