//! The output folder of a scan: everything is built in a temporary folder
//! beside it and renamed into place at the end, so an interrupted or failed
//! run leaves nothing half-written and earlier results stay intact until the
//! new ones are complete.

use std::path::{Path, PathBuf};

/// A folder being filled; [`Staging::commit`] moves it into place.
pub struct Staging {
    target: PathBuf,
    tmp: tempfile::TempDir,
}

fn canon(p: &Path) -> Option<PathBuf> {
    std::fs::canonicalize(p).ok()
}

impl Staging {
    /// Checks the target and opens a temporary folder in its parent.
    /// `inputs` are files and folders the run reads: the target may not be
    /// one of them nor hold one (with `--force` it would be replaced).
    pub fn new(target: &Path, force: bool, inputs: &[PathBuf]) -> Result<Staging, String> {
        if target.as_os_str().is_empty() {
            return Err("the output folder path is empty: give -o DIR, the folder to write the results into".into());
        }
        if target.exists() {
            if !target.is_dir() {
                return Err(format!("{}: exists and is not a folder", target.display()));
            }
            let entries: Vec<String> = std::fs::read_dir(target)
                .map_err(|e| format!("{}: {e}", target.display()))?
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect();
            if !entries.is_empty() && !force {
                let mut shown = entries.clone();
                shown.sort();
                shown.truncate(3);
                return Err(format!(
                    "{}: the output folder already holds {} entr{} ({}{}); refusing to overwrite earlier \
                     results: choose another folder or pass --force to replace it",
                    target.display(),
                    entries.len(),
                    if entries.len() == 1 { "y" } else { "ies" },
                    shown.join(", "),
                    if entries.len() > 3 { ", …" } else { "" }
                ));
            }
            if let Some(t) = canon(target) {
                for i in inputs {
                    if let Some(c) = canon(i) {
                        if c.starts_with(&t) {
                            return Err(format!(
                                "{}: the output folder holds the input {}; choose another folder",
                                target.display(),
                                i.display()
                            ));
                        }
                    }
                }
            }
        }
        let parent = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
        let tmp = tempfile::Builder::new()
            .prefix(".genscan-partial-")
            .tempdir_in(parent)
            .map_err(|e| {
                format!(
                    "{}: cannot create a temporary folder: {e}",
                    parent.display()
                )
            })?;
        Ok(Staging {
            target: target.to_path_buf(),
            tmp,
        })
    }

    /// Where to write the results meanwhile.
    pub fn path(&self) -> &Path {
        self.tmp.path()
    }

    /// Moves the finished folder into place (replacing an earlier one,
    /// which is only removed once the new one is there).
    pub fn commit(self) -> Result<PathBuf, String> {
        let tmp = self.tmp.keep();
        let fail = |e: std::io::Error| format!("{}: {e}", self.target.display());
        if self.target.exists() {
            let parent = tmp.parent().unwrap_or(Path::new(".")).to_path_buf();
            let old = tempfile::Builder::new()
                .prefix(".genscan-old-")
                .tempdir_in(&parent)
                .map_err(fail)?
                .keep();
            // `old` is an empty folder: rename the earlier results over it.
            std::fs::remove_dir(&old).map_err(fail)?;
            std::fs::rename(&self.target, &old).map_err(fail)?;
            if let Err(e) = std::fs::rename(&tmp, &self.target) {
                let _ = std::fs::rename(&old, &self.target);
                let _ = std::fs::remove_dir_all(&tmp);
                return Err(fail(e));
            }
            let _ = std::fs::remove_dir_all(&old);
        } else if let Err(e) = std::fs::rename(&tmp, &self.target) {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(fail(e));
        }
        Ok(self.target)
    }
}

/// A tessellated model as a reconstruct mesh in `unit` (the fit crate keeps
/// its own minimal mesh type: it may not depend on reconstruct).
pub fn model_mesh(
    mesh: &genscan_fit::TriangleMesh,
    unit: &str,
) -> genscan_reconstruct::TriangleMesh {
    genscan_reconstruct::TriangleMesh {
        vertices: genscan_reconstruct::PointCloud {
            unit: unit.to_string(),
            ..genscan_reconstruct::PointCloud::from_points(
                mesh.vertices
                    .iter()
                    .map(|&p| nalgebra::Point3::from(p))
                    .collect(),
            )
        },
        triangles: mesh.triangles.clone(),
    }
}

/// Writes a tessellated model as PLY, OBJ or GLB by the file's extension.
pub fn write_model_mesh(
    mesh: &genscan_fit::TriangleMesh,
    unit: &str,
    path: &Path,
) -> Result<(), genscan_reconstruct::ReconstructError> {
    genscan_reconstruct::io::write_mesh(path, &model_mesh(mesh, unit), Default::default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_earlier_results_and_replaces_them_with_force() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("out");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("model.json"), "old").unwrap();
        let e = Staging::new(&out, false, &[]).err().unwrap();
        assert!(e.contains("--force") && e.contains("model.json"), "{e}");
        let s = Staging::new(&out, true, &[]).unwrap();
        std::fs::write(s.path().join("model.json"), "new").unwrap();
        s.commit().unwrap();
        assert_eq!(
            std::fs::read_to_string(out.join("model.json")).unwrap(),
            "new"
        );
        // Nothing but the result is left in the parent.
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_dropped_staging_leaves_nothing() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("out");
        {
            let s = Staging::new(&out, false, &[]).unwrap();
            std::fs::write(s.path().join("half"), "x").unwrap();
        }
        assert!(!out.exists());
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
        assert!(Staging::new(Path::new(""), false, &[]).is_err());
    }
}
