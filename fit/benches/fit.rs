//! The whole algorithm (recognition + refinement + smoothing) on 15 000
//! truth points, conjugate gradients against Levenberg–Marquardt. Per-stage
//! time, objective evaluations and iterations are printed once for each
//! case that runs (so a filter such as `spoon/lm` skips the others).

use criterion::{criterion_group, criterion_main, Criterion};
use genscan_fit::hierarchy::builtin;
use genscan_fit::metrics::{error_percent, sample_random};
use genscan_fit::optimize::Optimizer;
use genscan_fit::recognise::{FitOptions, Fitter};
use genscan_fit::truth;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("fit_15k");
    g.sample_size(10);
    for (name, t, h) in [
        ("banana", truth::banana(), builtin::banana()),
        ("spoon", truth::spoon(), builtin::spoon()),
    ] {
        let pts = sample_random(&t, 15_000, 1);
        for (oname, opt) in [
            ("lm", Optimizer::LevenbergMarquardt),
            ("cg", Optimizer::ConjugateGradient),
        ] {
            let fitter = Fitter::new(FitOptions {
                optimizer: opt,
                ..FitOptions::default()
            });
            let mut printed = false;
            g.bench_function(format!("{name}/{oname}"), |b| {
                if !printed {
                    printed = true;
                    let r = fitter.fit(&pts, &h).expect("fit");
                    eprintln!(
                        "{name}/{oname}: node {:?}, error {:.4} %, {} parameters, total {:.2} s",
                        r.model.curve_names(),
                        error_percent(&t, &r.model),
                        r.stats.parameters,
                        r.stats.seconds
                    );
                    for s in &r.stages {
                        eprintln!(
                            "  {:<12} {:>6.2} s {:>5} iterations {:>5} evaluations  D {:.6}",
                            s.stage, s.seconds, s.iterations, s.evaluations, s.d
                        );
                    }
                }
                b.iter(|| fitter.fit(&pts, &h).expect("fit"))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
