//! Wavefront OBJ for meshes: `v x y z`, `vn` when the mesh has normals, and
//! 1-based `f` lines (`f a//a b//b c//c` with normals).

use std::io::Write;
use std::path::Path;

use super::{format_err, write_atomic};
use crate::{ReconstructError, TriangleMesh};

/// Writes a triangle mesh as OBJ (atomically). The unit goes in a comment.
pub fn write_obj(path: impl AsRef<Path>, mesh: &TriangleMesh) -> Result<(), ReconstructError> {
    let path = path.as_ref();
    mesh.validate()
        .map_err(|m| format_err(path, format!("cannot write mesh: {m}")))?;
    let with_n = !mesh.vertices.normals.is_empty();
    write_atomic(path, |w| {
        writeln!(w, "# written by genscan; unit {}", mesh.vertices.unit)?;
        for p in &mesh.vertices.points {
            writeln!(w, "v {} {} {}", p.x, p.y, p.z)?;
        }
        for n in &mesh.vertices.normals {
            writeln!(w, "vn {} {} {}", n.x, n.y, n.z)?;
        }
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| i + 1);
            if with_n {
                writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
            } else {
                writeln!(w, "f {a} {b} {c}")?;
            }
        }
        Ok(())
    })
}
