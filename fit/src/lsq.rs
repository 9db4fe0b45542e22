//! Dense Levenberg–Marquardt for the small superquadric solves (a handful
//! of parameters, a few hundred residuals): the inside–outside initialiser
//! ([`crate::superquadric_init`]) and the probabilistic recovery
//! ([`crate::superquadric_recovery`]). The model fits of
//! [`crate::optimize`] have their own sparse solver.

use nalgebra::{SMatrix, SVector};

/// A least-squares problem over `N` parameters.
pub(crate) trait LeastSquares<const N: usize> {
    /// The residuals at `x`.
    fn residuals(&self, x: &[f64; N], out: &mut Vec<f64>);

    /// The residuals and their Jacobian (one row per residual) at `x`; by
    /// default forward differences of [`LeastSquares::residuals`].
    fn jacobian(&self, x: &[f64; N], res: &mut Vec<f64>, jac: &mut Vec<[f64; N]>) {
        self.residuals(x, res);
        jac.clear();
        jac.resize(res.len(), [0.0; N]);
        let mut trial = Vec::with_capacity(res.len());
        for j in 0..N {
            let h = 1e-6 * (1.0 + x[j].abs());
            let mut q = *x;
            q[j] += h;
            self.residuals(&q, &mut trial);
            for (row, (a, b)) in jac.iter_mut().zip(trial.iter().zip(res.iter())) {
                row[j] = (a - b) / h;
            }
        }
    }

    /// Keeps `x` in the problem's domain (applied to every step).
    fn project(&self, _x: &mut [f64; N]) {}

    /// Called with each accepted `x`, which it may re-express (e.g. fold a
    /// rotation increment into a frame and zero it).
    fn accept(&mut self, _x: &mut [f64; N]) {}
}

/// Levenberg–Marquardt from `x` for at most `iterations` Jacobians,
/// stopping when a step lowers the cost by less than `rel_tol` of it.
/// Returns the cost (sum of squares) and the parameters.
pub(crate) fn levenberg_marquardt<const N: usize, P: LeastSquares<N>>(
    problem: &mut P,
    mut x: [f64; N],
    iterations: usize,
    rel_tol: f64,
) -> (f64, [f64; N]) {
    let (mut res, mut trial) = (Vec::new(), Vec::new());
    let mut jac = Vec::new();
    problem.residuals(&x, &mut res);
    let mut cost: f64 = res.iter().map(|r| r * r).sum();
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        problem.jacobian(&x, &mut res, &mut jac);
        let mut jtj = SMatrix::<f64, N, N>::zeros();
        let mut jtr = SVector::<f64, N>::zeros();
        for (row, r) in jac.iter().zip(&res) {
            for a in 0..N {
                jtr[a] += row[a] * r;
                for b in a..N {
                    jtj[(a, b)] += row[a] * row[b];
                }
            }
        }
        for a in 0..N {
            for b in 0..a {
                jtj[(a, b)] = jtj[(b, a)];
            }
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut m = jtj;
            for a in 0..N {
                m[(a, a)] += lambda * (jtj[(a, a)] + 1e-9);
            }
            let Some(step) = m.cholesky().map(|c| c.solve(&(-jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let mut q = x;
            for a in 0..N {
                q[a] += step[a];
            }
            problem.project(&mut q);
            problem.residuals(&q, &mut trial);
            let c: f64 = trial.iter().map(|r| r * r).sum();
            if c.is_finite() && c < cost {
                improved = (cost - c) > rel_tol * cost;
                problem.accept(&mut q);
                x = q;
                cost = c;
                std::mem::swap(&mut res, &mut trial);
                lambda = (lambda * 0.3).max(1e-9);
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (cost, x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fits y = a·exp(b·t) to exact data from a poor start.
    struct Exp(Vec<(f64, f64)>);
    impl LeastSquares<2> for Exp {
        fn residuals(&self, x: &[f64; 2], out: &mut Vec<f64>) {
            out.clear();
            out.extend(self.0.iter().map(|(t, y)| x[0] * (x[1] * t).exp() - y));
        }
    }

    #[test]
    fn recovers_an_exponential() {
        let data = (0..20)
            .map(|i| {
                let t = i as f64 / 10.0;
                (t, 1.5 * (-0.7 * t).exp())
            })
            .collect();
        let (cost, x) = levenberg_marquardt(&mut Exp(data), [1.0, 0.0], 50, 1e-12);
        assert!(cost < 1e-16, "{cost}");
        assert!(
            (x[0] - 1.5).abs() < 1e-6 && (x[1] + 0.7).abs() < 1e-6,
            "{x:?}"
        );
    }
}
