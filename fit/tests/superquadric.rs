//! Globally deformed superquadrics from single partial views:
//! random seeded shapes, poses and views that keep 30 % of the surface.
//! Measure: symmetric Chamfer distance (area-weighted mean, both ways)
//! between the truth and the recovered surface, divided by the truth's
//! mean semi-axis.

use std::time::Instant;

use genscan_fit::hierarchy::builtin;
use genscan_fit::metrics::chamfer;
use genscan_fit::recognise::{FitOptions, Fitter};
use genscan_fit::truth::{superquadric_with, SuperquadricShape};
use genscan_fit::{GenerativeModel, Sensor, VisibilityOptions};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One trial: the truth, its partial-view points, the sensor, the mean
/// semi-axis in world units.
struct Trial {
    truth: GenerativeModel,
    points: Vec<[f64; 3]>,
    sensor: Sensor,
    mean_axis: f64,
}

/// A triangle's corners, unit normal and area.
type Facet = ([f64; 3], [f64; 3], [f64; 3], [f64; 3], f64);

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(rng: &mut ChaCha8Rng) -> [f64; 3] {
    loop {
        let p = [0, 1, 2].map(|_| rng.random_range(-1.0..1.0));
        let l = dot(p, p).sqrt();
        if l > 0.1 && l <= 1.0 {
            return p.map(|x| x / l);
        }
    }
}

/// A random shape and pose, `n` area-uniform points on the part of its
/// surface facing a camera placed so that it sees `keep` of the area.
fn trial(seed: u64, n: usize, keep: f64) -> Trial {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut r = |lo: f64, hi: f64| rng.random_range(lo..hi);
    let bend_dir = r(0.0, std::f64::consts::TAU);
    let bend = r(0.0, 0.35);
    let shape = SuperquadricShape {
        eps: [r(0.4, 1.4), r(0.4, 1.4)],
        axes: [r(0.35, 0.9), r(0.35, 0.9), 1.0],
        taper: r(-0.3, 0.3),
        bend: [bend * bend_dir.cos(), bend * bend_dir.sin()],
    };
    let scale = r(25.0, 60.0);
    let t = [r(-50.0, 50.0), r(-50.0, 50.0), r(200.0, 300.0)];
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xA5A5);
    let q = {
        let d = unit(&mut rng);
        let w: f64 = rng.random_range(-1.0..1.0);
        let s = (1.0 - w * w).sqrt();
        [w, s * d[0], s * d[1], s * d[2]].map(|x| x * scale.sqrt())
    };
    let truth = superquadric_with(&shape, t, q);
    // Area-uniform points with outward normals from a fine tessellation.
    let mesh = truth.tessellate(160, 160);
    let tri: Vec<Facet> = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
            let nn = cross(sub(b, a), sub(c, a));
            let l = dot(nn, nn).sqrt();
            (a, b, c, nn.map(|x| x / l.max(1e-300)), 0.5 * l)
        })
        .collect();
    let centroid = {
        let m = truth.sample_grid(64, 64);
        let c = m
            .iter()
            .fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]]);
        c.map(|x| x / m.len() as f64)
    };
    let outward: f64 = tri
        .iter()
        .map(|(a, _, _, nn, w)| w * dot(*nn, sub(*a, centroid)))
        .sum::<f64>()
        .signum();
    let mut cum = Vec::with_capacity(tri.len());
    let mut total = 0.0;
    for t in &tri {
        total += t.4;
        cum.push(total);
    }
    let pts: Vec<([f64; 3], [f64; 3])> = (0..n * 4)
        .map(|_| {
            // One draw per point (a draw inside the predicate would bias
            // the binary search away from both ends of the list: the poles).
            let x = rng.random_range(0.0..total);
            let i = cum.partition_point(|&c| c < x).min(tri.len() - 1);
            let (a, b, c, nn, _) = tri[i];
            let (mut s, mut t): (f64, f64) = (rng.random(), rng.random());
            if s + t > 1.0 {
                (s, t) = (1.0 - s, 1.0 - t);
            }
            let p = [0, 1, 2].map(|k| a[k] + s * (b[k] - a[k]) + t * (c[k] - a[k]));
            (p, nn.map(|x| x * outward))
        })
        .collect();
    // The camera: a random direction, at the distance where it sees `keep`.
    let d = unit(&mut rng);
    let r_max = pts
        .iter()
        .map(|(p, _)| dot(sub(*p, centroid), sub(*p, centroid)).sqrt())
        .fold(0.0, f64::max);
    let cam = |dist: f64| [0, 1, 2].map(|k| centroid[k] + dist * d[k]);
    let seen = |c: [f64; 3]| pts.iter().filter(move |(p, nn)| dot(*nn, sub(c, *p)) > 0.0);
    let (mut lo, mut hi) = (r_max * 1.001, r_max * 1000.0);
    for _ in 0..50 {
        let mid = (lo * hi).sqrt();
        if (seen(cam(mid)).count() as f64) < keep * pts.len() as f64 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let origin = cam(hi);
    let points: Vec<[f64; 3]> = if keep >= 1.0 {
        pts.iter().map(|(p, _)| *p).take(n).collect()
    } else {
        seen(origin).map(|(p, _)| *p).take(n).collect()
    };
    let mean_axis = scale * (shape.axes.iter().sum::<f64>() / 3.0);
    Trial {
        truth,
        points,
        sensor: Sensor::at(origin),
        mean_axis,
    }
}

fn options() -> FitOptions {
    FitOptions {
        // The default sampling (64 × 64, final 80 × 80): 29/40 within the
        // bar against 25/40 at 48 × 48.
        // A scanner returns few points at grazing angles; with the default
        // 0.1 the model's silhouette band counts as seen but has no data,
        // and pulls the unseen back forward.
        visibility: Some(VisibilityOptions {
            min_cos: 0.3,
            ..VisibilityOptions::default()
        }),
        ..FitOptions::default()
    }
}

/// Every step adds 1 to N for a curve and the global level weight for a
/// freed global (`taper (global)`); the root has N = 0.
fn check_complexity(tree: &[genscan_fit::recognise::RecognitionNode], weight: f64) {
    let freed = |n: &genscan_fit::recognise::RecognitionNode| {
        n.curves.iter().filter(|c| c.ends_with("(global)")).count()
    };
    for n in tree {
        let want = match n.parent {
            None => 0.0,
            Some(p) => {
                let p = &tree[p];
                p.complexity + if freed(n) > freed(p) { weight } else { 1.0 }
            }
        };
        assert!((n.complexity - want).abs() < 1e-12, "{n:?} in {tree:?}");
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Fits `trials` seeded trials keeping `keep` of the surface (1 = all) and
/// returns the sorted Chamfer ratios; prints the distribution and timing.
fn run_trials(trials: u64, keep: f64, n: usize, visibility: bool) -> Vec<f64> {
    let h = builtin::by_name("superquadric").unwrap();
    let mut o = options();
    if !visibility {
        o.visibility = None;
    }
    let o_weight = o.global_level_weight;
    let fitter = Fitter::new(o);
    let mut ratios = Vec::new();
    let mut seconds = 0.0;
    for seed in 0..trials {
        let t = trial(seed, n, keep);
        let start = Instant::now();
        let r = fitter
            .fit_with_sensors(&t.points, std::slice::from_ref(&t.sensor), &h)
            .expect("fit succeeds");
        seconds += start.elapsed().as_secs_f64();
        check_complexity(&r.tree, o_weight);
        let ratio = chamfer(&t.truth, &r.model, 48) / t.mean_axis;
        eprintln!(
            "trial {seed:2}: Chamfer / mean semi-axis {ratio:.4}, node {:?}",
            r.model.node_names()
        );
        ratios.push(ratio);
    }
    ratios.sort_by(f64::total_cmp);
    let pass = ratios.iter().filter(|&&r| r < 0.05).count();
    eprintln!(
        "superquadrics keeping {:.0} % of the surface (visibility {visibility}): {pass}/{trials} below 0.05; median {:.4}, 80th percentile {:.4}, max {:.4}; {:.2} s per trial",
        100.0 * keep,
        percentile(&ratios, 0.5),
        percentile(&ratios, 0.8),
        ratios[ratios.len() - 1],
        seconds / trials as f64
    );
    ratios
}

/// The bar: at least 80 % of 40 trials below 0.05. Measured 36/40
/// (median 0.017, 80th percentile 0.028). The misses: two whose
/// inside–outside start already lands in a wrong basin (0.27, 0.69), two
/// untapered roots at 0.061 and 0.075.
#[test]
fn superquadrics_from_partial_views_within_5_percent_chamfer() {
    let r = run_trials(40, 0.3, 1500, true);
    let pass = r.iter().filter(|&&x| x < 0.05).count();
    assert!(pass * 5 >= r.len() * 4, "{pass}/{}: {r:?}", r.len());
}

/// The same trials without the visibility-aware error, for comparison.
#[test]
#[ignore = "measurement only (~3 min): the partial-view trials without visibility (0/40 below 0.05, median 0.36)"]
fn superquadrics_from_partial_views_without_visibility() {
    let r = run_trials(40, 0.3, 1500, false);
    assert_eq!(r.len(), 40);
}

/// The level reached (not the bar): whole surfaces, 6 trials.
#[test]
fn superquadrics_from_whole_surfaces_median_below_5_percent_chamfer() {
    let r = run_trials(6, 1.0, 2000, false);
    assert!(percentile(&r, 0.5) < 0.05 && r[r.len() - 1] < 0.08, "{r:?}");
}

/// The inside–outside initialiser alone (not the bar, which is on
/// the fitter's result): the best radial-distance fit with free space
/// recovers the partial-view superquadric in at least 8 of 10 trials.
#[test]
fn inside_outside_initialiser_recovers_partial_views() {
    let h = builtin::by_name("superquadric").unwrap();
    let mut ratios = Vec::new();
    for seed in 0..10 {
        let t = trial(seed, 1500, 0.3);
        let fits = genscan_fit::recognise::superquadric_starts(
            &t.points,
            std::slice::from_ref(&t.sensor),
            &h,
            &Default::default(),
        )
        .expect("starts");
        ratios.push(chamfer(&t.truth, &fits[0].1, 48) / t.mean_axis);
    }
    let pass = ratios.iter().filter(|&&r| r < 0.05).count();
    eprintln!("inside-outside starts: {pass}/10 below 0.05: {ratios:?}");
    assert!(pass >= 8, "{pass}/10: {ratios:?}");
}
