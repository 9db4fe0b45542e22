//! # genscan-reconstruct
//!
//! From per-pixel codes to 3-D: triangulation against projector rays or
//! shadow planes, [`RangeImage`]s and [`PointCloud`]s, their files (EXR, PLY,
//! OBJ), filtering, normals, meshing and multi-view merging.
#![forbid(unsafe_code)]

mod cloud;
mod error;
pub mod filters;
pub mod icp;
pub mod io;
pub mod merge;
mod mesh;
pub mod meshing;
pub mod normals;
pub mod poses;
mod range;
pub mod segment;
pub mod shadow;
pub mod spatial;
pub mod structured;
pub mod synthetic;

pub use cloud::PointCloud;
pub use error::ReconstructError;
pub use mesh::TriangleMesh;
pub use range::{RangeImage, RangeLight};
pub use structured::{ProcamTriangulator, TriangulationStats};
