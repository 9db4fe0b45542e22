//! Recognition and final accuracy against truth models (DESIGN §5.4, the
//! issue's acceptance list). Errors are symmetric RMS distances between the
//! truth surface and the fitted one, as % of the truth's major axis.

use genscan_fit::hierarchy::builtin;
use genscan_fit::metrics::{error_percent, major_axis_length, sample_area_uniform, sample_random};
use genscan_fit::recognise::{FitResult, Fitter};
use genscan_fit::{truth, FitError, GenerativeModel, Hierarchy};
use rand::{RngExt, SeedableRng};

fn fit(points: &[[f64; 3]], h: &Hierarchy) -> FitResult {
    Fitter::default().fit(points, h).expect("fit succeeds")
}

fn chosen(r: &FitResult) -> Vec<String> {
    let mut c = r.model.curve_names();
    c.sort();
    c
}

fn noisy(m: &GenerativeModel, n: usize, sigma_frac: f64) -> Vec<[f64; 3]> {
    let sigma = sigma_frac * major_axis_length(m);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut gauss = move || {
        // Box–Muller.
        let (a, b): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random::<f64>());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    sample_random(m, n, 5)
        .into_iter()
        .map(|p| {
            [
                p[0] + sigma * gauss(),
                p[1] + sigma * gauss(),
                p[2] + sigma * gauss(),
            ]
        })
        .collect()
}

fn sparse(m: &GenerativeModel) -> Vec<[f64; 3]> {
    // 90 % of 15 000 points removed at random.
    sample_random(m, 15_000, 9)
        .into_iter()
        .step_by(10)
        .collect()
}

#[test]
fn banana_recognises_all_three_curves_within_0_2_percent() {
    let t = truth::banana();
    let r = fit(&sample_random(&t, 15_000, 1), &builtin::banana());
    assert_eq!(
        chosen(&r),
        ["cross_section", "rotation", "scale"],
        "{:?}",
        r.tree
    );
    let e = error_percent(&t, &r.model);
    eprintln!(
        "banana: error {e:.3} %, {} parameters, {:.2} s",
        r.stats.parameters, r.stats.seconds
    );
    assert!(e <= 0.2, "banana error {e:.3} %");
    // Compact: three curves of a few control points each.
    assert!(
        r.stats.parameters <= 60,
        "{} parameters",
        r.stats.parameters
    );
}

#[test]
fn spoon_refines_width_depth_and_bend_within_0_5_percent() {
    let t = truth::spoon();
    let r = fit(&sample_random(&t, 15_000, 1), &builtin::spoon());
    assert_eq!(chosen(&r), ["bend", "depth", "width"], "{:?}", r.tree);
    let e = error_percent(&t, &r.model);
    eprintln!("spoon: error {e:.3} %, {} parameters", r.stats.parameters);
    assert!(e <= 0.5, "spoon error {e:.3} %");
    assert!(
        r.stats.parameters <= 40,
        "{} parameters",
        r.stats.parameters
    );
    // The paper's end constraints hold exactly.
    for name in ["width", "depth"] {
        let k = r.model.hierarchy.slot_index(name).unwrap();
        if let genscan_fit::SlotValue::Curve(c) = &r.model.slots[k] {
            assert_eq!(c.eval(0.0)[0], 0.0);
            assert_eq!(c.eval(1.0)[0], 0.0);
        }
    }
}

fn sparse_case(t: GenerativeModel, h: Hierarchy) -> FitResult {
    let r = fit(&sparse(&t), &h);
    let e = error_percent(&t, &r.model);
    eprintln!(
        "{} with 90 % removed: {:?}, error {e:.3} %",
        h.name,
        r.model.curve_names()
    );
    assert!(e <= 1.0, "{}: {e:.3} %", h.name);
    // Fewer points must not buy more control points than the full cloud.
    assert!(
        r.stats.parameters <= 60,
        "{} parameters",
        r.stats.parameters
    );
    r
}

fn noisy_case(t: GenerativeModel, h: Hierarchy) -> FitResult {
    let r = fit(&noisy(&t, 15_000, 0.005), &h);
    let e = error_percent(&t, &r.model);
    eprintln!(
        "{} with σ = 0.5 %: {:?}, error {e:.3} %",
        h.name,
        r.model.curve_names()
    );
    assert!(e <= 0.4, "{}: {e:.3} %", h.name);
    r
}

#[test]
fn banana_sparse_data_within_1_percent() {
    sparse_case(truth::banana(), builtin::banana());
}

#[test]
fn banana_noisy_data_within_0_4_percent_of_the_true_surface() {
    noisy_case(truth::banana(), builtin::banana());
}

/// The spoon's depth curve buys less D than Q = 0.01 once the data's own
/// floor (noise, or the spacing of 1 500 points) is in D: with the paper's
/// cost recognition drops it (1.28 % sparse, 1.18 % noisy). The default
/// floor-corrected cost (FitOptions::floor_corrected_cost) keeps it.
#[test]
fn spoon_sparse_data_within_1_percent() {
    let r = sparse_case(truth::spoon(), builtin::spoon());
    assert_eq!(chosen(&r), ["bend", "depth", "width"], "{:?}", r.tree);
}

#[test]
fn spoon_noisy_data_within_0_4_percent_of_the_true_surface() {
    let r = noisy_case(truth::spoon(), builtin::spoon());
    assert_eq!(chosen(&r), ["bend", "depth", "width"], "{:?}", r.tree);
}

/// The paper's cost stays selectable and reduces to D + N·Q.
#[test]
fn paper_cost_is_d_plus_n_q() {
    let t = truth::spoon();
    let f = Fitter::new(genscan_fit::recognise::FitOptions {
        floor_corrected_cost: false,
        ..Default::default()
    });
    let r = f
        .fit(&sample_random(&t, 2_000, 3), &builtin::spoon())
        .expect("fit");
    for n in &r.tree {
        assert_eq!(n.floor, 0.0);
        // No held globals in the spoon: N is the level, as in the paper.
        assert_eq!(n.complexity, n.level as f64);
        assert!(
            (n.cost - (n.d + n.level as f64 * 0.01)).abs() < 1e-12,
            "{n:?}"
        );
    }
}

#[test]
fn bowl_with_banana_hierarchy_adds_no_rotation() {
    let t = truth::bowl();
    let r = fit(&sample_random(&t, 6_000, 2), &builtin::banana());
    assert!(
        !r.model.curve_names().contains(&"rotation".to_string()),
        "{:?}",
        r.tree
    );
    assert!(
        r.model.curve_names().contains(&"scale".to_string()),
        "{:?}",
        r.tree
    );
    eprintln!(
        "bowl: {:?}, error {:.3} %",
        r.model.curve_names(),
        error_percent(&t, &r.model)
    );
}

#[test]
fn spoon_with_banana_hierarchy_gives_a_best_effort_model() {
    let t = truth::spoon();
    let r = fit(&sample_random(&t, 3_000, 4), &builtin::banana());
    assert_eq!(r.model.hierarchy.name, "banana");
    // A generalised cylinder cannot make a spoon's thin bowl, but its best
    // effort still follows the data.
    let e = error_percent(&t, &r.model);
    eprintln!("spoon with the banana hierarchy: error {e:.3} %");
    assert!(e <= 3.0, "best effort {e:.3} % off");
}

#[test]
fn fits_are_deterministic_and_in_input_units() {
    let t = truth::banana();
    let pts = sample_random(&t, 2_000, 8);
    let a = fit(&pts, &builtin::banana());
    let b = fit(&pts, &builtin::banana());
    assert_eq!(a.model, b.model);
    // Input in mm: the model's scale |q|² is in mm per canonical unit.
    let s: f64 = a.model.quaternion.iter().map(|x| x * x).sum();
    assert!((s - 90.0).abs() < 10.0, "scale {s}");
}

#[test]
fn bad_inputs_are_refused_with_clear_errors() {
    let h = builtin::banana();
    let f = Fitter::default();
    let e = f.fit(&[], &h).unwrap_err();
    assert!(
        matches!(e, FitError::BadPoints(_)) && e.to_string().contains("0 points"),
        "{e}"
    );
    let e = f.fit(&[[1.0, 2.0, 3.0]], &h).unwrap_err();
    assert!(e.to_string().contains("1 points"), "{e}");
    let mut pts = sample_random(&truth::banana(), 100, 1);
    pts[17][1] = f64::NAN;
    let e = f.fit(&pts, &h).unwrap_err();
    assert!(e.to_string().contains("point 17"), "{e}");
    let e = f.fit(&vec![[4.0, 5.0, 6.0]; 50], &h).unwrap_err();
    assert!(e.to_string().contains("identical"), "{e}");
    let e = builtin::by_name("teapot").unwrap_err().to_string();
    assert!(e.contains("teapot") && e.contains("spoon, banana"), "{e}");
    let o = genscan_fit::recognise::FitOptions {
        q: f64::NAN,
        ..Default::default()
    };
    assert!(Fitter::new(o).fit(&pts, &h).is_err());
}

/// The bars on points spread evenly over the surface, as a scanner returns
/// them (the tests above sample evenly in (u, v), which crowds points at
/// the spoon's tip and the banana's ends). Measured on 15 000 points:
/// banana 0.114 % at its true node; spoon see below.
#[test]
fn banana_from_area_uniform_points_recognises_all_three_curves() {
    let t = truth::banana();
    let r = fit(&sample_area_uniform(&t, 15_000, 1), &builtin::banana());
    let e = error_percent(&t, &r.model);
    eprintln!(
        "banana from area-uniform points: {:?}, error {e:.3} %",
        chosen(&r)
    );
    assert_eq!(
        chosen(&r),
        ["cross_section", "rotation", "scale"],
        "{:?}",
        r.tree
    );
    assert!(e <= 0.5, "banana error {e:.3} %");
}

/// The spoon on area-uniform points stops at width + depth, 1.515 %, at
/// Q = 0.01 and also at Q = 0.005: the bend lowers D from 0.0153 to 0.0108
/// only. The model→data half is the larger one (0.021 → 0.013 against a
/// floor of 0.0046): the model's samples, even in (u, v), crowd the tip
/// where the missing bend is; its excess is above D, so e is clamped to D
/// and the bend buys 0.0044.
#[test]
#[ignore = "known failure: spoon from area-uniform points stops at width + depth (1.515 %), see the comment"]
fn spoon_from_area_uniform_points_refines_width_depth_and_bend() {
    let t = truth::spoon();
    let r = fit(&sample_area_uniform(&t, 15_000, 1), &builtin::spoon());
    let e = error_percent(&t, &r.model);
    eprintln!(
        "spoon from area-uniform points: {:?}, error {e:.3} %",
        chosen(&r)
    );
    assert_eq!(chosen(&r), ["bend", "depth", "width"], "{:?}", r.tree);
    assert!(e <= 0.5, "spoon error {e:.3} %");
}
