use std::path::PathBuf;

/// Errors of the acquire crate; each names the file, frame or field at fault.
#[derive(Debug, thiserror::Error)]
pub enum AcquireError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: cannot decode image: {message}")]
    Image { path: PathBuf, message: String },
    #[error("{path}: malformed manifest: {message}")]
    Manifest { path: PathBuf, message: String },
    #[error("{path}: unsupported manifest {found} (this build reads {expected})")]
    UnsupportedVersion {
        path: PathBuf,
        expected: String,
        found: String,
    },
    #[error("invalid layout: {0}")]
    Layout(String),
}
