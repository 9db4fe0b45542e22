//! Shadow sweeps (Bouguet & Perona): a lamp, a thin stick moved at constant
//! speed, its shadow crossing the desk (and wall) and the objects.
//!
//! For a lamp point L and a surface point X, the stick shadows X while the
//! line L→X passes within the stick's radius ρ of its axis. With the axis
//! direction û fixed and its centre moving as C(t) = C₀ + t·v, the signed
//! distance between the two lines is
//!
//!   d(t) = m̂ · (C(t) − L),   m̂ = (X − L) × û / |(X − L) × û|,
//!
//! linear in t. So each lamp point shadows X during one exact interval
//! [t₋, t₊] where |d| < ρ, and a frame exposed over [i − e/2, i + e/2]
//! receives the lamp point's light for the exposure minus the overlap: the
//! motion blur is integrated exactly, not sampled. A stick that also turns
//! (û(t) rotating uniformly) makes d(t) slightly non-linear; the interval's
//! ends are then found by Newton's method from the linear solution.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use crate::scene::StickSpec;
use crate::sensor::{subpixel_offsets, Sensor};
use crate::world::{SurfaceHit, World};
use crate::DatasetError;

/// The stick's motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StickSweep {
    /// Unit axis direction at t = 0.
    pub axis: Vector3<f64>,
    /// Unit rotation axis and total angle of the stick's turning (zero for
    /// a stick kept parallel to itself). The angle grows as (t / T)², T the
    /// last frame's time: a steadily increasing tilt. (A uniform turn with
    /// the uniform translation would make every position of the axis pass,
    /// to first order, through one point, and the shadow planes would all
    /// share the line through the lamp and that point.)
    pub turn_axis: Vector3<f64>,
    pub turn_angle: f64,
    /// Axis centre at t = 0 (world).
    pub start: Point3<f64>,
    /// Displacement per frame.
    pub velocity: Vector3<f64>,
    /// Relative amplitude of the speed's variation (see
    /// `StickSpec::speed_variation`).
    pub speed_variation: f64,
    pub radius: f64,
    pub half_length: f64,
    pub frames: u32,
    /// Exposure as a fraction of the frame period.
    pub exposure: f64,
}

impl StickSweep {
    pub fn from_spec(s: &StickSpec) -> Self {
        let start = Point3::from(s.start);
        let end = Point3::from(s.end);
        let axis = Vector3::from(s.direction).normalize();
        let (turn_axis, turn_angle) = match s.end_direction {
            Some(e) => {
                let e = Vector3::from(e).normalize();
                let k = axis.cross(&e);
                let sin = k.norm();
                if sin < 1e-12 {
                    (Vector3::z(), 0.0)
                } else {
                    (k / sin, sin.atan2(axis.dot(&e)))
                }
            }
            None => (Vector3::z(), 0.0),
        };
        Self {
            axis,
            turn_axis,
            turn_angle,
            start,
            velocity: (end - start) / (s.frames.max(2) - 1) as f64,
            speed_variation: s.speed_variation,
            radius: s.radius,
            half_length: s.length / 2.0,
            frames: s.frames,
            exposure: s.exposure,
        }
    }

    /// The axis centre at time t (frame units).
    pub fn centre(&self, t: f64) -> Point3<f64> {
        self.start + self.velocity * self.progress(t)
    }

    /// How far along its path (in frames of the mean speed) the stick is at
    /// time t: t itself for a uniform sweep, else the integral of the
    /// varying speed `1 + a · cos(2π t / P)`, P a third of the sweep.
    fn progress(&self, t: f64) -> f64 {
        if self.speed_variation == 0.0 {
            return t;
        }
        let period = (self.frames.max(2) - 1) as f64 / 3.0;
        let w = 2.0 * std::f64::consts::PI / period;
        t + self.speed_variation * (w * t).sin() / w
    }

    /// Whether the axis distance to a line is non-linear in time (a turning
    /// stick or an uneven sweep): interval ends then need Newton steps.
    fn nonlinear(&self) -> bool {
        self.turn_angle != 0.0 || self.speed_variation != 0.0
    }

    /// The unit axis direction at time t.
    pub fn axis_at(&self, t: f64) -> Vector3<f64> {
        if self.turn_angle == 0.0 {
            return self.axis;
        }
        let f = t / (self.frames.max(2) - 1) as f64;
        nalgebra::Rotation3::from_axis_angle(
            &nalgebra::Unit::new_unchecked(self.turn_axis),
            self.turn_angle * f * f,
        ) * self.axis
    }

    /// Signed distance at time t between the line through `l` along `rh`
    /// and the stick's axis (`None` when they are parallel).
    fn line_distance(&self, l: &Point3<f64>, rh: &Vector3<f64>, t: f64) -> Option<f64> {
        let m = rh.cross(&self.axis_at(t));
        let mn = m.norm();
        (mn >= 1e-9).then(|| m.dot(&(self.centre(t) - l)) / mn)
    }

    /// The time at which the line distance reaches `target`, by Newton's
    /// method from `t0` (exact in one step for a stick that does not turn).
    fn solve(&self, l: &Point3<f64>, rh: &Vector3<f64>, target: f64, t0: f64) -> Option<f64> {
        let mut t = t0;
        for _ in 0..8 {
            let d = self.line_distance(l, rh, t)? - target;
            if d.abs() < 1e-9 {
                return Some(t);
            }
            let h = 1e-3;
            let slope =
                (self.line_distance(l, rh, t + h)? - self.line_distance(l, rh, t - h)?) / (2.0 * h);
            if slope.abs() < 1e-12 {
                return None;
            }
            t -= d / slope;
        }
        let d = self.line_distance(l, rh, t)? - target;
        (d.abs() < 1e-6).then_some(t)
    }

    /// The interval of t during which the stick hides lamp point `l` from
    /// surface point `x`, and the time the axis crosses the line (d = 0);
    /// `None` when the line never meets the stick (parallel, passing beyond
    /// its ends, or with the stick not between the lamp and the point).
    pub fn interval(&self, x: &Point3<f64>, l: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let r = x - l;
        let len = r.norm();
        let rh = r / len;
        let m = rh.cross(&self.axis);
        let mn = m.norm();
        if mn < 1e-9 {
            return None;
        }
        let m = m / mn;
        let d0 = m.dot(&(self.start - l));
        let d1 = m.dot(&self.velocity);
        if d1.abs() < 1e-12 {
            return None;
        }
        let mut tc = -d0 / d1;
        let (mut ta, mut tb) = ((self.radius - d0) / d1, (-self.radius - d0) / d1);
        if self.nonlinear() {
            tc = self.solve(l, &rh, 0.0, tc)?;
            ta = self.solve(l, &rh, self.radius, ta)?;
            tb = self.solve(l, &rh, -self.radius, tb)?;
        }
        let axis = self.axis_at(tc);
        // Where the two lines meet at tc: L + s·r̂ = C(tc) + w·û.
        let dvec = self.centre(tc) - l;
        let c = rh.dot(&axis);
        let (a, b) = (rh.dot(&dvec), axis.dot(&dvec));
        let den = 1.0 - c * c;
        let s = (a - c * b) / den;
        let w = (c * a - b) / den;
        if !(s > self.radius && s < len - self.radius) || w.abs() > self.half_length {
            return None;
        }
        Some((ta.min(tb), ta.max(tb), tc))
    }

    /// The true entering and leaving times at a surface point for the lamp
    /// centre, if the point is lit by the lamp centre and the shadow passes
    /// it within the sweep (frames 0 … n − 1).
    pub fn truth_times(&self, world: &World, hit: &SurfaceHit) -> Option<(f64, f64)> {
        let lamp = world.lamp.as_ref()?;
        let l = lamp.position;
        if hit.normal.dot(&(l - hit.point)) <= 0.0 || world.occluded(&hit.point, &hit.normal, &l) {
            return None;
        }
        let (a, b, _) = self.interval(&hit.point, &l)?;
        let last = self.frames as f64 - 1.0;
        (a >= 0.0 && b <= last).then_some((a, b))
    }
}

/// Per ray: surface point, radiance without the lamp, lamp radiance per
/// disc sample, which disc samples are unoccluded.
#[derive(Debug, Clone, Copy, Default)]
struct ShadowSample {
    x: [f32; 3],
    fixed: f32,
    lamp: f32,
    mask: u32,
}

/// The light fraction of an exposure window [lo, hi] outside the shadow
/// interval [a, b].
fn lit_fraction(a: f64, b: f64, lo: f64, hi: f64) -> f64 {
    let overlap = (b.min(hi) - a.max(lo)).max(0.0);
    1.0 - overlap / (hi - lo)
}

/// Like [`super::trace_samples`] (stratified jittered rays, `n × n` per
/// pixel), but with each pixel's offsets shifted so their mean is the pixel
/// centre. A pixel integrates the light over its whole square, whose
/// centroid is the centre; four jittered rays whose centroid strays by
/// ~0.07 px would move every pixel's apparent shadow crossing by as much —
/// a rendering error, not a property of the scene — and the truth (taken
/// at pixel centres) would not describe the frames. Centred, a shadow edge
/// crosses the pixel's samples on average when it crosses the centre.
fn trace_centred<T, F>(world: &World, n: u32, seed: u64, f: F) -> Vec<T>
where
    T: Send + Sync + Copy + Default,
    F: Fn(Option<&SurfaceHit>) -> T + Sync,
{
    let (w, h) = (world.camera.width as usize, world.camera.height as usize);
    let s = (n * n) as usize;
    let mut out: Vec<T> = vec![T::default(); w * h * s];
    out.par_chunks_mut(w * s).enumerate().for_each(|(y, row)| {
        let mut offs = Vec::with_capacity(s);
        for x in 0..w {
            subpixel_offsets(n, seed, (y * w + x) as u64, &mut offs);
            let m = offs
                .iter()
                .fold([0.0, 0.0], |a, o| [a[0] + o[0], a[1] + o[1]]);
            let m = [m[0] / s as f64, m[1] / s as f64];
            for (k, o) in offs.iter().enumerate() {
                let hit = world
                    .camera_ray(x as f64 + o[0] - m[0], y as f64 + o[1] - m[1])
                    .and_then(|r| world.intersect(&r, f64::INFINITY));
                row[x * s + k] = f(hit.as_ref());
            }
        }
    });
    out
}

/// Renders the sweep's frames in order, handing each (index, values) to
/// `sink` before the next is made.
pub fn render_shadow<F>(
    world: &World,
    sensor: &Sensor,
    supersampling: u32,
    sweep: &StickSweep,
    mut sink: F,
) -> Result<(), DatasetError>
where
    F: FnMut(usize, Vec<u16>) -> Result<(), DatasetError>,
{
    let lamp = world.lamp.as_ref().ok_or(DatasetError::Missing {
        renderer: "shadow",
        what: "a [lamp]",
    })?;
    let bg = world.background as f32;
    let samples = trace_centred(world, supersampling, sensor.seed, |hit| match hit {
        None => ShadowSample {
            x: [f32::NAN; 3],
            fixed: bg,
            lamp: 0.0,
            mask: 0,
        },
        Some(h) => {
            let mut scratch = Vec::new();
            let fixed = (h.albedo * world.ambient) as f32;
            let (lamp_k, mask) = match world.lamp_light(&h.point, &h.normal, &mut scratch) {
                Some((k, m)) => (h.albedo * k / scratch.len().max(1) as f64, m),
                None => (0.0, 0),
            };
            ShadowSample {
                x: [h.point.x as f32, h.point.y as f32, h.point.z as f32],
                fixed,
                lamp: lamp_k as f32,
                mask,
            }
        }
    });
    let s = (supersampling * supersampling) as usize;
    let w = world.camera.width as usize;
    let n_pix = samples.len() / s;
    // Per pixel: the unshadowed radiance and the time window in which any of
    // its rays is shadowed by any lamp point (empty when never).
    let window: Vec<(f32, f32, f32)> = samples
        .par_chunks(s)
        .map(|px| {
            let mut lit = 0.0f64;
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            let mut pts = Vec::new();
            for smp in px {
                lit += smp.fixed as f64 + smp.lamp as f64 * smp.mask.count_ones() as f64;
                if smp.mask == 0 {
                    continue;
                }
                let x = Point3::new(smp.x[0] as f64, smp.x[1] as f64, smp.x[2] as f64);
                lamp.disc_samples(&x, &lamp.pattern, &mut pts);
                for (k, l) in pts.iter().enumerate() {
                    if smp.mask & (1 << k) != 0 {
                        if let Some((a, b, _)) = sweep.interval(&x, l) {
                            lo = lo.min(a);
                            hi = hi.max(b);
                        }
                    }
                }
            }
            ((lit / s as f64) as f32, lo as f32, hi as f32)
        })
        .collect();
    // Frames are made in blocks: a pixel's shadow intervals are computed once
    // per block and spread over its frames (a shadow spans several frames),
    // and each block's frames are handed on before the next block is made,
    // so memory is bounded by the block size, not the frame count.
    const BLOCK: usize = 16;
    let half = sweep.exposure / 2.0;
    let n = sweep.frames as usize;
    for f0 in (0..n).step_by(BLOCK) {
        let nb = BLOCK.min(n - f0);
        let (block_lo, block_hi) = (f0 as f64 - half, (f0 + nb - 1) as f64 + half);
        // Pixel-major: rad[i·nb + k] is pixel i in frame f0 + k.
        let mut rad = vec![0f32; n_pix * nb];
        rad.par_chunks_mut(w * nb).enumerate().for_each(|(y, row)| {
            let mut pts = Vec::new();
            let mut acc = [0f64; BLOCK];
            for (x, out) in row.chunks_exact_mut(nb).enumerate() {
                let i = y * w + x;
                let (lit, a, b) = window[i];
                if (b as f64) < block_lo || (a as f64) > block_hi {
                    out.fill(lit);
                    continue;
                }
                acc[..nb].fill(0.0);
                for smp in &samples[i * s..(i + 1) * s] {
                    for v in &mut acc[..nb] {
                        *v += smp.fixed as f64;
                    }
                    if smp.mask == 0 {
                        continue;
                    }
                    let xp = Point3::new(smp.x[0] as f64, smp.x[1] as f64, smp.x[2] as f64);
                    lamp.disc_samples(&xp, &lamp.pattern, &mut pts);
                    for (k, l) in pts.iter().enumerate() {
                        if smp.mask & (1 << k) == 0 {
                            continue;
                        }
                        let iv = sweep.interval(&xp, l);
                        for (j, v) in acc[..nb].iter_mut().enumerate() {
                            let t = (f0 + j) as f64;
                            let frac = match iv {
                                Some((a, b, _)) => lit_fraction(a, b, t - half, t + half),
                                None => 1.0,
                            };
                            *v += smp.lamp as f64 * frac;
                        }
                    }
                }
                for (o, v) in out.iter_mut().zip(&acc[..nb]) {
                    *o = (v / s as f64) as f32;
                }
            }
        });
        for k in 0..nb {
            let mut radiance: Vec<f32> = rad.iter().skip(k).step_by(nb).copied().collect();
            let values = sensor.expose(&mut radiance, (f0 + k) as u64);
            sink(f0 + k, values)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lit_fraction_is_the_uncovered_part() {
        assert_eq!(lit_fraction(0.0, 1.0, 2.0, 3.0), 1.0);
        assert_eq!(lit_fraction(0.0, 10.0, 2.0, 3.0), 0.0);
        assert!((lit_fraction(2.5, 10.0, 2.0, 3.0) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn interval_brackets_the_axis_crossing() {
        let sweep = StickSweep {
            axis: Vector3::y(),
            start: Point3::new(-100.0, 0.0, 100.0),
            velocity: Vector3::new(2.0, 0.0, 0.0),
            radius: 2.0,
            half_length: 200.0,
            frames: 100,
            exposure: 1.0,
            turn_axis: Vector3::z(),
            turn_angle: 0.0,
            speed_variation: 0.0,
        };
        let l = Point3::new(0.0, 0.0, 200.0);
        let x = Point3::new(0.0, 10.0, 0.0);
        // Axis at x = 0 (directly between) at t = 50; shadow half-width at the
        // stick is ρ, crossed at 2 mm/frame: ±1 frame.
        let (a, b, c) = sweep.interval(&x, &l).unwrap();
        assert!((c - 50.0).abs() < 1e-9 && (a - 49.0).abs() < 1e-9 && (b - 51.0).abs() < 1e-9);
        // Lamp on the other side of the point from the stick: never.
        assert!(sweep
            .interval(&Point3::new(0.0, 0.0, 150.0), &Point3::new(0.0, 0.0, 140.0))
            .is_none());
    }

    #[test]
    fn a_turning_stick_shadows_where_its_tangent_plane_passes() {
        let spec = StickSpec {
            radius: 3.0,
            length: 300.0,
            direction: [0.2, 0.0, 1.0],
            start: [-100.0, 0.0, 100.0],
            end: [100.0, 0.0, 100.0],
            frames: 101,
            exposure: 0.9,
            end_direction: Some([-0.2, 0.1, 1.0]),
            speed_variation: 0.0,
        };
        let sweep = StickSweep::from_spec(&spec);
        let l = Point3::new(0.0, -50.0, 400.0);
        for x in [Point3::new(5.0, 10.0, 0.0), Point3::new(-40.0, 30.0, -20.0)] {
            let (a, b, c) = sweep.interval(&x, &l).unwrap();
            assert!(a < c && c < b);
            let rh = (x - l).normalize();
            for (t, want) in [(a, 3.0), (b, 3.0), (c, 0.0)] {
                let d = sweep.line_distance(&l, &rh, t).unwrap().abs();
                assert!((d - want).abs() < 1e-6, "{t}: {d}");
            }
        }
        let end = sweep.axis_at(100.0);
        let want = Vector3::new(-0.2, 0.1, 1.0).normalize();
        assert!((end - want).norm() < 1e-12, "{end:?}");
    }
}
