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
    /// A field is present but unusable (wrong type, wrong shape, ...).
    #[error("{path}: field `{field}`: {message}")]
    Field {
        path: PathBuf,
        field: String,
        message: String,
    },
    /// The file name does not tell which calibration format it holds.
    #[error(
        "{path}: unknown calibration file type (expected .calib.json, .json, .yml, .yaml, .xml or a Bouguet .m)"
    )]
    UnknownFileType { path: PathBuf },
    /// A model read from a file breaks an invariant (see `Calibration::validate`).
    #[error("{path}: {source}")]
    InFile {
        path: PathBuf,
        #[source]
        source: Box<CalibError>,
    },
    /// An image could not be read or decoded.
    #[error("{path}: {message}")]
    Image { path: PathBuf, message: String },
    /// The checkerboard was not found in an image.
    #[error("{image}: no {cols}x{rows} checkerboard (inner corners) found{detail}")]
    BoardNotFound {
        image: String,
        cols: usize,
        rows: usize,
        /// What was seen instead and a hint, starting with "; " (or empty).
        detail: String,
    },
    /// More than one board of the size given is in view.
    #[error("{image}: {count} {cols}x{rows} checkerboards in view; show one board per image")]
    SeveralBoards {
        image: String,
        cols: usize,
        rows: usize,
        count: usize,
    },
    /// Calibration input that cannot give a result (too few views, sizes
    /// differ, ...).
    #[error("{0}")]
    Input(String),
    /// Reading or decoding a capture failed.
    #[error(transparent)]
    Acquire(#[from] genscan_acquire::AcquireError),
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
