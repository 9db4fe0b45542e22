use std::path::PathBuf;

/// Everything that can go wrong in this crate. Variants carry what the user
/// needs to fix the input: the file, the field, what was expected and found.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// Reading or writing a file failed at the OS level.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file could not be parsed at all (syntax), with a location when known.
    #[error("{path}: malformed {format}: {message}")]
    Parse {
        path: PathBuf,
        format: &'static str,
        message: String,
    },
    /// A required field is absent.
    #[error("{path}: missing field `{field}`")]
    MissingField { path: PathBuf, field: String },
    /// A field holds a value outside what is allowed.
    #[error("{path}: field `{field}`: expected {expected}, found {found}")]
    InvalidField {
        path: PathBuf,
        field: String,
        expected: String,
        found: String,
    },
    /// The file declares a format name or version this build does not read.
    #[error("{path}: unsupported format {found} (this build reads {expected})")]
    UnsupportedVersion {
        path: PathBuf,
        expected: String,
        found: String,
    },
    /// A model parameter (not from a file) is out of range.
    #[error("invalid {what}: {message}")]
    InvalidModel { what: String, message: String },
    /// Undistortion did not converge: the distortion is not invertible here.
    #[error("pixel ({u:.3}, {v:.3}) cannot be undistorted: {message}")]
    NotInvertible { u: f64, v: f64, message: String },
    /// A point cannot be projected (behind or on the camera plane).
    #[error("point ({x:.3}, {y:.3}, {z:.3}) is not in front of the camera")]
    BehindCamera { x: f64, y: f64, z: f64 },
    /// A ray is parallel to a plane (or nearly so).
    #[error("ray is parallel to the plane")]
    ParallelRay,
}
