//! Cubic B-spline curves: open (clamped, end values are the end control
//! points) and closed (periodic, for cross-sections); scalar or 2-D valued.
//! Basis values with first and second derivatives, exact knot insertion
//! (Boehm), curvature and its integral (eq. 20).

use serde::{Deserialize, Serialize};

use crate::dual::{Dual, Scalar};
use crate::error::FitError;

/// Polynomial degree of every curve (cubic).
pub const DEGREE: usize = 3;

/// A cubic B-spline over the parameter interval [0, 1].
///
/// Open curves store the full clamped knot vector (`n + 4` knots, four zeros
/// and four ones at the ends). Closed curves store the `n` base knots of one
/// period, `0 = τ₀ < τ₁ < … < τₙ₋₁ < 1`, extended by `τᵢ₊ₙ = τᵢ + 1`; basis
/// function `i` (support `[τᵢ, τᵢ₊₄]`) belongs to control point `i mod n`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BSpline {
    /// Periodic (closed) or clamped (open).
    pub closed: bool,
    /// Components per control point: 1 (scalar curve) or 2 (planar curve).
    pub dim: usize,
    /// Knot vector (see the type's documentation for the two layouts).
    pub knots: Vec<f64>,
    /// Control points, `dim` values each, flattened.
    pub control: Vec<f64>,
}

/// The four basis functions that are non-zero at one parameter value.
#[derive(Clone, Copy, Debug)]
pub struct Basis {
    /// Control-point index of each basis function.
    pub index: [usize; 4],
    /// Values, first and second derivatives of the four basis functions.
    pub n: [[f64; 4]; 3],
}

impl BSpline {
    /// An open curve with uniformly spaced interior knots.
    pub fn open_uniform(dim: usize, control: Vec<f64>) -> Result<BSpline, FitError> {
        let n = control.len() / dim.max(1);
        if !(1..=2).contains(&dim) || control.len() != n * dim || n < 4 {
            return Err(FitError::InvalidCurve(format!(
                "an open cubic curve needs at least 4 control points of dimension 1 or 2, got {} values of dimension {dim}",
                control.len()
            )));
        }
        let mut knots = vec![0.0; 4];
        for i in 1..n - 3 {
            knots.push(i as f64 / (n - 3) as f64);
        }
        knots.extend([1.0; 4]);
        Ok(BSpline {
            closed: false,
            dim,
            knots,
            control,
        })
    }

    /// A closed (periodic) curve with uniformly spaced knots.
    pub fn closed_uniform(dim: usize, control: Vec<f64>) -> Result<BSpline, FitError> {
        let n = control.len() / dim.max(1);
        if !(1..=2).contains(&dim) || control.len() != n * dim || n < 4 {
            return Err(FitError::InvalidCurve(format!(
                "a closed cubic curve needs at least 4 control points of dimension 1 or 2, got {} values of dimension {dim}",
                control.len()
            )));
        }
        Ok(BSpline {
            closed: true,
            dim,
            knots: (0..n).map(|i| i as f64 / n as f64).collect(),
            control,
        })
    }

    /// An open scalar curve that is the constant `value` (four control points,
    /// the minimum a cubic needs: the paper's "control points at the ends").
    pub fn constant(value: f64) -> BSpline {
        BSpline::open_uniform(1, vec![value; 4]).expect("4 control points")
    }

    /// A closed planar curve close to the circle of radius `r` about the
    /// origin, with `n` control points (least-squares over the basis).
    pub fn circle(r: f64, n: usize) -> BSpline {
        let n = n.max(4);
        // A uniform periodic cubic through control points on a circle of
        // radius ρ stays between ρ(2 + cos θ)/3 and ρ·cos(θ/2)… its mean
        // radius is close to ρ·(1 + 2cos θ)/3 + … ; fit ρ numerically instead.
        let probe = |rho: f64| {
            let ctrl: Vec<f64> = (0..n)
                .flat_map(|i| {
                    // Control point i sits under basis i, centred at τᵢ₊₂.
                    let a = std::f64::consts::TAU * (i as f64 + 2.0) / n as f64;
                    [rho * a.cos(), rho * a.sin()]
                })
                .collect();
            BSpline::closed_uniform(2, ctrl).expect("n ≥ 4")
        };
        let c1 = probe(1.0);
        let m = 256;
        let mean: f64 = (0..m)
            .map(|i| {
                let p = c1.eval(i as f64 / m as f64);
                (p[0] * p[0] + p[1] * p[1]).sqrt()
            })
            .sum::<f64>()
            / m as f64;
        probe(r / mean)
    }

    /// Number of control points.
    pub fn len(&self) -> usize {
        self.control.len() / self.dim
    }

    /// Whether the curve has no control points (never true for a valid curve).
    pub fn is_empty(&self) -> bool {
        self.control.is_empty()
    }

    /// Checks the structure (knot counts, order, finiteness).
    pub fn validate(&self) -> Result<(), FitError> {
        let n = self.len();
        let bad = |m: String| Err(FitError::InvalidCurve(m));
        if !(1..=2).contains(&self.dim) || self.control.len() != n * self.dim || n < 4 {
            return bad(format!(
                "curve has {} control values of dimension {} (need ≥ 4 points, dimension 1 or 2)",
                self.control.len(),
                self.dim
            ));
        }
        let want = if self.closed { n } else { n + 4 };
        if self.knots.len() != want {
            return bad(format!(
                "curve with {n} control points needs {want} knots, found {}",
                self.knots.len()
            ));
        }
        if self.knots.windows(2).any(|w| w[1] < w[0]) {
            return bad("knots must not decrease".into());
        }
        if self
            .knots
            .iter()
            .chain(&self.control)
            .any(|x| !x.is_finite())
        {
            return bad("knots and control points must be finite".into());
        }
        if self.closed {
            if self.knots[0] != 0.0 || *self.knots.last().unwrap() >= 1.0 {
                return bad("closed curve knots must start at 0 and stay below 1".into());
            }
            if self.knots.windows(2).any(|w| w[1] <= w[0]) {
                return bad("closed curve knots must increase strictly".into());
            }
        } else if self.knots[..4] != [0.0; 4] || self.knots[n..] != [1.0; 4] {
            return bad("open curve knots must be clamped: four 0s first, four 1s last".into());
        }
        Ok(())
    }

    /// Knot `i` of the (for closed curves, periodically extended) sequence.
    pub fn knot(&self, i: isize) -> f64 {
        if self.closed {
            let n = self.knots.len() as isize;
            self.knots[i.rem_euclid(n) as usize] + i.div_euclid(n) as f64
        } else {
            self.knots[i.clamp(0, self.knots.len() as isize - 1) as usize]
        }
    }

    /// The knot span containing `u` (index k with t_k ≤ u < t_{k+1}) and `u`
    /// brought into the domain.
    fn span(&self, u: f64) -> (usize, f64) {
        if self.closed {
            let u = u - u.floor();
            let k = self.knots.partition_point(|&t| t <= u).saturating_sub(1);
            (k, u)
        } else {
            let n = self.len();
            let u = if u.is_nan() { 0.0 } else { u.clamp(0.0, 1.0) };
            let k = self.knots[..n]
                .partition_point(|&t| t <= u)
                .saturating_sub(1);
            (k.clamp(DEGREE, n - 1), u)
        }
    }

    /// The non-zero basis functions at `u` with two derivatives
    /// (Piegl & Tiller's algorithm A2.3 for degree 3).
    pub fn basis(&self, u: f64) -> Basis {
        const P: usize = DEGREE;
        let (k, u) = self.span(u);
        let ki = k as isize;
        let t = |i: isize| self.knot(i);
        let mut left = [0.0; P + 1];
        let mut right = [0.0; P + 1];
        let mut ndu = [[0.0; P + 1]; P + 1];
        ndu[0][0] = 1.0;
        for j in 1..=P {
            left[j] = u - t(ki + 1 - j as isize);
            right[j] = t(ki + j as isize) - u;
            let mut saved = 0.0;
            for r in 0..j {
                ndu[j][r] = right[r + 1] + left[j - r];
                let temp = ndu[r][j - 1] / ndu[j][r];
                ndu[r][j] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            ndu[j][j] = saved;
        }
        let mut ders = [[0.0; P + 1]; 3];
        for j in 0..=P {
            ders[0][j] = ndu[j][P];
        }
        let mut a = [[0.0; P + 1]; 2];
        for r in 0..=P as isize {
            let (mut s1, mut s2) = (0usize, 1usize);
            a[0][0] = 1.0;
            for kk in 1..=2isize {
                let mut d = 0.0;
                let rk = r - kk;
                let pk = P as isize - kk;
                if r >= kk {
                    a[s2][0] = a[s1][0] / ndu[(pk + 1) as usize][rk as usize];
                    d = a[s2][0] * ndu[rk as usize][pk as usize];
                }
                let j1 = if rk >= -1 { 1 } else { -rk };
                let j2 = if r - 1 <= pk { kk - 1 } else { P as isize - r };
                for j in j1..=j2 {
                    a[s2][j as usize] = (a[s1][j as usize] - a[s1][(j - 1) as usize])
                        / ndu[(pk + 1) as usize][(rk + j) as usize];
                    d += a[s2][j as usize] * ndu[(rk + j) as usize][pk as usize];
                }
                if r <= pk {
                    a[s2][kk as usize] =
                        -a[s1][(kk - 1) as usize] / ndu[(pk + 1) as usize][r as usize];
                    d += a[s2][kk as usize] * ndu[r as usize][pk as usize];
                }
                ders[kk as usize][r as usize] = d;
                std::mem::swap(&mut s1, &mut s2);
            }
        }
        let mut f = P as f64;
        for row in ders.iter_mut().skip(1) {
            for x in row.iter_mut() {
                *x *= f;
            }
            f *= (P - 1) as f64;
        }
        let n = self.len() as isize;
        let mut index = [0usize; 4];
        for (j, ix) in index.iter_mut().enumerate() {
            let i = ki - P as isize + j as isize;
            *ix = if self.closed {
                i.rem_euclid(n) as usize
            } else {
                i as usize
            };
        }
        Basis { index, n: ders }
    }

    /// The `d`-th derivative (0, 1 or 2) of the curve at `u`; unused
    /// components are zero.
    pub fn eval_deriv(&self, u: f64, d: usize) -> [f64; 2] {
        let b = self.basis(u);
        let mut out = [0.0; 2];
        for j in 0..4 {
            for (c, o) in out.iter_mut().enumerate().take(self.dim) {
                *o += b.n[d][j] * self.control[b.index[j] * self.dim + c];
            }
        }
        out
    }

    /// The curve's value at `u`.
    pub fn eval(&self, u: f64) -> [f64; 2] {
        self.eval_deriv(u, 0)
    }

    /// Inserts the knot `u` without changing the curve (Boehm's algorithm).
    /// Returns false (and changes nothing) if `u` is outside the domain or
    /// closer than `1e-9` to an existing knot.
    pub fn insert_knot(&mut self, u: f64) -> bool {
        if !(u > 0.0 && u < 1.0) {
            return false;
        }
        if self.knots.iter().any(|&t| (t - u).abs() < 1e-9) {
            return false;
        }
        let (k, _) = self.span(u);
        let ki = k as isize;
        let dim = self.dim;
        let n = self.len();
        let alpha = |i: isize| (u - self.knot(i)) / (self.knot(i + DEGREE as isize) - self.knot(i));
        let p = |i: isize| -> &[f64] {
            let j = if self.closed {
                i.rem_euclid(n as isize) as usize
            } else {
                i as usize
            };
            &self.control[j * dim..(j + 1) * dim]
        };
        let mut control = Vec::with_capacity((n + 1) * dim);
        if self.closed {
            // New point m stands for the representative m' ≡ m (mod n+1) in
            // [k-2, k-2+n]; points k-2..=k are blended, later ones shift by one.
            for m in 0..=n as isize {
                let ip = ki - 2 + (m - (ki - 2)).rem_euclid(n as isize + 1);
                if ip <= ki {
                    let a = alpha(ip);
                    for c in 0..dim {
                        control.push((1.0 - a) * p(ip - 1)[c] + a * p(ip)[c]);
                    }
                } else {
                    control.extend_from_slice(p(ip - 1));
                }
            }
            self.knots.insert(k + 1, u);
        } else {
            for i in 0..=n as isize {
                if i <= ki - 3 {
                    control.extend_from_slice(p(i));
                } else if i <= ki {
                    let a = alpha(i);
                    for c in 0..dim {
                        control.push((1.0 - a) * p(i - 1)[c] + a * p(i)[c]);
                    }
                } else {
                    control.extend_from_slice(p(i - 1));
                }
            }
            self.knots.insert(k + 1, u);
        }
        self.control = control;
        true
    }

    /// Signed curvature at `u` from the first two derivatives: for a scalar
    /// curve that of its graph (u, y(u)), for a planar curve the usual one.
    pub fn curvature(&self, u: f64) -> f64 {
        let d1 = self.eval_deriv(u, 1);
        let d2 = self.eval_deriv(u, 2);
        curvature_of(self.dim, d1, d2)
    }

    /// κ of eq. 20, ∫|curvature(u)| du by the midpoint rule on `m` samples,
    /// with |·| smoothed as √(k² + ε²) so that it can be differentiated.
    pub fn total_curvature(&self, m: usize) -> f64 {
        self.total_curvature_terms(m).iter().map(|t| t.0).sum()
    }

    /// The quadrature terms of [`Self::total_curvature`]: for each sample its
    /// weighted smoothed |curvature| and the gradient of that term with
    /// respect to the control values (index, ∂term/∂value).
    pub fn total_curvature_terms(&self, m: usize) -> Vec<(f64, Vec<(usize, f64)>)> {
        let m = m.max(1);
        let w = 1.0 / m as f64;
        (0..m)
            .map(|q| {
                let u = (q as f64 + 0.5) * w;
                let b = self.basis(u);
                let mut d1 = [Dual::<4>::cst(0.0); 2];
                let mut d2 = [Dual::<4>::cst(0.0); 2];
                let mut v1 = [0.0; 2];
                let mut v2 = [0.0; 2];
                for j in 0..4 {
                    for c in 0..self.dim {
                        let x = self.control[b.index[j] * self.dim + c];
                        v1[c] += b.n[1][j] * x;
                        v2[c] += b.n[2][j] * x;
                    }
                }
                for c in 0..self.dim {
                    d1[c] = Dual::var(v1[c], c);
                    d2[c] = Dual::var(v2[c], 2 + c);
                }
                let k = curvature_of(self.dim, d1, d2);
                let eps = 1e-3;
                let s = (k * k + Dual::cst(eps * eps)).sqrt();
                let mut grad = Vec::with_capacity(4 * self.dim);
                for j in 0..4 {
                    for c in 0..self.dim {
                        let g = w * (s.du[c] * b.n[1][j] + s.du[2 + c] * b.n[2][j]);
                        grad.push((b.index[j] * self.dim + c, g));
                    }
                }
                (w * s.re, grad)
            })
            .collect()
    }
}

/// Curvature from first and second derivatives (see [`BSpline::curvature`]).
fn curvature_of<S: Scalar>(dim: usize, d1: [S; 2], d2: [S; 2]) -> S {
    if dim == 1 {
        let g = S::cst(1.0) + d1[0] * d1[0];
        d2[0] / (g * g.sqrt())
    } else {
        let l = d1[0] * d1[0] + d1[1] * d1[1] + S::cst(1e-18);
        (d1[0] * d2[1] - d1[1] * d2[0]) / (l * l.sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample_open() -> BSpline {
        BSpline::open_uniform(1, vec![0.0, 1.0, -0.5, 2.0, 0.3, 1.1]).unwrap()
    }

    fn sample_closed() -> BSpline {
        BSpline::closed_uniform(
            2,
            vec![1.0, 0.0, 0.3, 1.2, -1.0, 0.2, -0.4, -1.0, 0.8, -0.7],
        )
        .unwrap()
    }

    #[test]
    fn partition_of_unity_and_clamped_ends() {
        for c in [sample_open(), sample_closed()] {
            for i in 0..=50 {
                let b = c.basis(i as f64 / 50.0);
                let s: f64 = b.n[0].iter().sum();
                assert!((s - 1.0).abs() < 1e-12);
                assert!(b.n[1].iter().sum::<f64>().abs() < 1e-9);
                assert!(b.n[2].iter().sum::<f64>().abs() < 1e-7);
            }
        }
        let c = sample_open();
        assert!((c.eval(0.0)[0] - 0.0).abs() < 1e-12);
        assert!((c.eval(1.0)[0] - 1.1).abs() < 1e-12);
    }

    #[test]
    fn derivatives_match_differences() {
        for c in [sample_open(), sample_closed()] {
            let h = 1e-5;
            for i in 1..20 {
                let u = i as f64 / 20.0 + 0.013;
                for d in 0..2 {
                    let fd = (c.eval_deriv(u + h, d)[0] - c.eval_deriv(u - h, d)[0]) / (2.0 * h);
                    let an = c.eval_deriv(u, d + 1)[0];
                    assert!((fd - an).abs() < 1e-4 * (1.0 + an.abs()), "{fd} vs {an}");
                }
            }
        }
    }

    #[test]
    fn closed_curve_is_periodic() {
        let c = sample_closed();
        for d in 0..3 {
            let a = c.eval_deriv(0.0, d);
            let b = c.eval_deriv(1.0 - 1e-12, d);
            assert!((a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6);
        }
    }

    #[test]
    fn circle_is_close_to_circle() {
        let c = BSpline::circle(1.0, 8);
        for i in 0..100 {
            let p = c.eval(i as f64 / 100.0);
            let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
            assert!((r - 1.0).abs() < 0.01, "{r}");
        }
        // Counter-clockwise: positive curvature.
        assert!(c.curvature(0.3) > 0.9);
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn curvature_integral_gradient() {
        let c = sample_closed();
        let terms = c.total_curvature_terms(64);
        let mut g = vec![0.0; c.control.len()];
        for (_, gr) in &terms {
            for &(i, v) in gr {
                g[i] += v;
            }
        }
        let h = 1e-6;
        for i in 0..c.control.len() {
            let mut a = c.clone();
            a.control[i] += h;
            let mut b = c.clone();
            b.control[i] -= h;
            let fd = (a.total_curvature(64) - b.total_curvature(64)) / (2.0 * h);
            assert!(
                (fd - g[i]).abs() < 1e-5 * (1.0 + fd.abs()),
                "{i}: {fd} vs {}",
                g[i]
            );
        }
    }

    proptest! {
        #[test]
        fn knot_insertion_keeps_curve(u in 0.01f64..0.99, closed: bool, seed in 0u64..1000) {
            let mut c = if closed { sample_closed() } else { sample_open() };
            for (i, x) in c.control.iter_mut().enumerate() {
                *x += ((seed as f64 + i as f64) * 1.7).sin();
            }
            let before = c.clone();
            prop_assert!(c.insert_knot(u));
            prop_assert_eq!(c.len(), before.len() + 1);
            c.validate().unwrap();
            for i in 0..=40 {
                let t = i as f64 / 40.0;
                let (a, b) = (before.eval(t), c.eval(t));
                prop_assert!((a[0] - b[0]).abs() < 1e-10 && (a[1] - b[1]).abs() < 1e-10);
            }
        }
    }
}
