//! Probabilistic superquadric recovery from one partial view, after Liu et
//! al., "Robust and Accurate Superquadric Recovery: a Probabilistic
//! Approach" (CVPR 2022, EMS).
//!
//! The paper's Φ (eq. 8) is symmetric: its model→data half charges every
//! model sample for its distance to the data, which on a whole object keeps
//! the model from growing past the data, but on one side of an object
//! charges the unseen side and rewards a model that shrinks onto the
//! visible cap. Here only the data speak: each datum is either an inlier,
//! Gaussian about the surface, or an outlier, uniform over the data's
//! bounding box. EM alternates the posterior inlier weights with a
//! weighted Levenberg–Marquardt step on the shape and pose (Jacobian from
//! dual numbers) and a closed-form σ². Nothing charges unseen surface, so
//! nothing rewards shrinking; what keeps a cap's model from growing
//! without end is the superquadric's own shape (the cap's curvature) and
//! the valid domain.
//!
//! The inlier's distance is not EMS's radial distance |x|·(1 − F^(−ε1/2))
//! (Jaklič, Leonardis & Solina 2000, §2.3.3) but that times the cosine
//! between the ray and the surface normal
//! ([`crate::superquadric_init::tangent_distance`]): the radial distance
//! inflates the noise of data where rays meet the surface obliquely, and
//! the fit then prefers wrong shapes that make those rays steep (the truth
//! was less likely than the misses in most failed partial views).
//!
//! EM has local minima where the model's z axis is not the object's, or
//! where a squarish cross-section is fitted as a rotated diamond. A
//! superquadric has equivalent (or nearly equivalent) parameterisations
//! across those: the axis permutations (with ε1 and ε2 exchanged) and the
//! duality ε2 ↔ 2 − ε2 under a 45° turn about z. After EM converges, every
//! such candidate is refined by EM too and the one of highest likelihood
//! continues ("similarity switching"), until none is better.
//!
//! The valid domain ([`DomainBounds`]): ε1, ε2 in EMS's range, semi-axes
//! between fractions and multiples of the data's extent. The solver
//! projects every step onto it; a result resting on a bound names it.

use nalgebra::SymmetricEigen;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dual::{Dual, Scalar};
use crate::error::FitError;
use crate::lsq::{levenberg_marquardt, LeastSquares};
use crate::superquadric_init::{matmul, rodrigues, tangent_distance as radial_distance};

/// Free parameters: ε1, ε2, a1, a2, a3, translation (3), rotation vector
/// (3) relative to the state's frame.
const NF: usize = 11;
type Params = [f64; NF];

/// The valid domain of a recovered superquadric.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DomainBounds {
    /// Range of ε1 and ε2 (EMS: [0.004, 2]).
    pub eps: [f64; 2],
    /// Smallest semi-axis, as a fraction of the data's extent along their
    /// major principal axis: below it the model is a plate.
    pub min_axis: f64,
    /// Largest semi-axis, as a multiple of the data's extent.
    pub max_axis: f64,
}

impl Default for DomainBounds {
    /// The superquadric hierarchy's domain.
    fn default() -> Self {
        use crate::hierarchy::superquadric::{AXIS_BOUNDS, EPS_BOUNDS};
        DomainBounds {
            eps: EPS_BOUNDS,
            min_axis: 0.5 * AXIS_BOUNDS[0],
            max_axis: 0.5 * AXIS_BOUNDS[1],
        }
    }
}

impl DomainBounds {
    /// The domain a superquadric hierarchy declares (its slots' bounds are
    /// in the unit frame, where the data's major extent spans 2); None
    /// when it declares none for ε1 or a1.
    pub fn of(h: &crate::Hierarchy) -> Option<DomainBounds> {
        let b = |name: &str| h.slots[h.slot_index(name)?].bounds;
        let (eps, axis) = (b("eps1")?, b("a1")?);
        Some(DomainBounds {
            eps,
            min_axis: 0.5 * axis[0],
            max_axis: 0.5 * axis[1],
        })
    }
}

/// How the recovery runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RecoveryOptions {
    /// Data points used (an even subsample of the cloud).
    pub max_points: usize,
    /// Prior outlier probability w0 of the mixture.
    pub outlier_prior: f64,
    /// EM iterations per run.
    pub em_iterations: usize,
    /// Levenberg–Marquardt iterations per M-step.
    pub lm_iterations: usize,
    /// Rounds of similarity switching.
    pub switch_rounds: usize,
    /// EM iterations that screen each switching candidate.
    pub screen_iterations: usize,
    /// Switch from every start, not only the most likely one (slower; for
    /// a second attempt when the first leaves data unexplained).
    pub switch_every_start: bool,
    pub bounds: DomainBounds,
}

impl Default for RecoveryOptions {
    fn default() -> Self {
        RecoveryOptions {
            max_points: 250,
            outlier_prior: 0.1,
            em_iterations: 15,
            lm_iterations: 2,
            switch_rounds: 3,
            screen_iterations: 4,
            switch_every_start: false,
            bounds: DomainBounds::default(),
        }
    }
}

/// A recovered superquadric in the data's coordinates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Recovered {
    pub eps: [f64; 2],
    pub axes: [f64; 3],
    pub translation: [f64; 3],
    /// Columns: the superquadric's x, y, z axes in the data's frame.
    pub rotation: [[f64; 3]; 3],
    /// σ of the inlier Gaussian.
    pub sigma: f64,
    /// Mean log-likelihood per datum of the mixture.
    pub log_likelihood: f64,
    /// Mean posterior probability that a datum is an inlier.
    pub inliers: f64,
    /// Names of the parameters resting on a bound of the valid domain.
    pub at_bounds: Vec<String>,
}

/// The data of one recovery and its domain in absolute units.
struct Data {
    pts: Vec<[f64; 3]>,
    /// Outlier density term w0/((1 − w0)·V).
    outlier: f64,
    lo: Params,
    hi: Params,
    sigma2_floor: f64,
}

/// One EM state.
#[derive(Clone)]
struct State {
    p: Params,
    r: [[f64; 3]; 3],
    sigma2: f64,
    ll: f64,
}

/// Recovers a superquadric from `points` (at least 10, finite).
pub fn recover(points: &[[f64; 3]], opts: &RecoveryOptions) -> Result<Recovered, FitError> {
    if points.len() < 10 {
        return Err(FitError::BadPoints(format!(
            "{} points; at least 10 are needed to recover a superquadric",
            points.len()
        )));
    }
    if let Some(i) = points.iter().position(|p| p.iter().any(|x| !x.is_finite())) {
        return Err(FitError::BadPoints(format!(
            "point {i} is not finite: {:?}",
            points[i]
        )));
    }
    let stride = points.len().div_ceil(opts.max_points.max(10)).max(1);
    let pts: Vec<[f64; 3]> = points.iter().step_by(stride).copied().collect();
    let (centre, axes, half) = principal_box(&pts);
    let extent = 2.0 * half[0];
    if !(extent > 0.0) {
        return Err(FitError::BadPoints(
            "all points are (nearly) identical; nothing to fit".into(),
        ));
    }
    let volume = (0..3)
        .map(|k| (2.0 * half[k]).max(0.05 * extent))
        .product::<f64>();
    let w0 = opts.outlier_prior.clamp(1e-6, 0.99);
    let b = opts.bounds;
    let mut lo = [f64::NEG_INFINITY; NF];
    let mut hi = [f64::INFINITY; NF];
    for k in 0..2 {
        (lo[k], hi[k]) = (b.eps[0], b.eps[1]);
    }
    for k in 2..5 {
        (lo[k], hi[k]) = (b.min_axis * extent, b.max_axis * extent);
    }
    let data = Data {
        pts,
        outlier: w0 / ((1.0 - w0) * volume),
        lo,
        hi,
        sigma2_floor: (1e-4 * extent).powi(2),
    };
    let starts: Vec<State> = initial_states(centre, axes, half, &data)
        .into_par_iter()
        .map(|s| em(s, &data, opts))
        .collect();
    // The most likely start goes on to switching (or every start).
    let best = if opts.switch_every_start {
        starts
            .into_iter()
            .map(|s| switch(s, &data, opts))
            .reduce(|a, b| if b.ll > a.ll { b } else { a })
    } else {
        starts
            .into_iter()
            .reduce(|a, b| if b.ll > a.ll { b } else { a })
            .map(|s| switch(s, &data, opts))
    };
    Ok(result(&best.expect("at least one start"), &data))
}

/// The principal frame of the points: centroid, axes (columns, major
/// first, right-handed) and half extents along them.
fn principal_box(pts: &[[f64; 3]]) -> ([f64; 3], [[f64; 3]; 3], [f64; 3]) {
    let n = pts.len() as f64;
    let mut c = [0.0; 3];
    for p in pts {
        for k in 0..3 {
            c[k] += p[k] / n;
        }
    }
    let mut cov = nalgebra::Matrix3::zeros();
    for p in pts {
        let d = nalgebra::Vector3::new(p[0] - c[0], p[1] - c[1], p[2] - c[2]);
        cov += d * d.transpose() / n;
    }
    let eig = SymmetricEigen::new(cov);
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let col = |i: usize| {
        let v = eig.eigenvectors.column(idx[i]);
        [v[0], v[1], v[2]]
    };
    let (e0, e1) = (col(0), col(1));
    let e2 = crate::model::cross(e0, e1);
    let cols = [e0, e1, e2];
    let mut r = [[0.0; 3]; 3];
    let mut half = [0.0; 3];
    for (j, e) in cols.iter().enumerate() {
        for i in 0..3 {
            r[i][j] = e[i];
        }
        let pr = |p: &[f64; 3]| (0..3).map(|k| (p[k] - c[k]) * e[k]).sum::<f64>();
        let lo = pts.iter().map(pr).fold(f64::INFINITY, f64::min);
        let hi = pts.iter().map(pr).fold(f64::NEG_INFINITY, f64::max);
        half[j] = 0.5 * (hi - lo);
    }
    (c, r, half)
}

/// Starts: an ellipsoid on the principal box, and for a cap (thin along
/// its minor axis) the same pushed half its middle extent to either side
/// of the data along the minor axis, with the depth the data do not show.
fn initial_states(c: [f64; 3], r: [[f64; 3]; 3], half: [f64; 3], data: &Data) -> Vec<State> {
    let make = |t: [f64; 3], a: [f64; 3]| {
        let mut p: Params = [0.0; NF];
        p[0] = 1.0;
        p[1] = 1.0;
        p[2..5].copy_from_slice(&a);
        p[5..8].copy_from_slice(&t);
        // The major axis as z (the superquadric's axis of the profile).
        let rz = [
            [r[0][1], r[0][2], r[0][0]],
            [r[1][1], r[1][2], r[1][0]],
            [r[2][1], r[2][2], r[2][0]],
        ];
        project(&mut p, data);
        State {
            p,
            r: rz,
            sigma2: f64::INFINITY,
            ll: f64::NEG_INFINITY,
        }
    };
    let mut out = vec![make(c, [half[1], half[2].max(0.5 * half[1]), half[0]])];
    let d = 0.5 * half[1];
    for s in [-1.0, 1.0] {
        let t = [0, 1, 2].map(|k| c[k] + s * d * r[k][2]);
        out.push(make(t, [half[1], half[2] + d, half[0]]));
    }
    out
}

/// Keeps the parameters in the valid domain.
fn project(p: &mut Params, data: &Data) {
    for ((x, lo), hi) in p.iter_mut().zip(&data.lo).zip(&data.hi) {
        *x = x.clamp(*lo, *hi);
    }
}

/// The signed radial distances of `pts` from the superquadric `p` in the
/// frame `r` turned by the rotation vector of `p`.
fn residuals(p: &Params, r: &[[f64; 3]; 3], pts: &[[f64; 3]], out: &mut Vec<f64>) {
    out.clear();
    let r = matmul(r, &rodrigues([p[8], p[9], p[10]]));
    out.extend(pts.iter().map(|y| {
        let d = [0, 1, 2].map(|k| y[k] - p[5 + k]);
        let x = [0, 1, 2].map(|j| (0..3).map(|i| r[i][j] * d[i]).sum::<f64>());
        radial_distance([p[0], p[1]], [p[2], p[3], p[4]], x)
    }));
}

/// Posterior inlier weights and the mean log-likelihood of the mixture.
fn e_step(res: &[f64], sigma2: f64, data: &Data) -> (Vec<f64>, f64) {
    let norm = (2.0 * std::f64::consts::PI * sigma2).powf(-1.5);
    let mut ll = 0.0;
    let w: Vec<f64> = res
        .iter()
        .map(|r| {
            let g = norm * (-r * r / (2.0 * sigma2)).exp();
            ll += (g + data.outlier).ln();
            g / (g + data.outlier)
        })
        .collect();
    (w, ll / res.len() as f64)
}

/// The σ² that maximises the likelihood for the weights `w` (EMS's
/// 3-D normal about the surface).
fn sigma2_of(res: &[f64], w: &[f64], data: &Data) -> f64 {
    let (num, den) = res
        .iter()
        .zip(w)
        .fold((0.0, 0.0), |(a, b), (r, w)| (a + w * r * r, b + w));
    (num / (3.0 * den.max(1e-12))).max(data.sigma2_floor)
}

/// EM from `s`: weights, a weighted LM step, σ², until the likelihood
/// stops rising.
fn em(mut s: State, data: &Data, opts: &RecoveryOptions) -> State {
    let mut res = Vec::new();
    residuals(&s.p, &s.r, &data.pts, &mut res);
    if !s.sigma2.is_finite() {
        s.sigma2 = sigma2_of(&res, &vec![1.0; res.len()], data);
    }
    let (mut w, mut ll) = e_step(&res, s.sigma2, data);
    for _ in 0..opts.em_iterations {
        lm(&mut s, &w, data, opts.lm_iterations);
        residuals(&s.p, &s.r, &data.pts, &mut res);
        s.sigma2 = sigma2_of(&res, &w, data);
        let (w1, ll1) = e_step(&res, s.sigma2, data);
        let gain = ll1 - ll;
        w = w1;
        ll = ll1;
        if gain.abs() < 1e-3 {
            break;
        }
    }
    s.ll = ll;
    s
}

/// The M-step: Σ wᵢ rᵢ² over the shape and pose, every step projected
/// onto the valid domain, the rotation vector folded into the frame after
/// each accepted step (so the Jacobian, from dual numbers, is always taken
/// at a zero rotation vector).
struct MStep<'a> {
    r: [[f64; 3]; 3],
    sw: Vec<f64>,
    data: &'a Data,
}

impl LeastSquares<NF> for MStep<'_> {
    fn residuals(&self, p: &Params, out: &mut Vec<f64>) {
        residuals(p, &self.r, &self.data.pts, out);
        for (x, k) in out.iter_mut().zip(&self.sw) {
            *x *= k;
        }
    }

    fn jacobian(&self, p: &Params, res: &mut Vec<f64>, jac: &mut Vec<[f64; NF]>) {
        type D = Dual<NF>;
        let v: [D; NF] = std::array::from_fn(|k| D::var(p[k], k));
        let r = matmul(&self.r, &rodrigues([p[8], p[9], p[10]]));
        res.clear();
        jac.clear();
        for (y, k) in self.data.pts.iter().zip(&self.sw) {
            let d = [0, 1, 2].map(|i| D::cst(y[i]) - v[5 + i]);
            // d0 = Rᵀd, turned by −w to first order: d0 + d0 × w.
            let d0 = [0, 1, 2]
                .map(|j| d[0] * D::cst(r[0][j]) + d[1] * D::cst(r[1][j]) + d[2] * D::cst(r[2][j]));
            let w = [
                v[8] - D::cst(p[8]),
                v[9] - D::cst(p[9]),
                v[10] - D::cst(p[10]),
            ];
            let x = [
                d0[0] + d0[1] * w[2] - d0[2] * w[1],
                d0[1] + d0[2] * w[0] - d0[0] * w[2],
                d0[2] + d0[0] * w[1] - d0[1] * w[0],
            ];
            let e = radial_distance([v[0], v[1]], [v[2], v[3], v[4]], x);
            res.push(k * e.re);
            jac.push(e.du.map(|g| k * g));
        }
    }

    fn project(&self, p: &mut Params) {
        project(p, self.data);
    }

    fn accept(&mut self, p: &mut Params) {
        self.r = matmul(&self.r, &rodrigues([p[8], p[9], p[10]]));
        p[8..11].fill(0.0);
    }
}

/// One M-step of `iterations` Levenberg–Marquardt iterations on the
/// weighted residuals.
fn lm(s: &mut State, w: &[f64], data: &Data, iterations: usize) {
    let mut m = MStep {
        r: s.r,
        sw: w.iter().map(|x| x.sqrt()).collect(),
        data,
    };
    let (_, p) = levenberg_marquardt(&mut m, s.p, iterations, 1e-9);
    s.p = p;
    s.r = m.r;
}

/// The frame with its axes permuted: new axis j is old axis `perm[j]`.
fn permuted(r: &[[f64; 3]; 3], perm: [usize; 3]) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = r[i][perm[j]];
        }
    }
    out
}

/// The equivalent or nearly equivalent parameterisations of `s`: z moved
/// to the old x and the old y (cyclic permutations keep the frame
/// right-handed) with ε1 and ε2 exchanged, and each of those and `s`
/// itself dualised: ε2 → 2 − ε2 under a 45° turn about z, the lateral
/// semi-axes scaled by 2^((1 − ε2)/2) (a square's half side becomes a
/// diamond's semi-axis √2 times longer, an ellipse stays).
fn candidates(s: &State, data: &Data) -> Vec<State> {
    let p = s.p;
    let mut base = vec![];
    for perm in [[1, 2, 0], [2, 0, 1]] {
        let mut q = p;
        q[0] = p[1];
        q[1] = p[0];
        for j in 0..3 {
            q[2 + j] = p[2 + perm[j]];
        }
        base.push((q, permuted(&s.r, perm)));
    }
    let mut out: Vec<(Params, [[f64; 3]; 3])> = base.clone();
    base.push((p, s.r));
    for (q, r) in base {
        let mut d = q;
        d[1] = 2.0 - q[1];
        let f = 2f64.powf((1.0 - q[1]) / 2.0);
        let a = 0.5 * (q[2] + q[3]) * f;
        d[2] = a;
        d[3] = a;
        let c = std::f64::consts::FRAC_1_SQRT_2;
        let turn = [[c, -c, 0.0], [c, c, 0.0], [0.0, 0.0, 1.0]];
        out.push((d, matmul(&r, &turn)));
    }
    out.into_iter()
        .map(|(mut q, r)| {
            project(&mut q, data);
            State {
                p: q,
                r,
                sigma2: s.sigma2,
                ll: f64::NEG_INFINITY,
            }
        })
        .collect()
}

/// Similarity switching: every candidate is screened by a short EM; while
/// the most likely one, refined by EM, is more likely, continue from it.
fn switch(mut s: State, data: &Data, opts: &RecoveryOptions) -> State {
    let screen = RecoveryOptions {
        em_iterations: opts.screen_iterations,
        ..opts.clone()
    };
    for _ in 0..opts.switch_rounds {
        let best = candidates(&s, data)
            .into_par_iter()
            .map(|c| em(c, data, &screen))
            .reduce_with(|a, b| if b.ll > a.ll { b } else { a })
            .map(|b| em(b, data, opts));
        match best {
            Some(b) if b.ll > s.ll + 1e-6 => s = b,
            _ => break,
        }
    }
    s
}

fn result(s: &State, data: &Data) -> Recovered {
    const NAMES: [&str; 5] = ["eps1", "eps2", "a1", "a2", "a3"];
    let at_bounds = (0..5)
        .filter(|&k| {
            let tol = 1e-9 * (1.0 + data.hi[k].abs());
            s.p[k] <= data.lo[k] + tol || s.p[k] >= data.hi[k] - tol
        })
        .map(|k| NAMES[k].to_string())
        .collect();
    Recovered {
        eps: [s.p[0], s.p[1]],
        axes: [s.p[2], s.p[3], s.p[4]],
        translation: [s.p[5], s.p[6], s.p[7]],
        rotation: s.r,
        sigma: s.sigma2.sqrt(),
        log_likelihood: s.ll,
        inliers: {
            let mut res = Vec::new();
            residuals(&s.p, &s.r, &data.pts, &mut res);
            let (w, _) = e_step(&res, s.sigma2, data);
            w.iter().sum::<f64>() / w.len().max(1) as f64
        },
        at_bounds,
    }
}

impl Recovered {
    /// The recovered superquadric as a model of `h` (a superquadric
    /// hierarchy, see [`crate::superquadric_init::applies_to`]), its
    /// deformations held at 0.
    pub fn model(&self, h: &crate::Hierarchy) -> Result<crate::GenerativeModel, FitError> {
        let mut m = crate::GenerativeModel::root(h.clone())?;
        let mut set = |name: &str, x: f64| -> Result<(), FitError> {
            let k = h.slot_index(name).ok_or_else(|| {
                FitError::BadPoints(format!("hierarchy `{}` has no slot `{name}`", h.name))
            })?;
            m.slots[k] = crate::SlotValue::Global(x);
            Ok(())
        };
        set("eps1", self.eps[0])?;
        set("eps2", self.eps[1])?;
        set("a1", self.axes[0])?;
        set("a2", self.axes[1])?;
        set("a3", self.axes[2])?;
        m.translation = self.translation;
        m.quaternion = crate::model::quat_from_matrix(self.rotation);
        m.validate()?;
        Ok(m)
    }
}
