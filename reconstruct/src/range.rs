use genscan_calibration::Camera;
use nalgebra::Point3;

use crate::PointCloud;

/// A range image: one optional 3-D point per camera pixel (camera frame),
/// a confidence and a luminance per pixel, and the camera that saw it.
///
/// Storage is row-major, `index = y * width + x`; a pixel without data has
/// NaN coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeImage {
    pub width: u32,
    pub height: u32,
    /// X, Y, Z per pixel in the camera frame; NaN where there is no data.
    pub points: Vec<[f32; 3]>,
    /// Per-pixel confidence in 0..=1 (0 where there is no data).
    pub confidence: Vec<f32>,
    /// Per-pixel luminance in 0..=1, when known.
    pub luminance: Option<Vec<f32>>,
    /// The camera that saw the points, when known.
    pub camera: Option<Camera>,
    /// Length unit of the coordinates.
    pub unit: String,
}

impl RangeImage {
    /// An image of the given size with no data.
    pub fn empty(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self {
            width,
            height,
            points: vec![[f32::NAN; 3]; n],
            confidence: vec![0.0; n],
            luminance: None,
            camera: None,
            unit: "mm".into(),
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn index(&self, x: u32, y: u32) -> usize {
        y as usize * self.width as usize + x as usize
    }

    /// The point at a pixel, if there is data there.
    pub fn get(&self, x: u32, y: u32) -> Option<Point3<f64>> {
        let p = self.points[self.index(x, y)];
        if p.iter().all(|v| v.is_finite()) {
            Some(Point3::new(p[0] as f64, p[1] as f64, p[2] as f64))
        } else {
            None
        }
    }

    /// Number of pixels with data.
    pub fn valid_count(&self) -> usize {
        self.points
            .iter()
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .count()
    }

    /// The valid points as a cloud (confidence carried over).
    pub fn to_cloud(&self) -> PointCloud {
        let mut cloud = PointCloud::default();
        for (i, p) in self.points.iter().enumerate() {
            if p.iter().all(|v| v.is_finite()) {
                cloud
                    .points
                    .push(Point3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                cloud.confidence.push(self.confidence[i]);
            }
        }
        cloud.unit = self.unit.clone();
        cloud
    }
}
