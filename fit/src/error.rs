//! The crate's one error type.

use std::path::PathBuf;

/// Everything that can go wrong while fitting, loading or writing models.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// The point cloud cannot be fitted (too few points, NaN, degenerate).
    #[error("bad point cloud: {0}")]
    BadPoints(String),
    /// A hierarchy name that is not registered.
    #[error("unknown hierarchy `{name}`; known hierarchies: {known}")]
    UnknownHierarchy { name: String, known: String },
    /// A hierarchy description that is inconsistent.
    #[error("invalid hierarchy `{name}`: {reason}")]
    InvalidHierarchy { name: String, reason: String },
    /// A curve with a broken structure.
    #[error("invalid curve: {0}")]
    InvalidCurve(String),
    /// A model whose slots do not match its hierarchy, or with bad values.
    #[error("invalid model: {0}")]
    InvalidModel(String),
    /// An option outside its range.
    #[error("invalid option {name}: {reason}")]
    InvalidOption { name: &'static str, reason: String },
    /// A model file that cannot be read.
    #[error("{}: {reason}", path.display())]
    ModelFile { path: PathBuf, reason: String },
    /// A model file written by a newer genscan.
    #[error("{}: model file version {found} is newer than this genscan supports ({supported})", path.display())]
    NewerVersion {
        path: PathBuf,
        found: u32,
        supported: u32,
    },
    /// A hierarchy file (TOML) that is malformed or inconsistent; `line`
    /// and `column` are 1-based, `key` the dotted key it concerns.
    #[error("{file}:{line}:{column}: {key}: {reason}")]
    HierarchyFile {
        file: String,
        line: usize,
        column: usize,
        key: String,
        reason: String,
    },
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}
