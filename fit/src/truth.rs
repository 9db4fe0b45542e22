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
