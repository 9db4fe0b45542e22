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
    /// An output path refused before any work, or an output that is an input.
    #[error("{path}: {reason}")]
    Output { path: PathBuf, reason: String },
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
    #[error("missing frames for the layout (it needs {expected}): {missing}")]
    MissingFrames { expected: usize, missing: String },
    /// A capture's image count does not fit its layout.
    #[error("{dir}: {images} images, the layout needs {needs} ({}): {layout}", count_difference(*images, *needs))]
    FrameCount {
        dir: String,
        images: usize,
        needs: usize,
        layout: String,
    },
    #[error("{frame}: {message}")]
    FrameMismatch { frame: String, message: String },
    #[error(
        "no pixel passes the contrast threshold {threshold} (best contrast {best:.4} on a 0–1 \
         scale, {source_of_contrast}); is the projector on and the exposure right?"
    )]
    NoContrast {
        threshold: f32,
        best: f32,
        source_of_contrast: String,
    },
    #[error("invalid decoder setting: {0}")]
    Setting(String),
    #[error("{path}: cannot write: {message}")]
    Write { path: PathBuf, message: String },
    #[error("a shadow sweep needs at least {needed} frames, found {found} frames")]
    TooFewFrames { found: usize, needed: usize },
    #[error("{frame}: image is {}x{}, expected {}x{} like the first frame", found.0, found.1, expected.0, expected.1)]
    FrameSize {
        frame: String,
        found: (u32, u32),
        expected: (u32, u32),
    },
    #[error("reference region `{region}`: {message}")]
    Region { region: String, message: String },
    #[error("reference region `{region}`: no shadow edge found in {frame}: {message}")]
    NoShadowEdge {
        region: String,
        frame: String,
        message: String,
    },
}

fn count_difference(images: usize, needs: usize) -> String {
    if images > needs {
        format!("{} too many", images - needs)
    } else {
        format!("{} too few", needs - images)
    }
}
