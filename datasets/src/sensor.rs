//! The camera's sensor: lens blur, exposure, shot and read noise,
//! saturation, gamma and quantisation, then PNG encoding.
//!
//! Noise comes from a counter-based generator: the random numbers of a pixel
//! are a hash of (seed, frame, pixel), so every pixel's value is the same
//! whatever the thread count or the order pixels are visited in.

use std::path::Path;

use rayon::prelude::*;

use crate::scene::CameraSpec;
use crate::DatasetError;

/// SplitMix64 finaliser: a strong 64-bit mix.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform number in [0, 1) from a hash of the keys.
pub fn uniform(seed: u64, a: u64, b: u64, c: u64) -> f64 {
    let h = mix64(mix64(mix64(seed ^ 0x5EED) ^ a) ^ b.rotate_left(21) ^ c.rotate_left(42));
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Two independent standard normal numbers (Box–Muller) for one key.
pub fn gaussian_pair(seed: u64, frame: u64, pixel: u64) -> (f64, f64) {
    let u1 = uniform(seed, frame, pixel, 1).max(1e-300);
    let u2 = uniform(seed, frame, pixel, 2);
    let r = (-2.0 * u1.ln()).sqrt();
    let th = 2.0 * std::f64::consts::PI * u2;
    (r * th.cos(), r * th.sin())
}

/// Stratified sub-pixel offsets: an n×n grid of strata over the pixel
/// (−0.5..0.5), one jittered sample in each, the jitter a hash of the seed
/// and pixel so renders are repeatable.
pub fn subpixel_offsets(n: u32, seed: u64, pixel: u64, out: &mut Vec<[f64; 2]>) {
    out.clear();
    if n == 1 {
        out.push([0.0, 0.0]);
        return;
    }
    let cell = 1.0 / n as f64;
    for j in 0..n {
        for i in 0..n {
            let k = (j * n + i) as u64;
            let jx = uniform(seed, 0xA11A5, pixel, 2 * k);
            let jy = uniform(seed, 0xA11A5, pixel, 2 * k + 1);
            out.push([-0.5 + (i as f64 + jx) * cell, -0.5 + (j as f64 + jy) * cell]);
        }
    }
}

/// The sensor settings of a camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    pub width: u32,
    pub height: u32,
    pub exposure: f64,
    pub bit_depth: u8,
    pub gamma: f64,
    pub read_noise: f64,
    pub shot_noise: f64,
    pub blur: f64,
    pub seed: u64,
    /// Store frames as JPEG of this quality (see `CameraSpec::jpeg_quality`).
    pub jpeg_quality: Option<u8>,
    /// Relative σ of the per-frame exposure (see `CameraSpec::flicker`).
    pub flicker: f64,
}

impl Sensor {
    pub fn from_spec(c: &CameraSpec, seed: u64) -> Self {
        Self {
            width: c.size[0],
            height: c.size[1],
            exposure: c.exposure,
            bit_depth: c.bit_depth,
            gamma: c.gamma,
            read_noise: c.read_noise,
            shot_noise: c.shot_noise,
            blur: c.blur,
            seed,
            jpeg_quality: c.jpeg_quality,
            flicker: c.flicker,
        }
    }

    /// The file extension of stored frames: `jpg` or `png`.
    pub fn frame_extension(&self) -> &'static str {
        if self.jpeg_quality.is_some() {
            "jpg"
        } else {
            "png"
        }
    }

    /// The exposure of frame `frame`, with its flicker.
    pub fn frame_exposure(&self, frame: u64) -> f64 {
        if self.flicker == 0.0 {
            return self.exposure;
        }
        // A key of its own (pixel u64::MAX) so it is independent of every
        // pixel's noise.
        let (g, _) = gaussian_pair(self.seed ^ 0xF11C, frame, u64::MAX);
        self.exposure * (1.0 + self.flicker * g).max(0.0)
    }

    /// Turns an image of scene radiance into stored pixel values (0..=max
    /// code) for frame `frame`: lens blur, exposure, noise, saturation,
    /// gamma, quantisation.
    pub fn expose(&self, radiance: &mut [f32], frame: u64) -> Vec<u16> {
        if self.blur > 0.0 {
            gaussian_blur(
                radiance,
                self.width as usize,
                self.height as usize,
                self.blur,
            );
        }
        let max = if self.bit_depth == 16 { 65535.0 } else { 255.0 };
        let exposure = self.frame_exposure(frame);
        let inv_gamma = 1.0 / self.gamma;
        let w = self.width as usize;
        let mut out = vec![0u16; radiance.len()];
        out.par_chunks_mut(w)
            .zip(radiance.par_chunks(w))
            .enumerate()
            .for_each(|(y, (row, src))| {
                for (x, (o, &r)) in row.iter_mut().zip(src).enumerate() {
                    let signal = (r as f64 * exposure).max(0.0);
                    let pixel = (y * w + x) as u64;
                    let mut v = signal;
                    if self.read_noise > 0.0 || self.shot_noise > 0.0 {
                        let (g1, _) = gaussian_pair(self.seed, frame, pixel);
                        let sigma = (self.read_noise * self.read_noise
                            + self.shot_noise * self.shot_noise * signal)
                            .sqrt();
                        v += sigma * g1;
                    }
                    // Saturation: the full well clips at 1.
                    let v = v.clamp(0.0, 1.0);
                    let encoded = if self.gamma == 1.0 {
                        v
                    } else {
                        v.powf(inv_gamma)
                    };
                    *o = (encoded * max).round() as u16;
                }
            });
        out
    }

    /// Writes a frame the way this camera stores it: JPEG when it has a
    /// quality, else PNG (name the file with [`Sensor::frame_extension`]).
    pub fn write_frame(&self, path: &Path, values: &[u16]) -> Result<(), DatasetError> {
        match self.jpeg_quality {
            Some(q) => write_grey_jpeg(path, self.width, self.height, q, values),
            None => write_grey_png(path, self.width, self.height, self.bit_depth, values),
        }
    }
}

/// Writes an 8- or 16-bit grey PNG (fast compression) through a temporary
/// file in the same folder.
pub fn write_grey_png(
    path: &Path,
    width: u32,
    height: u32,
    bit_depth: u8,
    values: &[u16],
) -> Result<(), DatasetError> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::{ExtendedColorType, ImageEncoder};
    let enc_err = |e: image::ImageError| DatasetError::Encode {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut buf = Vec::with_capacity(values.len() * 2);
    {
        let enc = PngEncoder::new_with_quality(&mut buf, CompressionType::Fast, FilterType::Sub);
        if bit_depth == 16 {
            // The encoder takes native-endian samples and writes PNG big-endian itself.
            let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_ne_bytes()).collect();
            enc.write_image(&bytes, width, height, ExtendedColorType::L16)
                .map_err(enc_err)?;
        } else {
            let bytes: Vec<u8> = values.iter().map(|&v| v.min(255) as u8).collect();
            enc.write_image(&bytes, width, height, ExtendedColorType::L8)
                .map_err(enc_err)?;
        }
    }
    write_atomic(path, &buf)
}

/// Writes an 8-bit grey baseline JPEG of the given quality, atomically.
pub fn write_grey_jpeg(
    path: &Path,
    width: u32,
    height: u32,
    quality: u8,
    values: &[u16],
) -> Result<(), DatasetError> {
    use image::codecs::jpeg::JpegEncoder;
    use image::{ExtendedColorType, ImageEncoder};
    let bytes: Vec<u8> = values.iter().map(|&v| v.min(255) as u8).collect();
    let mut buf = Vec::with_capacity(values.len() / 4);
    JpegEncoder::new_with_quality(&mut buf, quality.clamp(1, 100))
        .write_image(&bytes, width, height, ExtendedColorType::L8)
        .map_err(|e| DatasetError::Encode {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    write_atomic(path, &buf)
}

/// Writes an RGB8 PNG (previews) atomically.
pub fn write_rgb_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), DatasetError> {
    use image::codecs::png::PngEncoder;
    use image::{ExtendedColorType, ImageEncoder};
    let mut buf = Vec::new();
    PngEncoder::new(&mut buf)
        .write_image(rgb, width, height, ExtendedColorType::Rgb8)
        .map_err(|e| DatasetError::Encode {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    write_atomic(path, &buf)
}

/// Writes bytes through a temporary file in the target folder, then renames.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
    use std::io::Write;
    genscan_acquire::write_atomic_with(path, |w| w.write_all(bytes)).map_err(DatasetError::io(path))
}

/// Separable Gaussian blur with clamped borders (fixed order per pixel, so
/// deterministic under any thread count).
pub fn gaussian_blur(img: &mut [f32], w: usize, h: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f32> = {
        let k: Vec<f64> = (-r..=r)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
            .collect();
        let s: f64 = k.iter().sum();
        k.iter().map(|v| (v / s) as f32).collect()
    };
    let mut tmp = vec![0f32; img.len()];
    tmp.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let src = &img[y * w..(y + 1) * w];
        for (x, o) in row.iter_mut().enumerate() {
            let mut acc = 0f32;
            for (k, &kv) in kernel.iter().enumerate() {
                let xx = (x as isize + k as isize - r).clamp(0, w as isize - 1) as usize;
                acc += kv * src[xx];
            }
            *o = acc;
        }
    });
    img.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, o) in row.iter_mut().enumerate() {
            let mut acc = 0f32;
            for (k, &kv) in kernel.iter().enumerate() {
                let yy = (y as isize + k as isize - r).clamp(0, h as isize - 1) as usize;
                acc += kv * tmp[yy * w + x];
            }
            *o = acc;
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: 16-bit frames were written byte-swapped (the encoder
    /// wants native-endian samples), so a black frame read back as bright.
    #[test]
    fn sixteen_bit_png_reads_back_the_stored_values() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.png");
        let values = [0u16, 1, 255, 256, 40000, 65535];
        write_grey_png(&p, 3, 2, 16, &values).unwrap();
        let img = image::open(&p).unwrap().into_luma16();
        assert_eq!(img.as_raw().as_slice(), &values);
    }

    #[test]
    fn jpeg_frames_read_back_close_to_the_stored_values() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.jpg");
        let (w, h) = (32u32, 24u32);
        let values: Vec<u16> = (0..w * h).map(|i| (40 + (i % w) * 5) as u16).collect();
        write_grey_jpeg(&p, w, h, 90, &values).unwrap();
        let img = image::open(&p).unwrap().into_luma8();
        let worst = img
            .as_raw()
            .iter()
            .zip(&values)
            .map(|(&a, &b)| (a as i32 - b as i32).abs())
            .max()
            .unwrap();
        assert!(worst <= 6, "JPEG error {worst} codes");
    }

    #[test]
    fn flicker_changes_the_exposure_per_frame_only() {
        let mut s = Sensor {
            width: 4,
            height: 1,
            exposure: 0.5,
            bit_depth: 8,
            gamma: 1.0,
            read_noise: 0.0,
            shot_noise: 0.0,
            blur: 0.0,
            seed: 1,
            jpeg_quality: None,
            flicker: 0.0,
        };
        assert_eq!(s.frame_exposure(3), 0.5);
        s.flicker = 0.02;
        let e: Vec<f64> = (0..200).map(|k| s.frame_exposure(k) / 0.5 - 1.0).collect();
        let sd = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
        assert!((sd - 0.02).abs() < 0.004, "flicker σ {sd}");
        let v = s.expose(&mut [0.8; 4], 7);
        assert!(v.iter().all(|&x| x == v[0]), "one gain for the whole frame");
    }

    #[test]
    fn noise_has_the_asked_spread() {
        let n = 20000;
        let (mut s, mut s2) = (0.0, 0.0);
        for p in 0..n {
            let (g, _) = gaussian_pair(3, 1, p);
            s += g;
            s2 += g * g;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.04,
            "{mean} {var}"
        );
    }

    #[test]
    fn strata_cover_the_pixel() {
        let mut o = Vec::new();
        subpixel_offsets(3, 1, 5, &mut o);
        assert_eq!(o.len(), 9);
        for (k, p) in o.iter().enumerate() {
            let (i, j) = (k % 3, k / 3);
            assert!(p[0] >= -0.5 + i as f64 / 3.0 && p[0] < -0.5 + (i + 1) as f64 / 3.0);
            assert!(p[1] >= -0.5 + j as f64 / 3.0 && p[1] < -0.5 + (j + 1) as f64 / 3.0);
        }
    }
}
