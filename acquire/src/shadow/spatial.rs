//! Spatio-temporal sub-frame timing of a pixel's shadow crossing.
//!
//! A pixel crossed between frames k−1 and k lies between the edge's
//! positions in those frames; along the image axis closer to the edge
//! normal, the edge is at offset `a` from the pixel in frame k−1 and at `b`
//! of the other sign in frame k. For an edge moving uniformly the offset is
//! a line in time, and the pixel was crossed where it is zero — with two
//! frames at fraction `−a / (b − a)` of the interval. The edge's offset in
//! the frame before (k−2) and after (k+1), where seen on the expected side,
//! join a weighted line fit: four positions symmetric about the crossing
//! halve the timing noise of two (Bouguet & Perona 1998 time the pixel
//! from the spatial edge in the same way, §2.2–2.3, with two frames).
//!
//! Every position comes from the same sub-pixel ramp fit as the
//! reference-region lines (`edges::locate_fit`), so times and shadow planes
//! share one edge estimator and its biases cancel; a fast shadow whose
//! temporal ramp is shorter than a frame is still timed to a fraction of
//! one. The fit also predicts the time's noise: per unit σ of a normalised
//! sample, each position's σ is its ramp fit's gain, and the line's
//! covariance carries them to the zero.

use super::edges::locate_fit;

/// A timed crossing: the fraction of the interval from the last frame
/// before the crossing, and the noise gain (frames per unit σ of a
/// normalised sample) of that fraction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Timing {
    pub fraction: f32,
    pub gain: f32,
}

/// The frames around crossings and the pixels' levels.
pub(crate) struct Spatial<'a> {
    /// Consecutive frames, oldest first.
    pub frames: &'a [&'a [f32]],
    /// Index in `frames` of the last frame before the crossing (the next
    /// one is the first after it).
    pub before: usize,
    pub imin: &'a [f32],
    pub imax: &'a [f32],
    pub w: usize,
    pub h: usize,
    pub thr: f32,
    /// How far (pixels) to look for the edge on each side of the pixel.
    pub radius: usize,
    pub half_window: usize,
    /// Whether the frames beyond the two around the crossing join the fit.
    pub wide: bool,
}

/// An edge offset seen in one frame: time (frames from the last frame
/// before the crossing), offset (pixels), noise gain (pixels per unit σ).
type Seen = (f64, f64, f64);

/// Farthest a position may lie from the line through them all (pixels):
/// beyond, it belongs to another edge or the motion is not uniform there.
const CONSISTENT_PX: f64 = 0.75;

impl Spatial<'_> {
    fn q(&self, data: &[f32], x: i64, y: i64) -> f32 {
        if x < 0 || y < 0 || x >= self.w as i64 || y >= self.h as i64 {
            return f32::NAN;
        }
        let i = y as usize * self.w + x as usize;
        let c = self.imax[i] - self.imin[i];
        if c < self.thr {
            f32::NAN
        } else {
            (data[i] - self.imin[i]) / c - 0.5
        }
    }

    /// When and how precisely pixel (x, y) was crossed; `sign` +1 for the
    /// entering edge (lit → dark), −1 leaving.
    pub fn timing(&self, x: usize, y: usize, sign: f32) -> Option<Timing> {
        let (x, y) = (x as i64, y as i64);
        let (prev, cur) = (self.frames[self.before], *self.frames.get(self.before + 1)?);
        let g = |dx: i64, dy: i64| {
            let mut s = 0.0f32;
            for d in [prev, cur] {
                let v = (self.q(d, x + dx, y + dy) - self.q(d, x - dx, y - dy)).abs();
                if v.is_finite() {
                    s += v;
                }
            }
            s
        };
        let (dx, dy) = if g(1, 0) >= g(0, 1) { (1, 0) } else { (0, 1) };
        let r = self.radius as i64;
        let profile = |data: &[f32]| -> Vec<f32> {
            (-r..=r)
                .map(|j| sign * self.q(data, x + j * dx, y + j * dy))
                .collect()
        };
        let (a, ga) = self.nearest_change(&profile(prev), true, 0)?;
        let (b, gb) = self.nearest_change(&profile(cur), false, 0)?;
        if a * b >= 0.0 {
            return None;
        }
        let mut seen: Vec<Seen> = vec![(0.0, a, ga), (1.0, b, gb)];
        // The edge one frame earlier lies farther out on a's side, one frame
        // later farther out on b's side.
        if self.wide && self.before > 0 {
            let p = profile(self.frames[self.before - 1]);
            if let Some((o, go)) = self.nearest_change(&p, true, a.signum() as i8) {
                seen.push((-1.0, o, go));
            }
        }
        if let Some(&f) = self.frames.get(self.before + 2).filter(|_| self.wide) {
            if let Some((o, go)) = self.nearest_change(&profile(f), false, b.signum() as i8) {
                seen.push((2.0, o, go));
            }
        }
        if seen.len() > 2 {
            if let Some(t) = zero_of_line(&seen, true) {
                return Some(t);
            }
        }
        zero_of_line(&seen[..2], false)
    }

    /// Offset from the profile's centre of the nearest sign change, and its
    /// noise gain: from a positive centre to a negative neighbour
    /// (`from_positive`) or the reverse. `side` 0 looks both ways (`None`
    /// when the nearest changes on both sides tie), ±1 only that way.
    /// `None` also when the centre has the wrong sign or an invalid pixel
    /// intervenes.
    fn nearest_change(&self, p: &[f32], from_positive: bool, side: i8) -> Option<(f64, f64)> {
        let c = self.radius;
        let inside = |v: f32| if from_positive { v > 0.0 } else { v <= 0.0 };
        if !(p[c].is_finite() && inside(p[c])) {
            return None;
        }
        let (mut left, mut right) = (side <= 0, side >= 0);
        let at = |i: usize| {
            let (o, g) = locate_fit(p, i, self.half_window);
            (o - c as f64, g)
        };
        for i in 1..=c {
            let (l, r) = (p[c - i], p[c + i]);
            left &= l.is_finite();
            right &= r.is_finite();
            let hit_l = left && !inside(l);
            let hit_r = right && !inside(r);
            match (hit_l, hit_r) {
                (true, true) => return None,
                (true, false) => return Some(at(c - i)),
                (false, true) => return Some(at(c + i - 1)),
                _ => {}
            }
            if !left && !right {
                return None;
            }
        }
        None
    }
}

/// The zero in [0, 1] of the weighted least-squares line through the seen
/// offsets, with its noise gain. With `check`, `None` when a position lies
/// off the line (see [`CONSISTENT_PX`]) or the line runs the wrong way.
fn zero_of_line(seen: &[Seen], check: bool) -> Option<Timing> {
    // Weights 1/gain², with a floor on the gain so one very steep ramp
    // cannot take all the weight.
    let wt = |g: f64| 1.0 / g.max(0.05).powi(2);
    let (mut sw, mut st, mut so) = (0.0, 0.0, 0.0);
    for &(t, o, g) in seen {
        let w = wt(g);
        sw += w;
        st += w * t;
        so += w * o;
    }
    let (tm, om) = (st / sw, so / sw);
    let (mut stt, mut sto) = (0.0, 0.0);
    for &(t, o, g) in seen {
        let w = wt(g);
        stt += w * (t - tm) * (t - tm);
        sto += w * (t - tm) * (o - om);
    }
    if stt <= 0.0 {
        return None;
    }
    let v = sto / stt;
    // Offsets run from a (frame before) to b (frame after): the line must
    // too, and fast enough to cross within reach.
    let (a, b) = (seen[0].1, seen[1].1);
    if v * (b - a) <= 0.0 || v.abs() < 1e-6 {
        return None;
    }
    if check {
        for &(t, o, _) in seen {
            if (om + v * (t - tm) - o).abs() > CONSISTENT_PX {
                return None;
            }
        }
    }
    let z = tm - om / v;
    let z = z.clamp(0.0, 1.0);
    let gain = (1.0 / sw + (z - tm).powi(2) / stt).sqrt() / v.abs();
    Some(Timing {
        fraction: z as f32,
        gain: gain as f32,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_positions_give_the_classic_fraction() {
        let t = zero_of_line(&[(0.0, -1.0, 0.2), (1.0, 3.0, 0.2)], false).unwrap();
        assert!((t.fraction - 0.25).abs() < 1e-6);
        // Four positions on the line: same zero, smaller gain.
        let four = [
            (0.0, -1.0, 0.2),
            (1.0, 3.0, 0.2),
            (-1.0, -5.0, 0.2),
            (2.0, 7.0, 0.2),
        ];
        let t4 = zero_of_line(&four, true).unwrap();
        assert!((t4.fraction - 0.25).abs() < 1e-6);
        assert!(t4.gain < 0.75 * t.gain, "{} vs {}", t4.gain, t.gain);
        // A position of another edge is refused.
        let mut off = four;
        off[3].1 = 2.0;
        assert!(zero_of_line(&off, true).is_none());
    }

    /// A band with a ramp `ramp` px wide moving at `speed` px per frame,
    /// hash noise of σ `sd`: the decoded times against the truth, and
    /// their predicted deviations.
    fn band_errors(ramp: f64, speed: f64, sd: f32) -> (f64, f64) {
        use crate::shadow::ShadowDecoder;
        use crate::Frame;
        let (w, h, n) = (120u32, 16u32, 60usize);
        let frame = |k: usize| {
            let front = -10.0 + speed * k as f64;
            let data = (0..w * h)
                .map(|i| {
                    let x = (i % w) as f64;
                    // Linear ramps `ramp` px wide at both edges of a band
                    // 30 px wide.
                    let a = ((front - x) / ramp + 0.5).clamp(0.0, 1.0)
                        * ((x - front + 30.0) / ramp + 0.5).clamp(0.0, 1.0);
                    let z = hash(i as u64, k as u64);
                    (0.8 - 0.6 * a) as f32 + sd * z
                })
                .collect();
            Ok(Frame {
                width: w,
                height: h,
                bit_depth: 8,
                data,
            })
        };
        let out = ShadowDecoder {
            second_dip: None,
            ..Default::default()
        }
        .decode(n, frame, &[], &|p| Some(p))
        .unwrap();
        let t = &out.times;
        let (mut se, mut ss, mut m) = (0.0, 0.0, 0usize);
        for y in 0..h {
            for x in 10..w - 10 {
                let i = (y * w + x) as usize;
                let truth = (x as f64 + 10.0) / speed;
                if truth < 3.0 || truth > n as f64 - 4.0 || !t.t_enter[i].is_finite() {
                    continue;
                }
                se += (t.t_enter[i] as f64 - truth).powi(2);
                ss += (t.sigma_enter[i] as f64).powi(2);
                m += 1;
            }
        }
        assert!(m > 500, "{m} pixels");
        ((se / m as f64).sqrt(), (ss / m as f64).sqrt())
    }

    /// Approximately normal hash noise (sum of three uniforms, σ 1).
    fn hash(i: u64, k: u64) -> f32 {
        let u = |j: u64| {
            let mut z = (i * 3 + j).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                ^ k.wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z ^= z >> 31;
            z = z.wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 29;
            (z >> 11) as f32 / (1u64 << 53) as f32 * 2.0 - 1.0
        };
        u(0) + u(1) + u(2)
    }

    #[test]
    fn predicted_deviation_matches_the_timing_error() {
        for (ramp, speed) in [(3.0, 2.0), (6.0, 4.0)] {
            let (err, pred) = band_errors(ramp, speed, 0.02);
            eprintln!("ramp {ramp} px, {speed} px/frame: RMS {err:.4} frames, predicted {pred:.4}");
            assert!(err < 0.05, "timing RMS {err}");
            assert!(pred > 0.5 * err && pred < 2.0 * err, "{pred} vs {err}");
        }
    }

    /// The same edge seen by a camera of twice the resolution (ramp and
    /// motion twice as many pixels), with the same noise per pixel: the
    /// ramp fit draws on twice the samples, so the time is more precise.
    #[test]
    fn finer_sampling_of_the_same_edge_times_it_better() {
        let (coarse, _) = band_errors(3.0, 2.0, 0.02);
        let (fine, _) = band_errors(6.0, 4.0, 0.02);
        assert!(fine < coarse, "fine {fine:.4} vs coarse {coarse:.4} frames");
    }
}
