//! Projector–camera triangulation (DESIGN §5.3): decoded projector
//! coordinates per camera pixel to a [`RangeImage`].
//!
//! Every camera pixel's ray is undistorted. With column and row codes the
//! projector pixel's (undistorted) ray is intersected with it — the two rays
//! rarely meet exactly, and the distance between them (the *ray gap*) is the
//! quality measure. With column codes only, the camera ray meets the surface
//! of all projector rays of that column: a plane when the projector has no
//! distortion, a slightly curved sheet otherwise, so the plane is re-fitted
//! locally around the row where the point lands (two or three iterations).
//!
//! The point reported lies on the camera ray (the camera pixel position is
//! exact; the projector coordinate is the measurement), so a range image is
//! a depth per camera ray.

use genscan_acquire::CodeMaps;
use genscan_calibration::{Calibration, Camera, Projector};
use nalgebra::{Point2, Point3, Vector3};
use rayon::prelude::*;

use crate::{RangeImage, ReconstructError};

/// Triangulation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcamTriangulator {
    /// Largest distance between camera and projector rays (calibration
    /// units) for a ray–ray point to be kept. `None`: `gap_factor` times the
    /// median gap of the capture (the typical gap grows with depth and
    /// calibration error, so a unit-free default works across rigs).
    pub max_gap: Option<f64>,
    /// The multiple of the median ray gap used when `max_gap` is `None`.
    pub gap_factor: f64,
    /// With `max_gap` `None`, gaps smaller than this many projector pixels
    /// (the gap seen from the projector at the point's depth) are always
    /// kept: on an accurate rig the median gap is tiny and a multiple of it
    /// would reject good points.
    pub min_gap_pixels: f64,
    /// Calibration projector pixels per decoded projector pixel: 2 when the
    /// projector was calibrated at twice the resolution of the patterns.
    /// A decoded coordinate c maps to s·(c + ½) − ½ (pixel areas scale).
    pub code_scale: f64,
    /// Pixels whose decoder confidence is below this are skipped.
    pub min_confidence: f32,
    /// Keep only points with camera-frame z in this range (calibration units).
    pub depth_range: Option<(f64, f64)>,
    /// Use row codes too (ray–ray) when the codes have them; otherwise
    /// ray–plane from the columns.
    pub use_rows: bool,
}

impl Default for ProcamTriangulator {
    fn default() -> Self {
        Self {
            max_gap: None,
            gap_factor: 5.0,
            min_gap_pixels: 1.0,
            code_scale: 1.0,
            min_confidence: 0.0,
            depth_range: None,
            use_rows: true,
        }
    }
}

/// What happened to the pixels of one triangulation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TriangulationStats {
    /// Pixels with a decoded code (and enough confidence).
    pub candidates: usize,
    /// Pixels that got a point.
    pub points: usize,
    /// The ray-gap limit applied (calibration units; 0 for ray–plane).
    pub gap_limit: f64,
    /// Median ray gap of the candidates (0 for ray–plane).
    pub median_gap: f64,
    pub rejected_gap: usize,
    pub rejected_depth: usize,
    /// Behind a device, parallel rays, or a ray that does not undistort.
    pub rejected_geometry: usize,
}

enum Outcome {
    None,
    /// Point, confidence, ray gap (units and projector pixels).
    Point([f32; 3], f32, f64, f64),
    Gap,
    Depth,
    Geometry,
}

impl ProcamTriangulator {
    pub fn validate(&self) -> Result<(), ReconstructError> {
        if let Some(g) = self.max_gap {
            if !(g.is_finite() && g > 0.0) {
                return Err(ReconstructError::Invalid(format!(
                    "max ray gap {g} must be positive"
                )));
            }
        }
        if !(self.gap_factor.is_finite() && self.gap_factor > 0.0) {
            return Err(ReconstructError::Invalid(format!(
                "gap factor {} must be positive",
                self.gap_factor
            )));
        }
        if !(self.min_gap_pixels.is_finite() && self.min_gap_pixels >= 0.0) {
            return Err(ReconstructError::Invalid(format!(
                "min gap pixels {} must be finite and >= 0",
                self.min_gap_pixels
            )));
        }
        if !(self.code_scale.is_finite() && self.code_scale > 0.0) {
            return Err(ReconstructError::Invalid(format!(
                "code scale {} must be positive",
                self.code_scale
            )));
        }
        if !self.min_confidence.is_finite() {
            return Err(ReconstructError::Invalid(
                "min confidence must be finite".into(),
            ));
        }
        if let Some((a, b)) = self.depth_range {
            if !(a.is_finite() && b.is_finite() && a < b) {
                return Err(ReconstructError::Invalid(format!(
                    "depth range {a}..{b} must be finite and increasing"
                )));
            }
        }
        Ok(())
    }

    /// Triangulates decoded codes with a calibrated rig. The calibration's
    /// camera must have the codes' image size, and it must have a projector.
    pub fn triangulate(
        &self,
        calib: &Calibration,
        codes: &CodeMaps,
    ) -> Result<(RangeImage, TriangulationStats), ReconstructError> {
        self.validate()?;
        calib.validate()?;
        let cam = calib.camera;
        if (cam.width, cam.height) != (codes.width, codes.height) {
            return Err(ReconstructError::Invalid(format!(
                "the calibration's camera is {}x{} but the images are {}x{}: wrong \
                 calibration for this capture?",
                cam.width, cam.height, codes.width, codes.height
            )));
        }
        let proj = calib.projector.ok_or_else(|| {
            ReconstructError::Invalid(
                "the calibration has no projector: projector–camera triangulation needs one".into(),
            )
        })?;
        let n = codes.width as usize * codes.height as usize;
        if codes.column.len() != n || codes.confidence.len() != n {
            return Err(ReconstructError::Invalid(format!(
                "code maps hold {} values for a {}x{} image",
                codes.column.len(),
                codes.width,
                codes.height
            )));
        }
        let rows = if self.use_rows {
            codes.row.as_deref()
        } else {
            None
        };
        let geo = Geometry::new(&cam, &proj);
        let w = codes.width as usize;
        let k = self.code_scale;
        let scale = |c: f32| k * (c as f64 + 0.5) - 0.5;
        let hits: Vec<Outcome> = (0..n)
            .into_par_iter()
            .map(|i| {
                let u = codes.column[i];
                let conf = codes.confidence[i];
                if !u.is_finite() || conf < self.min_confidence {
                    return Outcome::None;
                }
                let v = rows.map(|r| r[i]);
                if v.is_some_and(|v| !v.is_finite()) {
                    return Outcome::None;
                }
                let px = Point2::new((i % w) as f64, (i / w) as f64);
                let Ok(ray) = cam.undistort(px) else {
                    return Outcome::Geometry;
                };
                let d = Vector3::new(ray.x, ray.y, 1.0);
                let hit = match v {
                    Some(v) => geo.ray_ray(&d, scale(u), scale(v)),
                    None => geo.ray_plane(&d, scale(u)).map(|p| (p, 0.0)),
                };
                let Some((p, gap)) = hit else {
                    return Outcome::Geometry;
                };
                if let Some((z0, z1)) = self.depth_range {
                    if p.z < z0 || p.z > z1 {
                        return Outcome::Depth;
                    }
                }
                // The gap in projector pixels at the point's projector depth.
                let zp = (geo.r * p.coords + geo.t).z;
                let gap_px = gap * geo.proj.fx.min(geo.proj.fy) / zp.max(1e-12);
                Outcome::Point([p.x as f32, p.y as f32, p.z as f32], conf, gap, gap_px)
            })
            .collect();
        // The gap limit: fixed, or a multiple of the median (a fixed-order
        // selection, so it does not depend on the thread count).
        let mut gaps: Vec<f64> = hits
            .iter()
            .filter_map(|o| match o {
                Outcome::Point(_, _, g, _) => Some(*g),
                _ => None,
            })
            .collect();
        let median_gap = if gaps.is_empty() {
            0.0
        } else {
            let m = gaps.len() / 2;
            *gaps.select_nth_unstable_by(m, |a, b| a.total_cmp(b)).1
        };
        let limit = match self.max_gap {
            Some(g) => g,
            None => self.gap_factor * median_gap,
        };
        let outcomes: Vec<Outcome> = hits
            .into_par_iter()
            .map(|o| match o {
                Outcome::Point(p, conf, gap, gap_px) if rows.is_some() => {
                    let small = self.max_gap.is_none() && gap_px <= self.min_gap_pixels;
                    if gap > limit && !small {
                        Outcome::Gap
                    } else {
                        let q = if limit > 0.0 {
                            (1.0 - 0.5 * gap / limit).clamp(0.0, 1.0) as f32
                        } else {
                            1.0
                        };
                        Outcome::Point(p, (conf * q).max(1e-6), gap, gap_px)
                    }
                }
                o => o,
            })
            .collect();
        let mut range = RangeImage::empty(codes.width, codes.height);
        let mut stats = TriangulationStats {
            gap_limit: if rows.is_some() { limit } else { 0.0 },
            median_gap,
            ..Default::default()
        };
        for (i, o) in outcomes.into_iter().enumerate() {
            if !matches!(o, Outcome::None) {
                stats.candidates += 1;
            }
            match o {
                Outcome::None => {}
                Outcome::Point(p, c, _, _) => {
                    range.points[i] = p;
                    range.confidence[i] = c;
                    stats.points += 1;
                }
                Outcome::Gap => stats.rejected_gap += 1,
                Outcome::Depth => stats.rejected_depth += 1,
                Outcome::Geometry => stats.rejected_geometry += 1,
            }
        }
        if codes.luminance.len() == n {
            range.luminance = Some(codes.luminance.clone());
        }
        range.camera = Some(cam);
        range.light = Some(crate::RangeLight::projector(&proj));
        range.unit = calib.unit.clone();
        Ok((range, stats))
    }
}

/// The rig in the form the per-pixel work needs.
struct Geometry {
    proj: Camera,
    /// R of X_p = R·X_c + t, and t.
    r: nalgebra::Matrix3<f64>,
    t: Vector3<f64>,
    /// Projector centre in the camera frame, −Rᵀt.
    centre: Vector3<f64>,
}

impl Geometry {
    fn new(_cam: &Camera, p: &Projector) -> Self {
        let r = p.pose.rotation;
        let t = p.pose.translation;
        Self {
            proj: p.intrinsics,
            r,
            t,
            centre: -(r.transpose() * t),
        }
    }

    /// Undistorted projector ray of a projector pixel, in the projector frame.
    fn proj_ray(&self, u: f64, v: f64) -> Option<Vector3<f64>> {
        let n = self.proj.undistort(Point2::new(u, v)).ok()?;
        Some(Vector3::new(n.x, n.y, 1.0))
    }

    /// Closest approach of the camera ray s·d and the projector ray of
    /// (u, v): the point on the camera ray and the gap between the rays.
    fn ray_ray(&self, d: &Vector3<f64>, u: f64, v: f64) -> Option<(Point3<f64>, f64)> {
        let e = self.r.transpose() * self.proj_ray(u, v)?;
        let w0 = -self.centre;
        let (a, b, c) = (d.dot(d), d.dot(&e), e.dot(&e));
        let (dd, ee) = (d.dot(&w0), e.dot(&w0));
        let den = a * c - b * b;
        if den <= 1e-12 * a * c {
            return None;
        }
        let s = (b * ee - c * dd) / den;
        let t = (a * ee - b * dd) / den;
        if s <= 0.0 || t <= 0.0 {
            return None;
        }
        let p1 = d * s;
        let p2 = self.centre + e * t;
        Some((Point3::from(p1), (p1 - p2).norm()))
    }

    /// The camera ray s·d against the sheet of projector rays of column u.
    fn ray_plane(&self, d: &Vector3<f64>, u: f64) -> Option<Point3<f64>> {
        let rd = self.r * d;
        let mut v = self.proj.height as f64 / 2.0;
        let mut best = None;
        for _ in 0..4 {
            // The plane through the projector centre holding the rays of
            // (u, v ± 1): exact without distortion, locally tangent with it.
            let a = self.proj_ray(u, v - 1.0)?;
            let b = self.proj_ray(u, v + 1.0)?;
            let nrm = a.cross(&b);
            let den = nrm.dot(&rd);
            if den.abs() < 1e-12 * nrm.norm() * rd.norm() {
                return None;
            }
            let s = -nrm.dot(&self.t) / den;
            if s <= 0.0 {
                return None;
            }
            let xc = d * s;
            let xp = self.r * xc + self.t;
            if xp.z <= 0.0 {
                return None;
            }
            best = Some(Point3::from(xc));
            if self.proj.distortion.is_zero() {
                break;
            }
            let vp = self.proj.project(&Point3::from(xp)).ok()?.y;
            if (vp - v).abs() < 1e-3 {
                break;
            }
            v = vp;
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use genscan_calibration::{Distortion, Pose};
    use proptest::prelude::*;

    fn rig(distorted: bool) -> Calibration {
        let mut cam = Camera::new(64, 48, 80.0, 80.0, 31.5, 23.5);
        let mut pi = Camera::new(80, 60, 100.0, 100.0, 40.0, 29.0);
        if distorted {
            cam.distortion = Distortion {
                k1: -0.1,
                k2: 0.02,
                ..Default::default()
            };
            pi.distortion = Distortion {
                k1: 0.05,
                p1: 0.001,
                ..Default::default()
            };
        }
        let mut c = Calibration::new(cam);
        c.projector = Some(Projector {
            intrinsics: pi,
            pose: Pose::from_axis_angle(
                Vector3::new(0.02, -0.15, 0.01),
                Vector3::new(-100.0, 5.0, 10.0),
            ),
        });
        c
    }

    /// Codes for a known surface point per pixel: the exact projector
    /// coordinates of the point where each camera ray meets the plane z = a + b·x.
    fn codes_for_plane(c: &Calibration, with_rows: bool) -> (CodeMaps, Vec<Option<Point3<f64>>>) {
        let cam = c.camera;
        let p = c.projector.unwrap();
        let n = (cam.width * cam.height) as usize;
        let mut col = vec![f32::NAN; n];
        let mut row = vec![f32::NAN; n];
        let mut truth = vec![None; n];
        for i in 0..n {
            let px = Point2::new(
                (i % cam.width as usize) as f64,
                (i / cam.width as usize) as f64,
            );
            let r = cam.undistort(px).unwrap();
            // z = 500 + 0.3 x  on the ray (r.x s, r.y s, s)
            let s = 500.0 / (1.0 - 0.3 * r.x);
            let x = Point3::new(r.x * s, r.y * s, s);
            let q = p.intrinsics.project(&p.pose.apply(&x)).unwrap();
            if p.intrinsics.contains(q) {
                col[i] = q.x as f32;
                row[i] = q.y as f32;
                truth[i] = Some(x);
            }
        }
        (
            CodeMaps {
                width: cam.width,
                height: cam.height,
                confidence: col
                    .iter()
                    .map(|c| if c.is_finite() { 1.0 } else { 0.0 })
                    .collect(),
                column: col,
                row: with_rows.then_some(row),
                contrast: vec![1.0; n],
                luminance: vec![0.5; n],
                stats: Default::default(),
            },
            truth,
        )
    }

    #[test]
    fn exact_codes_give_exact_points_ray_ray_and_ray_plane() {
        for distorted in [false, true] {
            for rows in [true, false] {
                let c = rig(distorted);
                let (codes, truth) = codes_for_plane(&c, rows);
                let (r, st) = ProcamTriangulator::default()
                    .triangulate(&c, &codes)
                    .unwrap();
                assert!(st.points > 1000, "{st:?}");
                let mut worst: f64 = 0.0;
                for (i, t) in truth.iter().enumerate() {
                    if let Some(t) = t {
                        let p = r.points[i];
                        let e = (Point3::new(p[0] as f64, p[1] as f64, p[2] as f64) - t).norm();
                        worst = worst.max(e);
                    }
                }
                // f32 storage of ~500 mm coordinates and f32 codes.
                assert!(
                    worst < 0.05,
                    "distorted {distorted} rows {rows}: worst {worst}"
                );
                assert!(r.luminance.is_some());
            }
        }
    }

    #[test]
    fn rejections_by_gap_depth_and_mismatched_camera() {
        let c = rig(false);
        let (mut codes, _) = codes_for_plane(&c, true);
        // Shift the rows: the rays no longer meet.
        for v in codes.row.as_mut().unwrap() {
            *v += 8.0;
        }
        let t = ProcamTriangulator {
            max_gap: Some(1.0),
            ..Default::default()
        };
        let (_, st) = t.triangulate(&c, &codes).unwrap();
        assert!(st.rejected_gap > st.points, "{st:?}");
        let (codes, _) = codes_for_plane(&c, false);
        let t = ProcamTriangulator {
            depth_range: Some((100.0, 520.0)),
            ..Default::default()
        };
        let (_, st) = t.triangulate(&c, &codes).unwrap();
        assert!(st.rejected_depth > 0 && st.points > 0, "{st:?}");
        let mut wrong = c.clone();
        wrong.camera.width = 65;
        let e = ProcamTriangulator::default()
            .triangulate(&wrong, &codes)
            .unwrap_err()
            .to_string();
        assert!(e.contains("65x48") && e.contains("64x48"), "{e}");
        let mut none = c.clone();
        none.projector = None;
        assert!(ProcamTriangulator::default()
            .triangulate(&none, &codes)
            .is_err());
    }

    proptest! {
        // Any point seen by both devices is recovered from its exact
        // projections (ray–ray and ray–plane agree with it).
        #[test]
        fn triangulating_projections_recovers_the_point(
            x in -60.0f64..60.0, y in -40.0f64..40.0, z in 300.0f64..900.0, distorted in any::<bool>()
        ) {
            let c = rig(distorted);
            let p = c.projector.unwrap();
            let g = Geometry::new(&c.camera, &p);
            let xw = Point3::new(x, y, z);
            let q = p.intrinsics.project(&p.pose.apply(&xw)).unwrap();
            let d = Vector3::new(x / z, y / z, 1.0);
            let (a, gap) = g.ray_ray(&d, q.x, q.y).unwrap();
            prop_assert!((a - xw).norm() < 1e-6 * z && gap < 1e-6 * z);
            let b = g.ray_plane(&d, q.x).unwrap();
            prop_assert!((b - xw).norm() < 1e-4 * z, "{} vs {}", b, xw);
        }
    }
}
