//! # genscan-reconstruct
//!
//! From per-pixel codes to 3-D: triangulation against projector rays or
//! shadow planes, [`RangeImage`]s and [`PointCloud`]s, their files (EXR, PLY,
//! OBJ), filtering, normals, meshing and multi-view merging.
#![forbid(unsafe_code)]

mod cloud;
mod error;
mod range;

pub use cloud::PointCloud;
pub use error::ReconstructError;
pub use range::RangeImage;
