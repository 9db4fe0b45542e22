//! Shadow planes from the per-frame edge lines on reference planes, and the
//! lamp as the point common to all shadow planes.

use genscan_acquire::shadow::{EdgeLine, RegionEdges};
use genscan_calibration::{Camera, Plane};
use nalgebra::{Matrix3, Point3, Vector3};
use serde::Serialize;

use crate::ReconstructError;

/// Maps a pixel to "undistorted pixel" coordinates: `K · undistort(px)`.
/// Shadow lines on planes are straight in these coordinates; the decoder
/// fits its edge lines in them (thresholds stay in pixels).
pub fn undistorted_pixel(camera: &Camera, px: [f64; 2]) -> Option<[f64; 2]> {
    let n = camera.undistort(nalgebra::Point2::new(px[0], px[1])).ok()?;
    Some([
        camera.fx * n.x + camera.skew * n.y + camera.cx,
        camera.fy * n.y + camera.cy,
    ])
}

/// The camera ray (not normalised, z = 1) through an undistorted pixel.
pub fn ray_of_undistorted(camera: &Camera, p: [f64; 2]) -> Vector3<f64> {
    let y = (p[1] - camera.cy) / camera.fy;
    let x = (p[0] - camera.cx - camera.skew * y) / camera.fx;
    Vector3::new(x, y, 1.0)
}

/// A reference region with its plane in the camera frame.
#[derive(Debug, Clone)]
pub struct RegionPlane<'a> {
    pub edges: &'a RegionEdges,
    /// The name of the reference plane (regions on one plane share it).
    pub plane_name: String,
    pub plane: Plane,
}

/// The lamp as estimated from shadow planes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LampEstimate {
    pub position: Point3<f64>,
    /// RMS distance of the inlier planes to the position.
    pub rms: f64,
    /// Planes used (inliers) and planes offered.
    pub planes: usize,
    pub offered: usize,
    /// Smallest RMS spread of the inlier planes' normals in any direction
    /// (radians).
    pub spread: f64,
    /// Whether the planes fix the point: `false` when they (nearly) share
    /// one line (a stick kept parallel to itself), and `position` is then
    /// only some point of that line — still a valid constraint for the
    /// shadow planes, which all contain the line, but not the lamp.
    pub determined: bool,
}

/// The shadow plane of every frame, for the entering and the leaving edge.
#[derive(Debug, Clone, PartialEq)]
pub struct ShadowPlanes {
    pub enter: Vec<Option<Plane>>,
    pub leave: Vec<Option<Plane>>,
    /// The lamp used to constrain the planes (calibrated or estimated).
    pub lamp: Option<Point3<f64>>,
    /// The lamp estimated from planes through two reference planes, when
    /// the sweep had such frames.
    pub lamp_estimate: Option<LampEstimate>,
    /// Frames whose plane was filled by interpolation across a short gap.
    pub filled: usize,
}

/// Weighted 3-D points of one edge line, back-projected on its plane.
fn line_points(camera: &Camera, line: &EdgeLine, plane: &Plane) -> Option<[(Point3<f64>, f64); 2]> {
    let w = line.inliers as f64 / 2.0;
    let o = Point3::origin();
    let mut out = [(o, w); 2];
    for (slot, e) in out.iter_mut().zip(line.ends) {
        let p = plane
            .intersect_point(&o, &ray_of_undistorted(camera, e))
            .ok()?;
        if p.z <= 0.0 {
            return None;
        }
        slot.0 = p;
    }
    Some(out)
}

/// The weighted scatter of points about `c`, and its eigen-decomposition
/// sorted by ascending eigenvalue.
fn scatter(pts: &[(Point3<f64>, f64)], c: &Point3<f64>) -> ([f64; 3], [Vector3<f64>; 3]) {
    let mut m = Matrix3::zeros();
    for (p, w) in pts {
        let d = p - c;
        m += d * d.transpose() * *w;
    }
    let e = m.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    (
        idx.map(|i| e.eigenvalues[i]),
        idx.map(|i| e.eigenvectors.column(i).into_owned()),
    )
}

/// Least-squares plane through weighted points (no lamp): needs points on
/// lines of at least two different planes (else the fit is the reference
/// plane itself).
fn plane_free(pts: &[(Point3<f64>, f64)]) -> Option<Plane> {
    let sw: f64 = pts.iter().map(|p| p.1).sum();
    if sw <= 0.0 {
        return None;
    }
    let c = Point3::from(pts.iter().map(|(p, w)| p.coords * *w).sum::<Vector3<f64>>() / sw);
    let (ev, vecs) = scatter(pts, &c);
    // Collinear points leave two small eigenvalues: no unique plane.
    if ev[1] <= 1e-9 * ev[2].max(1e-300) {
        return None;
    }
    Plane::from_point_normal(&c, &vecs[0]).ok()
}

/// Least-squares plane through the lamp and weighted points: the normal
/// minimises Σ w (n·(P − L))² (smallest eigenvector of the scatter about L).
fn plane_through(lamp: &Point3<f64>, pts: &[(Point3<f64>, f64)]) -> Option<Plane> {
    if pts.len() < 2 {
        return None;
    }
    let (ev, vecs) = scatter(pts, lamp);
    if ev[1] <= 1e-9 * ev[2].max(1e-300) {
        return None;
    }
    Plane::from_point_normal(lamp, &vecs[0]).ok()
}

/// Smallest RMS spread of the shadow planes' normals in any direction
/// (radians, about 0.3°) for the lamp to be determined by them.
pub const MIN_NORMAL_SPREAD: f64 = 0.005;

/// Least-squares point common to planes (minimises Σ (n·X − d)²) over the
/// planes that pass within `tol` of it, found by RANSAC over plane triples
/// (deterministic samples), so stray planes cannot drag it.
pub fn estimate_lamp(planes: &[Plane], tol: f64) -> Option<LampEstimate> {
    let offered = planes.len();
    if offered < 3 {
        return None;
    }
    let solve = |use_: &dyn Fn(usize) -> bool| -> Option<Point3<f64>> {
        let mut a = Matrix3::zeros();
        let mut b = Vector3::zeros();
        for (i, p) in planes.iter().enumerate() {
            if use_(i) {
                a += p.normal * p.normal.transpose();
                b += p.normal * p.offset;
            }
        }
        // Planes sharing one line leave the point undetermined.
        let e = a.symmetric_eigen();
        let (lo, hi) = e
            .eigenvalues
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
        if lo.is_nan() || lo <= 1e-8 * hi {
            return None;
        }
        a.lu().solve(&b).map(Point3::from)
    };
    let count = |x: &Point3<f64>| {
        planes
            .iter()
            .filter(|p| p.signed_distance(x).abs() <= tol)
            .count()
    };
    let mut rng: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = |n: usize| {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng % n as u64) as usize
    };
    let mut best: Option<(usize, Point3<f64>)> = None;
    for _ in 0..300 {
        let (i, j, k) = (next(offered), next(offered), next(offered));
        if i == j || j == k || i == k {
            continue;
        }
        let Some(x) = solve(&|m| m == i || m == j || m == k) else {
            continue;
        };
        let c = count(&x);
        if best.is_none_or(|(bc, _)| c > bc) {
            best = Some((c, x));
        }
    }
    let (_, mut x) = best?;
    for _ in 0..5 {
        let inl = |m: usize| planes[m].signed_distance(&x).abs() <= tol;
        x = solve(&inl)?;
    }
    // A stick kept parallel to itself gives planes that all contain the
    // line through the lamp along the stick: the lamp then slides along it.
    // Require the normals to spread in every direction (weakest direction
    // at least ~0.3° of spread).
    let mut a = Matrix3::zeros();
    let mut k = 0.0f64;
    for p in planes.iter().filter(|p| p.signed_distance(&x).abs() <= tol) {
        a += p.normal * p.normal.transpose();
        k += 1.0;
    }
    let ev = (a / k.max(1.0)).symmetric_eigen().eigenvalues;
    let spread = ev.min().max(0.0).sqrt();
    let d: Vec<f64> = planes
        .iter()
        .map(|p| p.signed_distance(&x).abs())
        .filter(|&v| v <= tol)
        .collect();
    if d.len() < 3 {
        return None;
    }
    let rms = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
    Some(LampEstimate {
        position: x,
        rms,
        planes: d.len(),
        offered,
        spread,
        determined: spread >= MIN_NORMAL_SPREAD,
    })
}

/// How planes are built when a lamp position is known.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LampUse {
    /// Use the lamp in every frame (calibrated, or estimated from the
    /// two-plane frames): the planes pass through it.
    #[default]
    Always,
    /// Use the lamp only in frames where the edge lines alone do not fix the
    /// plane (all seen lines on one reference plane).
    WhenNeeded,
}

/// Builds the shadow planes of every frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadowPlaneBuilder {
    pub lamp_use: LampUse,
    /// Longest run of frames without a plane that is bridged by
    /// interpolation; longer gaps inside the sweep are an error.
    pub max_gap_frames: usize,
    /// Smallest distance (calibration units) of the lamp from a reference
    /// plane it constrains; closer, the shadow planes degenerate.
    pub min_lamp_plane_distance: f64,
    /// Shadow planes farther than this from the estimated lamp are left out
    /// of its estimate (calibration units).
    pub lamp_inlier_distance: f64,
    /// Temporal smoothing of the plane sequence: each frame's plane is
    /// replaced by the value at that frame of a least-squares quadratic in
    /// time through the planes of the frames within this many of it (0:
    /// off). A stick moved smoothly sweeps planes that change smoothly, so
    /// this averages the edge lines' noise over 2·n + 1 frames (a quadratic
    /// over 7 frames keeps 58 % of one frame's noise) at the cost of a bias
    /// of the order of the motion's third derivative. Planes through a
    /// common lamp stay through it (the fit is linear in the planes). Off
    /// by default: a hand-held sweep (the real two-plane sample) is not
    /// smooth enough, and smoothing there made its boards less flat.
    pub smoothing_frames: usize,
}

impl Default for ShadowPlaneBuilder {
    fn default() -> Self {
        Self {
            lamp_use: LampUse::Always,
            max_gap_frames: 3,
            min_lamp_plane_distance: 1.0,
            lamp_inlier_distance: 5.0,
            smoothing_frames: 0,
        }
    }
}

impl ShadowPlaneBuilder {
    /// The planes of all frames. `lamp` is the calibrated lamp, if any;
    /// without it, frames whose edges lie on two reference planes give the
    /// planes and the lamp is estimated from them.
    pub fn build(
        &self,
        camera: &Camera,
        regions: &[RegionPlane<'_>],
        lamp: Option<Point3<f64>>,
        frames: usize,
    ) -> Result<ShadowPlanes, ReconstructError> {
        if regions.is_empty() {
            return Err(ReconstructError::Invalid(
                "a shadow sweep needs at least one reference region".into(),
            ));
        }
        if let Some(l) = lamp {
            if !l.iter().all(|v| v.is_finite()) {
                return Err(ReconstructError::Invalid(format!(
                    "lamp position {l:?} is not finite"
                )));
            }
            for r in regions {
                let d = r.plane.signed_distance(&l).abs();
                if d < self.min_lamp_plane_distance {
                    return Err(ReconstructError::Invalid(format!(
                        "lamp ({:.1}, {:.1}, {:.1}) lies on reference plane `{}` (distance {d:.3}): shadow planes through it and a line on that plane are degenerate",
                        l.x, l.y, l.z, r.plane_name
                    )));
                }
            }
        }
        let distinct = {
            let mut names: Vec<&str> = regions.iter().map(|r| r.plane_name.as_str()).collect();
            names.sort();
            names.dedup();
            names.len()
        };
        let points_of = |k: usize, enter: bool| -> (Vec<(Point3<f64>, f64)>, usize) {
            let mut pts = Vec::new();
            let mut names: Vec<&str> = Vec::new();
            for r in regions {
                let l = if enter {
                    &r.edges.enter
                } else {
                    &r.edges.leave
                };
                if let Some(line) = l.get(k).copied().flatten() {
                    if let Some(p) = line_points(camera, &line, &r.plane) {
                        pts.extend(p);
                        if !names.contains(&r.plane_name.as_str()) {
                            names.push(r.plane_name.as_str());
                        }
                    }
                }
            }
            (pts, names.len())
        };
        // Free planes (edges on ≥ 2 reference planes) give the lamp estimate.
        let mut lamp_estimate = None;
        let mut lamp_used = lamp;
        if distinct >= 2 {
            let mut free = Vec::new();
            for k in 0..frames {
                for enter in [true, false] {
                    let (pts, np) = points_of(k, enter);
                    if np >= 2 {
                        if let Some(p) = plane_free(&pts) {
                            free.push(p);
                        }
                    }
                }
            }
            lamp_estimate = estimate_lamp(&free, self.lamp_inlier_distance);
            if lamp_used.is_none() {
                lamp_used = lamp_estimate.map(|e| e.position);
            }
        }
        let plane_of = |k: usize, enter: bool| -> Option<Plane> {
            let (pts, np) = points_of(k, enter);
            if pts.is_empty() {
                return None;
            }
            match (lamp_used, self.lamp_use) {
                (Some(l), LampUse::Always) => plane_through(&l, &pts),
                (Some(l), LampUse::WhenNeeded) if np < 2 => plane_through(&l, &pts),
                (_, _) if np >= 2 => plane_free(&pts),
                _ => None,
            }
        };
        let mut filled = 0;
        let mut sides = Vec::new();
        for enter in [true, false] {
            let mut v: Vec<Option<Plane>> = (0..frames).map(|k| plane_of(k, enter)).collect();
            orient(&mut v);
            filled += self.fill_gaps(&mut v, regions, enter)?;
            smooth(&mut v, self.smoothing_frames);
            sides.push(v);
        }
        let leave = sides.pop().unwrap_or_default();
        let enter = sides.pop().unwrap_or_default();
        if enter.iter().all(|p| p.is_none()) {
            let why = if lamp_used.is_none() && distinct < 2 {
                "no lamp is calibrated and all reference regions lie on one plane, so a shadow plane needs the lamp"
            } else {
                "no frame has a usable shadow edge"
            };
            return Err(ReconstructError::Invalid(format!(
                "no shadow plane could be built in any frame: {why}"
            )));
        }
        Ok(ShadowPlanes {
            enter,
            leave,
            lamp: lamp_used,
            lamp_estimate,
            filled,
        })
    }

    /// Bridges short runs of missing planes inside the sweep by linear
    /// interpolation; a longer run is an error naming the frames and regions.
    fn fill_gaps(
        &self,
        v: &mut [Option<Plane>],
        regions: &[RegionPlane<'_>],
        enter: bool,
    ) -> Result<usize, ReconstructError> {
        let known: Vec<usize> = (0..v.len()).filter(|&k| v[k].is_some()).collect();
        let mut filled = 0;
        for w in known.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b - a <= 1 {
                continue;
            }
            let gap = b - a - 1;
            if gap > self.max_gap_frames {
                let names: Vec<String> = regions
                    .iter()
                    .map(|r| format!("`{}`", r.edges.name))
                    .collect();
                return Err(ReconstructError::Invalid(format!(
                    "frames {}–{}: no {} shadow edge found in reference region {} ({gap} frames in a row inside the sweep; at most {} are bridged)",
                    a + 1,
                    b - 1,
                    if enter { "entering" } else { "leaving" },
                    names.join(" or "),
                    self.max_gap_frames
                )));
            }
            let (pa, pb) = (
                v[a].unwrap_or_else(|| unreachable!()),
                v[b].unwrap_or_else(|| unreachable!()),
            );
            for (k, slot) in v.iter_mut().enumerate().take(b).skip(a + 1) {
                *slot = Some(lerp_plane(&pa, &pb, (k - a) as f64 / (b - a) as f64));
                filled += 1;
            }
        }
        Ok(filled)
    }
}

/// Replaces every plane by a local quadratic fit in time of the planes
/// `(n, d)` within `half` frames (see
/// [`ShadowPlaneBuilder::smoothing_frames`]); planes with fewer than four
/// neighbours in reach, a missing neighbour inside it, stay as they are.
fn smooth(v: &mut [Option<Plane>], half: usize) {
    if half == 0 {
        return;
    }
    let orig: Vec<Option<Plane>> = v.to_vec();
    for (k, slot) in v.iter_mut().enumerate() {
        if slot.is_none() {
            continue;
        }
        let lo = k.saturating_sub(half);
        let hi = (k + half).min(orig.len() - 1);
        let near: Vec<(f64, nalgebra::Vector4<f64>)> = (lo..=hi)
            .filter_map(|j| {
                orig[j].map(|p| {
                    (
                        j as f64 - k as f64,
                        nalgebra::Vector4::new(p.normal.x, p.normal.y, p.normal.z, p.offset),
                    )
                })
            })
            .collect();
        if near.len() < 4 || near.len() < hi - lo + 1 {
            continue;
        }
        // Least squares a + b·t + c·t², evaluated at t = 0: the value is
        // the first row of (AᵀA)⁻¹ Aᵀ applied to the planes.
        let mut ata = nalgebra::Matrix3::<f64>::zeros();
        for (t, _) in &near {
            let r = nalgebra::Vector3::new(1.0, *t, t * t);
            ata += r * r.transpose();
        }
        let Some(inv) = ata.try_inverse() else {
            continue;
        };
        let mut acc = nalgebra::Vector4::zeros();
        for (t, p) in &near {
            let wgt = (inv * nalgebra::Vector3::new(1.0, *t, t * t))[0];
            acc += p * wgt;
        }
        let n = Vector3::new(acc[0], acc[1], acc[2]);
        let len = n.norm();
        if len > 1e-9 {
            *slot = Some(Plane {
                normal: n / len,
                offset: acc[3] / len,
            });
        }
    }
}

/// Flips planes so consecutive normals agree (interpolation needs it).
fn orient(v: &mut [Option<Plane>]) {
    let mut last: Option<Vector3<f64>> = None;
    for p in v.iter_mut().flatten() {
        let flip = match last {
            Some(n) => n.dot(&p.normal) < 0.0,
            // First plane: normal towards +x in the camera frame (any fixed
            // rule will do).
            None => p.normal.x < 0.0,
        };
        if flip {
            p.normal = -p.normal;
            p.offset = -p.offset;
        }
        last = Some(p.normal);
    }
}

/// Linear interpolation of two consistently oriented planes `(n, d)`,
/// renormalised. Planes through a common lamp interpolate to a plane
/// through it.
pub fn lerp_plane(a: &Plane, b: &Plane, f: f64) -> Plane {
    let n = a.normal * (1.0 - f) + b.normal * f;
    let d = a.offset * (1.0 - f) + b.offset * f;
    let len = n.norm();
    Plane {
        normal: n / len,
        offset: d / len,
    }
}

/// The plane at a sub-frame time, interpolated between the two frames
/// around it; `None` outside the frames or next to a frame without one.
pub fn plane_at(planes: &[Option<Plane>], t: f64) -> Option<Plane> {
    if t.is_nan() || t < 0.0 || t > (planes.len() - 1) as f64 {
        return None;
    }
    let k = (t.floor() as usize).min(planes.len().saturating_sub(2));
    let f = t - k as f64;
    let a = planes.get(k).copied().flatten()?;
    let b = planes.get(k + 1).copied().flatten()?;
    Some(lerp_plane(&a, &b, f))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn plane_through_points(l: Point3<f64>, a: Point3<f64>, b: Point3<f64>) -> Plane {
        Plane::from_points(&l, &a, &b).unwrap()
    }

    #[test]
    fn lamp_is_the_common_point_of_planes() {
        let lamp = Point3::new(300.0, -400.0, 200.0);
        let planes: Vec<Plane> = (0..20)
            .map(|i| {
                // Stick planes tilting as well as sweeping (as a hand-held
                // stick does): the family is well conditioned.
                let a = Point3::new(-100.0 + 10.0 * i as f64, 100.0, 800.0);
                let b = Point3::new(
                    -90.0 + 12.0 * i as f64 + 40.0 * (i % 3) as f64,
                    -50.0,
                    1000.0,
                );
                plane_through_points(lamp, a, b)
            })
            .collect();
        let e = estimate_lamp(&planes, 0.1).unwrap();
        assert!((e.position - lamp).norm() < 1e-6, "{:?}", e.position);
        assert_eq!(e.planes, 20);
        // One wild plane is rejected.
        let mut p2 = planes.clone();
        p2.push(Plane::new(Vector3::new(0.0, 1.0, 0.2), 500.0).unwrap());
        let e = estimate_lamp(&p2, 0.1).unwrap();
        assert!((e.position - lamp).norm() < 1e-6, "{e:?}");
        assert_eq!((e.planes, e.offered), (20, 21));
    }

    #[test]
    fn planes_sharing_one_line_give_no_lamp() {
        let a = Point3::new(0.0, 0.0, 500.0);
        let b = Point3::new(0.0, 100.0, 500.0);
        let planes: Vec<Plane> = (0..10)
            .map(|i| plane_through_points(a, b, Point3::new(50.0, 0.0, 400.0 + 30.0 * i as f64)))
            .collect();
        assert!(estimate_lamp(&planes, 0.1).is_none());
    }

    proptest! {
        #[test]
        fn interpolated_plane_passes_through_common_lamp(f in 0.0f64..1.0, s in -0.5f64..0.5) {
            let lamp = Point3::new(100.0, -300.0, 400.0);
            let a = plane_through_points(lamp, Point3::new(0.0, 0.0, 900.0), Point3::new(10.0, 100.0, 900.0));
            let b = plane_through_points(lamp, Point3::new(20.0 + s, 0.0, 900.0), Point3::new(25.0, 100.0, 905.0));
            let mut v = vec![Some(a), Some(b)];
            orient(&mut v);
            let p = plane_at(&v, f).unwrap();
            prop_assert!(p.signed_distance(&lamp).abs() < 1e-9);
            prop_assert!((p.normal.norm() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn plane_at_is_none_outside_and_next_to_gaps() {
        let p = Plane::new(Vector3::new(1.0, 0.0, 0.0), 3.0).unwrap();
        let v = vec![Some(p), None, Some(p)];
        assert!(plane_at(&v, 0.5).is_none());
        assert!(plane_at(&v, -0.1).is_none());
        assert!(plane_at(&v, 2.5).is_none());
        assert!(plane_at(&v, 2.0).is_none());
        let v = vec![Some(p), Some(p)];
        assert!(plane_at(&v, 1.0).is_some());
    }
}
