//! Partial views: truth models seen from one sensor only, fitted
//! with and without the visibility-aware error. Errors are against the
//! whole true surface, as % of its major axis.

use genscan_fit::hierarchy::builtin;
use genscan_fit::metrics::{error_percent, major_axis_length};
use genscan_fit::recognise::{FitOptions, Fitter};
use genscan_fit::visibility::visible_points;
use genscan_fit::{truth, GenerativeModel, Hierarchy, Light, Sensor, VisibilityOptions};

/// Points of `m` a sensor looking from `dir` (far away) sees: random
/// surface samples that face it (two-sided, not grazing) and are not hidden
/// behind the truth's own dense tessellation; with a lamp in direction
/// `light` (far away), only those it lights too.
fn single_view(
    m: &GenerativeModel,
    dir: [f64; 3],
    light: Option<[f64; 3]>,
    n: usize,
) -> (Vec<[f64; 3]>, Sensor) {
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
    let far = |d: [f64; 3]| {
        let k = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        [0, 1, 2].map(|i| c[i] + l * d[i] / k)
    };
    let mut sensor = Sensor::at(far(dir));
    if let Some(d) = light {
        sensor = sensor.with_light(Light::at(far(d)));
    }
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
    let (pts, sensor) = single_view(&t, dir, None, 16_000);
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

// From one view the visibility-aware error must beat the symmetric one by
// a clear margin; ≤ 1 % from a single view is not reached yet
// (recognition leaves a curve out: the banana's cross-section, the spoon's
// depth).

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

/// A view lit from the side (a shadow scanner's lamp, a projector off the
/// camera's axis) measures only what is seen *and* lit. Told about the
/// light, the error leaves the unlit surface out as well; told only about
/// the camera, it charges the model for surface that was seen but dark.
/// Measured: 3.00 % vs 4.13 % and 2.43 % vs 4.09 % for these two lamps;
/// of five lamp directions tried, one (lighting from behind the banana,
/// 2 200 points left) came out worse with the light, 14.4 % vs 11.3 %.
#[test]
fn banana_single_view_lit_from_the_side_is_better_with_its_light() {
    let t = truth::banana();
    let h = builtin::banana();
    for lamp in [[1.0, 0.2, 0.6], [-0.4, 1.0, 0.6]] {
        let (pts, sensor) = single_view(&t, [0.3, 0.2, 1.0], Some(lamp), 16_000);
        let camera_only = Sensor {
            light: None,
            ..sensor.clone()
        };
        let f = Fitter::new(FitOptions::default());
        let lit = f
            .fit_with_sensors(&pts, std::slice::from_ref(&sensor), &h)
            .expect("fit with camera and light");
        let cam = f
            .fit_with_sensors(&pts, std::slice::from_ref(&camera_only), &h)
            .expect("fit with the camera only");
        let (el, ec) = (error_percent(&t, &lit.model), error_percent(&t, &cam.model));
        eprintln!(
            "banana single view, lamp toward {lamp:?} ({} points): camera + light {el:.3} % {:?}, camera only {ec:.3} % {:?}",
            pts.len(),
            lit.model.curve_names(),
            cam.model.curve_names()
        );
        assert!(
            el < 0.8 * ec,
            "lamp {lamp:?}: camera + light {el:.3} % vs camera only {ec:.3} %"
        );
    }
}
