//! Per-pixel ground truth, `truth.exr` in every capture folder: float32
//! channels `X`, `Y`, `Z` (camera frame, NaN where no surface), `depth`
//! (= Z), `proj_col`, `proj_row` (sub-pixel projector coordinates of the
//! surface point, NaN where the projector does not light it), `shadow_enter`,
//! `shadow_leave` (sub-frame times, in frame indices 0-based into the
//! capture's files, NaN where never shadowed), `object_id` (0 = nothing) and
//! `albedo`. All values are for the ray through the pixel centre.
//!
//! The X, Y, Z channels are a range image: read them with any OpenEXR tool.

use std::io::Cursor;
use std::path::Path;

use ::exr::prelude::*;
use nalgebra::Point3;
// The exr prelude's `Result` alias would shadow std's.
use std::result::Result;

use crate::DatasetError;

/// The truth image's file name inside a capture folder.
pub const TRUTH_EXR: &str = "truth.exr";
/// The object and pose description's file name.
pub const TRUTH_JSON: &str = "truth.json";

/// Channel names, in file order.
pub const CHANNELS: [&str; 10] = [
    "X",
    "Y",
    "Z",
    "depth",
    "proj_col",
    "proj_row",
    "shadow_enter",
    "shadow_leave",
    "object_id",
    "albedo",
];

/// Ground truth per pixel, row-major, `width × height` each.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    pub width: u32,
    pub height: u32,
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub z: Vec<f32>,
    pub depth: Vec<f32>,
    pub proj_col: Vec<f32>,
    pub proj_row: Vec<f32>,
    pub shadow_enter: Vec<f32>,
    pub shadow_leave: Vec<f32>,
    pub object_id: Vec<f32>,
    pub albedo: Vec<f32>,
}

impl Truth {
    /// An image with no surface anywhere.
    pub fn empty(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        let nan = vec![f32::NAN; n];
        Self {
            width,
            height,
            x: nan.clone(),
            y: nan.clone(),
            z: nan.clone(),
            depth: nan.clone(),
            proj_col: nan.clone(),
            proj_row: nan.clone(),
            shadow_enter: nan.clone(),
            shadow_leave: nan.clone(),
            object_id: vec![0.0; n],
            albedo: nan,
        }
    }

    fn index(&self, u: u32, v: u32) -> usize {
        v as usize * self.width as usize + u as usize
    }

    /// The camera-frame surface point of pixel (u, v), if any.
    pub fn point(&self, u: u32, v: u32) -> Option<Point3<f64>> {
        let i = self.index(u, v);
        let p = Point3::new(self.x[i] as f64, self.y[i] as f64, self.z[i] as f64);
        p.iter().all(|c| c.is_finite()).then_some(p)
    }

    /// The true projector coordinate (column, row) of pixel (u, v), if lit.
    pub fn projector(&self, u: u32, v: u32) -> Option<[f64; 2]> {
        let i = self.index(u, v);
        let (c, r) = (self.proj_col[i], self.proj_row[i]);
        (c.is_finite() && r.is_finite()).then_some([c as f64, r as f64])
    }

    /// The true shadow entering and leaving times of pixel (u, v), if any.
    pub fn shadow_times(&self, u: u32, v: u32) -> Option<[f64; 2]> {
        let i = self.index(u, v);
        let (a, b) = (self.shadow_enter[i], self.shadow_leave[i]);
        (a.is_finite() && b.is_finite()).then_some([a as f64, b as f64])
    }

    /// The object id of pixel (u, v) (0 = nothing).
    pub fn object(&self, u: u32, v: u32) -> u32 {
        self.object_id[self.index(u, v)] as u32
    }

    fn channels(&self) -> [&Vec<f32>; 10] {
        [
            &self.x,
            &self.y,
            &self.z,
            &self.depth,
            &self.proj_col,
            &self.proj_row,
            &self.shadow_enter,
            &self.shadow_leave,
            &self.object_id,
            &self.albedo,
        ]
    }

    /// Writes the truth image (ZIP-compressed scan lines), atomically.
    pub fn write_exr(&self, path: &Path) -> Result<(), DatasetError> {
        let n = self.width as usize * self.height as usize;
        if n == 0 || self.channels().iter().any(|c| c.len() != n) {
            return Err(DatasetError::Truth {
                path: path.to_path_buf(),
                message: format!(
                    "channel lengths do not match {}x{}",
                    self.width, self.height
                ),
            });
        }
        let mut list: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::new();
        for (name, data) in CHANNELS.iter().zip(self.channels()) {
            list.push(AnyChannel::new(*name, FlatSamples::F32(data.clone())));
        }
        let mut attrs = LayerAttributes::named("truth");
        // One custom attribute only: the header keeps custom attributes in a
        // hash map, so several would be written in a varying order and the
        // same truth would not give the same bytes.
        attrs.other.insert(
            Text::from("genscan"),
            AttributeValue::Text(Text::from("format=genscan-truth version=1 unit=mm")),
        );
        let layer = Layer::new(
            (self.width as usize, self.height as usize),
            attrs,
            // Scan lines in increasing order: the same bytes for any thread
            // count (the default order lets parallel compression reorder
            // chunks).
            Encoding {
                compression: Compression::ZIP16,
                blocks: Blocks::ScanLines,
                line_order: LineOrder::Increasing,
            },
            AnyChannels::sort(list),
        );
        let mut buf = Cursor::new(Vec::new());
        Image::from_layer(layer)
            .write()
            .non_parallel()
            .to_buffered(&mut buf)
            .map_err(|e| DatasetError::Encode {
                path: path.to_path_buf(),
                message: format!("EXR encoding failed: {e}"),
            })?;
        let mut bytes = buf.into_inner();
        genscan_acquire::sort_exr_attributes(&mut bytes);
        crate::sensor::write_atomic(path, &bytes)
    }

    /// Reads `truth.exr` from a capture folder (or a path to the file).
    pub fn read(dir_or_file: &Path) -> Result<Self, DatasetError> {
        let path = if dir_or_file.is_dir() {
            dir_or_file.join(TRUTH_EXR)
        } else {
            dir_or_file.to_path_buf()
        };
        let bad = |message: String| DatasetError::Truth {
            path: path.clone(),
            message,
        };
        let bytes = std::fs::read(&path).map_err(DatasetError::io(&path))?;
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
            .map_err(|e| bad(format!("not a readable OpenEXR file: {e}")))?;
        let layer = &image.layer_data;
        let (w, h) = (layer.size.width(), layer.size.height());
        let get = |name: &str| -> Result<Vec<f32>, DatasetError> {
            layer
                .channel_data
                .list
                .iter()
                .find(|c| c.name.eq(name))
                .map(|c| c.sample_data.values_as_f32().collect())
                .ok_or_else(|| bad(format!("channel `{name}` is missing")))
        };
        Ok(Self {
            width: w as u32,
            height: h as u32,
            x: get("X")?,
            y: get("Y")?,
            z: get("Z")?,
            depth: get("depth")?,
            proj_col: get("proj_col")?,
            proj_row: get("proj_row")?,
            shadow_enter: get("shadow_enter")?,
            shadow_leave: get("shadow_leave")?,
            object_id: get("object_id")?,
            albedo: get("albedo")?,
        })
    }
}

/// Writes a JSON value atomically (pretty-printed).
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), DatasetError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| DatasetError::Encode {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    crate::sensor::write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_round_trips_through_exr() {
        let mut t = Truth::empty(5, 3);
        t.x[4] = 1.5;
        t.y[4] = -2.0;
        t.z[4] = 300.25;
        t.depth[4] = 300.25;
        t.proj_col[4] = 12.125;
        t.proj_row[4] = 7.5;
        t.shadow_enter[2] = 3.25;
        t.shadow_leave[2] = 5.75;
        t.object_id[4] = 2.0;
        let dir = tempfile::tempdir().unwrap();
        t.write_exr(&dir.path().join(TRUTH_EXR)).unwrap();
        let back = Truth::read(dir.path()).unwrap();
        // NaN ≠ NaN: compare bit patterns.
        let bits = |t: &Truth| -> Vec<Vec<u32>> {
            t.channels()
                .iter()
                .map(|c| c.iter().map(|v| v.to_bits()).collect())
                .collect()
        };
        assert_eq!(bits(&back), bits(&t));
        assert_eq!(back.point(4, 0), Some(Point3::new(1.5, -2.0, 300.25)));
        assert_eq!(back.object(4, 0), 2);
        assert!(Truth::read(&dir.path().join("nope.exr")).is_err());
    }
}
