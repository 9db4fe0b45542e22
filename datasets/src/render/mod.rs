//! Rendering: supersampled camera rays, the lights, ground truth.
//!
//! Each renderer first traces the (static) geometry once — n×n stratified
//! rays per pixel, each with its surface point, albedo and light factors —
//! and then produces frames one at a time from that cache, handing each to a
//! sink (which writes it) before the next is made: memory is bounded by the
//! image size, never the frame count.

pub mod graycode;
pub mod shadow;
pub mod still;

use nalgebra::Point3;
use rayon::prelude::*;

use crate::sensor::subpixel_offsets;
use crate::truth::Truth;
use crate::world::{SurfaceHit, World};

pub use graycode::{render_graycode, PatternProfile};
pub use shadow::{render_shadow, StickSweep};
pub use still::render_still;

/// Traces the n×n stratified rays of every pixel (row-major, n² per pixel)
/// and maps each hit with `f` (`None` where the ray hits nothing or the
/// distortion does not invert). Jitter is seeded per pixel.
pub fn trace_samples<T, F>(world: &World, n: u32, seed: u64, f: F) -> Vec<T>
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
            let pixel = (y * w + x) as u64;
            subpixel_offsets(n, seed, pixel, &mut offs);
            for (k, o) in offs.iter().enumerate() {
                let hit = world
                    .camera_ray(x as f64 + o[0], y as f64 + o[1])
                    .and_then(|r| world.intersect(&r, f64::INFINITY));
                row[x * s + k] = f(hit.as_ref());
            }
        }
    });
    out
}

/// Ground truth at pixel centres: 3-D point (camera frame), depth, object id,
/// albedo, and — when the world has a projector — the true projector
/// coordinates of points it lights (facing it, unoccluded, inside its image);
/// when `sweep` is given, the shadow times of the lamp centre's shadow.
pub fn compute_truth(world: &World, sweep: Option<&StickSweep>) -> Truth {
    let (w, h) = (world.camera.width, world.camera.height);
    let mut t = Truth::empty(w, h);
    let wu = w as usize;
    let rows: Vec<Vec<[f32; 10]>> = (0..h as usize)
        .into_par_iter()
        .map(|y| {
            (0..wu)
                .map(|x| {
                    let mut v = [f32::NAN; 10];
                    v[8] = 0.0;
                    let Some(ray) = world.camera_ray(x as f64, y as f64) else {
                        return v;
                    };
                    let Some(hit) = world.intersect(&ray, f64::INFINITY) else {
                        return v;
                    };
                    let pc = world.cam_pose.apply(&hit.point);
                    v[0] = pc.x as f32;
                    v[1] = pc.y as f32;
                    v[2] = pc.z as f32;
                    v[3] = pc.z as f32;
                    if let Some((px, _)) = world.projector_light(&hit.point, &hit.normal, true) {
                        v[4] = px[0] as f32;
                        v[5] = px[1] as f32;
                    }
                    if let Some(s) = sweep {
                        if let Some((a, b)) = s.truth_times(world, &hit) {
                            v[6] = a as f32;
                            v[7] = b as f32;
                        }
                    }
                    v[8] = world.objects[hit.object].id as f32;
                    v[9] = hit.albedo as f32;
                    v
                })
                .collect()
        })
        .collect();
    for (y, row) in rows.iter().enumerate() {
        for (x, v) in row.iter().enumerate() {
            let i = y * wu + x;
            t.x[i] = v[0];
            t.y[i] = v[1];
            t.z[i] = v[2];
            t.depth[i] = v[3];
            t.proj_col[i] = v[4];
            t.proj_row[i] = v[5];
            t.shadow_enter[i] = v[6];
            t.shadow_leave[i] = v[7];
            t.object_id[i] = v[8];
            t.albedo[i] = v[9];
        }
    }
    t
}

/// Radiance of a surface point under ambient light and the lamp (area
/// sampled), without projector or stick.
pub fn ambient_and_lamp(world: &World, hit: &SurfaceHit, scratch: &mut Vec<Point3<f64>>) -> f64 {
    let mut e = world.ambient;
    if let Some((k, mask)) = world.lamp_light(&hit.point, &hit.normal, scratch) {
        let n = scratch.len().max(1);
        e += k * mask.count_ones() as f64 / n as f64;
    }
    hit.albedo * e
}
