//! Fig. 6: a noisy sphere/torus blend with a variable cross-section is
//! recovered with the noise removed.

use genscan_fit::hierarchy::builtin;
use genscan_fit::metrics::{error_percent, major_axis_length, sample_random};
use genscan_fit::recognise::{FitOptions, Fitter};
use genscan_fit::truth;
use rand::{RngExt, SeedableRng};

/// The fit's error (% of the major axis), the noise σ (same units) and
/// the node reached.
fn fit_noisy_blend() -> (f64, f64, Vec<String>) {
    let t = truth::blend();
    let major = major_axis_length(&t);
    // σ per coordinate = 0.5 % of the major axis (0.4 mm on 80 mm).
    let sigma = 0.005 * major;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
    let mut gauss = move || {
        let (a, b): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random::<f64>());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    let points: Vec<[f64; 3]> = sample_random(&t, 6000, 3)
        .into_iter()
        .map(|p| p.map(|x| x + sigma * gauss()))
        .collect();
    let h = builtin::by_name("blend").unwrap();
    let r = Fitter::new(FitOptions::default())
        .fit(&points, &h)
        .expect("fit succeeds");
    let e = error_percent(&t, &r.model);
    let noise = 100.0 * sigma / major;
    eprintln!(
        "blend: node {:?}, error {e:.3} % of the major axis vs noise σ {noise:.3} %, {} parameters, {:.2} s\n tree {:?}",
        r.model.node_names(),
        r.stats.parameters,
        r.stats.seconds,
        r.tree.iter().map(|n| (n.curves.join("+"), n.cost)).collect::<Vec<_>>()
    );
    let mut node = r.model.node_names();
    node.sort();
    (e, noise, node)
}

#[test]
fn noisy_blend_is_recovered_below_the_noise_level() {
    let (e, noise, node) = fit_noisy_blend();
    // The root is the sphere; the blend curve is needed for the hole.
    // (β(u) alone also takes up most of the ridged cross-section: the
    // blend of two fixed meridians is a free curve in the (ρ, z) plane
    // wherever they differ, so C(u) rarely pays its Q.)
    assert!(node.contains(&"blend".to_string()), "{node:?}");
    // The surface is closer to the truth than half the noise.
    assert!(e < 0.5 * noise, "error {e:.3} % vs noise {noise:.3} %");
}
