//! Surface normals, oriented towards the sensor.
//!
//! - [`GridNormals`]: from the pixel grid of a range image — the cross
//!   product of the horizontal and vertical tangents (central differences,
//!   one-sided next to holes and depth jumps). Cheap and exact on smooth
//!   surfaces; `step` > 1 averages noise over a wider baseline.
//! - [`KnnNormals`]: for clouds without a grid — the eigenvector of the
//!   smallest eigenvalue of the covariance of the k nearest neighbours (PCA,
//!   Hoppe et al. 1992).

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};
use rayon::prelude::*;

use crate::spatial::PointIndex;
use crate::{PointCloud, RangeImage, ReconstructError};

/// Normals from the pixel grid of a range image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridNormals {
    /// Pixel distance to the neighbours used for the tangents.
    pub step: u32,
    /// A neighbour whose distance from the pixel exceeds this fraction of the
    /// pixel's range is across a depth discontinuity and not used.
    pub max_jump_ratio: f64,
}

impl Default for GridNormals {
    fn default() -> Self {
        Self {
            step: 1,
            max_jump_ratio: 0.02,
        }
    }
}

impl GridNormals {
    /// One normal per pixel (row-major), `None` where there is no data or no
    /// usable neighbour in one of the two directions. Normals face the camera
    /// (the origin of the range image's frame).
    pub fn estimate(&self, range: &RangeImage) -> Vec<Option<Vector3<f64>>> {
        let (w, h) = (range.width as i64, range.height as i64);
        let s = self.step.max(1) as i64;
        let at = |x: i64, y: i64| -> Option<Point3<f64>> {
            if x < 0 || y < 0 || x >= w || y >= h {
                None
            } else {
                range.get(x as u32, y as u32)
            }
        };
        let ratio = self.max_jump_ratio;
        (0..range.len())
            .into_par_iter()
            .map(|i| {
                let (x, y) = ((i as i64) % w, (i as i64) / w);
                let p = at(x, y)?;
                let limit = ratio * p.coords.norm() * s as f64;
                let near = |q: Option<Point3<f64>>| q.filter(|q| (q - p).norm() <= limit);
                let tangent =
                    |a: Option<Point3<f64>>, b: Option<Point3<f64>>| match (near(a), near(b)) {
                        (Some(a), Some(b)) => Some(a - b),
                        (Some(a), None) => Some(a - p),
                        (None, Some(b)) => Some(p - b),
                        (None, None) => None,
                    };
                let tx = tangent(at(x + s, y), at(x - s, y))?;
                let ty = tangent(at(x, y + s), at(x, y - s))?;
                let n = tx.cross(&ty);
                let len = n.norm();
                if len.is_nan() || len <= 0.0 {
                    return None;
                }
                Some(orient(n / len, &p, &Point3::origin()))
            })
            .collect()
    }

    /// The valid pixels of a range image as a cloud with grid normals; pixels
    /// whose normal cannot be estimated are dropped. Carries confidence and
    /// luminance (as grey colour).
    pub fn cloud(&self, range: &RangeImage) -> Result<PointCloud, ReconstructError> {
        range.validate().map_err(ReconstructError::Invalid)?;
        let normals = self.estimate(range);
        let mut cloud = PointCloud {
            unit: range.unit.clone(),
            ..Default::default()
        };
        for (i, n) in normals.iter().enumerate() {
            if let Some(n) = n {
                let p = range.points[i];
                cloud
                    .points
                    .push(Point3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                cloud.normals.push(*n);
                cloud.confidence.push(range.confidence[i]);
                if let Some(l) = &range.luminance {
                    let g = (l[i].clamp(0.0, 1.0) * 255.0).round() as u8;
                    cloud.colors.push([g, g, g]);
                }
            }
        }
        if cloud.is_empty() {
            return Err(ReconstructError::Empty(format!(
                "range image ({}x{}) has no pixel with data and a surface normal ({} valid pixels)",
                range.width,
                range.height,
                range.valid_count()
            )));
        }
        Ok(cloud)
    }
}

/// Flips `n` so it points from `p` towards `sensor`.
pub fn orient(n: Vector3<f64>, p: &Point3<f64>, sensor: &Point3<f64>) -> Vector3<f64> {
    if n.dot(&(sensor - p)) < 0.0 {
        -n
    } else {
        n
    }
}

/// Normals by PCA over the k nearest neighbours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnnNormals {
    /// Neighbours per point, the point itself included.
    pub k: usize,
}

impl Default for KnnNormals {
    fn default() -> Self {
        Self { k: 16 }
    }
}

/// How to orient PCA normals (their sign is arbitrary).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Orientation {
    /// Towards a sensor position (the camera centre of the view).
    Towards(Point3<f64>),
    /// Agree with the normals the cloud already has.
    Existing,
}

impl KnnNormals {
    /// Sets `cloud.normals`. Fails on clouds with fewer than 3 points, or
    /// when `Orientation::Existing` is asked for a cloud without normals.
    pub fn estimate(
        &self,
        cloud: &mut PointCloud,
        orientation: Orientation,
    ) -> Result<(), ReconstructError> {
        cloud.validate("cloud")?;
        if cloud.len() < 3 {
            return Err(ReconstructError::Empty(format!(
                "normal estimation needs at least 3 points, the cloud has {}",
                cloud.len()
            )));
        }
        if orientation == Orientation::Existing && cloud.normals.len() != cloud.len() {
            return Err(ReconstructError::Invalid(
                "cannot orient normals like the existing ones: the cloud has none".into(),
            ));
        }
        let k = self.k.max(3);
        let index = PointIndex::new(&cloud.points, "cloud")?;
        let pts = &cloud.points;
        let old = &cloud.normals;
        let normals: Vec<Vector3<f64>> = (0..pts.len())
            .into_par_iter()
            .map(|i| {
                let nn = index.nearest_n(&pts[i], k);
                let n = pca_normal(nn.iter().map(|&(j, _)| &pts[j])).unwrap_or(Vector3::z());
                match orientation {
                    Orientation::Towards(s) => orient(n, &pts[i], &s),
                    Orientation::Existing => {
                        if n.dot(&old[i]) < 0.0 {
                            -n
                        } else {
                            n
                        }
                    }
                }
            })
            .collect();
        cloud.normals = normals;
        Ok(())
    }
}

/// The unit normal of the best-fit plane through `points` (smallest
/// eigenvector of their covariance); `None` for fewer than 3 points or when
/// the points are all equal.
pub fn pca_normal<'a>(
    points: impl Iterator<Item = &'a Point3<f64>> + Clone,
) -> Option<Vector3<f64>> {
    let mut n = 0usize;
    let mut c = Vector3::zeros();
    for p in points.clone() {
        c += p.coords;
        n += 1;
    }
    if n < 3 {
        return None;
    }
    c /= n as f64;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p.coords - c;
        cov += d * d.transpose();
    }
    let trace = cov.trace();
    if trace.is_nan() || trace <= 0.0 {
        return None;
    }
    let eig = SymmetricEigen::new(cov);
    let (imin, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    let v = eig.eigenvectors.column(imin).into_owned();
    let len = v.norm();
    (len > 0.0).then(|| v / len)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Scene;
    use genscan_calibration::Pose;

    fn sphere_range_image(w: u32, h: u32, sigma: f64) -> (RangeImage, Point3<f64>) {
        let c = Point3::new(0.0, 0.0, 300.0);
        let scene = Scene {
            spheres: vec![(c, 80.0)],
            boxes: vec![],
            ..Default::default()
        };
        (
            scene.render(&scene.camera(w, h), &Pose::identity(), sigma, 1),
            c,
        )
    }

    #[test]
    fn grid_normals_of_a_sphere_are_radial_and_face_the_camera() {
        let (range, centre) = sphere_range_image(160, 120, 0.0);
        let normals = GridNormals::default().estimate(&range);
        let mut errs = Vec::new();
        for (i, n) in normals.iter().enumerate() {
            let Some(n) = n else { continue };
            let p = range.points[i];
            let p = Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            let truth = (p - centre).normalize();
            // Skip the grazing rim where the finite differences are one-sided.
            if truth.dot(&(-p.coords.normalize())) < 0.3 {
                continue;
            }
            assert!(n.dot(&(-p.coords)) > 0.0, "normal faces the camera");
            errs.push(n.angle(&truth).to_degrees());
        }
        assert!(errs.len() > 1000);
        errs.sort_by(f64::total_cmp);
        let (median, worst) = (errs[errs.len() / 2], errs[errs.len() - 1]);
        assert!(
            median < 0.2 && worst < 3.0,
            "grid normal error median {median}°, worst {worst}°"
        );
    }

    #[test]
    fn knn_normals_of_a_noisy_scene_match_the_truth() {
        let scene = Scene::default();
        let (range, pose) = scene.view(200, 150, 0.0, 0.02, 7);
        let mut cloud = range.to_cloud();
        KnnNormals { k: 20 }
            .estimate(&mut cloud, Orientation::Towards(Point3::origin()))
            .unwrap();
        let world = pose.inverse();
        let mut errs: Vec<f64> = cloud
            .points
            .iter()
            .zip(&cloud.normals)
            .filter_map(|(p, n)| {
                let pw = world.apply(p);
                let truth = world.rotation.transpose() * scene.normal(&pw)?;
                Some(n.angle(&truth).to_degrees())
            })
            .collect();
        errs.sort_by(f64::total_cmp);
        let median = errs[errs.len() / 2];
        assert!(median < 2.0, "median kNN normal error {median}°");
        assert!(cloud
            .normals
            .iter()
            .zip(&cloud.points)
            .all(|(n, p)| n.dot(&p.coords) <= 0.0));
    }

    #[test]
    fn too_few_points_and_all_nan_images_are_errors() {
        let mut c = PointCloud::from_points(vec![Point3::origin(); 2]);
        assert!(KnnNormals::default()
            .estimate(&mut c, Orientation::Existing)
            .is_err());
        let e = GridNormals::default()
            .cloud(&RangeImage::empty(10, 10))
            .unwrap_err();
        assert!(matches!(e, ReconstructError::Empty(_)), "{e}");
    }
}
