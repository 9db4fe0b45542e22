//! Gray-code captures: the projector casts each pattern of a
//! [`GrayCodeLayout`] (its own definition, `is_lit`), blurred and with its
//! black level; the camera sees it through supersampled rays.
//!
//! A Gray-code pattern (and the white and black frames) is separable: the
//! emitted image is `A(u) · B(v)` with one factor the stripes and the other
//! the projector's extent. A Gaussian blur of a separable image is the
//! product of the 1-D blurs, so each frame needs only two 1-D profiles,
//! tabulated once per frame and looked up per ray.

use genscan_acquire::{Axis, FrameRole, GrayCodeLayout};
use rayon::prelude::*;

use super::{ambient_and_lamp, trace_samples};
use crate::sensor::Sensor;
use crate::world::{ProjectorLight, World};
use crate::DatasetError;

/// Error function (Abramowitz & Stegun 7.1.26, |error| < 1.5e-7).
fn erf(x: f64) -> f64 {
    let s = x.signum();
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let y = 1.0
        - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t
            + 0.254_829_592)
            * t
            * (-x * x).exp();
    s * y
}

/// Standard normal CDF.
fn phi(x: f64) -> f64 {
    0.5 * (1.0 + erf(x / std::f64::consts::SQRT_2))
}

/// The emitted light along one projector axis at a continuous coordinate
/// (pixel centres at integers; pixel i covers i − ½ .. i + ½).
#[derive(Debug, Clone)]
pub enum PatternProfile {
    /// No blur: the value of the pixel containing the coordinate.
    Sharp(Vec<f32>),
    /// Blurred: samples every `1/oversample` pixel from `start`, linearly
    /// interpolated.
    Table {
        start: f64,
        oversample: f64,
        values: Vec<f32>,
    },
}

impl PatternProfile {
    /// The profile of per-pixel emissions `e` under a Gaussian blur of σ
    /// pixels (zero outside the projector).
    pub fn new(e: &[f32], sigma: f64) -> Self {
        if sigma <= 1e-6 {
            return Self::Sharp(e.to_vec());
        }
        let oversample = 16.0;
        let reach = (4.0 * sigma).ceil() + 1.0;
        let start = -0.5 - reach;
        let n = ((e.len() as f64 + 2.0 * reach) * oversample).ceil() as usize + 2;
        let values = (0..n)
            .map(|k| {
                let x = start + k as f64 / oversample;
                let i0 = ((x - reach).floor().max(0.0)) as usize;
                let i1 = ((x + reach).ceil().max(0.0) as usize).min(e.len());
                let mut acc = 0.0;
                for (i, &ei) in e.iter().enumerate().take(i1).skip(i0) {
                    if ei != 0.0 {
                        let a = phi((x - (i as f64 - 0.5)) / sigma);
                        let b = phi((x - (i as f64 + 0.5)) / sigma);
                        acc += ei as f64 * (a - b);
                    }
                }
                acc as f32
            })
            .collect();
        Self::Table {
            start,
            oversample,
            values,
        }
    }

    pub fn eval(&self, x: f32) -> f32 {
        match self {
            Self::Sharp(e) => {
                let i = (x + 0.5).floor();
                if i < 0.0 || i >= e.len() as f32 {
                    0.0
                } else {
                    e[i as usize]
                }
            }
            Self::Table {
                start,
                oversample,
                values,
            } => {
                let f = (x as f64 - start) * oversample;
                if f < 0.0 {
                    return 0.0;
                }
                let i = f.floor() as usize;
                if i + 1 >= values.len() {
                    return 0.0;
                }
                let a = (f - i as f64) as f32;
                values[i] * (1.0 - a) + values[i + 1] * a
            }
        }
    }
}

/// The two profiles of one frame: emitted light `a(u) · b(v)`.
pub fn frame_profiles(
    p: &ProjectorLight,
    layout: &GrayCodeLayout,
    role: FrameRole,
) -> (PatternProfile, PatternProfile) {
    let (w, h) = (p.model.width, p.model.height);
    // Pixel value → emission: black + (1 − black)·value^γ (value 0 or 1 here).
    let emit = |lit: bool| {
        let v: f64 = if lit { 1.0 } else { 0.0 };
        (p.black_level + (1.0 - p.black_level) * v.powf(p.gamma)) as f32
    };
    let inside = |n: u32| vec![1f32; n as usize];
    let (a, b) = match role {
        FrameRole::White => (vec![emit(true); w as usize], inside(h)),
        FrameRole::Black => (vec![emit(false); w as usize], inside(h)),
        FrameRole::Pattern { axis, .. } => match axis {
            Axis::Column => (
                (0..w).map(|x| emit(layout.is_lit(role, x, 0))).collect(),
                inside(h),
            ),
            Axis::Row => (
                inside(w),
                (0..h).map(|y| emit(layout.is_lit(role, 0, y))).collect(),
            ),
        },
    };
    (
        PatternProfile::new(&a, p.blur),
        PatternProfile::new(&b, p.blur),
    )
}

/// What the cache keeps per ray: projector coordinates (NaN when the
/// projector cannot light the point), the projector's irradiance factor
/// times albedo, and the radiance from ambient light and the lamp.
#[derive(Debug, Clone, Copy, Default)]
struct GcSample {
    u: f32,
    v: f32,
    k: f32,
    fixed: f32,
}

/// Renders every frame of `layout` in capture order, handing each
/// (index, role, stored values) to `sink` before the next is made.
pub fn render_graycode<F>(
    world: &World,
    sensor: &Sensor,
    supersampling: u32,
    layout: &GrayCodeLayout,
    mut sink: F,
) -> Result<(), DatasetError>
where
    F: FnMut(usize, FrameRole, Vec<u16>) -> Result<(), DatasetError>,
{
    let p = world.projector.as_ref().ok_or(DatasetError::Missing {
        renderer: "Gray-code",
        what: "a [projector]",
    })?;
    layout.validate()?;
    if layout.projector_width != p.model.width || layout.projector_height != p.model.height {
        return Err(DatasetError::invalid(
            "projector.size",
            format!(
                "{}x{} differs from the layout's {}x{}",
                p.model.width, p.model.height, layout.projector_width, layout.projector_height
            ),
        ));
    }
    let bg = world.background as f32;
    let samples = trace_samples(world, supersampling, sensor.seed, |hit| match hit {
        None => GcSample {
            u: f32::NAN,
            v: f32::NAN,
            k: 0.0,
            fixed: bg,
        },
        Some(h) => {
            let mut scratch = Vec::new();
            let fixed = ambient_and_lamp(world, h, &mut scratch) as f32;
            match world.projector_light(&h.point, &h.normal, false) {
                Some((px, k)) => GcSample {
                    u: px[0] as f32,
                    v: px[1] as f32,
                    k: (k * h.albedo) as f32,
                    fixed,
                },
                None => GcSample {
                    u: f32::NAN,
                    v: f32::NAN,
                    k: 0.0,
                    fixed,
                },
            }
        }
    });
    let s = (supersampling * supersampling) as usize;
    let w = world.camera.width as usize;
    let inv_s = 1.0 / s as f32;
    for (index, role) in layout.frames().into_iter().enumerate() {
        let (pa, pb) = frame_profiles(p, layout, role);
        let mut radiance = vec![0f32; samples.len() / s];
        radiance
            .par_chunks_mut(w)
            .zip(samples.par_chunks(w * s))
            .for_each(|(row, src)| {
                for (o, px) in row.iter_mut().zip(src.chunks_exact(s)) {
                    let mut acc = 0f32;
                    for smp in px {
                        acc += smp.fixed;
                        if smp.k > 0.0 {
                            acc += smp.k * pa.eval(smp.u) * pb.eval(smp.v);
                        }
                    }
                    *o = acc * inv_s;
                }
            });
        let values = sensor.expose(&mut radiance, index as u64);
        sink(index, role, values)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blurred_profile_integrates_the_pattern() {
        let e = vec![0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
        let p = PatternProfile::new(&e, 0.7);
        // Mid-run: 2Φ(1.5/0.7) − 1 = 0.96788; at the edge (x = 1.5): ½; far outside: 0.
        assert!((p.eval(3.0) - 0.96788).abs() < 1e-3, "{}", p.eval(3.0));
        assert!((p.eval(1.5) - 0.5).abs() < 1e-3);
        assert!(p.eval(7.5) < 1e-4 && p.eval(-30.0) == 0.0);
        let sharp = PatternProfile::new(&e, 0.0);
        assert_eq!(sharp.eval(1.49), 0.0);
        assert_eq!(sharp.eval(1.51), 1.0);
        assert!((erf(0.5) - 0.520_499_877_8).abs() < 2e-7);
    }
}
