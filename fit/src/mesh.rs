//! Triangle meshes from tessellated models and small OBJ / PLY writers
//! (fit may not depend on reconstruct, so these live here; they are kept
//! minimal: positions and triangles only).

use std::io::Write;
use std::path::Path;

use crate::error::FitError;

/// An indexed triangle mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriangleMesh {
    pub vertices: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// Wavefront OBJ text (1-based indices).
    pub fn to_obj(&self) -> String {
        let mut s = String::with_capacity(40 * (self.vertices.len() + self.triangles.len()));
        s.push_str("# genscan generative model tessellation\n");
        for v in &self.vertices {
            s.push_str(&format!("v {} {} {}\n", v[0], v[1], v[2]));
        }
        for t in &self.triangles {
            s.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
        }
        s
    }

    /// Binary little-endian PLY bytes (float vertices, uchar/int faces).
    pub fn to_ply(&self) -> Vec<u8> {
        let header = format!(
            "ply\nformat binary_little_endian 1.0\ncomment genscan generative model tessellation\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
            self.vertices.len(),
            self.triangles.len()
        );
        let mut b = header.into_bytes();
        for v in &self.vertices {
            for x in v {
                b.extend_from_slice(&(*x as f32).to_le_bytes());
            }
        }
        for t in &self.triangles {
            b.push(3);
            for i in t {
                b.extend_from_slice(&(*i as i32).to_le_bytes());
            }
        }
        b
    }

    /// Writes OBJ or PLY by the file's extension, atomically.
    pub fn write(&self, path: &Path) -> Result<(), FitError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        let bytes = match ext.as_deref() {
            Some("obj") => self.to_obj().into_bytes(),
            Some("ply") => self.to_ply(),
            _ => {
                return Err(FitError::ModelFile {
                    path: path.into(),
                    reason: "mesh output must end in .obj or .ply".into(),
                })
            }
        };
        write_atomic(path, &bytes)
    }
}

/// Writes `bytes` to a temporary file beside `path`, then renames it, as
/// if written in place: a new file gets the umask's mode, an existing one
/// keeps its mode, a symbolic link keeps pointing at its (replaced) target.
/// (`fit` depends on no other crate, so it cannot share acquire's writer.)
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FitError> {
    let io = |source| FitError::Io {
        path: path.into(),
        source,
    };
    let target = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    let dir = target
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let existing = std::fs::metadata(&target).ok().filter(|m| m.is_file());
    let mut builder = tempfile::Builder::new();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder.tempfile_in(dir).map_err(io)?;
    tmp.write_all(bytes).map_err(io)?;
    if let Some(m) = existing {
        tmp.as_file().set_permissions(m.permissions()).map_err(io)?;
    }
    tmp.persist(&target).map_err(|e| io(e.error))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_and_ply_have_the_counts() {
        let m = TriangleMesh {
            vertices: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]],
        };
        let obj = m.to_obj();
        assert_eq!(obj.lines().filter(|l| l.starts_with("v ")).count(), 3);
        assert!(obj.contains("f 1 2 3"));
        let ply = m.to_ply();
        let text = String::from_utf8_lossy(&ply[..ply.len().min(400)]);
        assert!(text.contains("element vertex 3") && text.contains("element face 1"));
        let hdr = text.find("end_header\n").unwrap() + 11;
        assert_eq!(ply.len(), hdr + 3 * 12 + 13);
    }
}
