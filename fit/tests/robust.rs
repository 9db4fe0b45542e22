//! Robust loss: 5 % of the points are uniform outliers in the
//! object's bounding box; Huber and trimmed losses keep the fit close to the
//! true surface where plain least squares is pulled away.

use genscan_fit::hierarchy::builtin;
use genscan_fit::metrics::{error_percent, sample_random};
use genscan_fit::objective::RobustLoss;
use genscan_fit::recognise::{FitOptions, Fitter};
use genscan_fit::{truth, GenerativeModel, Hierarchy};

fn with_outliers(m: &GenerativeModel, n: usize, frac: f64) -> Vec<[f64; 3]> {
    let mut pts = sample_random(m, n, 3);
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in &pts {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let k = (frac * n as f64) as usize;
    // Replace every (1/frac)-th point, so the count stays n.
    let step = n / k;
    for i in 0..k {
        pts[i * step] = [0, 1, 2].map(|a| lo[a] + (hi[a] - lo[a]) * next());
    }
    pts
}

fn case(name: &str, t: GenerativeModel, h: Hierarchy) {
    let pts = with_outliers(&t, 15_000, 0.05);
    let fit = |robust| {
        let r = Fitter::new(FitOptions {
            robust,
            ..FitOptions::default()
        })
        .fit(&pts, &h)
        .expect("fit");
        if std::env::var("TREE").is_ok() {
            for n in &r.tree {
                eprintln!("  {:?} D {:.4} C {:.4} {}", n.curves, n.d, n.cost, n.chosen);
            }
        }
        (error_percent(&t, &r.model), r.model.curve_names())
    };
    let plain = fit(RobustLoss::None);
    let huber = fit(RobustLoss::Huber { delta: 0.005 });
    let trim = fit(RobustLoss::Trimmed { fraction: 0.08 });
    eprintln!(
        "{name} with 5 % outliers: plain {:.3} % {:?}, huber:0.005 {:.3} % {:?}, trim:0.08 {:.3} % {:?}",
        plain.0, plain.1, huber.0, huber.1, trim.0, trim.1
    );
    // Measured: plain 1.47 %, Huber 0.71 %, trimmed 0.73 % (recognition
    // still leaves the rotation curve out with outliers; clean: 0.17 %).
    for (what, e) in [("huber", huber.0), ("trim", trim.0)] {
        assert!(e <= 0.8, "{name} {what}: {e:.3} %");
        assert!(
            e < 0.55 * plain.0,
            "{name} {what}: {e:.3} vs plain {:.3} %",
            plain.0
        );
    }
}

#[test]
fn robust_losses_resist_five_percent_outliers_banana() {
    case("banana", truth::banana(), builtin::banana());
}

#[test]
fn robust_loss_options_are_validated() {
    assert_eq!(
        "huber:0.01".parse::<RobustLoss>(),
        Ok(RobustLoss::Huber { delta: 0.01 })
    );
    assert_eq!(
        "trim:0.1".parse::<RobustLoss>(),
        Ok(RobustLoss::Trimmed { fraction: 0.1 })
    );
    for bad in ["huber:-1", "trim:0.7", "cauchy:1", "huber"] {
        let e = bad.parse::<RobustLoss>().unwrap_err();
        assert!(e.contains(bad), "{e}");
    }
    let o = FitOptions {
        robust: RobustLoss::Huber { delta: f64::NAN },
        ..FitOptions::default()
    };
    let pts = sample_random(&truth::banana(), 200, 1);
    let e = Fitter::new(o).fit(&pts, &builtin::banana()).unwrap_err();
    assert!(e.to_string().contains("robust"), "{e}");
}
