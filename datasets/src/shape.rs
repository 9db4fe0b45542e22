//! Ray-castable shapes in their own local frame: analytic primitives (plane,
//! sphere, cylinder, box, torus) and, in [`crate::mesh`], triangle meshes.
//!
//! The [`Shape`] trait is the whole interface a renderable object needs:
//! anything that can be ray-cast (or tessellated into a [`crate::mesh::TriMesh`])
//! can be put in a scene.

use nalgebra::{Point3, Vector3};

/// A ray `origin + t · dir` with `dir` of unit length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: Point3<f64>,
    pub dir: Vector3<f64>,
}

impl Ray {
    /// A ray with its direction normalised.
    pub fn new(origin: Point3<f64>, dir: Vector3<f64>) -> Self {
        Self {
            origin,
            dir: dir.normalize(),
        }
    }

    pub fn at(&self, t: f64) -> Point3<f64> {
        self.origin + self.dir * t
    }
}

/// A ray–surface intersection in the shape's local frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalHit {
    /// Ray parameter (distance, since rays have unit directions).
    pub t: f64,
    /// Unit outward normal.
    pub normal: Vector3<f64>,
    /// Surface coordinates for textures, in millimetres where the shape has a
    /// natural flat parametrisation (plane: local x, y).
    pub uv: [f64; 2],
}

/// An axis-aligned box in a local frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: Point3<f64>,
    pub max: Point3<f64>,
}

impl Bounds {
    pub fn center(&self) -> Point3<f64> {
        nalgebra::center(&self.min, &self.max)
    }

    pub fn radius(&self) -> f64 {
        (self.max - self.min).norm() / 2.0
    }

    /// The eight corners.
    pub fn corners(&self) -> [Point3<f64>; 8] {
        let (a, b) = (self.min, self.max);
        [
            Point3::new(a.x, a.y, a.z),
            Point3::new(b.x, a.y, a.z),
            Point3::new(a.x, b.y, a.z),
            Point3::new(b.x, b.y, a.z),
            Point3::new(a.x, a.y, b.z),
            Point3::new(b.x, a.y, b.z),
            Point3::new(a.x, b.y, b.z),
            Point3::new(b.x, b.y, b.z),
        ]
    }

    /// Slab test: the parameter interval where the ray is inside the box.
    pub fn ray_interval(&self, ray: &Ray) -> Option<(f64, f64)> {
        let mut t0 = f64::NEG_INFINITY;
        let mut t1 = f64::INFINITY;
        for i in 0..3 {
            let inv = 1.0 / ray.dir[i];
            let mut a = (self.min[i] - ray.origin[i]) * inv;
            let mut b = (self.max[i] - ray.origin[i]) * inv;
            if a > b {
                std::mem::swap(&mut a, &mut b);
            }
            // NaN (ray in the slab's plane and parallel) keeps the old bound.
            if a > t0 {
                t0 = a;
            }
            if b < t1 {
                t1 = b;
            }
        }
        (t0 <= t1).then_some((t0, t1))
    }
}

/// Anything that can be ray-cast in its local frame.
pub trait Shape: Send + Sync + std::fmt::Debug {
    /// The nearest intersection with `t_min < t < t_max`.
    fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<LocalHit>;
    /// Whether a point lies strictly inside the (closed) shape; open
    /// surfaces (planes) contain nothing.
    fn contains(&self, p: &Point3<f64>) -> bool;
    /// A local bounding box.
    fn bounds(&self) -> Bounds;
    /// A short name of the kind ("sphere", "mesh", …).
    fn kind(&self) -> &'static str;
}

/// A rectangle (or an infinite plane) `z = 0` in local coordinates, normal +z,
/// visible from both sides. `uv` is the local (x, y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneShape {
    /// Half extents along local x and y; infinite for an unbounded plane.
    pub half: [f64; 2],
}

impl Shape for PlaneShape {
    fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<LocalHit> {
        if ray.dir.z.abs() < 1e-15 {
            return None;
        }
        let t = -ray.origin.z / ray.dir.z;
        if !(t > t_min && t < t_max) {
            return None;
        }
        let p = ray.at(t);
        if p.x.abs() > self.half[0] || p.y.abs() > self.half[1] {
            return None;
        }
        // Face the incoming ray: a plane is two-sided.
        let normal = if ray.dir.z < 0.0 {
            Vector3::z()
        } else {
            -Vector3::z()
        };
        Some(LocalHit {
            t,
            normal,
            uv: [p.x, p.y],
        })
    }

    fn contains(&self, _p: &Point3<f64>) -> bool {
        false
    }

    fn bounds(&self) -> Bounds {
        let h = [self.half[0].min(1e7), self.half[1].min(1e7)];
        Bounds {
            min: Point3::new(-h[0], -h[1], 0.0),
            max: Point3::new(h[0], h[1], 0.0),
        }
    }

    fn kind(&self) -> &'static str {
        "plane"
    }
}

/// A sphere centred at the local origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereShape {
    pub radius: f64,
}

/// Roots of `t² + 2·b·t + c = 0` in increasing order (numerically stable form).
fn half_quadratic(b: f64, c: f64) -> Option<(f64, f64)> {
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    // q = −(b + sign(b)·√disc); roots q and c/q avoid cancellation.
    let q = if b >= 0.0 { -(b + s) } else { -(b - s) };
    if q == 0.0 {
        return Some((0.0, 0.0));
    }
    let (r0, r1) = (q, c / q);
    Some(if r0 <= r1 { (r0, r1) } else { (r1, r0) })
}

impl Shape for SphereShape {
    fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<LocalHit> {
        let o = ray.origin.coords;
        let b = o.dot(&ray.dir);
        let c = o.norm_squared() - self.radius * self.radius;
        let (t0, t1) = half_quadratic(b, c)?;
        let t = [t0, t1].into_iter().find(|&t| t > t_min && t < t_max)?;
        let p = ray.at(t);
        let n = p.coords / self.radius;
        // Longitude/latitude in millimetres along the equator/meridian.
        let uv = [
            n.y.atan2(n.x) * self.radius,
            n.z.clamp(-1.0, 1.0).asin() * self.radius,
        ];
        Some(LocalHit { t, normal: n, uv })
    }

    fn contains(&self, p: &Point3<f64>) -> bool {
        p.coords.norm() < self.radius
    }

    fn bounds(&self) -> Bounds {
        let r = Vector3::repeat(self.radius);
        Bounds {
            min: Point3::from(-r),
            max: Point3::from(r),
        }
    }

    fn kind(&self) -> &'static str {
        "sphere"
    }
}

/// A closed cylinder around local z, from `z = −height/2` to `+height/2`,
/// with flat caps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderShape {
    pub radius: f64,
    pub height: f64,
}

impl Shape for CylinderShape {
    fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<LocalHit> {
        let h = self.height / 2.0;
        let (o, d) = (ray.origin, ray.dir);
        let mut best: Option<LocalHit> = None;
        let mut consider = |hit: LocalHit| {
            if hit.t > t_min && hit.t < t_max && best.is_none_or(|b| hit.t < b.t) {
                best = Some(hit);
            }
        };
        // Side: (ox + t dx)² + (oy + t dy)² = r², scaled to a unit quadratic.
        let a = d.x * d.x + d.y * d.y;
        if a > 1e-18 {
            let b = (o.x * d.x + o.y * d.y) / a;
            let c = (o.x * o.x + o.y * o.y - self.radius * self.radius) / a;
            if let Some((t0, t1)) = half_quadratic(b, c) {
                for t in [t0, t1] {
                    let p = ray.at(t);
                    if p.z.abs() <= h {
                        let n = Vector3::new(p.x, p.y, 0.0) / self.radius;
                        consider(LocalHit {
                            t,
                            normal: n,
                            uv: [p.y.atan2(p.x) * self.radius, p.z],
                        });
                    }
                }
            }
        }
        // Caps.
        if d.z.abs() > 1e-15 {
            for (z, nz) in [(h, 1.0), (-h, -1.0)] {
                let t = (z - o.z) / d.z;
                let p = ray.at(t);
                if p.x * p.x + p.y * p.y <= self.radius * self.radius {
                    consider(LocalHit {
                        t,
                        normal: Vector3::new(0.0, 0.0, nz),
                        uv: [p.x, p.y],
                    });
                }
            }
        }
        best
    }

    fn contains(&self, p: &Point3<f64>) -> bool {
        p.x * p.x + p.y * p.y < self.radius * self.radius && p.z.abs() < self.height / 2.0
    }

    fn bounds(&self) -> Bounds {
        let e = Vector3::new(self.radius, self.radius, self.height / 2.0);
        Bounds {
            min: Point3::from(-e),
            max: Point3::from(e),
        }
    }

    fn kind(&self) -> &'static str {
        "cylinder"
    }
}

/// An axis-aligned box centred at the local origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxShape {
    pub half: Vector3<f64>,
}

impl Shape for BoxShape {
    fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<LocalHit> {
        let b = self.bounds();
        let (t0, t1) = b.ray_interval(ray)?;
        let t = [t0, t1].into_iter().find(|&t| t > t_min && t < t_max)?;
        let p = ray.at(t);
        // The face is the axis where the point sits closest to the boundary.
        let rel = Vector3::new(p.x / self.half.x, p.y / self.half.y, p.z / self.half.z);
        let axis = rel.iamax();
        let mut normal = Vector3::zeros();
        normal[axis] = rel[axis].signum();
        let (i, j) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        Some(LocalHit {
            t,
            normal,
            uv: [p[i], p[j]],
        })
    }

    fn contains(&self, p: &Point3<f64>) -> bool {
        (0..3).all(|i| p[i].abs() < self.half[i])
    }

    fn bounds(&self) -> Bounds {
        Bounds {
            min: Point3::from(-self.half),
            max: Point3::from(self.half),
        }
    }

    fn kind(&self) -> &'static str {
        "box"
    }
}

/// A torus around local z: major radius `major` (centre of the tube to the
/// axis), tube radius `minor`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorusShape {
    pub major: f64,
    pub minor: f64,
}

impl TorusShape {
    /// Implicit function: (|p|² + R² − r²)² − 4R²(x² + y²); negative inside.
    fn f(&self, p: &Point3<f64>) -> f64 {
        let (rr, r2) = (self.major * self.major, self.minor * self.minor);
        let s = p.coords.norm_squared() + rr - r2;
        s * s - 4.0 * rr * (p.x * p.x + p.y * p.y)
    }
}

impl Shape for TorusShape {
    fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<LocalHit> {
        // The quartic f(o + t d) = 0, found by bracketing sign changes inside
        // the bounding box and bisecting: robust and exact to 1e-12 mm, and
        // fast enough for the few pixels a torus covers.
        let (b0, b1) = self.bounds().ray_interval(ray)?;
        let lo = b0.max(t_min);
        let hi = b1.min(t_max);
        if lo >= hi {
            return None;
        }
        // Steps much finer than the tube so no crossing pair is skipped
        // (a ray crosses the tube over at least ~minor/… when it is not grazing).
        let step = (self.minor / 8.0).max(1e-6);
        let n = (((hi - lo) / step).ceil() as usize).clamp(8, 100_000);
        let dt = (hi - lo) / n as f64;
        let mut ta = lo;
        let mut fa = self.f(&ray.at(ta));
        for k in 1..=n {
            let tb = lo + dt * k as f64;
            let fb = self.f(&ray.at(tb));
            if fa == 0.0 || fa.signum() != fb.signum() {
                let (mut a, mut b, mut fa2) = (ta, tb, fa);
                for _ in 0..80 {
                    let m = 0.5 * (a + b);
                    let fm = self.f(&ray.at(m));
                    if fm.signum() == fa2.signum() && fm != 0.0 {
                        a = m;
                        fa2 = fm;
                    } else {
                        b = m;
                    }
                    if b - a < 1e-12 {
                        break;
                    }
                }
                let t = 0.5 * (a + b);
                if t > t_min && t < t_max {
                    let p = ray.at(t);
                    // Gradient of the implicit function, normalised.
                    let rr = self.major * self.major;
                    let s = p.coords.norm_squared() + rr - self.minor * self.minor;
                    let g = Vector3::new(
                        4.0 * p.x * s - 8.0 * rr * p.x,
                        4.0 * p.y * s - 8.0 * rr * p.y,
                        4.0 * p.z * s,
                    );
                    let normal = if g.norm() > 0.0 {
                        g.normalize()
                    } else {
                        Vector3::z()
                    };
                    let phi = p.y.atan2(p.x);
                    let rho = (p.x * p.x + p.y * p.y).sqrt() - self.major;
                    let theta = p.z.atan2(rho);
                    return Some(LocalHit {
                        t,
                        normal,
                        uv: [phi * self.major, theta * self.minor],
                    });
                }
            }
            ta = tb;
            fa = fb;
        }
        None
    }

    fn contains(&self, p: &Point3<f64>) -> bool {
        self.f(p) < 0.0
    }

    fn bounds(&self) -> Bounds {
        let e = Vector3::new(self.major + self.minor, self.major + self.minor, self.minor);
        Bounds {
            min: Point3::from(-e),
            max: Point3::from(e),
        }
    }

    fn kind(&self) -> &'static str {
        "torus"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(o: [f64; 3], d: [f64; 3]) -> Ray {
        Ray::new(Point3::from(o), Vector3::from(d))
    }

    #[test]
    fn sphere_hit_is_on_surface_and_nearest() {
        let s = SphereShape { radius: 10.0 };
        let h = s
            .intersect(&ray([0.0, 0.0, -50.0], [0.0, 0.0, 1.0]), 0.0, f64::MAX)
            .unwrap();
        assert!((h.t - 40.0).abs() < 1e-12);
        assert!((h.normal - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        // From inside, the far wall.
        let h = s
            .intersect(&ray([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]), 1e-9, f64::MAX)
            .unwrap();
        assert!((h.t - 10.0).abs() < 1e-12);
    }

    #[test]
    fn cylinder_side_and_caps() {
        let c = CylinderShape {
            radius: 5.0,
            height: 20.0,
        };
        let h = c
            .intersect(&ray([-30.0, 0.0, 3.0], [1.0, 0.0, 0.0]), 0.0, f64::MAX)
            .unwrap();
        assert!((h.t - 25.0).abs() < 1e-12);
        let h = c
            .intersect(&ray([1.0, 1.0, 40.0], [0.0, 0.0, -1.0]), 0.0, f64::MAX)
            .unwrap();
        assert!((h.t - 30.0).abs() < 1e-12 && h.normal.z == 1.0);
        assert!(c
            .intersect(&ray([-30.0, 0.0, 11.0], [1.0, 0.0, 0.0]), 0.0, f64::MAX)
            .is_none());
    }

    #[test]
    fn box_and_torus_hits() {
        let b = BoxShape {
            half: Vector3::new(1.0, 2.0, 3.0),
        };
        let h = b
            .intersect(&ray([0.0, -10.0, 0.0], [0.0, 1.0, 0.0]), 0.0, f64::MAX)
            .unwrap();
        assert!((h.t - 8.0).abs() < 1e-12 && h.normal.y == -1.0);
        let t = TorusShape {
            major: 20.0,
            minor: 5.0,
        };
        // Along x through the tube: enters at x = −25.
        let h = t
            .intersect(&ray([-60.0, 0.0, 0.0], [1.0, 0.0, 0.0]), 0.0, f64::MAX)
            .unwrap();
        assert!((h.t - 35.0).abs() < 1e-9, "{}", h.t);
        assert!((h.normal - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-9);
        // Through the hole: misses.
        assert!(t
            .intersect(&ray([0.0, 0.0, -60.0], [0.0, 0.0, 1.0]), 0.0, f64::MAX)
            .is_none());
        assert!(t.contains(&Point3::new(20.0, 0.0, 0.0)));
        assert!(!t.contains(&Point3::origin()));
    }
}
