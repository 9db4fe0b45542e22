//! Partial views (issue 9): truth models seen from one sensor only, fitted
//! with and without the visibility-aware error. Errors are against the
//! whole true surface, as % of its major axis.

use genscan_fit::hierarchy::builtin;
use genscan_fit::metrics::{error_percent, major_axis_length};
use genscan_fit::recognise::{FitOptions, Fitter};
use genscan_fit::visibility::visible_points;
use genscan_fit::{truth, GenerativeModel, Hierarchy, Sensor, VisibilityOptions};

/// Points of `m` a sensor looking from `dir` (far away) sees: random
/// surface samples that face it (two-sided, not grazing) and are not hidden
/// behind the truth's own dense tessellation.
fn single_view(m: &GenerativeModel, dir: [f64; 3], n: usize) -> (Vec<[f64; 3]>, Sensor) {
    let mut s = 0x2545_F491_4F6C_DD1Du64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut pts, mut nrm) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let (u, v) = (next(), next());
        pts.push(m.eval(u, v));
        nrm.push(m.normal(u, v));
    }
    let c = m.eval(0.5, 0.5);
    let l = 4.0 * major_axis_length(m);
    let k = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
    let sensor = Sensor::at([
        c[0] + l * dir[0] / k,
        c[1] + l * dir[1] / k,
        c[2] + l * dir[2] / k,
    ]);
    let opts = VisibilityOptions {
        resolution: 400,
        min_cos: 0.15,
        depth_tolerance: 1e-3 * l,
    };
    let vis = visible_points(
        &pts,
        &nrm,
        &m.tessellate(200, 200),
        std::slice::from_ref(&sensor),
        &opts,
    );
    let seen: Vec<[f64; 3]> = pts
        .iter()
        .zip(&vis)
        .filter(|(_, v)| **v)
        .map(|(p, _)| *p)
        .collect();
    (seen, sensor)
}

/// Fits one view with and without the sensor; returns both errors (%).
fn case(name: &str, t: GenerativeModel, h: Hierarchy, dir: [f64; 3]) -> (f64, f64) {
    let (pts, sensor) = single_view(&t, dir, 16_000);
    let f = Fitter::new(FitOptions::default());
    let with = f
        .fit_with_sensors(&pts, std::slice::from_ref(&sensor), &h)
        .expect("fit with visibility");
    let without = f.fit(&pts, &h).expect("fit without visibility");
    let (ew, eo) = (
        error_percent(&t, &with.model),
        error_percent(&t, &without.model),
    );
    eprintln!(
        "{name} single view ({} points): with visibility {ew:.3} % {:?}, without {eo:.3} % {:?}",
        pts.len(),
        with.model.curve_names(),
        without.model.curve_names()
    );
    (ew, eo)
}

// The aim is ≤ 1 % from one view; not reached (see the report):
// measured with visibility 2.54 % (banana) and 2.50 % (spoon), without it
// 5.21 % and 2.67 %. Recognition leaves a curve out in both (the banana's
// cross-section, the spoon's depth); with the full node forced (q = 0) the
// errors are 1.83 % vs 5.78 % and 1.33 % vs 2.29 %. These tests hold the
// measured gain.

#[test]
fn banana_single_view_is_much_better_with_visibility() {
    let (ew, eo) = case(
        "banana",
        truth::banana(),
        builtin::banana(),
        [0.3, 0.2, 1.0],
    );
    assert!(ew <= 3.0 && ew < 0.6 * eo, "banana: {ew:.3} vs {eo:.3} %");
}

#[test]
fn spoon_single_view_is_better_with_visibility() {
    let (ew, eo) = case("spoon", truth::spoon(), builtin::spoon(), [0.3, 1.0, 0.4]);
    assert!(ew <= 3.0 && ew < eo, "spoon: {ew:.3} vs {eo:.3} %");
}
