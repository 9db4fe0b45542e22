//! Shadow-sweep triangulation (Bouguet & Perona, "3D Photography on Your
//! Desk", ICCV 1998; DESIGN §5.3).
//!
//! Every frame's shadow plane comes from the shadow's edge lines on
//! reference planes: the plane through the lamp and the desk line (the 1998
//! desk + lamp method; one region suffices), or the plane through the lines
//! on two known planes (desk + back wall; no lamp needed, and the lamp is
//! then estimated as the point common to all shadow planes, and by default
//! used to constrain every plane, which also covers frames where only one
//! region still sees the line). A pixel's point is the intersection of its
//! camera ray with the plane at its sub-frame shadow time, interpolated
//! between frames; the entering and the leaving edge give two estimates that
//! must agree. Without reference regions the scanner chooses them on the
//! calibration's planes from the decoded times ([`RegionFinder`]).
//!
//! ```no_run
//! use genscan_reconstruct::shadow::{ShadowScanner, ShadowRegion};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let calib = genscan_calibration::Calibration::new(
//!     genscan_calibration::Camera::new(640, 480, 800.0, 800.0, 319.5, 239.5));
//! let files: Vec<std::path::PathBuf> = vec![/* frames in sweep order */];
//! let regions: Vec<ShadowRegion> = vec![/* boxes on named calibration planes */];
//! let scan = ShadowScanner::default().scan_files(&files, &regions, &calib)?;
//! println!("{} points", scan.range.valid_count());
//! # Ok(()) }
//! ```

mod planes;
mod regions;
mod triangulate;

pub use planes::{
    estimate_lamp, lerp_plane, plane_at, ray_of_undistorted, undistorted_pixel, LampEstimate,
    LampUse, RegionPlane, ShadowPlaneBuilder, ShadowPlanes,
};
pub use regions::{FoundRegion, FoundRegions, RegionFinder};
pub use triangulate::{
    ClipBox, ShadowRegion, ShadowScan, ShadowScanner, ShadowStats, ShadowTriangulator,
};
