//! The sub-pixel refinement as first written: a straightforward
//! per-pixel gather into a `Vec` and nalgebra's Cholesky. Kept as the test
//! oracle: the optimised path in the parent module must reproduce it to the
//! bit (the tests compare both on several scenes).

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use super::super::{Axis, GrayCodeLayout};
use super::SubpixelRefinement;

/// A stripe-edge crossing: the offset t in 0..1 from the pixel towards its
/// right (or lower) neighbour, and the projector coordinate there.
#[derive(Debug, Clone, Copy)]
struct Anchors {
    h: Option<(f32, f32)>,
    v: Option<(f32, f32)>,
}

impl SubpixelRefinement {
    /// Refines one axis. `codes` holds the integer codes (−1 where not
    /// decoded); `diffs` the kept pattern − inverse differences by bit.
    /// Returns the map (NaN where not decoded) and how many pixels got a
    /// sub-pixel value.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn refine_reference(
        &self,
        layout: &GrayCodeLayout,
        axis: Axis,
        width: u32,
        height: u32,
        codes: &[i32],
        tentative: &[i32],
        diffs: &[(u32, Vec<f32>)],
    ) -> (Vec<f32>, usize) {
        let (w, h) = (width as usize, height as usize);
        let n = layout.bits(axis);
        let mut by_bit: Vec<Option<&[f32]>> = vec![None; n as usize];
        for (bit, d) in diffs {
            by_bit[*bit as usize] = Some(d);
        }
        let crossing = |i0: usize, i1: usize| -> Option<(f32, f32)> {
            let (c0, c1) = (codes[i0], codes[i1]);
            if c0 < 0 || c1 < 0 || (c0 - c1).abs() != 1 {
                return None;
            }
            let lo = c0.min(c1) as u32;
            let flip = layout.gray(axis, lo) ^ layout.gray(axis, lo + 1);
            let bit = n - 1 - flip.trailing_zeros();
            let d = by_bit.get(bit as usize).copied().flatten()?;
            let (d0, d1) = (d[i0], d[i1]);
            // A sign change (NaN-safe: NaN products fail the test).
            if d0 * d1 >= 0.0 || (d0 * d1).is_nan() {
                return None;
            }
            Some((d0 / (d0 - d1), lo as f32 + 0.5))
        };
        let anchors: Vec<Anchors> = (0..w * h)
            .into_par_iter()
            .map(|i| {
                let (x, y) = (i % w, i / w);
                Anchors {
                    h: if x + 1 < w { crossing(i, i + 1) } else { None },
                    v: if y + 1 < h { crossing(i, i + w) } else { None },
                }
            })
            .collect();

        let g = self.max_gradient;
        let out: Vec<(f32, bool)> = (0..w * h)
            .into_par_iter()
            .map_init(
                || Vec::<(f32, f32, f32)>::with_capacity(256),
                |pts, i| {
                    let sure = codes[i] >= 0;
                    let c = if sure {
                        codes[i]
                    } else if self.code_slack > 0.0 {
                        tentative[i]
                    } else {
                        -1
                    };
                    if c < 0 {
                        return (f32::NAN, false);
                    }
                    let (x, y) = ((i % w) as i64, (i / w) as i64);
                    let mut r = self.radius as i64;
                    loop {
                        pts.clear();
                        for yy in (y - r).max(0)..=(y + r).min(h as i64 - 1) {
                            for xx in (x - r).max(0)..=(x + r).min(w as i64 - 1) {
                                let a = anchors[yy as usize * w + xx as usize];
                                let (dx, dy) = ((xx - x) as f32, (yy - y) as f32);
                                let reach = 1.0 + g * (dx.abs() + dy.abs() + 1.0);
                                if let Some((t, u)) = a.h {
                                    if (u - c as f32).abs() <= reach {
                                        pts.push((dx + t, dy, u));
                                    }
                                }
                                if let Some((t, u)) = a.v {
                                    if (u - c as f32).abs() <= reach {
                                        pts.push((dx, dy + t, u));
                                    }
                                }
                            }
                        }
                        match self.fit_reference(pts, c as f32) {
                            Fit::Value(v) => return (v, true),
                            Fit::Inconsistent => return (f32::NAN, false),
                            Fit::None => {}
                        }
                        if r >= self.max_radius as i64 {
                            return (if sure { c as f32 } else { f32::NAN }, false);
                        }
                        r = (r * 2).min(self.max_radius as i64);
                    }
                },
            )
            .collect();
        let refined = out.iter().filter(|o| o.1).count();
        (out.into_iter().map(|o| o.0).collect(), refined)
    }

    /// Least-squares surface through the anchors, value at the origin; one
    /// refit without the outliers. A quadratic where the anchors support
    /// one: a plane fitted to a curved code field (a sphere, a cylinder)
    /// is biased by about u''·σ²/2 at the centre (σ² the anchors' spread),
    /// several hundredths of a projector pixel on a small sphere; the
    /// quadratic removes that. Too few or badly spread anchors give a plane.
    fn fit_reference(&self, pts: &mut Vec<(f32, f32, f32)>, code: f32) -> Fit {
        let min = self.min_anchors as usize;
        let q = self.quadratic;
        let Some(mut sol) = surface_fit(pts, min, q) else {
            return Fit::None;
        };
        let before = pts.len();
        pts.retain(|p| (eval(&sol, p) - p.2 as f64).abs() <= self.max_residual as f64);
        if pts.len() < before {
            match surface_fit(pts, min, q) {
                Some(s) => sol = s,
                None => return Fit::None,
            }
        }
        let v = sol[0] as f32;
        let ss: f64 = pts
            .iter()
            .map(|p| (eval(&sol, p) - p.2 as f64).powi(2))
            .sum();
        let rms = (ss / pts.len() as f64).sqrt();
        // Where stripes are finer than camera pixels (code gradient g > 1
        // projector pixel per camera pixel) a pixel's footprint spans g
        // codes, so its integer code may sit anywhere within ±g/2 of the
        // value at its centre, and the anchors' camera-pixel-scale position
        // errors grow by g in projector pixels: both limits scale with g.
        let g = (sol[1].hypot(sol[2]) as f32).max(1.0);
        if self.consistent(v, code, g, rms) {
            Fit::Value(v)
        } else {
            Fit::Inconsistent
        }
    }
}

/// The outcome of one pixel's fit.
enum Fit {
    Value(f32),
    /// A good fit that contradicts the pixel's own code.
    Inconsistent,
    /// Too few or badly placed anchors.
    None,
}

/// Fewest anchors for the quadratic (6 unknowns, with redundancy).
const QUADRATIC_MIN: usize = 12;

type Coeffs = nalgebra::SVector<f64, 6>;

fn eval(c: &Coeffs, p: &(f32, f32, f32)) -> f64 {
    let (x, y) = (p.0 as f64, p.1 as f64);
    c[0] + c[1] * x + c[2] * y + c[3] * x * x + c[4] * x * y + c[5] * y * y
}

/// Quadratic when possible, else a plane (with zero quadratic terms); None
/// when there are too few points, a single projector value (all on one
/// iso-line: the gradient is undetermined) or the plane is ill-conditioned.
fn surface_fit(pts: &[(f32, f32, f32)], min: usize, quadratic: bool) -> Option<Coeffs> {
    if pts.len() < min {
        return None;
    }
    let (umin, umax) = pts
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), p| {
            (a.min(p.2), b.max(p.2))
        });
    if umax - umin < 0.5 {
        return None;
    }
    if quadratic && pts.len() >= QUADRATIC_MIN && umax - umin >= 1.5 {
        if let Some(c) = quadratic_fit(pts) {
            return Some(c);
        }
    }
    let p = plane_fit(pts)?;
    Some(Coeffs::from([p[0], p[1], p[2], 0.0, 0.0, 0.0]))
}

fn quadratic_fit(pts: &[(f32, f32, f32)]) -> Option<Coeffs> {
    // The normal matrix from the 15 moments Σ xⁱyʲ (i + j ≤ 4), cheaper
    // than 36-entry outer products per anchor.
    let mut mo = [0f64; 15];
    let mut b = Coeffs::zeros();
    for &(x, y, u) in pts {
        let (x, y, u) = (x as f64, y as f64, u as f64);
        let (x2, y2, xy) = (x * x, y * y, x * y);
        let m = [
            1.0,
            x,
            y,
            x2,
            xy,
            y2,
            x2 * x,
            x2 * y,
            x * y2,
            y2 * y,
            x2 * x2,
            x2 * xy,
            x2 * y2,
            xy * y2,
            y2 * y2,
        ];
        for (a, v) in mo.iter_mut().zip(m) {
            *a += v;
        }
        b += Coeffs::from([u, u * x, u * y, u * x2, u * xy, u * y2]);
    }
    // Index of the moment of each monomial product (1, x, y, x², xy, y²)².
    const IDX: [[usize; 6]; 6] = [
        [0, 1, 2, 3, 4, 5],
        [1, 3, 4, 6, 7, 8],
        [2, 4, 5, 7, 8, 9],
        [3, 6, 7, 10, 11, 12],
        [4, 7, 8, 11, 12, 13],
        [5, 8, 9, 12, 13, 14],
    ];
    let m = nalgebra::SMatrix::<f64, 6, 6>::from_fn(|r, c| mo[IDX[r][c]]);
    let chol = m.cholesky()?;
    let diag = chol.l_dirty().diagonal();
    if diag.iter().any(|&d| d < 0.05 * (pts.len() as f64).sqrt()) {
        return None;
    }
    Some(chol.solve(&b))
}

/// Solves the 3×3 normal equations of u = a + b·x + c·y.
fn plane_fit(pts: &[(f32, f32, f32)]) -> Option<Vector3<f64>> {
    let mut m = Matrix3::<f64>::zeros();
    let mut b = Vector3::<f64>::zeros();
    for &(x, y, u) in pts {
        let row = Vector3::new(1.0, x as f64, y as f64);
        m += row * row.transpose();
        b += row * u as f64;
    }
    let chol = m.cholesky()?;
    // Reject near-singular systems (anchors nearly collinear in the image).
    let diag = chol.l_dirty().diagonal();
    if diag.iter().any(|&d| d < 1e-3 * (pts.len() as f64).sqrt()) {
        return None;
    }
    Some(chol.solve(&b))
}
