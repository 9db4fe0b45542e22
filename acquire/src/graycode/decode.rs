//! The per-pixel Gray-code decoder (DESIGN §5.1).
//!
//! Frames are requested from a [`FrameSource`] one pattern/inverse pair at a
//! time and folded into per-pixel bit accumulators, so memory holds a few
//! frames plus O(1) values per pixel, not the whole sequence. Only the finest
//! bits' pattern − inverse differences are kept, for the sub-pixel stripe
//! edges.

use rayon::prelude::*;

use super::frame_stats::{frame_warnings, FrameStats};
use super::source::{check_complete, FrameSource};
use super::subpixel::SubpixelRefinement;
use super::{Axis, FrameRole, GrayCodeLayout};
use crate::{AcquireError, Frame};

/// The robust bit classification of Moreno & Taubin (2012, §3, after Xu &
/// Aliaga): per pixel, the direct and global light are estimated from the
/// high-frequency pairs, Ld = (Lmax − Lmin)/(1 − b) and
/// Lg = 2(Lmin − b·Lmax)/(1 − b²); a bit is uncertain when Ld < m, decided by
/// p > p̄ when Ld > Lg, and otherwise only when p and p̄ sit clearly on
/// opposite sides of Ld and Lg. This keeps interreflections and subsurface
/// scattering from flipping bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustClassification {
    /// Projector black level b: the fraction of white a "black" projector
    /// pixel still emits (0 ≤ b < 1).
    pub black_level: f32,
    /// Minimum direct light m (0–1 scale) for a bit to be decided.
    pub min_direct: f32,
    /// How many of the finest bits of each axis estimate Lmax and Lmin.
    pub high_frequency_bits: u32,
}

impl Default for RobustClassification {
    fn default() -> Self {
        Self {
            black_level: 0.2,
            min_direct: 0.02,
            high_frequency_bits: 2,
        }
    }
}

/// Gray-code decoder settings. All thresholds are on a 0–1 intensity scale
/// so they mean the same for 8- and 16-bit images.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrayCodeDecoder {
    /// A pixel is decoded only if white − black (or, without those frames,
    /// the per-pixel max − min over all pattern frames) reaches this.
    pub contrast_threshold: f32,
    /// A bit whose |pattern − inverse| is below this is uncertain.
    pub margin: f32,
    /// Uncertain bits tolerated per axis. One is harmless: next to a stripe
    /// edge exactly one Gray bit changes, so either value of it gives one of
    /// the two codes that meet there (an error of at most one column).
    pub max_uncertain_bits: u32,
    /// Robust direct/global classification instead of the plain p > p̄.
    pub robust: Option<RobustClassification>,
    /// Sub-pixel stripe-edge refinement; `None` gives integer codes.
    pub subpixel: Option<SubpixelRefinement>,
}

impl Default for GrayCodeDecoder {
    fn default() -> Self {
        Self {
            contrast_threshold: 0.04,
            margin: 0.01,
            max_uncertain_bits: 1,
            robust: None,
            subpixel: Some(SubpixelRefinement::default()),
        }
    }
}

/// Counts from one decode.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DecodeStats {
    pub pixels: usize,
    /// Pixels whose contrast reaches the threshold.
    pub passed_contrast: usize,
    /// Pixels with every projected axis decoded.
    pub decoded: usize,
    /// Decoded pixels whose column (row) got a sub-pixel value.
    pub refined_columns: usize,
    pub refined_rows: usize,
    /// The largest contrast seen (0–1).
    pub best_contrast: f32,
    /// Bits per sample of the frames.
    pub bit_depth: u8,
}

/// Dense decoder output, row-major (`y * width + x`).
#[derive(Debug, Clone, PartialEq)]
pub struct CodeMaps {
    pub width: u32,
    pub height: u32,
    /// Projector column per camera pixel (projector pixel centres at
    /// integers), NaN where not decoded.
    pub column: Vec<f32>,
    /// Projector row per pixel, when row codes were projected.
    pub row: Option<Vec<f32>>,
    /// Per-pixel confidence in 0..=1 (0 where not decoded): the contrast,
    /// halved for every uncertain bit.
    pub confidence: Vec<f32>,
    /// white − black (or max − min), 0–1.
    pub contrast: Vec<f32>,
    /// The white frame (or per-pixel max), 0–1: the surface's brightness.
    pub luminance: Vec<f32>,
    pub stats: DecodeStats,
}

impl CodeMaps {
    fn at(&self, v: &[f32], x: u32, y: u32) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let c = v[y as usize * self.width as usize + x as usize];
        c.is_finite().then_some(c)
    }

    /// The projector column at a camera pixel, if decoded.
    pub fn column_at(&self, x: u32, y: u32) -> Option<f32> {
        self.at(&self.column, x, y)
    }

    /// The projector row at a camera pixel, if decoded.
    pub fn row_at(&self, x: u32, y: u32) -> Option<f32> {
        self.row.as_ref().and_then(|r| self.at(r, x, y))
    }

    /// The fraction of pixels in `mask` (true = counted) that are decoded on
    /// every axis.
    pub fn decoded_fraction(&self, mask: &[bool]) -> f64 {
        let (mut n, mut k) = (0usize, 0usize);
        for (i, &m) in mask.iter().enumerate() {
            if m {
                n += 1;
                let ok = self.column[i].is_finite()
                    && self.row.as_ref().is_none_or(|r| r[i].is_finite());
                k += ok as usize;
            }
        }
        if n == 0 {
            0.0
        } else {
            k as f64 / n as f64
        }
    }
}

/// Per-pixel, per-axis accumulator: the code word read so far (bits in the
/// positions of [`GrayCodeLayout::gray`]) and which of its bits were
/// uncertain.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct BitAcc {
    pub(crate) gray: u32,
    pub(crate) uncertain: u32,
}

/// The size and depth every frame must share, from the first frame read.
struct FrameCheck {
    first: Option<(String, u32, u32, u8)>,
}

impl FrameCheck {
    fn check(&mut self, label: String, f: &Frame) -> Result<(), AcquireError> {
        match &self.first {
            None => {
                if f.width == 0 || f.height == 0 {
                    return Err(AcquireError::FrameMismatch {
                        frame: label,
                        message: "empty image".into(),
                    });
                }
                self.first = Some((label, f.width, f.height, f.bit_depth));
                Ok(())
            }
            Some((name, w, h, d)) => {
                if (f.width, f.height) != (*w, *h) {
                    return Err(AcquireError::FrameMismatch {
                        frame: label,
                        message: format!(
                            "is {}x{} but the capture's frames are {w}x{h} (as {name})",
                            f.width, f.height
                        ),
                    });
                }
                if f.bit_depth != *d {
                    return Err(AcquireError::FrameMismatch {
                        frame: label,
                        message: format!(
                            "is a {}-bit image among {d}-bit ones (as {name}); every frame \
                             of a capture must have the same bit depth",
                            f.bit_depth
                        ),
                    });
                }
                Ok(())
            }
        }
    }
}

fn pattern(axis: Axis, bit: u32, inverse: bool) -> FrameRole {
    FrameRole::Pattern { axis, bit, inverse }
}

impl GrayCodeDecoder {
    /// Checks the settings (finite, in range).
    pub fn validate(&self) -> Result<(), AcquireError> {
        let bad = |s: String| Err(AcquireError::Setting(s));
        for (name, v) in [
            ("contrast threshold", self.contrast_threshold),
            ("margin", self.margin),
        ] {
            if !v.is_finite() || !(0.0..=1.0).contains(&v) {
                return bad(format!("{name} = {v} must be within 0..=1"));
            }
        }
        if let Some(r) = &self.robust {
            if !r.black_level.is_finite() || !(0.0..1.0).contains(&r.black_level) {
                return bad(format!(
                    "robust black level = {} must be within 0..1",
                    r.black_level
                ));
            }
            if !r.min_direct.is_finite() || !(0.0..=1.0).contains(&r.min_direct) {
                return bad(format!(
                    "robust minimum direct light = {} must be within 0..=1",
                    r.min_direct
                ));
            }
            if r.high_frequency_bits == 0 {
                return bad("robust classification needs at least one high-frequency bit".into());
            }
        }
        if let Some(s) = &self.subpixel {
            s.validate()?;
        }
        Ok(())
    }

    /// Decodes a capture. Frames are read in the order the decoder needs
    /// them (white/black and the finest bits first), each checked against
    /// the first for size and bit depth.
    pub fn decode(
        &self,
        layout: &GrayCodeLayout,
        src: &dyn FrameSource,
    ) -> Result<CodeMaps, AcquireError> {
        self.decode_checked(layout, src).map(|(c, _)| c)
    }

    /// [`GrayCodeDecoder::decode`], plus warnings about frames that look
    /// misassigned (see [`super::FrameStats`]).
    pub fn decode_checked(
        &self,
        layout: &GrayCodeLayout,
        src: &dyn FrameSource,
    ) -> Result<(CodeMaps, Vec<String>), AcquireError> {
        self.validate()?;
        layout.validate()?;
        check_complete(layout, src)?;
        if !layout.inverses && self.robust.is_some() {
            return Err(AcquireError::Setting(
                "robust classification needs inverse frames; the layout has none".into(),
            ));
        }
        let mut check = FrameCheck { first: None };
        let load = |role: FrameRole| src.load(role);
        let load_pair = |a: FrameRole, b: FrameRole| {
            let (x, y) = rayon::join(|| load(a), || load(b));
            Ok::<_, AcquireError>((x?, y?))
        };

        // White and black first: contrast and luminance.
        let mut contrast: Option<Vec<f32>> = None;
        let mut luminance: Option<Vec<f32>> = None;
        let mut mid: Option<Frame> = None;
        if layout.white_black {
            let (w, b) = load_pair(FrameRole::White, FrameRole::Black)?;
            check.check(src.label(FrameRole::White), &w)?;
            check.check(src.label(FrameRole::Black), &b)?;
            contrast = Some(
                w.data
                    .par_iter()
                    .zip(b.data.par_iter())
                    .map(|(w, b)| w - b)
                    .collect(),
            );
            if !layout.inverses {
                mid = Some(Frame {
                    data: w
                        .data
                        .par_iter()
                        .zip(b.data.par_iter())
                        .map(|(w, b)| 0.5 * (w + b))
                        .collect(),
                    ..b
                });
            }
            luminance = Some(w.data);
        }
        // A bit's pattern frame and what it is compared with: its inverse,
        // or the mean of white and black.
        let fetch = |axis: Axis, bit: u32| match &mid {
            None => load_pair(pattern(axis, bit, false), pattern(axis, bit, true)),
            Some(m) => Ok((load(pattern(axis, bit, false))?, m.clone())),
        };
        let check_bit = |axis: Axis, bit: u32, p: &Frame, q: &Frame, check: &mut FrameCheck| {
            check.check(src.label(pattern(axis, bit, false)), p)?;
            if mid.is_none() {
                check.check(src.label(pattern(axis, bit, true)), q)?;
            }
            Ok::<_, AcquireError>(())
        };
        let load_bit = |axis: Axis, bit: u32, check: &mut FrameCheck| {
            let (p, q) = fetch(axis, bit)?;
            check_bit(axis, bit, &p, &q, check)?;
            Ok::<_, AcquireError>((p, q))
        };

        // Which bits to read first: the finest ones, kept for sub-pixel
        // edges and, when robust, the direct/global estimate.
        let sub_bits = self.subpixel.map(|s| s.bits).unwrap_or(0);
        let hf_bits = self.robust.map(|r| r.high_frequency_bits).unwrap_or(0);
        let axes = layout.axes();
        let mut acc: Vec<Vec<BitAcc>> = Vec::new();
        let mut kept: Vec<Vec<(u32, Vec<f32>)>> = vec![Vec::new(); axes.len()];
        let mut minmax: Option<Vec<[f32; 2]>> = None;
        let mut n_pixels = 0usize;

        // Robust: read the high-frequency pairs, estimate Ld and Lg, then
        // classify them; they are the only frames held at once.
        let mut direct_global: Option<Vec<[f32; 2]>> = None;
        let mut held: Vec<(usize, u32, Frame, Frame)> = Vec::new();
        let mut order: Vec<(usize, u32)> = Vec::new();
        for (ai, &axis) in axes.iter().enumerate() {
            let n = layout.bits(axis);
            for bit in (0..n).rev() {
                order.push((ai, bit));
            }
        }
        // Finest first per axis when something needs them early; otherwise
        // the layout's order (still one pair at a time).
        let first: Vec<(usize, u32)> = order
            .iter()
            .copied()
            .filter(|&(ai, bit)| {
                let n = layout.bits(axes[ai]);
                n - 1 - bit < hf_bits
            })
            .collect();
        let rest: Vec<(usize, u32)> = {
            let mut r: Vec<(usize, u32)> = order
                .iter()
                .copied()
                .filter(|o| !first.contains(o))
                .collect();
            r.sort();
            r
        };

        let ensure = |f: &Frame,
                      acc: &mut Vec<Vec<BitAcc>>,
                      minmax: &mut Option<Vec<[f32; 2]>>,
                      n_pixels: &mut usize| {
            if acc.is_empty() {
                *n_pixels = f.data.len();
                *acc = vec![vec![BitAcc::default(); f.data.len()]; axes.len()];
                if !layout.white_black {
                    *minmax = Some(vec![[f32::INFINITY, f32::NEG_INFINITY]; f.data.len()]);
                }
            }
        };

        if self.robust.is_some() {
            let mut lmaxmin = Vec::<[f32; 2]>::new();
            for &(ai, bit) in &first {
                let (p, q) = load_bit(axes[ai], bit, &mut check)?;
                ensure(&p, &mut acc, &mut minmax, &mut n_pixels);
                if lmaxmin.is_empty() {
                    lmaxmin = vec![[f32::NEG_INFINITY, f32::INFINITY]; p.data.len()];
                }
                lmaxmin
                    .par_iter_mut()
                    .zip(p.data.par_iter().zip(q.data.par_iter()))
                    .for_each(|(m, (&a, &b))| {
                        m[0] = m[0].max(a.max(b));
                        m[1] = m[1].min(a.min(b));
                    });
                held.push((ai, bit, p, q));
            }
            let r = self.robust.unwrap_or_default();
            let b = r.black_level;
            direct_global = Some(
                lmaxmin
                    .par_iter()
                    .map(|&[lmax, lmin]| {
                        // Moreno & Taubin 2012, eq. (3)-(4) (after Nayar et al.).
                        let ld = (lmax - lmin) / (1.0 - b);
                        let lg = 2.0 * (lmin - b * lmax) / (1.0 - b * b);
                        [ld, lg.max(0.0)]
                    })
                    .collect(),
            );
        }

        let fold = |ai: usize,
                    bit: u32,
                    p: &Frame,
                    q: &Frame,
                    acc: &mut Vec<Vec<BitAcc>>,
                    minmax: &mut Option<Vec<[f32; 2]>>,
                    kept: &mut Vec<Vec<(u32, Vec<f32>)>>| {
            let axis = axes[ai];
            let n = layout.bits(axis);
            let shift = n - 1 - bit;
            let margin = self.margin;
            let a = &mut acc[ai];
            // The bit and the frame statistics in one pass over the pair.
            let sum = |x: (usize, usize), y: (usize, usize)| (x.0 + y.0, x.1 + y.1);
            let side = |d: f32| ((d >= margin) as usize, (d <= -margin) as usize);
            let (brighter, darker) = match (&direct_global, &self.robust) {
                (Some(dg), Some(r)) => {
                    let m = r.min_direct;
                    a.par_iter_mut()
                        .zip(p.data.par_iter().zip(q.data.par_iter()))
                        .zip(dg.par_iter())
                        .map(|((acc, (&p, &q)), &[ld, lg])| {
                            let (one, sure) = robust_bit(p, q, ld, lg, m, margin);
                            acc.gray |= (one as u32) << shift;
                            acc.uncertain |= ((!sure) as u32) << shift;
                            side(p - q)
                        })
                        .reduce(|| (0, 0), sum)
                }
                _ => a
                    .par_iter_mut()
                    .zip(p.data.par_iter().zip(q.data.par_iter()))
                    .map(|(acc, (&p, &q))| {
                        let d = p - q;
                        acc.gray |= ((d > 0.0) as u32) << shift;
                        acc.uncertain |= ((d.abs() < margin) as u32) << shift;
                        side(d)
                    })
                    .reduce(|| (0, 0), sum),
            };
            if let Some(mm) = minmax.as_mut() {
                mm.par_iter_mut()
                    .zip(p.data.par_iter().zip(q.data.par_iter()))
                    .for_each(|(m, (&a, &b))| {
                        m[0] = m[0].min(a.min(b));
                        m[1] = m[1].max(a.max(b));
                    });
            }
            if n - 1 - bit < sub_bits {
                let d: Vec<f32> = p
                    .data
                    .par_iter()
                    .zip(q.data.par_iter())
                    .map(|(a, b)| a - b)
                    .collect();
                kept[ai].push((bit, d));
            }
            FrameStats {
                axis,
                bit,
                brighter,
                darker,
            }
        };

        let mut stats: Vec<FrameStats> = Vec::new();
        for (ai, bit, p, q) in std::mem::take(&mut held) {
            stats.push(fold(ai, bit, &p, &q, &mut acc, &mut minmax, &mut kept));
        }
        let todo: Vec<(usize, u32)> = if self.robust.is_some() {
            rest
        } else {
            let mut all = order.clone();
            all.sort();
            all
        };
        // The next pair is read while the current one is folded in, so the
        // image decoding of one overlaps the per-pixel work of the other
        // (two pairs in memory at most, whatever the frame count).
        let mut todo = todo.into_iter();
        let mut next = todo
            .next()
            .map(|(ai, bit)| ((ai, bit), fetch(axes[ai], bit)));
        while let Some(((ai, bit), pair)) = next.take() {
            let (p, q) = pair?;
            check_bit(axes[ai], bit, &p, &q, &mut check)?;
            ensure(&p, &mut acc, &mut minmax, &mut n_pixels);
            let after = todo.next();
            let (fetched, st) = rayon::join(
                || after.map(|(ai, bit)| ((ai, bit), fetch(axes[ai], bit))),
                || fold(ai, bit, &p, &q, &mut acc, &mut minmax, &mut kept),
            );
            stats.push(st);
            next = fetched;
        }
        drop(direct_global);

        let (width, height, bit_depth) = match &check.first {
            Some((_, w, h, d)) => (*w, *h, *d),
            None => {
                return Err(AcquireError::MissingFrames {
                    expected: layout.frames().len(),
                    missing: "the capture holds no frames".into(),
                })
            }
        };
        let (contrast, luminance, contrast_source) = match (contrast, luminance, minmax) {
            (Some(c), Some(l), _) => (c, l, "white − black"),
            (_, _, Some(mm)) => (
                mm.par_iter().map(|m| m[1] - m[0]).collect(),
                mm.par_iter().map(|m| m[1]).collect(),
                "max − min over the pattern frames",
            ),
            _ => unreachable!("white/black or min/max is always gathered"),
        };
        let best_contrast = contrast.iter().copied().fold(0f32, f32::max);
        let thr = self.contrast_threshold;
        let passed_contrast = contrast.par_iter().filter(|&&c| c >= thr).count();
        if passed_contrast == 0 {
            return Err(AcquireError::NoContrast {
                threshold: thr,
                best: best_contrast,
                source_of_contrast: contrast_source.into(),
            });
        }

        // Integer codes, then (optionally) sub-pixel values. Pixels with
        // more uncertain bits than allowed keep their best guess as a
        // tentative code when sub-pixel refinement can confirm it.
        let max_unc = self.max_uncertain_bits;
        let confirm = self
            .subpixel
            .is_some_and(|s| s.code_slack > 0.0 || s.neighbour_consensus);
        let (codes, tentative): (Vec<Vec<i32>>, Vec<Vec<i32>>) = axes
            .iter()
            .enumerate()
            .map(|(ai, &axis)| {
                let extent = layout.extent(axis) as i64;
                acc[ai]
                    .par_iter()
                    .zip(contrast.par_iter())
                    .map(|(a, &c)| {
                        let v = layout.decode(axis, a.gray);
                        if c < thr || !(0..extent).contains(&v) {
                            (-1, -1)
                        } else if a.uncertain.count_ones() <= max_unc {
                            (v as i32, -1)
                        } else if confirm {
                            (-1, v as i32)
                        } else {
                            (-1, -1)
                        }
                    })
                    .unzip()
            })
            .unzip();
        let warnings = frame_warnings(layout, &axes, &codes, &stats, |r| src.label(r));
        let uncertain: Vec<u32> = (0..n_pixels)
            .into_par_iter()
            .map(|i| acc.iter().map(|a| a[i].uncertain.count_ones()).sum())
            .collect();

        let mut maps: Vec<Vec<f32>> = Vec::new();
        let mut refined = [0usize; 2];
        for (ai, &axis) in axes.iter().enumerate() {
            let (m, r) = match &self.subpixel {
                Some(s) => s.refine(
                    layout,
                    axis,
                    width,
                    height,
                    &codes[ai],
                    &tentative[ai],
                    &kept[ai],
                    Some(&acc[ai]),
                ),
                None => (
                    codes[ai]
                        .par_iter()
                        .map(|&c| if c >= 0 { c as f32 } else { f32::NAN })
                        .collect(),
                    0,
                ),
            };
            refined[ai] = r;
            maps.push(m);
        }
        drop(acc);
        let column = maps.remove(0);
        let row = if layout.rows {
            Some(maps.remove(0))
        } else {
            None
        };
        // Sub-pixel refinement may reject pixels its neighbours contradict.
        let confidence: Vec<f32> = (0..n_pixels)
            .into_par_iter()
            .map(|i| {
                if !column[i].is_finite() {
                    0.0
                } else {
                    (contrast[i].clamp(0.0, 1.0) * 0.5f32.powi(uncertain[i] as i32)).max(1e-6)
                }
            })
            .collect();
        let decoded = (0..n_pixels)
            .into_par_iter()
            .filter(|&i| column[i].is_finite() && row.as_ref().is_none_or(|r| r[i].is_finite()))
            .count();
        let maps = CodeMaps {
            width,
            height,
            column,
            row,
            confidence,
            contrast,
            luminance,
            stats: DecodeStats {
                pixels: n_pixels,
                passed_contrast,
                decoded,
                refined_columns: refined[0],
                refined_rows: refined[1],
                best_contrast,
                bit_depth,
            },
        };
        Ok((maps, warnings))
    }
}

/// One bit by the robust rules; returns (bit value, certain).
fn robust_bit(p: f32, q: f32, ld: f32, lg: f32, m: f32, margin: f32) -> (bool, bool) {
    let guess = p > q;
    if ld < m {
        (guess, false)
    } else if ld > lg {
        (guess, (p - q).abs() >= margin)
    } else if p <= ld && q >= lg {
        (false, true)
    } else if p >= lg && q <= ld {
        (true, true)
    } else {
        (guess, false)
    }
}
