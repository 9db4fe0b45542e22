//! Ray–plane triangulation of shadow times, and the whole scan pipeline.

use std::path::PathBuf;

use genscan_acquire::manifest::PixelBox;
use genscan_acquire::shadow::{
    RegionEdges, RegionSpec, ShadowDecoder, ShadowDecoding, ShadowTimes,
};
use genscan_acquire::AcquireError;
use genscan_calibration::{Calibration, Camera, Pose};
use nalgebra::{Point2, Point3};
use rayon::prelude::*;
use serde::Serialize;

use super::planes::{plane_at, undistorted_pixel, RegionPlane, ShadowPlaneBuilder, ShadowPlanes};
use super::regions::{FoundRegions, RegionFinder};
use crate::{RangeImage, ReconstructError};

/// An axis-aligned box in some frame: points outside are dropped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClipBox {
    /// `T_cam_box`: box coordinates into the camera frame (identity = the
    /// box is in the camera frame).
    pub pose: Pose,
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl ClipBox {
    /// From the manifest's `[xmin, ymin, zmin, xmax, ymax, zmax]`.
    pub fn from_array(a: [f64; 6], pose: Pose) -> Result<Self, ReconstructError> {
        if !a.iter().all(|v| v.is_finite()) || a[0] > a[3] || a[1] > a[4] || a[2] > a[5] {
            return Err(ReconstructError::Invalid(format!(
                "clip box {a:?} must be finite with min ≤ max on every axis"
            )));
        }
        Ok(Self {
            pose,
            min: [a[0], a[1], a[2]],
            max: [a[3], a[4], a[5]],
        })
    }

    pub fn contains(&self, p_cam: &Point3<f64>) -> bool {
        let q = self.pose.inverse().apply(p_cam);
        (0..3).all(|i| q[i] >= self.min[i] && q[i] <= self.max[i])
    }
}

/// Ray–plane triangulation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadowTriangulator {
    /// Largest distance between the entering and the leaving estimate of a
    /// pixel (calibration units); farther apart, the pixel is rejected.
    pub max_enter_leave_distance: f64,
    /// Agreement of the entering and leaving estimates against their
    /// predicted spread: a pixel is rejected when they differ by more than
    /// this many standard deviations of the difference, predicted from its
    /// times' deviations and the planes' motion, plus the spread all
    /// pixels share (the planes' own errors, estimated robustly from the
    /// differences over the image). Needs the decoder's predicted
    /// deviations; `None`, or where they are unknown, only the fixed
    /// distance applies. Off by default: on noise-free renders the
    /// predicted noise is near zero and the planes' errors vary over the
    /// image more than one shared spread describes, so it rejected good
    /// pixels.
    pub agreement_sigmas: Option<f64>,
    /// Whether a pixel with only one of the two estimates gets a point.
    pub accept_single: bool,
    /// Minimum contrast (0–1) for a pixel to be triangulated.
    pub contrast_threshold: f32,
    pub clip: Option<ClipBox>,
    /// Reject a pixel whose entering time differs from the median of its
    /// 8 neighbours' by more than this many frames (a crossing picked from
    /// the wrong dip); `None` keeps every pixel.
    pub max_time_jump: Option<f32>,
}

impl Default for ShadowTriangulator {
    fn default() -> Self {
        Self {
            max_enter_leave_distance: 2.0,
            agreement_sigmas: None,
            accept_single: true,
            contrast_threshold: 0.1,
            clip: None,
            max_time_jump: Some(1.5),
        }
    }
}

/// What happened to the pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ShadowStats {
    /// Pixels with at least one shadow time.
    pub timed: usize,
    /// Points from both edges (merged).
    pub both: usize,
    /// Points from one edge only.
    pub single: usize,
    /// Rejected: entering and leaving estimates disagreed.
    pub disagree: usize,
    /// Rejected: outside the clip box.
    pub clipped: usize,
    /// Rejected: no plane at the pixel's time (outside the planes' frames).
    pub no_plane: usize,
    /// Rejected: shadow time far from its neighbours'.
    pub outlier: usize,
}

/// Whether a pixel's shadow times (entering, or leaving where it has no
/// entering time) differ from the median of its neighbours' by more than
/// `jump` frames. Pixels with fewer than 3 timed neighbours are kept.
fn outlier_time(times: &ShadowTimes, x: usize, y: usize, jump: f32) -> bool {
    let (w, h) = (times.width as usize, times.height as usize);
    for t in [&times.t_enter, &times.t_leave] {
        let c = t[y * w + x];
        if !c.is_finite() {
            continue;
        }
        let mut nb = [0.0f32; 8];
        let mut k = 0;
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let (xx, yy) = (x as i64 + dx, y as i64 + dy);
                if (dx, dy) == (0, 0) || xx < 0 || yy < 0 || xx >= w as i64 || yy >= h as i64 {
                    continue;
                }
                let v = t[yy as usize * w + xx as usize];
                if v.is_finite() {
                    nb[k] = v;
                    k += 1;
                }
            }
        }
        if k < 3 {
            continue;
        }
        let s = &mut nb[..k];
        s.sort_by(f32::total_cmp);
        if (c - s[k / 2]).abs() > jump {
            return true;
        }
    }
    false
}

impl ShadowTriangulator {
    /// Triangulates every pixel of `times` against `planes`.
    pub fn triangulate(
        &self,
        camera: &Camera,
        times: &ShadowTimes,
        planes: &ShadowPlanes,
        unit: &str,
    ) -> Result<(RangeImage, ShadowStats), ReconstructError> {
        if (times.width, times.height) != (camera.width, camera.height) {
            return Err(ReconstructError::Invalid(format!(
                "shadow times are {}x{} but the camera is {}x{}",
                times.width, times.height, camera.width, camera.height
            )));
        }
        let d = self.max_enter_leave_distance;
        if d.is_nan() || d <= 0.0 {
            return Err(ReconstructError::Invalid(format!(
                "entering/leaving tolerance {} must be positive",
                self.max_enter_leave_distance
            )));
        }
        let w = times.width as usize;
        let mut range = RangeImage::empty(times.width, times.height);
        range.camera = Some(*camera);
        // The lamp the planes were constrained by (or estimated), if any.
        range.light = planes
            .lamp
            .or_else(|| {
                planes
                    .lamp_estimate
                    .as_ref()
                    .filter(|e| e.determined)
                    .map(|e| e.position)
            })
            .map(crate::RangeLight::lamp);
        range.unit = unit.to_string();
        let mut lum = vec![0.0f32; range.len()];
        let shared = self.shared_spread(camera, times, planes);
        let stats = range
            .points
            .par_chunks_mut(w)
            .zip(range.confidence.par_chunks_mut(w))
            .zip(lum.par_chunks_mut(w))
            .enumerate()
            .map(|(y, ((pts, conf), lum))| {
                let mut st = ShadowStats::default();
                for x in 0..w {
                    let i = y * w + x;
                    lum[x] = times.imax[i];
                    let (te, tl) = (times.t_enter[i], times.t_leave[i]);
                    if !(te.is_finite() || tl.is_finite())
                        || times.contrast(i) < self.contrast_threshold
                    {
                        continue;
                    }
                    st.timed += 1;
                    if let Some(j) = self.max_time_jump {
                        if outlier_time(times, x, y, j) {
                            st.outlier += 1;
                            continue;
                        }
                    }
                    let Some(e) = estimates(camera, times, planes, x, y) else {
                        continue;
                    };
                    let Some((p, c, both)) = self.decide(&e, shared, &mut st) else {
                        continue;
                    };
                    if let Some(cb) = &self.clip {
                        if !cb.contains(&p) {
                            st.clipped += 1;
                            if both {
                                st.both -= 1;
                            } else {
                                st.single -= 1;
                            }
                            continue;
                        }
                    }
                    pts[x] = [p.x as f32, p.y as f32, p.z as f32];
                    conf[x] = c;
                }
                st
            })
            .reduce(ShadowStats::default, |a, b| ShadowStats {
                timed: a.timed + b.timed,
                both: a.both + b.both,
                single: a.single + b.single,
                disagree: a.disagree + b.disagree,
                clipped: a.clipped + b.clipped,
                no_plane: a.no_plane + b.no_plane,
                outlier: a.outlier + b.outlier,
            });
        range.luminance = Some(lum);
        Ok((range, stats))
    }
}

/// A pixel's entering and leaving points and their predicted standard
/// deviations along the ray (calibration units; NaN where unknown).
struct Estimates {
    enter: Option<Point3<f64>>,
    leave: Option<Point3<f64>>,
    sigma_enter: f64,
    sigma_leave: f64,
}

/// The camera ray's points at the pixel's two times, and their deviations:
/// a time's σ (frames) times how far the point moves along the ray per
/// frame of plane motion there.
fn estimates(
    camera: &Camera,
    times: &ShadowTimes,
    planes: &ShadowPlanes,
    x: usize,
    y: usize,
) -> Option<Estimates> {
    let i = y * times.width as usize + x;
    let ray = camera.unproject(Point2::new(x as f64, y as f64)).ok()?;
    let o = Point3::origin();
    let hit = |t: f64, side: &[Option<genscan_calibration::Plane>]| {
        if !t.is_finite() {
            return None;
        }
        let p = plane_at(side, t)?;
        let s = p.intersect_ray(&o, &ray).ok()?;
        (s > 0.0).then(|| o + ray * s)
    };
    let with_sigma = |t: f32, sigma: f32, side: &[Option<genscan_calibration::Plane>]| {
        let t = t as f64;
        let p = hit(t, side)?;
        let rate = match (hit(t - 0.5, side), hit(t + 0.5, side)) {
            (Some(a), Some(b)) => (b - a).norm(),
            (Some(a), None) | (None, Some(a)) => 2.0 * (p - a).norm(),
            (None, None) => f64::NAN,
        };
        Some((p, sigma as f64 * rate))
    };
    let e = with_sigma(times.t_enter[i], times.sigma_enter[i], &planes.enter);
    let l = with_sigma(times.t_leave[i], times.sigma_leave[i], &planes.leave);
    Some(Estimates {
        enter: e.map(|v| v.0),
        leave: l.map(|v| v.0),
        sigma_enter: e.map_or(f64::NAN, |v| v.1),
        sigma_leave: l.map_or(f64::NAN, |v| v.1),
    })
}

/// The spread of the entering−leaving differences that every pixel shares:
/// their median (a bias between the two edges' planes) and the standard
/// deviation beyond the pixels' own predicted noise (the planes' errors).
#[derive(Debug, Clone, Copy, PartialEq)]
struct SharedSpread {
    bias: f64,
    sigma: f64,
}

/// Median of a non-empty slice (sorted in place).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

impl ShadowTriangulator {
    /// Estimates [`SharedSpread`] from every pixel with both estimates and
    /// predicted deviations: the robust (MAD) spread of the signed
    /// differences, less the median predicted noise. `None` when the
    /// agreement test is off or fewer than 100 pixels qualify.
    fn shared_spread(
        &self,
        camera: &Camera,
        times: &ShadowTimes,
        planes: &ShadowPlanes,
    ) -> Option<SharedSpread> {
        self.agreement_sigmas?;
        let (w, h) = (times.width as usize, times.height as usize);
        let cap = self.max_enter_leave_distance;
        let pairs: Vec<(f64, f64)> = (0..h)
            .into_par_iter()
            .flat_map_iter(|y| {
                (0..w).filter_map(move |x| {
                    let i = y * w + x;
                    if times.contrast(i) < self.contrast_threshold
                        || !(times.t_enter[i].is_finite() && times.t_leave[i].is_finite())
                    {
                        return None;
                    }
                    let e = estimates(camera, times, planes, x, y)?;
                    let (a, b) = (e.enter?, e.leave?);
                    let noise = e.sigma_enter.powi(2) + e.sigma_leave.powi(2);
                    // Signed along the ray: both points lie on it.
                    let d = a.coords.norm() - b.coords.norm();
                    (noise.is_finite() && d.abs() <= cap).then_some((d, noise))
                })
            })
            .collect();
        if pairs.len() < 100 {
            return None;
        }
        let mut d: Vec<f64> = pairs.iter().map(|p| p.0).collect();
        let bias = median(&mut d);
        let mut dev: Vec<f64> = pairs.iter().map(|p| (p.0 - bias).abs()).collect();
        let mad = 1.4826 * median(&mut dev);
        let mut noise: Vec<f64> = pairs.iter().map(|p| p.1).collect();
        let noise = median(&mut noise);
        Some(SharedSpread {
            bias,
            sigma: (mad * mad - noise).max(0.0).sqrt(),
        })
    }

    /// The pixel's point and confidence, and whether both edges gave it;
    /// `None` (counted in `st`) when the estimates disagree or none exists.
    ///
    /// The confidence is `1 / (1 + σ / (0.001·r))`, σ the point's predicted
    /// standard deviation and r its distance: ½ at 0.1 % of the distance.
    /// Without predicted deviations it falls back to the agreement of the
    /// two estimates (1 when equal, ½ at the largest distance) and ½ for a
    /// single one.
    fn decide(
        &self,
        e: &Estimates,
        shared: Option<SharedSpread>,
        st: &mut ShadowStats,
    ) -> Option<(Point3<f64>, f32, bool)> {
        let conf =
            |p: &Point3<f64>, sigma: f64| (1.0 / (1.0 + sigma / (1e-3 * p.coords.norm()))) as f32;
        match (e.enter, e.leave) {
            (Some(a), Some(b)) => {
                let d = (a - b).norm();
                let noise = e.sigma_enter.powi(2) + e.sigma_leave.powi(2);
                let spread = shared
                    .filter(|_| noise.is_finite())
                    .map(|s| (s, (noise + s.sigma * s.sigma).sqrt()));
                let signed = a.coords.norm() - b.coords.norm();
                let off = match (spread, self.agreement_sigmas) {
                    (Some((s, sd)), Some(k)) => (signed - s.bias).abs() > k * sd,
                    _ => false,
                };
                if d > self.max_enter_leave_distance || off {
                    st.disagree += 1;
                    return None;
                }
                st.both += 1;
                let c = match spread {
                    Some((s, _)) => {
                        // Inverse-variance weights: the sharper edge counts
                        // more. Each estimate also carries half the shared
                        // spread's variance.
                        let shared = 0.5 * s.sigma * s.sigma;
                        let va = e.sigma_enter.powi(2) + shared;
                        let vb = e.sigma_leave.powi(2) + shared;
                        let wa = vb / (va + vb);
                        let p = Point3::from(a.coords * wa + b.coords * (1.0 - wa));
                        return Some((p, conf(&p, (va * vb / (va + vb)).sqrt()), true));
                    }
                    None => 1.0 - 0.5 * (d / self.max_enter_leave_distance) as f32,
                };
                Some((Point3::from((a.coords + b.coords) * 0.5), c, true))
            }
            (Some(a), None) | (None, Some(a)) if self.accept_single => {
                st.single += 1;
                let sigma = if e.enter.is_some() {
                    e.sigma_enter
                } else {
                    e.sigma_leave
                };
                let shared = shared.map_or(f64::NAN, |s| s.sigma);
                let sd = (sigma * sigma + 0.5 * shared * shared).sqrt();
                let c = if sd.is_finite() { conf(&a, sd) } else { 0.5 };
                Some((a, c, false))
            }
            _ => {
                st.no_plane += 1;
                None
            }
        }
    }
}

/// A reference region of a shadow capture: a pixel box on a named plane of
/// the calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct ShadowRegion {
    pub name: String,
    pub plane: String,
    pub area: PixelBox,
}

/// The whole shadow pipeline: decode, planes, triangulate. With
/// `decoder.auto_contrast` the triangulator takes the decoder's chosen
/// contrast threshold too.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ShadowScanner {
    pub decoder: ShadowDecoder,
    pub planes: ShadowPlaneBuilder,
    pub triangulator: ShadowTriangulator,
    /// Chooses the reference regions when none are given.
    pub regions: RegionFinder,
}

/// A finished shadow scan.
#[derive(Debug, Clone)]
pub struct ShadowScan {
    pub range: RangeImage,
    pub decoding: ShadowDecoding,
    pub planes: ShadowPlanes,
    pub stats: ShadowStats,
    /// The reference regions used (given, or chosen).
    pub regions: Vec<ShadowRegion>,
    /// The regions chosen automatically, when none were given.
    pub found: Option<FoundRegions>,
}

impl ShadowScanner {
    /// Scans image files given in sweep order. Empty `regions`: chosen on
    /// the calibration's planes from the decoded times
    /// ([`ShadowScanner::regions`]), which costs one more pass over the
    /// frames.
    pub fn scan_files(
        &self,
        files: &[PathBuf],
        regions: &[ShadowRegion],
        calib: &Calibration,
    ) -> Result<ShadowScan, ReconstructError> {
        let cam = calib.camera;
        let map = move |p: [f64; 2]| undistorted_pixel(&cam, p);
        if regions.is_empty() {
            return self.scan_auto(
                calib,
                |d| d.decode_files(files, &[], &map),
                |d, t, specs| d.region_edges_files(files, t, specs, &map),
            );
        }
        let (specs, planes) = self.prepare(regions, calib)?;
        let decoding = self.decoder.decode_files(files, &specs, &map)?;
        self.finish(decoding, regions, &planes, calib, None)
    }

    /// Scans frames given by a loader (`load(k)`, `k = 0..n`); empty
    /// `regions` as in [`ShadowScanner::scan_files`].
    pub fn scan<L>(
        &self,
        n: usize,
        load: L,
        regions: &[ShadowRegion],
        calib: &Calibration,
    ) -> Result<ShadowScan, ReconstructError>
    where
        L: Fn(usize) -> Result<genscan_acquire::Frame, AcquireError> + Sync,
    {
        let cam = calib.camera;
        let map = move |p: [f64; 2]| undistorted_pixel(&cam, p);
        if regions.is_empty() {
            return self.scan_auto(
                calib,
                |d| d.decode(n, &load, &[], &map),
                |d, t, specs| d.region_edges(n, &load, t, specs, &map),
            );
        }
        let (specs, planes) = self.prepare(regions, calib)?;
        let decoding = self.decoder.decode(n, load, &specs, &map)?;
        self.finish(decoding, regions, &planes, calib, None)
    }

    /// Decode without regions, choose them from the times, then find their
    /// edges in one more pass.
    fn scan_auto<D, R>(
        &self,
        calib: &Calibration,
        decode: D,
        region_pass: R,
    ) -> Result<ShadowScan, ReconstructError>
    where
        D: FnOnce(&ShadowDecoder) -> Result<ShadowDecoding, AcquireError>,
        R: FnOnce(
            &ShadowDecoder,
            &ShadowTimes,
            &[RegionSpec],
        ) -> Result<Vec<RegionEdges>, AcquireError>,
    {
        calib.validate()?;
        let mut decoding = decode(&self.decoder)?;
        let thr = decoding.contrast_threshold;
        let found = self.regions.find(
            &calib.camera,
            &calib.planes,
            &decoding.times,
            thr,
            calib.lamp.is_some(),
        )?;
        let regions = found.shadow_regions();
        let planes_found = {
            let mut v: Vec<&str> = regions.iter().map(|r| r.plane.as_str()).collect();
            v.sort_unstable();
            v.dedup();
            v.len()
        };
        if regions.is_empty() || (calib.lamp.is_none() && planes_found < 2) {
            let why: Vec<String> = found
                .failures
                .iter()
                .map(|(p, m)| format!("plane `{p}`: {m}"))
                .collect();
            let need = if calib.lamp.is_some() {
                "a region on one plane (with the calibrated lamp)"
            } else {
                "regions on two planes (no lamp is calibrated)"
            };
            return Err(ReconstructError::Invalid(format!(
                "no reference regions could be chosen automatically; a shadow scan needs {need}: {}",
                why.join("; ")
            )));
        }
        let (specs, planes) = self.prepare(&regions, calib)?;
        let mut d = self.decoder;
        d.contrast_threshold = thr;
        decoding.regions = region_pass(&d, &decoding.times, &specs)?;
        self.finish(decoding, &regions, &planes, calib, Some(found))
    }

    fn prepare(
        &self,
        regions: &[ShadowRegion],
        calib: &Calibration,
    ) -> Result<(Vec<RegionSpec>, Vec<genscan_calibration::Plane>), ReconstructError> {
        calib.validate()?;
        if regions.is_empty() {
            return Err(ReconstructError::Invalid(
                "a shadow sweep needs at least one reference region".into(),
            ));
        }
        let mut planes = Vec::new();
        for r in regions {
            let p = calib.plane(&r.plane).ok_or_else(|| {
                let known: Vec<&str> = calib.planes.iter().map(|p| p.name.as_str()).collect();
                ReconstructError::Invalid(format!(
                    "reference region `{}` lies on plane `{}`, which the calibration does not have (it has {known:?})",
                    r.name, r.plane
                ))
            })?;
            planes.push(*p);
        }
        if calib.lamp.is_none() {
            let mut names: Vec<&str> = regions.iter().map(|r| r.plane.as_str()).collect();
            names.sort();
            names.dedup();
            if names.len() < 2 {
                return Err(ReconstructError::Invalid(format!(
                    "all reference regions lie on plane `{}` and the calibration has no lamp: a shadow plane needs either the lamp or edges on two planes",
                    names[0]
                )));
            }
        }
        let specs = regions
            .iter()
            .map(|r| RegionSpec {
                name: r.name.clone(),
                area: r.area,
            })
            .collect();
        Ok((specs, planes))
    }

    fn finish(
        &self,
        decoding: ShadowDecoding,
        regions: &[ShadowRegion],
        planes: &[genscan_calibration::Plane],
        calib: &Calibration,
        found: Option<FoundRegions>,
    ) -> Result<ShadowScan, ReconstructError> {
        let rp: Vec<RegionPlane<'_>> = decoding
            .regions
            .iter()
            .zip(regions)
            .zip(planes)
            .map(|((e, r), p)| RegionPlane {
                edges: e,
                plane_name: r.plane.clone(),
                plane: *p,
            })
            .collect();
        let lamp = calib.lamp.map(|l| l.position);
        let sp = self
            .planes
            .build(&calib.camera, &rp, lamp, decoding.times.frames)?;
        let mut tri = self.triangulator;
        if self.decoder.auto_contrast {
            tri.contrast_threshold = decoding.contrast_threshold;
        }
        let (range, stats) = tri.triangulate(&calib.camera, &decoding.times, &sp, &calib.unit)?;
        Ok(ShadowScan {
            range,
            decoding,
            planes: sp,
            stats,
            regions: regions.to_vec(),
            found,
        })
    }
}
