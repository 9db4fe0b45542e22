//! Superquadrics from one side: the probabilistic root recovery alone and
//! the whole `superquadric` hierarchy fit, on 1 250 points (a complete
//! surface) and on caps keeping 50 % and 30 % of them.

use criterion::{criterion_group, criterion_main, Criterion};
use genscan_fit::hierarchy::builtin;
use genscan_fit::metrics::sample_area_uniform;
use genscan_fit::recognise::{FitOptions, Fitter};
use genscan_fit::superquadric_recovery::{recover, RecoveryOptions};
use genscan_fit::truth::{superquadric_with, SuperquadricShape};

/// The `keep` fraction of `pts` nearest to its first point.
fn cap(pts: &[[f64; 3]], keep: f64) -> Vec<[f64; 3]> {
    let c = pts[0];
    let mut v: Vec<[f64; 3]> = pts.to_vec();
    let d = |p: &[f64; 3]| (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>();
    v.sort_by(|a, b| d(a).total_cmp(&d(b)));
    v.truncate((pts.len() as f64 * keep) as usize);
    v
}

fn bench(c: &mut Criterion) {
    let shape = SuperquadricShape {
        eps: [0.6, 1.3],
        axes: [1.2, 0.8, 2.0],
        taper: 0.0,
        bend: [0.0, 0.0],
    };
    let truth = superquadric_with(&shape, [0.3, -0.2, 0.5], [0.9, 0.3, -0.2, 0.1]);
    let all = sample_area_uniform(&truth, 1250, 7);
    let h = builtin::by_name("superquadric").expect("built-in");
    let fitter = Fitter::new(FitOptions::default());
    let mut g = c.benchmark_group("superquadric_1250");
    g.sample_size(10);
    for keep in [1.0, 0.5, 0.3] {
        let pts = cap(&all, keep);
        let name = format!("keep_{:.0}", 100.0 * keep);
        g.bench_function(format!("recover/{name}"), |b| {
            b.iter(|| recover(&pts, &RecoveryOptions::default()).expect("recovery"))
        });
        g.bench_function(format!("hierarchy/{name}"), |b| {
            b.iter(|| fitter.fit(&pts, &h).expect("fit"))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
