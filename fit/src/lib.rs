//! genscan-fit: recovering generative models from point clouds
//! (Ramamoorthi & Arvo, "Creating Generative Models from Range Images",
//! SIGGRAPH 1999; equation numbers in comments are the paper's).
//!
//! The crate takes plain point slices and knows nothing about cameras.
//!
//! ```
//! use genscan_fit::truth;
//! let banana = truth::banana();
//! let mesh = banana.tessellate(32, 24);
//! assert_eq!(mesh.vertices.len(), 32 * 24);
//! ```
#![forbid(unsafe_code)]
// Validators are written `!(x > 0.0)` on purpose: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod composite;
pub mod dual;
pub mod error;
pub mod file;
pub mod hierarchy;
pub mod hierarchy_file;
mod lsq;
pub mod mesh;
pub mod metrics;
pub mod model;
pub mod objective;
pub mod optimize;
pub mod recognise;
pub mod spline;
pub mod superquadric_init;
pub mod superquadric_recovery;
pub mod truth;
pub mod visibility;

pub use dual::{Dual, Scalar};
pub use error::FitError;
pub use hierarchy::{Hierarchy, SlotSpec};
pub use mesh::TriangleMesh;
pub use model::{GenerativeModel, SlotValue};
pub use spline::BSpline;
pub use visibility::{Light, Sensor, VisibilityOptions};
