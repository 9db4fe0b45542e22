//! Bouguet–Perona shadow sweeps (DESIGN §5.1): per-pixel shadow times and,
//! per frame, the shadow edge in each reference region.
//!
//! A stick's shadow sweeps the scene under a point lamp. For every pixel the
//! decoder finds `Imin`, `Imax` and the shadow threshold
//! `Ishadow = (Imin + Imax) / 2` (Bouguet & Perona 1998, §2.2), then the
//! sub-frame times at which the intensity crosses `Ishadow` going down (the
//! shadow *enters*) and going up (it *leaves*). For every frame it locates,
//! in each object-free reference region, the spatial shadow edges with
//! sub-pixel crossings and a robust line fit; reconstruct turns those lines
//! into shadow planes.
//!
//! Frames are streamed two or three times ([`ShadowDecoder::decode`]):
//! pass 1 gathers the extremes `Imin`/`Imax`; pass 2 (by default,
//! [`ShadowDecoder::robust_levels`]) replaces them by the means of the
//! clearly shadowed and clearly lit samples, which noise does not bias, and
//! measures each pixel's noise from the spread of its lit samples; the
//! last pass finds the crossings and the edges. A crossing is timed from
//! the shadow edge's sub-pixel positions around the pixel in the frames
//! before and after it (each position a line fit over the edge's ramp;
//! optionally four frames, [`ShadowDecoder::wide_timing`]), which also
//! predicts the time's standard deviation ([`ShadowTimes::sigma_enter`]). Memory holds a handful of
//! per-pixel arrays and at most four frames plus the prefetched ones, and
//! never grows with the number of frames (apart from the few numbers of
//! each frame's fitted lines).
//!
//! ```
//! use genscan_acquire::shadow::{ShadowDecoder, RegionSpec, ScanOrder};
//! use genscan_acquire::manifest::PixelBox;
//! use genscan_acquire::Frame;
//!
//! // A 40×20 sweep: a dark band 6 px wide moves right by 1.5 px per frame.
//! let (w, h, n) = (40u32, 20u32, 30usize);
//! let frame = |k: usize| {
//!     let front = -4.0 + 1.5 * k as f32; // leading edge (x)
//!     let data = (0..w * h)
//!         .map(|i| {
//!             let x = (i % w) as f32;
//!             let a = (front - x).clamp(0.0, 1.0) * (x + 6.0 - front).clamp(0.0, 1.0);
//!             0.9 - 0.7 * a
//!         })
//!         .collect();
//!     Ok(Frame { width: w, height: h, bit_depth: 8, data })
//! };
//! let region = RegionSpec {
//!     name: "desk".into(),
//!     area: PixelBox { x0: 2, y0: 0, x1: 37, y1: 5 },
//! };
//! let out = ShadowDecoder::default()
//!     .decode(n, frame, &[region], &|p| Some(p))
//!     .unwrap();
//! let t = out.times.t_enter[10 * w as usize + 20];
//! assert!(t.is_finite());
//! assert_eq!(out.regions[0].scan, ScanOrder::Rows);
//! ```

mod contrast;
mod decoder;
mod edges;
mod spatial;
mod times;

pub use contrast::{auto_contrast_threshold, MIN_AUTO_CONTRAST};
pub use decoder::{ShadowDecoder, ShadowDecoding};
pub use edges::{EdgeFinder, EdgeLine, RegionEdges, RegionSpec, ScanOrder};
pub use times::{read_times_exr, write_times_exr, ShadowTimes, TIMES_EXR_FORMAT};
