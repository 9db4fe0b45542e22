//! The error of fit Φ (eq. 4, 8) between data points and model samples, its
//! gradient (eq. 6–9, 14–17) and the Gauss–Newton normal equations, with
//! nearest-neighbour correspondences held fixed between renewals.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dual::{Dual, Scalar, MAX_PARTIALS};
use crate::error::FitError;
use crate::hierarchy::{Constraint, End, GlobalForm, Param};
#[allow(unused_imports)]
use crate::model::cross;
use crate::model::{dot, grid_params, quat_apply, GenerativeModel, SlotValue};
use crate::spline::Basis;

/// Samples per parallel work unit (fixed, so sums do not depend on threads).
const CHUNK: usize = 256;

/// How the data→model half of Φ measures a data point's residual.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Residual {
    /// The paper's point-to-point distance (eq. 8).
    PointToPoint,
    /// The distance along the nearest model sample's normal: removes the
    /// bias of samples sliding toward data points (DESIGN §5.4).
    PointToPlane,
}

/// An optional robust loss on the data→model half of Φ, where outliers
/// (stray points far from any surface) live. Applied as weights decided at
/// each correspondence renewal (iteratively reweighted least squares) and
/// held fixed inside the inner solve, like the correspondences.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RobustLoss {
    /// Plain least squares (the paper).
    #[default]
    None,
    /// Huber: quadratic up to `delta` (unit size), linear beyond.
    Huber { delta: f64 },
    /// Trimmed: the `fraction` of data points farthest from the model are
    /// left out of the renewal.
    Trimmed { fraction: f64 },
}

/// While the model is still far from the data (the root, coarse children),
/// residuals of real points are large too, and cutting them would hide the
/// very misfit recognition must see. So a residual is only treated as an
/// outlier beyond this many robust standard deviations of all residuals
/// (1.4826 × their median), whatever δ or the fraction say. One: the
/// point-to-point residuals of inliers are spread by the sample spacing,
/// and 2.5 left 5 % outliers almost untouched.
const ROBUST_SCALE_FACTOR: f64 = 1.0;

impl RobustLoss {
    pub(crate) fn validate(&self) -> Result<(), FitError> {
        let bad = |reason: &str| {
            Err(FitError::InvalidOption {
                name: "robust",
                reason: reason.into(),
            })
        };
        match *self {
            RobustLoss::None => Ok(()),
            RobustLoss::Huber { delta } if !(delta > 0.0 && delta.is_finite()) => {
                bad("Huber δ must be a finite number > 0")
            }
            RobustLoss::Trimmed { fraction } if !(0.0..0.5).contains(&fraction) => {
                bad("the trimmed fraction must be in [0, 0.5)")
            }
            _ => Ok(()),
        }
    }

    /// Per data point: weight and robust cost, from the squared distances.
    fn weights(&self, d2: &[f64]) -> (Vec<f64>, Vec<f64>) {
        if *self == RobustLoss::None {
            return (vec![1.0; d2.len()], d2.to_vec());
        }
        let mut sorted = d2.to_vec();
        sorted.sort_by(f64::total_cmp);
        let median = sorted.get(sorted.len() / 2).map_or(0.0, |q| q.sqrt());
        let floor = ROBUST_SCALE_FACTOR * 1.4826 * median;
        match *self {
            RobustLoss::None => unreachable!(),
            RobustLoss::Huber { delta } => {
                let delta = delta.max(floor);
                d2.iter()
                    .map(|&q| {
                        let r = q.sqrt();
                        if r <= delta {
                            (1.0, q)
                        } else {
                            // ρ(r) = 2δr − δ²: continuous with r² at δ, and its
                            // IRLS weight ρ'(r)/2r = δ/r.
                            (delta / r, 2.0 * delta * r - delta * delta)
                        }
                    })
                    .unzip()
            }
            RobustLoss::Trimmed { fraction } => {
                let drop = (fraction * d2.len() as f64).floor() as usize;
                let mut order: Vec<usize> = (0..d2.len()).collect();
                // Ties broken by index: deterministic.
                order.sort_by(|&a, &b| d2[b].total_cmp(&d2[a]).then(a.cmp(&b)));
                let mut w = vec![1.0; d2.len()];
                for &i in order[..drop].iter().filter(|&&i| d2[i].sqrt() > floor) {
                    w[i] = 0.0;
                }
                let cost = d2.iter().zip(&w).map(|(q, w)| q * w).collect();
                (w, cost)
            }
        }
    }
}

/// Per-renewal choices about which residuals count and how much: the
/// sensors' visibility (model→data half) and the robust loss (data→model).
#[derive(Clone, Debug, Default)]
pub(crate) struct Weighting {
    /// Sensors in the normalised frame; empty = every sample counts.
    pub sensors: Vec<crate::visibility::Sensor>,
    /// With sensors, how visibility is decided; None = off.
    pub visibility: Option<crate::visibility::VisibilityOptions>,
    pub robust: RobustLoss,
}

/// A data point set with its kd-tree (built once).
pub struct Cloud {
    pub points: Vec<[f64; 3]>,
    tree: ImmutableKdTree<f64, 3>,
    /// Composite models (composite.rs): per point, the squared distance to
    /// the other parts. A point counts in this model's data→model half only
    /// while the model's nearest sample is closer (the joint Φ's min over
    /// parts). None: every point counts.
    claims: Option<Vec<f64>>,
}

impl Cloud {
    /// Validates the points and builds the tree.
    pub fn new(points: Vec<[f64; 3]>) -> Result<Cloud, FitError> {
        if points.len() < 10 {
            return Err(FitError::BadPoints(format!(
                "{} points; at least 10 are needed to fit a model",
                points.len()
            )));
        }
        if let Some(i) = points.iter().position(|p| p.iter().any(|x| !x.is_finite())) {
            return Err(FitError::BadPoints(format!(
                "point {i} is not finite: {:?}",
                points[i]
            )));
        }
        let tree = ImmutableKdTree::new_from_slice(&points)
            .map_err(|e| FitError::BadPoints(format!("cannot index the points: {e:?}")))?;
        Ok(Cloud {
            points,
            tree,
            claims: None,
        })
    }

    /// The cloud with competing parts' squared distances (see `claims`).
    pub(crate) fn with_claims(mut self, claims: Vec<f64>) -> Cloud {
        assert_eq!(claims.len(), self.points.len(), "one claim per point");
        self.claims = Some(claims);
        self
    }

    /// What even the true surface would score against these data: the
    /// noise variance along the surface normal and the mean squared
    /// distance from a surface point to the nearest data point (the data's
    /// spacing, noise included). From a deterministic subsample of at most
    /// `max_probe` points: each is predicted by a quadric fitted to its
    /// nearest neighbours (itself left out); the prediction stands in for
    /// the true surface point under it.
    pub(crate) fn floor_estimate(&self, max_probe: usize) -> DataFloor {
        const K: usize = 20;
        let n = self.points.len();
        if n <= K + 1 {
            return DataFloor::default();
        }
        let step = n.div_ceil(max_probe.max(1));
        let probes: Vec<usize> = (0..n).step_by(step).collect();
        let k1 = std::num::NonZeroUsize::new(K + 1).expect("K + 1 > 0");
        let two = std::num::NonZeroUsize::new(2).expect("2 > 0");
        let out: Vec<Option<(f64, f64)>> = probes
            .par_iter()
            .with_min_len(64)
            .map(|&j| {
                let p = self.points[j];
                let nb: Vec<[f64; 3]> = self
                    .tree
                    .query(&p)
                    .nearest_n::<SquaredEuclidean<f64>>(k1)
                    .execute()
                    .into_iter()
                    .filter(|r| r.item as usize != j)
                    .take(K)
                    .map(|r| self.points[r.item as usize])
                    .collect();
                let (r, foot) = quadric_residual(p, &nb)?;
                // Nearest data point to the foot, the probe itself excluded.
                let d2 = self
                    .tree
                    .query(&foot)
                    .nearest_n::<SquaredEuclidean<f64>>(two)
                    .execute()
                    .into_iter()
                    .find(|q| q.item as usize != j)
                    .map(|q| q.distance)?;
                Some((r, d2))
            })
            .collect();
        let ok: Vec<(f64, f64)> = out.into_iter().flatten().collect();
        if ok.is_empty() {
            return DataFloor::default();
        }
        let mut abs: Vec<f64> = ok.iter().map(|o| o.0.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let mad = abs[abs.len() / 2];
        let noise2 = (1.4826 * mad).powi(2);
        // Outliers (beyond 3σ) say nothing about the surface.
        let cut = 3.0 * 1.4826 * mad;
        let inl: Vec<f64> = ok
            .iter()
            .filter(|o| o.0.abs() <= cut)
            .map(|o| o.1)
            .collect();
        let nn2 = inl.iter().sum::<f64>() / inl.len().max(1) as f64;
        DataFloor {
            noise2,
            surface_nn2: nn2,
        }
    }

    /// As [`Cloud::nearest`], given an upper bound `r2` on the squared
    /// distance (a point known to lie that close): the search prunes from
    /// the start instead of from its first leaf, which pays when `p` is off
    /// the data. The same point and distance as `nearest` (the bound is
    /// widened a little so rounding cannot exclude it), unless two points
    /// lie exactly equally near — then either may come back, and both have
    /// the same coordinates when they are duplicates.
    pub(crate) fn nearest_within(&self, p: &[f64; 3], r2: f64) -> (usize, f64) {
        nearest_bounded(&self.tree, p, r2).unwrap_or_else(|| self.nearest(p))
    }

    /// Index and squared distance of the point nearest `p`.
    pub fn nearest(&self, p: &[f64; 3]) -> (usize, f64) {
        let r = self
            .tree
            .query(p)
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        (r.item as usize, r.distance)
    }
}

/// The nearest item of `tree` within squared distance `r2` (widened by a
/// relative 1e-12 for rounding), if any.
fn nearest_bounded(tree: &ImmutableKdTree<f64, 3>, p: &[f64; 3], r2: f64) -> Option<(usize, f64)> {
    if !r2.is_finite() {
        return None;
    }
    // A radius query visiting the few items inside the bound beats both an
    // unbounded search and a bounded k-nearest one (its heap).
    let mut best: Option<(u32, f64)> = None;
    tree.query(p)
        .within::<SquaredEuclidean<f64>>(r2 * (1.0 + 1e-12) + f64::MIN_POSITIVE)
        .unsorted()
        .visit(|q| {
            if best.is_none_or(|b| q.distance < b.1) {
                best = Some((q.item, q.distance));
            }
        });
    best.map(|(i, d)| (i as usize, d))
}

pub(crate) fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    dot(d, d)
}

/// See [`Cloud::floor_estimate`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct DataFloor {
    /// Variance of the data's noise along the surface normal.
    pub noise2: f64,
    /// Mean squared distance from a surface point to its nearest datum.
    pub surface_nn2: f64,
}

/// Residual of `p` along the normal of a quadric z = ax² + bxy + cy² + dx +
/// ey + f fitted (in the neighbours' principal frame) to `nb`, standardised
/// by the leave-one-out leverage, and the foot of `p` on it. None if the
/// neighbourhood is degenerate.
fn quadric_residual(p: [f64; 3], nb: &[[f64; 3]]) -> Option<(f64, [f64; 3])> {
    use nalgebra::{Matrix3, SMatrix, SVector, SymmetricEigen, Vector3};
    let n = nb.len() as f64;
    let c = nb.iter().fold([0.0; 3], |a, q| {
        [a[0] + q[0] / n, a[1] + q[1] / n, a[2] + q[2] / n]
    });
    let mut cov = Matrix3::zeros();
    for q in nb {
        let d = Vector3::new(q[0] - c[0], q[1] - c[1], q[2] - c[2]);
        cov += d * d.transpose();
    }
    let e = SymmetricEigen::new(cov);
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
    let ax: [Vector3<f64>; 3] = idx.map(|i| e.eigenvectors.column(i).into_owned());
    let local = |q: [f64; 3]| {
        let d = Vector3::new(q[0] - c[0], q[1] - c[1], q[2] - c[2]);
        (d.dot(&ax[0]), d.dot(&ax[1]), d.dot(&ax[2]))
    };
    let row = |x: f64, y: f64| SVector::<f64, 6>::from([x * x, x * y, y * y, x, y, 1.0]);
    let mut ata = SMatrix::<f64, 6, 6>::zeros();
    let mut atb = SVector::<f64, 6>::zeros();
    for q in nb {
        let (x, y, z) = local(*q);
        let r = row(x, y);
        ata += r * r.transpose();
        atb += r * z;
    }
    let ch = ata.cholesky()?;
    let coef = ch.solve(&atb);
    let (x, y, z) = local(p);
    let x0 = row(x, y);
    let zhat = x0.dot(&coef);
    // Leave-one-out: Var(z − ẑ) = σ²(1 + x0ᵀ(AᵀA)⁻¹x0); standardise.
    let lev = x0.dot(&ch.solve(&x0));
    if !zhat.is_finite() || !lev.is_finite() {
        return None;
    }
    let f = Vector3::new(c[0], c[1], c[2]) + ax[0] * x + ax[1] * y + ax[2] * zhat;
    Some(((z - zhat) / (1.0 + lev).sqrt(), [f[0], f[1], f[2]]))
}

/// Where each optimisation parameter lives in the model.
#[derive(Clone, Debug)]
pub(crate) struct Layout {
    pub n: usize,
    /// First parameter of each slot (free global or curve), if any.
    pub slot_param: Vec<Option<usize>>,
    pub t: usize,
    pub q: usize,
    /// Parameters held fixed (constraint end values).
    pub fixed: Vec<bool>,
}

impl Layout {
    pub fn new(m: &GenerativeModel) -> Layout {
        let mut n = 0;
        let mut slot_param = Vec::new();
        for (spec, val) in m.hierarchy.slots.iter().zip(&m.slots) {
            match val {
                SlotValue::Curve(c) => {
                    slot_param.push(Some(n));
                    n += c.control.len();
                }
                SlotValue::Global(_) if matches!(spec.global, GlobalForm::Free(_)) => {
                    slot_param.push(Some(n));
                    n += 1;
                }
                _ => slot_param.push(None),
            }
        }
        Layout {
            n: n + 7,
            slot_param,
            t: n,
            q: n + 3,
            fixed: vec![false; n + 7],
        }
    }

    pub fn get(&self, m: &GenerativeModel) -> Vec<f64> {
        let mut p = vec![0.0; self.n];
        for (k, val) in m.slots.iter().enumerate() {
            if let Some(o) = self.slot_param[k] {
                match val {
                    SlotValue::Curve(c) => p[o..o + c.control.len()].copy_from_slice(&c.control),
                    SlotValue::Global(x) => p[o] = *x,
                }
            }
        }
        p[self.t..self.t + 3].copy_from_slice(&m.translation);
        p[self.q..self.q + 4].copy_from_slice(&m.quaternion);
        p
    }

    /// Globals are projected onto their slot's valid domain
    /// ([`crate::hierarchy::SlotSpec::bounds`]).
    pub fn set(&self, m: &mut GenerativeModel, p: &[f64]) {
        for (k, val) in m.slots.iter_mut().enumerate() {
            if let Some(o) = self.slot_param[k] {
                match val {
                    SlotValue::Curve(c) => {
                        let n = c.control.len();
                        c.control.copy_from_slice(&p[o..o + n])
                    }
                    SlotValue::Global(x) => {
                        *x = match m.hierarchy.slots[k].bounds {
                            Some([lo, hi]) => p[o].clamp(lo, hi),
                            None => p[o],
                        }
                    }
                }
            }
        }
        m.translation.copy_from_slice(&p[self.t..self.t + 3]);
        m.quaternion.copy_from_slice(&p[self.q..self.q + 4]);
    }
}

/// The sample grid and, per curve slot, the spline basis at each of its
/// parameter values (fixed while the knots are).
pub(crate) struct Grid {
    pub us: Vec<f64>,
    pub vs: Vec<f64>,
    basis: Vec<Option<Vec<Basis>>>,
}

impl Grid {
    pub fn new(m: &GenerativeModel, nu: usize, nv: usize) -> Grid {
        let us = grid_params(nu, m.hierarchy.closed_u);
        let vs = grid_params(nv, m.hierarchy.closed_v);
        let basis = m
            .hierarchy
            .slots
            .iter()
            .zip(&m.slots)
            .map(|(spec, val)| match val {
                SlotValue::Curve(c) => {
                    let ts = if spec.param == Param::U { &us } else { &vs };
                    Some(ts.iter().map(|&t| c.basis(t)).collect())
                }
                _ => None,
            })
            .collect();
        Grid { us, vs, basis }
    }

    pub fn len(&self) -> usize {
        self.us.len() * self.vs.len()
    }

    /// (u index, v index) of sample `i`.
    fn uv(&self, i: usize) -> (usize, usize) {
        (i % self.us.len(), i / self.us.len())
    }
}

/// Model samples: world positions and, optionally, their partials.
pub(crate) struct Samples {
    pub x: Vec<[f64; 3]>,
    /// World-space ∂x/∂(slot component) (eq. 14).
    pub dcomp: Vec<[[f64; 3]; MAX_PARTIALS]>,
    /// ∂x/∂q (eq. 15).
    pub dq: Vec<[[f64; 3]; 4]>,
}

/// The slot components of every sample, gathered per grid line: a slot
/// over u takes the same value all along a v line and vice versa, so each
/// component is computed once per line rather than once per sample.
struct LineComps {
    /// Components of the slots over u (and their slopes), per u index.
    u: Vec<[f64; MAX_PARTIALS]>,
    /// The same for slots over v, per v index.
    v: Vec<[f64; MAX_PARTIALS]>,
    /// Whether component c comes from the u line.
    from_u: [bool; MAX_PARTIALS],
}

impl LineComps {
    fn new(m: &GenerativeModel, grid: &Grid) -> LineComps {
        let surf = m.surface();
        let mut from_u = [false; MAX_PARTIALS];
        for (k, spec) in m.hierarchy.slots.iter().enumerate() {
            for d in 0..spec.dim {
                from_u[surf.comp_offset[k] + d] = spec.param == Param::U;
            }
        }
        let base = surf.n_comp - surf.derivs.len();
        for (j, &(k, _)) in surf.derivs.iter().enumerate() {
            from_u[base + j] = m.hierarchy.slots[k].param == Param::U;
        }
        LineComps {
            u: (0..grid.us.len())
                .map(|i| line_comps(m, grid, Param::U, i))
                .collect(),
            v: (0..grid.vs.len())
                .map(|i| line_comps(m, grid, Param::V, i))
                .collect(),
            from_u,
        }
    }

    /// The components at sample (iu, iv).
    fn at(&self, iu: usize, iv: usize) -> [f64; MAX_PARTIALS] {
        let (a, b) = (&self.u[iu], &self.v[iv]);
        std::array::from_fn(|c| if self.from_u[c] { a[c] } else { b[c] })
    }
}

/// The components of the slots over `param` (and their slopes) at that
/// direction's grid index `ti`; the other components are left 0.
fn line_comps(m: &GenerativeModel, grid: &Grid, param: Param, ti: usize) -> [f64; MAX_PARTIALS] {
    let mut s = [0.0; MAX_PARTIALS];
    let offs = &m.surface().comp_offset;
    let t = if param == Param::U {
        grid.us[ti]
    } else {
        grid.vs[ti]
    };
    for (k, (spec, val)) in m.hierarchy.slots.iter().zip(&m.slots).enumerate() {
        if spec.param != param {
            continue;
        }
        let o = offs[k];
        match val {
            SlotValue::Curve(c) => {
                let b = &grid.basis[k].as_ref().expect("curve basis")[ti];
                for j in 0..4 {
                    for d in 0..spec.dim {
                        s[o + d] += b.n[0][j] * c.control[b.index[j] * spec.dim + d];
                    }
                }
            }
            SlotValue::Global(x) => match spec.global {
                GlobalForm::UnitCircle => {
                    let a = std::f64::consts::TAU * t;
                    s[o] = a.cos();
                    s[o + 1] = a.sin();
                }
                _ => s[o] = *x,
            },
        }
    }
    // Slopes of slots (`Expr::SlotDeriv`) follow the slot components:
    // curves through the basis' first derivatives.
    let surf = m.surface();
    let base = surf.n_comp - surf.derivs.len();
    for (j, &(k, d)) in surf.derivs.iter().enumerate() {
        let spec = &m.hierarchy.slots[k];
        if spec.param != param {
            continue;
        }
        s[base + j] = match (&m.slots[k], &spec.global) {
            (SlotValue::Curve(c), _) => {
                let b = &grid.basis[k].as_ref().expect("curve basis")[ti];
                (0..4)
                    .map(|i| b.n[1][i] * c.control[b.index[i] * spec.dim + d])
                    .sum()
            }
            (SlotValue::Global(_), GlobalForm::UnitCircle) => {
                let a = std::f64::consts::TAU * t;
                std::f64::consts::TAU * if d == 0 { -a.sin() } else { a.cos() }
            }
            (SlotValue::Global(_), _) => 0.0,
        };
    }
    s
}

/// ∂(M(q)·x0)/∂q for the four quaternion components (eq. 15), from
/// M(q)x = (w² − v·v)x + 2(v·x)v + 2w(v × x).
fn quat_partials(q: [f64; 4], x: [f64; 3]) -> [[f64; 3]; 4] {
    let (w, v) = (q[0], [q[1], q[2], q[3]]);
    let vx = crate::model::cross(v, x);
    let vd = dot(v, x);
    let mut out = [[0.0; 3]; 4];
    for a in 0..3 {
        out[0][a] = 2.0 * (w * x[a] + vx[a]);
    }
    for k in 0..3 {
        let mut e = [0.0; 3];
        e[k] = 1.0;
        let ex = crate::model::cross(e, x);
        for a in 0..3 {
            out[k + 1][a] = 2.0 * (-v[k] * x[a] + x[k] * v[a] + vd * e[a] + w * ex[a]);
        }
    }
    out
}

/// Evaluates every sample of the grid (in parallel; results in order).
pub(crate) fn evaluate(m: &GenerativeModel, grid: &Grid, partials: bool) -> Samples {
    if !partials {
        let surf = m.surface();
        let nc = surf.n_comp;
        let (q, t) = (m.quaternion, m.translation);
        let lines = LineComps::new(m, grid);
        let x = (0..grid.len())
            .into_par_iter()
            .with_min_len(CHUNK)
            .map_init(Vec::new, |regs, i| {
                let (iu, iv) = grid.uv(i);
                let s = lines.at(iu, iv);
                let x0 = surf.eval_with(regs, grid.us[iu], grid.vs[iv], &s[..nc]);
                let r = quat_apply(q, x0);
                [r[0] + t[0], r[1] + t[1], r[2] + t[2]]
            })
            .collect();
        return Samples {
            x,
            dcomp: Vec::new(),
            dq: Vec::new(),
        };
    }
    // Duals only as wide as the model needs.
    if m.surface().n_comp <= 4 {
        evaluate_dual::<4>(m, grid)
    } else {
        evaluate_dual::<MAX_PARTIALS>(m, grid)
    }
}

fn evaluate_dual<const N: usize>(m: &GenerativeModel, grid: &Grid) -> Samples {
    let surf = m.surface();
    let nc = surf.n_comp;
    let (q, t) = (m.quaternion, m.translation);
    let lines = LineComps::new(m, grid);
    let (x, (dcomp, dq)): (Vec<_>, (Vec<_>, Vec<_>)) = (0..grid.len())
        .into_par_iter()
        .with_min_len(CHUNK)
        .map_init(Vec::new, |regs, i| {
            let (iu, iv) = grid.uv(i);
            let s = lines.at(iu, iv);
            let mut d = [Dual::<N>::cst(0.0); MAX_PARTIALS];
            for k in 0..nc {
                d[k] = Dual::<N>::var(s[k], k);
            }
            let x0d = surf.eval_with(regs, grid.us[iu], grid.vs[iv], &d[..nc]);
            let x0 = [x0d[0].re, x0d[1].re, x0d[2].re];
            let r = quat_apply(q, x0);
            let mut dc = [[0.0; 3]; MAX_PARTIALS];
            for (k, dck) in dc.iter_mut().enumerate().take(nc) {
                *dck = quat_apply(q, [x0d[0].du[k], x0d[1].du[k], x0d[2].du[k]]);
            }
            (
                [r[0] + t[0], r[1] + t[1], r[2] + t[2]],
                (dc, quat_partials(q, x0)),
            )
        })
        .unzip();
    Samples { x, dcomp, dq }
}

/// Nearest-neighbour correspondences, frozen for one inner solve, in the
/// aggregated form that makes the frozen objective O(samples) to evaluate.
pub(crate) struct Correspondence {
    /// Nearest data point of each model sample (σd).
    pub model_nn: Vec<u32>,
    /// Weight of each sample's model→data residual: 0 for samples no sensor
    /// could have seen, else 1.
    pub model_w: Vec<f64>,
    /// Per model sample: how many data points have it as nearest (|σm⁻¹|),
    /// their sum and sum of squared norms (point-to-point), or with the
    /// frozen sample normal n: Σ n·y and Σ (n·y)² (point-to-plane).
    count: Vec<f64>,
    sum: Vec<[f64; 3]>,
    sumsq: Vec<f64>,
    normal: Vec<[f64; 3]>,
    /// Per sample: whether its data term is point-to-plane. Samples on an
    /// open boundary stay point-to-point, or the surface could shrink away
    /// from the data's rim without cost.
    planar: Vec<bool>,
    /// The paper's Φ (eq. 8, point-to-point) at the time of the renewal,
    /// over the visible samples and with the robust loss's cost.
    pub phi: f64,
    /// The model→data half of `phi` (the rest is data→model).
    pub phi_model: f64,
    /// |Sd| + |Sm| (visible samples, data points not trimmed away).
    pub n_total: usize,
    /// The two parts of `n_total`.
    pub n_model: usize,
    pub n_data: usize,
}

/// Nearest neighbours in both directions at one set of sample positions:
/// the expensive part of a renewal, which depends on the positions alone.
#[derive(Clone, Debug, Default)]
pub(crate) struct Neighbours {
    /// Per model sample: its nearest data point and the squared distance.
    pub fwd: Vec<(u32, f64)>,
    /// Per data point: its nearest model sample and the squared distance.
    pub back: Vec<(u32, f64)>,
}

/// Finds both directions' nearest neighbours of the samples `x` (the model
/// sample tree is rebuilt because the samples moved). `warm`, the
/// neighbours of an earlier renewal on the same grid, only bounds the
/// searches: the answers are those of a cold search (exact ties aside: a
/// data point whose nearest samples coincide keeps the cold search's pick,
/// so only distinct positions at bit-equal distances could differ).
pub(crate) fn neighbours(cloud: &Cloud, x: &[[f64; 3]], warm: Option<&Neighbours>) -> Neighbours {
    let warm = warm.filter(|w| w.fwd.len() == x.len() && w.back.len() == cloud.points.len());
    let mtree: ImmutableKdTree<f64, 3> =
        ImmutableKdTree::new_from_slice(x).expect("finite model samples");
    // Coincident samples (a curve pinned to 0 collapses a grid line) are
    // equally near: which of them a data point credits is the tree's
    // tie-break, so those points keep the tree's own unbounded search.
    let coincident = coincident_samples(x);
    let fwd: Vec<(u32, f64)> = match warm {
        Some(w) => x
            .par_iter()
            .zip(&w.fwd)
            .with_min_len(CHUNK)
            .map(|(p, &(j, _))| {
                let (i, d) = cloud.nearest_within(p, dist2(p, &cloud.points[j as usize]));
                (i as u32, d)
            })
            .collect(),
        None => x
            .par_iter()
            .with_min_len(CHUNK)
            .map(|p| {
                let (i, d) = cloud.nearest(p);
                (i as u32, d)
            })
            .collect(),
    };
    let cold = |p: &[f64; 3]| {
        let r = mtree
            .query(p)
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        (r.item, r.distance)
    };
    let back: Vec<(u32, f64)> = match warm {
        Some(w) => cloud
            .points
            .par_iter()
            .zip(&w.back)
            .with_min_len(CHUNK)
            .map(
                |(p, &(j, _))| match nearest_bounded(&mtree, p, dist2(p, &x[j as usize])) {
                    Some((i, d)) if !coincident[i] => (i as u32, d),
                    _ => cold(p),
                },
            )
            .collect(),
        None => cloud
            .points
            .par_iter()
            .with_min_len(CHUNK)
            .map(cold)
            .collect(),
    };
    Neighbours { fwd, back }
}

/// Which samples share their exact position with another sample.
fn coincident_samples(x: &[[f64; 3]]) -> Vec<bool> {
    // ±0 are the same position.
    let key = |p: &[f64; 3]| p.map(|c| if c == 0.0 { 0 } else { c.to_bits() });
    let mut keyed: Vec<([u64; 3], u32)> = x
        .iter()
        .enumerate()
        .map(|(i, p)| (key(p), i as u32))
        .collect();
    keyed.sort_unstable();
    let mut out = vec![false; x.len()];
    for w in keyed.windows(2) {
        if w[0].0 == w[1].0 {
            out[w[0].1 as usize] = true;
            out[w[1].1 as usize] = true;
        }
    }
    out
}

/// Renews the correspondences for the current model (eq. 8).
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) fn correspond(
    m: &GenerativeModel,
    grid: &Grid,
    cloud: &Cloud,
    x: &[[f64; 3]],
    residual: Residual,
    weighting: &Weighting,
) -> Correspondence {
    let nb = neighbours(cloud, x, None);
    correspond_with(m, grid, cloud, x, &nb, residual, weighting)
}

/// The correspondences of samples `x` whose nearest neighbours are `nb`.
pub(crate) fn correspond_with(
    m: &GenerativeModel,
    grid: &Grid,
    cloud: &Cloud,
    x: &[[f64; 3]],
    nb: &Neighbours,
    residual: Residual,
    weighting: &Weighting,
) -> Correspondence {
    let ns = x.len();
    let (fwd, back) = (&nb.fwd, &nb.back);
    let vis_opts = weighting
        .visibility
        .filter(|_| !weighting.sensors.is_empty());
    let normal: Vec<[f64; 3]> = if residual == Residual::PointToPlane || vis_opts.is_some() {
        sample_normals(m, grid)
    } else {
        vec![[0.0; 3]; ns]
    };
    let model_w: Vec<f64> = match vis_opts {
        Some(o) => {
            let g = crate::visibility::GridSurface {
                x,
                normals: &normal,
                nu: grid.us.len(),
                nv: grid.vs.len(),
                closed_u: m.hierarchy.closed_u,
                closed_v: m.hierarchy.closed_v,
            };
            crate::visibility::visible_samples(&g, &weighting.sensors, &o)
                .into_iter()
                .map(|v| if v { 1.0 } else { 0.0 })
                .collect()
        }
        None => vec![1.0; ns],
    };
    let back_d2: Vec<f64> = back.iter().map(|b| b.1).collect();
    let (mut data_w, mut data_cost) = weighting.robust.weights(&back_d2);
    if let Some(claims) = &cloud.claims {
        for ((w, c), (&d2, &claim)) in data_w
            .iter_mut()
            .zip(&mut data_cost)
            .zip(back_d2.iter().zip(claims))
        {
            if d2 >= claim {
                (*w, *c) = (0.0, 0.0);
            }
        }
    }
    let planar: Vec<bool> = (0..ns)
        .map(|i| {
            let (iu, iv) = grid.uv(i);
            let edge_u = !m.hierarchy.closed_u && (iu == 0 || iu + 1 == grid.us.len());
            let edge_v = !m.hierarchy.closed_v && (iv == 0 || iv + 1 == grid.vs.len());
            residual == Residual::PointToPlane && !edge_u && !edge_v && normal[i] != [0.0; 3]
        })
        .collect();
    let mut count = vec![0.0; ns];
    let mut sum = vec![[0.0; 3]; ns];
    let mut sumsq = vec![0.0; ns];
    for ((y, &(i, _)), &w) in cloud.points.iter().zip(back).zip(&data_w) {
        if w == 0.0 {
            continue;
        }
        let i = i as usize;
        count[i] += w;
        if planar[i] {
            let a = dot(normal[i], *y);
            sum[i][0] += w * a;
            sumsq[i] += w * a * a;
        } else {
            for k in 0..3 {
                sum[i][k] += w * y[k];
            }
            sumsq[i] += w * dot(*y, *y);
        }
    }
    let phi_model = fwd.iter().zip(&model_w).map(|(f, w)| w * f.1).sum::<f64>();
    let phi = phi_model + data_cost.iter().sum::<f64>();
    let n_model = model_w.iter().filter(|w| **w > 0.0).count();
    let n_data = data_w.iter().filter(|w| **w > 0.0).count();
    let n_total = n_model + n_data;
    Correspondence {
        model_nn: fwd.iter().map(|f| f.0).collect(),
        model_w,
        count,
        sum,
        sumsq,
        normal,
        planar,
        phi,
        phi_model,
        n_total: n_total.max(1),
        n_model,
        n_data,
    }
}

/// Unit normals at the grid samples (central differences in the parameters).
fn sample_normals(m: &GenerativeModel, grid: &Grid) -> Vec<[f64; 3]> {
    m.grid_normals(&grid.us, &grid.vs)
}

impl Correspondence {
    /// Frozen-correspondence Φ at sample positions `x`.
    pub fn phi_fixed(&self, cloud: &Cloud, x: &[[f64; 3]]) -> f64 {
        x.par_chunks(CHUNK)
            .enumerate()
            .map(|(c, xs)| {
                let mut f = 0.0;
                for (k, xi) in xs.iter().enumerate() {
                    let i = c * CHUNK + k;
                    let y = cloud.points[self.model_nn[i] as usize];
                    let d = [xi[0] - y[0], xi[1] - y[1], xi[2] - y[2]];
                    f += self.model_w[i] * dot(d, d);
                    f += self.data_term(i, *xi);
                }
                f
            })
            .collect::<Vec<_>>()
            .iter()
            .sum()
    }

    fn data_term(&self, i: usize, x: [f64; 3]) -> f64 {
        let c = self.count[i];
        if c == 0.0 {
            return 0.0;
        }
        if self.planar[i] {
            let a = dot(self.normal[i], x);
            c * a * a - 2.0 * a * self.sum[i][0] + self.sumsq[i]
        } else {
            c * dot(x, x) - 2.0 * dot(x, self.sum[i]) + self.sumsq[i]
        }
    }

    /// For sample i: b = Jᵀr in x-space (half of ∂Φ/∂x, eq. 9) and the
    /// weight W = αI + β·n·nᵀ of its Gauss–Newton block.
    fn residual_block(&self, cloud: &Cloud, i: usize, x: [f64; 3]) -> ([f64; 3], f64, f64) {
        let y = cloud.points[self.model_nn[i] as usize];
        let w = self.model_w[i];
        let mut b = [w * (x[0] - y[0]), w * (x[1] - y[1]), w * (x[2] - y[2])];
        let c = self.count[i];
        if self.planar[i] {
            let n = self.normal[i];
            let a = c * dot(n, x) - self.sum[i][0];
            for k in 0..3 {
                b[k] += n[k] * a;
            }
            (b, w, c)
        } else {
            for k in 0..3 {
                b[k] += c * x[k] - self.sum[i][k];
            }
            (b, w + c, 0.0)
        }
    }
}

/// Extra least-squares terms: constraints and smoothness.
#[derive(Clone, Debug, Default)]
pub(crate) struct Penalties {
    /// End-slope and positivity constraints.
    pub constraints: Vec<Constraint>,
    /// Weight a of the smoothness term a·κ (eq. 21); 0 = off.
    pub smooth_a: f64,
}

/// One penalty residual and its sparse gradient.
pub(crate) struct Term {
    pub r: f64,
    pub grad: Vec<(usize, f64)>,
}

/// Quadrature samples of the curvature integral (eq. 20).
pub(crate) const KAPPA_SAMPLES: usize = 64;

/// Positivity samples per curve.
const POSITIVE_SAMPLES: usize = 32;

impl Penalties {
    pub fn terms(&self, m: &GenerativeModel, layout: &Layout) -> Vec<Term> {
        let mut out = Vec::new();
        let curve = |name: &str| {
            let k = m.hierarchy.slot_index(name)?;
            match &m.slots[k] {
                SlotValue::Curve(c) => Some((c, layout.slot_param[k]?)),
                _ => None,
            }
        };
        for con in &self.constraints {
            match con {
                Constraint::EndSlope {
                    slot,
                    at,
                    slope,
                    weight,
                } => {
                    let Some((c, o)) = curve(slot) else { continue };
                    let w = weight.sqrt();
                    let ends: &[f64] = match at {
                        End::Start => &[0.0],
                        End::End => &[1.0],
                        End::Both => &[0.0, 1.0],
                    };
                    for &u in ends {
                        let b = c.basis(u);
                        let d = c.eval_deriv(u, 1)[0];
                        out.push(Term {
                            r: w * (d - slope),
                            grad: (0..4)
                                .map(|j| (o + b.index[j] * c.dim, w * b.n[1][j]))
                                .collect(),
                        });
                    }
                }
                Constraint::Positive { slot, min, weight } => {
                    let Some((c, o)) = curve(slot) else { continue };
                    let w = weight.sqrt();
                    for s in 0..=POSITIVE_SAMPLES {
                        let u = s as f64 / POSITIVE_SAMPLES as f64;
                        let val = c.eval(u)[0];
                        if val < *min {
                            let b = c.basis(u);
                            out.push(Term {
                                r: w * (min - val),
                                grad: (0..4)
                                    .map(|j| (o + b.index[j] * c.dim, -w * b.n[0][j]))
                                    .collect(),
                            });
                        }
                    }
                }
                Constraint::EndValue { .. } => {}
            }
        }
        if self.smooth_a > 0.0 {
            for (k, val) in m.slots.iter().enumerate() {
                let (SlotValue::Curve(c), Some(o)) = (val, layout.slot_param[k]) else {
                    continue;
                };
                for (term, g) in c.total_curvature_terms(KAPPA_SAMPLES) {
                    // r² = a·term, so ∂r = a·∂term / (2r); term > 0 always.
                    let r = (self.smooth_a * term).sqrt();
                    let f = self.smooth_a / (2.0 * r);
                    out.push(Term {
                        r,
                        grad: g.into_iter().map(|(i, v)| (o + i, f * v)).collect(),
                    });
                }
            }
        }
        out
    }
}

/// The frozen objective, its gradient and Gauss–Newton matrix at one point.
pub(crate) struct Linearization {
    /// Frozen Φ plus penalties.
    pub f: f64,
    /// Jᵀr (half the gradient).
    pub jtr: Vec<f64>,
    /// JᵀJ, row-major n×n (only when requested).
    pub jtj: Vec<f64>,
    /// diag(JᵀJ), always.
    pub diag: Vec<f64>,
}

/// The sparse row block ∂x_i/∂p of one sample: (parameter, ∂x/∂p) pairs.
fn sample_entries(
    m: &GenerativeModel,
    layout: &Layout,
    grid: &Grid,
    s: &Samples,
    i: usize,
    out: &mut Vec<(usize, [f64; 3])>,
) {
    out.clear();
    let (iu, iv) = grid.uv(i);
    let offs = &m.surface().comp_offset;
    for (k, (spec, val)) in m.hierarchy.slots.iter().zip(&m.slots).enumerate() {
        let Some(o) = layout.slot_param[k] else {
            continue;
        };
        let dc = &s.dcomp[i];
        match val {
            SlotValue::Global(_) => out.push((o, dc[offs[k]])),
            SlotValue::Curve(_) => {
                // Eq. 11/17: ∂x/∂c_j = ∂x/∂γ(u) · N_j(u), four non-zero N_j.
                let ti = if spec.param == Param::U { iu } else { iv };
                let b = &grid.basis[k].as_ref().expect("curve basis")[ti];
                for j in 0..4 {
                    for d in 0..spec.dim {
                        let g = dc[offs[k] + d];
                        let nj = b.n[0][j];
                        out.push((
                            o + b.index[j] * spec.dim + d,
                            [g[0] * nj, g[1] * nj, g[2] * nj],
                        ));
                    }
                }
                // Slopes of this curve: ∂x/∂c_j = ∂x/∂γ'(u) · N_j'(u).
                let surf = m.surface();
                let base = surf.n_comp - surf.derivs.len();
                for (jd, &(sk, d)) in surf.derivs.iter().enumerate() {
                    if sk != k {
                        continue;
                    }
                    let g = dc[base + jd];
                    for j in 0..4 {
                        let nj = b.n[1][j];
                        out.push((
                            o + b.index[j] * spec.dim + d,
                            [g[0] * nj, g[1] * nj, g[2] * nj],
                        ));
                    }
                }
            }
        }
    }
    out.push((layout.t, [1.0, 0.0, 0.0]));
    out.push((layout.t + 1, [0.0, 1.0, 0.0]));
    out.push((layout.t + 2, [0.0, 0.0, 1.0]));
    for k in 0..4 {
        out.push((layout.q + k, s.dq[i][k]));
    }
}

/// Builds Jᵀr (and JᵀJ when `full`) for the frozen correspondences: every
/// model sample receives its own residual and those of the data points whose
/// nearest sample it is (eq. 9).
pub(crate) fn linearize(
    m: &GenerativeModel,
    layout: &Layout,
    grid: &Grid,
    cloud: &Cloud,
    corr: &Correspondence,
    pen: &Penalties,
    full: bool,
) -> (Linearization, Samples) {
    let s = evaluate(m, grid, true);
    let n = layout.n;
    let nsamp = grid.len();
    type Part = (f64, Vec<f64>, Vec<f64>, Vec<f64>);
    let parts: Vec<Part> = (0..nsamp.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut jtr = vec![0.0; n];
            let mut diag = vec![0.0; n];
            let mut jtj = if full { vec![0.0; n * n] } else { Vec::new() };
            let mut f = 0.0;
            let mut ent = Vec::with_capacity(48);
            let mut nd = Vec::with_capacity(48);
            for i in c * CHUNK..((c + 1) * CHUNK).min(nsamp) {
                let x = s.x[i];
                let y = cloud.points[corr.model_nn[i] as usize];
                let d = [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
                f += corr.model_w[i] * dot(d, d) + corr.data_term(i, x);
                let (b, alpha, beta) = corr.residual_block(cloud, i, x);
                sample_entries(m, layout, grid, &s, i, &mut ent);
                if beta == 0.0 {
                    // W = αI: the β·(n·a)(n·b) terms below would all be
                    // ±0, which changes no sum (an accumulator that starts
                    // at +0 is never −0), so they are left out.
                    for &(p, a) in &ent {
                        jtr[p] += dot(a, b);
                        diag[p] += alpha * dot(a, a);
                    }
                    if full && ent.windows(2).all(|w| w[0].0 < w[1].0) {
                        // Parameters strictly increasing (the usual case):
                        // every pair lands above the diagonal, row by row.
                        for (e1, &(p, a)) in ent.iter().enumerate() {
                            let row = &mut jtj[p * n..(p + 1) * n];
                            for &(q, bq) in &ent[e1..] {
                                row[q] += alpha * dot(a, bq);
                            }
                        }
                    } else if full {
                        for (e1, &(p, a)) in ent.iter().enumerate() {
                            for (e2, &(q, bq)) in ent.iter().enumerate().skip(e1) {
                                let val = alpha * dot(a, bq);
                                let (r, c) = if p <= q { (p, q) } else { (q, p) };
                                jtj[r * n + c] += if p == q && e1 != e2 { 2.0 * val } else { val };
                            }
                        }
                    }
                    continue;
                }
                nd.clear();
                let nrm = if beta != 0.0 {
                    corr.normal[i]
                } else {
                    [0.0; 3]
                };
                for &(p, a) in &ent {
                    jtr[p] += dot(a, b);
                    nd.push(dot(nrm, a));
                    diag[p] += alpha * dot(a, a) + beta * nd[nd.len() - 1] * nd[nd.len() - 1];
                }
                if full {
                    // Upper triangle only; mirrored after the reduction.
                    for (e1, &(p, a)) in ent.iter().enumerate() {
                        for (e2, &(q, bq)) in ent.iter().enumerate().skip(e1) {
                            let val = alpha * dot(a, bq) + beta * nd[e1] * nd[e2];
                            let (r, c) = if p <= q { (p, q) } else { (q, p) };
                            jtj[r * n + c] += if p == q && e1 != e2 { 2.0 * val } else { val };
                        }
                    }
                }
            }
            (f, jtr, jtj, diag)
        })
        .collect();
    let mut lin = Linearization {
        f: 0.0,
        jtr: vec![0.0; n],
        jtj: if full { vec![0.0; n * n] } else { Vec::new() },
        diag: vec![0.0; n],
    };
    for (f, jtr, jtj, diag) in parts {
        lin.f += f;
        for (a, b) in lin.jtr.iter_mut().zip(jtr) {
            *a += b;
        }
        for (a, b) in lin.diag.iter_mut().zip(diag) {
            *a += b;
        }
        for (a, b) in lin.jtj.iter_mut().zip(jtj) {
            *a += b;
        }
    }
    if full {
        for r in 0..n {
            for c in 0..r {
                lin.jtj[r * n + c] = lin.jtj[c * n + r];
            }
        }
    }
    for t in pen.terms(m, layout) {
        lin.f += t.r * t.r;
        for &(p, g) in &t.grad {
            lin.jtr[p] += g * t.r;
            lin.diag[p] += g * g;
            if full {
                for &(q, h) in &t.grad {
                    lin.jtj[p * n + q] += g * h;
                }
            }
        }
    }
    (lin, s)
}

/// [`objective`] with the model's samples `x` already evaluated.
pub(crate) fn objective_at(
    m: &GenerativeModel,
    layout: &Layout,
    x: &[[f64; 3]],
    cloud: &Cloud,
    corr: &Correspondence,
    pen: &Penalties,
) -> f64 {
    corr.phi_fixed(cloud, x) + pen.terms(m, layout).iter().map(|t| t.r * t.r).sum::<f64>()
}

/// Frozen objective (Φ plus penalties) of the model as it stands.
pub(crate) fn objective(
    m: &GenerativeModel,
    layout: &Layout,
    grid: &Grid,
    cloud: &Cloud,
    corr: &Correspondence,
    pen: &Penalties,
) -> f64 {
    let s = evaluate(m, grid, false);
    objective_at(m, layout, &s.x, cloud, corr, pen)
}

#[allow(clippy::needless_range_loop)]
/// The per-curve error term E_u of eq. 16 at each parameter sample of the
/// curve: Σ_v ∂Φ/∂x(u, v) · ∂x(u, v)/∂γ(u), one 2-vector per sample.
pub(crate) fn curve_errors(
    m: &GenerativeModel,
    grid: &Grid,
    cloud: &Cloud,
    corr: &Correspondence,
    s: &Samples,
) -> Vec<Option<Vec<[f64; 2]>>> {
    let offs = &m.surface().comp_offset;
    m.hierarchy
        .slots
        .iter()
        .zip(&m.slots)
        .enumerate()
        .map(|(k, (spec, val))| {
            if !matches!(val, SlotValue::Curve(_)) {
                return None;
            }
            let len = if spec.param == Param::U {
                grid.us.len()
            } else {
                grid.vs.len()
            };
            let mut e = vec![[0.0; 2]; len];
            for i in 0..grid.len() {
                let (iu, iv) = grid.uv(i);
                let ti = if spec.param == Param::U { iu } else { iv };
                let (b, _, _) = corr.residual_block(cloud, i, s.x[i]);
                for d in 0..spec.dim {
                    // ∂Φ/∂x = 2b (eq. 9).
                    e[ti][d] += 2.0 * dot(b, s.dcomp[i][offs[k] + d]);
                }
            }
            Some(e)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::sample_random;

    /// ∂Φ/∂p (eq. 6–9 with the chain of eq. 11–17) against central
    /// differences of Φ with the correspondences frozen, for every kind of
    /// parameter: global, control point (scalar and planar), t and q.
    fn check(truth: GenerativeModel, residual: Residual) {
        check_weighted(truth, residual, &Weighting::default());
    }

    fn check_weighted(mut truth: GenerativeModel, residual: Residual, weighting: &Weighting) {
        // At unit size, as the fitter works (the aggregated frozen Φ loses
        // digits to cancellation at millimetre coordinates).
        let s2: f64 = truth.quaternion.iter().map(|x| x * x).sum();
        truth.quaternion = truth.quaternion.map(|x| x / s2.sqrt());
        let data = sample_random(&truth, 1500, 3);
        let cloud = Cloud::new(data).unwrap();
        // A model a little off the data so residuals are not tiny.
        let mut m = truth.clone();
        m.translation[0] += 0.02;
        m.quaternion[1] += 0.05;
        for s in m.slots.iter_mut() {
            if let SlotValue::Curve(c) = s {
                for (i, x) in c.control.iter_mut().enumerate() {
                    *x *= 1.0 + 0.03 * ((i as f64) * 1.3).sin();
                }
            }
        }
        // A free global too: make the first curve slot of a spoon global.
        let layout = Layout::new(&m);
        let grid = Grid::new(&m, 14, 18);
        let s = evaluate(&m, &grid, false);
        let corr = correspond(&m, &grid, &cloud, &s.x, residual, weighting);
        let pen = Penalties::default();
        let (lin, _) = linearize(&m, &layout, &grid, &cloud, &corr, &pen, false);
        let p0 = layout.get(&m);
        let gmax = lin.jtr.iter().fold(0.0f64, |a, g| a.max(2.0 * g.abs()));
        for i in 0..layout.n {
            let h = 1e-5 * p0[i].abs().max(1e-1);
            let f = |d: f64| {
                let mut p = p0.clone();
                p[i] += d;
                let mut mm = m.clone();
                layout.set(&mut mm, &p);
                objective(&mm, &layout, &grid, &cloud, &corr, &pen)
            };
            let fd = (f(h) - f(-h)) / (2.0 * h);
            let an = 2.0 * lin.jtr[i];
            let rel = (fd - an).abs() / an.abs().max(1e-6 * gmax);
            assert!(
                rel <= 1e-6,
                "parameter {i}: analytic {an} vs central {fd} (rel {rel:e})"
            );
        }
    }

    /// With visibility (a sensor seeing part of the model) and a robust
    /// loss the frozen objective and its gradient still agree.
    #[test]
    fn gradient_matches_with_visibility_and_robust_weights() {
        let w = Weighting {
            sensors: vec![crate::visibility::Sensor::at([0.0, 0.0, 4.0])],
            visibility: Some(Default::default()),
            robust: RobustLoss::Huber { delta: 0.005 },
        };
        check_weighted(crate::truth::banana(), Residual::PointToPlane, &w);
        let w = Weighting {
            robust: RobustLoss::Trimmed { fraction: 0.1 },
            ..w
        };
        check_weighted(crate::truth::spoon(), Residual::PointToPoint, &w);
    }

    #[test]
    fn gradient_matches_central_differences_banana() {
        check(crate::truth::banana(), Residual::PointToPoint);
        check(crate::truth::banana(), Residual::PointToPlane);
    }

    #[test]
    fn gradient_matches_central_differences_superquadric_and_blend() {
        // Signed powers, sinc/cosc and the released deferred globals; the
        // blend's closed scalar curve β(u).
        check(crate::truth::superquadric(), Residual::PointToPoint);
        check(crate::truth::superquadric(), Residual::PointToPlane);
        check(crate::truth::blend(), Residual::PointToPoint);
    }

    #[test]
    fn gradient_matches_central_differences_through_slopes() {
        // The ladle's arcs turn with the bend's slope (Expr::SlotDeriv).
        check(crate::truth::ladle(), Residual::PointToPoint);
    }

    #[test]
    fn gradient_matches_central_differences_with_globals() {
        let mut m = crate::truth::spoon();
        // Depth as a free global, width and bend as curves.
        m.slots[1] = SlotValue::Global(0.12);
        m.validate().unwrap();
        check(m, Residual::PointToPoint);
    }

    #[test]
    fn gauss_newton_matrix_matches_outer_products() {
        let m = crate::truth::banana();
        let cloud = Cloud::new(sample_random(&m, 800, 5)).unwrap();
        let layout = Layout::new(&m);
        let grid = Grid::new(&m, 10, 12);
        let s = evaluate(&m, &grid, false);
        let corr = correspond(
            &m,
            &grid,
            &cloud,
            &s.x,
            Residual::PointToPoint,
            &Weighting::default(),
        );
        let (lin, _) = linearize(
            &m,
            &layout,
            &grid,
            &cloud,
            &corr,
            &Penalties::default(),
            true,
        );
        let n = layout.n;
        for i in 0..n {
            assert!((lin.jtj[i * n + i] - lin.diag[i]).abs() <= 1e-9 * lin.diag[i].abs().max(1.0));
            for j in 0..n {
                assert_eq!(lin.jtj[i * n + j], lin.jtj[j * n + i]);
            }
        }
    }
}
