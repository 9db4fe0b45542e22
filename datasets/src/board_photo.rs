//! Checkerboard photos as a phone takes them, with truth: a printed board
//! on a white sheet seen through a lens with barrel distortion, tilted up
//! to ~60° and turned any way, sometimes cut by the image edge; then what
//! the phone adds — light falling off across the sheet, vignetting, slight
//! defocus, sensor noise and JPEG compression (quality ~85).
//!
//! The board is traced analytically (each sub-pixel sample's ray through
//! the undistorted camera model meets the board plane), so the corner
//! positions of the truth are exact projections, not estimates.

use genscan_acquire::frames::Frame;
use genscan_calibration::camera_calib::BoardSpec;
use genscan_calibration::checkerboard::min_spacing;
use genscan_calibration::{Camera, Distortion, Pose};
use image::codecs::jpeg::JpegEncoder;
use image::{DynamicImage, GrayImage};
use nalgebra::{Point2, Point3, Rotation3, Vector3};
use rayon::prelude::*;

use crate::sensor::{gaussian_blur, gaussian_pair, uniform};

/// Settings of the photo renderer; [`BoardPhotos::phone`] is a small
/// phone-like preset.
#[derive(Debug, Clone, Copy)]
pub struct BoardPhotos {
    pub camera: Camera,
    pub board: BoardSpec,
    /// Samples per pixel along each axis.
    pub supersampling: u32,
    /// Largest board tilt against the image plane, degrees.
    pub max_tilt_deg: f64,
    /// Board distances (same unit as the board's square).
    pub distance: (f64, f64),
    /// JPEG quality 1–100.
    pub jpeg_quality: u8,
    /// Defocus: Gaussian σ in pixels, drawn from 0.5 up to this.
    pub max_defocus_px: f64,
    /// Sensor noise σ (0–1 scale).
    pub noise: f64,
}

impl BoardPhotos {
    /// A 320×240 camera with strong barrel distortion and a 7×6 board:
    /// small enough for sweeps of hundreds of views in a test.
    pub fn phone() -> Self {
        let camera =
            Camera::new(320, 240, 260.0, 260.0, 161.3, 118.2).with_distortion(Distortion {
                k1: -0.18,
                k2: 0.04,
                ..Default::default()
            });
        Self {
            camera,
            board: BoardSpec::new(7, 6, 25.0).expect("a valid board"),
            supersampling: 2,
            max_tilt_deg: 60.0,
            distance: (300.0, 550.0),
            jpeg_quality: 85,
            max_defocus_px: 1.4,
            noise: 0.01,
        }
    }
}

impl BoardPhotos {
    /// [`BoardPhotos::phone`] at four times the size (1280×960, the same
    /// lens and views), one sample per pixel and defocus to match: large
    /// images, which the detector searches at half size first.
    pub fn phone_1280() -> Self {
        let small = Self::phone();
        let c = small.camera;
        let k = 4.0;
        let camera = Camera::new(
            4 * c.width,
            4 * c.height,
            k * c.fx,
            k * c.fy,
            k * c.cx,
            k * c.cy,
        )
        .with_distortion(c.distortion);
        Self {
            camera,
            supersampling: 1,
            max_defocus_px: 2.0 * small.max_defocus_px,
            ..small
        }
    }
}

/// One rendered photo and its truth.
#[derive(Debug, Clone)]
pub struct BoardPhoto {
    /// The photo as a decoded JPEG (0–1 luminance, 8 bit).
    pub frame: Frame,
    /// `T_cam_board`.
    pub pose: Pose,
    /// Each inner corner's true pixel, in the board's row-major order
    /// (`None` behind the camera).
    pub corners: Vec<Option<Point2<f64>>>,
    /// Every corner at least 3 px inside the image.
    pub fully_visible: bool,
    /// Part of the board's outer row of squares lies outside the image
    /// (the image edge cuts the board).
    pub cut_by_edge: bool,
}

/// An image side, for [`BoardPhotos::edge_view`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Left,
    Right,
    Top,
    Bottom,
}

impl BoardPhotos {
    /// A random view, all drawn from `seed`: board centre around the
    /// optical axis (its edge may leave the image), tilted up to
    /// `max_tilt_deg` about a random in-plane axis, turned any way.
    pub fn random_view(&self, seed: u64) -> BoardPhoto {
        self.render(&self.random_pose(seed), seed)
    }

    /// A random view moved across the image until the inner corners
    /// nearest one image side (two sides, at a corner of the image, in a
    /// third of the views) lie 4 px to one square from that edge: the
    /// board's outer squares are cut by the edge while, where the board
    /// fits, every inner corner stays in the image. All drawn from `seed`.
    pub fn edge_view(&self, seed: u64) -> BoardPhoto {
        let mut pose = self.random_pose(seed);
        let u = |k: u64| uniform(seed, 0xED6E, k, 0);
        let sides = [Side::Left, Side::Right, Side::Top, Side::Bottom];
        let first = sides[(4.0 * u(0)) as usize % 4];
        let mut cut = vec![first];
        if u(1) < 1.0 / 3.0 {
            let across = match first {
                Side::Left | Side::Right => [Side::Top, Side::Bottom],
                Side::Top | Side::Bottom => [Side::Left, Side::Right],
            };
            cut.push(across[(u(2) < 0.5) as usize]);
        }
        let margins: Vec<f64> = (0..cut.len()).map(|i| u(3 + i as u64)).collect();
        // The drawn tilt is kept against the line of sight to the board's
        // centre, not the optical axis: moved to the image edge as it is,
        // a tilted board would turn edge-on, which no photo of a board
        // to calibrate from shows.
        let b = &self.board;
        let centre = Vector3::new(
            (b.cols - 1) as f64 * b.square / 2.0,
            (b.rows - 1) as f64 * b.square / 2.0,
            0.0,
        );
        let drawn = pose.rotation;
        let face_sight = |pose: &mut Pose| {
            let at = pose.rotation * centre + pose.translation;
            let turn =
                Rotation3::rotation_between(&Vector3::z(), &at).unwrap_or_else(Rotation3::identity);
            pose.rotation = turn.matrix() * drawn;
            pose.translation = at - pose.rotation * centre;
        };
        // Shifting the board sideways at its depth moves its image almost
        // rigidly; a few rounds absorb the lens distortion and the turn.
        for _ in 0..6 {
            face_sight(&mut pose);
            let Some(corners) = self.inner_corners(&pose) else {
                break;
            };
            let spacing = min_spacing(&corners, &self.board);
            for (side, m) in cut.iter().zip(&margins) {
                let margin = 4.0 + m * (spacing - 4.0).max(0.0);
                let (shift, depth) = self.shift_to_edge(&pose, &corners, *side, margin);
                let t = &mut pose.translation;
                match side {
                    Side::Left | Side::Right => t.x += shift * depth / self.camera.fx,
                    Side::Top | Side::Bottom => t.y += shift * depth / self.camera.fy,
                }
            }
        }
        face_sight(&mut pose);
        self.render(&pose, seed)
    }

    /// The inner corners' pixels at `pose`; `None` when one is behind the
    /// camera.
    fn inner_corners(&self, pose: &Pose) -> Option<Vec<Point2<f64>>> {
        self.board
            .object_points()
            .iter()
            .map(|p| self.camera.project(&pose.apply(p)).ok())
            .collect()
    }

    /// The pixel shift along `side`'s axis that puts the corner nearest
    /// that side `margin` px inside it, and that corner's depth.
    fn shift_to_edge(
        &self,
        pose: &Pose,
        corners: &[Point2<f64>],
        side: Side,
        margin: f64,
    ) -> (f64, f64) {
        let (w, h) = (self.camera.width as f64, self.camera.height as f64);
        let key = |p: &Point2<f64>| match side {
            Side::Left => p.x,
            Side::Right => -p.x,
            Side::Top => p.y,
            Side::Bottom => -p.y,
        };
        let (i, p) = corners
            .iter()
            .enumerate()
            .min_by(|a, b| key(a.1).total_cmp(&key(b.1)))
            .expect("a board has corners");
        let depth = pose.apply(&self.board.object_points()[i]).z;
        let shift = match side {
            Side::Left => margin - p.x,
            Side::Right => (w - 1.0 - margin) - p.x,
            Side::Top => margin - p.y,
            Side::Bottom => (h - 1.0 - margin) - p.y,
        };
        (shift, depth)
    }

    /// A random pose, all drawn from `seed`: see [`Self::random_view`].
    fn random_pose(&self, seed: u64) -> Pose {
        let mut k = 0u64;
        let mut u = || {
            k += 1;
            uniform(seed, 0xB0A4D, k, 0)
        };
        let b = &self.board;
        let tilt = self.max_tilt_deg.to_radians() * u().sqrt();
        let axis_angle = std::f64::consts::TAU * u();
        let spin = std::f64::consts::TAU * u();
        let tilt_rot = Rotation3::new(Vector3::new(axis_angle.cos(), axis_angle.sin(), 0.0) * tilt);
        let rot = tilt_rot * Rotation3::new(Vector3::new(0.0, 0.0, spin));
        let dist = self.distance.0 + (self.distance.1 - self.distance.0) * u();
        let centre = Vector3::new(
            (b.cols - 1) as f64 * b.square / 2.0,
            (b.rows - 1) as f64 * b.square / 2.0,
            0.0,
        );
        let shift = Vector3::new(0.6 * dist * (u() - 0.5), 0.45 * dist * (u() - 0.5), dist);
        Pose::new(*rot.matrix(), shift - rot * centre)
    }

    /// The photo of the board at `pose`; `seed` keys light, defocus and
    /// noise.
    pub fn render(&self, pose: &Pose, seed: u64) -> BoardPhoto {
        let cam = &self.camera;
        let (w, h) = (cam.width as usize, cam.height as usize);
        let mut img = self.trace(pose);
        let defocus = 0.5 + (self.max_defocus_px - 0.5).max(0.0) * uniform(seed, 1, 0, 0);
        gaussian_blur(&mut img, w, h, defocus);
        // Light falling off across the sheet in a random direction, and
        // the lens's vignetting towards the corners.
        let (gx, gy) = gaussian_pair(seed, 2, 0);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f64 / w as f64 - 0.5, y as f64 / h as f64 - 0.5);
                let light = (0.75 + 0.125 * (gx * dx + gy * dy)).clamp(0.35, 1.0);
                let vignette = 1.0 - 0.8 * (dx * dx + dy * dy);
                let n = gaussian_pair(seed, 3, (y * w + x) as u64).0;
                let v = img[y * w + x] as f64 * light * vignette + self.noise * n;
                img[y * w + x] = v.clamp(0.0, 1.0) as f32;
            }
        }
        let frame = jpeg_round_trip(&img, cam.width, cam.height, self.jpeg_quality);
        let corners: Vec<Option<Point2<f64>>> = self
            .board
            .object_points()
            .iter()
            .map(|p| cam.project(&pose.apply(p)).ok())
            .collect();
        let inside = |p: &Point2<f64>| {
            p.x > 3.0 && p.y > 3.0 && p.x < w as f64 - 4.0 && p.y < h as f64 - 4.0
        };
        let fully_visible = corners.iter().all(|c| c.as_ref().is_some_and(inside));
        let cut_by_edge = self.outline(pose).iter().any(|p| {
            p.is_none_or(|p| p.x < 0.0 || p.y < 0.0 || p.x > w as f64 - 1.0 || p.y > h as f64 - 1.0)
        });
        BoardPhoto {
            frame,
            pose: *pose,
            corners,
            fully_visible,
            cut_by_edge,
        }
    }

    /// Pixels along the outer edge of the board's squares (one square
    /// beyond the inner corners), 8 per square; `None` behind the camera.
    fn outline(&self, pose: &Pose) -> Vec<Option<Point2<f64>>> {
        let b = &self.board;
        // The outline's corners in inner-corner units, walked in turn.
        let (c, r) = (b.cols as f64, b.rows as f64);
        let ends = [(-1.0, -1.0), (c, -1.0), (c, r), (-1.0, r), (-1.0, -1.0)];
        ends.windows(2)
            .flat_map(|e| {
                let ((u0, v0), (u1, v1)) = (e[0], e[1]);
                let n = 8 * (u1 - u0).abs().max((v1 - v0).abs()) as usize;
                (0..n).map(move |i| {
                    let t = i as f64 / n as f64;
                    (u0 + t * (u1 - u0), v0 + t * (v1 - v0))
                })
            })
            .map(|(u, v)| {
                let p = Point3::new(u * b.square, v * b.square, 0.0);
                self.camera.project(&pose.apply(&p)).ok()
            })
            .collect()
    }

    /// Radiance of the board (dark squares 0.1, light 0.9, white margin
    /// one square wide 0.9, the wall behind 0.55), averaged over the
    /// sub-pixel samples.
    fn trace(&self, pose: &Pose) -> Vec<f32> {
        let cam = &self.camera;
        let b = &self.board;
        let inv = pose.inverse();
        let origin = inv.apply(&Point3::origin());
        let n = self.supersampling.max(1);
        let w = cam.width as usize;
        let mut img = vec![0f32; w * cam.height as usize];
        img.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let mut acc = 0.0;
                for sy in 0..n {
                    for sx in 0..n {
                        let px = Point2::new(
                            x as f64 - 0.5 + (sx as f64 + 0.5) / n as f64,
                            y as f64 - 0.5 + (sy as f64 + 0.5) / n as f64,
                        );
                        acc += match cam.unproject(px) {
                            Ok(ray) => board_albedo(b, &origin, &inv.apply_vector(&ray)),
                            Err(_) => 0.55,
                        };
                    }
                }
                *out = (acc / (n * n) as f64) as f32;
            }
        });
        img
    }
}

/// What the ray from `o` along `d` (board frame) sees.
fn board_albedo(b: &BoardSpec, o: &Point3<f64>, d: &Vector3<f64>) -> f64 {
    if d.z.abs() < 1e-12 {
        return 0.55;
    }
    let t = -o.z / d.z;
    if t <= 0.0 {
        return 0.55;
    }
    let p = o + d * t;
    // Squares counted from the outer row of squares (−1 in corner units).
    let (u, v) = (p.x / b.square + 1.0, p.y / b.square + 1.0);
    let (cols, rows) = ((b.cols + 1) as f64, (b.rows + 1) as f64);
    if u < -1.0 || v < -1.0 || u >= cols + 1.0 || v >= rows + 1.0 {
        0.55
    } else if u < 0.0 || v < 0.0 || u >= cols || v >= rows {
        0.9
    } else if (u.floor() as i64 + v.floor() as i64) % 2 == 0 {
        0.1
    } else {
        0.9
    }
}

/// The image through an 8-bit JPEG encoder and decoder.
fn jpeg_round_trip(img: &[f32], w: u32, h: u32, quality: u8) -> Frame {
    let bytes: Vec<u8> = img
        .iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    let gray = GrayImage::from_raw(w, h, bytes).expect("size matches");
    let mut jpeg = Vec::new();
    JpegEncoder::new_with_quality(&mut jpeg, quality)
        .encode_image(&DynamicImage::ImageLuma8(gray))
        .expect("JPEG encoding into memory");
    let back = image::load_from_memory_with_format(&jpeg, image::ImageFormat::Jpeg)
        .expect("our own JPEG decodes")
        .to_luma8();
    Frame {
        width: w,
        height: h,
        bit_depth: 8,
        data: back.as_raw().iter().map(|&v| v as f32 / 255.0).collect(),
    }
}
