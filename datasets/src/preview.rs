//! PNG previews a person looks at: grey frames and false-colour maps.

use std::path::Path;

use crate::sensor::write_rgb_png;
use crate::DatasetError;

/// A perceptually ordered blue → cyan → green → yellow → red ramp.
pub fn colormap(t: f64) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let stops: [[f64; 3]; 5] = [
        [0.19, 0.07, 0.55],
        [0.12, 0.56, 0.85],
        [0.20, 0.80, 0.35],
        [0.98, 0.85, 0.15],
        [0.80, 0.10, 0.10],
    ];
    let f = t * 4.0;
    let i = (f.floor() as usize).min(3);
    let a = f - i as f64;
    let c = |k: usize| ((stops[i][k] * (1.0 - a) + stops[i + 1][k] * a) * 255.0).round() as u8;
    [c(0), c(1), c(2)]
}

/// False-colour image of a map (NaN black), scaled from its 1st to 99th
/// percentile so a few outliers do not wash it out.
pub fn write_false_colour(
    path: &Path,
    width: u32,
    height: u32,
    values: &[f32],
) -> Result<(), DatasetError> {
    let mut finite: Vec<f32> = values.iter().copied().filter(|v| v.is_finite()).collect();
    finite.sort_by(|a, b| a.total_cmp(b));
    let (lo, hi) = if finite.is_empty() {
        (0.0, 1.0)
    } else {
        let q = |p: f64| finite[((finite.len() - 1) as f64 * p).round() as usize] as f64;
        let (a, b) = (q(0.01), q(0.99));
        (a, if b > a { b } else { a + 1.0 })
    };
    let mut rgb = Vec::with_capacity(values.len() * 3);
    for &v in values {
        if v.is_finite() {
            rgb.extend_from_slice(&colormap((v as f64 - lo) / (hi - lo)));
        } else {
            rgb.extend_from_slice(&[0, 0, 0]);
        }
    }
    write_rgb_png(path, width, height, &rgb)
}

/// An 8-bit grey preview of stored frame values of either bit depth.
pub fn write_grey_preview(
    path: &Path,
    width: u32,
    height: u32,
    bit_depth: u8,
    values: &[u16],
) -> Result<(), DatasetError> {
    let shift = if bit_depth == 16 { 8 } else { 0 };
    let rgb: Vec<u8> = values
        .iter()
        .flat_map(|&v| {
            let g = (v >> shift).min(255) as u8;
            [g, g, g]
        })
        .collect();
    write_rgb_png(path, width, height, &rgb)
}
