//! Range images as OpenEXR (DESIGN §4): one flat scan-line layer with float32
//! channels `X`, `Y`, `Z` (camera frame, NaN where there is no data),
//! `confidence` and optionally `luminance`; header attributes `genscan_format`,
//! `genscan_version`, `unit` and, when the camera is known, `camera` (the intrinsics
//! as genscan calibration JSON) so a range image knows the camera that saw it,
//! and `light` (JSON `{"position": [x, y, z], "direction": …, "half_fov_deg": …}`
//! in the camera frame) when the light its points needed is known.
//! Any OpenEXR tool reads it (PIZ compression by default, ZIP, RLE or none
//! on request; standard attribute types).

use std::io::{Cursor, Write};
use std::path::Path;

use ::exr::prelude::*;
// The exr prelude's `Result` alias would shadow std's.
use genscan_calibration::Camera;
use std::result::Result;

use super::{format_err, read_all, write_atomic};
use crate::{RangeImage, ReconstructError};

/// Value of the `genscan_format` header attribute of genscan range images.
pub const RANGE_EXR_FORMAT: &str = "genscan-range";
/// Value of the `genscan_version` header attribute this code writes and reads.
pub const RANGE_EXR_VERSION: i32 = 1;

fn text(path: &Path, what: &str, s: &str) -> Result<Text, ReconstructError> {
    Text::new_or_none(s).ok_or_else(|| {
        format_err(
            path,
            format!("{what} {s:?} has characters an EXR text attribute cannot hold"),
        )
    })
}

/// How a range image's pixels are compressed in its EXR file: each a
/// lossless compression of the OpenEXR standard, so any OpenEXR tool reads
/// every choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ExrCompression {
    /// PIZ (wavelet and Huffman): on range images both smaller than ZIP
    /// and about twice as fast to write.
    #[default]
    Piz,
    /// ZIP over blocks of 16 scan lines (zlib level 4).
    Zip,
    /// Run-length: fast, but only runs of equal values (the NaN background)
    /// shrink.
    Rle,
    /// No compression: the fastest to write, the largest file.
    None,
}

impl ExrCompression {
    fn compression(self) -> Compression {
        match self {
            Self::Piz => Compression::PIZ,
            Self::Zip => Compression::ZIP16,
            Self::Rle => Compression::RLE,
            Self::None => Compression::Uncompressed,
        }
    }
}

/// Writes a range image to an OpenEXR file (atomically), PIZ-compressed.
///
/// Fails when the image is empty or its channel lengths do not match its size.
pub fn write_range_exr(path: impl AsRef<Path>, image: &RangeImage) -> Result<(), ReconstructError> {
    write_range_exr_with(path, image, ExrCompression::default())
}

/// [`write_range_exr`] with a chosen compression.
pub fn write_range_exr_with(
    path: impl AsRef<Path>,
    image: &RangeImage,
    compression: ExrCompression,
) -> Result<(), ReconstructError> {
    let path = path.as_ref();
    image
        .validate()
        .map_err(|m| format_err(path, format!("cannot write range image: {m}")))?;
    let (w, h) = (image.width as usize, image.height as usize);
    let chan = |i: usize| -> Vec<f32> { image.points.iter().map(|p| p[i]).collect() };
    let mut list: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::new();
    list.push(AnyChannel::new("X", FlatSamples::F32(chan(0))));
    list.push(AnyChannel::new("Y", FlatSamples::F32(chan(1))));
    list.push(AnyChannel::new("Z", FlatSamples::F32(chan(2))));
    list.push(AnyChannel::new(
        "confidence",
        FlatSamples::F32(image.confidence.clone()),
    ));
    if let Some(l) = &image.luminance {
        list.push(AnyChannel::new("luminance", FlatSamples::F32(l.clone())));
    }
    let mut attrs = LayerAttributes::named("range");
    let other = &mut attrs.other;
    other.insert(
        Text::from("genscan_format"),
        AttributeValue::Text(Text::from(RANGE_EXR_FORMAT)),
    );
    other.insert(
        Text::from("genscan_version"),
        AttributeValue::I32(RANGE_EXR_VERSION),
    );
    other.insert(
        Text::from("unit"),
        AttributeValue::Text(text(path, "unit", &image.unit)?),
    );
    if let Some(cam) = &image.camera {
        let json = serde_json::to_string(cam)
            .map_err(|e| format_err(path, format!("cannot encode camera: {e}")))?;
        other.insert(
            Text::from("camera"),
            AttributeValue::Text(text(path, "camera", &json)?),
        );
    }
    if let Some(light) = &image.light {
        let json = serde_json::to_string(light)
            .map_err(|e| format_err(path, format!("cannot encode light: {e}")))?;
        other.insert(
            Text::from("light"),
            AttributeValue::Text(text(path, "light", &json)?),
        );
    }
    let layer = Layer::new(
        (w, h),
        attrs,
        // Increasing line order: chunks in file order whatever the number of
        // threads compressing them (the default lets them land as they finish).
        Encoding {
            compression: compression.compression(),
            blocks: Blocks::ScanLines,
            line_order: LineOrder::Increasing,
        },
        AnyChannels::sort(list),
    );
    let mut buf = Cursor::new(Vec::new());
    Image::from_layer(layer)
        .write()
        .to_buffered(&mut buf)
        .map_err(|e| format_err(path, format!("EXR encoding failed: {e}")))?;
    let mut bytes = buf.into_inner();
    genscan_acquire::sort_exr_attributes(&mut bytes);
    write_atomic(path, |w| w.write_all(&bytes))
}

/// Reads a range image written by [`write_range_exr`], or any OpenEXR file
/// with `X`, `Y`, `Z` channels (first layer). A missing `confidence` channel
/// means confidence 1 wherever there is data; a missing `unit` attribute
/// means millimetres.
pub fn read_range_exr(path: impl AsRef<Path>) -> Result<RangeImage, ReconstructError> {
    let path = path.as_ref();
    let bytes = read_all(path)?;
    genscan_acquire::check_exr_size(&bytes).map_err(|m| format_err(path, m))?;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| format_err(path, format!("not a readable OpenEXR file: {e}")))?;
    let layer = image
        .layer_data
        .first()
        .ok_or_else(|| format_err(path, "EXR file has no layer"))?;
    let (w, h) = (layer.size.width(), layer.size.height());
    let n = w * h;
    if n == 0 {
        return Err(format_err(path, "EXR layer is empty (0 pixels)"));
    }
    let find = |name: &str| -> Option<Vec<f32>> {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.eq(name))
            .map(|c| c.sample_data.values_as_f32().collect())
    };
    let names: Vec<String> = layer
        .channel_data
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    let mut xyz = Vec::with_capacity(3);
    for name in ["X", "Y", "Z"] {
        let c = find(name).ok_or_else(|| {
            format_err(
                path,
                format!("range image needs channels X, Y, Z; channel {name} is missing (found {names:?})"),
            )
        })?;
        xyz.push(c);
    }
    let points: Vec<[f32; 3]> = (0..n)
        .map(|i| {
            let p = [xyz[0][i], xyz[1][i], xyz[2][i]];
            // A pixel is either fully valid or has no data: never half a point.
            if p.iter().all(|v| v.is_finite()) {
                p
            } else {
                [f32::NAN; 3]
            }
        })
        .collect();
    let confidence = match find("confidence") {
        Some(c) => c
            .into_iter()
            .zip(&points)
            .map(|(c, p)| {
                if p[0].is_finite() && c.is_finite() {
                    c
                } else {
                    0.0
                }
            })
            .collect(),
        None => points
            .iter()
            .map(|p| if p[0].is_finite() { 1.0 } else { 0.0 })
            .collect(),
    };
    let luminance = find("luminance");
    let attr_text = |name: &str| -> Option<String> {
        match layer
            .attributes
            .other
            .get(&Text::from(name))
            .or_else(|| image.attributes.other.get(&Text::from(name)))
        {
            Some(AttributeValue::Text(t)) => Some(t.to_string()),
            _ => None,
        }
    };
    if let Some(AttributeValue::I32(v)) = layer.attributes.other.get(&Text::from("genscan_version"))
    {
        if *v > RANGE_EXR_VERSION {
            return Err(format_err(
                path,
                format!("range image version {v} is newer than this reader ({RANGE_EXR_VERSION})"),
            ));
        }
    }
    let unit = attr_text("unit").unwrap_or_else(|| "mm".into());
    let camera = match attr_text("camera") {
        Some(json) => {
            let cam: Camera = serde_json::from_str(&json)
                .map_err(|e| format_err(path, format!("header attribute camera: {e}")))?;
            cam.validate("camera")
                .map_err(|e| format_err(path, format!("header attribute camera: {e}")))?;
            Some(cam)
        }
        None => None,
    };
    let light = match attr_text("light") {
        Some(json) => {
            let l: crate::RangeLight = serde_json::from_str(&json)
                .map_err(|e| format_err(path, format!("header attribute light: {e}")))?;
            l.validate()
                .map_err(|e| format_err(path, format!("header attribute light: {e}")))?;
            Some(l)
        }
        None => None,
    };
    let (width, height) = (
        u32::try_from(w).map_err(|_| format_err(path, "image too wide"))?,
        u32::try_from(h).map_err(|_| format_err(path, "image too tall"))?,
    );
    if let Some(c) = &camera {
        if (c.width, c.height) != (width, height) {
            return Err(format_err(
                path,
                format!(
                    "header attribute camera is {}x{} but the image is {width}x{height}",
                    c.width, c.height
                ),
            ));
        }
    }
    Ok(RangeImage {
        width,
        height,
        points,
        confidence,
        luminance,
        camera,
        light,
        unit,
    })
}
