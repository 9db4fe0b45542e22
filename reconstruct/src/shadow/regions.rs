//! Reference regions chosen from the decoded shadow times, for captures
//! whose manifest gives none.
//!
//! On a plane the shadow's edge is a straight line in every frame (in
//! undistorted pixels), so within a few frames of any instant the shadow
//! time is nearly an affine function of the pixel; on an
//! object standing in front of the plane the edge is displaced and bent
//! and the times leave that function. Each pixel is first given to the
//! reference plane its camera ray meets first (boards meeting in a
//! concave corner, as the desk and the wall, hide each other beyond their
//! seam). Then, per plane and per window of frames, a RANSAC fit of that
//! time (Fischler & Bolles 1981) finds the plane's pixels: its
//! consensus, refined by least squares, with a tolerance of three robust
//! standard deviations of the consensus' residuals. Pixels off every fit,
//! swept pixels without a time (two shadow passages: depth edges) and the
//! other planes' pixels, all grown by a margin, are kept out; the region
//! is the axis-aligned box among the rest holding the most plane pixels
//! times the fraction of the sweep's frames whose edge crosses it.

use genscan_acquire::manifest::PixelBox;
use genscan_acquire::shadow::ShadowTimes;
use genscan_calibration::{Camera, ReferencePlane};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::planes::{ray_of_undistorted, undistorted_pixel};
use super::triangulate::ShadowRegion;
use crate::ReconstructError;

/// How reference regions are chosen (a reusable preset; pub fields).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionFinder {
    /// Half-width (frames) of the windows of time in which the shadow time
    /// on a plane is fitted as one function of the pixel; windows
    /// are spaced by this much, and each pixel is judged by the window
    /// whose centre is nearest its time.
    pub window: f32,
    /// RANSAC hypotheses per window.
    pub iterations: usize,
    /// Pixels scoring each hypothesis (a fixed-seed sample of the window's).
    pub sample: usize,
    /// Consensus tolerance (frames) of the RANSAC search; below half the
    /// window, or a flat time (every pixel of the window within the
    /// tolerance of its centre) would win.
    pub coarse_tolerance: f32,
    /// Floor of the refined tolerance (frames): the affine time is exact
    /// only for parallel edge lines, and perspective makes them converge,
    /// by up to a few tenths of a frame across a window far from the
    /// camera.
    pub min_tolerance: f32,
    /// Pixels kept between a region and anything not on its plane.
    pub margin: u32,
    /// Pixels left out along the image border (blur and distortion).
    pub border: u32,
    /// Smallest side of a region (pixels).
    pub min_side: u32,
    /// Smallest fraction of the sweep's frames whose edge a region must
    /// see (at least `min_side` of its pixels timed in that frame).
    pub min_coverage: f64,
    /// Among the boxes whose coverage is within this fraction of the
    /// sweep of the best coverage, the one with the most plane pixels
    /// wins: a frame no region sees has no shadow plane, so coverage comes
    /// first.
    pub coverage_slack: f64,
    pub seed: u64,
}

impl Default for RegionFinder {
    fn default() -> Self {
        Self {
            window: 1.0,
            iterations: 200,
            sample: 1500,
            coarse_tolerance: 0.45,
            min_tolerance: 0.3,
            margin: 3,
            border: 2,
            min_side: 8,
            min_coverage: 0.25,
            coverage_slack: 0.05,
            seed: 0x5eed,
        }
    }
}

/// A region found on a plane, with what it was chosen on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FoundRegion {
    pub name: String,
    pub plane: String,
    pub area: PixelBox,
    /// Pixels of the box whose times fit the plane's.
    pub plane_pixels: usize,
    /// Fraction of the sweep's frames whose edge the box sees.
    pub coverage: f64,
}

/// Regions chosen automatically, and the planes where none was found.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct FoundRegions {
    pub regions: Vec<FoundRegion>,
    /// Plane name and why no region was found on it.
    pub failures: Vec<(String, String)>,
}

impl FoundRegions {
    /// The regions as the scanner takes them.
    pub fn shadow_regions(&self) -> Vec<ShadowRegion> {
        self.regions
            .iter()
            .map(|r| ShadowRegion {
                name: r.name.clone(),
                plane: r.plane.clone(),
                area: r.area,
            })
            .collect()
    }
}

/// What is known of one pixel for one plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Judged {
    /// Not this plane's (another plane's, or no plane's).
    Elsewhere,
    /// This plane's, but no time or below the contrast threshold.
    Untimed,
    /// Swept with contrast, yet untimed (two passages: a depth edge).
    Ambiguous,
    Fits,
    Off,
}

impl RegionFinder {
    fn validate(&self) -> Result<(), ReconstructError> {
        let ok = self.window.is_finite()
            && self.window > 0.0
            && self.coarse_tolerance > 0.0
            && self.coarse_tolerance < 0.5 * self.window
            && self.min_tolerance > 0.0
            && self.iterations > 0
            && self.sample >= 3
            && self.min_side >= 2
            && (0.0..=1.0).contains(&self.min_coverage)
            && (0.0..=1.0).contains(&self.coverage_slack);
        if ok {
            Ok(())
        } else {
            Err(ReconstructError::Invalid(format!(
                "region finder settings out of range: {self:?}"
            )))
        }
    }

    /// Regions on `planes` from a decoded sweep: one per plane, or two on
    /// a single plane when `two_on_one` (the desk + lamp configuration,
    /// where lines on both sides of the object steady the planes).
    /// `threshold` is the contrast threshold the times were decoded with.
    pub fn find(
        &self,
        camera: &Camera,
        planes: &[ReferencePlane],
        times: &ShadowTimes,
        threshold: f32,
        two_on_one: bool,
    ) -> Result<FoundRegions, ReconstructError> {
        self.validate()?;
        if (times.width, times.height) != (camera.width, camera.height) {
            return Err(ReconstructError::Invalid(format!(
                "shadow times are {}x{} but the camera is {}x{}",
                times.width, times.height, camera.width, camera.height
            )));
        }
        if planes.is_empty() {
            return Err(ReconstructError::Invalid(
                "no reference region is given and the calibration has no reference plane to find one on".into(),
            ));
        }
        let (uv, owner) = pixel_owners(camera, planes, times.width, times.height);
        let per_plane = if two_on_one && planes.len() == 1 {
            2
        } else {
            1
        };
        let mut out = FoundRegions::default();
        for (pi, p) in planes.iter().enumerate() {
            let judged = self.judge(&uv, &owner, pi as u8, times, threshold);
            match self.boxes(&judged, times, per_plane) {
                Ok(boxes) => {
                    let several = boxes.len() > 1;
                    for (k, (area, plane_pixels, coverage)) in boxes.into_iter().enumerate() {
                        out.regions.push(FoundRegion {
                            name: if several {
                                format!("{}-auto-{}", p.name, k + 1)
                            } else {
                                format!("{}-auto", p.name)
                            },
                            plane: p.name.clone(),
                            area,
                            plane_pixels,
                            coverage,
                        });
                    }
                }
                Err(why) => out.failures.push((p.name.clone(), why)),
            }
        }
        Ok(out)
    }

    /// A picture of how the pixels were judged, for previews: per pixel
    /// `0` untimed or no plane's, `1 + 2k` fitting plane `k`'s time, `2 +
    /// 2k` timed on plane `k` but off its fit (the object).
    pub fn pixel_map(
        &self,
        camera: &Camera,
        planes: &[ReferencePlane],
        times: &ShadowTimes,
        threshold: f32,
    ) -> Result<Vec<u8>, ReconstructError> {
        self.validate()?;
        let (uv, owner) = pixel_owners(camera, planes, times.width, times.height);
        let mut map = vec![0u8; owner.len()];
        for pi in 0..planes.len().min(127) {
            let judged = self.judge(&uv, &owner, pi as u8, times, threshold);
            for (m, j) in map.iter_mut().zip(judged) {
                match j {
                    Judged::Fits => *m = 1 + 2 * pi as u8,
                    Judged::Off | Judged::Ambiguous => *m = 2 + 2 * pi as u8,
                    _ => {}
                }
            }
        }
        Ok(map)
    }

    /// Every pixel judged for plane `pi`.
    fn judge(
        &self,
        uv: &[[f64; 2]],
        owner: &[u8],
        pi: u8,
        times: &ShadowTimes,
        thr: f32,
    ) -> Vec<Judged> {
        let mut judged: Vec<Judged> = (0..owner.len())
            .map(|i| {
                if owner[i] != pi {
                    Judged::Elsewhere
                } else if times.contrast(i) < thr {
                    Judged::Untimed
                } else if times.t_enter[i].is_finite() {
                    Judged::Fits
                } else if times.t_leave[i].is_finite() {
                    Judged::Untimed
                } else {
                    Judged::Ambiguous
                }
            })
            .collect();
        for t in [&times.t_enter, &times.t_leave] {
            let fits = self.model_fits(uv, &judged, t, times.frames);
            for (j, f) in judged.iter_mut().zip(fits) {
                if *j == Judged::Fits && f == Some(false) {
                    *j = Judged::Off;
                }
            }
        }
        judged
    }

    /// Per pixel with time `t`: whether it fits its window's time model
    /// (`None`: not judged — no time, or a window too sparse to fit).
    fn model_fits(
        &self,
        uv: &[[f64; 2]],
        judged: &[Judged],
        t: &[f32],
        frames: usize,
    ) -> Vec<Option<bool>> {
        let step = self.window as f64;
        let windows = ((frames as f64 - 1.0) / step).ceil() as usize + 1;
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); windows];
        for (i, (&ti, j)) in t.iter().zip(judged).enumerate() {
            if *j == Judged::Fits && ti.is_finite() {
                let w = ((ti as f64 / step).round().max(0.0) as usize).min(windows - 1);
                members[w].push(i);
            }
        }
        let verdicts: Vec<Vec<(usize, bool)>> = members
            .par_iter()
            .enumerate()
            .map(|(wi, m)| {
                // The window's fit takes the pixels within its half-width:
                // its own members and its neighbours'.
                let c = wi as f64 * step;
                let lo = wi.saturating_sub(1);
                let hi = (wi + 1).min(windows - 1);
                let fit_px: Vec<usize> = (lo..=hi)
                    .flat_map(|k| members[k].iter().copied())
                    .filter(|&i| (t[i] as f64 - c).abs() <= step)
                    .collect();
                match self.fit_window(uv, t, &fit_px, wi as u64) {
                    Some((model, tol)) => m
                        .iter()
                        .map(|&i| (i, (affine(&model, uv[i]) - t[i] as f64).abs() <= tol))
                        .collect(),
                    None => Vec::new(),
                }
            })
            .collect();
        let mut out = vec![None; t.len()];
        for v in verdicts {
            for (i, fits) in v {
                out[i] = Some(fits);
            }
        }
        out
    }

    /// RANSAC then least squares: the window's affine time and tolerance.
    fn fit_window(
        &self,
        uv: &[[f64; 2]],
        t: &[f32],
        px: &[usize],
        window: u64,
    ) -> Option<([f64; 3], f64)> {
        if px.len() < 3 * self.min_side as usize {
            return None;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ window.wrapping_mul(0x9e37_79b9));
        let stride = (px.len() / self.sample).max(1);
        let scored: Vec<usize> = px.iter().copied().step_by(stride).collect();
        let coarse = self.coarse_tolerance as f64;
        let res = |m: &[f64; 3], i: usize| (affine(m, uv[i]) - t[i] as f64).abs();
        let mut best: Option<([f64; 3], usize)> = None;
        for _ in 0..self.iterations {
            let s = [0, 1, 2].map(|_| px[rng.random_range(0..px.len())]);
            let Some(m) = solve_affine(&s.map(|i| (uv[i], t[i] as f64))) else {
                continue;
            };
            let n = scored.iter().filter(|&&i| res(&m, i) <= coarse).count();
            if best.is_none_or(|(_, b)| n > b) {
                best = Some((m, n));
            }
        }
        let (mut model, _) = best?;
        let mut tol = coarse;
        for _ in 0..3 {
            let inl: Vec<([f64; 2], f64)> = px
                .iter()
                .filter(|&&i| res(&model, i) <= tol)
                .map(|&i| (uv[i], t[i] as f64))
                .collect();
            model = least_squares_affine(&inl)?;
            let mut r: Vec<f64> = inl
                .iter()
                .map(|&(p, ti)| (affine(&model, p) - ti).abs())
                .collect();
            r.sort_by(f64::total_cmp);
            let sigma = 1.4826 * r[r.len() / 2];
            // Real timing noise may exceed the search tolerance; the
            // window bounds it, beyond which a flat time would fit.
            tol = (3.0 * sigma).clamp(self.min_tolerance as f64, self.window as f64);
        }
        Some((model, tol))
    }

    /// The best `count` disjoint boxes of a plane: area, plane pixels and
    /// coverage; `Err` says why there is none.
    fn boxes(
        &self,
        judged: &[Judged],
        times: &ShadowTimes,
        count: usize,
    ) -> Result<Vec<(PixelBox, usize, f64)>, String> {
        let (w, h) = (times.width as usize, times.height as usize);
        let fits = judged.iter().filter(|j| **j == Judged::Fits).count();
        if fits < (self.min_side * self.min_side) as usize {
            return Err(format!(
                "only {fits} of its pixels are crossed by the shadow with times that fit a plane"
            ));
        }
        let bad = blocking(judged, w, h);
        let mut allowed = grow(&bad, w, h, self.margin as usize)
            .into_iter()
            .map(|b| !b)
            .collect::<Vec<bool>>();
        let e = self.border as usize;
        for y in 0..h {
            for x in 0..w {
                if x < e || y < e || x + e >= w || y + e >= h {
                    allowed[y * w + x] = false;
                }
            }
        }
        let good: Vec<bool> = judged.iter().map(|j| *j == Judged::Fits).collect();
        let mut found = Vec::new();
        for _ in 0..count {
            let Some((b, n, cov)) = self.best_box(&allowed, &good, times) else {
                break;
            };
            // The next box keeps a margin from this one.
            let m = self.margin as usize;
            for y in (b.y0 as usize).saturating_sub(m)..=(b.y1 as usize + m).min(h - 1) {
                for x in (b.x0 as usize).saturating_sub(m)..=(b.x1 as usize + m).min(w - 1) {
                    allowed[y * w + x] = false;
                }
            }
            found.push((b, n, cov));
        }
        if found.is_empty() {
            return Err(format!(
                "no object-free box of at least {0}×{0} pixels whose shadow edge is seen in {1:.0} % of the frames ({fits} pixels fit the plane)",
                self.min_side,
                100.0 * self.min_coverage
            ));
        }
        Ok(found)
    }

    /// The allowed box seeing the sweep in the most frames (within
    /// `coverage_slack`), then holding the most plane pixels.
    fn best_box(
        &self,
        allowed: &[bool],
        good: &[bool],
        times: &ShadowTimes,
    ) -> Option<(PixelBox, usize, f64)> {
        let w = times.width as usize;
        let sums = PrefixSums::new(good, w);
        let mut cands = maximal_boxes(allowed, w, self.min_side as usize);
        for c in &mut cands {
            c.1 = sums.count(&c.0);
        }
        // The most plane pixels first; coverage decides among the leaders.
        cands.sort_by(|a, b| b.1.cmp(&a.1).then(key(&a.0).cmp(&key(&b.0))));
        cands.dedup_by(|a, b| a.0 == b.0);
        let scored: Vec<(PixelBox, usize, f64)> = cands
            .into_iter()
            .take(CANDIDATES)
            .map(|(b, n)| (b, n, coverage(&b, good, times, self.min_side as usize)))
            .filter(|c| c.2 >= self.min_coverage)
            .collect();
        let top = scored.iter().map(|c| c.2).fold(0.0, f64::max);
        // `scored` is sorted by plane pixels: the first near the top
        // coverage wins.
        scored
            .into_iter()
            .find(|c| c.2 >= top - self.coverage_slack)
    }
}

/// Boxes with the most plane pixels whose coverage is measured.
const CANDIDATES: usize = 256;

fn key(b: &PixelBox) -> (u32, u32, u32, u32) {
    (b.y0, b.x0, b.y1, b.x1)
}

/// `a·u + b·v + c`.
fn affine(m: &[f64; 3], p: [f64; 2]) -> f64 {
    m[0] * p[0] + m[1] * p[1] + m[2]
}

/// The affine time through three samples; `None` when they are (nearly)
/// collinear.
fn solve_affine(s: &[([f64; 2], f64); 3]) -> Option<[f64; 3]> {
    let m = nalgebra::Matrix3::from_fn(|r, c| if c < 2 { s[r].0[c] } else { 1.0 });
    let area = ((s[1].0[0] - s[0].0[0]) * (s[2].0[1] - s[0].0[1])
        - (s[2].0[0] - s[0].0[0]) * (s[1].0[1] - s[0].0[1]))
        .abs();
    if area < 1.0 {
        return None;
    }
    let x = m
        .lu()
        .solve(&nalgebra::Vector3::new(s[0].1, s[1].1, s[2].1))?;
    Some([x[0], x[1], x[2]])
}

/// Least-squares affine time through samples (centred for conditioning).
fn least_squares_affine(s: &[([f64; 2], f64)]) -> Option<[f64; 3]> {
    if s.len() < 3 {
        return None;
    }
    let n = s.len() as f64;
    let (mu, mv) = s
        .iter()
        .fold((0.0, 0.0), |a, (p, _)| (a.0 + p[0] / n, a.1 + p[1] / n));
    let mut ata = nalgebra::Matrix3::zeros();
    let mut atb = nalgebra::Vector3::zeros();
    for &(p, t) in s {
        let r = nalgebra::Vector3::new(p[0] - mu, p[1] - mv, 1.0);
        ata += r * r.transpose();
        atb += r * t;
    }
    let x = ata.cholesky()?.solve(&atb);
    Some([x[0], x[1], x[2] - x[0] * mu - x[1] * mv])
}

/// Per pixel: its undistorted coordinates and the index of the plane its
/// ray meets first in front of the camera (`u8::MAX`: none).
fn pixel_owners(
    camera: &Camera,
    planes: &[ReferencePlane],
    width: u32,
    height: u32,
) -> (Vec<[f64; 2]>, Vec<u8>) {
    let n = width as usize * height as usize;
    (0..n)
        .into_par_iter()
        .map(|i| {
            let px = [(i % width as usize) as f64, (i / width as usize) as f64];
            let Some(q) = undistorted_pixel(camera, px) else {
                return ([f64::NAN; 2], u8::MAX);
            };
            let ray = ray_of_undistorted(camera, q);
            let mut best = (f64::INFINITY, u8::MAX);
            for (k, p) in planes.iter().enumerate().take(u8::MAX as usize) {
                let denom = p.plane.normal.dot(&ray);
                if denom.abs() < 1e-12 {
                    continue;
                }
                let s = p.plane.offset / denom;
                if s > 0.0 && s < best.0 {
                    best = (s, k as u8);
                }
            }
            (q, best.1)
        })
        .unzip()
}

/// The pixels a region must keep clear of: other planes' pixels, and the
/// plane's pixels that do not fit its times (off the fit: an object;
/// without a time: a depth edge, a dark or unswept area) where at least
/// three of their 3×3 neighbourhood do not either — not where one stands
/// alone (a noisy time).
fn blocking(judged: &[Judged], w: usize, h: usize) -> Vec<bool> {
    let off = |j: Judged| matches!(j, Judged::Ambiguous | Judged::Off | Judged::Untimed);
    (0..judged.len())
        .map(|i| {
            let j = judged[i];
            if j == Judged::Elsewhere {
                return true;
            }
            if !off(j) {
                return false;
            }
            let (x, y) = (i % w, i / w);
            let mut n = 0;
            for yy in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for xx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    n += off(judged[yy * w + xx]) as usize;
                }
            }
            n >= 3
        })
        .collect()
}

/// `mask` grown by `r` pixels (a square neighbourhood).
fn grow(mask: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    if r == 0 {
        return mask.to_vec();
    }
    let mut rows = vec![false; mask.len()];
    for y in 0..h {
        for x in 0..w {
            let (a, b) = (x.saturating_sub(r), (x + r).min(w - 1));
            rows[y * w + x] = mask[y * w + a..=y * w + b].iter().any(|&m| m);
        }
    }
    let mut out = vec![false; mask.len()];
    for y in 0..h {
        let (a, b) = (y.saturating_sub(r), (y + r).min(h - 1));
        for x in 0..w {
            out[y * w + x] = (a..=b).any(|yy| rows[yy * w + x]);
        }
    }
    out
}

/// Counts of set pixels over boxes.
struct PrefixSums {
    w: usize,
    s: Vec<u32>,
}

impl PrefixSums {
    fn new(mask: &[bool], w: usize) -> Self {
        let h = mask.len() / w.max(1);
        let mut s = vec![0u32; (w + 1) * (h + 1)];
        for y in 0..h {
            let mut row = 0u32;
            for x in 0..w {
                row += mask[y * w + x] as u32;
                s[(y + 1) * (w + 1) + x + 1] = s[y * (w + 1) + x + 1] + row;
            }
        }
        Self { w, s }
    }

    fn count(&self, b: &PixelBox) -> usize {
        let at = |x: u32, y: u32| self.s[y as usize * (self.w + 1) + x as usize] as i64;
        (at(b.x1 + 1, b.y1 + 1) - at(b.x0, b.y1 + 1) - at(b.x1 + 1, b.y0) + at(b.x0, b.y0)) as usize
    }
}

/// The maximal all-allowed boxes with both sides ≥ `min_side` (the
/// largest-rectangle-in-a-histogram sweep over every bottom row; each
/// maximal box appears at least once).
fn maximal_boxes(allowed: &[bool], w: usize, min_side: usize) -> Vec<(PixelBox, usize)> {
    let h = allowed.len() / w.max(1);
    let mut heights = vec![0usize; w];
    let mut out = Vec::new();
    let mut stack: Vec<usize> = Vec::new();
    for y in 0..h {
        for x in 0..w {
            heights[x] = if allowed[y * w + x] {
                heights[x] + 1
            } else {
                0
            };
        }
        // For each column: the widest run of columns at least as tall.
        let mut left = vec![0usize; w];
        stack.clear();
        for x in 0..w {
            while stack.last().is_some_and(|&s| heights[s] >= heights[x]) {
                stack.pop();
            }
            left[x] = stack.last().map_or(0, |&s| s + 1);
            stack.push(x);
        }
        stack.clear();
        for x in (0..w).rev() {
            while stack.last().is_some_and(|&s| heights[s] >= heights[x]) {
                stack.pop();
            }
            let right = stack.last().map_or(w - 1, |&s| s - 1);
            stack.push(x);
            let hx = heights[x];
            if hx >= min_side && right + 1 - left[x] >= min_side {
                out.push((
                    PixelBox {
                        x0: left[x] as u32,
                        y0: (y + 1 - hx) as u32,
                        x1: right as u32,
                        y1: y as u32,
                    },
                    0,
                ));
            }
        }
    }
    out
}

/// Fraction of the sweep's frames with at least `min_hits` of the box's
/// plane pixels timed within half a frame of it.
fn coverage(b: &PixelBox, good: &[bool], times: &ShadowTimes, min_hits: usize) -> f64 {
    let w = times.width as usize;
    let mut hist = vec![0usize; times.frames];
    for y in b.y0 as usize..=b.y1 as usize {
        for x in b.x0 as usize..=b.x1 as usize {
            let i = y * w + x;
            let t = times.t_enter[i];
            if good[i] && t.is_finite() {
                let k = (t.round().max(0.0) as usize).min(times.frames - 1);
                hist[k] += 1;
            }
        }
    }
    hist.iter().filter(|&&c| c >= min_hits).count() as f64 / times.frames.max(1) as f64
}

#[cfg(test)]
mod tests;
