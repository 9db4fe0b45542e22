//! The codes file: an OpenEXR image with float32 channels `col`, `row` (when
//! rows were projected), `confidence`, `contrast` and `luminance`; NaN where
//! not decoded. Readable by any OpenEXR tool.

use std::path::Path;

use exr::prelude::*;

use super::{CodeMaps, DecodeStats};
use crate::AcquireError;

const LAYER_NAME: &str = "genscan-codes";

/// Writes codes atomically (temporary file in the same folder, then rename).
pub fn write_codes_exr(path: &Path, codes: &CodeMaps) -> std::result::Result<(), AcquireError> {
    let n = codes.width as usize * codes.height as usize;
    let bad = |message: String| AcquireError::Write {
        path: path.to_path_buf(),
        message,
    };
    let mut chans: Vec<(&str, &Vec<f32>)> = vec![
        ("col", &codes.column),
        ("confidence", &codes.confidence),
        ("contrast", &codes.contrast),
        ("luminance", &codes.luminance),
    ];
    if let Some(r) = &codes.row {
        chans.push(("row", r));
    }
    for (name, v) in &chans {
        if v.len() != n {
            return Err(bad(format!(
                "channel {name} has {} values for a {}x{} image",
                v.len(),
                codes.width,
                codes.height
            )));
        }
    }
    let list: Vec<AnyChannel<FlatSamples>> = chans
        .into_iter()
        .map(|(name, v)| AnyChannel::new(name, FlatSamples::F32(v.clone())))
        .collect();
    let layer = Layer::new(
        (codes.width as usize, codes.height as usize),
        LayerAttributes::named(LAYER_NAME),
        // Increasing line order: blocks in file order whatever the number of
        // threads compressing them.
        Encoding {
            line_order: LineOrder::Increasing,
            ..Encoding::FAST_LOSSLESS
        },
        AnyChannels::sort(SmallVec::from_vec(list)),
    );
    let image = Image::from_layer(layer);
    crate::atomic::write_atomic_with(path, |w| {
        image
            .write()
            .to_buffered(w)
            .map_err(|e| std::io::Error::other(e.to_string()))
    })
    .map_err(|source| AcquireError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads a codes file written by [`write_codes_exr`] (or any EXR with at
/// least a `col` channel; missing confidence counts as 1 where col is set).
pub fn read_codes_exr(path: &Path) -> std::result::Result<CodeMaps, AcquireError> {
    let bad = |message: String| AcquireError::Image {
        path: path.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|source| AcquireError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    crate::check_exr_size(&bytes).map_err(bad)?;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(|e| bad(e.to_string()))?;
    let layer = &image.layer_data;
    let (w, h) = (layer.size.0, layer.size.1);
    let get = |name: &str| -> Option<Vec<f32>> {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .map(|c| c.sample_data.values_as_f32().collect())
    };
    let column = get("col").ok_or_else(|| bad("no `col` channel: not a codes file".into()))?;
    let row = get("row");
    let confidence = get("confidence").unwrap_or_else(|| {
        column
            .iter()
            .map(|c| if c.is_finite() { 1.0 } else { 0.0 })
            .collect()
    });
    let contrast = get("contrast").unwrap_or_else(|| vec![0.0; w * h]);
    let luminance = get("luminance").unwrap_or_else(|| vec![0.0; w * h]);
    let decoded = (0..w * h)
        .filter(|&i| column[i].is_finite() && row.as_ref().is_none_or(|r| r[i].is_finite()))
        .count();
    Ok(CodeMaps {
        width: w as u32,
        height: h as u32,
        column,
        row,
        confidence,
        contrast,
        luminance,
        stats: DecodeStats {
            pixels: w * h,
            decoded,
            ..Default::default()
        },
    })
}
