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
    /// An input that must hold data holds none (empty cloud, all-NaN range
    /// image).
    #[error("{0}")]
    Empty(String),
    /// ICP found too few correspondences: the clouds do not overlap at the
    /// starting pose.
    #[error(
        "ICP: {source_name} does not overlap {target_name}: {matched} of {total} points have a \
         neighbour within {gate:.4} (need {needed}); check the initial pose or raise max_distance"
    )]
    NoOverlap {
        source_name: String,
        target_name: String,
        matched: usize,
        total: usize,
        needed: usize,
        gate: f64,
    },
    /// The correspondences do not constrain all six degrees of freedom.
    #[error("ICP: {0}")]
    Degenerate(String),
    #[error(transparent)]
    Calibration(#[from] genscan_calibration::CalibError),
    #[error(transparent)]
    Acquire(#[from] genscan_acquire::AcquireError),
}
