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
    /// The light the points needed (projector, lamp), in the camera frame,
    /// when known: a fitter then counts model surface as measurable only
    /// where it is seen *and* lit.
    pub light: Option<RangeLight>,
    /// Length unit of the coordinates.
    pub unit: String,
}

/// The light a range image's points needed, in its camera frame: a point
/// (a lamp), or a projector's centre, optical axis and half field of view.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RangeLight {
    pub position: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub half_fov_deg: Option<f64>,
}

impl RangeLight {
    /// A lamp at `position` (camera frame), lighting every direction.
    pub fn lamp(position: Point3<f64>) -> RangeLight {
        RangeLight {
            position: [position.x, position.y, position.z],
            direction: None,
            half_fov_deg: None,
        }
    }

    /// A projector: its centre and optical axis in the camera frame, and
    /// the half-angle of the cone through its image corners.
    pub fn projector(p: &genscan_calibration::Projector) -> RangeLight {
        let to_cam = p.pose.inverse();
        let c = to_cam.apply(&Point3::origin());
        let a = to_cam.apply_vector(&nalgebra::Vector3::z());
        RangeLight {
            position: [c.x, c.y, c.z],
            direction: Some([a.x, a.y, a.z]),
            half_fov_deg: Some(p.intrinsics.half_diagonal_fov_deg()),
        }
    }

    /// Checks the fields are finite, the axis non-zero and the half field
    /// of view in (0°, 180°] and given only with an axis.
    pub fn validate(&self) -> Result<(), String> {
        if self.position.iter().any(|x| !x.is_finite()) {
            return Err(format!("light position {:?} is not finite", self.position));
        }
        if let Some(d) = self.direction {
            if d.iter().any(|x| !x.is_finite()) || d.iter().all(|x| *x == 0.0) {
                return Err(format!("light direction {d:?} must be finite and non-zero"));
            }
        }
        match (self.half_fov_deg, self.direction) {
            (Some(f), _) if !(f > 0.0 && f <= 180.0) => {
                Err(format!("light half field of view {f}° must be in (0, 180]"))
            }
            (Some(_), None) => Err("a light's field of view needs a direction".into()),
            _ => Ok(()),
        }
    }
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
            light: None,
            unit: "mm".into(),
        }
    }

    /// Checks that the image is non-empty and every channel has one value
    /// per pixel.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.width as usize * self.height as usize;
        if n == 0 {
            return Err(format!("size {}x{} has no pixels", self.width, self.height));
        }
        let lum = self.luminance.as_ref().map_or(n, |l| l.len());
        for (name, len) in [
            ("points", self.points.len()),
            ("confidence", self.confidence.len()),
            ("luminance", lum),
        ] {
            if len != n {
                return Err(format!(
                    "{name} has {len} entries for {}x{} = {n} pixels",
                    self.width, self.height
                ));
            }
        }
        match &self.light {
            Some(l) => l.validate(),
            None => Ok(()),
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

impl RangeImage {
    /// A range image from a cloud seen by `camera` (points in its frame):
    /// each point is projected to its nearest pixel, and the point nearest
    /// the camera wins where several land on one pixel. Confidence is
    /// carried over (1 without it).
    pub fn from_cloud(
        cloud: &PointCloud,
        camera: &Camera,
    ) -> Result<RangeImage, crate::ReconstructError> {
        camera.validate("camera")?;
        cloud.validate("cloud")?;
        let mut r = RangeImage::empty(camera.width, camera.height);
        r.camera = Some(*camera);
        r.unit = cloud.unit.clone();
        let mut depth = vec![f64::INFINITY; r.len()];
        for (i, p) in cloud.points.iter().enumerate() {
            let Ok(px) = camera.project(p) else { continue };
            if !camera.contains(px) {
                continue;
            }
            let (x, y) = (px.x.round() as u32, px.y.round() as u32);
            if x >= r.width || y >= r.height {
                continue;
            }
            let k = r.index(x, y);
            let d = p.coords.norm();
            if d < depth[k] {
                depth[k] = d;
                r.points[k] = [p.x as f32, p.y as f32, p.z as f32];
                r.confidence[k] = cloud.confidence.get(i).copied().unwrap_or(1.0);
            }
        }
        Ok(r)
    }

    /// A range image from a Stanford scan's `range_grid` (row-major cells,
    /// each naming the vertex seen there). The scanner's camera is unknown.
    pub fn from_grid(
        cloud: &PointCloud,
        grid: &crate::io::RangeGrid,
    ) -> Result<RangeImage, crate::ReconstructError> {
        let mut r = RangeImage::empty(grid.width, grid.height);
        r.unit = cloud.unit.clone();
        if grid.cells.len() != r.len() {
            return Err(crate::ReconstructError::Invalid(format!(
                "range grid has {} cells for {}x{}",
                grid.cells.len(),
                grid.width,
                grid.height
            )));
        }
        for (k, cell) in grid.cells.iter().enumerate() {
            if let Some(v) = cell {
                let Some(p) = cloud.points.get(*v as usize) else {
                    return Err(crate::ReconstructError::Invalid(format!(
                        "range grid cell {k} names vertex {v} of {}",
                        cloud.len()
                    )));
                };
                r.points[k] = [p.x as f32, p.y as f32, p.z as f32];
                r.confidence[k] = cloud.confidence.get(*v as usize).copied().unwrap_or(1.0);
            }
        }
        Ok(r)
    }
}
