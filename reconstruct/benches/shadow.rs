//! Shadow sweep decode + triangulate throughput: a 640×480 desk + lamp
//! sweep of 100 frames rendered once in memory (a desk plane, a lamp, a
//! stick's shadow wedge moving across, 8-bit quantised), then the whole
//! `ShadowScanner` pipeline (two streaming passes, edge lines, planes,
//! ray–plane). Throughput is in pixel-frames (criterion "elements/s").

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use genscan_acquire::manifest::PixelBox;
use genscan_acquire::Frame;
use genscan_calibration::{Calibration, Camera, Lamp, Plane, ReferencePlane};
use genscan_reconstruct::shadow::{ShadowRegion, ShadowScanner};
use nalgebra::{Point2, Point3, Vector3};

const W: u32 = 640;
const H: u32 = 480;
const N: usize = 100;

fn rig() -> Calibration {
    let mut c = Calibration::new(Camera::new(W, H, 700.0, 700.0, 319.5, 239.5));
    c.planes.push(ReferencePlane {
        name: "desk".into(),
        plane: Plane::new(Vector3::new(0.0, -0.8, -0.6), -480.0).unwrap(),
    });
    c.lamp = Some(Lamp {
        position: Point3::new(-500.0, -400.0, 300.0),
        std: None,
    });
    c
}

/// Desk points seen by every pixel.
fn desk_points(c: &Calibration) -> Vec<Point3<f64>> {
    let desk = c.plane("desk").copied().unwrap();
    (0..H)
        .flat_map(|y| (0..W).map(move |x| (x, y)))
        .map(|(x, y)| {
            let r = c.camera.unproject(Point2::new(x as f64, y as f64)).unwrap();
            desk.intersect_point(&Point3::origin(), &r).unwrap()
        })
        .collect()
}

/// Frame `k` of `n`: a shadow wedge (between two planes through the lamp)
/// moving across the desk.
fn frame(c: &Calibration, pts: &[Point3<f64>], k: usize, n: usize) -> Frame {
    let lamp = c.lamp.unwrap().position;
    let a = -1.1 + 0.9 * k as f64 / n as f64;
    let n_front = Vector3::new(a.cos(), 0.0, a.sin());
    let n_back = Vector3::new((a - 0.03).cos(), 0.0, (a - 0.03).sin());
    let data = pts
        .iter()
        .map(|p| {
            let d = p - lamp;
            let shadow = n_front.dot(&d) > 0.0 && n_back.dot(&d) < 0.0;
            let v: f32 = if shadow { 0.15 } else { 0.8 };
            (v * 255.0).round() / 255.0
        })
        .collect();
    Frame {
        width: W,
        height: H,
        bit_depth: 8,
        data,
    }
}

fn regions() -> Vec<ShadowRegion> {
    vec![
        ShadowRegion {
            name: "top".into(),
            plane: "desk".into(),
            area: PixelBox {
                x0: 0,
                y0: 0,
                x1: W - 1,
                y1: 30,
            },
        },
        ShadowRegion {
            name: "bottom".into(),
            plane: "desk".into(),
            area: PixelBox {
                x0: 0,
                y0: H - 31,
                x1: W - 1,
                y1: H - 1,
            },
        },
    ]
}

/// With `GENSCAN_SHADOW_RSS_FRAMES=n`, scans one sweep of `n` frames
/// rendered on demand (never held together) and exits: run under
/// `/usr/bin/time -v` to compare peak memory across frame counts.
fn rss_probe() -> bool {
    let Some(n) = std::env::var("GENSCAN_SHADOW_RSS_FRAMES")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    else {
        return false;
    };
    let calib = rig();
    let pts = desk_points(&calib);
    let s = ShadowScanner::default()
        .scan(n, |k| Ok(frame(&calib, &pts, k, n)), &regions(), &calib)
        .unwrap();
    println!("{n} frames: {} points", s.range.valid_count());
    true
}

fn bench(c: &mut Criterion) {
    if rss_probe() {
        return;
    }
    let calib = rig();
    let pts = desk_points(&calib);
    let fr: Vec<Frame> = (0..N).map(|k| frame(&calib, &pts, k, N)).collect();
    let regions = regions();
    let scanner = ShadowScanner::default();
    let mut g = c.benchmark_group("shadow");
    g.sample_size(10);
    g.throughput(Throughput::Elements(W as u64 * H as u64 * N as u64));
    g.bench_function("decode_triangulate_640x480x100", |b| {
        b.iter(|| {
            let s = scanner
                .scan(N, |k| Ok(fr[k].clone()), &regions, &calib)
                .unwrap();
            black_box(s.range.valid_count())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
