//! Loading frames: any 8- or 16-bit grey or RGB image (PNG, JPEG, TIFF) as
//! luminance on a 0–1 scale, so thresholds mean the same for every bit depth.

use std::path::{Path, PathBuf};

use image::DynamicImage;

use crate::AcquireError;

/// One frame as luminance in 0..=1, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// Bits per channel of the source image (8 or 16).
    pub bit_depth: u8,
    pub data: Vec<f32>,
}

impl Frame {
    pub fn get(&self, x: u32, y: u32) -> f32 {
        self.data[y as usize * self.width as usize + x as usize]
    }
}

/// Image file extensions recognised in capture folders.
pub const IMAGE_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg", "tif", "tiff"];

/// The most pixels a frame may have (8192 × 8192): its luminance alone
/// takes 256 MB.
pub const MAX_FRAME_PIXELS: u64 = 1 << 26;

/// Opens an image file, reading its header first: an image larger than
/// [`MAX_FRAME_PIXELS`] is refused before anything is decoded, and the
/// decoder's own limits bound what a damaged file can make it allocate.
pub fn open_image(path: &Path) -> Result<DynamicImage, AcquireError> {
    let bad = |message: String| AcquireError::Image {
        path: path.to_path_buf(),
        message,
    };
    type Reader = image::ImageReader<std::io::BufReader<std::fs::File>>;
    let reader = || -> Result<Reader, AcquireError> {
        image::ImageReader::open(path)
            .and_then(|r| r.with_guessed_format())
            .map_err(|source| AcquireError::Io {
                path: path.to_path_buf(),
                source,
            })
    };
    let (w, h) = reader()?
        .into_dimensions()
        .map_err(|e| bad(e.to_string()))?;
    if w as u64 * h as u64 > MAX_FRAME_PIXELS {
        return Err(bad(format!(
            "the image is {w}x{h} pixels; at most {MAX_FRAME_PIXELS} (8192x8192) are read"
        )));
    }
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(w);
    limits.max_image_height = Some(h);
    // Room for the widest pixel type (RGBA, 32-bit float) and a copy.
    limits.max_alloc = Some(2 * 16 * MAX_FRAME_PIXELS);
    let mut r = reader()?;
    r.limits(limits);
    r.decode().map_err(|e| bad(e.to_string()))
}

/// Loads an image as luminance (Rec. 601 weights for RGB, as OpenCV's
/// `cvtColor(…, COLOR_BGR2GRAY)`), scaled to 0..=1.
///
/// JPEG frames are decoded straight to their Y channel: JFIF's Y is the
/// same Rec. 601 weighting of the encoded RGB, so this is the luminance
/// without the colour conversion and chroma upsampling (most of a colour
/// JPEG's decode time) and without an RGB image in between.
pub fn load_frame(path: &Path) -> Result<Frame, AcquireError> {
    let image_err = |message: String| AcquireError::Image {
        path: path.to_path_buf(),
        message,
    };
    let io_err = |source| AcquireError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut magic = [0u8; 2];
    let is_jpeg = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut magic))
        .is_ok()
        && magic == [0xFF, 0xD8];
    if is_jpeg {
        let bytes = std::fs::read(path).map_err(io_err)?;
        if let Some(f) = jpeg_luma(&bytes).map_err(image_err)? {
            return Ok(f);
        }
    }
    Ok(frame_from_image(&open_image(path)?))
}

/// A JPEG's Y channel as a frame; `None` when the JPEG holds no Y channel
/// (CMYK, or RGB without the YCbCr transform), left to the general path.
fn jpeg_luma(bytes: &[u8]) -> Result<Option<Frame>, String> {
    use zune_core::bytestream::ZCursor;
    use zune_core::colorspace::ColorSpace;
    use zune_core::options::DecoderOptions;
    let options = DecoderOptions::default()
        .set_strict_mode(false)
        .set_max_width(usize::MAX)
        .set_max_height(usize::MAX)
        .jpeg_set_out_colorspace(ColorSpace::Luma);
    let mut dec = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), options);
    dec.decode_headers().map_err(|e| e.to_string())?;
    if !matches!(
        dec.input_colorspace(),
        Some(ColorSpace::YCbCr | ColorSpace::Luma)
    ) {
        return Ok(None);
    }
    let (w, h) = dec.dimensions().ok_or("no image size in the JPEG header")?;
    if w as u64 * h as u64 > MAX_FRAME_PIXELS {
        return Err(format!(
            "the image is {w}x{h} pixels; at most {MAX_FRAME_PIXELS} (8192x8192) are read"
        ));
    }
    let y = dec.decode().map_err(|e| e.to_string())?;
    if y.len() != w * h {
        return Err(format!(
            "decoded {} luma samples for a {w}x{h} image",
            y.len()
        ));
    }
    Ok(Some(Frame {
        width: w as u32,
        height: h as u32,
        bit_depth: 8,
        data: unit_scale_8(&y),
    }))
}

/// 8-bit samples on the 0..=1 scale (a table: the very values `v / 255`).
fn unit_scale_8(v: &[u8]) -> Vec<f32> {
    let table: [f32; 256] = std::array::from_fn(|i| i as f32 / 255.0);
    v.iter().map(|&b| table[b as usize]).collect()
}

/// Converts a decoded image to a [`Frame`].
pub fn frame_from_image(img: &DynamicImage) -> Frame {
    let (width, height) = (img.width(), img.height());
    let (bit_depth, data) = match img {
        DynamicImage::ImageLuma8(g) => (8, unit_scale_8(g.as_raw())),
        DynamicImage::ImageLuma16(g) => {
            (16, g.as_raw().iter().map(|&v| v as f32 / 65535.0).collect())
        }
        DynamicImage::ImageLumaA8(_) | DynamicImage::ImageRgb8(_) | DynamicImage::ImageRgba8(_) => {
            let rgb = img.to_rgb8();
            (
                8,
                rgb.pixels()
                    .map(|p| luminance(p.0[0], p.0[1], p.0[2]) / 255.0)
                    .collect(),
            )
        }
        _ => {
            let rgb = img.to_rgb16();
            (
                16,
                rgb.pixels()
                    .map(|p| luminance(p.0[0], p.0[1], p.0[2]) / 65535.0)
                    .collect(),
            )
        }
    };
    Frame {
        width,
        height,
        bit_depth,
        data,
    }
}

fn luminance<T: Into<f32>>(r: T, g: T, b: T) -> f32 {
    0.299 * r.into() + 0.587 * g.into() + 0.114 * b.into()
}

/// The image files of a folder, in name order (manifests and other files
/// are skipped).
pub fn list_images(dir: &Path) -> Result<Vec<PathBuf>, AcquireError> {
    let rd = std::fs::read_dir(dir).map_err(|source| AcquireError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for entry in rd {
        let entry = entry.map_err(|source| AcquireError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let p = entry.path();
        let is_image = p
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
            .unwrap_or(false);
        if is_image && p.is_file() {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eight_and_sixteen_bit_frames_share_a_scale() {
        let dir = tempfile::tempdir().unwrap();
        let p8 = dir.path().join("a.png");
        let p16 = dir.path().join("b.png");
        image::GrayImage::from_raw(2, 1, vec![0, 255])
            .unwrap()
            .save(&p8)
            .unwrap();
        image::ImageBuffer::<image::Luma<u16>, _>::from_raw(2, 1, vec![0u16, 65535])
            .unwrap()
            .save(&p16)
            .unwrap();
        let a = load_frame(&p8).unwrap();
        let b = load_frame(&p16).unwrap();
        assert_eq!((a.bit_depth, b.bit_depth), (8, 16));
        assert_eq!(a.data, b.data);
        std::fs::write(dir.path().join("capture.toml"), "x").unwrap();
        let l = list_images(dir.path()).unwrap();
        assert_eq!(l.len(), 2);
        assert!(l[0] < l[1]);
    }

    #[test]
    fn broken_image_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.png");
        std::fs::write(&p, b"not a png").unwrap();
        let e = load_frame(&p).unwrap_err().to_string();
        assert!(e.contains("bad.png"), "{e}");
    }
}
