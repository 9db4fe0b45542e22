//! Pinholes filled from the neighbours' codes (see
//! [`SubpixelRefinement::neighbour_consensus`]).
//!
//! A pixel the first pass left without a value, in a surface whose other
//! pixels decoded, is nearly always one whose code is one off (noise picked
//! the wrong value of the bit that changes at a stripe edge) or whose
//! bits near an edge were too close to call. Its neighbours say which code
//! it should have: near their median. That code is accepted only when it
//! agrees with everything the pixel itself read for sure, and when the
//! stripe edges around the pixel confirm it at the strict tolerance, so a
//! pixel gains a value only where its own bits, its neighbours and the
//! anchors agree.

use rayon::prelude::*;

use super::{CrossingRows, SubpixelRefinement};
use crate::graycode::decode::BitAcc;
use crate::graycode::{Axis, GrayCodeLayout};

/// Fewest of the eight neighbours that must have a value.
const MIN_NEIGHBOURS: usize = 6;

impl SubpixelRefinement {
    /// The consensus pass over a refined map: returns how many pixels it
    /// filled. Every candidate reads only the first pass's values, so the
    /// result does not depend on the order (or thread count) of the pass.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn fill_by_consensus(
        &self,
        layout: &GrayCodeLayout,
        axis: Axis,
        anchors: &CrossingRows,
        map: &mut [f32],
        codes: &[i32],
        tentative: &[i32],
        own: &[BitAcc],
    ) -> usize {
        let w = anchors.w;
        let h = map.len() / w;
        let side = 2 * self.max_radius as usize + 1;
        let first: &[f32] = map;
        let fills: Vec<Vec<(usize, f32)>> = (0..h)
            .into_par_iter()
            .map_init(
                || vec![(0f64, 0f64, 0f64); 2 * side * side],
                |pts, y| {
                    let mut row = Vec::new();
                    for x in 0..w {
                        let i = y * w + x;
                        if first[i].is_finite() || (codes[i] < 0 && tentative[i] < 0) {
                            continue;
                        }
                        let Some(code) =
                            self.neighbour_code(layout, axis, first, own[i], w, h, x, y)
                        else {
                            continue;
                        };
                        let (v, ok) = self.refine_pixel(anchors, w, h, x, y, code, pts);
                        if ok {
                            row.push((i, v));
                        }
                    }
                    row
                },
            )
            .collect();
        let mut n = 0;
        for (i, v) in fills.into_iter().flatten() {
            map[i] = v;
            n += 1;
        }
        n
    }

    /// The code nearest the median of the neighbours' values, when enough
    /// neighbours have one and it agrees with the pixel's own sure bits.
    #[allow(clippy::too_many_arguments)]
    fn neighbour_code(
        &self,
        layout: &GrayCodeLayout,
        axis: Axis,
        map: &[f32],
        own: BitAcc,
        w: usize,
        h: usize,
        x: usize,
        y: usize,
    ) -> Option<i32> {
        let mut v = [0f32; 8];
        let mut n = 0;
        for (dx, dy) in [
            (-1, -1),
            (0, -1),
            (1, -1),
            (-1, 0),
            (1, 0),
            (-1, 1),
            (0, 1),
            (1, 1),
        ] {
            let (xx, yy) = (x as i64 + dx, y as i64 + dy);
            if xx < 0 || yy < 0 || xx >= w as i64 || yy >= h as i64 {
                continue;
            }
            let m = map[yy as usize * w + xx as usize];
            if m.is_finite() {
                v[n] = m;
                n += 1;
            }
        }
        if n < MIN_NEIGHBOURS {
            return None;
        }
        let v = &mut v[..n];
        v.sort_unstable_by(f32::total_cmp);
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        let code = median.round();
        if !(0.0..layout.extent(axis) as f32).contains(&code) {
            return None;
        }
        let code = code as u32;
        let differ = (layout.gray(axis, code) ^ own.gray) & !own.uncertain;
        (differ.count_ones() <= 1).then_some(code as i32)
    }
}
