//! Synthetic range images of an analytic scene, for tests and benchmarks:
//! a non-symmetric cluster of spheres and boxes ray-cast through a
//! [`Camera`] from any pose, with Gaussian range noise. The analytic surface
//! gives exact distances and normals to measure against.

use genscan_calibration::{Camera, Pose};
use nalgebra::{Point2, Point3, Vector3};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::RangeImage;

/// A union of spheres and axis-aligned boxes (world frame, millimetres).
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// (centre, radius)
    pub spheres: Vec<(Point3<f64>, f64)>,
    /// (min corner, max corner)
    pub boxes: Vec<(Point3<f64>, Point3<f64>)>,
    /// Turntable orbit of [`Scene::view`]: camera distance from the z axis
    /// and height above the origin.
    pub orbit_radius: f64,
    pub orbit_height: f64,
}

impl Default for Scene {
    /// An object about 140 mm across with no rotational symmetry, so
    /// registration is well posed.
    fn default() -> Self {
        Self {
            spheres: vec![
                (Point3::new(0.0, 0.0, 0.0), 45.0),
                (Point3::new(40.0, 25.0, 20.0), 25.0),
                (Point3::new(-30.0, 35.0, -10.0), 18.0),
                (Point3::new(-15.0, -40.0, 30.0), 15.0),
            ],
            boxes: vec![
                (
                    Point3::new(-60.0, -20.0, -55.0),
                    Point3::new(10.0, 30.0, -30.0),
                ),
                (
                    Point3::new(20.0, -50.0, -20.0),
                    Point3::new(45.0, -15.0, 15.0),
                ),
            ],
            orbit_radius: 400.0,
            orbit_height: 120.0,
        }
    }
}

fn sphere_hit(o: &Point3<f64>, d: &Vector3<f64>, c: &Point3<f64>, r: f64) -> Option<f64> {
    let oc = o - c;
    let b = oc.dot(d);
    let disc = b * b - (oc.norm_squared() - r * r);
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    [-b - s, -b + s].into_iter().find(|&t| t > 1e-9)
}

fn box_hit(o: &Point3<f64>, d: &Vector3<f64>, lo: &Point3<f64>, hi: &Point3<f64>) -> Option<f64> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..3 {
        let inv = 1.0 / d[k];
        let (a, b) = ((lo[k] - o[k]) * inv, (hi[k] - o[k]) * inv);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    if t1 < t0.max(1e-9) {
        None
    } else if t0 > 1e-9 {
        Some(t0)
    } else {
        Some(t1)
    }
}

impl Scene {
    /// Signed distance to each primitive's surface (negative inside).
    fn primitive_sdf(&self, p: &Point3<f64>) -> impl Iterator<Item = (f64, Vector3<f64>)> + '_ {
        let p = *p;
        let s = self.spheres.iter().map(move |(c, r)| {
            let d = p - c;
            (d.norm() - r, d.normalize())
        });
        let b = self.boxes.iter().map(move |(lo, hi)| {
            let c = nalgebra::center(lo, hi);
            let half = (hi - lo) / 2.0;
            let q = (p - c).abs() - half;
            let outside = q.map(|v| v.max(0.0));
            let inside = q.max().min(0.0);
            // Outward normal: along the largest axis inside, else the
            // direction to the nearest surface point.
            let n = if outside.norm() > 0.0 {
                outside.component_mul(&(p - c).map(f64::signum)).normalize()
            } else {
                let k = q.imax();
                let mut n = Vector3::zeros();
                n[k] = (p[k] - c[k]).signum();
                n
            };
            (outside.norm() + inside, n)
        });
        s.chain(b)
    }

    /// Distance from a world point to the scene's surface (|union SDF|).
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        self.primitive_sdf(p)
            .map(|(d, _)| d)
            .fold(f64::INFINITY, f64::min)
            .abs()
    }

    /// The outward normal of the surface nearest to a world point.
    pub fn normal(&self, p: &Point3<f64>) -> Option<Vector3<f64>> {
        self.primitive_sdf(p)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, n)| n)
    }

    /// The nearest hit of a world ray (unit direction) and the surface normal there.
    pub fn cast(&self, o: &Point3<f64>, d: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let mut best: Option<(f64, usize)> = None;
        let hits = self
            .spheres
            .iter()
            .map(|(c, r)| sphere_hit(o, d, c, *r))
            .chain(self.boxes.iter().map(|(lo, hi)| box_hit(o, d, lo, hi)));
        for (k, t) in hits.enumerate() {
            if let Some(t) = t {
                if best.is_none_or(|(b, _)| t < b) {
                    best = Some((t, k));
                }
            }
        }
        let (t, k) = best?;
        let p = o + d * t;
        let n = if k < self.spheres.len() {
            (p - self.spheres[k].0).normalize()
        } else {
            self.primitive_sdf(&p).nth(k)?.1
        };
        Some((t, n))
    }

    /// A range image seen by `camera` at `pose` (`T_cam_world`), with
    /// Gaussian noise of `sigma` along each ray and confidence = cosine of
    /// the incidence angle.
    pub fn render(&self, camera: &Camera, pose: &Pose, sigma: f64, seed: u64) -> RangeImage {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let world = pose.inverse();
        let eye = Point3::from(world.translation);
        let mut range = RangeImage::empty(camera.width, camera.height);
        range.camera = Some(*camera);
        for y in 0..camera.height {
            for x in 0..camera.width {
                let Ok(d_cam) = camera.unproject(Point2::new(x as f64, y as f64)) else {
                    continue;
                };
                let d = world.apply_vector(&d_cam);
                // Always draw, hit or not, so the noise of a pixel does not
                // depend on what other pixels saw.
                let noise = gaussian(&mut rng) * sigma;
                if let Some((t, n)) = self.cast(&eye, &d) {
                    let cos = n.dot(&-d);
                    let p = d_cam * (t + noise);
                    let i = range.index(x, y);
                    range.points[i] = [p.x as f32, p.y as f32, p.z as f32];
                    range.confidence[i] = cos.clamp(0.0, 1.0) as f32;
                }
            }
        }
        range
    }

    /// The camera of [`Scene::view`] for a `width`×`height` image.
    pub fn camera(&self, width: u32, height: u32) -> Camera {
        let f = width as f64 * 1.6;
        Camera::new(
            width,
            height,
            f,
            f,
            (width as f64 - 1.0) / 2.0,
            (height as f64 - 1.0) / 2.0,
        )
    }

    /// The turntable pose `T_cam_world` of the view at `angle_deg`: the
    /// camera on a circle around the world z axis, looking at the origin.
    pub fn view_pose(&self, angle_deg: f64) -> Pose {
        let a = angle_deg.to_radians();
        let eye = Point3::new(
            self.orbit_radius * a.cos(),
            self.orbit_radius * a.sin(),
            self.orbit_height,
        );
        Pose::look_at(eye, Point3::origin(), Vector3::z())
    }

    /// A turntable view: the range image (camera frame) and its `T_cam_world`.
    pub fn view(
        &self,
        width: u32,
        height: u32,
        angle_deg: f64,
        sigma: f64,
        seed: u64,
    ) -> (RangeImage, Pose) {
        let pose = self.view_pose(angle_deg);
        (
            self.render(&self.camera(width, height), &pose, sigma, seed),
            pose,
        )
    }
}

/// A standard normal sample (Box–Muller).
pub fn gaussian(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A seeded source of noise for synthetic data (ChaCha8: the same numbers on
/// every platform).
pub struct Noise {
    rng: ChaCha8Rng,
}

impl Noise {
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// A standard normal sample.
    pub fn normal(&mut self) -> f64 {
        gaussian(&mut self.rng)
    }

    /// A uniform sample in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.rng.random::<f64>()
    }
}
