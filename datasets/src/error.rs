use std::path::PathBuf;

/// Everything that can go wrong while describing, rendering or writing a
/// synthetic capture. Variants name the file, field or frame at fault and
/// what was expected.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// Reading or writing a file failed at the OS level.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A scene file could not be parsed (syntax, unknown or missing fields).
    #[error("{path}: malformed scene: {message}")]
    SceneParse { path: PathBuf, message: String },
    /// A scene file declares a format or version this build does not read.
    #[error("{path}: unsupported scene format {found} (this build reads {expected})")]
    UnsupportedVersion {
        path: PathBuf,
        expected: String,
        found: String,
    },
    /// A scene is well-formed but physically or numerically invalid.
    #[error("invalid scene: {field}: {message}")]
    InvalidScene { field: String, message: String },
    /// A mesh file could not be read.
    #[error("{path}: cannot read mesh: {message}")]
    Mesh { path: PathBuf, message: String },
    /// An unknown preset name.
    #[error("unknown preset `{name}` for {kind} (available: {available})")]
    UnknownPreset {
        name: String,
        kind: String,
        available: String,
    },
    /// The scene lacks something this renderer needs (a projector for Gray
    /// code, a lamp and stick for a shadow sweep, …).
    #[error("a {renderer} render needs {what} in the scene")]
    Missing {
        renderer: &'static str,
        what: &'static str,
    },
    /// Encoding or decoding an image, EXR or text file failed.
    #[error("{path}: {message}")]
    Encode { path: PathBuf, message: String },
    /// A truth file is malformed.
    #[error("{path}: malformed truth: {message}")]
    Truth { path: PathBuf, message: String },
    /// The calibration crate rejected the rig or failed to write it.
    #[error(transparent)]
    Calibration(#[from] genscan_calibration::CalibError),
    /// The acquire crate failed to write a manifest.
    #[error(transparent)]
    Acquire(#[from] genscan_acquire::AcquireError),
    /// Seeded pose generation could not place a board in view.
    #[error("could not find {what} after {tries} tries: {message}")]
    Placement {
        what: String,
        tries: usize,
        message: String,
    },
}

impl DatasetError {
    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::InvalidScene {
            field: field.into(),
            message: message.into(),
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }
}
