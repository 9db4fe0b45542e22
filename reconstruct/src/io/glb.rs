//! glTF 2.0 binary (GLB) for meshes and clouds, the format Blender, web
//! viewers and most 3-D tools open: one JSON chunk describing a single
//! node and mesh, one binary chunk holding the arrays.
//!
//! A mesh with triangles becomes a TRIANGLES primitive (POSITION, NORMAL
//! when every vertex has one, COLOR_0 when coloured, u32 indices); a mesh
//! without triangles (a cloud) becomes a POINTS primitive. Positions stay
//! in the file's unit; the node's scale turns them into metres (glTF's
//! unit) and the unit is also stated in `asset.extras.unit`. glTF is
//! y-up with the viewer on +z; genscan's data are in OpenCV's camera frame
//! (y down, z forward), so by default the node also turns the data half a
//! turn about x and a viewer opens them as the camera saw them.

use std::io::Write;
use std::path::Path;

use serde_json::json;

use super::{format_err, write_atomic};
use crate::{PointCloud, ReconstructError, TriangleMesh};

/// The frame of the data written to a GLB file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GlbFrame {
    /// OpenCV's camera frame (x right, y down, z forward), as every range
    /// image, cloud and model genscan makes: the node turns it y-up.
    #[default]
    OpenCvCamera,
    /// Already y-up (a Stanford scan, say): written as it is.
    YUp,
}

impl std::str::FromStr for GlbFrame {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "camera" | "opencv" => Ok(GlbFrame::OpenCvCamera),
            "y-up" | "yup" => Ok(GlbFrame::YUp),
            _ => Err(format!(
                "unknown frame {s:?} (expected camera, OpenCV's y-down camera frame, or y-up)"
            )),
        }
    }
}

pub use genscan_calibration::metres_per_unit;

/// Writes a triangle mesh (or, without triangles, its vertices as a
/// cloud) as GLB, atomically.
pub fn write_glb(
    path: impl AsRef<Path>,
    mesh: &TriangleMesh,
    frame: GlbFrame,
) -> Result<(), ReconstructError> {
    let path = path.as_ref();
    let bytes = glb_bytes(&mesh.vertices, &mesh.triangles, frame)
        .map_err(|m| format_err(path, format!("cannot write GLB: {m}")))?;
    write_atomic(path, |w| w.write_all(&bytes))
}

/// Writes a point cloud as a GLB POINTS primitive, atomically.
pub fn write_glb_cloud(
    path: impl AsRef<Path>,
    cloud: &PointCloud,
    frame: GlbFrame,
) -> Result<(), ReconstructError> {
    let path = path.as_ref();
    let bytes = glb_bytes(cloud, &[], frame)
        .map_err(|m| format_err(path, format!("cannot write GLB: {m}")))?;
    write_atomic(path, |w| w.write_all(&bytes))
}

/// The binary buffer being laid out: each array 4-byte aligned, with its
/// buffer view and accessor.
#[derive(Default)]
struct Layout {
    bin: Vec<u8>,
    views: Vec<serde_json::Value>,
    accessors: Vec<serde_json::Value>,
}

impl Layout {
    /// Appends `bytes` as a buffer view (`target` 34962 vertex data, 34963
    /// indices) and an accessor over it; returns the accessor's index.
    fn push(&mut self, bytes: &[u8], target: u32, mut accessor: serde_json::Value) -> usize {
        pad(&mut self.bin, 0);
        accessor["bufferView"] = json!(self.views.len());
        self.views.push(json!({
            "buffer": 0,
            "byteOffset": self.bin.len(),
            "byteLength": bytes.len(),
            "target": target,
        }));
        self.bin.extend_from_slice(bytes);
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    /// A VEC3 float attribute.
    fn vec3(&mut self, values: &[[f32; 3]], bounds: bool) -> usize {
        let bytes: Vec<u8> = values
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let mut acc = json!({ "componentType": 5126, "count": values.len(), "type": "VEC3" });
        if bounds {
            // POSITION accessors must state their bounds.
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            for v in values {
                for k in 0..3 {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
            acc["min"] = json!(lo);
            acc["max"] = json!(hi);
        }
        self.push(&bytes, 34962, acc)
    }
}

/// GLB bytes of vertices (with their normals and colours) and triangles
/// (none: a POINTS primitive).
pub fn glb_bytes(
    vertices: &PointCloud,
    triangles: &[[u32; 3]],
    frame: GlbFrame,
) -> Result<Vec<u8>, String> {
    vertices.check_lengths()?;
    let n = vertices.len();
    if n == 0 {
        return Err("no vertices".into());
    }
    if n > u32::MAX as usize {
        return Err(format!(
            "{n} vertices: more than glTF's 32-bit indices reach"
        ));
    }
    if let Some((i, k)) = triangles
        .iter()
        .enumerate()
        .find_map(|(i, t)| t.iter().find(|&&k| k as usize >= n).map(|&k| (i, k)))
    {
        return Err(format!("triangle {i} names vertex {k} of {n}"));
    }
    let mut pos = Vec::with_capacity(n);
    for (i, p) in vertices.points.iter().enumerate() {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return Err(format!("vertex {i} is not finite"));
        }
        pos.push([p.x as f32, p.y as f32, p.z as f32]);
    }
    let mut lay = Layout::default();
    let mut attributes = serde_json::Map::new();
    attributes.insert("POSITION".into(), json!(lay.vec3(&pos, true)));
    // glTF normals must be unit vectors: written only when every vertex has one.
    if !vertices.normals.is_empty() && vertices.normals.iter().all(|v| v.norm() > 1e-12) {
        let nrm: Vec<[f32; 3]> = vertices
            .normals
            .iter()
            .map(|v| {
                let u = v.normalize();
                [u.x as f32, u.y as f32, u.z as f32]
            })
            .collect();
        attributes.insert("NORMAL".into(), json!(lay.vec3(&nrm, false)));
    }
    if !vertices.colors.is_empty() {
        // Linear floats: glTF's COLOR_0 is linear, PLY colours are sRGB.
        let col: Vec<[f32; 3]> = vertices
            .colors
            .iter()
            .map(|c| c.map(|v| srgb_to_linear(v as f32 / 255.0)))
            .collect();
        attributes.insert("COLOR_0".into(), json!(lay.vec3(&col, false)));
    }
    let mut primitive =
        json!({ "attributes": attributes, "mode": if triangles.is_empty() { 0 } else { 4 } });
    if !triangles.is_empty() {
        let bytes: Vec<u8> = triangles
            .iter()
            .flatten()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        let acc = json!({ "componentType": 5125, "count": triangles.len() * 3, "type": "SCALAR" });
        primitive["indices"] = json!(lay.push(&bytes, 34963, acc));
    }
    let s = metres_per_unit(&vertices.unit).unwrap_or(1.0);
    let mut node = json!({ "mesh": 0, "scale": [s, s, s], "name": "genscan" });
    if frame == GlbFrame::OpenCvCamera {
        // Half a turn about x, as a quaternion (x, y, z, w).
        node["rotation"] = json!([1.0, 0.0, 0.0, 0.0]);
    }
    pad(&mut lay.bin, 0);
    let doc = json!({
        "asset": { "version": "2.0", "generator": "genscan", "extras": { "unit": vertices.unit } },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [node],
        "meshes": [{ "primitives": [primitive] }],
        "buffers": [{ "byteLength": lay.bin.len() }],
        "bufferViews": lay.views,
        "accessors": lay.accessors,
    });
    let mut text = serde_json::to_vec(&doc).map_err(|e| e.to_string())?;
    pad(&mut text, b' ');
    let total = 12 + 8 + text.len() + 8 + lay.bin.len();
    let total = u32::try_from(total).map_err(|_| format!("{total} bytes: over GLB's 4 GiB"))?;
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total.to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(&(lay.bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&lay.bin);
    Ok(out)
}

/// Pads `buf` with `byte` to a multiple of 4 bytes (GLB chunks and
/// vertex data must be 4-byte aligned).
fn pad(buf: &mut Vec<u8>, byte: u8) {
    buf.resize(buf.len().next_multiple_of(4), byte);
}

/// The sRGB transfer function undone (IEC 61966-2-1).
fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}
