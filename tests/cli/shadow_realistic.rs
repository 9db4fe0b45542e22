//! Shadow sweeps at two resolutions with the same per-pixel noise: a finer
//! camera must give boards at least as flat and points as accurate, since
//! every pixel's estimate can draw on more pixels across the edge.

use std::path::Path;

use genscan_datasets::{presets, Kind};

use crate::shadow::{accuracy, object_ids, plane_rms, scan_folder};

/// A realistic webcam sweep of the two-plane preset at `w × h`: shot and
/// read noise, a slight lens blur and JPEG frames, the same per pixel at
/// any size.
fn render_realistic(w: u32, h: u32, dir: &Path) {
    let mut scene = presets::scene_for(Kind::Shadow, "two-plane-shadow")
        .unwrap()
        .with_size(w, h);
    let c = &mut scene.camera;
    c.read_noise = 0.004;
    c.shot_noise = 0.01;
    c.blur = 0.5;
    c.jpeg_quality = Some(90);
    c.supersampling = 1;
    genscan_datasets::render_kind(Kind::Shadow, &scene, dir).unwrap();
}

struct Measured {
    /// RMS error of the more and of the less confident half of the points.
    confident_halves: [f64; 2],
    /// RMS to its best-fit plane of each reference board (wall, desk), mm.
    planarity: Vec<f64>,
    /// RMS error vs truth over the points within 5 mm, % of the distance.
    rms_percent: f64,
    coverage: f64,
}

fn measure(w: u32, h: u32) -> Measured {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("cap");
    render_realistic(w, h, &dir);
    let (scan, truth, _, regions) = scan_folder(&dir);
    let a = accuracy(&scan, &truth, &object_ids(&dir));
    let planarity = regions
        .iter()
        .map(|r| {
            let b = r.area;
            let pts: Vec<_> = (b.y0..=b.y1)
                .flat_map(|y| (b.x0..=b.x1).map(move |x| (x, y)))
                .filter_map(|(x, y)| scan.range.get(x, y))
                .collect();
            assert!(pts.len() > 1000, "{}: {} points", r.name, pts.len());
            plane_rms(&pts)
        })
        .collect();
    // Error percentiles and how well the confidence ranks the points.
    let mut errs: Vec<(f32, f64)> = Vec::new();
    for v in 0..truth.height {
        for u in 0..truth.width {
            if let (Some(p), Some(t)) = (scan.range.get(u, v), truth.point(u, v)) {
                let i = (v * truth.width + u) as usize;
                errs.push((scan.range.confidence[i], (p - t).norm()));
            }
        }
    }
    let mut e: Vec<f64> = errs.iter().map(|x| x.1).collect();
    e.sort_by(f64::total_cmp);
    let pct = |q: f64| e[((e.len() - 1) as f64 * q) as usize];
    errs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let half = errs.len() / 2;
    let rms = |s: &[(f32, f64)]| (s.iter().map(|x| x.1 * x.1).sum::<f64>() / s.len() as f64).sqrt();
    eprintln!(
        "  errors: p50 {:.3} p90 {:.3} p99 {:.3} p99.9 {:.3} mm; RMS of the more / less confident half {:.3} / {:.3} mm; stats {:?}",
        pct(0.5),
        pct(0.9),
        pct(0.99),
        pct(0.999),
        rms(&errs[..half]),
        rms(&errs[half..]),
        scan.stats
    );
    let m = Measured {
        confident_halves: [rms(&errs[..half]), rms(&errs[half..])],
        planarity,
        rms_percent: 100.0 * a.rms_inliers / a.distance,
        coverage: a.coverage,
    };
    eprintln!(
        "two-plane {w}×{h} (JPEG 90): board planarity {:.4?} mm, RMS {:.4} % of {:.0} mm, {:.3} % off by > 5 mm, coverage {:.2} %",
        m.planarity,
        m.rms_percent,
        a.distance,
        100.0 * a.far_fraction,
        100.0 * m.coverage
    );
    m
}

#[test]
fn finer_camera_gives_flatter_boards_with_the_same_pixel_noise() {
    let lo = measure(512, 384);
    let hi = measure(1024, 768);
    for (k, (l, h)) in lo.planarity.iter().zip(&hi.planarity).enumerate() {
        assert!(
            h <= l,
            "board {k}: {h:.4} mm at 1024×768 > {l:.4} mm at 512×384"
        );
    }
    // The finer camera meets 0.03 % of the distance; the coarser one does
    // not yet (JPEG blocks cover most of its edge ramp).
    assert!(hi.rms_percent <= 0.03, "RMS {:.4} %", hi.rms_percent);
    assert!(lo.rms_percent <= 0.04, "RMS {:.4} %", lo.rms_percent);
    for m in [&lo, &hi] {
        assert!(m.coverage >= 0.95, "coverage {:.2} %", 100.0 * m.coverage);
        // The confidence predicts the error: the less confident half of
        // the points is much less accurate.
        let [good, poor] = m.confident_halves;
        assert!(poor > 3.0 * good, "RMS {good:.3} vs {poor:.3} mm");
    }
}
