//! Zhang's closed-form calibration from plane homographies (Z. Zhang, "A
//! flexible new technique for camera calibration", PAMI 2000): homographies
//! by normalised DLT, intrinsics from the constraints hᵢᵀ·B·hⱼ on
//! B = K⁻ᵀK⁻¹ (eq. 8–9), and each view's pose from H = K·[r1 r2 t] (§3.1).

use nalgebra::{DMatrix, Matrix3, Point2, Rotation3, Vector3};

use crate::{CalibError, Pose};

/// The homography mapping plane points (x, y) to pixels, normalised DLT
/// (Hartley & Zisserman, Alg. 4.2), at least 4 points.
pub fn homography(
    plane: &[Point2<f64>],
    image: &[Point2<f64>],
) -> Result<Matrix3<f64>, CalibError> {
    let n = plane.len();
    if n < 4 || image.len() != n {
        return Err(CalibError::InvalidModel {
            what: "homography".into(),
            message: format!("needs at least 4 point pairs, got {n}"),
        });
    }
    let (ta, na) = normaliser(plane);
    let (tb, nb) = normaliser(image);
    let mut a = DMatrix::zeros(2 * n, 9);
    for i in 0..n {
        let (x, y) = (na[i].x, na[i].y);
        let (u, v) = (nb[i].x, nb[i].y);
        let r0 = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let r1 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for c in 0..9 {
            a[(2 * i, c)] = r0[c];
            a[(2 * i + 1, c)] = r1[c];
        }
    }
    let h = smallest_right_singular(a).ok_or_else(|| CalibError::InvalidModel {
        what: "homography".into(),
        message: "SVD failed".into(),
    })?;
    let hn = Matrix3::from_row_slice(h.as_slice());
    let tb_inv = tb.try_inverse().ok_or_else(|| CalibError::InvalidModel {
        what: "homography".into(),
        message: "image points are degenerate".into(),
    })?;
    let h = tb_inv * hn * ta;
    if !h.iter().all(|v| v.is_finite()) || h[(2, 2)] == 0.0 {
        return Err(CalibError::InvalidModel {
            what: "homography".into(),
            message: "points are degenerate (collinear?)".into(),
        });
    }
    Ok(h / h[(2, 2)])
}

/// Applies a homography to a point.
pub fn apply_h(h: &Matrix3<f64>, p: Point2<f64>) -> Point2<f64> {
    let q = h * Vector3::new(p.x, p.y, 1.0);
    Point2::new(q.x / q.z, q.y / q.z)
}

/// Similarity moving the centroid to 0 and the mean distance to √2.
fn normaliser(p: &[Point2<f64>]) -> (Matrix3<f64>, Vec<Point2<f64>>) {
    let n = p.len() as f64;
    let c = p
        .iter()
        .fold(Vector3::zeros(), |a, q| a + Vector3::new(q.x, q.y, 0.0))
        / n;
    let d = p
        .iter()
        .map(|q| ((q.x - c.x).powi(2) + (q.y - c.y).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    let s = if d > 0.0 {
        std::f64::consts::SQRT_2 / d
    } else {
        1.0
    };
    let t = Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0);
    let q = p
        .iter()
        .map(|q| Point2::new(s * (q.x - c.x), s * (q.y - c.y)))
        .collect();
    (t, q)
}

/// The unit vector minimising |A·x| (last right singular vector).
fn smallest_right_singular(a: DMatrix<f64>) -> Option<Vec<f64>> {
    let ata = a.transpose() * &a;
    let eig = ata.symmetric_eigen();
    let (i, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))?;
    Some(eig.eigenvectors.column(i).iter().copied().collect())
}

/// vᵢⱼ of Zhang's eq. (8): hᵢᵀ B hⱼ = vᵢⱼᵀ b, b = (B11, B12, B22, B13, B23, B33).
fn v_ij(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let (hi, hj) = (h.column(i), h.column(j));
    [
        hi[0] * hj[0],
        hi[0] * hj[1] + hi[1] * hj[0],
        hi[1] * hj[1],
        hi[2] * hj[0] + hi[0] * hj[2],
        hi[2] * hj[1] + hi[1] * hj[2],
        hi[2] * hj[2],
    ]
}

/// Intrinsics (fx, fy, cx, cy) from ≥ 3 homographies, zero skew imposed
/// (Zhang §3.1, with the extra row [0 1 0 0 0 0] of his App. B). `None`
/// when the views do not determine them (B not positive definite).
pub fn intrinsics_closed_form(hs: &[Matrix3<f64>]) -> Option<[f64; 4]> {
    if hs.len() < 2 {
        return None;
    }
    let mut v = DMatrix::zeros(2 * hs.len() + 1, 6);
    for (k, h) in hs.iter().enumerate() {
        // Scale each homography so the rows are comparable.
        let h = h / h.norm();
        let a = v_ij(&h, 0, 1);
        let b = v_ij(&h, 0, 0);
        let c = v_ij(&h, 1, 1);
        for i in 0..6 {
            v[(2 * k, i)] = a[i];
            v[(2 * k + 1, i)] = b[i] - c[i];
        }
    }
    v[(2 * hs.len(), 1)] = 1.0;
    let b = smallest_right_singular(v)?;
    // Zhang App. B closed form.
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    if den == 0.0 || b11 == 0.0 {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let a2 = lambda / b11;
    let b2 = lambda * b11 / den;
    if !(a2 > 0.0 && b2 > 0.0) {
        return None;
    }
    let alpha = a2.sqrt();
    let beta = b2.sqrt();
    let u0 = -b13 * alpha * alpha / lambda;
    let r = [alpha, beta, u0, v0];
    r.iter().all(|x| x.is_finite()).then_some(r)
}

/// Focal lengths with the principal point fixed at `c` (as OpenCV's
/// `initIntrinsicParams2D`): more robust than the full closed form when the
/// views are few or nearly parallel.
pub fn focal_with_center(hs: &[Matrix3<f64>], c: (f64, f64)) -> Option<[f64; 4]> {
    // With K = [f 0 cx; 0 f cy; 0 0 1], remove the principal point from H and
    // solve the orthogonality constraints for 1/fx², 1/fy² by least squares.
    let t = Matrix3::new(1.0, 0.0, -c.0, 0.0, 1.0, -c.1, 0.0, 0.0, 1.0);
    let mut a = DMatrix::zeros(2 * hs.len(), 2);
    let mut rhs = nalgebra::DVector::zeros(2 * hs.len());
    for (k, h) in hs.iter().enumerate() {
        let h = t * h;
        let h = h / h.norm();
        let (h1, h2) = (h.column(0), h.column(1));
        // r1·r2 = 0:  h1x h2x/fx² + h1y h2y/fy² + h1z h2z = 0
        a[(2 * k, 0)] = h1[0] * h2[0];
        a[(2 * k, 1)] = h1[1] * h2[1];
        rhs[2 * k] = -h1[2] * h2[2];
        // |r1|² = |r2|²
        a[(2 * k + 1, 0)] = h1[0] * h1[0] - h2[0] * h2[0];
        a[(2 * k + 1, 1)] = h1[1] * h1[1] - h2[1] * h2[1];
        rhs[2 * k + 1] = -(h1[2] * h1[2] - h2[2] * h2[2]);
    }
    let x = a.svd(true, true).solve(&rhs, 1e-15).ok()?;
    if !(x[0] > 0.0 && x[1] > 0.0) {
        // One axis undetermined: assume square pixels from the other.
        let f2 = if x[0] > 0.0 {
            x[0]
        } else if x[1] > 0.0 {
            x[1]
        } else {
            return None;
        };
        let f = 1.0 / f2.sqrt();
        return Some([f, f, c.0, c.1]);
    }
    Some([1.0 / x[0].sqrt(), 1.0 / x[1].sqrt(), c.0, c.1])
}

/// The pose `T_cam_plane` of a view from its homography and K (Zhang §3.1),
/// with the rotation made orthonormal (closest rotation, Zhang App. C).
pub fn pose_from_homography(k: &Matrix3<f64>, h: &Matrix3<f64>) -> Option<Pose> {
    let ki = k.try_inverse()?;
    let m = ki * h;
    let (m1, m2, m3) = (
        m.column(0).into_owned(),
        m.column(1).into_owned(),
        m.column(2).into_owned(),
    );
    let mut l = 1.0 / m1.norm();
    // The plane must be in front of the camera.
    if m3.z * l < 0.0 {
        l = -l;
    }
    let r1 = m1 * l;
    let r2 = m2 * l;
    let r3 = r1.cross(&r2);
    let q = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = q.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        r = u2 * vt;
    }
    let rot = Rotation3::from_matrix_unchecked(r);
    Some(Pose::new(*rot.matrix(), m3 * l))
}
