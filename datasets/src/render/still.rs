//! Single photographs under ambient light and the lamp (checkerboard views,
//! pencil shots, previews).

use rayon::prelude::*;

use super::{ambient_and_lamp, trace_samples};
use crate::sensor::Sensor;
use crate::world::World;

/// Renders one frame (stored values) lit by ambient light and the lamp
/// (with its area-sampled soft shadows); `frame` keys the noise.
pub fn render_still(world: &World, sensor: &Sensor, supersampling: u32, frame: u64) -> Vec<u16> {
    let bg = world.background as f32;
    let samples: Vec<f32> = trace_samples(world, supersampling, sensor.seed, |hit| match hit {
        None => bg,
        Some(h) => {
            let mut scratch = Vec::new();
            ambient_and_lamp(world, h, &mut scratch) as f32
        }
    });
    let s = (supersampling * supersampling) as usize;
    let mut radiance: Vec<f32> = samples
        .par_chunks(s)
        .map(|px| px.iter().sum::<f32>() / s as f32)
        .collect();
    sensor.expose(&mut radiance, frame)
}
