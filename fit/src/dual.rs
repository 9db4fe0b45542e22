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
        self.chain(self.re.sin(), self.re.cos())
    }
    fn cos(self) -> Self {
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
}
