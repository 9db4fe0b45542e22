//! The analytic Jacobian of one view's reprojection residuals
//! (`push_residuals`) over the free intrinsics and the view's pose.
//!
//! Residual of board point X: r = (fx·xd + cx − u, fy·yd + cy − v) with
//! (xd, yd) = D(n; k), n = (p.x/p.z, p.y/p.z), p = R(ω)·X + t. So
//! ∂r/∂(fx, fy, cx, cy) are xd, yd, 1, 1; ∂r/∂k = diag(fx, fy)·∂D/∂k; and
//! ∂r/∂(ω, t) = diag(fx, fy)·∂D/∂n·∂n/∂p·∂p/∂(ω, t), with ∂R/∂ωᵢ from
//! Gallego & Yezzi, "A compact formula for the derivative of a 3-D
//! rotation in exponential coordinates" (2015), eq. (9):
//! ∂R/∂ωᵢ = (ωᵢ[ω]ₓ + [ω × (I − R)eᵢ]ₓ)·R / |ω|².

use nalgebra::{
    DMatrix, DVector, Matrix2x3, Matrix3, Matrix6, Point3, Rotation3, Vector2, Vector3, Vector6,
};

use super::{IntrinsicMask, FX, FY, NQ};
use crate::{Distortion, DistortionModel};

/// ∂D/∂k at normalised point `n`, one column per coefficient of the
/// model's OpenCV vector (slots past its length stay 0).
fn coefficient_jacobian(d: &Distortion, n: Vector2<f64>) -> [Vector2<f64>; 8] {
    let (x, y) = (n.x, n.y);
    let r2 = x * x + y * y;
    let (r4, r6) = (r2 * r2, r2 * r2 * r2);
    let mut out = [Vector2::zeros(); 8];
    match d.model {
        DistortionModel::Fisheye => {
            // xd = n·θ·poly(θ²)/r: ∂/∂kᵢ = n·θ^(2i+1)/r (θ/r → 1 on the axis).
            let r = r2.sqrt();
            let theta = r.atan();
            let ratio = if r < 1e-8 { 1.0 } else { theta / r };
            let t2 = theta * theta;
            let mut t = t2;
            for slot in out.iter_mut().take(4) {
                *slot = n * (ratio * t);
                t *= t2;
            }
        }
        model => {
            let (num_scale, den_term) = if model == DistortionModel::Rational {
                let num = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
                let den = 1.0 + r2 * (d.k4 + r2 * (d.k5 + r2 * d.k6));
                (1.0 / den, -num / (den * den))
            } else {
                (1.0, 0.0)
            };
            out[0] = n * (r2 * num_scale);
            out[1] = n * (r4 * num_scale);
            out[2] = Vector2::new(2.0 * x * y, r2 + 2.0 * y * y);
            out[3] = Vector2::new(r2 + 2.0 * x * x, 2.0 * x * y);
            out[4] = n * (r6 * num_scale);
            if model == DistortionModel::Rational {
                out[5] = n * (r2 * den_term);
                out[6] = n * (r4 * den_term);
                out[7] = n * (r6 * den_term);
            }
        }
    }
    out
}

/// [v]ₓ, the cross-product matrix.
fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// R(ω) and ∂R/∂ωᵢ for the three components.
fn rotation_and_derivatives(w: Vector3<f64>) -> (Matrix3<f64>, [Matrix3<f64>; 3]) {
    let r = *Rotation3::new(w).matrix();
    let n2 = w.norm_squared();
    let e = [Vector3::x(), Vector3::y(), Vector3::z()];
    let d = e.map(|ei| {
        if n2 < 1e-24 {
            skew(&ei) * r
        } else {
            let a = w.cross(&((Matrix3::identity() - r) * ei));
            (skew(&w) * (w.dot(&ei)) + skew(&a)) * r / n2
        }
    });
    (r, d)
}

impl IntrinsicMask {
    /// The view's Jacobian: 2 rows per point (u then v, as the residuals),
    /// columns the free intrinsics `free` then the pose `p6` (axis-angle,
    /// translation). Points behind the camera, whose residual is a
    /// constant, get zero rows.
    pub(crate) fn view_jacobian(
        &self,
        free: &[f64],
        p6: &[f64],
        obj: &[Point3<f64>],
    ) -> DMatrix<f64> {
        let ni = self.len();
        let q = self.expand(free);
        let d = Distortion::from_coefficients(self.model, &q[4..]);
        let (fx, fy) = (q[FX], q[FY]);
        let (rot, drot) = rotation_and_derivatives(Vector3::new(p6[0], p6[1], p6[2]));
        let t = Vector3::new(p6[3], p6[4], p6[5]);
        let mut j = DMatrix::zeros(2 * obj.len(), ni + 6);
        let mut full = [Vector2::zeros(); NQ];
        for (k, x) in obj.iter().enumerate() {
            let p = rot * x.coords + t;
            if p.z <= 1e-9 {
                continue;
            }
            let n = Vector2::new(p.x / p.z, p.y / p.z);
            let xd = d.apply(n);
            full[0] = Vector2::new(xd.x, 0.0);
            full[1] = Vector2::new(0.0, xd.y);
            full[2] = Vector2::new(1.0, 0.0);
            full[3] = Vector2::new(0.0, 1.0);
            for (slot, dk) in full[4..].iter_mut().zip(coefficient_jacobian(&d, n)) {
                *slot = Vector2::new(fx * dk.x, fy * dk.y);
            }
            let (row_u, row_v) = (2 * k, 2 * k + 1);
            for (c, &i) in self.free.iter().enumerate() {
                let mut col = full[i];
                if let (FX, Some(a)) = (i, self.aspect) {
                    col += full[FY] * a;
                }
                j[(row_u, c)] = col.x;
                j[(row_v, c)] = col.y;
            }
            let dn_dp = Matrix2x3::new(
                1.0 / p.z,
                0.0,
                -p.x / (p.z * p.z),
                0.0,
                1.0 / p.z,
                -p.y / (p.z * p.z),
            );
            let jd = d.jacobian(n);
            let scale = nalgebra::Matrix2::new(fx, 0.0, 0.0, fy);
            let jp = scale * jd * dn_dp;
            for (a, dr) in drot.iter().enumerate() {
                let c = jp * (dr * x.coords);
                j[(row_u, ni + a)] = c.x;
                j[(row_v, ni + a)] = c.y;
            }
            for a in 0..3 {
                j[(row_u, ni + 3 + a)] = jp[(0, a)];
                j[(row_v, ni + 3 + a)] = jp[(1, a)];
            }
        }
        j
    }
}

/// The damped Levenberg–Marquardt step of the block-arrow system
/// (intrinsics `ni` wide, then 6 pose parameters per view, poses not
/// coupled to each other) by the Schur complement: the pose blocks C_v
/// are eliminated, (A − Σ B_v C_v⁻¹ B_vᵀ)·δa = −g_a + Σ B_v C_v⁻¹ g_v is
/// solved for the intrinsics and each δ_v = −C_v⁻¹ (g_v + B_vᵀ δa)
/// follows; the damping λ·diag is added to A and every C_v first. The
/// same step as factoring the whole matrix, at a cost linear in the views
/// instead of cubic.
pub(crate) fn schur_step(
    ni: usize,
    views: usize,
    jtj: &DMatrix<f64>,
    g: &DVector<f64>,
    lambda: f64,
) -> Option<DVector<f64>> {
    let damped = |i: usize| jtj[(i, i)] + lambda * jtj[(i, i)].max(1e-12);
    let mut s = jtj.view((0, 0), (ni, ni)).into_owned();
    for i in 0..ni {
        s[(i, i)] = damped(i);
    }
    let mut rhs = -g.rows(0, ni).into_owned();
    // Per view: C_v's factor, B_v, and C_v⁻¹ g_v, kept for the back-substitution.
    let mut blocks = Vec::with_capacity(views);
    for v in 0..views {
        let o = ni + 6 * v;
        let mut c: Matrix6<f64> = jtj.fixed_view::<6, 6>(o, o).into_owned();
        for i in 0..6 {
            c[(i, i)] = damped(o + i);
        }
        let ch = c.cholesky()?;
        let b = jtj.view((0, o), (ni, 6)).into_owned();
        let gv = Vector6::from_iterator(g.rows(o, 6).iter().copied());
        let cinv_gv = ch.solve(&gv);
        // C_v⁻¹ B_vᵀ, 6 × ni.
        let cinv_bt = ch.solve(&b.transpose());
        s -= &b * &cinv_bt;
        rhs += &b * cinv_gv;
        blocks.push((cinv_bt, cinv_gv));
    }
    let da = s.cholesky()?.solve(&rhs);
    let mut delta = DVector::zeros(ni + 6 * views);
    delta.rows_mut(0, ni).copy_from(&da);
    for (v, (cinv_bt, cinv_gv)) in blocks.iter().enumerate() {
        let dv = -(cinv_gv + cinv_bt * &da);
        delta.rows_mut(ni + 6 * v, 6).copy_from(&dv);
    }
    Some(delta)
}

#[cfg(test)]
mod tests {
    use super::super::{pose_from6, push_residuals, CameraCalibrator};
    use super::*;
    use crate::lm::numeric_jacobian;
    use crate::Camera;
    use nalgebra::Point2;

    /// The Schur-complement step equals the step of the whole system.
    #[test]
    fn schur_step_matches_the_dense_solve() {
        let (ni, views) = (9, 4);
        let n = ni + 6 * views;
        // A random block-arrow JᵀJ from a random sparse Jacobian.
        let mut j = DMatrix::<f64>::zeros(40 * views, n);
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for v in 0..views {
            for r in 40 * v..40 * (v + 1) {
                for c in (0..ni).chain(ni + 6 * v..ni + 6 * v + 6) {
                    j[(r, c)] = rnd();
                }
            }
        }
        let jtj = j.tr_mul(&j);
        let g = DVector::from_fn(n, |_, _| rnd());
        for lambda in [0.0, 1e-3, 10.0] {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * jtj[(i, i)];
            }
            let dense = a.cholesky().unwrap().solve(&(-&g));
            let schur = schur_step(ni, views, &jtj, &g, lambda).unwrap();
            assert!((dense - schur).amax() < 1e-9, "λ {lambda}");
        }
    }

    /// The analytic Jacobian matches central differences of the residuals
    /// for every model and mask, at a pose with a large and one with a
    /// near-zero rotation.
    #[test]
    fn matches_central_differences() {
        let obj: Vec<Point3<f64>> = (0..12)
            .map(|i| Point3::new((i % 4) as f64 * 30.0, (i / 4) as f64 * 30.0, 0.0))
            .collect();
        let img: Vec<Point2<f64>> = (0..12)
            .map(|i| Point2::new(300.0 + i as f64, 200.0 - i as f64))
            .collect();
        let d = Distortion {
            k1: -0.2,
            k2: 0.05,
            p1: 0.001,
            p2: -0.002,
            k3: 0.01,
            k4: 0.02,
            k5: -0.01,
            k6: 0.003,
            model: DistortionModel::BrownConrady,
        };
        for model in [
            DistortionModel::BrownConrady,
            DistortionModel::Rational,
            DistortionModel::Fisheye,
        ] {
            for (fix_aspect, fix_k3) in [(false, false), (true, true)] {
                let cal = CameraCalibrator {
                    model,
                    fix_aspect,
                    fix_k3,
                    ..Default::default()
                };
                let mut dm = d;
                dm.model = model;
                let cam = Camera::new(640, 480, 700.0, 690.0, 320.0, 240.0).with_distortion(dm);
                let mask = IntrinsicMask::new(&cal, &cam);
                let ni = mask.len();
                for w in [[0.3, -0.5, 0.2], [1e-14, 0.0, 0.0]] {
                    let mut p = mask.pack_camera(&cam);
                    p.extend_from_slice(&[w[0], w[1], w[2], -40.0, -30.0, 500.0]);
                    let f = |p: &[f64], out: &mut Vec<f64>| {
                        out.clear();
                        let c = mask.camera(&p[..ni]);
                        push_residuals(&c, &pose_from6(&p[ni..]), &obj, &img, out);
                    };
                    let num = numeric_jacobian(&p, 24, f, 0..p.len());
                    let ana = mask.view_jacobian(&p[..ni], &p[ni..], &obj);
                    for c in 0..p.len() {
                        // Central differences of residuals of hundreds of
                        // pixels carry ~1e-6 of rounding noise.
                        let scale = num.column(c).amax();
                        let err = (num.column(c) - ana.column(c)).amax();
                        assert!(
                            err < 1e-5 * scale + 2e-6,
                            "{model:?} aspect {fix_aspect} k3 {fix_k3} ω {w:?}: column {c} differs by {err} (scale {scale})"
                        );
                    }
                }
            }
        }
    }
}
