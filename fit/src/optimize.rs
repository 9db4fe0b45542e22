//! Optimisers over the frozen-correspondence objective: correspondences are
//! held fixed inside an inner solve (which keeps line searches honest) and
//! renewed between solves. Nonlinear conjugate gradients (the paper, §3.2)
//! and Levenberg–Marquardt on the same residuals, whose normal equations are
//! assembled from the sparse per-sample Jacobian blocks.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::model::GenerativeModel;
use crate::objective::{
    correspond_with, curve_errors, dist2, evaluate, linearize, neighbours, objective, objective_at,
    Cloud, Correspondence, Grid, Layout, Neighbours, Penalties, Residual, Weighting,
};

/// Whether two models are the same surface: the same hierarchy, and every
/// slot value, knot and extrinsic equal bit for bit.
fn same_state(a: &GenerativeModel, b: &GenerativeModel) -> bool {
    use crate::model::SlotValue;
    let bits = |x: &[f64], y: &[f64]| {
        x.len() == y.len() && x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits())
    };
    bits(&a.translation, &b.translation)
        && bits(&a.quaternion, &b.quaternion)
        && a.slots.len() == b.slots.len()
        && a.slots.iter().zip(&b.slots).all(|(p, q)| match (p, q) {
            (SlotValue::Global(x), SlotValue::Global(y)) => x.to_bits() == y.to_bits(),
            (SlotValue::Curve(c), SlotValue::Curve(d)) => {
                c.closed == d.closed
                    && c.dim == d.dim
                    && bits(&c.knots, &d.knots)
                    && bits(&c.control, &d.control)
            }
            _ => false,
        })
        && a.hierarchy == b.hierarchy
}

/// Which optimiser runs the inner solves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Optimizer {
    /// Polak–Ribière conjugate gradients with a diagonal preconditioner.
    ConjugateGradient,
    /// Levenberg–Marquardt (damped Gauss–Newton).
    #[default]
    LevenbergMarquardt,
}

/// Limits of one optimisation pass.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SolveLimits {
    /// Correspondence renewals.
    pub max_outer: usize,
    /// Iterations per frozen solve.
    pub max_inner: usize,
    /// Stop when Φ improves by less than this fraction over a renewal.
    pub tol: f64,
}

/// What one pass cost.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct SolveStats {
    /// Inner iterations.
    pub iterations: usize,
    /// Objective evaluations (each evaluates every model sample).
    pub evaluations: usize,
    /// Correspondence renewals.
    pub renewals: usize,
}

impl std::ops::AddAssign for SolveStats {
    fn add_assign(&mut self, o: SolveStats) {
        self.iterations += o.iterations;
        self.evaluations += o.evaluations;
        self.renewals += o.renewals;
    }
}

/// A model being fitted to a cloud at one sample density.
pub(crate) struct Problem<'a> {
    pub cloud: &'a Cloud,
    pub model: GenerativeModel,
    pub layout: Layout,
    pub grid: Grid,
    pub residual: Residual,
    pub penalties: Penalties,
    /// Visibility and robust weights, renewed with the correspondences.
    pub weighting: Weighting,
    pub stats: SolveStats,
    nu: usize,
    nv: usize,
    /// The samples and nearest neighbours of the last two renewals (most
    /// recent last), reused while the model stands where one was made (a
    /// pass ends, and D or E_u is measured, at its last renewal or, if that
    /// was worse, the one before) and otherwise bounding the next searches.
    renewals: Vec<Renewal>,
}

/// Samples and nearest neighbours at one model state.
struct Renewal {
    /// The model they were found for (compared bit for bit).
    model: GenerativeModel,
    /// Whether the grid is still the one `x` was sampled on.
    grid_current: bool,
    x: Vec<[f64; 3]>,
    nb: Neighbours,
}

impl<'a> Problem<'a> {
    pub fn new(cloud: &'a Cloud, model: GenerativeModel, nu: usize, nv: usize) -> Problem<'a> {
        let layout = Layout::new(&model);
        let grid = Grid::new(&model, nu, nv);
        Problem {
            cloud,
            model,
            layout,
            grid,
            residual: Residual::PointToPoint,
            penalties: Penalties::default(),
            weighting: Weighting::default(),
            stats: SolveStats::default(),
            nu,
            nv,
            renewals: Vec::new(),
        }
    }

    /// Call after changing the model's structure (knots, curves).
    pub fn rebuild(&mut self) {
        let fixed = std::mem::take(&mut self.layout.fixed);
        self.layout = Layout::new(&self.model);
        if fixed.len() == self.layout.n {
            self.layout.fixed = fixed;
        }
        self.grid = Grid::new(&self.model, self.nu, self.nv);
        // The old neighbours may still bound the searches (same grid size).
        for r in &mut self.renewals {
            r.grid_current = false;
        }
    }

    /// The samples at the current parameters and their nearest neighbours,
    /// from one of the last two renewals if the model stands where it was.
    fn renew(&mut self) {
        if let Some(i) = self
            .renewals
            .iter()
            .position(|r| r.grid_current && same_state(&r.model, &self.model))
        {
            let r = self.renewals.remove(i);
            self.renewals.push(r);
            return;
        }
        let x = evaluate(&self.model, &self.grid, false).x;
        self.stats.evaluations += 1;
        let nb = neighbours(self.cloud, &x, self.renewals.last().map(|r| &r.nb));
        if self.renewals.len() == 2 {
            self.renewals.remove(0);
        }
        self.renewals.push(Renewal {
            model: self.model.clone(),
            grid_current: true,
            x,
            nb,
        });
    }

    /// Renews the correspondences at the current parameters.
    pub fn correspond(&mut self) -> Correspondence {
        self.stats.renewals += 1;
        self.correspond_as(self.residual)
    }

    fn correspond_as(&mut self, residual: Residual) -> Correspondence {
        self.renew();
        let r = self.renewals.last().expect("renewed");
        correspond_with(
            &self.model,
            &self.grid,
            self.cloud,
            &r.x,
            &r.nb,
            residual,
            &self.weighting,
        )
    }

    /// The frozen objective at the current parameters, from the samples of
    /// the renewal just made there.
    fn f_here(&mut self, corr: &Correspondence) -> f64 {
        self.renew();
        let r = self.renewals.last().expect("renewed");
        let f = objective_at(
            &self.model,
            &self.layout,
            &r.x,
            self.cloud,
            corr,
            &self.penalties,
        );
        if f.is_finite() {
            f
        } else {
            f64::INFINITY
        }
    }

    /// The paper's Φ (eq. 8, point-to-point, fresh correspondences) and
    /// D (eq. 5).
    pub fn phi_and_d(&mut self) -> (f64, f64) {
        let c = self.fresh_point_to_point();
        (c.phi, (c.phi / c.n_total as f64).sqrt())
    }

    /// Φ's two halves at the current model: (model→data Φ, |Sm|,
    /// data→model Φ, |Sd|).
    pub fn phi_halves(&mut self) -> (f64, usize, f64, usize) {
        let c = self.fresh_point_to_point();
        (c.phi_model, c.n_model, c.phi - c.phi_model, c.n_data)
    }

    /// The sample grid's share of the data→model half's floor: the mean,
    /// over data points, of the squared distance to its nearest sample that
    /// a datum placed uniformly in that sample's cell would have. Local
    /// spacings rather than one mean spacing: the grid is uneven (rings
    /// shrink toward a pole, sweeps stretch along bends) and the data lie
    /// where they lie, so one mean spacing's h²/6 underestimates what even
    /// the true surface would score (1.38× on a sphere, measured).
    pub fn sample_spacing_floor(&mut self) -> f64 {
        self.renew();
        let r = self.renewals.last().expect("renewed");
        let (nu, nv) = (self.grid.us.len(), self.grid.vs.len());
        let (cu, cv) = (self.model.hierarchy.closed_u, self.model.hierarchy.closed_v);
        let x = &r.x;
        let d = |a: usize, b: usize| dist2(&x[a], &x[b]).sqrt();
        // E[t²] for t uniform on [−a, b] (half-gaps to both neighbours).
        let cell = |l: Option<f64>, h: Option<f64>| -> f64 {
            let (a, b) = match (l, h) {
                (Some(l), Some(h)) => (0.5 * l, 0.5 * h),
                (Some(g), None) | (None, Some(g)) => (0.5 * g, 0.5 * g),
                (None, None) => return 0.0,
            };
            if a + b > 0.0 {
                (a * a * a + b * b * b) / (3.0 * (a + b))
            } else {
                0.0
            }
        };
        let step = |i: usize, n: usize, closed: bool, up: bool| -> Option<usize> {
            match (up, closed) {
                (true, _) if i + 1 < n => Some(i + 1),
                (true, true) => Some(0),
                (false, _) if i > 0 => Some(i - 1),
                (false, true) => Some(n - 1),
                _ => None,
            }
        };
        let n = r.nb.back.len().max(1) as f64;
        r.nb.back
            .iter()
            .map(|&(s, _)| {
                let s = s as usize;
                let (iu, iv) = (s % nu, s / nu);
                let at = |ju: usize, jv: usize| jv * nu + ju;
                let hu = cell(
                    step(iu, nu, cu, false).map(|j| d(s, at(j, iv))),
                    step(iu, nu, cu, true).map(|j| d(s, at(j, iv))),
                );
                let hv = cell(
                    step(iv, nv, cv, false).map(|j| d(s, at(iu, j))),
                    step(iv, nv, cv, true).map(|j| d(s, at(iu, j))),
                );
                hu + hv
            })
            .sum::<f64>()
            / n
    }

    /// Samples the current model and finds fresh point-to-point
    /// correspondences (the paper's eq. 8 residuals), counting one
    /// evaluation.
    fn fresh_point_to_point(&mut self) -> Correspondence {
        self.correspond_as(Residual::PointToPoint)
    }

    fn f_at(&mut self, p: &[f64], corr: &Correspondence) -> f64 {
        let keep = self.layout.get(&self.model);
        self.layout.set(&mut self.model, p);
        self.stats.evaluations += 1;
        let f = objective(
            &self.model,
            &self.layout,
            &self.grid,
            self.cloud,
            corr,
            &self.penalties,
        );
        self.layout.set(&mut self.model, &keep);
        if f.is_finite() {
            f
        } else {
            f64::INFINITY
        }
    }

    /// Per-curve E_u (eq. 16) at the current model, fresh correspondences.
    pub fn curve_errors(&mut self) -> (Vec<Option<Vec<[f64; 2]>>>, usize) {
        let corr = self.correspond();
        let s = evaluate(&self.model, &self.grid, true);
        (
            curve_errors(&self.model, &self.grid, self.cloud, &corr, &s),
            corr.n_total,
        )
    }

    /// Runs `opt` until Φ stops improving; keeps the best model seen.
    pub fn solve(&mut self, opt: Optimizer, lim: SolveLimits) {
        let mut best_phi = f64::INFINITY;
        let mut best = self.layout.get(&self.model);
        for _ in 0..lim.max_outer {
            let corr = self.correspond();
            // Judge progress on the frozen objective at the renewal point,
            // which includes the penalties of this pass.
            let f0 = self.f_here(&corr);
            if f0 < best_phi {
                let improved = best_phi - f0;
                best_phi = f0;
                best = self.layout.get(&self.model);
                if improved < lim.tol * f0 {
                    break;
                }
            } else {
                break;
            }
            match opt {
                Optimizer::LevenbergMarquardt => self.lm(&corr, lim.max_inner),
                Optimizer::ConjugateGradient => self.cg(&corr, lim.max_inner),
            }
        }
        // The last renewal may have been worse: return to the best.
        let corr = self.correspond();
        let f = self.f_here(&corr);
        if f > best_phi {
            self.layout.set(&mut self.model, &best);
        }
    }

    fn lm(&mut self, corr: &Correspondence, max_inner: usize) {
        let n = self.layout.n;
        let mut lambda = 1e-4;
        for _ in 0..max_inner {
            self.stats.iterations += 1;
            let (lin, _) = linearize(
                &self.model,
                &self.layout,
                &self.grid,
                self.cloud,
                corr,
                &self.penalties,
                true,
            );
            self.stats.evaluations += 1;
            let p0 = self.layout.get(&self.model);
            let dmax = lin.diag.iter().cloned().fold(0.0, f64::max).max(1e-30);
            let mut accepted = None;
            for _ in 0..12 {
                let mut a = DMatrix::from_row_slice(n, n, &lin.jtj);
                let mut g = DVector::from_column_slice(&lin.jtr);
                for i in 0..n {
                    if self.layout.fixed[i] {
                        for j in 0..n {
                            a[(i, j)] = 0.0;
                            a[(j, i)] = 0.0;
                        }
                        a[(i, i)] = 1.0;
                        g[i] = 0.0;
                    } else {
                        a[(i, i)] += lambda * lin.diag[i].max(1e-9 * dmax) + 1e-12 * dmax;
                    }
                }
                let step = match a.cholesky() {
                    Some(ch) => ch.solve(&(-g)),
                    None => {
                        lambda *= 10.0;
                        continue;
                    }
                };
                let p1: Vec<f64> = p0.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
                let f1 = self.f_at(&p1, corr);
                if f1 < lin.f {
                    accepted = Some((p1, f1));
                    lambda = (lambda / 3.0).max(1e-9);
                    break;
                }
                lambda *= 4.0;
            }
            match accepted {
                Some((p1, f1)) => {
                    self.layout.set(&mut self.model, &p1);
                    if lin.f - f1 < 1e-5 * lin.f {
                        break;
                    }
                }
                None => break,
            }
        }
    }

    fn cg(&mut self, corr: &Correspondence, max_inner: usize) {
        let n = self.layout.n;
        let mut prev_g: Option<Vec<f64>> = None;
        let mut prev_z: Vec<f64> = vec![0.0; n];
        let mut dir = vec![0.0; n];
        for _ in 0..max_inner {
            self.stats.iterations += 1;
            let (lin, _) = linearize(
                &self.model,
                &self.layout,
                &self.grid,
                self.cloud,
                corr,
                &self.penalties,
                false,
            );
            self.stats.evaluations += 1;
            // Gradient of F is 2Jᵀr; precondition with the Gauss–Newton
            // diagonal 2·diag(JᵀJ).
            let dmax = lin.diag.iter().cloned().fold(0.0, f64::max).max(1e-30);
            let g: Vec<f64> = (0..n)
                .map(|i| {
                    if self.layout.fixed[i] {
                        0.0
                    } else {
                        2.0 * lin.jtr[i]
                    }
                })
                .collect();
            let z: Vec<f64> = (0..n)
                .map(|i| g[i] / (2.0 * lin.diag[i].max(1e-9 * dmax)))
                .collect();
            // Polak–Ribière+ with restarts.
            let beta = match &prev_g {
                Some(pg) => {
                    let num: f64 = (0..n).map(|i| z[i] * (g[i] - pg[i])).sum();
                    let den: f64 = (0..n).map(|i| prev_z[i] * pg[i]).sum();
                    if den > 0.0 {
                        (num / den).max(0.0)
                    } else {
                        0.0
                    }
                }
                None => 0.0,
            };
            for i in 0..n {
                dir[i] = -z[i] + beta * dir[i];
            }
            let mut slope: f64 = (0..n).map(|i| g[i] * dir[i]).sum();
            if slope >= 0.0 {
                for i in 0..n {
                    dir[i] = -z[i];
                }
                slope = (0..n).map(|i| g[i] * dir[i]).sum();
            }
            if slope >= 0.0 {
                break;
            }
            let p0 = self.layout.get(&self.model);
            let at = |a: f64| -> Vec<f64> { (0..n).map(|i| p0[i] + a * dir[i]).collect() };
            // Line search: try the preconditioned Newton step α = 1, then
            // the minimiser of the parabola through φ(0), φ'(0), φ(α).
            let mut alpha = 1.0;
            let mut best: Option<(f64, f64)> = None;
            for _ in 0..12 {
                let f1 = self.f_at(&at(alpha), corr);
                if f1 < lin.f {
                    best = Some((alpha, f1));
                    let c = (f1 - lin.f - slope * alpha) / (alpha * alpha);
                    if c > 0.0 {
                        let a2 = (-slope / (2.0 * c)).min(4.0 * alpha);
                        if (a2 - alpha).abs() > 1e-3 * alpha {
                            let f2 = self.f_at(&at(a2), corr);
                            if f2 < f1 {
                                best = Some((a2, f2));
                            }
                        }
                    }
                    break;
                }
                let c = (f1 - lin.f - slope * alpha) / (alpha * alpha);
                alpha = if c > 0.0 && f1.is_finite() {
                    (-slope / (2.0 * c)).clamp(0.1 * alpha, 0.5 * alpha)
                } else {
                    0.25 * alpha
                };
            }
            let Some((a, f1)) = best else { break };
            self.layout.set(&mut self.model, &at(a));
            prev_g = Some(g);
            prev_z = z;
            if lin.f - f1 < 1e-7 * lin.f {
                break;
            }
        }
    }
}
