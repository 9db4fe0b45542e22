//! A Solina–Bajcsy style initialiser for superquadric roots (Solina &
//! Bajcsy 1990, "Recovery of parametric models from range images: the case
//! for superquadrics with global deformations"), used by the fitter to
//! start partial-view fits in the right basin.
//!
//! Φ (eq. 8) needs model samples and nearest neighbours at every step and,
//! fitted to one side of an object, has shallow basins that prefer a
//! smaller model nearer the sensor. The inside–outside function F of a
//! superquadric (with Barr's taper and bend undone analytically) gives a
//! residual per data point with no sampling at all, so many starts are
//! cheap. We use the radial Euclidean distance |x|·(1 − F^(−ε1/2))
//! (Jaklič, Leonardis & Solina 2000, §2.3.3), a far better stand-in for the
//! distance to the surface than Solina's F^ε1 − 1, plus the free-space
//! constraint of a range sensor: points between a datum and its sensor
//! were seen through, so they must lie outside the model.

use rayon::prelude::*;

use crate::dual::Scalar;
use crate::hierarchy::{GlobalForm, GlobalInit, Hierarchy};
use crate::lsq::{levenberg_marquardt, LeastSquares};
use crate::model::{quat_from_matrix, quat_matrix, GenerativeModel, SlotValue};
use crate::visibility::Sensor;

/// Parameters: ε1, ε2, a1, a2, a3, taper, bend_x, bend_y, translation (3),
/// rotation vector (3) relative to the start's rotation.
pub(crate) const NP: usize = 14;
pub(crate) type Params = [f64; NP];

/// How the initialiser runs (sizes at the fitter's unit size).
#[derive(Clone, Debug, PartialEq)]
pub struct InsideOutsideOptions {
    /// Data points used (an even subsample of the cloud).
    pub max_points: usize,
    /// Free-space probes per datum, at these distances toward its sensor.
    pub free_space_steps: Vec<f64>,
    /// Weight of a free-space violation relative to a datum's residual.
    pub free_space_weight: f64,
    /// Exponent pairs (ε1, ε2) each start is tried with.
    pub exponents: Vec<[f64; 2]>,
    /// Levenberg–Marquardt iterations per start.
    pub iterations: usize,
    /// Screening: every start × exponent pair runs `screen_iterations`
    /// on `screen_points` data points; the best `keep` go on.
    pub screen_points: usize,
    pub screen_iterations: usize,
    pub keep: usize,
}

impl Default for InsideOutsideOptions {
    fn default() -> Self {
        InsideOutsideOptions {
            max_points: 400,
            free_space_steps: vec![0.05, 0.15],
            free_space_weight: 1.0,
            exponents: vec![[0.6, 0.6], [0.6, 1.2], [1.2, 0.6], [1.2, 1.2]],
            iterations: 40,
            screen_points: 120,
            screen_iterations: 12,
            keep: 4,
        }
    }
}

/// Slot indices of a superquadric hierarchy.
#[derive(Clone, Copy, Debug)]
struct SlotIx {
    eps: [usize; 2],
    axes: [usize; 3],
    taper: usize,
    bend: [usize; 2],
}

fn slot_ix(h: &Hierarchy) -> Option<SlotIx> {
    if h.surface != crate::hierarchy::superquadric::surface() {
        return None;
    }
    let i = |n: &str| h.slot_index(n);
    Some(SlotIx {
        eps: [i("eps1")?, i("eps2")?],
        axes: [i("a1")?, i("a2")?, i("a3")?],
        taper: i("taper")?,
        bend: [i("bend_x")?, i("bend_y")?],
    })
}

/// Whether `h` has the superquadric surface this initialiser understands.
pub fn applies_to(h: &Hierarchy) -> bool {
    slot_ix(h).is_some()
}

pub(crate) fn matmul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// Rotation matrix of a rotation vector (Rodrigues).
pub(crate) fn rodrigues(w: [f64; 3]) -> [[f64; 3]; 3] {
    let th = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    let k = if th > 1e-12 {
        w.map(|x| x / th)
    } else {
        [0.0, 0.0, 1.0]
    };
    let (s, c) = th.sin_cos();
    let v = 1.0 - c;
    [
        [
            c + k[0] * k[0] * v,
            k[0] * k[1] * v - k[2] * s,
            k[0] * k[2] * v + k[1] * s,
        ],
        [
            k[1] * k[0] * v + k[2] * s,
            c + k[1] * k[1] * v,
            k[1] * k[2] * v - k[0] * s,
        ],
        [
            k[2] * k[0] * v - k[1] * s,
            k[2] * k[1] * v + k[0] * s,
            c + k[2] * k[2] * v,
        ],
    ]
}

/// A start: its rotation, scale (|q|²) and parameters.
struct Start {
    r0: [[f64; 3]; 3],
    scale: f64,
}

/// Signed radial distance of `y` (positive outside), in the cloud's units.
pub(crate) fn radial(p: &Params, r: &[[f64; 3]; 3], scale: f64, y: [f64; 3]) -> f64 {
    let [e1, e2, a1, a2, a3, taper, bx, by, tx, ty, tz, ..] = *p;
    let d = [y[0] - tx, y[1] - ty, y[2] - tz];
    // Canonical (deformed) coordinates: Rᵀd / scale.
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        *xk = (r[0][k] * d[0] + r[1][k] * d[1] + r[2][k] * d[2]) / scale;
    }
    // Undo Barr's bend: a rotation by γ = k·z about the line at 1/k along
    // the bend direction (see hierarchy::superquadric).
    let k = (bx * bx + by * by).sqrt();
    if k > 1e-9 {
        let (cx, cy) = (bx / k, by / k);
        let along = cx * x[0] + cy * x[1];
        let perp = -cy * x[0] + cx * x[1];
        let (rho_c, zb) = (1.0 / k - along, x[2]);
        let gamma = zb.atan2(rho_c);
        let rho = (rho_c * rho_c + zb * zb).sqrt();
        let r_orig = 1.0 / k - rho;
        x = [cx * r_orig - cy * perp, cy * r_orig + cx * perp, gamma / k];
    }
    // Undo the taper: x and y were scaled by 1 + t·z/a3.
    let st = (1.0 + taper * x[2] / a3).max(0.05);
    x[0] /= st;
    x[1] /= st;
    scale * radial_distance([e1, e2], [a1, a2, a3], x)
}

/// Signed radial distance |x|·(1 − F(x)^(−ε1/2)) of `x` (canonical,
/// undeformed coordinates) from the superquadric with exponents `eps` and
/// semi-axes `axes`, F its inside–outside function. F is formed from the
/// logarithms of its terms (log-sum-exp): at ε near 0 the powers
/// |x/a|^(2/ε) over- and underflow although F^(−ε1/2) is an ordinary
/// number. Generic over the scalar so dual numbers give its gradient.
pub(crate) fn radial_distance<S: Scalar>(eps: [S; 2], axes: [S; 3], x: [S; 3]) -> S {
    let [e1, e2] = eps;
    let two = S::cst(2.0);
    let ln = |k: usize| (x[k] / axes[k]).abs().ln();
    let lse = |a: S, b: S| {
        let m = if a.re() > b.re() { a } else { b };
        m + ((a - m).exp() + (b - m).exp()).ln()
    };
    let lxy = lse(two / e2 * ln(0), two / e2 * ln(1));
    let lf = lse(e2 / e1 * lxy, two / e1 * ln(2));
    let len = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
    // At the centre F vanishes: the point is a whole |x| inside.
    if lf.re() < -600.0 {
        return -len;
    }
    len * (S::cst(1.0) - (S::cst(-0.5) * e1 * lf).exp())
}

/// The distance of `x` from the tangent plane where its ray from the
/// centre meets the surface: the radial distance times the cosine between
/// the ray and the surface normal, cos = (2/ε1)·F/(|x|·|∇F|) (F is
/// homogeneous of degree 2/ε1 along rays, so the normal's direction is the
/// same at x and on the surface). To first order the Euclidean distance
/// near the surface; the radial distance alone inflates it by 1/cos where
/// rays meet the surface obliquely (the long faces of an elongated
/// shape), which biases a fit toward shapes that make those rays steep.
pub(crate) fn tangent_distance<S: Scalar>(eps: [S; 2], axes: [S; 3], x: [S; 3]) -> S {
    let [e1, e2] = eps;
    let (one, two) = (S::cst(1.0), S::cst(2.0));
    let l = |k: usize| (x[k] / axes[k]).abs().ln();
    let (l0, l1, l2) = (l(0), l(1), l(2));
    let lse = |a: S, b: S| {
        let m = if a.re() > b.re() { a } else { b };
        m + ((a - m).exp() + (b - m).exp()).ln()
    };
    let lg = lse(two / e2 * l0, two / e2 * l1);
    let lf = lse(e2 / e1 * lg, two / e1 * l2);
    if lf.re() < -600.0 {
        let len = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
        return -len;
    }
    // ln of the gradient's components over 2/ε1.
    let k = e2 / e1 - one;
    let hx = k * lg + (two / e2 - one) * l0 - axes[0].ln();
    let hy = k * lg + (two / e2 - one) * l1 - axes[1].ln();
    let hz = (two / e1 - one) * l2 - axes[2].ln();
    let ln_grad = S::cst(0.5) * lse(lse(two * hx, two * hy), two * hz);
    (one - (S::cst(-0.5) * e1 * lf).exp()) * (lf - ln_grad).exp()
}

/// Keeps the parameters where the surface is defined and the undoing of
/// the deformations is one-to-one.
fn clamp(p: &mut Params) {
    p[0] = p[0].clamp(0.1, 1.9);
    p[1] = p[1].clamp(0.1, 1.9);
    for a in &mut p[2..5] {
        *a = a.clamp(0.02, 10.0);
    }
    p[5] = p[5].clamp(-0.9, 0.9);
    let k = (p[6] * p[6] + p[7] * p[7]).sqrt();
    let kmax = 0.8 / p[2].max(p[3]).max(1e-3);
    if k > kmax {
        p[6] *= kmax / k;
        p[7] *= kmax / k;
    }
}

struct Data<'a> {
    pts: &'a [[f64; 3]],
    /// Free-space probes (points that must be outside).
    probes: Vec<[f64; 3]>,
    w_fs: f64,
}

fn residuals(p: &Params, s: &Start, data: &Data, out: &mut Vec<f64>) {
    out.clear();
    let r = matmul(&s.r0, &rodrigues([p[11], p[12], p[13]]));
    for y in data.pts {
        out.push(radial(p, &r, s.scale, *y));
    }
    for q in &data.probes {
        out.push(data.w_fs * radial(p, &r, s.scale, *q).min(0.0));
    }
}

/// The radial-distance problem of one start.
struct StartProblem<'a> {
    start: &'a Start,
    data: &'a Data<'a>,
}

impl LeastSquares<NP> for StartProblem<'_> {
    fn residuals(&self, p: &Params, out: &mut Vec<f64>) {
        residuals(p, self.start, self.data, out);
    }
    fn project(&self, p: &mut Params) {
        clamp(p);
    }
}

/// Levenberg–Marquardt on the residuals (forward-difference Jacobian);
/// returns the RMS residual and the parameters.
fn solve(p: Params, s: &Start, data: &Data, iterations: usize) -> (f64, Params) {
    let mut problem = StartProblem { start: s, data };
    let (cost, p) = levenberg_marquardt(&mut problem, p, iterations, 1e-7);
    let n = data.pts.len() + data.probes.len();
    ((cost / n.max(1) as f64).sqrt(), p)
}

/// Fits deformed superquadrics to `pts` by the radial distance and the
/// sensors' free space, from every start × every exponent pair of
/// `opts`. Each start is a model of a superquadric hierarchy (its pose,
/// scale and semi-axes are used). Returns (RMS residual, full model with
/// taper and bend released as globals), best first; empty when `starts`
/// are not superquadrics ([`applies_to`]).
pub fn inside_outside_fits(
    pts: &[[f64; 3]],
    sensors: &[Sensor],
    starts: &[GenerativeModel],
    opts: &InsideOutsideOptions,
) -> Vec<(f64, GenerativeModel)> {
    let Some(first) = starts.first() else {
        return vec![];
    };
    let Some(ix) = slot_ix(&first.hierarchy) else {
        return vec![];
    };
    let screen_pts = subsample(pts, opts.screen_points);
    let screen = data_for(&screen_pts, sensors, opts);
    let full_pts = subsample(pts, opts.max_points);
    let full = data_for(&full_pts, sensors, opts);
    let jobs: Vec<(usize, [f64; 2])> = (0..starts.len())
        .flat_map(|i| opts.exponents.iter().map(move |&e| (i, e)))
        .collect();
    let mut screened: Vec<(f64, usize, Params)> = jobs
        .par_iter()
        .filter_map(|&(i, e)| {
            let (s, p) = start_params(&starts[i], ix, e)?;
            let (cost, p) = solve(p, &s, &screen, opts.screen_iterations);
            cost.is_finite().then_some((cost, i, p))
        })
        .collect();
    screened.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    screened.truncate(opts.keep.max(1));
    let mut out: Vec<(f64, GenerativeModel)> = screened
        .par_iter()
        .filter_map(|&(_, i, p)| {
            let m = &starts[i];
            let (s, _) = start_params(m, ix, [1.0, 1.0])?;
            let (cost, p) = solve(p, &s, &full, opts.iterations);
            if !cost.is_finite() {
                return None;
            }
            Some((cost, full_model(m, ix, &s, &p)?))
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

fn subsample(pts: &[[f64; 3]], n: usize) -> Vec<[f64; 3]> {
    let stride = pts.len().div_ceil(n.max(1)).max(1);
    pts.iter().step_by(stride).copied().collect()
}

/// The data of one solve: the points and their free-space probes.
fn data_for<'a>(sub: &'a [[f64; 3]], sensors: &[Sensor], opts: &InsideOutsideOptions) -> Data<'a> {
    let mut probes = Vec::new();
    for y in sub {
        // Each datum was seen by the nearest sensor (a single view: the one).
        let Some(o) = sensors
            .iter()
            .map(|s| s.origin)
            .min_by(|a, b| dist2(*a, *y).total_cmp(&dist2(*b, *y)))
        else {
            break;
        };
        let l = dist2(o, *y).sqrt();
        if !(l > 1e-9) {
            continue;
        }
        for &t in &opts.free_space_steps {
            probes.push([0, 1, 2].map(|k| y[k] + t * (o[k] - y[k]) / l));
        }
    }
    Data {
        pts: sub,
        probes,
        w_fs: opts.free_space_weight,
    }
}

/// The start's frame and its parameters with exponents `e`.
fn start_params(m: &GenerativeModel, ix: SlotIx, e: [f64; 2]) -> Option<(Start, Params)> {
    slot_ix(&m.hierarchy)?;
    let g = |k: usize| match m.slots[k] {
        SlotValue::Global(x) => Some(x),
        SlotValue::Curve(_) => None,
    };
    let q = m.quaternion;
    let scale = q.iter().map(|x| x * x).sum::<f64>();
    let r0 = quat_matrix(q).map(|row| row.map(|x| x / scale));
    let mut p: Params = [0.0; NP];
    p[0] = e[0];
    p[1] = e[1];
    for k in 0..3 {
        p[2 + k] = g(ix.axes[k])?;
    }
    p[5] = g(ix.taper)?;
    p[6] = g(ix.bend[0])?;
    p[7] = g(ix.bend[1])?;
    p[8..11].copy_from_slice(&m.translation);
    clamp(&mut p);
    Some((Start { r0, scale }, p))
}

/// The start `m` with the fitted parameters, taper and bend released.
fn full_model(m: &GenerativeModel, ix: SlotIx, s: &Start, p: &Params) -> Option<GenerativeModel> {
    let mut full = m.clone();
    for spec in &mut full.hierarchy.slots {
        if let GlobalForm::Deferred(x) = spec.global {
            spec.global = GlobalForm::Free(GlobalInit::Released(x));
        }
    }
    let mut set = |k: usize, x: f64| full.slots[k] = SlotValue::Global(x);
    set(ix.eps[0], p[0]);
    set(ix.eps[1], p[1]);
    for k in 0..3 {
        set(ix.axes[k], p[2 + k]);
    }
    set(ix.taper, p[5]);
    set(ix.bend[0], p[6]);
    set(ix.bend[1], p[7]);
    full.translation = [p[8], p[9], p[10]];
    let r = matmul(&s.r0, &rodrigues([p[11], p[12], p[13]]));
    full.quaternion = quat_from_matrix(r).map(|x| x * s.scale.sqrt());
    full.validate().ok()?;
    Some(full)
}

fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::truth::{superquadric_with, SuperquadricShape};

    /// The radial distance is 0 on the deformed surface, negative inside,
    /// positive outside.
    #[test]
    fn radial_distance_vanishes_on_the_deformed_surface() {
        let shape = SuperquadricShape {
            eps: [0.7, 1.2],
            axes: [0.6, 0.45, 1.0],
            taper: 0.25,
            bend: [0.2, -0.15],
        };
        let q = [0.9f64, 0.3, -0.2, 0.1];
        let m = superquadric_with(&shape, [0.3, -0.2, 0.5], q);
        let scale = q.iter().map(|x| x * x).sum::<f64>();
        let r = quat_matrix(q).map(|row| row.map(|x| x / scale));
        let p: Params = [
            0.7, 1.2, 0.6, 0.45, 1.0, 0.25, 0.2, -0.15, 0.3, -0.2, 0.5, 0.0, 0.0, 0.0,
        ];
        let c = m.to_world([0.0, 0.0, 0.0]);
        for &(u, v) in &[(0.1, 0.3), (0.6, 0.5), (0.85, 0.8), (0.33, 0.15)] {
            let x = m.eval(u, v);
            assert!(radial(&p, &r, scale, x).abs() < 1e-9 * scale);
            let inner = [0, 1, 2].map(|k| c[k] + 0.9 * (x[k] - c[k]));
            let outer = [0, 1, 2].map(|k| c[k] + 1.1 * (x[k] - c[k]));
            assert!(radial(&p, &r, scale, inner) < 0.0);
            assert!(radial(&p, &r, scale, outer) > 0.0);
        }
    }
}
