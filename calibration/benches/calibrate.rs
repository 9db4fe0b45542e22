//! Speed of the calibration procedures: board detection (+ sub-pixel
//! refinement) on a real image, and Zhang + Levenberg–Marquardt on
//! synthetic views. `cargo bench -p genscan-calibration`.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use genscan_calibration::camera_calib::{BoardSpec, CameraCalibrator, ViewObservation};
use genscan_calibration::checkerboard::CheckerboardDetector;
use genscan_calibration::{Camera, Distortion, Pose};
use nalgebra::{Point2, Rotation3, Vector3};

fn synthetic_views(n: usize) -> Vec<ViewObservation> {
    let cam = Camera::new(1280, 960, 1600.0, 1601.0, 641.0, 479.0).with_distortion(Distortion {
        k1: -0.2,
        k2: 0.08,
        p1: 0.001,
        p2: -0.0005,
        k3: 0.0,
        ..Default::default()
    });
    let board = BoardSpec::new(9, 6, 25.0).unwrap();
    let centre = Vector3::new(100.0, 62.5, 0.0);
    (0..n)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / n as f64;
            let rot = Rotation3::new(Vector3::new(0.4 * a.cos(), 0.4 * a.sin(), 0.1));
            let t = Vector3::new(20.0 * a.sin(), 15.0 * a.cos(), 420.0) - rot * centre;
            let pose = Pose::new(*rot.matrix(), t);
            let obj = board.object_points();
            // Deterministic pseudo-noise of ±0.05 px.
            let img = obj
                .iter()
                .enumerate()
                .map(|(k, p)| {
                    let q = cam.project(&pose.apply(p)).unwrap();
                    let e = ((k * 7919 + i * 104729) % 1000) as f64 / 1000.0 - 0.5;
                    Point2::new(q.x + 0.1 * e, q.y - 0.1 * e)
                })
                .collect();
            ViewObservation {
                name: format!("v{i}"),
                object_points: obj,
                image_points: img,
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let views = synthetic_views(20);
    c.bench_function("calibrate_camera_20_views_9x6", |b| {
        b.iter(|| {
            CameraCalibrator::default()
                .calibrate(black_box(&views), (1280, 960))
                .unwrap()
        })
    });
    let img = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../shared/data/procam-chessboard/capture_0/graycode_40.png"
    ));
    if img.exists() {
        let frame = genscan_acquire::frames::load_frame(img).unwrap();
        let board = BoardSpec::new(9, 7, 75.0).unwrap();
        c.bench_function("detect_board_9x7_1280x1024", |b| {
            b.iter(|| {
                CheckerboardDetector::default()
                    .detect(black_box(&frame), &board, "bench")
                    .unwrap()
            })
        });
    } else {
        eprintln!("skipping the detection bench: {} is absent", img.display());
    }
}

/// The 23 FLIR views of `../shared/data` from files to camera, as
/// `genscan calibrate camera` does it (decode, detect, refine, calibrate
/// with outlier rejection). `bench/opencv_calibrate.py` times OpenCV's
/// imread + findChessboardCorners + cornerSubPix + calibrateCamera on the
/// same files for the ratio.
fn bench_flir(c: &mut Criterion) {
    use genscan_calibration::camera_calib::OutlierRejection;
    use genscan_calibration::views::detect_views;
    let dir = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../shared/data/calib-flir-1280x1024"
    ));
    let Ok(entries) = std::fs::read_dir(dir) else {
        eprintln!("skipping the FLIR bench: {} is absent", dir.display());
        return;
    };
    let mut paths: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "jpg"))
        .collect();
    paths.sort();
    let board = BoardSpec::new(9, 6, 40.0).unwrap();
    let cal = CameraCalibrator {
        rejection: Some(OutlierRejection::default()),
        ..Default::default()
    };
    let mut g = c.benchmark_group("flir");
    g.sample_size(10);
    g.bench_function("calibrate_flir_23_views_from_files", |b| {
        b.iter(|| {
            let det = detect_views(&paths, &board, &CheckerboardDetector::default()).unwrap();
            cal.calibrate(black_box(&det.views), det.size).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench, bench_flir);
criterion_main!(benches);
