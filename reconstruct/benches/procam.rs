//! Decode + triangulate a 1280×1024 capture of a 1280×800 projector (44
//! frames, OpenCV layout) — the benchmark. Frames are rendered once
//! in memory (a tilted plane seen by an ideal rig) and quantised to 8 bits;
//! with `GENSCAN_BENCH_WRITE=DIR` they are also written there as PNGs so
//! `bench/opencv_graycode.py time --capture DIR --projector 1280x800` times
//! OpenCV's decoder on the very same images.
//!
//! Throughput is in pixel-frames (camera pixels × frames): criterion's
//! "elements/s".

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use genscan_acquire::graycode::{GrayCodeDecoder, GrayCodeLayout, MemoryFrames};
use genscan_calibration::{Calibration, Camera, Pose, Projector};
use genscan_reconstruct::ProcamTriangulator;
use nalgebra::{Point2, Point3, Vector3};

fn rig() -> Calibration {
    let cam = Camera::new(1280, 1024, 1400.0, 1400.0, 639.5, 511.5);
    let proj = Camera::new(1280, 800, 1500.0, 1500.0, 639.5, 399.5);
    let mut c = Calibration::new(cam);
    c.projector = Some(Projector {
        intrinsics: proj,
        pose: Pose::from_axis_angle(
            Vector3::new(0.0, -0.2, 0.0),
            Vector3::new(-150.0, 0.0, 20.0),
        ),
    });
    c
}

/// The projector coordinate a camera pixel sees on the plane z = 800 + 0.2·x.
fn map(c: &Calibration) -> impl Fn(f64, f64) -> (f64, f64) + Sync + '_ {
    move |x, y| {
        let r = c.camera.undistort(Point2::new(x, y)).unwrap();
        let s = 800.0 / (1.0 - 0.2 * r.x);
        let p = c.projector.unwrap();
        let q = p
            .intrinsics
            .project(&p.pose.apply(&Point3::new(r.x * s, r.y * s, s)));
        q.map(|q| (q.x, q.y)).unwrap_or((-1e3, -1e3))
    }
}

fn bench(cr: &mut Criterion) {
    let calib = rig();
    let layout = GrayCodeLayout::opencv(1280, 800);
    let mut frames = MemoryFrames::render(&layout, 1280, 1024, 2, map(&calib));
    for f in frames.frames.values_mut() {
        f.bit_depth = 8;
        for v in f.data.iter_mut() {
            *v = (*v * 255.0).round() / 255.0;
        }
    }
    if let Ok(dir) = std::env::var("GENSCAN_BENCH_WRITE") {
        std::fs::create_dir_all(&dir).unwrap();
        for (k, role) in layout.frames().into_iter().enumerate() {
            let f = &frames.frames[&role];
            let px: Vec<u8> = f.data.iter().map(|v| (v * 255.0).round() as u8).collect();
            image::GrayImage::from_raw(f.width, f.height, px)
                .unwrap()
                .save(std::path::Path::new(&dir).join(format!("graycode_{k:02}.png")))
                .unwrap();
        }
    }
    let n_frames = layout.frames().len() as u64;
    let mut g = cr.benchmark_group("graycode 1280x1024, projector 1280x800, 44 frames");
    g.sample_size(10);
    g.throughput(Throughput::Elements(1280 * 1024 * n_frames));
    let dec = GrayCodeDecoder::default();
    let tri = ProcamTriangulator::default();
    g.bench_function("decode (sub-pixel)", |b| {
        b.iter(|| black_box(dec.decode(&layout, &frames).unwrap()))
    });
    let integer = GrayCodeDecoder {
        subpixel: None,
        ..Default::default()
    };
    g.bench_function("decode (integer)", |b| {
        b.iter(|| black_box(integer.decode(&layout, &frames).unwrap()))
    });
    g.bench_function("decode + triangulate", |b| {
        b.iter(|| {
            let codes = dec.decode(&layout, &frames).unwrap();
            black_box(tri.triangulate(&calib, &codes).unwrap())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
