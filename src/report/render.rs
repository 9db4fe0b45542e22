//! Pictures for reports and `genscan show`: triangle meshes ray-cast with
//! the datasets crate's BVH mesh ([`genscan_datasets::mesh::TriMesh`]),
//! point clouds splatted with a z-buffer, range images shaded in their
//! camera's view.

use genscan_datasets::mesh::TriMesh;
use genscan_datasets::shape::{Ray, Shape};
use genscan_fit::GenerativeModel;
use genscan_reconstruct::RangeImage;
use image::RgbImage;
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

/// Where the virtual camera looks from: an orbit around the object's
/// bounding sphere. Azimuth turns about `up`, elevation lifts toward it;
/// azimuth 0 and elevation 0 look along `forward`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
    /// Viewing direction at azimuth = elevation = 0.
    pub forward: Vector3<f64>,
    /// The up direction of the picture.
    pub up: Vector3<f64>,
    pub width: u32,
    pub height: u32,
    /// Vertical field of view.
    pub fov_deg: f64,
    /// Camera-frame data seen from the camera itself: at azimuth and
    /// elevation 0 the eye sits at the origin (where the camera that took
    /// the data was) and turns toward the object, framing it. Data behind
    /// that camera, and any other angle, use the orbit.
    pub from_camera: bool,
}

impl View {
    /// A view of camera-frame data (x right, y down, z forward) as its camera
    /// saw it, turned by azimuth and elevation.
    pub fn camera_frame(azimuth_deg: f64, elevation_deg: f64, width: u32, height: u32) -> Self {
        View {
            azimuth_deg,
            elevation_deg,
            forward: Vector3::z(),
            up: -Vector3::y(),
            width,
            height,
            fov_deg: 30.0,
            from_camera: false,
        }
    }

    /// [`View::camera_frame`] at azimuth = elevation = 0 from where the
    /// camera stood ([`View::from_camera`]).
    pub fn as_the_camera_saw_it(width: u32, height: u32) -> Self {
        View {
            from_camera: true,
            ..View::camera_frame(0.0, 0.0, width, height)
        }
    }
}

impl Default for View {
    fn default() -> Self {
        View::camera_frame(0.0, 0.0, 480, 360)
    }
}

/// A pinhole looking at a bounding sphere.
struct Eye {
    origin: Point3<f64>,
    forward: Vector3<f64>,
    right: Vector3<f64>,
    up: Vector3<f64>,
    tan_half: f64,
    aspect: f64,
}

impl Eye {
    fn new(view: &View, centre: Point3<f64>, radius: f64) -> Eye {
        let at_origin = view.from_camera
            && view.azimuth_deg == 0.0
            && view.elevation_deg == 0.0
            && centre.coords.dot(&view.forward) > radius * 1.05;
        if at_origin {
            return Eye::at_origin(view, centre, radius);
        }
        let up0 = view.up.normalize();
        let f0 = (view.forward - up0 * view.forward.dot(&up0)).normalize();
        let r0 = f0.cross(&up0);
        let (az, el) = (
            view.azimuth_deg.to_radians(),
            view.elevation_deg.to_radians(),
        );
        // Direction from the object toward the eye.
        let back = (-f0 * az.cos() + r0 * az.sin()) * el.cos() + up0 * el.sin();
        let tan_half = (view.fov_deg.to_radians() / 2.0).tan();
        let dist = radius.max(1e-9) / (tan_half.atan().sin()) * 1.05;
        let origin = centre + back * dist;
        let forward = -back;
        // Near the poles the up vector is ill-defined: fall back to f0.
        let mut right = forward.cross(&up0);
        if right.norm() < 1e-6 {
            right = forward.cross(&f0);
        }
        let right = right.normalize();
        let up = right.cross(&forward).normalize();
        Eye {
            origin,
            forward,
            right,
            up,
            tan_half,
            aspect: view.width as f64 / view.height.max(1) as f64,
        }
    }

    /// The eye at the origin turned toward `centre`, the sphere filling
    /// the picture's height.
    fn at_origin(view: &View, centre: Point3<f64>, radius: f64) -> Eye {
        let dist = centre.coords.norm();
        let forward = centre.coords / dist;
        let mut right = forward.cross(&view.up.normalize());
        if right.norm() < 1e-6 {
            right = forward.cross(&view.forward.normalize());
        }
        let right = right.normalize();
        let up = right.cross(&forward).normalize();
        let aspect = view.width as f64 / view.height.max(1) as f64;
        Eye {
            origin: Point3::origin(),
            forward,
            right,
            up,
            tan_half: radius / (dist * dist - radius * radius).sqrt() * 1.05 / aspect.min(1.0),
            aspect,
        }
    }

    fn ray(&self, x: f64, y: f64, w: u32, h: u32) -> Ray {
        let sx = (2.0 * (x + 0.5) / w as f64 - 1.0) * self.tan_half * self.aspect;
        let sy = (2.0 * (y + 0.5) / h as f64 - 1.0) * self.tan_half;
        Ray::new(self.origin, self.forward + self.right * sx - self.up * sy)
    }

    /// Pixel position and depth of a point, when in front of the eye.
    fn project(&self, p: &Point3<f64>, w: u32, h: u32) -> Option<(f64, f64, f64)> {
        let d = p - self.origin;
        let z = d.dot(&self.forward);
        if z <= 1e-9 {
            return None;
        }
        let sx = d.dot(&self.right) / (z * self.tan_half * self.aspect);
        let sy = -d.dot(&self.up) / (z * self.tan_half);
        Some((
            (sx + 1.0) * w as f64 / 2.0 - 0.5,
            (sy + 1.0) * h as f64 / 2.0 - 0.5,
            z,
        ))
    }
}

/// Bounding sphere of points (box centre, largest distance).
pub fn bounding_sphere(points: &[Point3<f64>]) -> Option<(Point3<f64>, f64)> {
    let first = points.first()?;
    let (mut lo, mut hi) = (*first, *first);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let c = nalgebra::center(&lo, &hi);
    let r = points.iter().map(|p| (p - c).norm()).fold(0.0, f64::max);
    Some((c, r.max(1e-9)))
}

/// Colours of a cloud that stand out on the background: one saturated
/// blue when the points have normals (the shading shows the shape), else
/// a ramp over depth (camera-frame z) so the shape still reads.
pub fn cloud_colours(points: &[Point3<f64>], normals: Option<&[Vector3<f64>]>) -> Vec<[f64; 3]> {
    if normals.is_some() {
        return vec![CLOUD_COLOUR; points.len()];
    }
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.z), b.max(p.z))
        });
    points
        .iter()
        .map(|p| colormap(if hi > lo { (p.z - lo) / (hi - lo) } else { 0.5 }))
        .collect()
}

/// The colour of points with normals in `show` and the report.
pub const CLOUD_COLOUR: [f64; 3] = [0.22, 0.47, 0.85];

/// Background grey of every picture.
const BACKGROUND: [u8; 3] = [238, 240, 243];

/// Lambert shading of a two-sided surface lit from over the viewer's
/// shoulder, plus ambient.
fn shade(n: &Vector3<f64>, eye: &Eye, base: [f64; 3]) -> [u8; 3] {
    let light = (-eye.forward + eye.up * 0.6 - eye.right * 0.4).normalize();
    let k = 0.25 + 0.75 * n.dot(&light).abs();
    base.map(|c| (c * k * 255.0).clamp(0.0, 255.0) as u8)
}

/// A triangle mesh ray-cast from `view`, shaded in one colour.
pub fn render_mesh(
    vertices: &[Point3<f64>],
    triangles: &[[u32; 3]],
    view: &View,
    colour: [f64; 3],
) -> Result<RgbImage, String> {
    let (centre, radius) = bounding_sphere(vertices).ok_or("the mesh has no vertices")?;
    let mesh = TriMesh::new(vertices.to_vec(), triangles.to_vec())?;
    let eye = Eye::new(view, centre, radius);
    let (w, h) = (view.width, view.height);
    let rows: Vec<Vec<u8>> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut row = Vec::with_capacity(w as usize * 3);
            for x in 0..w {
                let ray = eye.ray(x as f64, y as f64, w, h);
                let c = match mesh.intersect(&ray, 1e-9, f64::INFINITY) {
                    Some(hit) => shade(&hit.normal, &eye, colour),
                    None => BACKGROUND,
                };
                row.extend_from_slice(&c);
            }
            row
        })
        .collect();
    RgbImage::from_raw(w, h, rows.concat()).ok_or_else(|| "image size".to_string())
}

/// A generative model tessellated and ray-cast.
pub fn render_model(
    model: &GenerativeModel,
    view: &View,
    colour: [f64; 3],
) -> Result<RgbImage, String> {
    let m = model.tessellate(96, 96);
    let v: Vec<Point3<f64>> = m.vertices.iter().map(|p| Point3::from(*p)).collect();
    render_mesh(&v, &m.triangles, view, colour)
}

/// Points splatted as small discs with a z-buffer, each in its colour
/// (shaded by its normal when given).
pub fn render_points(
    points: &[Point3<f64>],
    normals: Option<&[Vector3<f64>]>,
    colours: &[[f64; 3]],
    view: &View,
) -> Result<RgbImage, String> {
    let frame = bounding_sphere(points).ok_or("the cloud has no points")?;
    render_points_framed(points, normals, colours, view, frame)
}

/// As [`render_points`], framing the sphere `frame` (centre, radius) instead
/// of the whole cloud (points outside it may fall off the picture).
pub fn render_points_framed(
    points: &[Point3<f64>],
    normals: Option<&[Vector3<f64>]>,
    colours: &[[f64; 3]],
    view: &View,
    frame: (Point3<f64>, f64),
) -> Result<RgbImage, String> {
    if points.is_empty() {
        return Err("the cloud has no points".into());
    }
    let (centre, radius) = frame;
    let eye = Eye::new(view, centre, radius);
    let (w, h) = (view.width, view.height);
    // Splat size from the density of the points inside the frame: enough
    // discs to cover the silhouette.
    let inside = points
        .iter()
        .filter(|p| (*p - centre).norm() <= radius)
        .count()
        .max(1);
    let r = ((w as f64 * h as f64) / (inside as f64 * 3.0))
        .sqrt()
        .clamp(1.0, 4.0);
    let mut depth = vec![f64::INFINITY; (w * h) as usize];
    let mut img = RgbImage::from_pixel(w, h, image::Rgb(BACKGROUND));
    for (i, p) in points.iter().enumerate() {
        let Some((px, py, z)) = eye.project(p, w, h) else {
            continue;
        };
        let c = match normals.and_then(|n| n.get(i)).filter(|n| n.norm() > 0.0) {
            Some(n) => shade(n, &eye, colours[i]),
            None => colours[i].map(|c| (c * 255.0) as u8),
        };
        let ri = r.ceil() as i64;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                if (dx * dx + dy * dy) as f64 > r * r {
                    continue;
                }
                let (x, y) = (px.round() as i64 + dx, py.round() as i64 + dy);
                if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                    continue;
                }
                let k = (y as u32 * w + x as u32) as usize;
                if z < depth[k] {
                    depth[k] = z;
                    img.put_pixel(x as u32, y as u32, image::Rgb(c));
                }
            }
        }
    }
    Ok(img)
}

/// A range image shaded in its own camera's view: Lambert shading of
/// normals from neighbouring pixels, tinted by depth; background where
/// there is no data. `tint` overrides the depth tint per pixel.
pub fn render_range(range: &RangeImage, tint: Option<&[[f64; 3]]>) -> RgbImage {
    let (w, h) = (range.width, range.height);
    let (zmin, zmax) = depth_range(range).unwrap_or((0.0, 0.0));
    let light = Vector3::new(-0.3, -0.5, -1.0).normalize();
    let mut img = RgbImage::from_pixel(w, h, image::Rgb(BACKGROUND));
    for y in 0..h {
        for x in 0..w {
            let Some(p) = range.get(x, y) else { continue };
            let nb = |dx: i32, dy: i32| {
                let (xx, yy) = (x as i32 + dx, y as i32 + dy);
                if xx < 0 || yy < 0 || xx >= w as i32 || yy >= h as i32 {
                    None
                } else {
                    range.get(xx as u32, yy as u32)
                }
            };
            let diff = |a: Option<Point3<f64>>, b: Option<Point3<f64>>| match (a, b) {
                (Some(a), Some(b)) => a - b,
                (Some(a), None) => a - p,
                (None, Some(b)) => p - b,
                _ => Vector3::zeros(),
            };
            let n = diff(nb(1, 0), nb(-1, 0)).cross(&diff(nb(0, 1), nb(0, -1)));
            let k = if n.norm() > 0.0 {
                let n = n.normalize();
                0.2 + 0.8 * n.dot(&light).abs()
            } else {
                0.6
            };
            let base = match tint {
                Some(t) => t[range.index(x, y)],
                None => {
                    let t = if zmax > zmin {
                        (p.z - zmin) / (zmax - zmin)
                    } else {
                        0.5
                    };
                    colormap(t)
                }
            };
            img.put_pixel(
                x,
                y,
                image::Rgb(base.map(|c| (c * k * 255.0).clamp(0.0, 255.0) as u8)),
            );
        }
    }
    img
}

/// Nearest and farthest depth (z) of a range image's points: the range of
/// [`render_range`]'s depth tint (`colormap` over it, near blue).
pub fn depth_range(range: &RangeImage) -> Option<(f64, f64)> {
    range
        .points
        .iter()
        .filter(|p| p[2].is_finite())
        .map(|p| p[2] as f64)
        .fold(None, |acc, z| match acc {
            None => Some((z, z)),
            Some((a, b)) => Some((f64::min(a, z), f64::max(b, z))),
        })
}

/// A perceptually ordered blue → green → yellow → red ramp (0–1 per channel).
pub fn colormap(t: f64) -> [f64; 3] {
    genscan_datasets::preview::colormap(t).map(|c| c as f64 / 255.0)
}

/// PNG bytes of an image.
pub fn png_bytes(img: &RgbImage) -> Vec<u8> {
    let mut bytes = Vec::new();
    image::DynamicImage::ImageRgb8(img.clone())
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .expect("PNG encoding into memory cannot fail");
    bytes
}

/// A quaternion (w, x, y, z) of a rotation matrix.
fn quat_of(r: &nalgebra::Matrix3<f64>) -> [f64; 4] {
    let q = nalgebra::UnitQuaternion::from_matrix(r);
    [q.w, q.i, q.j, q.k]
}

/// Hamilton product a ⊗ b of (w, x, y, z) quaternions.
fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// The model moved rigidly by `pose` (x' = R·x + t): its extrinsics become
/// t' = R·t + T and q' = r ⊗ q (eq. 13–15: M(q') = |q|²·R(r)·R(q̂)).
pub fn transform_model(m: &GenerativeModel, pose: &genscan_calibration::Pose) -> GenerativeModel {
    let mut out = m.clone();
    let t = Vector3::from(m.translation);
    let t2 = pose.rotation * t + pose.translation;
    out.translation = [t2.x, t2.y, t2.z];
    out.quaternion = quat_mul(quat_of(&pose.rotation), m.quaternion);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transformed_model_moves_its_surface() {
        let m = genscan_fit::truth::spoon();
        let pose = genscan_calibration::Pose::from_axis_angle(
            Vector3::new(0.3, -0.2, 0.9),
            Vector3::new(10.0, -5.0, 300.0),
        );
        let t = transform_model(&m, &pose);
        for &(u, v) in &[(0.1, 0.2), (0.5, 0.5), (0.9, 0.8)] {
            let a = pose.apply(&Point3::from(m.eval(u, v)));
            let b = Point3::from(t.eval(u, v));
            assert!((a - b).norm() < 1e-9, "{a} vs {b}");
        }
    }

    #[test]
    fn a_sphere_of_points_fills_the_middle_of_the_picture() {
        let pts: Vec<Point3<f64>> = (0..2000)
            .map(|i| {
                let a = i as f64 * 2.399963;
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / 2000.0;
                let r = (1.0 - z * z).sqrt();
                Point3::new(r * a.cos(), r * a.sin(), z + 100.0)
            })
            .collect();
        let cols = vec![[1.0, 0.0, 0.0]; pts.len()];
        let img =
            render_points(&pts, None, &cols, &View::camera_frame(30.0, 20.0, 80, 60)).unwrap();
        assert_eq!(img.get_pixel(40, 30).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(1, 1).0, BACKGROUND);
    }

    #[test]
    fn a_model_renders_with_background_around_it() {
        let img = render_model(
            &genscan_fit::truth::bowl(),
            &View::camera_frame(0.0, 30.0, 64, 48),
            [0.8, 0.6, 0.4],
        )
        .unwrap();
        assert_eq!(img.get_pixel(0, 0).0, BACKGROUND);
        assert!(img.pixels().any(|p| p.0 != BACKGROUND));
    }
}
