//! The shadow edge in one reference region of one frame: sub-pixel crossings
//! of the shadow threshold along every row (or column) of the region, then a
//! robust straight-line fit (RANSAC, then iteratively re-weighted total least
//! squares), so a stray crossing cannot tilt the line.

use serde::{Deserialize, Serialize};

use crate::manifest::PixelBox;

/// Along which image lines crossings are searched in a region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScanOrder {
    /// Along rows: for edges that run roughly vertically in the image.
    Rows,
    /// Along columns: for edges that run roughly horizontally.
    Columns,
}

/// A reference region to track the shadow edge in (object-free, on a known
/// plane; which plane is reconstruct's business).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionSpec {
    pub name: String,
    pub area: PixelBox,
}

/// A fitted image line `normal · p = offset` (unit normal), in the
/// coordinates produced by the decoder's point map (undistorted pixels when
/// reconstruct supplies the camera's undistortion).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EdgeLine {
    pub normal: [f64; 2],
    pub offset: f64,
    /// The extreme inlier crossings projected onto the line: the stretch of
    /// the line actually observed.
    pub ends: [[f64; 2]; 2],
    /// Crossings found in the region.
    pub crossings: usize,
    /// Crossings that agree with the line.
    pub inliers: usize,
    /// RMS perpendicular distance of the inliers to the line.
    pub rms: f64,
}

impl EdgeLine {
    /// Signed perpendicular distance of a point to the line.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        self.normal[0] * p[0] + self.normal[1] * p[1] - self.offset
    }
}

/// The edges found in one region over the whole sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionEdges {
    pub name: String,
    pub area: PixelBox,
    /// The scan order chosen for this region (from the sweep direction).
    pub scan: ScanOrder,
    /// +1 when the shadow moves towards increasing x (row scans) or y
    /// (column scans), −1 otherwise.
    pub direction: i8,
    /// The entering (leading) edge in every frame, `None` where not seen.
    pub enter: Vec<Option<EdgeLine>>,
    /// The leaving (trailing) edge in every frame.
    pub leave: Vec<Option<EdgeLine>>,
}

impl RegionEdges {
    /// Number of frames in which the entering edge was found.
    pub fn enter_count(&self) -> usize {
        self.enter.iter().filter(|e| e.is_some()).count()
    }
}

/// Configuration of crossing extraction and line fitting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeFinder {
    /// RANSAC inlier distance, in the point map's units (pixels).
    pub inlier_distance: f64,
    /// RANSAC hypotheses per line.
    pub iterations: usize,
    /// Fewest inlier crossings for a line to count as found.
    pub min_inliers: usize,
    /// Smallest inlier fraction of the crossings for a line to count.
    pub min_inlier_fraction: f64,
    /// Most samples on each side of a crossing used to locate it: 1 is
    /// plain linear interpolation between the two pixels that straddle the
    /// threshold; more fits a line to the edge's whole ramp up to this
    /// reach (see `locate_fit`), which averages the noise of every sample
    /// across the edge.
    pub half_window: usize,
    /// Smallest fraction of a region's scan lines whose crossings must agree
    /// with the line: a line seen over a short stretch only (the shadow just
    /// entering or leaving the region) fixes its direction poorly, and a
    /// shadow plane through it would tilt.
    pub min_scan_fraction: f64,
    /// Fewest inliers of a line in a region with at least
    /// `min_span / min_scan_fraction` scan lines: even where a line leaves
    /// the box early, a stretch this short (pixels) would tilt its plane
    /// (direction error ~ crossing noise / length).
    pub min_span: usize,
}

impl Default for EdgeFinder {
    fn default() -> Self {
        Self {
            inlier_distance: 0.75,
            iterations: 96,
            min_inliers: 5,
            min_inlier_fraction: 0.5,
            half_window: 6,
            min_scan_fraction: 0.5,
            min_span: 12,
        }
    }
}

/// Polarity of a crossing along increasing scan coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Polarity {
    /// Dark to bright (normalised value goes from < 0 to ≥ 0).
    Rising,
    /// Bright to dark.
    Falling,
}

/// The sub-pixel position of the best crossing of zero with the given
/// polarity in a scan line of normalised values (`NaN` = invalid pixel):
/// among all sign changes the steepest one wins (noise makes shallow ones).
pub(crate) fn best_crossing(q: &[f32], polarity: Polarity, half_window: usize) -> Option<f64> {
    let mut best: Option<(f32, usize)> = None;
    for i in 0..q.len().saturating_sub(1) {
        let (a, b) = (q[i], q[i + 1]);
        if !(a.is_finite() && b.is_finite()) {
            continue;
        }
        let hit = match polarity {
            Polarity::Rising => a < 0.0 && b >= 0.0,
            Polarity::Falling => a >= 0.0 && b < 0.0,
        };
        if hit {
            let step = (b - a).abs();
            if best.is_none_or(|(s, _)| step > s) {
                best = Some((step, i));
            }
        }
    }
    let (_, i) = best?;
    Some(locate(q, i, half_window))
}

/// Sub-pixel zero of the profile around the sign change between `i` and
/// `i + 1` (see [`locate_fit`]).
pub(crate) fn locate(q: &[f32], i: usize, half_window: usize) -> f64 {
    locate_fit(q, i, half_window).0
}

/// Normalised values beyond this (of ±0.5 at the levels) are left out of
/// the ramp fit: the ramp's ends bend into the plateaus, and a real edge's
/// penumbra is not symmetric there, so only its straight middle is fitted.
const RAMP_LIMIT: f64 = 0.3;

/// Sub-pixel zero of the profile around the sign change between `i` and
/// `i + 1`, and its noise gain: the zero's standard deviation is the gain
/// times the σ of one normalised sample.
///
/// The zero is that of a least-squares line through the whole ramp around
/// the change — every sample within `half_window` of it that lies between
/// the plateaus' ends (|q| ≤ [`RAMP_LIMIT`]) — else of the two
/// straddling samples. A
/// line over the ramp averages the noise of all its samples, so where the
/// edge spans more pixels (a finer camera, a wider penumbra) it is located
/// as precisely in scene units; a fixed handful of samples would give the
/// same precision per pixel, hence worse in the scene. The samples are not
/// required to be monotone: on a shallow ramp noise turns the odd sample
/// back, and dropping the rest of the ramp there would waste it.
pub(crate) fn locate_fit(q: &[f32], i: usize, half_window: usize) -> (f64, f64) {
    let (a, b) = (q[i] as f64, q[i + 1] as f64);
    let f = a / (a - b);
    let two = (
        i as f64 + f,
        ((1.0 - f).powi(2) + f * f).sqrt() / (a - b).abs().max(1e-6),
    );
    if half_window < 2 {
        return two;
    }
    let lo = i + 1 - half_window.min(i + 1);
    let hi = (i + half_window).min(q.len() - 1);
    let on_ramp = |v: f32| v.is_finite() && (v as f64).abs() <= RAMP_LIMIT;
    let mut l = i;
    while l > lo && on_ramp(q[l - 1]) {
        l -= 1;
    }
    let mut r = i + 1;
    while r < hi && on_ramp(q[r + 1]) {
        r += 1;
    }
    if r - l < 2 {
        return two;
    }
    let m = (r - l + 1) as f64;
    let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for (j, &qj) in q.iter().enumerate().take(r + 1).skip(l) {
        let x = j as f64 - i as f64;
        let y = qj as f64;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let den = m * sxx - sx * sx;
    if den.abs() < 1e-12 {
        return two;
    }
    let slope = (m * sxy - sx * sy) / den;
    if slope * (b - a).signum() <= 0.0 {
        return two;
    }
    let icpt = (sy - slope * sx) / m;
    let z = -icpt / slope;
    // Noise on the samples moves the fitted zero off the straddling pair
    // only by a fraction of a pixel; farther means the window caught
    // something else than this edge.
    if !(-0.5..=1.5).contains(&z) {
        return two;
    }
    let mean = sx / m;
    let sxx_c = sxx - sx * mean;
    let gain = (1.0 / m + (z - mean).powi(2) / sxx_c).sqrt() / slope.abs();
    (i as f64 + z, gain)
}

/// Small deterministic generator for RANSAC samples (SplitMix64).
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Total-least-squares line through weighted points: (normal, offset).
fn tls_line(pts: &[[f64; 2]], w: &[f64]) -> Option<([f64; 2], f64)> {
    let sw: f64 = w.iter().sum();
    if sw <= 0.0 {
        return None;
    }
    let (mut mx, mut my) = (0.0, 0.0);
    for (p, &wi) in pts.iter().zip(w) {
        mx += wi * p[0];
        my += wi * p[1];
    }
    mx /= sw;
    my /= sw;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (p, &wi) in pts.iter().zip(w) {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += wi * dx * dx;
        sxy += wi * dx * dy;
        syy += wi * dy * dy;
    }
    // The normal is the eigenvector of the scatter matrix with the smaller
    // eigenvalue; the line direction has angle θ with tan 2θ = 2sxy/(sxx−syy).
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let n = [-theta.sin(), theta.cos()];
    let off = n[0] * mx + n[1] * my;
    Some((n, off))
}

impl EdgeFinder {
    /// Whether a line's inliers cover enough of the scan lines of `area`
    /// that it crosses inside the box (see
    /// [`EdgeFinder::min_scan_fraction`]). The line is in mapped
    /// (undistorted) coordinates and the box in pixels; the difference of a
    /// few pixels at most does not matter for this test.
    pub fn spans(&self, line: &EdgeLine, area: &PixelBox, scan: ScanOrder) -> bool {
        let [nx, ny] = line.normal;
        // Along rows: x at row y; along columns: y at column x.
        let (a, b, lo, hi, from, to) = match scan {
            ScanOrder::Rows => (nx, ny, area.x0, area.x1, area.y0, area.y1),
            ScanOrder::Columns => (ny, nx, area.y0, area.y1, area.x0, area.x1),
        };
        let total = (to - from + 1) as f64;
        let floor = (self.min_scan_fraction * total).min(self.min_span as f64);
        if a.abs() < 1e-9 {
            return line.inliers as f64 >= floor;
        }
        let crossed = (from..=to)
            .filter(|&v| {
                let u = (line.offset - b * v as f64) / a;
                u >= lo as f64 && u <= hi as f64
            })
            .count();
        line.inliers as f64 >= floor.max(self.min_scan_fraction * crossed as f64)
    }

    /// Fits a line to crossing points robustly. `seed` makes the RANSAC
    /// samples reproducible (the decoder uses the frame and region index).
    pub fn fit_line(&self, pts: &[[f64; 2]], seed: u64) -> Option<EdgeLine> {
        let n = pts.len();
        if n < self.min_inliers.max(2) {
            return None;
        }
        let thr = self.inlier_distance;
        let dist = |nrm: [f64; 2], off: f64, p: &[f64; 2]| nrm[0] * p[0] + nrm[1] * p[1] - off;
        // RANSAC: the two-point hypothesis with the most inliers (ties: the
        // smaller sum of squared inlier distances).
        let mut rng = SplitMix(seed ^ 0x05EE_D0F5_AD00);
        let mut best: Option<(usize, f64, [f64; 2], f64)> = None;
        let iters = if n <= 24 {
            n * (n - 1) / 2
        } else {
            self.iterations
        };
        let mut pairs = (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j)));
        for _ in 0..iters {
            let (i, j) = if n <= 24 {
                match pairs.next() {
                    Some(p) => p,
                    None => break,
                }
            } else {
                let i = rng.below(n);
                let mut j = rng.below(n - 1);
                if j >= i {
                    j += 1;
                }
                (i, j)
            };
            let (a, b) = (pts[i], pts[j]);
            let d = [b[0] - a[0], b[1] - a[1]];
            let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
            if len < 1e-9 {
                continue;
            }
            let nrm = [-d[1] / len, d[0] / len];
            let off = nrm[0] * a[0] + nrm[1] * a[1];
            let (mut cnt, mut ss) = (0usize, 0.0);
            for p in pts {
                let e = dist(nrm, off, p);
                if e.abs() <= thr {
                    cnt += 1;
                    ss += e * e;
                }
            }
            let better = match best {
                None => true,
                Some((c, s, _, _)) => cnt > c || (cnt == c && ss < s),
            };
            if better {
                best = Some((cnt, ss, nrm, off));
            }
        }
        let (_, _, mut nrm, mut off) = best?;
        // IRLS with Tukey's biweight (c = 2·thr): smooth down-weighting so the
        // final line is a least-squares fit of the consistent crossings only.
        let c = 2.0 * thr;
        let mut w = vec![0.0; n];
        for _ in 0..8 {
            for (wi, p) in w.iter_mut().zip(pts) {
                let r = dist(nrm, off, p) / c;
                *wi = if r.abs() < 1.0 {
                    (1.0 - r * r).powi(2)
                } else {
                    0.0
                };
            }
            let (n2, o2) = tls_line(pts, &w)?;
            // Keep the normal's orientation stable between iterations.
            let s = if n2[0] * nrm[0] + n2[1] * nrm[1] < 0.0 {
                -1.0
            } else {
                1.0
            };
            let moved =
                ((n2[0] * s - nrm[0]).abs() + (n2[1] * s - nrm[1]).abs()) + (o2 * s - off).abs();
            nrm = [n2[0] * s, n2[1] * s];
            off = o2 * s;
            if moved < 1e-10 {
                break;
            }
        }
        // Canonical orientation: normal with a non-negative x (or y) part.
        if nrm[0] < 0.0 || (nrm[0] == 0.0 && nrm[1] < 0.0) {
            nrm = [-nrm[0], -nrm[1]];
            off = -off;
        }
        let dir = [-nrm[1], nrm[0]];
        let (mut inl, mut ss) = (0usize, 0.0);
        let (mut smin, mut smax) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in pts {
            let e = dist(nrm, off, p);
            if e.abs() <= thr {
                inl += 1;
                ss += e * e;
                let s = dir[0] * p[0] + dir[1] * p[1];
                smin = smin.min(s);
                smax = smax.max(s);
            }
        }
        if inl < self.min_inliers || (inl as f64) < self.min_inlier_fraction * n as f64 {
            return None;
        }
        let foot = [nrm[0] * off, nrm[1] * off];
        let at = |s: f64| [foot[0] + s * dir[0], foot[1] + s * dir[1]];
        Some(EdgeLine {
            normal: nrm,
            offset: off,
            ends: [at(smin), at(smax)],
            crossings: n,
            inliers: inl,
            rms: (ss / inl as f64).sqrt(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_of_a_linear_ramp_is_exact() {
        // q = (x − 3.3) / 4 on 0..8.
        let q: Vec<f32> = (0..8).map(|x| (x as f32 - 3.3) / 4.0).collect();
        for hw in [1, 2, 3] {
            let c = best_crossing(&q, Polarity::Rising, hw).unwrap();
            assert!((c - 3.3).abs() < 1e-5, "{hw}: {c}");
        }
        assert!(best_crossing(&q, Polarity::Falling, 2).is_none());
    }

    #[test]
    fn steepest_crossing_wins_and_invalid_pixels_are_skipped() {
        let q = [0.4f32, 0.01, -0.01, 0.02, 0.4, -0.4, -0.4, f32::NAN, 0.4];
        let c = best_crossing(&q, Polarity::Falling, 1).unwrap();
        assert!((c - 4.5).abs() < 1e-6, "{c}");
    }

    #[test]
    fn stray_crossing_does_not_tilt_the_line() {
        // Line u = 10 + 0.2 v, with one wild point.
        let mut pts: Vec<[f64; 2]> = (0..30).map(|v| [10.0 + 0.2 * v as f64, v as f64]).collect();
        pts[7][0] += 15.0;
        pts[20][0] -= 9.0;
        let l = EdgeFinder::default().fit_line(&pts, 1).unwrap();
        assert_eq!(l.inliers, 28);
        assert_eq!(l.crossings, 30);
        for v in [0.0, 29.0] {
            let p = [10.0 + 0.2 * v, v];
            assert!(l.distance(p).abs() < 1e-9, "{}", l.distance(p));
        }
        assert!(l.rms < 1e-9);
    }

    #[test]
    fn a_line_seen_over_a_short_stretch_is_not_trusted() {
        let f = EdgeFinder::default();
        let area = PixelBox {
            x0: 0,
            y0: 0,
            x1: 59,
            y1: 19,
        };
        let line = |rows: std::ops::Range<u32>| {
            let pts: Vec<[f64; 2]> = rows.map(|v| [10.0 + 0.2 * v as f64, v as f64]).collect();
            f.fit_line(&pts, 3).unwrap()
        };
        // Crossing all 20 rows of the box: seen in all, or in 8 only.
        assert!(f.spans(&line(0..20), &area, ScanOrder::Rows));
        assert!(!f.spans(&line(6..14), &area, ScanOrder::Rows));
        // A line that leaves the box after 10 rows, seen in those 10: fine
        // (half the region's 20 rows); seen in 6 of them: too short.
        let steep = |rows: std::ops::Range<u32>| {
            let pts: Vec<[f64; 2]> = rows.map(|v| [50.0 + v as f64, v as f64]).collect();
            f.fit_line(&pts, 3).unwrap()
        };
        assert!(f.spans(&steep(0..10), &area, ScanOrder::Rows));
        assert!(!f.spans(&steep(0..6), &area, ScanOrder::Rows));
    }

    #[test]
    fn too_few_or_inconsistent_points_give_no_line() {
        let f = EdgeFinder::default();
        assert!(f.fit_line(&[[0.0, 0.0], [1.0, 1.0]], 0).is_none());
        // Scattered points: no line holds half of them.
        let pts: Vec<[f64; 2]> = (0..40)
            .map(|i| {
                let a = i as f64 * 2.399;
                [
                    20.0 * a.cos() * (i as f64).sqrt(),
                    20.0 * a.sin() * (i as f64).sqrt(),
                ]
            })
            .collect();
        assert!(f.fit_line(&pts, 0).is_none());
    }
}
