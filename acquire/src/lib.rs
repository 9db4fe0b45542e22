//! # genscan-acquire
//!
//! Capture folders (images + a small manifest) and the per-pixel decoding of
//! them: Gray-code structured light into projector coordinates, and
//! Bouguet–Perona shadow sweeps into shadow times. No geometry lives here.
//!
//! The manifest types in [`manifest`] are the contract between the synthetic
//! renderer (genscan-datasets), real rigs and the decoders: a capture the
//! renderer writes is read exactly like one from a camera.
#![forbid(unsafe_code)]

mod atomic;
pub mod capture;
mod error;
mod exr_header;
pub mod frames;
pub mod graycode;
pub mod manifest;
pub mod outputs;
pub mod shadow;

pub use atomic::write_atomic_with;
pub use capture::{toml_error_line, Capture};
pub use error::AcquireError;
pub use exr_header::{check_exr_size, sort_exr_attributes, MAX_EXR_PIXELS};
pub use frames::{list_images, load_frame, open_image, Frame};
pub use graycode::{
    Axis, CodeMaps, FileFrames, FrameRole, FrameSource, GrayCodeDecoder, GrayCodeLayout,
    LayoutOrder, MemoryFrames,
};
pub use manifest::{CaptureKind, CaptureManifest, GrayCodeManifest, ShadowManifest};
pub use outputs::{OutputSet, PendingOutputs};
