use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid transform `T_a_b`: maps points of frame b into frame a,
/// `x_a = R · x_b + t`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Rotation matrix, written row-major (`[[r00, r01, r02], ...]`) in files.
    #[serde(with = "row_major")]
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// From an axis-angle vector (Rodrigues, radians) and a translation.
    pub fn from_axis_angle(axis_angle: Vector3<f64>, translation: Vector3<f64>) -> Self {
        let r = Rotation3::new(axis_angle);
        Self::new(*r.matrix(), translation)
    }

    /// A camera pose looking from `eye` towards `target`, with `up` roughly
    /// the world's up. Returns `T_cam_world` (world points into the camera
    /// frame, OpenCV axes: z forward, y down).
    pub fn look_at(eye: Point3<f64>, target: Point3<f64>, up: Vector3<f64>) -> Self {
        let z = (target - eye).normalize();
        let x = z.cross(&up).normalize();
        // y points down in the image: completes a right-handed frame x, y, z.
        let y = z.cross(&x);
        let r_world_cam = Matrix3::from_columns(&[x, y, z]);
        let r_cam_world = r_world_cam.transpose();
        Self::new(r_cam_world, -(r_cam_world * eye.coords))
    }

    /// `self ∘ other`: if self is `T_a_b` and other is `T_b_c`, the result is `T_a_c`.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose::new(
            self.rotation * other.rotation,
            self.rotation * other.translation + self.translation,
        )
    }

    /// The inverse: `T_b_a` from `T_a_b`.
    pub fn inverse(&self) -> Pose {
        let rt = self.rotation.transpose();
        Pose::new(rt, -(rt * self.translation))
    }

    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.rotation * p.coords + self.translation)
    }

    pub fn apply_vector(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * v
    }

    /// The largest deviation of `RᵀR` from identity, and the determinant.
    pub fn orthonormality(&self) -> (f64, f64) {
        let e = (self.rotation.transpose() * self.rotation - Matrix3::identity())
            .abs()
            .max();
        (e, self.rotation.determinant())
    }

    /// Whether the rotation is orthonormal with det +1 within `tol`.
    pub fn is_rigid(&self, tol: f64) -> bool {
        let (e, d) = self.orthonormality();
        e <= tol && (d - 1.0).abs() <= tol
    }

    pub fn to_isometry(&self) -> Isometry3<f64> {
        let rot = Rotation3::from_matrix_unchecked(self.rotation);
        Isometry3::from_parts(
            Translation3::from(self.translation),
            UnitQuaternion::from_rotation_matrix(&rot),
        )
    }

    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        Self::new(
            *iso.rotation.to_rotation_matrix().matrix(),
            iso.translation.vector,
        )
    }

    /// Rotation angle in radians (0..π).
    pub fn angle(&self) -> f64 {
        let c = ((self.rotation.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
        c.acos()
    }
}

/// Serialises a 3×3 matrix as three rows, the way people write matrices
/// (nalgebra's own serde form is a flat column-major array, easy to misread).
mod row_major {
    use nalgebra::Matrix3;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(m: &Matrix3<f64>, s: S) -> Result<S::Ok, S::Error> {
        let rows: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]));
        rows.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Matrix3<f64>, D::Error> {
        let rows = <[[f64; 3]; 3]>::deserialize(d)?;
        Ok(Matrix3::from_fn(|r, c| rows[r][c]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_is_written_row_major() {
        let p = Pose::new(
            Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
            Vector3::new(1.0, 2.0, 3.0),
        );
        let j = serde_json::to_value(p).unwrap();
        assert_eq!(j["rotation"][0], serde_json::json!([0.0, -1.0, 0.0]));
        let back: Pose = serde_json::from_value(j).unwrap();
        assert_eq!(back, p);
    }

    #[test]
    fn compose_with_inverse_is_identity() {
        let p = Pose::from_axis_angle(Vector3::new(0.1, -0.4, 0.3), Vector3::new(5.0, -2.0, 9.0));
        let i = p.compose(&p.inverse());
        assert!((i.rotation - Matrix3::identity()).abs().max() < 1e-12);
        assert!(i.translation.norm() < 1e-12);
        let x = Point3::new(1.0, 2.0, 3.0);
        let y = p.inverse().apply(&p.apply(&x));
        assert!((x - y).norm() < 1e-12);
    }

    #[test]
    fn compose_is_associative_and_matches_sequential_application() {
        let a = Pose::from_axis_angle(Vector3::new(0.3, 0.0, 0.1), Vector3::new(1.0, 0.0, 0.0));
        let b = Pose::from_axis_angle(Vector3::new(0.0, 0.7, 0.0), Vector3::new(0.0, 2.0, 0.0));
        let c = Pose::from_axis_angle(Vector3::new(-0.2, 0.1, 0.5), Vector3::new(0.0, 0.0, 3.0));
        let x = Point3::new(0.5, -1.5, 2.0);
        assert!((a.compose(&b).apply(&x) - a.apply(&b.apply(&x))).norm() < 1e-12);
        let l = a.compose(&b).compose(&c);
        let r = a.compose(&b.compose(&c));
        assert!((l.rotation - r.rotation).abs().max() < 1e-12);
        assert!((l.translation - r.translation).norm() < 1e-12);
        assert!(l.is_rigid(1e-9));
    }

    #[test]
    fn look_at_puts_target_on_optical_axis() {
        let eye = Point3::new(100.0, -300.0, 200.0);
        let target = Point3::new(0.0, 0.0, 0.0);
        let p = Pose::look_at(eye, target, Vector3::new(0.0, 0.0, 1.0));
        let t = p.apply(&target);
        assert!(t.x.abs() < 1e-9 && t.y.abs() < 1e-9 && t.z > 0.0);
        assert!(p.is_rigid(1e-12));
        // World up maps to image up (negative y).
        let up = p.apply_vector(&Vector3::new(0.0, 0.0, 1.0));
        assert!(up.y < 0.0);
    }
}
