//! Which model samples a sensor could have seen.
//!
//! Φ's model→data half (eq. 8) charges every model sample for the distance
//! to its nearest data point. Fitted to one range image, that pulls the
//! unseen back of the model onto the seen front. Given the sensors that took
//! the data, a sample counts only if some sensor sees it: inside the field of
//! view, not at a grazing angle, and not hidden behind other model surface
//! (a small z-buffer of the model's own sample-grid triangles per sensor).
//! An active scanner measures a point only where its light also reaches
//! (the structured-light projector, the shadow scanner's lamp): a sensor
//! with a [`Sensor::light`] sees a sample only if that light sees it too,
//! by the same tests.
//! Visibility is decided at each correspondence renewal and held fixed inside
//! the inner solve, like the correspondences themselves, so the frozen
//! objective stays smooth and its gradient exact.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::FitError;
use crate::mesh::TriangleMesh;
use crate::model::{cross, dot, norm, sub};

/// A sensor (camera, scanner) that took some of the data, in the data's own
/// coordinates and units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sensor {
    /// Centre of projection.
    pub origin: [f64; 3],
    /// Optical axis (need not be unit length), when known.
    pub direction: Option<[f64; 3]>,
    /// Half-angle of the field of view about `direction`, in degrees.
    pub half_fov_deg: Option<f64>,
    /// The light its data needed, when known: a point is measured only
    /// where the camera sees it *and* this light reaches it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light: Option<Light>,
}

/// A light source an active scanner depends on (a projector, a lamp), in
/// the data's coordinates: a point light with an optional cone.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Light {
    /// Centre of projection (the lamp's position).
    pub origin: [f64; 3],
    /// Optical axis (need not be unit length), when known.
    pub direction: Option<[f64; 3]>,
    /// Half-angle of the lit cone about `direction`, in degrees.
    pub half_fov_deg: Option<f64>,
}

impl Light {
    /// A point light at `origin`, lighting every direction (a lamp).
    pub fn at(origin: [f64; 3]) -> Light {
        Light {
            origin,
            direction: None,
            half_fov_deg: None,
        }
    }

    /// The light as a viewpoint (what it lights, it sees).
    fn as_sensor(&self) -> Sensor {
        Sensor {
            origin: self.origin,
            direction: self.direction,
            half_fov_deg: self.half_fov_deg,
            light: None,
        }
    }
}

impl Sensor {
    /// A sensor known only by its position (sees in every direction).
    pub fn at(origin: [f64; 3]) -> Sensor {
        Sensor {
            origin,
            direction: None,
            half_fov_deg: None,
            light: None,
        }
    }

    /// The same sensor whose data also needed `light`.
    pub fn with_light(self, light: Light) -> Sensor {
        Sensor {
            light: Some(light),
            ..self
        }
    }

    /// Checks the fields; `i` names the sensor in the error.
    pub fn validate(&self, i: usize) -> Result<(), FitError> {
        self.validate_as(&format!("sensor {i}"))?;
        match &self.light {
            Some(l) => l.as_sensor().validate_as(&format!("sensor {i}'s light")),
            None => Ok(()),
        }
    }

    fn validate_as(&self, what: &str) -> Result<(), FitError> {
        let bad = |reason: String| FitError::InvalidOption {
            name: "sensors",
            reason: format!("{what}: {reason}"),
        };
        if self.origin.iter().any(|x| !x.is_finite()) {
            return Err(bad(format!("origin {:?} is not finite", self.origin)));
        }
        if let Some(d) = self.direction {
            if d.iter().any(|x| !x.is_finite()) || !(norm(d) > 0.0) {
                return Err(bad(format!("direction {d:?} must be finite and non-zero")));
            }
        }
        if let Some(f) = self.half_fov_deg {
            if !(f > 0.0 && f <= 180.0) {
                return Err(bad(format!("half field of view {f}° must be in (0, 180]")));
            }
            if self.direction.is_none() {
                return Err(bad("a field of view needs a direction".into()));
            }
        }
        Ok(())
    }

    /// The same sensor after the similarity p' = (p − c)·s.
    pub(crate) fn normalized(&self, c: [f64; 3], s: f64) -> Sensor {
        Sensor {
            origin: [
                (self.origin[0] - c[0]) * s,
                (self.origin[1] - c[1]) * s,
                (self.origin[2] - c[2]) * s,
            ],
            direction: self.direction.map(|d| {
                let l = norm(d);
                d.map(|x| x / l)
            }),
            half_fov_deg: self.half_fov_deg,
            light: self.light.as_ref().map(|l| {
                let n = l.as_sensor().normalized(c, s);
                Light {
                    origin: n.origin,
                    direction: n.direction,
                    half_fov_deg: n.half_fov_deg,
                }
            }),
        }
    }
}

/// How visibility is decided (sizes at unit size: major axis spans [−1, 1]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VisibilityOptions {
    /// z-buffer pixels per side, per sensor; 0 leaves out the occlusion test
    /// (field of view and grazing angle only).
    pub resolution: usize,
    /// A sample whose normal makes |cos| below this with the line of sight
    /// is seen at too grazing an angle for a scanner to return a point.
    pub min_cos: f64,
    /// Depth slack of the occlusion test (on top of the surface's own slope
    /// across a pixel).
    pub depth_tolerance: f64,
}

impl Default for VisibilityOptions {
    fn default() -> Self {
        VisibilityOptions {
            resolution: 64,
            min_cos: 0.1,
            depth_tolerance: 0.01,
        }
    }
}

impl VisibilityOptions {
    pub(crate) fn validate(&self) -> Result<(), FitError> {
        let bad = |reason: &str| {
            Err(FitError::InvalidOption {
                name: "visibility",
                reason: reason.into(),
            })
        };
        if !(self.min_cos >= 0.0 && self.min_cos < 1.0) {
            return bad("min_cos must be in [0, 1)");
        }
        if !(self.depth_tolerance >= 0.0 && self.depth_tolerance.is_finite()) {
            return bad("depth_tolerance must be a finite number ≥ 0");
        }
        if self.resolution > 4096 {
            return bad("resolution must be at most 4096");
        }
        Ok(())
    }
}

/// The sample grid as the occlusion test needs it: positions (u fastest),
/// unit normals (zero where degenerate), dimensions and closedness.
pub(crate) struct GridSurface<'a> {
    pub x: &'a [[f64; 3]],
    pub normals: &'a [[f64; 3]],
    pub nu: usize,
    pub nv: usize,
    pub closed_u: bool,
    pub closed_v: bool,
}

impl GridSurface<'_> {
    /// Triangles of the grid (two per quad, wrapping in closed directions).
    fn triangles(&self) -> Vec<[usize; 3]> {
        let (nu, nv) = (self.nu, self.nv);
        let qu = if self.closed_u { nu } else { nu - 1 };
        let qv = if self.closed_v { nv } else { nv - 1 };
        let mut t = Vec::with_capacity(2 * qu * qv);
        for iv in 0..qv {
            for iu in 0..qu {
                let a = iu + iv * nu;
                let b = (iu + 1) % nu + iv * nu;
                let c = iu + ((iv + 1) % nv) * nu;
                let d = (iu + 1) % nu + ((iv + 1) % nv) * nu;
                t.push([a, b, d]);
                t.push([a, d, c]);
            }
        }
        t
    }
}

/// Per grid sample: whether any sensor could have seen it (the grid's own
/// triangles are the occluders).
pub(crate) fn visible_samples(
    g: &GridSurface,
    sensors: &[Sensor],
    o: &VisibilityOptions,
) -> Vec<bool> {
    let tris = if o.resolution > 0 {
        g.triangles()
    } else {
        Vec::new()
    };
    visibility(g.x, g.normals, g.x, &tris, sensors, o)
}

/// Per point (with its unit normal; surfaces count as two-sided): whether
/// any sensor sees it, with `mesh` as the occluder. Renders synthetic
/// single views, and tells which parts of a surface a set of sensors saw.
pub fn visible_points(
    points: &[[f64; 3]],
    normals: &[[f64; 3]],
    mesh: &TriangleMesh,
    sensors: &[Sensor],
    o: &VisibilityOptions,
) -> Vec<bool> {
    let tris: Vec<[usize; 3]> = mesh
        .triangles
        .iter()
        .map(|t| t.map(|i| i as usize))
        .collect();
    visibility(points, normals, &mesh.vertices, &tris, sensors, o)
}

fn visibility(
    x: &[[f64; 3]],
    normals: &[[f64; 3]],
    occ: &[[f64; 3]],
    tris: &[[usize; 3]],
    sensors: &[Sensor],
    o: &VisibilityOptions,
) -> Vec<bool> {
    // Every camera and light at once (each is independent; OR and AND do
    // not depend on the order, so the result does not on the threads).
    let per_sensor: Vec<Vec<bool>> = sensors
        .par_iter()
        .map(|s| {
            let (mut hit, lit) = rayon::join(
                || seen_from(s, x, normals, occ, tris, o),
                || {
                    s.light
                        .as_ref()
                        .map(|l| seen_from(&l.as_sensor(), x, normals, occ, tris, o))
                },
            );
            if let Some(lit) = lit {
                for (h, l) in hit.iter_mut().zip(lit) {
                    *h &= l;
                }
            }
            hit
        })
        .collect();
    let mut seen = vec![false; x.len()];
    for hit in per_sensor {
        for (v, h) in seen.iter_mut().zip(hit) {
            *v |= h;
        }
    }
    seen
}

/// Per point: whether viewpoint `s` (its own fields; not its light) sees it.
fn seen_from(
    s: &Sensor,
    x: &[[f64; 3]],
    normals: &[[f64; 3]],
    occ: &[[f64; 3]],
    tris: &[[usize; 3]],
    o: &VisibilityOptions,
) -> Vec<bool> {
    let view = SensorView::new(s, occ);
    let zbuf = if o.resolution > 0 {
        Some(view.zbuffer(occ, tris, o.resolution))
    } else {
        None
    };
    let cos_fov = s.half_fov_deg.map(|f| f.to_radians().cos());
    x.par_iter()
        .zip(normals)
        .with_min_len(1024)
        .map(|(p, nrm)| {
            let d = sub(*p, view.origin);
            let r = norm(d);
            if !(r > 0.0) {
                return false;
            }
            if let (Some(cf), Some(a)) = (cos_fov, s.direction) {
                if dot(d, a) < cf * r {
                    return false;
                }
            }
            let c = dot(*nrm, d).abs() / r;
            if c < o.min_cos {
                return false;
            }
            let Some((px, z)) = view.project(*p) else {
                return false;
            };
            match &zbuf {
                None => true,
                Some(zb) => {
                    let zmin = match zb.pixel(px) {
                        Some((ix, iy)) => zb.depth[iy * zb.res + ix],
                        None => f64::INFINITY,
                    };
                    // The surface's own depth change across a pixel at this
                    // slope must not hide it from itself.
                    let tan = (1.0 - c * c).max(0.0).sqrt() / c.max(1e-3);
                    let slack = o.depth_tolerance + 1.5 * zb.pixel_size * z * tan;
                    z <= zmin + slack
                }
            }
        })
        .collect()
}

/// A perspective frame around one sensor: origin, optical axis, image axes.
struct SensorView {
    origin: [f64; 3],
    axis: [f64; 3],
    e1: [f64; 3],
    e2: [f64; 3],
}

struct ZBuffer {
    res: usize,
    /// Image-plane bounds (tangent coordinates).
    lo: [f64; 2],
    /// Tangent units per pixel.
    pixel_size: f64,
    /// Nearest depth along the axis per pixel (∞ where empty).
    depth: Vec<f64>,
}

impl ZBuffer {
    /// The pixel holding image point `p` (None outside the image).
    fn pixel(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        let f = |k: usize| {
            let t = ((p[k] - self.lo[k]) / self.pixel_size).floor();
            (t >= 0.0 && t < self.res as f64).then_some(t as usize)
        };
        Some((f(0)?, f(1)?))
    }
}

impl SensorView {
    fn new(s: &Sensor, x: &[[f64; 3]]) -> SensorView {
        // Without a known direction, look at the samples' centroid.
        let axis = match s.direction {
            Some(d) => d,
            None => {
                let n = x.len().max(1) as f64;
                let c = x.iter().fold([0.0; 3], |a, p| {
                    [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n]
                });
                let d = sub(c, s.origin);
                if norm(d) > 0.0 {
                    d
                } else {
                    [0.0, 0.0, 1.0]
                }
            }
        };
        let l = norm(axis);
        let axis = axis.map(|a| a / l);
        let helper = if axis[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let e1 = cross(axis, helper);
        let l1 = norm(e1);
        let e1 = e1.map(|a| a / l1);
        let e2 = cross(axis, e1);
        SensorView {
            origin: s.origin,
            axis,
            e1,
            e2,
        }
    }

    /// Tangent-plane coordinates and depth along the axis (None behind).
    fn project(&self, p: [f64; 3]) -> Option<([f64; 2], f64)> {
        let d = sub(p, self.origin);
        let z = dot(d, self.axis);
        if !(z > 1e-9) {
            return None;
        }
        Some(([dot(d, self.e1) / z, dot(d, self.e2) / z], z))
    }

    /// Rasterises the triangles, keeping the nearest depth per pixel
    /// (1/z interpolated linearly in the image, as perspective requires).
    fn zbuffer(&self, x: &[[f64; 3]], tris: &[[usize; 3]], res: usize) -> ZBuffer {
        let proj: Vec<Option<([f64; 2], f64)>> = x
            .par_iter()
            .with_min_len(1024)
            .map(|p| self.project(*p))
            .collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for (q, _) in proj.iter().flatten() {
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let pixel_size = if span > 0.0 && span.is_finite() {
            span * (1.0 + 1e-9) / res as f64
        } else {
            1.0
        };
        if !lo[0].is_finite() {
            lo = [0.0; 2];
        }
        let mut zb = ZBuffer {
            res,
            lo,
            pixel_size,
            depth: vec![f64::INFINITY; res * res],
        };
        for t in tris {
            let (Some(a), Some(b), Some(c)) = (proj[t[0]], proj[t[1]], proj[t[2]]) else {
                continue;
            };
            let to_px = |q: [f64; 2]| {
                [
                    (q[0] - zb.lo[0]) / zb.pixel_size,
                    (q[1] - zb.lo[1]) / zb.pixel_size,
                ]
            };
            let (pa, pb, pc) = (to_px(a.0), to_px(b.0), to_px(c.0));
            let area = (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pb[1] - pa[1]) * (pc[0] - pa[0]);
            if !(area.abs() > 1e-12) {
                continue;
            }
            let xmin = pa[0].min(pb[0]).min(pc[0]).floor().max(0.0) as usize;
            let ymin = pa[1].min(pb[1]).min(pc[1]).floor().max(0.0) as usize;
            let xmax = (pa[0].max(pb[0]).max(pc[0]).ceil() as usize).min(res);
            let ymax = (pa[1].max(pb[1]).max(pc[1]).ceil() as usize).min(res);
            let (ia, ib, ic) = (1.0 / a.1, 1.0 / b.1, 1.0 / c.1);
            for iy in ymin..ymax {
                for ix in xmin..xmax {
                    let p = [ix as f64 + 0.5, iy as f64 + 0.5];
                    let w0 =
                        ((pb[0] - p[0]) * (pc[1] - p[1]) - (pb[1] - p[1]) * (pc[0] - p[0])) / area;
                    let w1 =
                        ((pc[0] - p[0]) * (pa[1] - p[1]) - (pc[1] - p[1]) * (pa[0] - p[0])) / area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                        continue;
                    }
                    let inv = w0 * ia + w1 * ib + w2 * ic;
                    if inv > 0.0 {
                        let z = 1.0 / inv;
                        let cell = &mut zb.depth[iy * res + ix];
                        if z < *cell {
                            *cell = z;
                        }
                    }
                }
            }
        }
        zb
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An nu × nv grid on the unit sphere (u fastest; rows half a step
    /// off the poles): positions, which are also the normals.
    fn unit_sphere_grid(nu: usize, nv: usize) -> Vec<[f64; 3]> {
        let mut x = Vec::new();
        for iv in 0..nv {
            let th = std::f64::consts::PI * (iv as f64 + 0.5) / nv as f64;
            for iu in 0..nu {
                let ph = std::f64::consts::TAU * iu as f64 / nu as f64;
                x.push([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]);
            }
        }
        x
    }

    /// A unit sphere grid: the far hemisphere is hidden from a far sensor.
    #[test]
    fn far_side_of_a_sphere_is_hidden() {
        let (nu, nv) = (40, 30);
        let x = unit_sphere_grid(nu, nv);
        let normals = x.clone();
        let g = GridSurface {
            x: &x,
            normals: &normals,
            nu,
            nv,
            closed_u: true,
            closed_v: false,
        };
        let s = [Sensor::at([0.0, 0.0, 10.0])];
        let vis = visible_samples(&g, &s, &VisibilityOptions::default());
        for (p, v) in x.iter().zip(&vis) {
            // Seen from z = 10, the cap z > 0.2 is visible and z < −0.2 not.
            if p[2] > 0.2 {
                assert!(*v, "{p:?} should be visible");
            }
            // (Away from the pole, where the grid leaves a hole.)
            if p[2] < -0.2 && p[2] > -0.98 {
                assert!(!*v, "{p:?} should be hidden");
            }
        }
        // Without the occlusion test the far side (facing away, two-sided
        // normals) would count as seen.
        let o = VisibilityOptions {
            resolution: 0,
            ..Default::default()
        };
        let vis0 = visible_samples(&g, &s, &o);
        assert!(vis0.iter().filter(|v| **v).count() > vis.iter().filter(|v| **v).count());
        // A second sensor on the other side sees the rest.
        let s2 = [s[0].clone(), Sensor::at([0.0, 0.0, -10.0])];
        let vis2 = visible_samples(&g, &s2, &VisibilityOptions::default());
        for (p, v) in x.iter().zip(&vis2) {
            if p[2].abs() > 0.2 {
                assert!(*v, "{p:?}");
            }
        }
    }

    /// With a light, a sample counts only where the camera sees it and the
    /// light reaches it: a camera above a sphere and a lamp to its side
    /// leave only the quarter facing both.
    #[test]
    fn unlit_samples_are_not_seen() {
        let (nu, nv) = (48, 36);
        let x = unit_sphere_grid(nu, nv);
        let g = GridSurface {
            x: &x,
            normals: &x,
            nu,
            nv,
            closed_u: true,
            closed_v: false,
        };
        let o = VisibilityOptions::default();
        let s = [Sensor::at([0.0, 0.0, 10.0]).with_light(Light::at([10.0, 0.0, 0.0]))];
        s[0].validate(0).unwrap();
        let vis = visible_samples(&g, &s, &o);
        for (p, v) in x.iter().zip(&vis) {
            if p[2] > 0.2 && p[0] > 0.2 {
                assert!(*v, "{p:?} is seen and lit");
            }
            // (The camera sees through the grid's hole at the far pole.)
            if (p[2] < -0.2 && p[2] > -0.98) || p[0] < -0.2 {
                assert!(!*v, "{p:?} is hidden or dark");
            }
        }
        // The light alone does not make a sample seen.
        let camera_only = visible_samples(&g, &[Sensor::at([0.0, 0.0, 10.0])], &o);
        assert!(
            camera_only.iter().filter(|v| **v).count() > vis.iter().filter(|v| **v).count() + 100
        );
        let bad = Sensor::at([0.0; 3]).with_light(Light {
            half_fov_deg: Some(20.0),
            ..Light::at([1.0, 0.0, 0.0])
        });
        let e = bad.validate(2).unwrap_err().to_string();
        assert!(e.contains("sensor 2's light"), "{e}");
    }

    #[test]
    fn field_of_view_and_validation() {
        let s = Sensor {
            origin: [0.0; 3],
            direction: Some([0.0, 0.0, 1.0]),
            half_fov_deg: Some(10.0),
            light: None,
        };
        s.validate(0).unwrap();
        let x = vec![[0.0, 0.0, 5.0], [5.0, 0.0, 5.0], [0.1, 0.0, 5.0]];
        let n = vec![[0.0, 0.0, 1.0]; 3];
        let g = GridSurface {
            x: &x,
            normals: &n,
            nu: 3,
            nv: 1,
            closed_u: false,
            closed_v: false,
        };
        let o = VisibilityOptions {
            resolution: 0,
            ..Default::default()
        };
        assert_eq!(visible_samples(&g, &[s], &o), [true, false, true]);
        let bad = Sensor {
            origin: [f64::NAN, 0.0, 0.0],
            ..Sensor::at([0.0; 3])
        };
        assert!(bad
            .validate(3)
            .unwrap_err()
            .to_string()
            .contains("sensor 3"));
        let bad = Sensor {
            half_fov_deg: Some(30.0),
            ..Sensor::at([0.0; 3])
        };
        assert!(bad.validate(0).is_err());
    }
}
