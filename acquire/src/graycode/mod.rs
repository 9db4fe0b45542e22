//! Gray-code structured light: the pattern layouts, the images to project,
//! the robust per-pixel decoder with sub-pixel stripe-edge refinement, and
//! the codes file (EXR).
//!
//! ```
//! use genscan_acquire::graycode::{GrayCodeDecoder, GrayCodeLayout, MemoryFrames};
//!
//! // A synthetic capture: camera pixel (x, y) sees projector point (0.6·x + 2, 0.5·y + 1).
//! let layout = GrayCodeLayout::opencv(64, 32);
//! let frames = MemoryFrames::render(&layout, 96, 48, 4, |x, y| (0.6 * x + 2.0, 0.5 * y + 1.0));
//! let codes = GrayCodeDecoder::default().decode(&layout, &frames).unwrap();
//! // Sub-pixel: not whole projector columns.
//! let col = codes.column_at(50, 20).unwrap();
//! assert!((col - 32.0).abs() < 0.25, "{col}");
//! let row = codes.row_at(50, 20).unwrap();
//! assert!((row - 11.0).abs() < 0.25, "{row}");
//! ```

mod codes_file;
mod decode;
mod frame_stats;
mod layout;
mod names;
mod pattern;
mod source;
mod subpixel;

pub use codes_file::{read_codes_exr, write_codes_exr};
pub use decode::{CodeMaps, DecodeStats, GrayCodeDecoder, RobustClassification};
pub use frame_stats::FrameStats;
pub use layout::{Axis, BitOrder, Code, FrameRole, GrayCodeLayout, LayoutOrder};
pub use names::FrameNames;
pub use pattern::{pattern_image, pattern_image_16};
pub use source::{
    check_complete, describe_layout, describe_role, FileFrames, FrameSource, MemoryFrames,
};
pub use subpixel::SubpixelRefinement;

#[cfg(test)]
mod layout_tests;
#[cfg(test)]
mod tests;
