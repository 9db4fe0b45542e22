//! Hierarchies written as files: the spoon file reproduces the
//! Rust spoon, and each new hierarchy recovers its own synthetic truth.
//! Errors are symmetric RMS distances between truth and fit as % of the
//! truth's major axis (metrics::error_percent), as in recognition.rs.

use genscan_fit::composite::{
    part_errors_percent, CompositeFit, CompositeFitter, CompositeHierarchy, CompositeModel,
};
use genscan_fit::hierarchy::builtin;
use genscan_fit::metrics::{error_percent, sample_random};
use genscan_fit::recognise::{FitResult, Fitter};
use genscan_fit::{truth, GenerativeModel, Hierarchy, SlotValue};
use rand::{RngExt, SeedableRng};

fn fit(points: &[[f64; 3]], h: &Hierarchy) -> FitResult {
    Fitter::default().fit(points, h).expect("fit succeeds")
}

fn chosen(m: &GenerativeModel) -> Vec<String> {
    let mut c = m.curve_names();
    c.sort();
    c
}

#[test]
fn spoon_file_fits_like_the_rust_spoon() {
    let t = truth::spoon();
    let pts = sample_random(&t, 6000, 4);
    let file = Hierarchy::load("spoon").unwrap();
    let a = fit(&pts, &file);
    let b = fit(&pts, &builtin::spoon());
    assert_eq!(chosen(&a.model), chosen(&b.model));
    let mut worst = 0.0f64;
    for (x, y) in a.model.slots.iter().zip(&b.model.slots) {
        match (x, y) {
            (SlotValue::Curve(p), SlotValue::Curve(q)) => {
                assert_eq!(p.knots.len(), q.knots.len());
                for (c, d) in p.control.iter().zip(&q.control) {
                    worst = worst.max((c - d).abs());
                }
                for (c, d) in p.knots.iter().zip(&q.knots) {
                    worst = worst.max((c - d).abs());
                }
            }
            (SlotValue::Global(p), SlotValue::Global(q)) => worst = worst.max((p - q).abs()),
            _ => panic!("different nodes"),
        }
    }
    for (c, d) in a
        .model
        .translation
        .iter()
        .chain(&a.model.quaternion)
        .zip(b.model.translation.iter().chain(&b.model.quaternion))
    {
        worst = worst.max((c - d).abs());
    }
    eprintln!("spoon file vs Rust spoon: largest difference {worst:e}");
    assert!(worst <= 1e-9, "{worst:e}");
}

/// Fits `name` to 15 000 points of `t`, checks the node and ≤ 0.5 %;
/// returns the points and the error.
fn recovers(t: &GenerativeModel, name: &str, node: &[&str]) -> (Vec<[f64; 3]>, f64) {
    let h = Hierarchy::load(name).unwrap();
    let pts = sample_random(t, 15_000, 1);
    let r = fit(&pts, &h);
    let e = error_percent(t, &r.model);
    eprintln!(
        "{name}: node {:?}, error {e:.3} %, {} parameters, {:.2} s",
        chosen(&r.model),
        r.stats.parameters,
        r.stats.seconds
    );
    assert_eq!(chosen(&r.model), node, "{:?}", r.tree);
    assert!(e <= 0.5, "{name} error {e:.3} %");
    assert!(
        r.stats.parameters <= 45,
        "{} parameters",
        r.stats.parameters
    );
    (pts, e)
}

#[test]
fn ladle_recovers_its_truth_within_0_5_percent_and_the_spoon_does_worse() {
    let t = truth::ladle();
    let e = |m: &GenerativeModel| error_percent(&t, m);
    let (pts, ladle) = recovers(&t, "ladle", &["bend", "depth", "width"]);
    // The bend's slope reaches 74° under the bowl: perpendicular arcs lean.
    let SlotValue::Curve(b) = &t.slots[2] else {
        panic!("bend is a curve")
    };
    // db/dx at the tip (x = 2v − 1).
    let slope = b.eval_deriv(0.0, 1)[0] / 2.0;
    assert!(slope.atan().to_degrees() > 70.0, "slope {slope}");
    // The spoon's upright arcs, on the same points, with all three curves.
    let spoon = fit(&pts, &Hierarchy::load("spoon").unwrap());
    let es = e(&spoon.model);
    eprintln!(
        "ladle truth: ladle hierarchy {ladle:.3} %, spoon hierarchy {es:.3} % (node {:?})",
        chosen(&spoon.model)
    );
    assert!(es >= 1.4 * ladle, "spoon {es:.3} % vs ladle {ladle:.3} %");
}

#[test]
fn cup_handle_recovers_its_truth_within_0_5_percent() {
    recovers(&truth::cup_handle(), "cup_handle", &["bend"]);
}

/// Cup points with their true part labels (body 0, handle 1).
fn cup_points() -> (Vec<[f64; 3]>, Vec<usize>) {
    cup_points_of(&truth::cup())
}

fn cup_points_of(t: &CompositeModel) -> (Vec<[f64; 3]>, Vec<usize>) {
    let mut pts = sample_random(&t.parts[0].1, 5_500, 2);
    let mut labels = vec![0; pts.len()];
    let h = sample_random(&t.parts[1].1, 2_000, 3);
    labels.extend(std::iter::repeat_n(1, h.len()));
    pts.extend(h);
    (pts, labels)
}

fn check_cup(fit: &CompositeFit, how: &str) {
    check_cup_against(&truth::cup(), fit, how)
}

fn check_cup_against(t: &CompositeModel, fit: &CompositeFit, how: &str) {
    let e = part_errors_percent(t, &fit.model);
    eprintln!(
        "cup ({how}): body {:?} {:.3} %, handle {:?} {:.3} %, {} parameters, joint D {:?} mm (before, after the joint refinement), {:.2} s",
        chosen(&fit.model.parts[0].1),
        e[0],
        chosen(&fit.model.parts[1].1),
        e[1],
        fit.model.parameter_count(),
        fit.joint_d,
        fit.seconds
    );
    assert!(e[0] <= 0.5 && e[1] <= 0.5, "{how}: {e:?}");
    assert_eq!(chosen(&fit.model.parts[1].1), ["bend"]);
    let n = fit.model.parameter_count();
    assert!(n <= 45, "{n} parameters for body and handle");
}

#[test]
fn cup_parts_recover_their_truth_with_a_user_segmentation() {
    let (pts, labels) = cup_points();
    let cup = CompositeHierarchy::load("cup").unwrap();
    let fit = CompositeFitter::default()
        .fit(&pts, &cup, Some(&labels))
        .unwrap();
    check_cup(&fit, "user segmentation");
    assert_eq!(fit.labels, labels);
}

#[test]
fn cup_parts_recover_their_truth_split_by_the_initial_guess() {
    let (pts, labels) = cup_points();
    let cup = CompositeHierarchy::load("cup").unwrap();
    let fit = CompositeFitter::default().fit(&pts, &cup, None).unwrap();
    let agree = agreement(&fit, &labels);
    eprintln!("cup: {:.2} % of points on their true part", 100.0 * agree);
    check_cup(&fit, "initial guess");
    assert!(agree >= 0.995, "{agree}");
}

/// The fraction of points given their true part.
fn agreement(fit: &CompositeFit, labels: &[usize]) -> f64 {
    fit.labels
        .iter()
        .zip(labels)
        .filter(|(a, b)| a == b)
        .count() as f64
        / labels.len() as f64
}

#[test]
fn cup_split_by_the_initial_guess_copes_with_a_touching_handle_and_noise() {
    // The handle 1.5 mm nearer the cup, its ends sunk 0.5 mm into the wall,
    // and Gaussian noise σ = 0.5 mm on every coordinate.
    let mut t = truth::cup();
    t.parts[1].1.translation[0] -= 1.5;
    let (pts, labels) = cup_points_of(&t);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
    let mut gauss = move || {
        let (a, b): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random::<f64>());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    let pts: Vec<[f64; 3]> = pts
        .into_iter()
        .map(|p| p.map(|x| x + 0.5 * gauss()))
        .collect();
    let cup = CompositeHierarchy::load("cup").unwrap();
    let fit = CompositeFitter::default().fit(&pts, &cup, None).unwrap();
    let agree = agreement(&fit, &labels);
    eprintln!(
        "touching noisy cup: {:.2} % of points on their true part",
        100.0 * agree
    );
    check_cup_against(&t, &fit, "touching handle, noise");
    assert!(agree >= 0.995, "{agree}");
}
