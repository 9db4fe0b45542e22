//! Files: range images as OpenEXR ([`write_range_exr`], [`read_range_exr`]),
//! point clouds and meshes as PLY ([`write_ply`], [`read_ply`],
//! [`read_ply_scan`], [`write_mesh_ply`]), meshes as Wavefront OBJ
//! ([`write_obj`]) and meshes and clouds as glTF binary ([`write_glb`],
//! [`write_glb_cloud`]); [`write_mesh`] picks by the file's extension. Every writer goes through a temporary file in the target
//! folder that is renamed into place, so an interrupted run never leaves a
//! half-written file.
//!
//! ```
//! use genscan_reconstruct::io::{read_ply, write_ply, PlyFormat};
//! use genscan_reconstruct::PointCloud;
//! use nalgebra::Point3;
//!
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("cloud.ply");
//! let mut cloud = PointCloud::from_points(vec![Point3::new(1.0, 2.0, 3.0)]);
//! cloud.confidence = vec![0.5];
//! write_ply(&path, &cloud, PlyFormat::BinaryBigEndian).unwrap();
//! assert_eq!(read_ply(&path).unwrap(), cloud);
//! ```

mod exr;
mod glb;
mod obj;
mod ply;

use std::io::BufWriter;
use std::path::Path;

pub use self::exr::{
    read_range_exr, write_range_exr, write_range_exr_with, ExrCompression, RANGE_EXR_FORMAT,
    RANGE_EXR_VERSION,
};
pub use self::glb::{glb_bytes, metres_per_unit, write_glb, write_glb_cloud, GlbFrame};
pub use self::obj::write_obj;
pub use self::ply::{
    read_ply, read_ply_mesh, read_ply_scan, write_mesh_ply, write_ply, PlyFormat, PlyScan,
    RangeGrid,
};

use crate::{ReconstructError, TriangleMesh};

/// Mesh files genscan writes, by extension.
pub const MESH_EXTENSIONS: &str = ".ply, .obj or .glb";
/// The extensions [`write_mesh`] writes, lower case.
pub const MESH_FILE_EXTENSIONS: &[&str] = &["ply", "obj", "glb"];

/// Writes a mesh as PLY (`ply_format`), OBJ or GLB (OpenCV camera frame)
/// by the file's extension.
pub fn write_mesh(
    path: impl AsRef<Path>,
    mesh: &TriangleMesh,
    ply_format: PlyFormat,
) -> Result<(), ReconstructError> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("ply") => write_mesh_ply(path, mesh, ply_format),
        Some("obj") => write_obj(path, mesh),
        Some("glb") => write_glb(path, mesh, GlbFrame::OpenCvCamera),
        _ => Err(format_err(
            path,
            format!("unknown mesh file kind: expected a name ending in {MESH_EXTENSIONS}"),
        )),
    }
}

/// Writes `path` atomically: `write` fills a buffered temporary file in the
/// same folder, which is flushed, synced and renamed over `path` only when
/// everything succeeded.
pub(crate) fn write_atomic<F>(path: &Path, write: F) -> Result<(), ReconstructError>
where
    F: FnOnce(&mut BufWriter<&mut std::fs::File>) -> std::io::Result<()>,
{
    genscan_acquire::write_atomic_with(path, write).map_err(|source| ReconstructError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads a whole input file, naming it in the error.
pub(crate) fn read_all(path: &Path) -> Result<Vec<u8>, ReconstructError> {
    std::fs::read(path).map_err(|source| ReconstructError::Io {
        path: path.to_path_buf(),
        source,
    })
}

pub(crate) fn format_err(path: &Path, message: impl Into<String>) -> ReconstructError {
    ReconstructError::Format {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

#[cfg(test)]
mod tests;
