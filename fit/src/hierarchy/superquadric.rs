//! Globally deformed superquadrics (paper §4; Barr 1981, "Superquadrics and
//! angle-preserving transformations"; Barr 1984, "Global and local
//! deformations of solid primitives"; Solina & Bajcsy 1990).
//!
//! Root: the superquadric with exponents ε1 (latitude) and ε2 (longitude)
//! and semi-axes a1, a2, a3, the surface F(x) = 1 of the inside–outside
//! function
//!
//!   F(x) = (|x/a1|^(2/ε2) + |y/a2|^(2/ε2))^(ε2/ε1) + |z/a3|^(2/ε1),
//!
//! the same surface as Barr's x0 = (a1·c(η)^ε1·c(ω)^ε2, a2·c(η)^ε1·s(ω)^ε2,
//! a3·s(η)^ε1), η = π(v − ½), ω = 2πu, but as the spherical product of two
//! radially parametrised superellipses, so samples spread evenly over
//! angle (see [`surface`]). Deeper levels add Barr's deformations along z,
//! each first as a global scalar ([`GlobalForm::Deferred`]) and then as a
//! curve over v:
//!
//! - taper t: x and y scale by 1 + t·z/a3;
//! - bend (bx, by): a circular bend of curvature k = |(bx, by)| in the plane
//!   through z and (bx, by), γ = k·z,
//!   X = x + bx·w·z²·cosc(γ), Y = y + by·w·z²·cosc(γ), Z = w·z·sinc(γ),
//!   w = 1 − (bx·x + by·y). This is Barr's bend, R − r = (1/k − r)(1 − cos γ),
//!   Z = (1/k − r)·sin γ, rewritten with sinc and cosc so k = 0 is regular.
//!
//! As curves, t(v) and b(v) let the taper and the curvature vary along the
//! axis (z is monotone in v).

use std::f64::consts::PI;

use super::ops::*;
use super::{Expr, GlobalForm, GlobalInit, Hierarchy, SlotSpec};

fn scalar(
    name: &str,
    doc: &str,
    global: GlobalForm,
    refinable: bool,
    bounds: [f64; 2],
) -> SlotSpec {
    SlotSpec {
        refinable,
        bounds: Some(bounds),
        ..super::builtin::scalar_slot(name, doc, global)
    }
}

/// The valid domain of the exponents: EMS's range (below 0.004 the powers
/// 2/ε overflow; above 2 the surface is no longer convex).
pub const EPS_BOUNDS: [f64; 2] = [0.004, 2.0];
/// The valid domain of the semi-axes in the unit frame (the data's major
/// extent spans 2): from 2.5 % of the extent (below: a plate) to twice it
/// (a cap's object can be larger than the cap, not without bound).
pub const AXIS_BOUNDS: [f64; 2] = [0.05, 4.0];
/// Taper: x and y scale by 1 + t·z/a3, which must stay positive.
const TAPER_BOUNDS: [f64; 2] = [-0.95, 0.95];
/// Bend curvature per canonical unit: at most a half turn over the axis.
const BEND_BOUNDS: [f64; 2] = [-1.5, 1.5];

/// The superquadric surface with taper and bend as expressions of the
/// slot components (for the hierarchy and for tests).
///
/// Spherical product of two radially parametrised superellipses: the
/// profile (ρ·ā, z) = R1(η)·(cos η, sin η) with semi-axes (ā, a3) and
/// exponent ε1 (ā the mean of a1 and a2), the cross-section
/// (x, y) = ρ·R2(ω)·(cos ω, sin ω) with semi-axes (a1, a2) and exponent ε2,
/// R the superellipse's radius along the direction. On the surface
/// F(x) = ρ^(2/ε1) + |z/a3|^(2/ε1) = 1: Barr's superquadric, but the (u, v)
/// grid samples it evenly in angle instead of crowding samples at edges and
/// corners and thinning them on flat faces (which matters for the
/// point-to-point Φ against a fixed grid of samples: 25/40 partial-view
/// trials within 5 % Chamfer against 13/40 with Barr's form). For an
/// ellipsoid of revolution this is the fully radial F(d)^(−ε1/2)·d. Each v
/// is still one height z (so the taper and bend curves over v act on planar
/// cross-sections), and each octant maps to itself in the same order, so the
/// outward normal keeps its orientation.
pub fn surface() -> [Expr; 3] {
    let eta = c(PI) * (v() - c(0.5));
    let omega = c(2.0 * PI) * u();
    let e1 = || slot("eps1", 0);
    let e2 = || slot("eps2", 0);
    // |q|^p through the signed power of |q| (derivatives guarded at q = 0,
    // where p = 2/ε > 1 for ε < 2 makes them vanish anyway).
    let pw = |q: Expr, p: Expr| spow(abs(q), p);
    // R(θ) = (|cos θ/a|^(2/ε) + |sin θ/b|^(2/ε))^(−ε/2): the radius of the
    // superellipse with semi-axes a, b along the direction θ.
    let radius = |th: &Expr, a: Expr, b: Expr, e: &dyn Fn() -> Expr| {
        let p = || c(2.0) / e();
        let f = pw(cos(th.clone()) / a, p()) + pw(sin(th.clone()) / b, p());
        // f > 0 for every θ (ln guarded anyway).
        exp(c(-0.5) * e() * ln(f))
    };
    // Profile in (ρ·ā, z), ā the mean lateral semi-axis so the profile's
    // directions are spread in physical units; ρ ∈ [0, 1] scales the
    // cross-section.
    let abar = || c(0.5) * (slot("a1", 0) + slot("a2", 0));
    let r1 = radius(&eta, abar(), slot("a3", 0), &e1);
    let rho = r1.clone() * cos(eta.clone()) / abar();
    let zn = r1.clone() * sin(eta.clone()) / slot("a3", 0);
    let r2 = radius(&omega, slot("a1", 0), slot("a2", 0), &e2);
    let x0 = rho.clone() * r2.clone() * cos(omega.clone());
    let y0 = rho * r2 * sin(omega);
    let z = || r1.clone() * sin(eta.clone());
    // Barr's linear taper along z (zn = z/a3).
    let s = || c(1.0) + slot("taper", 0) * zn.clone();
    let x1 = || s() * x0.clone();
    let y1 = || s() * y0.clone();
    let bx = || slot("bend_x", 0);
    let by = || slot("bend_y", 0);
    let k = sqrt(bx() * bx() + by() * by());
    let gamma = || k.clone() * z();
    let w = || c(1.0) - (bx() * x1() + by() * y1());
    let lift = || w() * z() * z() * cosc(gamma());
    [
        x1() + bx() * lift(),
        y1() + by() * lift(),
        w() * z() * sinc(gamma()),
    ]
}

/// The globally deformed superquadric hierarchy: exponents and semi-axes at
/// the root; taper and bend (x and y components) as globals one level down,
/// their curves below that.
pub fn superquadric() -> Hierarchy {
    // An ellipsoid's RMS spread along an axis is a/√3 (a sphere's: r/√3).
    let spread = |axes: Vec<usize>| {
        GlobalForm::Free(GlobalInit::Spread {
            axes,
            factor: 3f64.sqrt(),
        })
    };
    Hierarchy {
        name: "superquadric".into(),
        description: "globally deformed superquadric: exponents ε1, ε2 and semi-axes a1..a3 at the root; Barr's taper and bend along z as globals, then as curves along the axis".into(),
        slots: vec![
            scalar("eps1", "latitude exponent ε1 (1: ellipsoid, → 0: box-like, 2: diamond)", GlobalForm::Free(GlobalInit::Value(1.0)), false, EPS_BOUNDS),
            scalar("eps2", "longitude exponent ε2 (cross-section squareness)", GlobalForm::Free(GlobalInit::Value(1.0)), false, EPS_BOUNDS),
            scalar("a1", "semi-axis along x", spread(vec![0]), false, AXIS_BOUNDS),
            // Seen from one side the minor spread is the view's depth, far
            // less than the object's: start from the mean of x and y.
            scalar("a2", "semi-axis along y", spread(vec![0, 1]), false, AXIS_BOUNDS),
            // z carries the data's major axis, scaled to span [−1, 1].
            scalar("a3", "semi-axis along z", GlobalForm::Free(GlobalInit::Value(1.0)), false, AXIS_BOUNDS),
            scalar("taper", "linear taper along z: x and y scale by 1 + t·z/a3", GlobalForm::Deferred(0.0), true, TAPER_BOUNDS),
            scalar("bend_x", "bend curvature toward x (per canonical unit)", GlobalForm::Deferred(0.0), true, BEND_BOUNDS),
            scalar("bend_y", "bend curvature toward y (per canonical unit)", GlobalForm::Deferred(0.0), true, BEND_BOUNDS),
        ],
        surface: surface(),
        closed_u: true,
        closed_v: false,
        principal_axes: [2, 0, 1],
        major_length: 2.0,
        try_every_axis: true,
        // The undeformed root is symmetric under every axis flip.
        symmetries: super::every_axis_flip(),
        constraints: vec![],
        refinement: vec![],
    }
}

#[cfg(test)]
mod tests {
    use crate::dual::Scalar;
    use crate::truth::{superquadric_with, SuperquadricShape};

    /// ∂x/∂(slot component) from the duals matches central differences,
    /// also with no taper and no bend (k = 0, where sinc, cosc and the
    /// guarded √ meet) and at the poles and seams of the parametrisation.
    #[test]
    fn surface_partials_match_central_differences() {
        for (taper, bend) in [(0.0, [0.0, 0.0]), (0.3, [0.2, -0.15]), (-0.2, [0.0, 0.3])] {
            let s = SuperquadricShape {
                eps: [0.6, 1.3],
                axes: [0.7, 0.5, 1.0],
                taper,
                bend,
            };
            let m = superquadric_with(&s, [0.0; 3], [1.0, 0.0, 0.0, 0.0]);
            for &(u, v) in &[
                (0.1, 0.3),
                (0.25, 0.5),
                (0.6, 0.02),
                (0.0, 0.0),
                (0.37, 1.0),
                (0.9, 0.77),
            ] {
                let (x, j) = m.canonical_partials(u, v);
                let surf = m.surface();
                let comps = m.slot_components(u, v);
                let n = surf.n_comp;
                for k in 0..n {
                    let h = 1e-6;
                    let mut a = comps[..n].to_vec();
                    let mut b = a.clone();
                    a[k] += h;
                    b[k] -= h;
                    let (pa, pb) = (surf.eval(u, v, &a), surf.eval(u, v, &b));
                    for c in 0..3 {
                        let fd = (pa[c] - pb[c]) / (2.0 * h);
                        assert!(
                            (j[k][c] - fd).abs() <= 1e-6 * (1.0 + fd.abs()),
                            "slot {k} coord {c} at ({u}, {v}), taper {taper}, bend {bend:?}: {} vs {fd}",
                            j[k][c]
                        );
                        assert!(x[c].re().is_finite());
                    }
                }
            }
        }
    }
}
