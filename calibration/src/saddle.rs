//! Checkerboard corner candidates: saddle points of the smoothed image.
//!
//! At an X-junction of a checkerboard the smoothed intensity is a saddle:
//! the Hessian determinant is negative. For an ideal corner of contrast C
//! blurred by a Gaussian of σ, −det H = C²/(π²σ⁴) at its centre (at any
//! rotation, det H being invariant), so `π·σ²·√(−det H)` reads the
//! corner's contrast whatever the scale: responses of several σ compare
//! directly and one threshold in contrast units serves every image.
//!
//! Each local maximum is then checked on circles around it: a corner's
//! circle crosses exactly four sectors, alternately dark and bright, whose
//! boundaries lie on two lines through the centre. The two line
//! directions are what the grid growing follows.

use genscan_acquire::frames::Frame;
use nalgebra::{Point2, Vector2};

/// A grey image of f32 in row-major order.
#[derive(Debug, Clone)]
pub struct Plane {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Plane {
    pub fn from_frame(f: &Frame) -> Self {
        Self {
            width: f.width as usize,
            height: f.height as usize,
            data: f.data.clone(),
        }
    }

    #[inline]
    fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Bilinear sample; `None` outside the image.
    pub fn sample(&self, x: f64, y: f64) -> Option<f64> {
        let (w, h) = (self.width as f64, self.height as f64);
        if !(x >= 0.0 && y >= 0.0 && x <= w - 1.0 && y <= h - 1.0) {
            return None;
        }
        // x, y ≥ 0 here: truncation is the floor (and no libm call).
        let (x0, y0) = (x as usize, y as usize);
        let (ax, ay) = (x - x0 as f64, y - y0 as f64);
        if x0 + 1 < self.width && y0 + 1 < self.height {
            // Inside: the four pixels as two adjacent pairs of two rows.
            let i = y0 * self.width + x0;
            let top = &self.data[i..i + 2];
            let bottom = &self.data[i + self.width..i + self.width + 2];
            let (a, b) = (top[0] as f64, top[1] as f64);
            let (c, d) = (bottom[0] as f64, bottom[1] as f64);
            return Some((1.0 - ay) * ((1.0 - ax) * a + ax * b) + ay * ((1.0 - ax) * c + ax * d));
        }
        let (x1, y1) = ((x0 + 1).min(self.width - 1), (y0 + 1).min(self.height - 1));
        let g = |x, y| self.at(x, y) as f64;
        Some(
            (1.0 - ay) * ((1.0 - ax) * g(x0, y0) + ax * g(x1, y0))
                + ay * ((1.0 - ax) * g(x0, y1) + ax * g(x1, y1)),
        )
    }

    /// Separable Gaussian blur (borders clamped).
    pub fn blur(&self, sigma: f64) -> Plane {
        let r = (3.0 * sigma).ceil() as i64;
        let k: Vec<f32> = (-r..=r)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
            .collect();
        let s: f32 = k.iter().sum();
        let k: Vec<f32> = k.iter().map(|v| v / s).collect();
        let (w, h) = (self.width as i64, self.height as i64);
        // Each output row is zeroed just before it is written (in cache),
        // not the whole plane up front.
        let mut tmp = Vec::with_capacity(self.data.len());
        // Interior pixels as the taps' weighted sum of shifted rows (see
        // `weighted_rows`); the `r` pixels at each end clamp their taps to
        // the border.
        let inner = (w - 2 * r).max(0) as usize;
        for y in 0..h {
            let row = &self.data[(y * w) as usize..((y + 1) * w) as usize];
            tmp.resize(((y + 1) * w) as usize, 0.0f32);
            let dst = &mut tmp[(y * w) as usize..((y + 1) * w) as usize];
            if inner > 0 {
                let shifted: Vec<&[f32]> = (0..k.len()).map(|t| &row[t..t + inner]).collect();
                weighted_rows(&mut dst[r as usize..r as usize + inner], &k, &shifted);
            }
            for x in (0..w).filter(|&x| inner == 0 || x < r || x >= w - r) {
                let mut acc = 0.0;
                for (t, kv) in k.iter().enumerate() {
                    let xx = (x + t as i64 - r).clamp(0, w - 1);
                    acc += kv * row[xx as usize];
                }
                dst[x as usize] = acc;
            }
        }
        let mut out = Vec::with_capacity(self.data.len());
        for y in 0..h {
            out.resize(((y + 1) * w) as usize, 0.0f32);
            let rows: Vec<&[f32]> = (0..k.len() as i64)
                .map(|t| {
                    let yy = (y + t - r).clamp(0, h - 1);
                    &tmp[(yy * w) as usize..((yy + 1) * w) as usize]
                })
                .collect();
            weighted_rows(
                &mut out[(y * w) as usize..((y + 1) * w) as usize],
                &k,
                &rows,
            );
        }
        Plane {
            width: self.width,
            height: self.height,
            data: out,
        }
    }

    /// The half-size image of a frame (2×2 means), for the coarse scale of
    /// large images; read from the frame directly (no full-size copy).
    pub fn half_of_frame(f: &Frame) -> Plane {
        half_of(&f.data, f.width as usize, f.height as usize)
    }
}

/// `dst[i] = Σₜ k[t]·rows[t][i]`, summed in tap order. Blocks of
/// [`LANES`] outputs accumulate in registers over all taps before being
/// stored once (a pass per tap would load and store every output again
/// for each tap); the sums are the very ones of a per-pixel loop.
fn weighted_rows(dst: &mut [f32], k: &[f32], rows: &[&[f32]]) {
    const LANES: usize = 16;
    let n = dst.len();
    let mut x = 0;
    while x + LANES <= n {
        let mut acc = [0.0f32; LANES];
        for (kv, row) in k.iter().zip(rows) {
            let src: &[f32; LANES] = row[x..x + LANES].try_into().expect("a full block");
            for (a, s) in acc.iter_mut().zip(src) {
                *a += kv * s;
            }
        }
        dst[x..x + LANES].copy_from_slice(&acc);
        x += LANES;
    }
    for (i, d) in dst.iter_mut().enumerate().skip(x) {
        let mut acc = 0.0;
        for (kv, row) in k.iter().zip(rows) {
            acc += kv * row[i];
        }
        *d = acc;
    }
}

/// 2×2 means of a `width × height` row-major image.
fn half_of(data: &[f32], width: usize, height: usize) -> Plane {
    let (w, h) = (width / 2, height / 2);
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        let top = &data[2 * y * width..(2 * y + 1) * width];
        let bottom = &data[(2 * y + 1) * width..(2 * y + 2) * width];
        out.extend((0..w).map(|x| {
            let s = top[2 * x] + top[2 * x + 1] + bottom[2 * x] + bottom[2 * x + 1];
            0.25 * s
        }));
    }
    Plane {
        width: w,
        height: h,
        data: out,
    }
}

/// The saddle response `π·σ²·√(−det H)` of an image already smoothed by σ
/// (0 where the Hessian is not a saddle).
pub fn saddle_response(smooth: &Plane, sigma: f64) -> Plane {
    let (w, h) = (smooth.width, smooth.height);
    let mut out = Plane {
        width: w,
        height: h,
        data: vec![0.0f32; w * h],
    };
    max_saddle_response(smooth, sigma, &mut out);
    out
}

/// Raises each pixel of `out` (same size as `smooth`) to the saddle
/// response of `smooth` at σ where that is larger: the responses of
/// several scales merged without a plane per scale.
pub fn max_saddle_response(smooth: &Plane, sigma: f64, out: &mut Plane) {
    let (w, h) = (smooth.width, smooth.height);
    let scale = (std::f64::consts::PI * sigma * sigma) as f32;
    for y in 1..h.saturating_sub(1) {
        // Three rows as slices: the inner loop runs without bounds checks.
        let up = &smooth.data[(y - 1) * w..y * w];
        let mid = &smooth.data[y * w..(y + 1) * w];
        let down = &smooth.data[(y + 1) * w..(y + 2) * w];
        let dst = &mut out.data[y * w..(y + 1) * w];
        for x in 1..w.saturating_sub(1) {
            let c = mid[x];
            let ixx = mid[x + 1] - 2.0 * c + mid[x - 1];
            let iyy = down[x] - 2.0 * c + up[x];
            let ixy = 0.25 * (down[x + 1] - down[x - 1] - up[x + 1] + up[x - 1]);
            // Branch-free (0 where not a saddle), so the loop vectorises.
            let d = (ixy * ixy - ixx * iyy).max(0.0);
            dst[x] = dst[x].max(scale * d.sqrt());
        }
    }
}

/// A saddle point that passed the circle test (strongest first in
/// [`SaddleFinder::find_smoothed`]'s list).
#[derive(Debug, Clone, Copy)]
pub struct Candidate {
    pub pos: Point2<f64>,
    /// The two board-line directions through it (unit vectors, each
    /// defined up to sign).
    pub lines: [Vector2<f64>; 2],
}

/// Settings for candidate detection.
#[derive(Debug, Clone, Copy)]
pub struct SaddleFinder {
    /// Smallest saddle response kept (contrast units, image range 0–1).
    pub min_response: f64,
    /// ...and at least this share of the strongest responses' level.
    pub relative_response: f64,
    /// At most this many candidates (strongest first).
    pub max_candidates: usize,
    /// Smallest dark–bright difference on the test circles.
    pub min_ring_contrast: f64,
}

impl Default for SaddleFinder {
    fn default() -> Self {
        Self {
            min_response: 0.02,
            relative_response: 0.05,
            max_candidates: 4000,
            min_ring_contrast: 0.04,
        }
    }
}

/// Radii of the test circles (pixels).
const RADII: [f64; 5] = [3.0, 5.0, 8.0, 12.0, 18.0];

impl SaddleFinder {
    /// Candidates of the image: local maxima of the saddle response at
    /// σ = 1.5 px and σ = 3 px, each passing the circle test; and the image
    /// smoothed at σ = 1.5 px that the circle tests ran on (the grid
    /// growing tests its corners on the same image).
    pub fn find_smoothed(&self, img: &Plane) -> (Vec<Candidate>, Plane) {
        let fine = img.blur(1.5);
        let mut resp = saddle_response(&fine, 1.5);
        max_saddle_response(&img.blur(3.0), 3.0, &mut resp);
        let peaks = self.peaks(&resp);
        let candidates = peaks
            .into_iter()
            .filter_map(|(p, _)| {
                let lines = ring_lines(&fine, p, self.min_ring_contrast)?;
                Some(Candidate { pos: p, lines })
            })
            .collect();
        (candidates, fine)
    }

    /// Local maxima (3 px radius) above the thresholds, strongest first,
    /// with a sub-pixel offset from a quadratic fit.
    fn peaks(&self, resp: &Plane) -> Vec<(Point2<f64>, f64)> {
        let (w, h) = (resp.width, resp.height);
        let rad = 3usize;
        let mut out = Vec::new();
        for y in rad..h.saturating_sub(rad) {
            for x in rad..w.saturating_sub(rad) {
                let v = resp.at(x, y);
                if (v as f64) < self.min_response {
                    continue;
                }
                // Ties: keep the first in scan order.
                let beaten = |xx: usize, yy: usize| {
                    let u = resp.at(xx, yy);
                    u > v || (u == v && (yy, xx) < (y, x))
                };
                // The 8 neighbours first: most pixels of a slope fail there.
                let near = (y - 1..=y + 1).any(|yy| (x - 1..=x + 1).any(|xx| beaten(xx, yy)));
                if !near
                    && !(y - rad..=y + rad).any(|yy| (x - rad..=x + rad).any(|xx| beaten(xx, yy)))
                {
                    let dx = quad_offset(resp.at(x - 1, y), v, resp.at(x + 1, y));
                    let dy = quad_offset(resp.at(x, y - 1), v, resp.at(x, y + 1));
                    out.push((Point2::new(x as f64 + dx, y as f64 + dy), v as f64));
                }
            }
        }
        out.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.y.total_cmp(&b.0.y)));
        out.truncate(self.max_candidates);
        // The level of the strongest corners: the 20th strongest peak (a
        // board has ≥ 4 corners; a stray highlight should not set it).
        let level = out
            .get(19.min(out.len().saturating_sub(1)))
            .map_or(0.0, |p| p.1);
        let keep = (self.relative_response * level).max(self.min_response);
        out.retain(|p| p.1 >= keep);
        out
    }
}

fn quad_offset(l: f32, c: f32, r: f32) -> f64 {
    let d = (l - 2.0 * c + r) as f64;
    if d < 0.0 {
        (0.5 * (l - r) as f64 / d).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// The two line directions of a corner at `p`, from the largest circle (of
/// those starting at the smallest) that shows four alternating sectors
/// with two straight boundaries; `None` when no circle does.
pub fn ring_lines(img: &Plane, p: Point2<f64>, min_contrast: f64) -> Option<[Vector2<f64>; 2]> {
    let mut best: Option<[Vector2<f64>; 2]> = None;
    for (k, &r) in RADII.iter().enumerate() {
        match ring_at(img, p, r, min_contrast) {
            // A corner's edges are straight: a larger circle whose lines
            // turn away from the smaller one's has reached other squares
            // (boards whose squares are smaller than the circle), and
            // seeing four sectors there is chance.
            Some(l) if best.is_some_and(|b| !same_lines(&b, &l)) => break,
            Some(l) => best = Some(l),
            // Small circles may sit inside the blur of a defocused corner:
            // a failure there does not end the search, one after a pass does.
            None if best.is_some() || k >= 2 => break,
            None => {}
        }
    }
    best
}

/// Whether two corners' line pairs run alike (each line within 20° of
/// one of the other pair's).
fn same_lines(a: &[Vector2<f64>; 2], b: &[Vector2<f64>; 2]) -> bool {
    let close = |u: &Vector2<f64>, v: &Vector2<f64>| u.dot(v).abs() > 0.94;
    (close(&a[0], &b[0]) && close(&a[1], &b[1])) || (close(&a[0], &b[1]) && close(&a[1], &b[0]))
}

/// Samples on a test circle: one per pixel of its length, within bounds.
const MIN_SAMPLES: usize = 16;
const MAX_SAMPLES: usize = 96;

/// (cos, sin) of the sample angles k·2π/n of a circle of n samples, for
/// every n of [`MIN_SAMPLES`]..=[`MAX_SAMPLES`] (computed once: the circle
/// tests run on thousands of candidates per image).
fn circle_directions() -> &'static [Vec<(f64, f64)>] {
    static DIRS: std::sync::OnceLock<Vec<Vec<(f64, f64)>>> = std::sync::OnceLock::new();
    DIRS.get_or_init(|| {
        (MIN_SAMPLES..=MAX_SAMPLES)
            .map(|n| {
                (0..n)
                    .map(|k| {
                        let a = k as f64 * std::f64::consts::TAU / n as f64;
                        (a.cos(), a.sin())
                    })
                    .collect()
            })
            .collect()
    })
}

/// One circle of radius `r`: boundaries of four alternating sectors, paired
/// into two lines through the centre.
pub fn ring_at(
    img: &Plane,
    p: Point2<f64>,
    r: f64,
    min_contrast: f64,
) -> Option<[Vector2<f64>; 2]> {
    let n = ((2.0 * std::f64::consts::PI * r).ceil() as usize).clamp(MIN_SAMPLES, MAX_SAMPLES);
    let dirs = &circle_directions()[n - MIN_SAMPLES];
    let mut v = [0.0; MAX_SAMPLES];
    let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
    for (slot, (c, s)) in v.iter_mut().zip(dirs) {
        let x = img.sample(p.x + r * c, p.y + r * s)?;
        (min, max) = (min.min(x), max.max(x));
        *slot = x;
    }
    // The range bounds the spread of the order statistics below: a flat
    // circle fails without them.
    if max - min < min_contrast {
        return None;
    }
    let v = &v[..n];
    // The 10 % and 90 % order statistics; the second is sought among the
    // samples above the first.
    let mut s = [0.0; MAX_SAMPLES];
    let s = &mut s[..n];
    s.copy_from_slice(v);
    let k = n / 10;
    let (_, lo, above) = s.select_nth_unstable_by(k, f64::total_cmp);
    let lo = *lo;
    let hi = *above
        .select_nth_unstable_by(n - 1 - k - (k + 1), f64::total_cmp)
        .1;
    if hi - lo < min_contrast {
        return None;
    }
    let mid = 0.5 * (lo + hi);
    // Boundary angles where the circle crosses the mid level.
    let mut cross = [0.0; 4];
    let mut count = 0;
    for k in 0..n {
        let (a, b) = (v[k] - mid, v[(k + 1) % n] - mid);
        if (a > 0.0) != (b > 0.0) {
            if count == 4 {
                return None;
            }
            let t = a / (a - b);
            cross[count] = (k as f64 + t) * std::f64::consts::TAU / n as f64;
            count += 1;
        }
    }
    if count != 4 {
        return None;
    }
    // Each sector spans a fair part of the circle (not a thin stripe).
    for k in 0..4 {
        let span = (cross[(k + 1) % 4] - cross[k]).rem_euclid(std::f64::consts::TAU);
        if span < 0.25 {
            return None;
        }
    }
    let line = |a: f64, b: f64| -> Option<Vector2<f64>> {
        // Opposite boundaries of one straight line are π apart.
        let d = (b - a - std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
        let off = if d > std::f64::consts::PI {
            d - std::f64::consts::TAU
        } else {
            d
        };
        if off.abs() > 0.35 {
            return None;
        }
        let t = a + 0.5 * off;
        Some(Vector2::new(t.cos(), t.sin()))
    };
    let l1 = line(cross[0], cross[2])?;
    let l2 = line(cross[1], cross[3])?;
    // The two lines cross at a clear angle (≥ 20°).
    if l1.dot(&l2).abs() > 0.94 {
        return None;
    }
    Some([l1, l2])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An X-junction of contrast 0.8 at (20.3, 19.6) rotated by `a`.
    fn corner(a: f64) -> Plane {
        let (w, h) = (40, 40);
        let mut data = vec![0.0f32; w * h];
        let (c, s) = (a.cos(), a.sin());
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let dx = x as f64 + (sx as f64 + 0.5) / 4.0 - 0.5 - 20.3;
                        let dy = y as f64 + (sy as f64 + 0.5) / 4.0 - 0.5 - 19.6;
                        let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
                        acc += if (u > 0.0) == (v > 0.0) { 0.9 } else { 0.1 };
                    }
                }
                data[y * w + x] = acc / 16.0;
            }
        }
        Plane {
            width: w,
            height: h,
            data,
        }
    }

    #[test]
    fn response_reads_the_contrast_at_any_rotation() {
        for a in [0.0, 0.4, 0.785] {
            let img = corner(a);
            for sigma in [1.5, 3.0] {
                let r = saddle_response(&img.blur(sigma), sigma);
                let peak = r.data.iter().cloned().fold(0.0f32, f32::max);
                // Pixel integration and finite differences blur a little
                // more than σ: the peak reads low by up to ~20 % at σ 1.5.
                assert!(
                    (peak as f64 - 0.8).abs() < 0.18,
                    "angle {a} σ {sigma}: {peak}"
                );
            }
        }
    }

    #[test]
    fn candidate_lines_follow_the_edges() {
        let a: f64 = 0.3;
        let img = corner(a);
        let c = SaddleFinder::default().find_smoothed(&img).0;
        assert_eq!(c.len(), 1, "{c:?}");
        assert!((c[0].pos - Point2::new(20.3, 19.6)).norm() < 0.6);
        let e = [
            Vector2::new(a.cos(), a.sin()),
            Vector2::new(-a.sin(), a.cos()),
        ];
        for l in c[0].lines {
            let best = e.iter().map(|d| d.dot(&l).abs()).fold(0.0, f64::max);
            assert!(best > 0.99, "{l:?}");
        }
    }

    #[test]
    fn an_edge_or_a_flat_image_has_no_candidates() {
        let mut img = corner(0.0);
        for y in 0..40 {
            for x in 0..40 {
                img.data[y * 40 + x] = if x < 20 { 0.1 } else { 0.9 };
            }
        }
        assert!(SaddleFinder::default().find_smoothed(&img).0.is_empty());
    }
}
