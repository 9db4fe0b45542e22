//! Search beyond greedy: a crafted hierarchy where greedy's first
//! choice is a trap, so beam search reaches a lower final cost; exhaustive
//! search at least matches beam; every search is deterministic.

use genscan_fit::hierarchy::ops::*;
use genscan_fit::hierarchy::{GlobalForm, GlobalInit, Hierarchy, Param, Refinement, SlotSpec};
use genscan_fit::metrics::sample_random;
use genscan_fit::recognise::{FitOptions, FitResult, Fitter, Search};
use genscan_fit::{BSpline, GenerativeModel, SlotValue};

fn slot_spec(name: &str) -> SlotSpec {
    SlotSpec {
        name: name.into(),
        doc: format!("amplitude of mode {name}"),
        param: Param::V,
        dim: 1,
        closed: false,
        global: GlobalForm::Free(GlobalInit::Value(0.0)),
        refinable: true,
        initial_control_points: 4,
        bounds: None,
    }
}

/// A sheet z = a(v) + b(v)·t + c(v)·(t² − 1/3), t = 2u − 1, over the
/// rectangle (2v − 1, 0.6·t). The three modes are orthogonal in u, so each
/// curve removes its own share of the error. `c` may only become a curve
/// after `b` (a refinement tree): `a` is the best single refinement, but
/// only the path through the weak `b` unlocks the strong `c`.
fn trap_hierarchy() -> Hierarchy {
    let t = || c(2.0) * u() - c(1.0);
    Hierarchy {
        name: "trap".into(),
        description: "three orthogonal height modes; c refines after b".into(),
        slots: vec![slot_spec("a"), slot_spec("b"), slot_spec("c")],
        surface: [
            c(2.0) * v() - c(1.0),
            c(0.6) * t(),
            slot("a", 0) + slot("b", 0) * t() + slot("c", 0) * (t() * t() - c(1.0 / 3.0)),
        ],
        closed_u: false,
        closed_v: false,
        principal_axes: [0, 1, 2],
        major_length: 2.0,
        try_every_axis: false,
        symmetries: vec![],
        constraints: vec![],
        refinement: vec![Refinement {
            slot: "c".into(),
            after: vec!["b".into()],
        }],
    }
}

fn curve(amplitude: f64, phase: f64) -> SlotValue {
    // Zero-mean wiggle: the root's constants cannot absorb it.
    let ctrl: Vec<f64> = (0..8)
        .map(|i| amplitude * (1.9 * i as f64 + phase).sin())
        .collect();
    SlotValue::Curve(BSpline::open_uniform(1, ctrl).unwrap())
}

fn trap_data() -> Vec<[f64; 3]> {
    let truth = GenerativeModel::new(
        trap_hierarchy(),
        vec![curve(0.15, 0.3), curve(0.13, 1.1), curve(0.87, 2.0)],
        [0.0; 3],
        [1.0, 0.0, 0.0, 0.0],
    )
    .unwrap();
    sample_random(&truth, 4000, 21)
}

fn run(search: Search) -> FitResult {
    let o = FitOptions {
        search,
        ..FitOptions::default()
    };
    Fitter::new(o)
        .fit(&trap_data(), &trap_hierarchy())
        .expect("fit")
}

fn chosen(r: &FitResult) -> (Vec<String>, f64) {
    let mut c = r.model.curve_names();
    c.sort();
    (c, r.stats.cost)
}

fn show(name: &str, r: &FitResult) {
    eprintln!("{name}: chosen {:?}", chosen(r));
    for n in &r.tree {
        eprintln!(
            "  {:?} D {:.4} C {:.4}{}",
            n.curves,
            n.d,
            n.cost,
            if n.chosen { " *" } else { "" }
        );
    }
}

#[test]
fn beam_search_escapes_greedys_trap() {
    let greedy = run(Search::Greedy);
    let beam = run(Search::Beam { width: 2 });
    show("greedy", &greedy);
    show("beam:2", &beam);
    // Greedy takes `a` first and stops there: neither child of `a` pays
    // for its curve.
    assert_eq!(chosen(&greedy).0, ["a"]);
    // Beam keeps `b` too, which unlocks `c`: a lower final cost.
    assert!(
        beam.stats.cost < greedy.stats.cost - 0.005,
        "beam {:?} vs greedy {:?}",
        chosen(&beam),
        chosen(&greedy)
    );
    assert!(chosen(&beam).0.contains(&"c".to_string()));
    // Exhaustive search visits every reachable set: at least as good.
    let ex = run(Search::Exhaustive);
    show("exhaustive", &ex);
    assert!(ex.stats.cost <= beam.stats.cost + 1e-12);
    // Deterministic.
    assert_eq!(run(Search::Beam { width: 2 }).model, beam.model);
}

#[test]
fn search_options_parse_and_exhaustive_is_bounded() {
    assert_eq!("greedy".parse::<Search>(), Ok(Search::Greedy));
    assert_eq!("beam:3".parse::<Search>(), Ok(Search::Beam { width: 3 }));
    assert_eq!("exhaustive".parse::<Search>(), Ok(Search::Exhaustive));
    for bad in ["beam:0", "beam:x", "best"] {
        let e = bad.parse::<Search>().unwrap_err();
        assert!(e.contains(bad) && e.contains("beam:K"), "{e}");
    }
    let o = FitOptions {
        search: Search::Exhaustive,
        max_search_nodes: 4,
        ..FitOptions::default()
    };
    let e = Fitter::new(o)
        .fit(&trap_data(), &trap_hierarchy())
        .unwrap_err()
        .to_string();
    assert!(e.contains("max_search_nodes") && e.contains("beam"), "{e}");
    // A deferred slot has three states (held, free global, curve): the
    // superquadric's three make 27 nodes, over a bound of 16 though 2³ is not.
    let o = FitOptions {
        search: Search::Exhaustive,
        max_search_nodes: 16,
        ..FitOptions::default()
    };
    let h = genscan_fit::hierarchy::builtin::by_name("superquadric").unwrap();
    let e = Fitter::new(o)
        .fit(&trap_data(), &h)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2^0·3^3") && e.contains("max_search_nodes"),
        "{e}"
    );
}
