//! Truth models with known, non-trivial curves in physically sensible
//! millimetre sizes, for synthetic data and tests. Each is centred near the
//! origin with the identity rotation; `quaternion` carries the scale
//! (|q|² = millimetres per canonical unit).

use crate::hierarchy::builtin;
use crate::model::{GenerativeModel, SlotValue};
use crate::spline::BSpline;

fn open(c: &[f64]) -> SlotValue {
    SlotValue::Curve(BSpline::open_uniform(1, c.to_vec()).expect("≥ 4 control points"))
}

fn scale_q(mm_per_unit: f64) -> [f64; 4] {
    [mm_per_unit.sqrt(), 0.0, 0.0, 0.0]
}

/// A serving spoon about 150 mm long: a flat handle rising about 27 mm
/// toward its end, a bowl about 55 mm wide and 20 mm deep. Node: width, depth, bend.
pub fn spoon() -> GenerativeModel {
    GenerativeModel::new(
        builtin::spoon(),
        vec![
            open(&[0.0, 0.08, 0.085, 0.09, 0.13, 0.32, 0.37, 0.27, 0.0]),
            open(&[0.0, 0.0, 0.0, 0.0, 0.04, 0.22, 0.27, 0.19, 0.0]),
            open(&[0.36, 0.24, 0.12, 0.03, 0.0, -0.01, 0.0, 0.0, 0.0]),
        ],
        [0.0; 3],
        scale_q(75.0),
    )
    .expect("valid truth spoon")
}

/// A banana about 180 mm long and 40 mm thick: curved by R(v), tapering by
/// S(v), with a ridged, slightly flattened cross-section C(u).
pub fn banana() -> GenerativeModel {
    let n = 10;
    let cross: Vec<f64> = (0..n)
        .flat_map(|i| {
            let a = std::f64::consts::TAU * (i as f64 + 2.0) / n as f64;
            let r = 1.0 + 0.1 * (5.0 * a).cos() + 0.22 * (2.0 * a).cos();
            [r * a.cos(), r * a.sin()]
        })
        .collect();
    GenerativeModel::new(
        builtin::banana(),
        vec![
            open(&[-0.4, -0.28, -0.1, 0.05, 0.22, 0.42]),
            open(&[0.05, 0.13, 0.2, 0.22, 0.21, 0.15, 0.06]),
            SlotValue::Curve(BSpline::closed_uniform(2, cross).expect("10 points")),
        ],
        [0.0; 3],
        scale_q(90.0),
    )
    .expect("valid truth banana")
}

/// A bowl, a surface of revolution in the banana hierarchy: 60 mm tall,
/// about 165 mm across the rim, closed at the bottom. Node: scale only
/// (no rotation, circular cross-section).
pub fn bowl() -> GenerativeModel {
    let mut m = GenerativeModel::new(
        builtin::banana(),
        vec![
            SlotValue::Global(0.0),
            open(&[0.0, 0.9, 1.6, 2.2, 2.55, 2.75]),
            SlotValue::Global(1.0),
        ],
        [0.0; 3],
        scale_q(30.0),
    )
    .expect("valid truth bowl");
    // Mouth up along −z (toward a camera looking along +z); keep the scale.
    let s = 30f64.sqrt();
    m.quaternion = [0.0, s, 0.0, 0.0];
    m
}

/// Shape parameters of a globally deformed superquadric (canonical units;
/// see [`crate::hierarchy::superquadric`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SuperquadricShape {
    /// Exponents ε1 (latitude), ε2 (longitude).
    pub eps: [f64; 2],
    /// Semi-axes a1, a2, a3.
    pub axes: [f64; 3],
    /// Barr's linear taper along z.
    pub taper: f64,
    /// Bend curvature toward x and y.
    pub bend: [f64; 2],
}

/// A globally deformed superquadric with the given shape and extrinsics
/// (`quaternion` carries the scale, |q|² units per canonical unit).
pub fn superquadric_with(
    shape: &SuperquadricShape,
    translation: [f64; 3],
    quaternion: [f64; 4],
) -> GenerativeModel {
    let g = SlotValue::Global;
    let mut h = crate::hierarchy::superquadric::superquadric();
    // The truth holds its deformations as released globals (as a fit that
    // stopped one level down would).
    for s in &mut h.slots {
        if let crate::hierarchy::GlobalForm::Deferred(x) = s.global {
            s.global =
                crate::hierarchy::GlobalForm::Free(crate::hierarchy::GlobalInit::Released(x));
        }
    }
    GenerativeModel::new(
        h,
        vec![
            g(shape.eps[0]),
            g(shape.eps[1]),
            g(shape.axes[0]),
            g(shape.axes[1]),
            g(shape.axes[2]),
            g(shape.taper),
            g(shape.bend[0]),
            g(shape.bend[1]),
        ],
        translation,
        quaternion,
    )
    .expect("valid superquadric")
}

/// A tapered, bent, slightly box-like superquadric about 80 mm tall,
/// 48 × 32 mm across.
pub fn superquadric() -> GenerativeModel {
    superquadric_with(
        &SuperquadricShape {
            eps: [0.6, 0.8],
            axes: [0.6, 0.4, 1.0],
            taper: 0.3,
            bend: [0.25, 0.0],
        },
        [0.0; 3],
        scale_q(40.0),
    )
}

/// The fig. 6 blend, about 80 mm across with a hole through it: a sphere on
/// the outside of the tube (β = 1 around u = ½) becoming a torus on the
/// inside, whose cross-section is a ridged ellipse.
pub fn blend() -> GenerativeModel {
    let n = 10;
    let at = |i: usize| std::f64::consts::TAU * (i as f64 + 2.0) / n as f64;
    let beta: Vec<f64> = (0..n)
        .map(|i| (0.5 - 0.8 * at(i).cos()).clamp(0.0, 1.0))
        .collect();
    let cross: Vec<f64> = (0..n)
        .flat_map(|i| {
            let a = at(i);
            let r = 1.0 + 0.15 * (3.0 * a).cos();
            [r * a.cos(), 1.6 * r * a.sin()]
        })
        .collect();
    GenerativeModel::new(
        crate::hierarchy::blend::blend(),
        vec![
            SlotValue::Curve(BSpline::closed_uniform(1, beta).expect("10 points")),
            SlotValue::Curve(BSpline::closed_uniform(2, cross).expect("10 points")),
        ],
        [0.0; 3],
        scale_q(40.0),
    )
    .expect("valid truth blend")
}

/// A truth model by name (spoon, banana, bowl, superquadric, blend).
pub fn by_name(name: &str) -> Option<GenerativeModel> {
    Some(match name {
        "spoon" => spoon(),
        "banana" => banana(),
        "bowl" => bowl(),
        "superquadric" => superquadric(),
        "blend" => blend(),
        _ => return None,
    })
}

/// A deep scoop 240 mm long (the hierarchy file `ladle`): a bowl 96 mm
/// wide and 60 mm deep whose front curls up steeply — the bend rises 120 mm
/// over the bowl, its slope reaching 74° at the tip — and a narrow handle.
/// Where the bowl is wide and steep, arcs kept perpendicular to the bend
/// lean by up to 74°: their deepest points sit up to 0.4 units (48 mm)
/// along the length from their rims, which the spoon's upright arcs can
/// only imitate (fit/tests/hierarchy_files.rs measures how well).
/// Node: width, depth, bend.
pub fn ladle() -> GenerativeModel {
    GenerativeModel::new(
        crate::Hierarchy::load("ladle").expect("built-in ladle"),
        vec![
            open(&[0.0, 0.3, 0.4, 0.36, 0.2, 0.07, 0.05, 0.045, 0.0]),
            open(&[0.0, 0.45, 0.5, 0.4, 0.15, 0.04, 0.03, 0.025, 0.0]),
            open(&[-1.0, -0.6, -0.3, -0.12, -0.03, 0.0, 0.0, 0.0, 0.0]),
        ],
        [0.0; 3],
        scale_q(120.0),
    )
    .expect("valid truth ladle")
}

/// A cup handle about 75 mm tall: a rectangular section 11 mm wide and
/// 5 mm thick swept along a C-shaped spine that stands 25 mm off the cup
/// (the hierarchy file `cup_handle`). Node: bend.
pub fn cup_handle() -> GenerativeModel {
    GenerativeModel::new(
        crate::Hierarchy::load("cup_handle").expect("built-in cup handle"),
        vec![
            SlotValue::Global(0.15),
            SlotValue::Global(0.07),
            open(&[0.0, 0.3, 0.6, 0.68, 0.6, 0.3, 0.0]),
        ],
        [0.0; 3],
        scale_q(36.0),
    )
    .expect("valid truth cup handle")
}

/// A cup (a composite, fig. 1): a body of revolution 90 mm tall and 80 mm
/// across the mouth, closed at the bottom (the banana hierarchy, node
/// {scale}), and the cup handle standing on its side, each part with its own
/// extrinsics (the handle's length along the cup's axis, its bend outward).
pub fn cup() -> crate::composite::CompositeModel {
    let body = GenerativeModel::new(
        builtin::banana(),
        vec![
            SlotValue::Global(0.0),
            open(&[0.0, 0.72, 0.82, 0.84, 0.86, 0.89]),
            SlotValue::Global(1.0),
        ],
        [0.0; 3],
        scale_q(45.0),
    )
    .expect("valid truth cup body");
    let mut handle = cup_handle();
    // Handle x → world z (the cup's axis), handle z (bend) → world x.
    let r = crate::model::quat_from_matrix([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]);
    handle.quaternion = r.map(|x| x * 36f64.sqrt());
    // Its inner face stands about 1 mm clear of the wall at the top and
    // more below (fit/tests/hierarchy_files.rs also moves it into the wall).
    handle.translation = [43.0, 0.0, 4.0];
    crate::composite::CompositeModel {
        name: "cup".into(),
        parts: vec![("body".into(), body), ("handle".into(), handle)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn extent(m: &GenerativeModel) -> [f64; 3] {
        let p = m.sample_grid(64, 64);
        let mut e = [0.0; 3];
        for a in 0..3 {
            let lo = p.iter().map(|x| x[a]).fold(f64::INFINITY, f64::min);
            let hi = p.iter().map(|x| x[a]).fold(f64::NEG_INFINITY, f64::max);
            e[a] = hi - lo;
        }
        e
    }

    #[test]
    fn truth_sizes_are_physical() {
        let e = extent(&spoon());
        assert!((e[0] - 150.0).abs() < 1.0, "{e:?}");
        assert!(e[1] > 30.0 && e[1] < 60.0, "{e:?}");
        let e = extent(&banana());
        assert!(e[2] > 150.0 && e[2] < 200.0, "{e:?}");
        let e = extent(&bowl());
        assert!((e[2] - 60.0).abs() < 1.0 && e[0] > 120.0, "{e:?}");
    }

    #[test]
    fn superquadric_and_blend_truths_have_their_sizes() {
        let e = extent(&superquadric());
        // 80 mm tall along z before the bend (which lengthens its outer side).
        assert!(e[2] > 70.0 && e[2] < 86.0, "{e:?}");
        assert!(e[0] > 45.0 && e[1] > 25.0 && e[1] < 40.0, "{e:?}");
        let m = blend();
        let e = extent(&m);
        assert!((e[0] - 80.0).abs() < 2.0 && e[2] < 80.0, "{e:?}");
        // A hole through the axis: no surface point near it.
        let p = m.sample_grid(128, 128);
        let r_min = p
            .iter()
            .map(|x| (x[0] * x[0] + x[1] * x[1]).sqrt())
            .fold(f64::INFINITY, f64::min);
        assert!(r_min > 5.0, "hole radius {r_min}");
        for n in ["spoon", "banana", "bowl", "superquadric", "blend"] {
            assert!(by_name(n).is_some());
        }
    }

    #[test]
    fn undeformed_superquadric_is_the_implicit_surface() {
        // |x/a1|^(2/ε2) + |y/a2|^(2/ε2))^(ε2/ε1) + |z/a3|^(2/ε1) = 1.
        let s = SuperquadricShape {
            eps: [0.7, 1.3],
            axes: [0.5, 0.8, 1.2],
            taper: 0.0,
            bend: [0.0; 2],
        };
        let m = superquadric_with(&s, [0.0; 3], [1.0, 0.0, 0.0, 0.0]);
        for p in m.sample_grid(17, 13) {
            let xy = (p[0] / 0.5).abs().powf(2.0 / 1.3) + (p[1] / 0.8).abs().powf(2.0 / 1.3);
            let f = xy.powf(1.3 / 0.7) + (p[2] / 1.2).abs().powf(2.0 / 0.7);
            assert!((f - 1.0).abs() < 1e-9, "{p:?}: {f}");
        }
        // Bent: the axis (x = y = 0 cross-sections' centres) lies on a
        // circle of radius 1/k through the origin.
        let k = 0.4;
        let s = SuperquadricShape {
            bend: [k, 0.0],
            ..s
        };
        let m = superquadric_with(&s, [0.0; 3], [1.0, 0.0, 0.0, 0.0]);
        for j in 0..=8 {
            let v = j as f64 / 8.0;
            let n = 64;
            let c = (0..n).fold([0.0; 3], |a, i| {
                let p = m.eval(i as f64 / n as f64, v);
                [
                    a[0] + p[0] / n as f64,
                    a[1] + p[1] / n as f64,
                    a[2] + p[2] / n as f64,
                ]
            });
            let r = ((c[0] - 1.0 / k).powi(2) + c[2] * c[2]).sqrt();
            assert!((r - 1.0 / k).abs() < 1e-9 && c[1].abs() < 1e-12, "{c:?}");
        }
    }

    #[test]
    fn banana_tube_is_closed_around() {
        let m = banana().tessellate(32, 16);
        assert_eq!(m.vertices.len(), 32 * 16);
        assert_eq!(m.triangles.len(), 2 * 32 * 15);
        // Every interior edge is shared by exactly two triangles, opposite ways.
        let mut edges = std::collections::HashMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "edge used twice the same way");
            let boundary = !edges.contains_key(&(b, a));
            if boundary {
                let ring = |i: u32| i / 32;
                assert!(ring(a) == ring(b) && (ring(a) == 0 || ring(a) == 15));
            }
        }
    }
}
