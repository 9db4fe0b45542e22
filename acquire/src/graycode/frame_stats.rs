//! A check after decoding that a capture's frames are where the layout says:
//! per bit, how many pixels its pattern shows brighter and darker than its
//! inverse. A bit whose stripes the decoded codes cross must show both; a
//! pattern darker than its inverse almost everywhere, or no different from
//! it, is more likely a frame listed in the wrong place (a black frame, an
//! inverse where the pattern belongs, a repeated frame) than a scene.
//!
//! Only bits that vary over the decoded range are judged (2 %–98 % of the
//! decoded coordinates, each value of the bit holding at least a tenth of
//! it): the coarsest bits of a scene lit by one half of the projector
//! legitimately show one value.

use rayon::prelude::*;

use super::layout::axis_name;
use super::{Axis, FrameRole, GrayCodeLayout};

/// Counts for one pattern/inverse pair (gathered by the decoder in the
/// same pass that reads the bit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameStats {
    pub axis: Axis,
    pub bit: u32,
    /// Pixels where the pattern is brighter than its inverse by the margin.
    pub brighter: usize,
    /// Pixels where it is darker by the margin.
    pub darker: usize,
}

/// The 2 % and 98 % quantiles of the decoded coordinates (−1 = undecoded).
fn decoded_range(codes: &[i32], extent: u32) -> Option<(u32, u32)> {
    let mut hist = vec![0usize; extent as usize];
    let mut n = 0usize;
    for &c in codes {
        if c >= 0 && (c as u32) < extent {
            hist[c as usize] += 1;
            n += 1;
        }
    }
    if n == 0 {
        return None;
    }
    let (lo_at, hi_at) = (n / 50, n - n / 50);
    let (mut lo, mut hi, mut seen) = (None, 0u32, 0usize);
    for (c, &k) in hist.iter().enumerate() {
        seen += k;
        if lo.is_none() && seen > lo_at {
            lo = Some(c as u32);
        }
        if seen >= hi_at {
            hi = c as u32;
            break;
        }
    }
    lo.map(|lo| (lo, hi.max(lo)))
}

/// Whether both values of `bit` hold at least a tenth of `lo..=hi`.
fn bit_varies(layout: &GrayCodeLayout, axis: Axis, bit: u32, (lo, hi): (u32, u32)) -> bool {
    let shift = layout.bits(axis) - 1 - bit;
    let span = (hi - lo + 1) as usize;
    let set = (lo..=hi)
        .filter(|&c| (layout.gray(axis, c) >> shift) & 1 == 1)
        .count();
    set * 10 >= span && (span - set) * 10 >= span
}

/// Warnings, one per suspicious pair, naming the frame.
pub(crate) fn frame_warnings(
    layout: &GrayCodeLayout,
    axes: &[Axis],
    codes: &[Vec<i32>],
    stats: &[FrameStats],
    label: impl Fn(FrameRole) -> String,
) -> Vec<String> {
    let mut decided: Vec<usize> = stats.iter().map(|s| s.brighter + s.darker).collect();
    decided.sort_unstable();
    let median = decided.get(decided.len() / 2).copied().unwrap_or(0);
    // One histogram per axis, not per bit.
    let ranges: Vec<Option<(u32, u32)>> = axes
        .par_iter()
        .zip(codes.par_iter())
        .map(|(&axis, c)| decoded_range(c, layout.extent(axis)))
        .collect();
    let mut out = Vec::new();
    for s in stats {
        let Some(ai) = axes.iter().position(|a| *a == s.axis) else {
            continue;
        };
        let Some(range) = ranges.get(ai).copied().flatten() else {
            continue;
        };
        if !bit_varies(layout, s.axis, s.bit, range) {
            continue;
        }
        let role = FrameRole::Pattern {
            axis: s.axis,
            bit: s.bit,
            inverse: false,
        };
        let what = format!("{} ({} bit {})", label(role), axis_name(s.axis), s.bit);
        let n = s.brighter + s.darker;
        let across = format!(
            "though the decoded {}s {}–{} cross this bit's stripes",
            axis_name(s.axis),
            range.0,
            range.1
        );
        let reference = if layout.inverses {
            "its inverse"
        } else {
            "the mean of white and black"
        };
        if n * 10 < median {
            out.push(format!(
                "{what}: differs from {reference} at only {n} pixels (the median bit: {median}), \
                 {across}: a constant frame where this bit was expected?"
            ));
        } else if s.brighter * 100 < n {
            out.push(format!(
                "{what}: darker than {reference} at {:.1} % of the {n} pixels where they differ, \
                 {across}: a misassigned or swapped frame?",
                100.0 * s.darker as f64 / n as f64
            ));
        } else if s.darker * 100 < n {
            out.push(format!(
                "{what}: brighter than {reference} at {:.1} % of the {n} pixels where they differ, \
                 {across}: a misassigned or swapped frame?",
                100.0 * s.brighter as f64 / n as f64
            ));
        }
    }
    out
}
