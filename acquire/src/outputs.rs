//! All-or-nothing outputs of one command: every output path is checked
//! before the work starts (its folder exists, it is not a folder, its
//! extension names a format that is written, it is not one of the inputs),
//! and the files are committed together at the end, so a command that fails
//! halfway (a side output into a missing folder, a full disk) leaves every
//! earlier file exactly as it was.
//!
//! While an [`OutputSet`] is [`begun`](OutputSet::begin), every
//! [`write_atomic_with`](crate::write_atomic_with) to one of its paths, from
//! any crate and any thread, writes its temporary file as usual but leaves it
//! unrenamed; [`PendingOutputs::commit`] renames them all, and dropping the
//! [`PendingOutputs`] without committing removes them. Writers keep taking
//! plain paths (and name the real path in their errors); only the binary
//! that owns the process begins a set.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use crate::AcquireError;

/// The outputs a command is about to write.
#[derive(Debug, Default)]
pub struct OutputSet {
    files: Vec<(PathBuf, PathBuf)>,
}

/// Files written for an [`OutputSet`] but not yet renamed into place.
#[derive(Debug)]
pub struct PendingOutputs {
    _private: (),
}

/// A temporary file waiting for its rename over `target`.
struct Staged {
    target: PathBuf,
    file: tempfile::TempPath,
}

/// The paths of the begun set (resolved as [`resolve`] does) and the
/// files staged for them so far. One per process: the binary runs one
/// command.
struct Deferred {
    targets: Vec<PathBuf>,
    staged: Vec<Staged>,
}

static DEFERRED: Mutex<Option<Deferred>> = Mutex::new(None);

fn deferred() -> MutexGuard<'static, Option<Deferred>> {
    // A panic while holding the lock leaves plain data behind: keep using it.
    DEFERRED.lock().unwrap_or_else(|e| e.into_inner())
}

fn refuse(path: &Path, reason: impl Into<String>) -> AcquireError {
    AcquireError::Output {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// `path` made absolute with its folder canonicalised and its file name
/// kept, so two spellings of one output compare equal; `None` when the
/// folder does not exist.
pub(crate) fn resolve(path: &Path) -> Option<PathBuf> {
    let name = path.file_name()?;
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    Some(std::fs::canonicalize(parent).ok()?.join(name))
}

impl OutputSet {
    pub fn new() -> OutputSet {
        OutputSet::default()
    }

    /// Declares the output `path`, refusing now what would fail later: a
    /// folder that does not exist, a path that is a folder, the same path
    /// twice, or an extension not among `extensions` (compared without case;
    /// empty accepts any). `what` names the output in the messages (`-o`,
    /// `--ply`).
    pub fn file(
        &mut self,
        path: &Path,
        what: &str,
        extensions: &[&str],
    ) -> Result<&mut OutputSet, AcquireError> {
        if path.as_os_str().is_empty() || path.file_name().is_none() {
            return Err(refuse(path, format!("{what}: expected a file name")));
        }
        if !extensions.is_empty() {
            let ext = path
                .extension()
                .and_then(|e| e.to_str())
                .map(|e| e.to_ascii_lowercase());
            if !ext.is_some_and(|e| extensions.contains(&e.as_str())) {
                let list: Vec<String> = extensions.iter().map(|e| format!(".{e}")).collect();
                return Err(refuse(
                    path,
                    format!(
                        "{what}: unsupported file kind; expected a name ending in {}",
                        list.join(", ")
                    ),
                ));
            }
        }
        if path.is_dir() {
            return Err(refuse(
                path,
                format!("{what}: is a folder; give a file name"),
            ));
        }
        let target = crate::atomic::through_links(path).map_err(|source| AcquireError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let Some(resolved) = resolve(&target) else {
            let parent = target.parent().unwrap_or(Path::new("."));
            return Err(refuse(
                path,
                format!("{what}: the folder {} does not exist", parent.display()),
            ));
        };
        if self.files.iter().any(|(_, r)| *r == resolved) {
            return Err(refuse(path, format!("{what}: names an output twice")));
        }
        self.files.push((path.to_path_buf(), resolved));
        Ok(self)
    }

    /// Refuses an output that is one of the `inputs` files, compared after
    /// canonicalisation so links and `..` cannot hide it.
    pub fn refuse_inputs<'a>(
        &self,
        inputs: impl IntoIterator<Item = &'a Path>,
    ) -> Result<(), AcquireError> {
        let inputs: Vec<PathBuf> = inputs
            .into_iter()
            .filter_map(|i| std::fs::canonicalize(i).ok())
            .collect();
        for (given, resolved) in &self.files {
            let real = std::fs::canonicalize(resolved).unwrap_or_else(|_| resolved.clone());
            if inputs.contains(&real) {
                return Err(refuse(
                    given,
                    "is also an input; refusing to overwrite it (choose another output name)",
                ));
            }
        }
        Ok(())
    }

    /// Starts deferring the writes to the declared paths until
    /// [`PendingOutputs::commit`]. Refused while another set is pending.
    pub fn begin(self) -> Result<PendingOutputs, AcquireError> {
        let mut d = deferred();
        if d.is_some() {
            let first = self
                .files
                .first()
                .map(|(p, _)| p.clone())
                .unwrap_or_default();
            return Err(refuse(
                &first,
                "another set of outputs is still pending in this process",
            ));
        }
        *d = Some(Deferred {
            targets: self.files.into_iter().map(|(_, r)| r).collect(),
            staged: Vec::new(),
        });
        Ok(PendingOutputs { _private: () })
    }
}

impl PendingOutputs {
    /// Renames every staged file into place, all or none: each target that
    /// already exists is first kept under a hard link beside it, and when a
    /// later rename fails the earlier ones are undone from those links (a
    /// new target removed) before the error is returned. Each rename stays
    /// in its folder, so each is atomic on its own.
    pub fn commit(self) -> Result<(), AcquireError> {
        let staged = deferred().take().map(|d| d.staged).unwrap_or_default();
        let mut done: Vec<(PathBuf, Option<tempfile::TempPath>)> = Vec::new();
        for s in staged {
            let kept = match keep_old(&s.target) {
                Ok(kept) => kept,
                Err(source) => {
                    undo(done);
                    return Err(AcquireError::Io {
                        path: s.target.clone(),
                        source,
                    });
                }
            };
            if let Err(e) = s.file.persist(&s.target) {
                undo(done);
                return Err(AcquireError::Io {
                    path: s.target.clone(),
                    source: e.error,
                });
            }
            done.push((s.target, kept));
        }
        // The kept links are removed as `done` drops.
        Ok(())
    }
}

/// A hard link to the existing file at `target` under a temporary name in
/// its folder (`None` when there is no file yet), removed when dropped.
fn keep_old(target: &Path) -> std::io::Result<Option<tempfile::TempPath>> {
    if !target.is_file() {
        return Ok(None);
    }
    let dir = target.parent().unwrap_or(Path::new("."));
    // Reserve a free name, then put the link there in its place.
    let name = tempfile::Builder::new()
        .prefix(".genscan-old")
        .tempfile_in(dir)?
        .into_temp_path();
    std::fs::remove_file(&name)?;
    std::fs::hard_link(target, &name)?;
    Ok(Some(name))
}

/// Puts back what the committed renames replaced: the kept file where there
/// was one, nothing where there was none. Best effort: the commit's own
/// error is the one reported.
fn undo(done: Vec<(PathBuf, Option<tempfile::TempPath>)>) {
    for (target, kept) in done.into_iter().rev() {
        match kept {
            Some(old) => {
                let _ = old.persist(&target);
            }
            None => {
                let _ = std::fs::remove_file(&target);
            }
        }
    }
}

impl Drop for PendingOutputs {
    /// Without a commit the staged files are removed (their `TempPath`s
    /// delete them) and the targets stay as they were.
    fn drop(&mut self) {
        deferred().take();
    }
}

/// Called by the atomic writer with a finished temporary file: keeps it
/// for the pending set when `target` is one of its outputs, or hands it
/// back to be renamed now.
pub(crate) fn stage(target: &Path, file: tempfile::TempPath) -> Result<(), tempfile::TempPath> {
    let Some(resolved) = resolve(target) else {
        return Err(file);
    };
    let mut d = deferred();
    let Some(d) = d.as_mut().filter(|d| d.targets.contains(&resolved)) else {
        return Err(file);
    };
    d.staged.retain(|s| s.target != resolved);
    d.staged.push(Staged {
        target: resolved,
        file,
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    // The deferral is per process: the tests that begin a set run in one
    // test so they never overlap.
    #[test]
    fn outputs_are_committed_together_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.exr");
        let b = dir.path().join("b.ply");
        std::fs::write(&a, b"old a").unwrap();
        let write = |p: &Path, s: &[u8]| crate::write_atomic_with(p, |w| w.write_all(s));

        // A failure after the first write leaves the first file untouched.
        let mut set = OutputSet::new();
        set.file(&a, "-o", &["exr"]).unwrap();
        set.file(&b, "--ply", &["ply"]).unwrap();
        let pending = set.begin().unwrap();
        write(&a, b"new a").unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"old a");
        drop(pending);
        assert_eq!(std::fs::read(&a).unwrap(), b"old a");
        assert!(!b.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);

        // A commit renames both.
        let mut set = OutputSet::new();
        set.file(&a, "-o", &["exr"]).unwrap();
        set.file(&b, "--ply", &["ply"]).unwrap();
        let pending = set.begin().unwrap();
        write(&a, b"new a").unwrap();
        write(&b, b"new b").unwrap();
        // Paths outside the set are written at once.
        write(&dir.path().join("c"), b"c").unwrap();
        assert!(!b.exists());
        pending.commit().unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"new a");
        assert_eq!(std::fs::read(&b).unwrap(), b"new b");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);

        // A rename that fails during the commit undoes the earlier ones: the
        // second output's folder vanishes after both were written.
        let second = dir.path().join("second");
        std::fs::create_dir(&second).unwrap();
        let d = second.join("d.ply");
        let mut set = OutputSet::new();
        set.file(&a, "-o", &["exr"]).unwrap();
        set.file(&b, "--ply", &["ply"]).unwrap();
        set.file(&d, "--mesh", &["ply"]).unwrap();
        let new_c = dir.path().join("new.exr");
        set.file(&new_c, "--extra", &["exr"]).unwrap();
        let pending = set.begin().unwrap();
        write(&a, b"newer a").unwrap();
        write(&new_c, b"new c").unwrap();
        write(&d, b"new d").unwrap();
        std::fs::remove_dir_all(&second).unwrap();
        assert!(pending.commit().is_err());
        assert_eq!(std::fs::read(&a).unwrap(), b"new a");
        assert_eq!(std::fs::read(&b).unwrap(), b"new b");
        assert!(!new_c.exists());
        // Nothing but the three earlier files is left.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);
    }

    #[test]
    fn output_paths_are_checked_before_any_work() {
        let dir = tempfile::tempdir().unwrap();
        let mut set = OutputSet::new();
        let e = set
            .file(&dir.path().join("missing/x.ply"), "--ply", &["ply"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("missing/x.ply") && e.contains("does not exist"),
            "{e}"
        );
        let e = set.file(dir.path(), "-o", &[]).unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
        let e = set
            .file(&dir.path().join("m.stl"), "-o", &["ply", "obj", "glb"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.stl") && e.contains(".ply, .obj, .glb"), "{e}");
        set.file(&dir.path().join("m.PLY"), "-o", &["ply"]).unwrap();
        let e = set
            .file(&dir.path().join("./m.PLY"), "--mesh", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("twice"), "{e}");
    }

    #[test]
    fn an_output_that_is_an_input_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.exr");
        std::fs::write(&input, b"input").unwrap();
        let mut set = OutputSet::new();
        set.file(&dir.path().join(".").join("in.exr"), "-o", &["exr"])
            .unwrap();
        let e = set
            .refuse_inputs([input.as_path()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("in.exr") && e.contains("input"), "{e}");
        let mut other = OutputSet::new();
        other
            .file(&dir.path().join("out.exr"), "-o", &["exr"])
            .unwrap();
        other.refuse_inputs([input.as_path()]).unwrap();
    }
}
