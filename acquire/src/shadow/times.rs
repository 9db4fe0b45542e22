//! Per-pixel shadow times and their OpenEXR file (`genscan decode shadow`).
//!
//! The file holds float32 channels `t_enter`, `t_leave` (sub-frame times in
//! frames, counted from the sweep's first frame; NaN where the pixel was
//! never crossed), `sigma_enter`, `sigma_leave` (their predicted standard
//! deviations in frames, NaN where unknown; absent from version-1 files),
//! `imin`, `imax` and `contrast` (0–1 scale), and header
//! attributes `format` = [`TIMES_EXR_FORMAT`], `times_version` (`version` is reserved by OpenEXR), `frames` (frames
//! in the sweep) and `first_frame` (index of the sweep's first frame in the
//! capture).

use std::io::Cursor;
use std::path::Path;

use exr::prelude::{
    AnyChannel, AnyChannels, AttributeValue, Encoding, FlatSamples, Image, Layer, LayerAttributes,
    LineOrder, ReadChannels, ReadLayers, SmallVec, Text, WritableImage,
};

use crate::AcquireError;

/// Value of the `format` header attribute of shadow-time files.
pub const TIMES_EXR_FORMAT: &str = "genscan-shadow-times";
const TIMES_EXR_VERSION: i32 = 2;

/// Per-pixel results of a shadow sweep, row-major (`y · width + x`).
#[derive(Debug, Clone, PartialEq)]
pub struct ShadowTimes {
    pub width: u32,
    pub height: u32,
    /// Frames in the sweep.
    pub frames: usize,
    /// Index of the sweep's first frame in the capture (times count from it).
    pub first_frame: usize,
    /// The pixel's shadowed and lit levels: the means of its clearly
    /// shadowed / lit samples with the decoder's default robust levels, the
    /// extremes over the sweep without them.
    pub imin: Vec<f32>,
    pub imax: Vec<f32>,
    /// Sub-frame time the shadow entered (intensity fell through Ishadow).
    pub t_enter: Vec<f32>,
    /// Sub-frame time the shadow left (intensity rose through Ishadow).
    pub t_leave: Vec<f32>,
    /// Predicted standard deviation (frames) of `t_enter` from the pixel's
    /// noise and how its crossing was timed; NaN where unknown.
    pub sigma_enter: Vec<f32>,
    /// Predicted standard deviation (frames) of `t_leave`.
    pub sigma_leave: Vec<f32>,
}

impl ShadowTimes {
    /// `Imax − Imin` at pixel index `i`.
    pub fn contrast(&self, i: usize) -> f32 {
        self.imax[i] - self.imin[i]
    }

    /// `Ishadow = (Imin + Imax) / 2` at pixel index `i`.
    pub fn shadow_level(&self, i: usize) -> f32 {
        0.5 * (self.imin[i] + self.imax[i])
    }

    /// Pixels with an entering time, a leaving time, and either.
    pub fn counts(&self) -> (usize, usize, usize) {
        let e = self.t_enter.iter().filter(|t| t.is_finite()).count();
        let l = self.t_leave.iter().filter(|t| t.is_finite()).count();
        let a = self
            .t_enter
            .iter()
            .zip(&self.t_leave)
            .filter(|(a, b)| a.is_finite() || b.is_finite())
            .count();
        (e, l, a)
    }
}

fn bad(path: &Path, message: impl Into<String>) -> AcquireError {
    AcquireError::Image {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Writes shadow times as OpenEXR, atomically.
pub fn write_times_exr(path: &Path, t: &ShadowTimes) -> Result<(), AcquireError> {
    let n = t.width as usize * t.height as usize;
    if n == 0
        || [
            &t.imin,
            &t.imax,
            &t.t_enter,
            &t.t_leave,
            &t.sigma_enter,
            &t.sigma_leave,
        ]
        .iter()
        .any(|c| c.len() != n)
    {
        return Err(bad(
            path,
            "shadow times are empty or their channels do not match the size",
        ));
    }
    let contrast: Vec<f32> = (0..n).map(|i| t.contrast(i)).collect();
    let mut list: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::new();
    for (name, data) in [
        ("t_enter", t.t_enter.clone()),
        ("t_leave", t.t_leave.clone()),
        ("sigma_enter", t.sigma_enter.clone()),
        ("sigma_leave", t.sigma_leave.clone()),
        ("imin", t.imin.clone()),
        ("imax", t.imax.clone()),
        ("contrast", contrast),
    ] {
        list.push(AnyChannel::new(name, FlatSamples::F32(data)));
    }
    let mut attrs = LayerAttributes::named("shadow");
    attrs.other.insert(
        Text::from("format"),
        AttributeValue::Text(Text::from(TIMES_EXR_FORMAT)),
    );
    attrs.other.insert(
        Text::from("times_version"),
        AttributeValue::I32(TIMES_EXR_VERSION),
    );
    attrs
        .other
        .insert(Text::from("frames"), AttributeValue::I32(t.frames as i32));
    attrs.other.insert(
        Text::from("first_frame"),
        AttributeValue::I32(t.first_frame as i32),
    );
    let layer = Layer::new(
        (t.width as usize, t.height as usize),
        attrs,
        // Chunks in file order whatever the thread count.
        Encoding {
            line_order: LineOrder::Increasing,
            ..Encoding::SMALL_LOSSLESS
        },
        AnyChannels::sort(list),
    );
    let mut buf = Cursor::new(Vec::new());
    Image::from_layer(layer)
        .write()
        .to_buffered(&mut buf)
        .map_err(|e| bad(path, format!("EXR encoding failed: {e}")))?;
    let mut bytes = buf.into_inner();
    crate::sort_exr_attributes(&mut bytes);
    crate::atomic::write_atomic(path, &bytes)
}

/// Reads a file written by [`write_times_exr`].
pub fn read_times_exr(path: &Path) -> Result<ShadowTimes, AcquireError> {
    let bytes = std::fs::read(path).map_err(|source| AcquireError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    crate::check_exr_size(&bytes).map_err(|m| bad(path, m))?;
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| bad(path, format!("not a readable OpenEXR file: {e}")))?;
    let layer = &image.layer_data;
    let attr = |name: &str| layer.attributes.other.get(&Text::from(name));
    match attr("format") {
        Some(AttributeValue::Text(f)) if f.eq(TIMES_EXR_FORMAT) => {}
        other => {
            return Err(bad(
                path,
                format!("header attribute format: expected {TIMES_EXR_FORMAT:?}, found {other:?}"),
            ))
        }
    }
    let int = |name: &str| -> Result<usize, AcquireError> {
        match attr(name) {
            Some(AttributeValue::I32(v)) if *v >= 0 => Ok(*v as usize),
            other => Err(bad(
                path,
                format!(
                    "header attribute {name}: expected a non-negative integer, found {other:?}"
                ),
            )),
        }
    };
    let version = int("times_version")?;
    if version > TIMES_EXR_VERSION as usize {
        return Err(bad(path, "shadow-times version is newer than this reader"));
    }
    let chan = |name: &str| -> Result<Vec<f32>, AcquireError> {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.eq(name))
            .map(|c| c.sample_data.values_as_f32().collect())
            .ok_or_else(|| bad(path, format!("channel {name} is missing")))
    };
    // Version 1 had no predicted deviations: unknown everywhere.
    let n = layer.size.width() * layer.size.height();
    let sigma = |name: &str| -> Result<Vec<f32>, AcquireError> {
        if version < 2 {
            Ok(vec![f32::NAN; n])
        } else {
            chan(name)
        }
    };
    Ok(ShadowTimes {
        width: layer.size.width() as u32,
        height: layer.size.height() as u32,
        frames: int("frames")?,
        first_frame: int("first_frame")?,
        imin: chan("imin")?,
        imax: chan("imax")?,
        t_enter: chan("t_enter")?,
        t_leave: chan("t_leave")?,
        sigma_enter: sigma("sigma_enter")?,
        sigma_leave: sigma("sigma_leave")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_round_trip_through_exr() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.exr");
        let t = ShadowTimes {
            width: 3,
            height: 2,
            frames: 40,
            first_frame: 60,
            imin: vec![0.1, 0.2, 0.3, 0.0, 0.0, 0.1],
            imax: vec![0.9, 0.8, 0.7, 0.5, 0.1, 1.0],
            t_enter: vec![1.25, f32::NAN, 3.5, 4.0, f32::NAN, 39.0],
            t_leave: vec![5.0, f32::NAN, f32::NAN, 8.5, 0.0, 1.0],
            sigma_enter: vec![0.02, f32::NAN, 0.1, 0.05, f32::NAN, 0.3],
            sigma_leave: vec![0.03, f32::NAN, f32::NAN, 0.05, 0.01, 0.2],
        };
        write_times_exr(&p, &t).unwrap();
        let r = read_times_exr(&p).unwrap();
        assert_eq!((r.width, r.height, r.frames, r.first_frame), (3, 2, 40, 60));
        for (a, b) in r.t_enter.iter().zip(&t.t_enter) {
            assert!(a == b || (a.is_nan() && b.is_nan()));
        }
        assert_eq!(r.imax, t.imax);
        for (a, b) in r.sigma_leave.iter().zip(&t.sigma_leave) {
            assert!(a == b || (a.is_nan() && b.is_nan()));
        }
        assert_eq!(r.counts(), (4, 4, 5));
        let e = read_times_exr(&dir.path().join("none.exr"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.exr"), "{e}");
    }
}
