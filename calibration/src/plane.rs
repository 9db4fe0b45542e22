use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::CalibError;

/// A plane `n · x = d` with `n` a unit normal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    pub normal: Vector3<f64>,
    pub offset: f64,
}

impl Plane {
    /// From any non-zero normal and offset (normalised here).
    pub fn new(normal: Vector3<f64>, offset: f64) -> Result<Self, CalibError> {
        let n = normal.norm();
        if !(n.is_finite() && n > 1e-300 && offset.is_finite()) {
            return Err(CalibError::InvalidModel {
                what: "plane".into(),
                message: format!("normal {normal:?} / offset {offset} is not a valid plane"),
            });
        }
        Ok(Self {
            normal: normal / n,
            offset: offset / n,
        })
    }

    /// The plane through `point` with the given normal.
    pub fn from_point_normal(
        point: &Point3<f64>,
        normal: &Vector3<f64>,
    ) -> Result<Self, CalibError> {
        Self::new(*normal, normal.dot(&point.coords))
    }

    /// The plane through three points (fails when they are collinear).
    pub fn from_points(
        a: &Point3<f64>,
        b: &Point3<f64>,
        c: &Point3<f64>,
    ) -> Result<Self, CalibError> {
        let n = (b - a).cross(&(c - a));
        Self::from_point_normal(a, &n)
    }

    /// The least-squares plane through points (the centroid and the
    /// smallest eigenvector of their scatter) and the points' RMS distance
    /// to it. `None` for fewer than three points or non-finite ones
    /// (points on one line give one of the planes through it).
    pub fn fit(points: &[Point3<f64>]) -> Option<(Self, f64)> {
        if points.len() < 3 {
            return None;
        }
        let n = points.len() as f64;
        let c = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n;
        let mut m = nalgebra::Matrix3::zeros();
        for p in points {
            let d = p.coords - c;
            m += d * d.transpose();
        }
        let e = m.symmetric_eigen();
        let k = e.eigenvalues.imin();
        let plane =
            Self::from_point_normal(&Point3::from(c), &e.eigenvectors.column(k).into_owned())
                .ok()?;
        let rms = (points
            .iter()
            .map(|p| plane.signed_distance(p).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        rms.is_finite().then_some((plane, rms))
    }

    /// Signed distance of a point (positive on the side the normal points to).
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&p.coords) - self.offset
    }

    /// Intersection of the ray `origin + s · dir` with the plane; returns the
    /// ray parameter `s` (may be negative: behind the origin). Rays with
    /// `|n · dir| < 1e-12 · |dir|` are reported as parallel.
    pub fn intersect_ray(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
    ) -> Result<f64, CalibError> {
        let denom = self.normal.dot(dir);
        if denom.abs() <= 1e-12 * dir.norm() || !denom.is_finite() {
            return Err(CalibError::ParallelRay);
        }
        Ok((self.offset - self.normal.dot(&origin.coords)) / denom)
    }

    /// The intersection point of a ray with the plane.
    pub fn intersect_point(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
    ) -> Result<Point3<f64>, CalibError> {
        let s = self.intersect_ray(origin, dir)?;
        Ok(origin + dir * s)
    }

    /// The same plane expressed in another frame: if `self` is in frame b and
    /// `pose` is `T_a_b`, the result is in frame a.
    pub fn transformed(&self, pose: &crate::Pose) -> Plane {
        let n = pose.rotation * self.normal;
        Plane {
            normal: n,
            offset: self.offset + n.dot(&pose.translation),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pose;

    #[test]
    fn a_fitted_plane_holds_its_points_and_says_their_spread() {
        // z = 2 + 0.5 x, points alternately 0.1 above and below (along z).
        let pts: Vec<Point3<f64>> = (0..40)
            .map(|i| {
                let (x, y) = ((i % 8) as f64, (i / 8) as f64);
                let e = if i % 2 == 0 { 0.1 } else { -0.1 };
                Point3::new(x, y, 2.0 + 0.5 * x + e)
            })
            .collect();
        let (p, rms) = Plane::fit(&pts).unwrap();
        let n = Vector3::new(-0.5, 0.0, 1.0).normalize();
        assert!(p.normal.dot(&n).abs() > 1.0 - 1e-3, "{p:?}");
        // The spread along the normal: 0.1 · cos(26.6°).
        assert!((rms - 0.1 * n.z).abs() < 5e-3, "{rms}");
        let line: Vec<Point3<f64>> = (0..5).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        assert!(Plane::fit(&line[..2]).is_none());
        assert!(Plane::fit(&[Point3::new(f64::NAN, 0.0, 0.0); 3]).is_none());
    }

    #[test]
    fn ray_hits_plane_at_expected_point() {
        let p = Plane::new(Vector3::new(0.0, 0.0, 2.0), 20.0).unwrap();
        assert!((p.offset - 10.0).abs() < 1e-15);
        let hit = p
            .intersect_point(&Point3::origin(), &Vector3::new(1.0, 2.0, 5.0))
            .unwrap();
        assert!((hit - Point3::new(2.0, 4.0, 10.0)).norm() < 1e-12);
        assert!(p.signed_distance(&hit).abs() < 1e-12);
    }

    #[test]
    fn parallel_ray_is_reported() {
        let p = Plane::new(Vector3::new(0.0, 0.0, 1.0), 10.0).unwrap();
        let r = p.intersect_ray(&Point3::origin(), &Vector3::new(1.0, 0.0, 0.0));
        assert!(matches!(r, Err(CalibError::ParallelRay)));
    }

    #[test]
    fn degenerate_planes_are_rejected() {
        assert!(Plane::new(Vector3::zeros(), 1.0).is_err());
        assert!(Plane::new(Vector3::new(f64::NAN, 0.0, 1.0), 1.0).is_err());
        let a = Point3::new(0.0, 0.0, 0.0);
        assert!(
            Plane::from_points(&a, &Point3::new(1.0, 1.0, 1.0), &Point3::new(2.0, 2.0, 2.0))
                .is_err()
        );
    }

    #[test]
    fn transformed_plane_contains_transformed_points() {
        let a = Point3::new(1.0, 0.0, 3.0);
        let b = Point3::new(0.0, 2.0, 3.5);
        let c = Point3::new(-1.0, -1.0, 2.0);
        let p = Plane::from_points(&a, &b, &c).unwrap();
        let t = Pose::from_axis_angle(Vector3::new(0.2, -0.3, 0.9), Vector3::new(4.0, 5.0, -6.0));
        let q = p.transformed(&t);
        for x in [a, b, c] {
            assert!(q.signed_distance(&t.apply(&x)).abs() < 1e-12);
        }
    }
}
