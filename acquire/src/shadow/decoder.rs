//! The streaming decoder: extremes, robust levels, then crossings and edges.

use std::path::PathBuf;

use rayon::prelude::*;

use super::contrast::auto_contrast_threshold;
use super::edges::{
    best_crossing, EdgeFinder, EdgeLine, Polarity, RegionEdges, RegionSpec, ScanOrder,
};
use super::spatial::{Spatial, Timing};
use super::times::ShadowTimes;
use crate::{load_frame, AcquireError, Frame};

/// A sweep needs at least this many frames: one crossing needs two, and a
/// sub-frame time needs a frame on each side of it.
pub const MIN_FRAMES: usize = 3;

/// Configuration of shadow decoding (a reusable preset; pub fields).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadowDecoder {
    /// Minimum contrast `Imax − Imin` (0–1 scale) for a pixel to get times
    /// and to take part in edge finding.
    pub contrast_threshold: f32,
    /// Crossing extraction and line fitting in the reference regions.
    pub edges: EdgeFinder,
    /// Frames loaded in parallel at a time (memory holds this many frames).
    pub prefetch: usize,
    /// Sub-frame times from the spatial edge positions in the two frames
    /// around a pixel's crossing (see [`ShadowDecoder::spatial_search`]);
    /// `false` interpolates the pixel's own intensity between the frames.
    pub spatial_times: bool,
    /// How far (pixels) to look for the edge on each side of a pixel.
    pub spatial_search: usize,
    /// Spatial timing from four frames (the edge also one frame before and
    /// one after the two around the crossing, where it is seen on the
    /// expected side in line with them), which halves the timing noise of
    /// an edge moving uniformly; `false` uses the two frames only. Off by
    /// default: on the real two-plane sample (a hand-held stick) it made
    /// the boards less flat, so the motion there is not uniform enough.
    pub wide_timing: bool,
    /// A pixel whose intensity drops twice during the sweep, each time by
    /// more than `max(second_dip · contrast, second_dip_floor)` below the
    /// level before, saw two shadow passages: it straddles a depth edge
    /// (part of it on an object, part on what is behind) or blur mixes two
    /// surfaces, and whichever dip it is timed on, its point may belong to
    /// the other surface. Such pixels get no times. `None` keeps them.
    pub second_dip: Option<f32>,
    /// Smallest drop (0–1 scale) counted as a dip, above the noise.
    pub second_dip_floor: f32,
    /// Robust lit and shadowed levels. The extremes over the sweep are
    /// biased by noise: `Imax` is the largest of the many lit samples,
    /// `Imin` the smallest of the few shadowed ones, so their midpoint sits
    /// above the true half-way level and every crossing is timed a few
    /// hundredths of a frame off. With `Some(band)` an extra streaming pass
    /// replaces them by the means of the samples more than `band · (Imax −
    /// Imin)` above (lit) or below (shadowed) the extremes' midpoint whose
    /// neighbours in time are on the same side of it: that leaves out the
    /// samples taken while the edge covered part of the pixel, which would
    /// pull the means towards each other. A pixel with no such sample on
    /// one side keeps that extreme. `None` uses
    /// the extremes (Bouguet & Perona 1998, §2.2).
    pub robust_levels: Option<f32>,
    /// Replace `contrast_threshold` by one chosen from the sweep's own
    /// levels ([`auto_contrast_threshold`]), for captures that give none;
    /// the threshold used is [`ShadowDecoding::contrast_threshold`].
    pub auto_contrast: bool,
}

impl Default for ShadowDecoder {
    fn default() -> Self {
        Self {
            contrast_threshold: 0.1,
            edges: EdgeFinder::default(),
            prefetch: 4,
            spatial_times: true,
            spatial_search: 24,
            wide_timing: false,
            second_dip: Some(0.15),
            second_dip_floor: 0.08,
            robust_levels: Some(0.25),
            auto_contrast: false,
        }
    }
}

/// The decoder's result: per-pixel times and per-region edges.
#[derive(Debug, Clone, PartialEq)]
pub struct ShadowDecoding {
    pub times: ShadowTimes,
    pub regions: Vec<RegionEdges>,
    /// Pixels left without times because they saw two shadow passages
    /// (see [`ShadowDecoder::second_dip`]).
    pub ambiguous: usize,
    /// The contrast threshold the pixels were decoded with (chosen from
    /// the levels with [`ShadowDecoder::auto_contrast`]).
    pub contrast_threshold: f32,
}

/// Frames held in the last pass: the two around a crossing and one on
/// each side of them.
const HISTORY: usize = 4;
const PENDING_ENTER: u8 = 1;
const PENDING_LEAVE: u8 = 2;

/// Per-pixel levels the last pass reads: Imin, Imax and the noise σ of
/// the lit samples (NaN where unknown).
struct PixelLevels<'a> {
    imin: &'a [f32],
    imax: &'a [f32],
    noise: &'a [f32],
}

/// Per-pixel running state of pass 2.
#[derive(Debug, Clone, Copy)]
struct PixelState {
    /// The previous sample minus Ishadow.
    prev: f32,
    t_enter: f32,
    drop_enter: f32,
    t_leave: f32,
    rise_leave: f32,
    /// Predicted standard deviations (frames) of the two times.
    sigma_enter: f32,
    sigma_leave: f32,
    /// Crossings found between the two newest frames, to be timed
    /// spatially once the next frame is in: [`PENDING_ENTER`],
    /// [`PENDING_LEAVE`].
    pending: u8,
    /// Dip counting with hysteresis: the running extreme (maximum while
    /// rising, minimum while falling), the direction, and the dips so far.
    extreme: f32,
    falling: bool,
    dips: u8,
}

/// Per-pixel sums of the robust-level pass, and the last two samples'
/// sides of the extremes' midpoint: a sample is judged once the next one is
/// seen, and counted only when both its neighbours in time lie on its own
/// side (it is not next to a crossing, so the edge did not cover part of
/// the pixel while it was taken).
#[derive(Debug, Clone, Copy)]
struct Levels {
    // f32 sums keep the array small (this pass is bound by memory
    // traffic); their rounding, ~1e-5 of a level over 1000 frames, is far
    // below the noise.
    lit_sum: f32,
    /// Sum of squares of the lit samples, for their noise.
    lit_sq: f32,
    dark_sum: f32,
    lit_n: u32,
    dark_n: u32,
    /// The previous sample (NaN before the first).
    prev: f32,
    /// Sides (+1 above the midpoint, −1 below, 0 none) of the previous
    /// sample and the one before it.
    prev_side: i8,
    prev_prev_side: i8,
}

impl Default for Levels {
    fn default() -> Self {
        Self {
            lit_sum: 0.0,
            lit_sq: 0.0,
            dark_sum: 0.0,
            lit_n: 0,
            dark_n: 0,
            prev: f32::NAN,
            prev_side: 0,
            prev_prev_side: 0,
        }
    }
}

impl Levels {
    /// Takes sample `v` (the next in time) and judges the previous one.
    fn add(&mut self, v: f32, lo: f32, hi: f32, band: f32) {
        let side = if v >= 0.5 * (lo + hi) { 1 } else { -1 };
        if self.prev_side == side {
            self.judge(lo, hi, band);
        }
        self.prev_prev_side = self.prev_side;
        self.prev_side = side;
        self.prev = v;
    }

    /// Judges the last sample (no next one) at the end of the sweep.
    fn finish(&mut self, lo: f32, hi: f32, band: f32) {
        self.judge(lo, hi, band);
    }

    /// Counts the previous sample as lit or shadowed when the one before
    /// it is on its side too and it lies more than `band · (hi − lo)` from
    /// the extremes' midpoint.
    fn judge(&mut self, lo: f32, hi: f32, band: f32) {
        let (v, c) = (self.prev, hi - lo);
        if !v.is_finite() || c <= 0.0 || self.prev_prev_side == -self.prev_side {
            return;
        }
        let mid = 0.5 * (lo + hi);
        if v >= mid + band * c {
            self.lit_sum += v;
            self.lit_sq += v * v;
            self.lit_n += 1;
        } else if v <= mid - band * c {
            self.dark_sum += v;
            self.dark_n += 1;
        }
    }
}

/// The four candidate lines of a region in one frame, fitted before the
/// sweep direction is known: [rows rising, rows falling, columns rising,
/// columns falling].
type Candidates = [Option<EdgeLine>; 4];

impl ShadowDecoder {
    fn validate(&self) -> Result<(), AcquireError> {
        let t = self.contrast_threshold;
        if !(t.is_finite() && (0.0..1.0).contains(&t)) {
            return Err(AcquireError::Layout(format!(
                "contrast threshold {t} must be in 0..1 (a fraction of full scale)"
            )));
        }
        if let Some(f) = self.second_dip {
            if !(f.is_finite() && f > 0.0 && f < 1.0) {
                return Err(AcquireError::Layout(format!(
                    "second-dip fraction {f} must be in (0, 1)"
                )));
            }
        }
        if let Some(b) = self.robust_levels {
            if !(b.is_finite() && b > 0.0 && b < 0.5) {
                return Err(AcquireError::Layout(format!(
                    "robust-level band {b} must be in (0, 0.5) (a fraction of Imax − Imin)"
                )));
            }
        }
        let e = &self.edges;
        if !(e.inlier_distance.is_finite() && e.inlier_distance > 0.0) {
            return Err(AcquireError::Layout(format!(
                "edge inlier distance {} must be positive",
                e.inlier_distance
            )));
        }
        Ok(())
    }

    /// Decodes image files (in sweep order). Errors name the file.
    pub fn decode_files(
        &self,
        files: &[PathBuf],
        regions: &[RegionSpec],
        map: &(dyn Fn([f64; 2]) -> Option<[f64; 2]> + Sync),
    ) -> Result<ShadowDecoding, AcquireError> {
        self.run(
            files.len(),
            |k| load_frame(&files[k]),
            &|k| files[k].display().to_string(),
            regions,
            map,
        )
    }

    /// Decodes `n` frames given by `load(k)`, `k = 0..n` in sweep order.
    /// `map` takes a pixel `[x, y]` to the coordinates in which edge lines
    /// are fitted (reconstruct passes the camera's undistortion so lines on
    /// planes stay straight; `Some` identity for raw pixels; `None` drops a
    /// crossing).
    pub fn decode<L>(
        &self,
        n: usize,
        load: L,
        regions: &[RegionSpec],
        map: &(dyn Fn([f64; 2]) -> Option<[f64; 2]> + Sync),
    ) -> Result<ShadowDecoding, AcquireError>
    where
        L: Fn(usize) -> Result<Frame, AcquireError> + Sync,
    {
        self.run(n, load, &|k| format!("frame {k}"), regions, map)
    }

    /// The edge lines of `regions` in every frame of a sweep already
    /// decoded into `times` (its levels and entering times; pixels below
    /// the decoder's contrast threshold take no part): one more streaming
    /// pass, for reference regions chosen once the times are known. Errors
    /// name the file.
    pub fn region_edges_files(
        &self,
        files: &[PathBuf],
        times: &ShadowTimes,
        regions: &[RegionSpec],
        map: &(dyn Fn([f64; 2]) -> Option<[f64; 2]> + Sync),
    ) -> Result<Vec<RegionEdges>, AcquireError> {
        self.region_pass(
            files.len(),
            |k| load_frame(&files[k]),
            &|k| files[k].display().to_string(),
            times,
            regions,
            map,
        )
    }

    /// [`ShadowDecoder::region_edges_files`] for frames given by `load(k)`.
    pub fn region_edges<L>(
        &self,
        n: usize,
        load: L,
        times: &ShadowTimes,
        regions: &[RegionSpec],
        map: &(dyn Fn([f64; 2]) -> Option<[f64; 2]> + Sync),
    ) -> Result<Vec<RegionEdges>, AcquireError>
    where
        L: Fn(usize) -> Result<Frame, AcquireError> + Sync,
    {
        self.region_pass(n, load, &|k| format!("frame {k}"), times, regions, map)
    }

    fn region_pass<L>(
        &self,
        n: usize,
        load: L,
        label: &(dyn Fn(usize) -> String + Sync),
        times: &ShadowTimes,
        regions: &[RegionSpec],
        map: &(dyn Fn([f64; 2]) -> Option<[f64; 2]> + Sync),
    ) -> Result<Vec<RegionEdges>, AcquireError>
    where
        L: Fn(usize) -> Result<Frame, AcquireError> + Sync,
    {
        self.validate()?;
        if n != times.frames {
            return Err(AcquireError::Layout(format!(
                "{n} frames given for a sweep decoded from {}",
                times.frames
            )));
        }
        check_regions(regions, times.width, times.height)?;
        let thr = self.contrast_threshold;
        let chunk = self.prefetch.max(1);
        let mut cands: Vec<Vec<Candidates>> = vec![Vec::with_capacity(n); regions.len()];
        for start in (0..n).step_by(chunk) {
            let frames: Vec<Frame> = (start..(start + chunk).min(n))
                .into_par_iter()
                .map(&load)
                .collect::<Result<_, _>>()?;
            for (j, f) in frames.iter().enumerate() {
                let k = start + j;
                if (f.width, f.height) != (times.width, times.height) {
                    return Err(AcquireError::FrameSize {
                        frame: label(k),
                        found: (f.width, f.height),
                        expected: (times.width, times.height),
                    });
                }
                let frame_cands: Vec<Candidates> = regions
                    .par_iter()
                    .enumerate()
                    .map(|(ri, r)| {
                        let seed = (k as u64) << 8 | ri as u64;
                        self.region_candidates(f, (&times.imin, &times.imax, thr), r, map, seed)
                    })
                    .collect();
                for (c, fc) in cands.iter_mut().zip(frame_cands) {
                    c.push(fc);
                }
            }
        }
        regions
            .iter()
            .zip(cands)
            .map(|(r, c)| choose_direction(times, r, c, thr, n))
            .collect()
    }

    fn run<L>(
        &self,
        n: usize,
        load: L,
        label: &(dyn Fn(usize) -> String + Sync),
        regions: &[RegionSpec],
        map: &(dyn Fn([f64; 2]) -> Option<[f64; 2]> + Sync),
    ) -> Result<ShadowDecoding, AcquireError>
    where
        L: Fn(usize) -> Result<Frame, AcquireError> + Sync,
    {
        self.validate()?;
        if n < MIN_FRAMES {
            return Err(AcquireError::TooFewFrames {
                found: n,
                needed: MIN_FRAMES,
            });
        }
        let chunk = self.prefetch.max(1);
        let mut size: Option<(u32, u32)> = None;
        let check = |k: usize, f: &Frame, size: &mut Option<(u32, u32)>| match *size {
            None => {
                *size = Some((f.width, f.height));
                Ok(())
            }
            Some(s) if s == (f.width, f.height) => Ok(()),
            Some(s) => Err(AcquireError::FrameSize {
                frame: label(k),
                found: (f.width, f.height),
                expected: s,
            }),
        };
        let load_chunk = |start: usize| -> Result<Vec<Frame>, AcquireError> {
            (start..(start + chunk).min(n))
                .into_par_iter()
                .map(&load)
                .collect()
        };

        // Pass 1: Imin and Imax per pixel.
        let mut imin: Vec<f32> = Vec::new();
        let mut imax: Vec<f32> = Vec::new();
        for start in (0..n).step_by(chunk) {
            let frames = load_chunk(start)?;
            for (j, f) in frames.iter().enumerate() {
                check(start + j, f, &mut size)?;
                if imin.is_empty() {
                    imin = f.data.clone();
                    imax = f.data.clone();
                    continue;
                }
                imin.par_iter_mut()
                    .zip(imax.par_iter_mut())
                    .zip(f.data.par_iter())
                    .for_each(|((lo, hi), &v)| {
                        *lo = lo.min(v);
                        *hi = hi.max(v);
                    });
            }
        }
        let (width, height) = size.expect("n >= 3 frames were loaded");

        // Pass 2 (optional): robust levels, the means of the clearly lit and
        // the clearly shadowed samples. Sums and counts per pixel, folded in
        // frame order: memory is independent of the sweep's length and the
        // result of the thread count.
        // The noise σ of each pixel's lit samples, from the same pass (NaN
        // without it or with fewer than three lit samples): it predicts how
        // precise the pixel's times are.
        let mut noise = vec![f32::NAN; imin.len()];
        if let Some(band) = self.robust_levels {
            let mut acc = vec![Levels::default(); imin.len()];
            for start in (0..n).step_by(chunk) {
                let frames = load_chunk(start)?;
                for (j, f) in frames.iter().enumerate() {
                    check(start + j, f, &mut size)?;
                    acc.par_iter_mut()
                        .zip(imin.par_iter().zip(imax.par_iter()))
                        .zip(f.data.par_iter())
                        .for_each(|((a, (&lo, &hi)), &v)| a.add(v, lo, hi, band));
                }
            }
            imin.par_iter_mut()
                .zip(imax.par_iter_mut())
                .zip(acc.par_iter_mut().zip(noise.par_iter_mut()))
                .for_each(|((lo, hi), (a, sd))| {
                    a.finish(*lo, *hi, band);
                    if a.dark_n > 0 {
                        *lo = a.dark_sum / a.dark_n as f32;
                    }
                    if a.lit_n > 0 {
                        let m = a.lit_n as f32;
                        *hi = a.lit_sum / m;
                        if a.lit_n >= 3 {
                            let var = (a.lit_sq - a.lit_sum * *hi) / (m - 1.0);
                            *sd = var.max(0.0).sqrt();
                        }
                    }
                });
        }
        check_regions(regions, width, height)?;
        let thr = if self.auto_contrast {
            auto_contrast_threshold(&imin, &imax)
        } else {
            self.contrast_threshold
        };
        let w = width as usize;

        // Last pass: temporal crossings per pixel and spatial edges per region.
        let mut state: Vec<PixelState> = imin
            .iter()
            .zip(&imax)
            .map(|(&lo, &hi)| {
                PixelState {
                    prev: f32::NAN,
                    t_enter: f32::NAN,
                    drop_enter: 0.0,
                    t_leave: f32::NAN,
                    rise_leave: 0.0,
                    sigma_enter: f32::NAN,
                    sigma_leave: f32::NAN,
                    pending: 0,
                    extreme: f32::NAN,
                    falling: false,
                    dips: 0,
                }
                .with_valid(hi - lo >= thr)
            })
            .collect();
        let mut cands: Vec<Vec<Candidates>> = vec![Vec::with_capacity(n); regions.len()];
        let h = height as usize;
        let (dip, dip_floor) = (self.second_dip, self.second_dip_floor);
        let levels = PixelLevels {
            imin: &imin,
            imax: &imax,
            noise: &noise,
        };
        // The last frames (oldest first, the newest last): a crossing found
        // between the two newest is timed one frame later, when the frame
        // after it can join the fit.
        let mut hist: std::collections::VecDeque<Frame> = std::collections::VecDeque::new();
        for start in (0..n).step_by(chunk) {
            let frames = load_chunk(start)?;
            for (j, f) in frames.into_iter().enumerate() {
                let k = start + j;
                check(k, &f, &mut size)?;
                if hist.len() == HISTORY {
                    hist.pop_front();
                }
                hist.push_back(f);
                let refs: Vec<&[f32]> = hist.iter().map(|f| &f.data[..]).collect();
                // The crossing between frames k−2 and k−1, with k−3 … k.
                let sp = (self.spatial_times && refs.len() >= 3)
                    .then(|| self.spatial(&refs, refs.len() - 3, &imin, &imax, h));
                let f = hist.back().expect("just pushed");
                state
                    .par_chunks_mut(w)
                    .zip(f.data.par_chunks(w))
                    .enumerate()
                    .for_each(|(y, (st, row))| {
                        for (x, (s, &v)) in st.iter_mut().zip(row).enumerate() {
                            if s.prev.is_infinite() {
                                continue; // below contrast: never decoded
                            }
                            let i = y * w + x;
                            if let Some(sp) = &sp {
                                s.resolve(sp, &levels, x, y, k as f32 - 2.0);
                            }
                            if let Some(f) = dip {
                                s.count_dips(v, (f * (imax[i] - imin[i])).max(dip_floor));
                            }
                            s.detect(v, i, k, &levels, self.spatial_times);
                        }
                    });
                let frame_cands: Vec<Candidates> = regions
                    .par_iter()
                    .enumerate()
                    .map(|(ri, r)| {
                        let seed = (k as u64) << 8 | ri as u64;
                        self.region_candidates(f, (&imin, &imax, thr), r, map, seed)
                    })
                    .collect();
                for (c, fc) in cands.iter_mut().zip(frame_cands) {
                    c.push(fc);
                }
            }
        }
        // A crossing between the last two frames: timed without a frame after.
        if self.spatial_times && hist.len() >= 2 {
            let refs: Vec<&[f32]> = hist.iter().map(|f| &f.data[..]).collect();
            let sp = self.spatial(&refs, refs.len() - 2, &imin, &imax, h);
            state.par_chunks_mut(w).enumerate().for_each(|(y, st)| {
                for (x, s) in st.iter_mut().enumerate() {
                    if !s.prev.is_infinite() {
                        s.resolve(&sp, &levels, x, y, (n - 2) as f32);
                    }
                }
            });
        }
        drop(hist);
        let mut t_enter = Vec::with_capacity(state.len());
        let mut t_leave = Vec::with_capacity(state.len());
        let mut sigma_enter = Vec::with_capacity(state.len());
        let mut sigma_leave = Vec::with_capacity(state.len());
        let mut ambiguous = 0;
        for s in &state {
            if s.dips >= 2 && (s.t_enter.is_finite() || s.t_leave.is_finite()) {
                ambiguous += 1;
                t_enter.push(f32::NAN);
                t_leave.push(f32::NAN);
                sigma_enter.push(f32::NAN);
                sigma_leave.push(f32::NAN);
            } else {
                t_enter.push(s.t_enter);
                t_leave.push(s.t_leave);
                sigma_enter.push(s.sigma_enter);
                sigma_leave.push(s.sigma_leave);
            }
        }
        drop(state);
        let times = ShadowTimes {
            width,
            height,
            frames: n,
            first_frame: 0,
            imin,
            imax,
            t_enter,
            t_leave,
            sigma_enter,
            sigma_leave,
        };
        let regions = regions
            .iter()
            .zip(cands)
            .map(|(r, c)| choose_direction(&times, r, c, thr, n))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(ShadowDecoding {
            times,
            regions,
            ambiguous,
            contrast_threshold: thr,
        })
    }

    /// The spatial timer for a crossing after `frames[before]`.
    fn spatial<'a>(
        &self,
        frames: &'a [&'a [f32]],
        before: usize,
        imin: &'a [f32],
        imax: &'a [f32],
        h: usize,
    ) -> Spatial<'a> {
        Spatial {
            frames,
            before,
            imin,
            imax,
            w: imin.len() / h.max(1),
            h,
            thr: self.contrast_threshold,
            radius: self.spatial_search.max(1),
            half_window: self.edges.half_window,
            wide: self.wide_timing,
        }
    }

    /// The four candidate edge lines of a region in one frame.
    fn region_candidates(
        &self,
        f: &Frame,
        (imin, imax, thr): (&[f32], &[f32], f32),
        r: &RegionSpec,
        map: &(dyn Fn([f64; 2]) -> Option<[f64; 2]> + Sync),
        seed: u64,
    ) -> Candidates {
        let a = r.area;
        let w = f.width as usize;
        // Normalised value: 0 at Ishadow, ±0.5 at Imax/Imin, so pixels of
        // different albedo interpolate on one scale.
        let q = |x: u32, y: u32| -> f32 {
            let i = y as usize * w + x as usize;
            let c = imax[i] - imin[i];
            if c < thr {
                f32::NAN
            } else {
                (f.data[i] - imin[i]) / c - 0.5
            }
        };
        let hw = self.edges.half_window;
        let mut out: Candidates = [None, None, None, None];
        let mut buf = Vec::new();
        for (slot, pol) in [(0usize, Polarity::Rising), (1, Polarity::Falling)] {
            let mut pts = Vec::new();
            for y in a.y0..=a.y1 {
                buf.clear();
                buf.extend((a.x0..=a.x1).map(|x| q(x, y)));
                if let Some(c) = best_crossing(&buf, pol, hw) {
                    if let Some(p) = map([a.x0 as f64 + c, y as f64]) {
                        pts.push(p);
                    }
                }
            }
            out[slot] = self
                .edges
                .fit_line(&pts, seed ^ slot as u64)
                .filter(|l| self.edges.spans(l, &a, ScanOrder::Rows));
            let mut pts = Vec::new();
            for x in a.x0..=a.x1 {
                buf.clear();
                buf.extend((a.y0..=a.y1).map(|y| q(x, y)));
                if let Some(c) = best_crossing(&buf, pol, hw) {
                    if let Some(p) = map([x as f64, a.y0 as f64 + c]) {
                        pts.push(p);
                    }
                }
            }
            out[slot + 2] = self
                .edges
                .fit_line(&pts, seed ^ (slot + 2) as u64)
                .filter(|l| self.edges.spans(l, &a, ScanOrder::Columns));
        }
        out
    }
}

impl PixelState {
    /// Looks for a crossing of Ishadow between the previous sample and
    /// `v` (frame k): entering (falling through) or leaving (rising), the
    /// largest step of each kind winning. The time is first the linear
    /// interpolation of the two samples (B&P 1998 §2.2); with spatial
    /// timing the crossing is marked to be re-timed from the edge's
    /// positions once the next frame is in ([`PixelState::resolve`]).
    fn detect(&mut self, v: f32, i: usize, k: usize, lv: &PixelLevels, spatial: bool) {
        let d = v - 0.5 * (lv.imin[i] + lv.imax[i]);
        let p = self.prev;
        self.prev = d;
        if k == 0 {
            return;
        }
        // Noise of the interpolated time: σ·√((1−f)² + f²) / |step|.
        let sigma = |f: f32| lv.noise[i] * ((1.0 - f).powi(2) + f * f).sqrt() / (p - d).abs();
        if p > 0.0 && d <= 0.0 && p - d > self.drop_enter {
            self.drop_enter = p - d;
            let f = p / (p - d);
            self.t_enter = (k - 1) as f32 + f;
            self.sigma_enter = sigma(f);
            if spatial {
                self.pending |= PENDING_ENTER;
            }
        } else if p < 0.0 && d >= 0.0 && d - p > self.rise_leave {
            self.rise_leave = d - p;
            let f = p / (p - d);
            self.t_leave = (k - 1) as f32 + f;
            self.sigma_leave = sigma(f);
            if spatial {
                self.pending |= PENDING_LEAVE;
            }
        }
    }

    /// Re-times the pending crossings (between frames `t0` and `t0 + 1`)
    /// from the spatial edge positions, where they are found.
    fn resolve(&mut self, sp: &Spatial, lv: &PixelLevels, x: usize, y: usize, t0: f32) {
        if self.pending == 0 {
            return;
        }
        let i = y * sp.w + x;
        let sq = lv.noise[i] / (lv.imax[i] - lv.imin[i]);
        let apply = |t: &mut f32, sigma: &mut f32, tm: Option<Timing>| {
            if let Some(tm) = tm {
                *t = t0 + tm.fraction;
                *sigma = tm.gain * sq;
            }
        };
        if self.pending & PENDING_ENTER != 0 {
            apply(
                &mut self.t_enter,
                &mut self.sigma_enter,
                sp.timing(x, y, 1.0),
            );
        }
        if self.pending & PENDING_LEAVE != 0 {
            apply(
                &mut self.t_leave,
                &mut self.sigma_leave,
                sp.timing(x, y, -1.0),
            );
        }
        self.pending = 0;
    }

    /// Zig-zag dip counter: a fall of more than `step` below the running
    /// maximum is a dip; a rise of more than `step` above the running
    /// minimum ends it. Noise smaller than `step` never counts.
    fn count_dips(&mut self, v: f32, step: f32) {
        if self.extreme.is_nan() {
            self.extreme = v;
        } else if self.falling {
            if v < self.extreme {
                self.extreme = v;
            } else if v > self.extreme + step {
                self.falling = false;
                self.extreme = v;
            }
        } else if v > self.extreme {
            self.extreme = v;
        } else if v < self.extreme - step {
            self.falling = true;
            self.extreme = v;
            self.dips = self.dips.saturating_add(1);
        }
    }

    /// Marks a pixel below the contrast threshold (`prev = ∞` is the flag).
    fn with_valid(mut self, valid: bool) -> Self {
        if !valid {
            self.prev = f32::INFINITY;
        }
        self
    }
}

/// Every region's box must lie inside the image.
fn check_regions(regions: &[RegionSpec], width: u32, height: u32) -> Result<(), AcquireError> {
    for r in regions {
        let a = &r.area;
        if a.x0 > a.x1 || a.y0 > a.y1 || a.x1 >= width || a.y1 >= height {
            return Err(AcquireError::Region {
                region: r.name.clone(),
                message: format!(
                    "box x {}–{}, y {}–{} is empty or outside the {width}×{height} image",
                    a.x0, a.x1, a.y0, a.y1
                ),
            });
        }
    }
    Ok(())
}

/// The sweep direction in a region from the gradient of the entering times
/// over its pixels (times grow along the motion), then the matching
/// candidates: scanning across the edge, entering = the leading side.
fn choose_direction(
    times: &ShadowTimes,
    r: &RegionSpec,
    cands: Vec<Candidates>,
    thr: f32,
    n: usize,
) -> Result<RegionEdges, AcquireError> {
    let a = r.area;
    let w = times.width as usize;
    // Median finite differences of the entering time along x and y over the
    // region's decoded pixels: robust to the odd wild time, unlike a
    // least-squares gradient.
    let ok = |i: usize| times.t_enter[i].is_finite() && times.imax[i] - times.imin[i] >= thr;
    let (mut dxs, mut dys) = (Vec::new(), Vec::new());
    for y in a.y0..=a.y1 {
        for x in a.x0..=a.x1 {
            let i = y as usize * w + x as usize;
            if !ok(i) {
                continue;
            }
            if x < a.x1 && ok(i + 1) {
                dxs.push(times.t_enter[i + 1] - times.t_enter[i]);
            }
            if y < a.y1 && ok(i + w) {
                dys.push(times.t_enter[i + w] - times.t_enter[i]);
            }
        }
    }
    let none = || AcquireError::NoShadowEdge {
        region: r.name.clone(),
        frame: format!("any of frames 0–{}", n - 1),
        message: "no pixel of the region is crossed by the shadow with enough contrast".into(),
    };
    if dxs.len() + dys.len() < 3 {
        return Err(none());
    }
    let median = |v: &mut Vec<f32>| -> f64 {
        if v.is_empty() {
            return 0.0;
        }
        v.sort_by(f32::total_cmp);
        v[v.len() / 2] as f64
    };
    let (gx, gy) = (median(&mut dxs), median(&mut dys));
    let (scan, g) = if gx.abs() >= gy.abs() {
        (ScanOrder::Rows, gx)
    } else {
        (ScanOrder::Columns, gy)
    };
    let direction: i8 = if g >= 0.0 { 1 } else { -1 };
    let base = if scan == ScanOrder::Rows { 0 } else { 2 };
    // Moving towards +: the leading edge goes dark → bright (rising).
    let (ie, il) = if direction > 0 {
        (base, base + 1)
    } else {
        (base + 1, base)
    };
    let mut enter = Vec::with_capacity(n);
    let mut leave = Vec::with_capacity(n);
    for c in cands {
        enter.push(c[ie]);
        leave.push(c[il]);
    }
    let edges = RegionEdges {
        name: r.name.clone(),
        area: a,
        scan,
        direction,
        enter,
        leave,
    };
    if edges.enter_count() == 0 {
        return Err(AcquireError::NoShadowEdge {
            region: r.name.clone(),
            frame: format!("any of frames 0–{}", n - 1),
            message: "crossings were found but no straight edge line".into(),
        });
    }
    Ok(edges)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manifest::PixelBox;

    /// A box-filtered dark band of width `bw` whose leading edge runs along
    /// `x = x0 + slope·y + speed·k`, on a textured background.
    fn band_frame(w: u32, h: u32, k: usize, speed: f64, slope: f64, bw: f64) -> Frame {
        let mut data = Vec::with_capacity((w * h) as usize);
        for y in 0..h {
            for x in 0..w {
                let front = -10.0 + speed * k as f64 + slope * y as f64;
                // Coverage of the pixel [x−½, x+½] by the band [front−bw, front].
                let lo = (x as f64 - 0.5).max(front - bw);
                let hi = (x as f64 + 0.5).min(front);
                let cover = (hi - lo).clamp(0.0, 1.0);
                let albedo = 0.6 + 0.3 * ((x * 7 + y * 13) % 5) as f64 / 5.0;
                data.push((albedo * (1.0 - 0.8 * cover) + 0.02) as f32);
            }
        }
        Frame {
            width: w,
            height: h,
            bit_depth: 8,
            data,
        }
    }

    fn ident(p: [f64; 2]) -> Option<[f64; 2]> {
        Some(p)
    }

    #[test]
    fn times_and_edges_of_a_moving_band() {
        let (w, h, n) = (60, 40, 60);
        let (speed, slope) = (1.3, 0.25);
        let region = RegionSpec {
            name: "top".into(),
            area: PixelBox {
                x0: 0,
                y0: 0,
                x1: 59,
                y1: 9,
            },
        };
        let out = ShadowDecoder::default()
            .decode(
                n,
                |k| Ok(band_frame(w, h, k, speed, slope, 8.0)),
                &[region],
                &ident,
            )
            .unwrap();
        let r = &out.regions[0];
        assert_eq!((r.scan, r.direction), (ScanOrder::Rows, 1));
        // The leading edge passes pixel centre x at k = (x + 10 − slope·y)/speed.
        let mut worst: f64 = 0.0;
        for y in 0..h {
            for x in 5..w - 5 {
                let i = (y * w + x) as usize;
                let truth = (x as f64 + 10.0 - slope * y as f64) / speed;
                if truth < 1.0 || truth > (n - 2) as f64 {
                    continue;
                }
                let t = out.times.t_enter[i] as f64;
                worst = worst.max((t - truth).abs());
                let tl = out.times.t_leave[i] as f64;
                assert!((tl - (truth + 8.0 / speed)).abs() < 0.3, "{tl} vs {truth}");
            }
        }
        assert!(worst < 0.2, "worst entering-time error {worst} frames");
        // The fitted entering line at frame 20: u = −10 + 26 + 0.25 v.
        let l = r.enter[20].unwrap();
        for v in [0.0, 9.0] {
            let u = -10.0 + speed * 20.0 + slope * v;
            assert!(l.distance([u, v]).abs() < 0.1, "{}", l.distance([u, v]));
        }
        assert!(l.inliers >= 9);
        let l = r.leave[20].unwrap();
        let u = -10.0 + speed * 20.0 - 8.0 + slope * 5.0;
        assert!(l.distance([u, 5.0]).abs() < 0.1);
    }

    #[test]
    fn direction_and_scan_order_are_found() {
        // Transposed and reversed motion: a band moving up the image.
        let (w, h, n) = (30, 50, 50);
        let region = RegionSpec {
            name: "r".into(),
            area: PixelBox {
                x0: 0,
                y0: 0,
                x1: 9,
                y1: 49,
            },
        };
        let load = |k: usize| {
            let f = band_frame(h, w, k, 1.1, 0.1, 6.0);
            // transpose and flip y: f(x', y') with x' = y, y' = h−1−x.
            let mut data = vec![0.0; (w * h) as usize];
            for y in 0..h {
                for x in 0..w {
                    data[(y * w + x) as usize] = f.data[(x * h + (h - 1 - y)) as usize];
                }
            }
            Ok(Frame {
                width: w,
                height: h,
                bit_depth: 8,
                data,
            })
        };
        let out = ShadowDecoder::default()
            .decode(n, load, &[region], &ident)
            .unwrap();
        let r = &out.regions[0];
        assert_eq!((r.scan, r.direction), (ScanOrder::Columns, -1));
        assert!(r.enter_count() > 20);
    }

    #[test]
    fn bad_inputs_are_reported() {
        let d = ShadowDecoder::default();
        let region = |x1| RegionSpec {
            name: "desk-far".into(),
            area: PixelBox {
                x0: 0,
                y0: 0,
                x1,
                y1: 3,
            },
        };
        let e = d
            .decode(
                2,
                |k| Ok(band_frame(20, 10, k, 1.0, 0.0, 4.0)),
                &[region(5)],
                &ident,
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("2 frames") && e.contains("3"), "{e}");
        let e = d
            .decode(
                10,
                |k| Ok(band_frame(20, 10, k, 1.0, 0.0, 4.0)),
                &[region(25)],
                &ident,
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("desk-far") && e.contains("outside"), "{e}");
        // The band never reaches x ≥ 15 within 10 frames: no edge there.
        let far = RegionSpec {
            name: "desk-far".into(),
            area: PixelBox {
                x0: 15,
                y0: 0,
                x1: 19,
                y1: 3,
            },
        };
        let e = d
            .decode(
                10,
                |k| Ok(band_frame(20, 10, k, 1.0, 0.0, 4.0)),
                &[far],
                &ident,
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("desk-far") && e.contains("frame"), "{e}");
        let e = d
            .decode(
                5,
                |k| Ok(band_frame(20 + (k == 3) as u32, 10, k, 1.0, 0.0, 4.0)),
                &[],
                &ident,
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("frame 3"), "{e}");
    }

    #[test]
    fn pixels_that_see_two_shadow_passages_get_no_time() {
        // The band's passage for every pixel, and for 15 ≤ x < 20 a second,
        // shallower dip early on (a pixel straddling a depth edge sees the
        // shadow pass on both surfaces).
        let (w, h, n) = (30u32, 10u32, 40usize);
        let load = |k: usize| {
            let mut f = band_frame(w, h, k, 1.0, 0.0, 4.0);
            if (2..5).contains(&k) {
                for y in 0..h {
                    for x in 15..20 {
                        f.data[(y * w + x) as usize] *= 0.7;
                    }
                }
            }
            Ok(f)
        };
        let out = ShadowDecoder::default()
            .decode(n, load, &[], &ident)
            .unwrap();
        for y in 0..h {
            assert!(out.times.t_enter[(y * w + 8) as usize].is_finite());
            assert!(out.times.t_enter[(y * w + 17) as usize].is_nan());
        }
        assert_eq!(out.ambiguous, (h * 5) as usize);
        // Switched off, the pixels keep their (largest-drop) times.
        let keep = ShadowDecoder {
            second_dip: None,
            ..Default::default()
        }
        .decode(n, load, &[], &ident)
        .unwrap();
        assert_eq!(keep.ambiguous, 0);
        assert!(keep.times.t_enter[17].is_finite());
    }

    /// Noise biases the extremes (the largest of ~45 lit samples sits
    /// ~2σ above the lit level, the smallest of ~6 shadowed ones ~1.3σ
    /// below), so the crossing threshold sits too high and the entering edge
    /// is timed early, the leaving one late; the robust levels remove most
    /// of that.
    #[test]
    fn robust_levels_remove_the_noise_bias_of_the_times() {
        let (w, h, n, speed, bw) = (60u32, 20u32, 60usize, 1.0, 6.0);
        let noisy = |k: usize| {
            let mut f = band_frame(w, h, k, speed, 0.0, bw);
            for (i, v) in f.data.iter_mut().enumerate() {
                // Deterministic hash noise, σ ≈ 0.02 (sum of three uniforms).
                let u = |j: u64| {
                    let mut z = (i as u64 * 3 + j).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                        ^ (k as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                    z ^= z >> 31;
                    z = z.wrapping_mul(0x94D0_49BB_1331_11EB);
                    z ^= z >> 29;
                    (z >> 11) as f32 / (1u64 << 53) as f32 * 2.0 - 1.0
                };
                *v += 0.02 * (u(0) + u(1) + u(2));
            }
            Ok(f)
        };
        let bias = |d: ShadowDecoder| {
            let out = d.decode(n, noisy, &[], &ident).unwrap();
            let (mut se, mut sl, mut m) = (0.0, 0.0, 0);
            for y in 0..h {
                for x in 5..w - 5 {
                    let i = (y * w + x) as usize;
                    let te = (x as f64 + 10.0) / speed;
                    let (e, l) = (out.times.t_enter[i] as f64, out.times.t_leave[i] as f64);
                    if te < 2.0 || te + bw / speed > (n - 3) as f64 || !(e + l).is_finite() {
                        continue;
                    }
                    se += e - te;
                    sl += l - (te + bw / speed);
                    m += 1;
                }
            }
            assert!(m > 500, "{m} pixels timed");
            (se / m as f64, sl / m as f64)
        };
        // Temporal interpolation only, so the threshold alone sets the times.
        let temporal = ShadowDecoder {
            spatial_times: false,
            second_dip: None,
            ..Default::default()
        };
        let (re, rl) = bias(temporal);
        let (ee, el) = bias(ShadowDecoder {
            robust_levels: None,
            ..temporal
        });
        eprintln!("mean time error: extremes {ee:+.4}/{el:+.4}, robust {re:+.4}/{rl:+.4} frames");
        assert!(ee < -0.02 && el > 0.02, "the extremes' bias: {ee} {el}");
        assert!(re.abs() < 0.01 && rl.abs() < 0.01, "robust: {re} {rl}");
    }

    #[test]
    fn never_shadowed_pixels_have_no_time() {
        let (w, h) = (30, 10);
        let out = ShadowDecoder::default()
            .decode(20, |k| Ok(band_frame(w, h, k, 1.0, 0.0, 4.0)), &[], &ident)
            .unwrap();
        // x = 29 is reached only at k = 39 > 19.
        for y in 0..h {
            assert!(out.times.t_enter[(y * w + 29) as usize].is_nan());
            assert!(out.times.t_enter[(y * w + 5) as usize].is_finite());
        }
    }
}
