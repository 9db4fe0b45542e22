//! Forward-mode dual numbers: the scalar type that makes ∂x/∂(slot value) of
//! a generative model exact and cheap (DESIGN §5.4; an exact replacement for
//! the paper's central differences, eq. 12).
//!
//! A [`Dual`] carries a value and up to [`MAX_PARTIALS`] partial derivatives.
//! The engine seeds one partial per scalar component of the slot values at a
//! sample, evaluates the model once, and reads ∂x/∂γ(u) off the result.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// How many independent partial derivatives one [`Dual`] carries. A model's
/// slots may have at most this many scalar components in total.
pub const MAX_PARTIALS: usize = 8;

/// The scalar operations a generative model is written in. Implemented by
/// `f64` (plain evaluation) and [`Dual`] (evaluation with derivatives).
pub trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Send
    + Sync
{
    /// A constant (all partials zero).
    fn cst(x: f64) -> Self;
    /// The value part.
    fn re(&self) -> f64;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn sqrt(self) -> Self;
    fn exp(self) -> Self;
    fn abs(self) -> Self;
    /// Natural logarithm, guarded: arguments below [`LN_FLOOR`] are taken
    /// as `LN_FLOOR`, so value and derivative stay finite.
    fn ln(self) -> Self;
    /// Signed power sgn(x)·|x|^e (superquadrics, Barr 1981), with a
    /// variable exponent. The exponent is floored at [`SPOW_MIN_EXPONENT`];
    /// at x ≈ 0 the derivatives are guarded (see [`spow_parts`]).
    fn spow(self, e: Self) -> Self;
    /// sin(t)/t, 1 at t = 0 (Barr's bend without dividing by the curvature).
    fn sinc(self) -> Self;
    /// (1 − cos t)/t², 1/2 at t = 0.
    fn cosc(self) -> Self;
}

/// Smallest argument [`Scalar::ln`] takes.
pub const LN_FLOOR: f64 = 1e-300;
/// Smallest exponent [`Scalar::spow`] uses: near 0 the superquadric is a
/// box whose surface parametrisation degenerates.
pub const SPOW_MIN_EXPONENT: f64 = 0.02;
/// |x| below this counts as 0 in the derivatives of [`Scalar::spow`].
pub const SPOW_TINY: f64 = 1e-12;

/// Value and partial derivatives (∂/∂x, ∂/∂e) of sgn(x)·|x|^e.
///
/// ∂/∂x = e·|x|^(e−1) is unbounded at x = 0 for e < 1; it is evaluated at
/// max(|x|, [`SPOW_TINY`]) so it stays finite (a surface's x is usually a
/// constant cos/sin of the parameters, whose zero partials must not turn
/// into 0·∞ = NaN). ∂/∂e = f·ln|x| tends to 0 as x → 0 and is 0 there.
/// Below [`SPOW_MIN_EXPONENT`] the exponent is held (∂/∂e = 0).
pub fn spow_parts(x: f64, e: f64) -> (f64, f64, f64) {
    let (e, de_ok) = if e < SPOW_MIN_EXPONENT {
        (SPOW_MIN_EXPONENT, false)
    } else {
        (e, true)
    };
    let a = x.abs();
    if a < SPOW_TINY {
        let f = x.signum() * a.powf(e);
        let f = if a == 0.0 { 0.0 } else { f };
        return (f, e * SPOW_TINY.powf(e - 1.0), 0.0);
    }
    let p = a.powf(e);
    let f = x.signum() * p;
    let dx = e * p / a;
    let de = if de_ok { f * a.ln() } else { 0.0 };
    (f, dx, de)
}

/// Value and derivative of sin(t)/t (Taylor series near 0).
pub fn sinc_parts(t: f64) -> (f64, f64) {
    if t.abs() < 1e-4 {
        let t2 = t * t;
        (1.0 - t2 / 6.0 + t2 * t2 / 120.0, -t / 3.0 + t * t2 / 30.0)
    } else {
        let (s, c) = t.sin_cos();
        (s / t, (t * c - s) / (t * t))
    }
}

/// Value and derivative of (1 − cos t)/t² (Taylor series near 0).
pub fn cosc_parts(t: f64) -> (f64, f64) {
    if t.abs() < 1e-3 {
        let t2 = t * t;
        (
            0.5 - t2 / 24.0 + t2 * t2 / 720.0,
            -t / 12.0 + t * t2 / 180.0,
        )
    } else {
        // 1 − cos t = 2 sin²(t/2) without cancellation.
        let h = (0.5 * t).sin();
        let one_minus_c = 2.0 * h * h;
        let t2 = t * t;
        (
            one_minus_c / t2,
            (t * t.sin() - 2.0 * one_minus_c) / (t2 * t),
        )
    }
}

impl Scalar for f64 {
    fn cst(x: f64) -> Self {
        x
    }
    fn re(&self) -> f64 {
        *self
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
    fn ln(self) -> Self {
        f64::ln(self.max(LN_FLOOR))
    }
    fn spow(self, e: Self) -> Self {
        spow_parts(self, e).0
    }
    fn sinc(self) -> Self {
        sinc_parts(self).0
    }
    fn cosc(self) -> Self {
        cosc_parts(self).0
    }
}

/// A forward-mode dual number: value plus a fixed-size gradient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const N: usize = MAX_PARTIALS> {
    pub re: f64,
    pub du: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// A variable: value `x`, ∂/∂(variable `k`) = 1.
    pub fn var(x: f64, k: usize) -> Self {
        let mut du = [0.0; N];
        du[k] = 1.0;
        Dual { re: x, du }
    }

    /// Whether every partial is zero (a constant, such as a function of u
    /// or v alone).
    fn is_constant(&self) -> bool {
        self.du.iter().all(|&d| d == 0.0)
    }

    /// Applies a scalar function with value `f` and derivative `df` at `self`.
    fn chain(self, f: f64, df: f64) -> Self {
        let mut du = self.du;
        for d in &mut du {
            *d *= df;
        }
        Dual { re: f, du }
    }
}

impl<const N: usize> Scalar for Dual<N> {
    fn cst(x: f64) -> Self {
        Dual {
            re: x,
            du: [0.0; N],
        }
    }
    fn re(&self) -> f64 {
        self.re
    }
    fn sin(self) -> Self {
        // A constant's partials stay zero (only a zero's sign could differ,
        // which no later sum sees), so its derivative is not evaluated.
        if self.re.is_finite() && self.is_constant() {
            return Dual {
                re: self.re.sin(),
                du: self.du,
            };
        }
        self.chain(self.re.sin(), self.re.cos())
    }
    fn cos(self) -> Self {
        if self.re.is_finite() && self.is_constant() {
            return Dual {
                re: self.re.cos(),
                du: self.du,
            };
        }
        self.chain(self.re.cos(), -self.re.sin())
    }
    fn sqrt(self) -> Self {
        let s = self.re.sqrt();
        // d√x = 1/(2√x); at 0 the derivative is unbounded, keep it finite.
        self.chain(s, if s > 0.0 { 0.5 / s } else { 0.0 })
    }
    fn exp(self) -> Self {
        let e = self.re.exp();
        self.chain(e, e)
    }
    fn abs(self) -> Self {
        self.chain(self.re.abs(), if self.re < 0.0 { -1.0 } else { 1.0 })
    }
    fn ln(self) -> Self {
        if self.re < LN_FLOOR {
            self.chain(LN_FLOOR.ln(), 0.0)
        } else {
            self.chain(self.re.ln(), 1.0 / self.re)
        }
    }
    fn spow(self, e: Self) -> Self {
        let (f, dx, de) = spow_parts(self.re, e.re);
        let mut du = [0.0; N];
        for (k, d) in du.iter_mut().enumerate() {
            *d = dx * self.du[k] + de * e.du[k];
        }
        Dual { re: f, du }
    }
    fn sinc(self) -> Self {
        let (f, df) = sinc_parts(self.re);
        self.chain(f, df)
    }
    fn cosc(self) -> Self {
        let (f, df) = cosc_parts(self.re);
        self.chain(f, df)
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    fn add(mut self, o: Self) -> Self {
        self.re += o.re;
        for (a, b) in self.du.iter_mut().zip(o.du) {
            *a += b;
        }
        self
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    fn sub(mut self, o: Self) -> Self {
        self.re -= o.re;
        for (a, b) in self.du.iter_mut().zip(o.du) {
            *a -= b;
        }
        self
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let mut du = [0.0; N];
        for (k, d) in du.iter_mut().enumerate() {
            *d = self.du[k] * o.re + self.re * o.du[k];
        }
        Dual {
            re: self.re * o.re,
            du,
        }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.re;
        let q = self.re * inv;
        let mut du = [0.0; N];
        for (k, d) in du.iter_mut().enumerate() {
            *d = (self.du[k] - q * o.du[k]) * inv;
        }
        Dual { re: q, du }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    fn neg(mut self) -> Self {
        self.re = -self.re;
        for d in &mut self.du {
            *d = -*d;
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f<S: Scalar>(x: S, y: S) -> S {
        (x * y).sin() + (x / (y + S::cst(2.0))).sqrt() - x.cos() * y.exp()
    }

    #[test]
    fn dual_matches_central_differences() {
        let (x, y) = (0.7, 0.3);
        let d = f(Dual::<2>::var(x, 0), Dual::<2>::var(y, 1));
        let h = 1e-6;
        let dx = (f(x + h, y) - f(x - h, y)) / (2.0 * h);
        let dy = (f(x, y + h) - f(x, y - h)) / (2.0 * h);
        assert!((d.re - f(x, y)).abs() < 1e-15);
        assert!((d.du[0] - dx).abs() < 1e-8, "{} vs {dx}", d.du[0]);
        assert!((d.du[1] - dy).abs() < 1e-8);
    }

    /// Central-difference check of a two-argument function at (x, y).
    fn check2(
        f: &dyn Fn(Dual<2>, Dual<2>) -> Dual<2>,
        g: &dyn Fn(f64, f64) -> f64,
        x: f64,
        y: f64,
    ) {
        let d = f(Dual::var(x, 0), Dual::var(y, 1));
        assert!((d.re - g(x, y)).abs() < 1e-14, "value at ({x}, {y})");
        let h = 1e-6;
        let dx = (g(x + h, y) - g(x - h, y)) / (2.0 * h);
        let dy = (g(x, y + h) - g(x, y - h)) / (2.0 * h);
        assert!(
            (d.du[0] - dx).abs() <= 1e-6 * (1.0 + dx.abs()),
            "∂x at ({x}, {y}): {} vs {dx}",
            d.du[0]
        );
        assert!(
            (d.du[1] - dy).abs() <= 1e-6 * (1.0 + dy.abs()),
            "∂y at ({x}, {y}): {} vs {dy}",
            d.du[1]
        );
    }

    #[test]
    fn new_operators_match_central_differences() {
        for &x in &[-1.7, -0.6, -0.013, 0.02, 0.3, 0.99, 2.5] {
            for &e in &[0.1, 0.45, 1.0, 1.8, 3.0] {
                check2(&|a, b| a.spow(b), &|a, b| a.spow(b), x, e);
            }
            // Compositions, as a superquadric uses them.
            check2(
                &|a, b| (a * b).cos().spow(b) * a.sin().spow(b * Dual::cst(0.5)),
                &|a, b| (a * b).cos().spow(b) * a.sin().spow(b * 0.5),
                x,
                0.7,
            );
        }
        for &t in &[-2.0, -0.5, -1e-3, -2e-5, 0.0, 3e-5, 5e-4, 0.2, 1.5, 3.0] {
            check2(&|a, b| (a * b).sinc(), &|a, b| (a * b).sinc(), t, 1.3);
            check2(&|a, b| (a * b).cosc(), &|a, b| (a * b).cosc(), t, 1.3);
        }
        for &x in &[0.01, 0.4, 1.0, 7.0] {
            check2(
                &|a, b| (a * b).ln() + a.exp() * b.abs(),
                &|a, b| (a * b).ln() + a.exp() * b.abs(),
                x,
                0.8,
            );
        }
    }

    #[test]
    fn guarded_operators_stay_finite_at_zero() {
        // cos(π/2) is 6e-17, exactly 0 after rounding elsewhere: the chain
        // rule must not produce 0·∞.
        for &x in &[0.0, -0.0, 6.1e-17, -1e-13] {
            for &e in &[0.02, 0.1, 0.5, 1.0, 2.0] {
                let d = Dual::<2>::var(x, 0).spow(Dual::var(e, 1));
                assert!(
                    d.re.is_finite() && d.du.iter().all(|v| v.is_finite()),
                    "{x} {e}: {d:?}"
                );
                let c = Dual::<2>::cst(x).spow(Dual::var(e, 1));
                assert!(c.du[0] == 0.0 && c.du[1].is_finite());
            }
        }
        // sgn(x)|x|^e is odd and monotone.
        assert_eq!(Scalar::spow(-0.25f64, 0.5), -0.5);
        assert_eq!(Scalar::spow(0.0f64, 0.5), 0.0);
        // A non-positive exponent is held at the floor.
        assert_eq!(Scalar::spow(0.5f64, -1.0), 0.5f64.powf(SPOW_MIN_EXPONENT));
        assert!(Scalar::ln(0.0f64).is_finite());
        let l = Dual::<1>::var(0.0, 0).ln();
        assert!(l.re.is_finite() && l.du[0] == 0.0);
        assert!(
            (Scalar::sinc(0.0f64) - 1.0).abs() < 1e-16
                && (Scalar::cosc(0.0f64) - 0.5).abs() < 1e-16
        );
        // The series and closed forms agree where they meet.
        for t in [1e-4f64, 1e-3] {
            let (a, b) = (sinc_parts(t * (1.0 - 1e-9)), sinc_parts(t * (1.0 + 1e-9)));
            assert!((a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-9);
            let (a, b) = (cosc_parts(t * (1.0 - 1e-9)), cosc_parts(t * (1.0 + 1e-9)));
            assert!(
                (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-7,
                "{a:?} {b:?}"
            );
        }
    }
}
