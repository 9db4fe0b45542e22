//! Accuracy measures between surfaces, for tests and reports.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::model::{dot, grid_params, sub, GenerativeModel};

/// Distance from `p` to the surface of `m`: nearest of its dense samples,
/// then a few Gauss–Newton steps in (u, v) (clamped to the domain).
fn project(
    m: &GenerativeModel,
    uv: &[(f64, f64)],
    tree: &ImmutableKdTree<f64, 3>,
    p: [f64; 3],
) -> f64 {
    let r = tree
        .query(&p)
        .nearest_one::<SquaredEuclidean<f64>>()
        .execute();
    let (mut u, mut v) = uv[r.item as usize];
    let mut best = r.distance.sqrt();
    let h = 1e-6;
    for _ in 0..4 {
        let x = m.eval(u, v);
        let xu = sub(m.eval(u + h, v), m.eval(u - h, v)).map(|a| a / (2.0 * h));
        let xv = sub(m.eval(u, (v + h).min(1.0)), m.eval(u, (v - h).max(0.0)))
            .map(|a| a / ((v + h).min(1.0) - (v - h).max(0.0)));
        let d = sub(p, x);
        let (a, b, c) = (dot(xu, xu), dot(xu, xv), dot(xv, xv));
        let (g1, g2) = (dot(xu, d), dot(xv, d));
        let det = a * c - b * b;
        if !(det.abs() > 1e-30) {
            break;
        }
        let du = (c * g1 - b * g2) / det;
        let dv = (a * g2 - b * g1) / det;
        u += du;
        if !m.hierarchy.closed_u {
            u = u.clamp(0.0, 1.0);
        }
        v = (v + dv).clamp(0.0, 1.0);
        let dist = crate::model::norm(sub(p, m.eval(u, v)));
        if dist < best {
            best = dist;
        } else {
            break;
        }
    }
    best
}

fn samples(m: &GenerativeModel, n: usize) -> (Vec<[f64; 3]>, Vec<(f64, f64)>) {
    let us = grid_params(n, m.hierarchy.closed_u);
    let vs = grid_params(n, false);
    let uv: Vec<(f64, f64)> = vs
        .iter()
        .flat_map(|&v| us.iter().map(move |&u| (u, v)))
        .collect();
    (uv.iter().map(|&(u, v)| m.eval(u, v)).collect(), uv)
}

/// Symmetric RMS distance between two model surfaces from n × n samples of
/// each, measured to the other's surface (not just its samples).
pub fn symmetric_rms(a: &GenerativeModel, b: &GenerativeModel, n: usize) -> f64 {
    let (pa, uva) = samples(a, n);
    let (pb, uvb) = samples(b, n);
    let ta: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&pa).expect("finite");
    let tb: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&pb).expect("finite");
    let s1: f64 = pa
        .par_iter()
        .map(|&p| project(b, &uvb, &tb, p).powi(2))
        .sum();
    let s2: f64 = pb
        .par_iter()
        .map(|&p| project(a, &uva, &ta, p).powi(2))
        .sum();
    ((s1 + s2) / (pa.len() + pb.len()) as f64).sqrt()
}

/// Symmetric Chamfer distance between two model surfaces: the mean
/// distance from each surface to the other, area-weighted (the centroids
/// of an n × n tessellation, weighted by triangle area, each measured to
/// the other's surface, not just its samples), averaged over the two
/// directions.
pub fn chamfer(a: &GenerativeModel, b: &GenerativeModel, n: usize) -> f64 {
    let one_way = |from: &GenerativeModel, to: &GenerativeModel| -> f64 {
        let mesh = from.tessellate(n, n);
        let (pts, uv) = samples(to, n);
        let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&pts).expect("finite");
        let (sum, area) = mesh
            .triangles
            .par_iter()
            .map(|t| {
                let [p, q, r] = t.map(|i| mesh.vertices[i as usize]);
                let w = 0.5 * crate::model::norm(crate::model::cross(sub(q, p), sub(r, p)));
                let c = [0, 1, 2].map(|k| (p[k] + q[k] + r[k]) / 3.0);
                (w * project(to, &uv, &tree, c), w)
            })
            .collect::<Vec<_>>()
            .into_iter()
            // In order, so the sum does not depend on the thread count.
            .fold((0.0, 0.0), |x, y| (x.0 + y.0, x.1 + y.1));
        if area > 0.0 {
            sum / area
        } else {
            0.0
        }
    };
    0.5 * (one_way(a, b) + one_way(b, a))
}

/// Extent of a model's samples along their major principal axis.
pub fn major_axis_length(m: &GenerativeModel) -> f64 {
    let p = m.sample_grid(64, 64);
    let n = p.len() as f64;
    let mut c = [0.0; 3];
    for x in &p {
        for k in 0..3 {
            c[k] += x[k] / n;
        }
    }
    let mut cov = nalgebra::Matrix3::zeros();
    for x in &p {
        let d = nalgebra::Vector3::new(x[0] - c[0], x[1] - c[1], x[2] - c[2]);
        cov += d * d.transpose();
    }
    let e = nalgebra::SymmetricEigen::new(cov);
    let i = e.eigenvalues.imax();
    let a = e.eigenvectors.column(i);
    let pr: Vec<f64> = p
        .iter()
        .map(|x| x[0] * a[0] + x[1] * a[1] + x[2] * a[2])
        .collect();
    pr.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - pr.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// Symmetric RMS error of `fit` against `truth` as a percentage of the
/// truth's major axis (the 2-unit axis of the normalised frame).
pub fn error_percent(truth: &GenerativeModel, fit: &GenerativeModel) -> f64 {
    100.0 * symmetric_rms(truth, fit, 120) / major_axis_length(truth)
}

/// Points sampled at random parameters of a model (deterministic seed).
pub fn sample_random(m: &GenerativeModel, n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut next = splitmix(seed);
    (0..n)
        .map(|_| {
            let u = next();
            let v = next();
            m.eval(u, v)
        })
        .collect()
}

/// `n` points spread uniformly over the *area* of `m` (seeded), as a scanner
/// sees a surface, where [`sample_random`] is uniform in (u, v) and crowds
/// points where the parametrisation shrinks (a spoon's tip, a pole).
/// Rejection sampling on the area element |∂x/∂u × ∂x/∂v|, its bound taken
/// from a 200 × 200 grid with a 25 % margin.
pub fn sample_area_uniform(m: &GenerativeModel, n: usize, seed: u64) -> Vec<[f64; 3]> {
    let h = 1e-4;
    let area = |u: f64, v: f64| {
        // Central differences, one-sided at the ends of [0, 1].
        let (u0, u1) = ((u - h).max(0.0), (u + h).min(1.0));
        let (v0, v1) = ((v - h).max(0.0), (v + h).min(1.0));
        let (a, b) = (m.eval(u1, v), m.eval(u0, v));
        let (c, d) = (m.eval(u, v1), m.eval(u, v0));
        let xu = [0, 1, 2].map(|k| (a[k] - b[k]) / (u1 - u0));
        let xv = [0, 1, 2].map(|k| (c[k] - d[k]) / (v1 - v0));
        let cr = [
            xu[1] * xv[2] - xu[2] * xv[1],
            xu[2] * xv[0] - xu[0] * xv[2],
            xu[0] * xv[1] - xu[1] * xv[0],
        ];
        (cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]).sqrt()
    };
    let grid = 200;
    let bound = 1.25
        * (0..grid * grid)
            .map(|i| {
                let (iu, iv) = (i % grid, i / grid);
                area(
                    (iu as f64 + 0.5) / grid as f64,
                    (iv as f64 + 0.5) / grid as f64,
                )
            })
            .fold(0.0, f64::max);
    let mut next = splitmix(seed);
    let mut out = Vec::with_capacity(n);
    while out.len() < n && bound > 0.0 {
        let (u, v, r) = (next(), next(), next());
        if r * bound <= area(u, v) {
            out.push(m.eval(u, v));
        }
    }
    out
}

/// Uniform numbers in [0, 1) from a seeded SplitMix64 (keeps this crate
/// free of a runtime rand dependency).
fn splitmix(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    move || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a sphere the cap z > r/2 holds a quarter of the area (Archimedes),
    /// a third of the (u, v) square.
    #[test]
    fn area_uniform_points_fill_a_sphere_evenly() {
        let shape = crate::truth::SuperquadricShape {
            eps: [1.0, 1.0],
            axes: [1.0, 1.0, 1.0],
            taper: 0.0,
            bend: [0.0, 0.0],
        };
        let m = crate::truth::superquadric_with(&shape, [0.0; 3], [1.0, 0.0, 0.0, 0.0]);
        let cap =
            |pts: &[[f64; 3]]| pts.iter().filter(|p| p[2] > 0.5).count() as f64 / pts.len() as f64;
        let even = sample_area_uniform(&m, 20_000, 3);
        assert_eq!(even.len(), 20_000);
        assert!((cap(&even) - 0.25).abs() < 0.01, "{}", cap(&even));
        assert!((cap(&sample_random(&m, 20_000, 3)) - 1.0 / 3.0).abs() < 0.01);
        // Deterministic per seed.
        assert_eq!(even, sample_area_uniform(&m, 20_000, 3));
    }
}
