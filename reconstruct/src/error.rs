use std::path::PathBuf;

/// Errors of the reconstruct crate; each names the file or input at fault.
#[derive(Debug, thiserror::Error)]
pub enum ReconstructError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Calibration(#[from] genscan_calibration::CalibError),
    #[error(transparent)]
    Acquire(#[from] genscan_acquire::AcquireError),
}
