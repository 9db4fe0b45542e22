//! A small dense Levenberg–Marquardt solver for the calibration problems
//! (tens to a few hundred parameters, a few thousand residuals): normal
//! equations `(JᵀJ + λ·diag(JᵀJ)) δ = −Jᵀr` solved by Cholesky, Marquardt's
//! diagonal scaling, λ adapted by the gain ratio (Madsen, Nielsen & Tingleff,
//! "Methods for non-linear least squares problems", 2004, §3.2).

use nalgebra::{DMatrix, DVector};

/// A least-squares problem: residuals r(p) to minimise ½·|r|².
pub trait LeastSquares {
    fn num_params(&self) -> usize;
    /// Writes the residuals for `p` into `out` (cleared first).
    fn residuals(&self, p: &[f64], out: &mut Vec<f64>);
    /// The Jacobian ∂r/∂p at `p` (with `r` = residuals(p)). The default uses
    /// central differences over every parameter; problems with block
    /// structure override it.
    fn jacobian(&self, p: &[f64], r: &[f64]) -> DMatrix<f64> {
        numeric_jacobian(p, r.len(), |q, out| self.residuals(q, out), 0..p.len())
    }
    /// The normal equations' JᵀJ and Jᵀr at `p`. The default forms them
    /// from [`LeastSquares::jacobian`]; problems whose Jacobian is mostly
    /// zeros (each view's pose touches only its own rows) override it and
    /// accumulate the non-zero blocks, which is what keeps a solve over
    /// many views fast.
    fn normal_equations(&self, p: &[f64], r: &[f64]) -> (DMatrix<f64>, DVector<f64>) {
        let j = self.jacobian(p, r);
        let g = j.tr_mul(&DVector::from_column_slice(r));
        (j.tr_mul(&j), g)
    }
    /// The damped step: δ solving (JᵀJ + λ·D) δ = −g with D = diag(JᵀJ)
    /// (each floored at 1e-12); `None` when that matrix is not positive
    /// definite. The default factors the whole matrix; problems with block
    /// structure override it.
    fn damped_step(
        &self,
        jtj: &DMatrix<f64>,
        g: &DVector<f64>,
        lambda: f64,
    ) -> Option<DVector<f64>> {
        let mut a = jtj.clone();
        for i in 0..a.nrows() {
            a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
        }
        Some(a.cholesky()?.solve(&(-g)))
    }
}

/// Central-difference Jacobian columns `cols` of `f` at `p`; the other
/// columns stay zero.
pub fn numeric_jacobian(
    p: &[f64],
    m: usize,
    f: impl Fn(&[f64], &mut Vec<f64>),
    cols: impl Iterator<Item = usize>,
) -> DMatrix<f64> {
    let mut j = DMatrix::zeros(m, p.len());
    let mut q = p.to_vec();
    let (mut rp, mut rm) = (Vec::with_capacity(m), Vec::with_capacity(m));
    for c in cols {
        let h = step(p[c]);
        q[c] = p[c] + h;
        f(&q, &mut rp);
        q[c] = p[c] - h;
        f(&q, &mut rm);
        q[c] = p[c];
        for i in 0..m {
            j[(i, c)] = (rp[i] - rm[i]) / (2.0 * h);
        }
    }
    j
}

/// Difference step balancing truncation and rounding error for central
/// differences (≈ ε^(1/3) relative).
pub fn step(x: f64) -> f64 {
    6e-6 * x.abs().max(1e-2)
}

/// Solver settings.
#[derive(Debug, Clone, Copy)]
pub struct LevenbergMarquardt {
    pub max_iterations: usize,
    /// Stop when the relative decrease of the cost is below this.
    pub cost_tolerance: f64,
    /// Stop when the relative step size is below this.
    pub step_tolerance: f64,
    /// Initial damping relative to the largest diagonal of JᵀJ.
    pub initial_lambda: f64,
}

impl Default for LevenbergMarquardt {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            cost_tolerance: 1e-15,
            step_tolerance: 1e-12,
            initial_lambda: 1e-3,
        }
    }
}

/// What the solver returns.
#[derive(Debug, Clone)]
pub struct LmReport {
    pub params: Vec<f64>,
    pub residuals: Vec<f64>,
    /// Σ r², the sum of squared residuals.
    pub sum_squares: f64,
    pub iterations: usize,
    /// JᵀJ at the solution (for covariances).
    pub jtj: DMatrix<f64>,
}

impl LmReport {
    /// Parameter covariance σ²·(JᵀJ)⁻¹ with σ² = Σr² / (m − n), the usual
    /// estimate from the residuals (as OpenCV's `stdDeviations`). `None`
    /// when JᵀJ is singular.
    pub fn covariance(&self) -> Option<DMatrix<f64>> {
        let m = self.residuals.len();
        let n = self.params.len();
        if m <= n {
            return None;
        }
        let s2 = self.sum_squares / (m - n) as f64;
        let inv = self.jtj.clone().cholesky()?.inverse();
        Some(inv * s2)
    }

    /// Standard deviation of each parameter (NaN where unavailable).
    pub fn std_devs(&self) -> Vec<f64> {
        match self.covariance() {
            Some(c) => (0..c.nrows()).map(|i| c[(i, i)].max(0.0).sqrt()).collect(),
            None => vec![f64::NAN; self.params.len()],
        }
    }
}

impl LevenbergMarquardt {
    pub fn solve(&self, problem: &dyn LeastSquares, start: &[f64]) -> LmReport {
        let n = problem.num_params();
        assert_eq!(start.len(), n, "parameter count");
        let mut p = start.to_vec();
        let mut r = Vec::new();
        problem.residuals(&p, &mut r);
        let mut cost = sum_sq(&r);
        let mut lambda = 0.0;
        let mut nu = 2.0;
        let mut iterations = 0;
        let (mut jtj, mut g) = problem.normal_equations(&p, &r);
        let mut trial = Vec::new();
        while iterations < self.max_iterations {
            iterations += 1;
            if lambda == 0.0 {
                let maxd = (0..n).map(|i| jtj[(i, i)]).fold(0.0, f64::max);
                lambda = self.initial_lambda * maxd.max(1e-12);
            }
            // Marquardt scaling: damp along diag(JᵀJ) so parameters of very
            // different scales (pixels vs radians) are treated alike.
            let Some(delta) = problem.damped_step(&jtj, &g, lambda) else {
                lambda *= nu;
                nu *= 2.0;
                continue;
            };
            let pnorm = p.iter().map(|v| v * v).sum::<f64>().sqrt();
            if delta.norm() <= self.step_tolerance * (pnorm + self.step_tolerance) {
                break;
            }
            let q: Vec<f64> = p.iter().zip(delta.iter()).map(|(a, b)| a + b).collect();
            problem.residuals(&q, &mut trial);
            let new_cost = sum_sq(&trial);
            // Predicted decrease of the quadratic model.
            let mut damp = delta.clone();
            for i in 0..n {
                damp[i] *= lambda * jtj[(i, i)].max(1e-12);
            }
            let predicted = delta.dot(&(damp - &g));
            let rho = (cost - new_cost) / predicted.max(1e-300);
            if new_cost.is_finite() && new_cost < cost {
                let rel = (cost - new_cost) / cost.max(1e-300);
                p = q;
                std::mem::swap(&mut r, &mut trial);
                cost = new_cost;
                lambda *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                nu = 2.0;
                (jtj, g) = problem.normal_equations(&p, &r);
                if rel < self.cost_tolerance || cost == 0.0 {
                    break;
                }
            } else {
                lambda *= nu;
                nu *= 2.0;
                if lambda > 1e30 {
                    break;
                }
            }
        }
        LmReport {
            params: p,
            sum_squares: cost,
            residuals: r,
            iterations,
            jtj,
        }
    }
}

fn sum_sq(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock as residuals: (1 − x, 10 (y − x²)).
    struct Rosen;
    impl LeastSquares for Rosen {
        fn num_params(&self) -> usize {
            2
        }
        fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
            out.clear();
            out.push(1.0 - p[0]);
            out.push(10.0 * (p[1] - p[0] * p[0]));
        }
    }

    #[test]
    fn solves_rosenbrock() {
        let r = LevenbergMarquardt::default().solve(&Rosen, &[-1.2, 1.0]);
        assert!(
            (r.params[0] - 1.0).abs() < 1e-8 && (r.params[1] - 1.0).abs() < 1e-8,
            "{:?}",
            r.params
        );
    }

    /// Fitting a line to noisy points: std devs match the closed form.
    struct Line(Vec<(f64, f64)>);
    impl LeastSquares for Line {
        fn num_params(&self) -> usize {
            2
        }
        fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
            out.clear();
            out.extend(self.0.iter().map(|(x, y)| p[0] * x + p[1] - y));
        }
    }

    #[test]
    fn line_fit_std_devs_match_closed_form() {
        let pts: Vec<(f64, f64)> = (0..20)
            .map(|i| {
                let x = i as f64;
                (x, 2.0 * x + 1.0 + if i % 2 == 0 { 0.1 } else { -0.1 })
            })
            .collect();
        let r = LevenbergMarquardt::default().solve(&Line(pts.clone()), &[0.0, 0.0]);
        let n = pts.len() as f64;
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let s2 = r.sum_squares / (n - 2.0);
        let sd_slope = (s2 / sxx).sqrt();
        let sd = r.std_devs();
        assert!(
            (sd[0] - sd_slope).abs() < 1e-6 * sd_slope,
            "{} vs {}",
            sd[0],
            sd_slope
        );
    }
}
