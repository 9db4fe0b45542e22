//! The blended model of fig. 6 (DeCarlo & Metaxas, "Blended deformable
//! models", 1996): blend(u, v) = β(u)·b1(u, v) + (1 − β(u))·b2(u, v) with a
//! sphere b1 and a torus b2 whose cross-section C(u) is a curve (paper §4).
//!
//! Both parts share the parameters: u runs around the torus tube and from
//! pole to pole over the sphere (latitude λ = π(u − ½)), φ = 2πv around
//! the axis z:
//!
//!   b1 = (cos λ·cos φ, cos λ·sin φ, sin λ)
//!   b2 = ((R0 − r0·Cx(u))·cos φ, (R0 − r0·Cx(u))·sin φ, −r0·Cy(u))
//!
//! The sphere's seam u = 0 ≡ 1 joins its two poles, which only the torus
//! side can close: where β(0) = 0 the blend is a closed surface with a hole
//! (the poles move out to the torus' inner equator as β falls there).
//! with R0 = 0.6, r0 = 0.4 (the torus' outer equator meets the sphere's).
//! The root is the sphere (β = 1; its size is the extrinsic scale). The
//! blend curve β(u) is a closed curve like any other; C(u) starts as the
//! unit circle and, being free to move and scale, also carries the torus'
//! radii. While β = 1 the cross-section has no effect, so recognition
//! refines β first.

use std::f64::consts::PI;

use super::ops::*;
use super::{Expr, GlobalForm, Hierarchy, Param, SlotSpec};

/// Torus radii in units of the sphere's radius (before C(u) changes them).
pub const TORUS_MAJOR: f64 = 0.6;
pub const TORUS_MINOR: f64 = 0.4;

/// The blended surface as expressions of u, v, β and C.
pub fn surface() -> [Expr; 3] {
    // Sphere latitude λ = π(u − ½): u = ½ is the outer equator of both
    // parts, u = 0 ≡ 1 the sphere's poles and the torus' inner equator.
    let lambda = || c(PI) * (u() - c(0.5));
    let phi = || c(2.0 * PI) * v();
    let b = || slot("blend", 0);
    let nb = || c(1.0) - b();
    // C(u) starts as (cos 2πu, sin 2πu): −C puts its u = ½ outside.
    let rho = || {
        b() * cos(lambda()) + nb() * (c(TORUS_MAJOR) - c(TORUS_MINOR) * slot("cross_section", 0))
    };
    [
        rho() * cos(phi()),
        rho() * sin(phi()),
        b() * sin(lambda()) - nb() * c(TORUS_MINOR) * slot("cross_section", 1),
    ]
}

/// The sphere/torus blend hierarchy of fig. 6.
pub fn blend() -> Hierarchy {
    Hierarchy {
        name: "blend".into(),
        description: "blended model β(u)·sphere + (1 − β(u))·torus with a variable cross-section C(u) (fig. 6); the root is a sphere".into(),
        slots: vec![
            SlotSpec {
                name: "blend".into(),
                doc: "blending curve β(u) around the tube: 1 sphere, 0 torus".into(),
                param: Param::U,
                dim: 1,
                closed: true,
                global: GlobalForm::Fixed(1.0),
                refinable: true,
                initial_control_points: 8,
                bounds: None,
            },
            SlotSpec {
                name: "cross_section".into(),
                doc: "closed planar cross-section of the torus".into(),
                param: Param::U,
                dim: 2,
                closed: true,
                global: GlobalForm::UnitCircle,
                refinable: true,
                initial_control_points: 8,
                bounds: None,
            },
        ],
        surface: surface(),
        closed_u: true,
        closed_v: true,
        // z (the axis of the torus) takes the data's minor axis.
        principal_axes: [0, 1, 2],
        major_length: 2.0,
        try_every_axis: false,
        symmetries: super::every_axis_flip(),
        constraints: vec![],
        refinement: vec![],
    }
}
