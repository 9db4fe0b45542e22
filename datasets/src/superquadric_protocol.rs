//! The partial-view superquadric protocol of Liu et al., "Robust and
//! Accurate Superquadric Recovery: a Probabilistic Approach" (CVPR 2022,
//! EMS): random superquadrics, surfaces sampled near-uniformly by arclength
//! as a spherical product of two superellipses, a cap kept as the points
//! nearest to a random surface point, uniform noise and optional outliers;
//! with the truth and the protocol's success measure.
//!
//! Shapes: ε1, ε2 = 2·rand + 0.004, semi-axes 2·rand + 0.5, a uniformly
//! random rotation (Shoemake's quaternion) and a random translation in
//! [−1, 1]³. The truth is a [`GenerativeModel`] of the superquadric
//! hierarchy (undeformed), so every fitter's result compares with it by
//! [`genscan_fit::metrics::chamfer`].

use std::f64::consts::PI;

use genscan_fit::metrics::chamfer;
use genscan_fit::truth::{superquadric_with, SuperquadricShape};
use genscan_fit::GenerativeModel;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::DatasetError;

/// How a trial is generated (the defaults are EMS's demo settings at 50 %
/// missing).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProtocolOptions {
    /// Fraction of the sampled surface left out, in [0, 1).
    pub missing: f64,
    /// Arclength step of the superellipse samplers (canonical units).
    pub arclength: f64,
    /// Uniform noise per coordinate, ±`noise`·a1.
    pub noise: f64,
    /// Outliers added, as a fraction of the kept points, uniform in the
    /// true surface's bounding box enlarged 1.5× about its centre.
    pub outliers: f64,
}

impl Default for ProtocolOptions {
    fn default() -> Self {
        ProtocolOptions {
            missing: 0.5,
            arclength: 0.2,
            noise: 0.05,
            outliers: 0.0,
        }
    }
}

impl ProtocolOptions {
    /// Refuses options outside the protocol's domain.
    pub fn validate(&self) -> Result<(), DatasetError> {
        let bad = |field: &str, message: &str| {
            Err(DatasetError::InvalidScene {
                field: format!("superquadric protocol: {field}"),
                message: message.into(),
            })
        };
        if !(0.0..1.0).contains(&self.missing) {
            return bad("missing", "must be in [0, 1)");
        }
        if !(self.arclength > 0.0 && self.arclength <= 1.0) {
            return bad("arclength", "must be in (0, 1]");
        }
        if !(self.noise >= 0.0 && self.noise.is_finite()) {
            return bad("noise", "must be a finite number ≥ 0");
        }
        if !(self.outliers >= 0.0 && self.outliers <= 10.0) {
            return bad("outliers", "must be in [0, 10]");
        }
        Ok(())
    }
}

/// One trial: the true superquadric and the cloud a fitter sees.
#[derive(Clone, Debug)]
pub struct SuperquadricTrial {
    pub shape: SuperquadricShape,
    /// The truth (superquadric hierarchy, undeformed, unit scale).
    pub truth: GenerativeModel,
    /// Noisy cap points, then outliers.
    pub points: Vec<[f64; 3]>,
    /// How many of `points` are outliers (the last ones).
    pub outliers: usize,
    /// Points the whole sampled surface had before the cap was cut.
    pub surface_points: usize,
}

impl SuperquadricTrial {
    /// The largest true semi-axis (the protocol's unit of error).
    pub fn largest_axis(&self) -> f64 {
        self.shape.axes.iter().cloned().fold(0.0, f64::max)
    }

    /// The protocol's error of a recovered model: the symmetric Chamfer
    /// distance between it and the true surface over the largest true
    /// semi-axis.
    pub fn error(&self, recovered: &GenerativeModel) -> f64 {
        chamfer(&self.truth, recovered, 48) / self.largest_axis()
    }
}

/// The protocol's success threshold on [`SuperquadricTrial::error`].
pub const SUCCESS_ERROR: f64 = 0.05;

/// Generates the trial of `seed`.
pub fn trial(seed: u64, opts: &ProtocolOptions) -> Result<SuperquadricTrial, DatasetError> {
    opts.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut uni = || rng.random_range(0.0..1.0);
    let eps = [2.0 * uni() + 0.004, 2.0 * uni() + 0.004];
    let axes = [2.0 * uni() + 0.5, 2.0 * uni() + 0.5, 2.0 * uni() + 0.5];
    let q = random_rotation([uni(), uni(), uni()]);
    let t = [2.0 * uni() - 1.0, 2.0 * uni() - 1.0, 2.0 * uni() - 1.0];
    let shape = SuperquadricShape {
        eps,
        axes,
        taper: 0.0,
        bend: [0.0, 0.0],
    };
    let truth = superquadric_with(&shape, t, q);
    let canonical = spherical_product_samples(eps, axes, opts.arclength);
    let surface: Vec<[f64; 3]> = canonical.iter().map(|&x| truth.to_world(x)).collect();
    let n = surface.len();
    let keep = ((n as f64) * (1.0 - opts.missing)).floor() as usize;
    let centre = surface[rng.random_range(0..n)];
    let mut order: Vec<(f64, usize)> = surface
        .iter()
        .enumerate()
        .map(|(i, p)| (dist2(*p, centre), i))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let amp = opts.noise * axes[0];
    let mut points: Vec<[f64; 3]> = order[..keep]
        .iter()
        .map(|&(_, i)| surface[i].map(|x| x + amp * (2.0 * rng.random_range(0.0..1.0) - 1.0)))
        .collect();
    let n_out = (opts.outliers * keep as f64).round() as usize;
    let (lo, hi) = bounding_box(&surface);
    for _ in 0..n_out {
        points.push([0, 1, 2].map(|k| {
            let (c, h) = (0.5 * (lo[k] + hi[k]), 0.75 * (hi[k] - lo[k]));
            c + h * (2.0 * rng.random_range(0.0..1.0) - 1.0)
        }));
    }
    Ok(SuperquadricTrial {
        shape,
        truth,
        points,
        outliers: n_out,
        surface_points: n,
    })
}

/// A uniformly random rotation from three uniforms (Shoemake 1992), as a
/// unit quaternion (w, x, y, z).
fn random_rotation(u: [f64; 3]) -> [f64; 4] {
    let (a, b) = ((1.0 - u[0]).sqrt(), u[0].sqrt());
    let (t1, t2) = (2.0 * PI * u[1], 2.0 * PI * u[2]);
    [b * t2.cos(), a * t1.sin(), a * t1.cos(), b * t2.sin()]
}

/// Canonical surface samples of the superquadric: the spherical product of
/// the profile superellipse (semi-axes ā = (a1 + a2)/2 and a3, exponent ε1)
/// and, at each of its latitudes, the cross-section ring (a1, a2, exponent
/// ε2) scaled by the latitude's radius c and sampled with step `step`/c, so
/// neighbours lie about `step` apart on the surface everywhere (the rings
/// do not crowd toward the poles; each pole is one sample).
pub fn spherical_product_samples(eps: [f64; 2], axes: [f64; 3], step: f64) -> Vec<[f64; 3]> {
    let abar = 0.5 * (axes[0] + axes[1]);
    let profile = superellipse_half(eps[0], [abar, axes[2]], step);
    let mut out = Vec::new();
    for &[x, z] in &profile {
        let c = x / abar;
        if c < 1e-9 {
            out.push([0.0, 0.0, z]);
            continue;
        }
        for [px, py] in superellipse_full(eps[1], [axes[0], axes[1]], step / c) {
            out.push([c * px, c * py, z]);
        }
    }
    out
}

/// Dense parameter steps per half quadrant when measuring arclength.
const DENSE: usize = 1024;

/// A point of the superellipse |x/a|^(2/ε) + |y/b|^(2/ε) = 1 in its first
/// quadrant at τ ∈ [0, 2]: up to τ = 1 the half from (a, 0) to the
/// diagonal point, parametrised by y = b·t, t = τ·t1; beyond, the half from
/// the diagonal to (0, b), parametrised by x = a·t, t = (2 − τ)·t1; with
/// t1 = 2^(−ε/2) the diagonal's coordinate. Each half's other coordinate,
/// (1 − t^(2/ε))^(ε/2), stays above 2^(−ε/2) and its slope bounded, so a
/// uniform τ grid resolves both the flat sides and the corner of a
/// box-like superellipse (ε → 0), where the angle θ of (cos^ε θ, sin^ε θ)
/// crowds a whole side into an interval below machine precision.
fn quadrant_point(eps: f64, [a, b]: [f64; 2], tau: f64) -> [f64; 2] {
    let t1 = 2f64.powf(-0.5 * eps);
    let other = |t: f64| (1.0 - t.powf(2.0 / eps)).max(0.0).powf(0.5 * eps);
    if tau <= 1.0 {
        let t = tau * t1;
        [a * other(t), b * t]
    } else {
        let t = (2.0 - tau).max(0.0) * t1;
        [a * t, b * other(t)]
    }
}

/// The first quadrant from (a, 0) to (0, b), both included, at equal
/// arclength steps of at most `step` (Pilu & Fisher 1995 sample by angle;
/// the arclength here is measured on a dense polyline and every sample is
/// evaluated on the curve itself).
fn quadrant(eps: f64, ab: [f64; 2], step: f64) -> Vec<[f64; 2]> {
    let n = 2 * DENSE;
    let taus: Vec<f64> = (0..=n).map(|i| 2.0 * i as f64 / n as f64).collect();
    let pts: Vec<[f64; 2]> = taus.iter().map(|&t| quadrant_point(eps, ab, t)).collect();
    let mut cum = vec![0.0];
    for w in pts.windows(2) {
        let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        cum.push(cum[cum.len() - 1] + d);
    }
    let total = cum[n];
    let segments = ((total / step).ceil() as usize).max(1);
    let mut out = Vec::with_capacity(segments + 1);
    let mut j = 0;
    for k in 0..=segments {
        let s = total * k as f64 / segments as f64;
        while j + 1 < n && cum[j + 1] < s {
            j += 1;
        }
        let span = cum[j + 1] - cum[j];
        let f = if span > 0.0 {
            ((s - cum[j]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(quadrant_point(
            eps,
            ab,
            taus[j] + f * (taus[j + 1] - taus[j]),
        ));
    }
    out
}

/// The right half (x ≥ 0) of the superellipse, bottom to top, both poles
/// included.
fn superellipse_half(eps: f64, ab: [f64; 2], step: f64) -> Vec<[f64; 2]> {
    let q = quadrant(eps, ab, step);
    let mut out: Vec<[f64; 2]> = q.iter().rev().map(|&[x, y]| [x, -y]).collect();
    out.extend(q.iter().skip(1));
    out
}

/// The whole superellipse, once round, counter-clockwise from (a, 0).
fn superellipse_full(eps: f64, ab: [f64; 2], step: f64) -> Vec<[f64; 2]> {
    let q = quadrant(eps, ab, step);
    let m = q.len() - 1;
    let mut out = Vec::with_capacity(4 * m);
    out.extend(q[..m].iter().copied());
    out.extend(q[1..].iter().rev().map(|&[x, y]| [-x, y]));
    out.extend(q[..m].iter().map(|&[x, y]| [-x, -y]));
    out.extend(q[1..].iter().rev().map(|&[x, y]| [x, -y]));
    out
}

fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum()
}

fn bounding_box(p: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for x in p {
        for k in 0..3 {
            lo[k] = lo[k].min(x[k]);
            hi[k] = hi[k].max(x[k]);
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Barr's inside–outside function, its cross-section term summed in
    /// log space: |x|^(2/ε2) underflows at ε2 near 0 although its power
    /// ε2/ε1 brings it back to an ordinary number.
    fn inside_outside(eps: [f64; 2], a: [f64; 3], x: [f64; 3]) -> f64 {
        let ln = |v: f64, s: f64| (v / s).abs().ln();
        let (l0, l1) = (ln(x[0], a[0]), ln(x[1], a[1]));
        let m = l0.max(l1);
        let xy = if m == f64::NEG_INFINITY {
            0.0
        } else {
            let k = 2.0 / eps[1];
            let sum_ln = k * m + ((k * (l0 - m)).exp() + (k * (l1 - m)).exp()).ln();
            (sum_ln * eps[1] / eps[0]).exp()
        };
        xy + (x[2] / a[2]).abs().powf(2.0 / eps[0])
    }

    /// Samples lie on the surface, neighbours along a superellipse are
    /// about one step apart, and the count is what the protocol expects.
    #[test]
    fn arclength_samples_lie_on_the_surface_evenly_spaced() {
        for (eps, axes) in [
            ([1.0, 1.0], [1.0, 1.0, 1.0]),
            ([0.1, 1.7], [2.3, 0.6, 1.4]),
            ([1.9, 0.004], [0.5, 2.5, 0.9]),
        ] {
            let s = spherical_product_samples(eps, axes, 0.2);
            for x in &s {
                let f = inside_outside(eps, axes, *x);
                assert!(
                    (f.powf(eps[0] / 2.0) - 1.0).abs() < 1e-6,
                    "{eps:?} {axes:?}: {x:?} F = {f}"
                );
            }
            // Equal arclength steps: every chord, the closing one too, is
            // at most one step and none far shorter (a chord across a sharp
            // corner is down to 1/√2 of its arc), box-like rings
            // (ε2 = 0.004, flat sides and sharp corners) included.
            let mut ring = superellipse_full(eps[1], [axes[0], axes[1]], 0.2);
            ring.push(ring[0]);
            let gaps: Vec<f64> = ring
                .windows(2)
                .map(|w| ((w[0][0] - w[1][0]).powi(2) + (w[0][1] - w[1][1]).powi(2)).sqrt())
                .collect();
            let max = gaps.iter().cloned().fold(0.0, f64::max);
            let min = gaps.iter().cloned().fold(f64::INFINITY, f64::min);
            assert!(
                max <= 0.2 + 1e-9 && min > 0.05,
                "{eps:?} {axes:?}: gaps from {min} to {max}"
            );
            // Neighbours on the surface are about a step apart: every
            // sample has another within 1.5 steps.
            for (i, x) in s.iter().enumerate() {
                let nn = s
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != i)
                    .map(|(_, y)| dist2(*x, *y))
                    .fold(f64::INFINITY, f64::min)
                    .sqrt();
                assert!(
                    nn <= 0.3,
                    "{eps:?} {axes:?}: {x:?} is {nn} from the nearest"
                );
            }
            assert!(s.len() > 100 && s.len() < 10_000, "{}", s.len());
        }
    }

    /// The cap keeps floor(N·(1 − missing)) points, all within the noise of
    /// the true surface, and the same seed gives the same trial.
    #[test]
    fn trials_are_seeded_caps_of_the_true_surface() {
        let o = ProtocolOptions {
            missing: 0.7,
            outliers: 0.1,
            ..ProtocolOptions::default()
        };
        let a = trial(3, &o).unwrap();
        let b = trial(3, &o).unwrap();
        assert_eq!(a.points, b.points);
        let keep = (a.surface_points as f64 * 0.3).floor() as usize;
        assert_eq!(a.points.len(), keep + a.outliers);
        assert_eq!(a.outliers, (0.1 * keep as f64).round() as usize);
        // The metric's own bias (triangle centroids lie off a curved
        // surface) stays far below the 5 % success threshold.
        let own = a.error(&a.truth);
        assert!(own < 5e-3, "the truth is {own} from itself");
        let bad = ProtocolOptions { missing: 1.0, ..o };
        assert!(trial(0, &bad).is_err());
    }
}
