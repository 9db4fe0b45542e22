//! Sub-pixel projector coordinates from stripe edges.
//!
//! Integer Gray codes quantise every camera pixel to a whole projector
//! column, which turns smooth surfaces into staircases. The edges between
//! stripes carry more: where two neighbouring camera pixels decode to codes
//! c and c + 1, the Gray bit that changes between them has a pattern −
//! inverse difference that changes sign between the two pixels, and its zero
//! crossing (linear interpolation of the difference) is where the projector
//! boundary c + ½ falls on the image. Each such crossing is an *anchor*: a
//! sub-pixel camera position with an exact projector coordinate. Anchors are
//! found along both image axes, so stripes of any orientation give them.
//!
//! Each decoded pixel then gets the value at its centre of a quadratic
//! surface u(dx, dy) (a plane where anchors are few) fitted by least
//! squares to the anchors in a small window (which also averages noise),
//! with one round of outlier rejection;
//! a fit that is degenerate or lands outside the pixel's own code interval
//! (±½, plus a tolerance) leaves the integer code.
//!
//! This runs once per decoded pixel and axis, so it is written for speed
//! while giving exactly the results of the plain version kept in
//! `subpixel/reference.rs` (a test compares them bit for bit): the anchors
//! are kept as compact per-row lists, so a window's gather reads only real
//! anchors; one pass gives the fit's sums and another both the residuals and
//! whether any is an outlier; the small Cholesky solves are unrolled in
//! nalgebra's operation order.

use rayon::prelude::*;

use super::decode::BitAcc;
use super::{Axis, GrayCodeLayout};
use crate::AcquireError;

mod consensus;
#[cfg(test)]
mod reference;

/// Settings of the stripe-edge refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubpixelRefinement {
    /// How many of the finest bits per axis give anchors (their pattern −
    /// inverse differences are kept while decoding). 2 covers three of every
    /// four stripe boundaries.
    pub bits: u32,
    /// Half-size of the fitting window in camera pixels (2 → 5×5). Where
    /// the window holds too few stripe edges for a plane (wide stripes on
    /// the image), it is doubled up to `max_radius`.
    pub radius: u32,
    pub max_radius: u32,
    /// Anchors farther than this from the first fit (projector pixels) are
    /// dropped before the second.
    pub max_residual: f32,
    /// How far outside its own code interval [c − ½, c + ½] (widened by
    /// `code_slack` whole codes) a refined value may fall, in projector
    /// pixels. Where the fit around a pixel disagrees with its own code by
    /// more, the pixel is rejected: it is a mixed pixel at a depth edge or
    /// holds a wrong coarse bit (such spikes survive every later stage, so
    /// dropping them is better than keeping them).
    pub tolerance: f32,
    /// Whole codes a pixel's own integer code may be off from the fit
    /// around it and still take the fit's value. A Gray code's neighbours
    /// differ in one bit, and near a stripe edge that bit's pattern and
    /// inverse are nearly equal, so noise picks either value: the code is
    /// then one off, which its neighbours' stripe edges settle. Above 0 the
    /// decoder also hands over pixels with too many uncertain bits, kept
    /// where the fit confirms their best guess. 1 fills the pinholes such
    /// pixels leave in smooth surfaces; 0 (the default) rejects them, which
    /// keeps the error tail shortest on dark or textured surfaces, where
    /// the anchors around them are noisy too.
    pub code_slack: f32,
    /// Pinholes filled from the neighbours: a pixel left without a value
    /// (one Gray bit misread by noise, or too many uncertain bits) whose
    /// eight neighbours mostly have one takes the code nearest their median
    /// when that code differs from the pixel's own bits only in uncertain
    /// bits and at most one more (the bit that changes between neighbouring
    /// Gray codes), and the fit around the pixel then confirms it at the
    /// strict tolerance. A misread pixel in a smooth surface has decoded
    /// neighbours that agree; on dark or textured surfaces, where anchors
    /// are noisy, so are the neighbours, and nothing is filled.
    pub neighbour_consensus: bool,
    /// Fewest anchors for a fit.
    pub min_anchors: u32,
    /// Largest RMS residual of the final fit (projector pixels): a window
    /// whose anchors do not lie on one smooth surface straddles a depth
    /// edge, and its pixel is rejected.
    pub max_rms: f32,
    /// The steepest code change expected on one surface, in projector
    /// pixels per camera pixel. Anchors whose value is farther from the
    /// pixel's own code than this allows (plus one) belong to another
    /// surface across a depth edge and are left out of its fit.
    pub max_gradient: f32,
    /// Fit a quadratic surface (unbiased on curved surfaces) where the
    /// anchors allow; `false` always fits a plane (less noise on flat ones).
    pub quadratic: bool,
}

impl Default for SubpixelRefinement {
    fn default() -> Self {
        Self {
            bits: 2,
            radius: 2,
            max_radius: 8,
            max_residual: 0.5,
            tolerance: 0.25,
            code_slack: 0.0,
            neighbour_consensus: true,
            min_anchors: 4,
            max_rms: 0.2,
            quadratic: true,
            max_gradient: 2.0,
        }
    }
}

/// One anchor handed to the fit: its offset (dx, dy) from the pixel's
/// centre in camera pixels and its projector coordinate u (computed in f32,
/// widened once for the f64 sums).
type Anchor = (f64, f64, f64);

/// A stripe-edge crossing in a row's list: its cell's column, its offset
/// from the cell's centre (t in 0..1 towards the right neighbour for a
/// crossing along the row, towards the lower one for a crossing down the
/// column; the other offset is 0) and the projector coordinate there.
#[derive(Debug, Clone, Copy)]
struct Crossing {
    cell: f32,
    tx: f32,
    ty: f32,
    u: f32,
}

/// Every row's crossings in cell order (a cell's crossing along the row
/// before the one down its column), and per row and column the index of the
/// row's first crossing at or right of that column: a window's crossings in
/// one row are a contiguous run, so the gather touches only real anchors
/// (about one in three of the window's 2 × (2r + 1)² slots).
struct CrossingRows {
    rows: Vec<Vec<Crossing>>,
    /// (w + 1) entries per row.
    first: Vec<u32>,
    w: usize,
}

impl CrossingRows {
    fn run(&self, y: usize, x0: usize, x1: usize) -> &[Crossing] {
        let f = &self.first[y * (self.w + 1)..];
        &self.rows[y][f[x0] as usize..f[x1 + 1] as usize]
    }
}

impl SubpixelRefinement {
    pub fn validate(&self) -> Result<(), AcquireError> {
        let bad = |s: String| Err(AcquireError::Setting(s));
        if self.bits == 0 {
            return bad("sub-pixel refinement needs at least one bit".into());
        }
        if self.radius == 0 || self.max_radius > 32 || self.max_radius < self.radius {
            return bad(format!(
                "sub-pixel radius {}..={} must satisfy 1 <= radius <= max radius <= 32",
                self.radius, self.max_radius
            ));
        }
        for (n, v) in [
            ("max residual", self.max_residual),
            ("tolerance", self.tolerance),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return bad(format!("sub-pixel {n} = {v} must be positive"));
            }
        }
        if !self.code_slack.is_finite() || !(0.0..=4.0).contains(&self.code_slack) {
            return bad(format!(
                "sub-pixel code slack {} must be within 0..=4 codes",
                self.code_slack
            ));
        }
        if !self.max_gradient.is_finite() || self.max_gradient <= 0.0 {
            return bad(format!(
                "sub-pixel max gradient {} must be positive",
                self.max_gradient
            ));
        }
        if self.min_anchors < 3 {
            return bad("a plane fit needs at least 3 anchors".into());
        }
        Ok(())
    }

    /// Refines one axis. `codes` holds the integer codes (−1 where not
    /// decoded); `tentative` the best-guess codes of pixels with too many
    /// uncertain bits to be decoded alone (−1 elsewhere), which give no
    /// anchors and keep a value only where their neighbours' stripe edges
    /// confirm it when `code_slack` is above 0; `diffs` the kept pattern −
    /// inverse differences by bit; `own` every pixel's code word and
    /// uncertain bits, for [`SubpixelRefinement::neighbour_consensus`]
    /// (`None` skips it). Returns the map (NaN where not decoded) and how many pixels got a
    /// sub-pixel value.
    ///
    /// Every pixel's value depends only on its own window, so rows are
    /// refined in parallel and the result is the same for any thread count.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn refine(
        &self,
        layout: &GrayCodeLayout,
        axis: Axis,
        width: u32,
        height: u32,
        codes: &[i32],
        tentative: &[i32],
        diffs: &[(u32, Vec<f32>)],
        own: Option<&[BitAcc]>,
    ) -> (Vec<f32>, usize) {
        let (w, h) = (width as usize, height as usize);
        if w == 0 || h == 0 {
            return (Vec::new(), 0);
        }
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
        let mut first = vec![0u32; h * (w + 1)];
        let rows: Vec<Vec<Crossing>> = first
            .par_chunks_mut(w + 1)
            .enumerate()
            .map(|(y, first)| {
                let mut row = Vec::new();
                for (x, start) in first[..w].iter_mut().enumerate() {
                    *start = row.len() as u32;
                    let i = y * w + x;
                    if codes[i] < 0 {
                        continue;
                    }
                    let cell = x as f32;
                    if x + 1 < w {
                        if let Some((t, u)) = crossing(i, i + 1) {
                            row.push(Crossing {
                                cell,
                                tx: t,
                                ty: 0.0,
                                u,
                            });
                        }
                    }
                    if y + 1 < h {
                        if let Some((t, u)) = crossing(i, i + w) {
                            row.push(Crossing {
                                cell,
                                tx: 0.0,
                                ty: t,
                                u,
                            });
                        }
                    }
                }
                first[w] = row.len() as u32;
                row
            })
            .collect();
        let anchors = CrossingRows { rows, first, w };

        // At most two anchors per window cell at the largest radius.
        let side = 2 * self.max_radius as usize + 1;
        let capacity = 2 * side * side;
        let mut map = vec![f32::NAN; w * h];
        let refined: usize = map
            .par_chunks_mut(w)
            .enumerate()
            .map_init(
                || vec![(0f64, 0f64, 0f64); capacity],
                |pts, (y, out)| {
                    let mut refined = 0;
                    for (x, o) in out.iter_mut().enumerate() {
                        let (c, t) = (codes[y * w + x], tentative[y * w + x]);
                        if c >= 0 {
                            let (v, ok) = self.refine_pixel(&anchors, w, h, x, y, c, pts);
                            *o = v;
                            refined += ok as usize;
                        } else if t >= 0 && self.code_slack > 0.0 {
                            let (v, ok) = self.refine_pixel(&anchors, w, h, x, y, t, pts);
                            if ok {
                                *o = v;
                                refined += 1;
                            }
                        }
                    }
                    refined
                },
            )
            .sum();
        let filled = match own {
            Some(own) if self.neighbour_consensus => {
                self.fill_by_consensus(layout, axis, &anchors, &mut map, codes, tentative, own)
            }
            _ => 0,
        };
        (map, refined + filled)
    }

    /// One decoded pixel: gathers the window's anchors (doubling the
    /// window while they are too few) and fits them. Returns the value and
    /// whether it is a sub-pixel one.
    #[allow(clippy::too_many_arguments)]
    fn refine_pixel(
        &self,
        anchors: &CrossingRows,
        w: usize,
        h: usize,
        x: usize,
        y: usize,
        c: i32,
        pts: &mut [Anchor],
    ) -> (f32, bool) {
        let g = self.max_gradient;
        let cf = c as f32;
        let mut r = self.radius as usize;
        loop {
            let (x0, x1) = (x.saturating_sub(r), (x + r).min(w - 1));
            let (y0, y1) = (y.saturating_sub(r), (y + r).min(h - 1));
            let mut len = 0;
            for yy in y0..=y1 {
                let dy = yy as f32 - y as f32;
                for a in anchors.run(yy, x0, x1) {
                    let dx = a.cell - x as f32;
                    // Anchors beyond what the steepest expected code
                    // change allows belong to another surface.
                    let reach = 1.0 + g * (dx.abs() + dy.abs() + 1.0);
                    if (a.u - cf).abs() <= reach {
                        pts[len] = ((dx + a.tx) as f64, (dy + a.ty) as f64, a.u as f64);
                        len += 1;
                    }
                }
            }
            let pts = &mut pts[..len];
            match self.fit(pts, &Moments::of(pts), cf) {
                Fit::Value(v) => return (v, true),
                Fit::Inconsistent => return (f32::NAN, false),
                Fit::None => {}
            }
            if r >= self.max_radius as usize {
                return (cf, false);
            }
            r = (r * 2).min(self.max_radius as usize);
        }
    }

    /// Least-squares surface through the anchors, value at the origin; one
    /// refit without the outliers. A quadratic where the anchors support
    /// one: a plane fitted to a curved code field (a sphere, a cylinder)
    /// is biased by about u''·σ²/2 at the centre (σ² the anchors' spread),
    /// several hundredths of a projector pixel on a small sphere; the
    /// quadratic removes that. Too few or badly spread anchors give a plane.
    fn fit(&self, pts: &mut [Anchor], moments: &Moments, code: f32) -> Fit {
        let min = self.min_anchors as usize;
        let q = self.quadratic;
        let Some(mut sol) = surface_fit(moments, min, q) else {
            return Fit::None;
        };
        let limit = self.max_residual as f64;
        // One pass gives the residual sum of squares and whether any anchor
        // is an outlier; usually none is, and the sum is the final one.
        let mut ss = 0f64;
        let mut outlier = false;
        for p in pts.iter() {
            let e = eval(&sol, p) - p.2;
            ss += e * e;
            // A NaN residual counts as an outlier too (the refit drops it).
            outlier |= e.abs() > limit || e.is_nan();
        }
        let mut n = pts.len();
        if outlier {
            n = 0;
            for i in 0..pts.len() {
                if (eval(&sol, &pts[i]) - pts[i].2).abs() <= limit {
                    pts[n] = pts[i];
                    n += 1;
                }
            }
            let kept = &pts[..n];
            match surface_fit(&Moments::of(kept), min, q) {
                Some(s) => sol = s,
                None => return Fit::None,
            }
            ss = kept.iter().map(|p| (eval(&sol, p) - p.2).powi(2)).sum();
        }
        let v = sol[0] as f32;
        let rms = (ss / n as f64).sqrt();
        // Where stripes are finer than camera pixels (code gradient g > 1
        // projector pixel per camera pixel) a pixel's footprint spans g
        // codes, so its integer code may sit anywhere within ±g/2 of the
        // value at its centre, and the anchors' camera-pixel-scale position
        // errors grow by g in projector pixels: both limits scale with g.
        // (|a| + |b| ≤ 1 bounds the gradient's length by 1: no hypot needed.)
        let g = if sol[1].abs() + sol[2].abs() <= 1.0 {
            1.0
        } else {
            (sol[1].hypot(sol[2]) as f32).max(1.0)
        };
        if self.consistent(v, code, g, rms) {
            Fit::Value(v)
        } else {
            Fit::Inconsistent
        }
    }
}

impl SubpixelRefinement {
    /// Whether a fit of value `v`, code gradient `g` (at least 1) and RMS
    /// residual `rms` confirms a pixel's integer code.
    fn consistent(&self, v: f32, code: f32, g: f32, rms: f64) -> bool {
        (v - code).abs() <= self.code_slack + 0.5 * g + self.tolerance
            && rms <= (self.max_rms * g) as f64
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

/// Coefficients of u = c0 + c1·x + c2·y + c3·x² + c4·xy + c5·y².
type Coeffs = [f64; 6];

#[inline]
fn eval(c: &Coeffs, p: &Anchor) -> f64 {
    let (x, y) = (p.0, p.1);
    c[0] + c[1] * x + c[2] * y + c[3] * x * x + c[4] * x * y + c[5] * y * y
}

/// The sums a least-squares surface fit needs, gathered in one pass over
/// the anchors: the 15 moments Σ xⁱyʲ (i + j ≤ 4) for the normal matrix
/// (cheaper than 36-entry outer products per anchor), Σ u·(1, x, y, x²,
/// xy, y²) and the range of u.
#[derive(Debug, Clone, Copy)]
struct Moments {
    n: usize,
    mo: [f64; 15],
    b: [f64; 6],
    umin: f64,
    umax: f64,
}

impl Moments {
    fn new() -> Self {
        Self {
            n: 0,
            mo: [0.0; 15],
            b: [0.0; 6],
            umin: f64::INFINITY,
            umax: f64::NEG_INFINITY,
        }
    }

    fn of(pts: &[Anchor]) -> Self {
        let mut m = Self::new();
        for p in pts {
            m.add(p);
        }
        m
    }

    #[inline(always)]
    fn add(&mut self, &(x, y, u): &Anchor) {
        self.n += 1;
        self.umin = self.umin.min(u);
        self.umax = self.umax.max(u);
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
        for (a, v) in self.mo.iter_mut().zip(m) {
            *a += v;
        }
        for (a, v) in self
            .b
            .iter_mut()
            .zip([u, u * x, u * y, u * x2, u * xy, u * y2])
        {
            *a += v;
        }
    }
}

/// Quadratic when possible, else a plane (with zero quadratic terms); None
/// when there are too few points, a single projector value (all on one
/// iso-line: the gradient is undetermined) or the plane is ill-conditioned.
fn surface_fit(m: &Moments, min: usize, quadratic: bool) -> Option<Coeffs> {
    if m.n < min {
        return None;
    }
    if m.umax - m.umin < 0.5 {
        return None;
    }
    if quadratic && m.n >= QUADRATIC_MIN && m.umax - m.umin >= 1.5 {
        if let Some(c) = quadratic_fit(m) {
            return Some(c);
        }
    }
    let p = plane_fit(m)?;
    Some([p[0], p[1], p[2], 0.0, 0.0, 0.0])
}

/// Index of the moment of each monomial product (1, x, y, x², xy, y²)².
const IDX: [[usize; 6]; 6] = [
    [0, 1, 2, 3, 4, 5],
    [1, 3, 4, 6, 7, 8],
    [2, 4, 5, 7, 8, 9],
    [3, 6, 7, 10, 11, 12],
    [4, 7, 8, 11, 12, 13],
    [5, 8, 9, 12, 13, 14],
];

fn quadratic_fit(mo: &Moments) -> Option<Coeffs> {
    let mut m = [[0f64; 6]; 6];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, e) in row.iter_mut().enumerate() {
            *e = mo.mo[IDX[r][c]];
        }
    }
    let l = cholesky(m)?;
    if (0..6).any(|k| l[k][k] < 0.05 * (mo.n as f64).sqrt()) {
        return None;
    }
    Some(cholesky_solve(&l, mo.b))
}

/// Solves the 3×3 normal equations of u = a + b·x + c·y (the moments of
/// 1, x, y are the first entries of the quadratic's: the same sums).
fn plane_fit(mo: &Moments) -> Option<[f64; 3]> {
    let mut m = [[0f64; 3]; 3];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, e) in row.iter_mut().enumerate() {
            *e = mo.mo[IDX[r][c]];
        }
    }
    let l = cholesky(m)?;
    // Reject near-singular systems (anchors nearly collinear in the image).
    if (0..3).any(|k| l[k][k] < 1e-3 * (mo.n as f64).sqrt()) {
        return None;
    }
    Some(cholesky_solve(&l, [mo.b[0], mo.b[1], mo.b[2]]))
}

/// The Cholesky factor L (lower triangle; L·Lᵀ = m) of a symmetric matrix,
/// None unless positive definite. Column by column in the order of
/// nalgebra's `Cholesky::new` (which this replaces in the per-pixel hot
/// loop, where its generic views cost more than the arithmetic), so the
/// results are the same to the bit.
#[inline]
fn cholesky<const N: usize>(mut m: [[f64; N]; N]) -> Option<[[f64; N]; N]> {
    for j in 0..N {
        for k in 0..j {
            let factor = -m[j][k];
            for row in m.iter_mut().skip(j) {
                row[j] += factor * row[k];
            }
        }
        let diag = m[j][j];
        // Zero, negative or NaN: not positive definite.
        if diag.is_nan() || diag <= 0.0 {
            return None;
        }
        let denom = diag.sqrt();
        m[j][j] = denom;
        for row in m.iter_mut().skip(j + 1) {
            row[j] /= denom;
        }
    }
    Some(m)
}

/// Solves L·Lᵀ·x = b by forward then backward substitution.
#[inline]
fn cholesky_solve<const N: usize>(l: &[[f64; N]; N], mut b: [f64; N]) -> [f64; N] {
    for i in 0..N {
        let coeff = b[i] / l[i][i];
        b[i] = coeff;
        for k in i + 1..N {
            b[k] -= coeff * l[k][i];
        }
    }
    for i in (0..N).rev() {
        let mut dot = 0.0;
        for k in i + 1..N {
            dot += l[k][i] * b[k];
        }
        b[i] = (b[i] - dot) / l[i][i];
    }
    b
}
