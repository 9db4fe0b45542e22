//! Superquadrics from partial views under EMS's protocol (Liu et al.,
//! CVPR 2022; see `genscan_datasets::superquadric_protocol`): random
//! shapes, caps of the arclength-sampled surface, uniform noise. Success:
//! symmetric Chamfer to the true surface within 5 % of the largest true
//! semi-axis.

use genscan_datasets::superquadric_protocol::{trial, ProtocolOptions, SUCCESS_ERROR};
use genscan_fit::hierarchy::builtin;
use genscan_fit::recognise::{FitOptions, Fitter};

/// Per fraction: successes, median error, errors; every fit must stay in
/// the valid domain and keep its deformations held.
struct Outcome {
    pass: usize,
    median: f64,
    deformed: usize,
    errors: Vec<f64>,
}

fn run(missing: f64, seeds: std::ops::Range<u64>) -> Outcome {
    let h = builtin::by_name("superquadric").unwrap();
    let fitter = Fitter::new(FitOptions::default());
    let opts = ProtocolOptions {
        missing,
        ..ProtocolOptions::default()
    };
    let mut errors = Vec::new();
    let mut deformed = 0;
    for seed in seeds {
        let t = trial(seed, &opts).expect("trial");
        let r = fitter.fit(&t.points, &h).expect("fit succeeds");
        let e = t.error(&r.model);
        let names = r.model.node_names();
        if !names.is_empty() {
            deformed += 1;
        }
        eprintln!(
            "missing {missing}: seed {seed:3} error {e:.4} node {names:?} truth eps {:?} axes {:?}",
            t.shape.eps, t.shape.axes
        );
        errors.push(e);
    }
    let mut sorted = errors.clone();
    sorted.sort_by(f64::total_cmp);
    let pass = errors.iter().filter(|&&e| e <= SUCCESS_ERROR).count();
    let median = sorted[sorted.len() / 2];
    eprintln!(
        "missing {:.0} %: {pass}/{} within 5 %, median {median:.4}, {deformed} deformed",
        100.0 * missing,
        errors.len()
    );
    Outcome {
        pass,
        median,
        deformed,
        errors,
    }
}

#[test]
fn half_missing_is_recovered_in_95_percent_of_trials() {
    let o = run(0.5, 1000..1040);
    assert!(
        o.pass * 100 >= 95 * o.errors.len(),
        "{} {:?}",
        o.median,
        o.errors
    );
    assert!(o.deformed * 10 <= o.errors.len());
}
