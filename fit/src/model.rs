//! A generative model: a hierarchy, the value of each slot (global or curve)
//! and the extrinsics x = t + M(q)·x0 (eq. 13).

use serde::{Deserialize, Serialize};

use crate::dual::{Dual, Scalar, MAX_PARTIALS};
use crate::error::FitError;
use crate::hierarchy::{CompiledSurface, GlobalForm, Hierarchy, Param};
use crate::mesh::TriangleMesh;
use crate::spline::BSpline;

/// The value a slot takes in one model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SlotValue {
    /// A global scalar (ignored for the unit-circle global form).
    Global(f64),
    /// A curve over the slot's parameter.
    Curve(BSpline),
}

/// A generative model with all its parameters.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GenerativeModel {
    pub hierarchy: Hierarchy,
    /// One value per slot of the hierarchy, in order.
    pub slots: Vec<SlotValue>,
    /// Extrinsic translation t.
    pub translation: [f64; 3],
    /// Extrinsic quaternion q = (w, x, y, z): M(q) = |q|²·R(q/|q|), so its
    /// norm carries the scale (eq. 13–15).
    pub quaternion: [f64; 4],
    #[serde(skip)]
    compiled: Option<CompiledSurface>,
}

impl PartialEq for GenerativeModel {
    fn eq(&self, o: &Self) -> bool {
        self.hierarchy == o.hierarchy
            && self.slots == o.slots
            && self.translation == o.translation
            && self.quaternion == o.quaternion
    }
}

/// x ↦ q x q̄ for an unnormalised quaternion (a rotation scaled by |q|²).
pub fn quat_apply<S: Scalar>(q: [S; 4], p: [S; 3]) -> [S; 3] {
    let [w, x, y, z] = q;
    let two = S::cst(2.0);
    let (ww, xx, yy, zz) = (w * w, x * x, y * y, z * z);
    [
        (ww + xx - yy - zz) * p[0] + two * (x * y - w * z) * p[1] + two * (x * z + w * y) * p[2],
        two * (x * y + w * z) * p[0] + (ww - xx + yy - zz) * p[1] + two * (y * z - w * x) * p[2],
        two * (x * z - w * y) * p[0] + two * (y * z + w * x) * p[1] + (ww - xx - yy + zz) * p[2],
    ]
}

/// The 3×3 matrix M(q) (row-major).
pub fn quat_matrix(q: [f64; 4]) -> [[f64; 3]; 3] {
    let c0 = quat_apply(q, [1.0, 0.0, 0.0]);
    let c1 = quat_apply(q, [0.0, 1.0, 0.0]);
    let c2 = quat_apply(q, [0.0, 0.0, 1.0]);
    [
        [c0[0], c1[0], c2[0]],
        [c0[1], c1[1], c2[1]],
        [c0[2], c1[2], c2[2]],
    ]
}

/// The quaternion of a rotation matrix (Shepperd's method), unit norm.
pub fn quat_from_matrix(m: [[f64; 3]; 3]) -> [f64; 4] {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            0.25 * s,
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
        ]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
        [
            (m[2][1] - m[1][2]) / s,
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
        ]
    } else if m[1][1] > m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
        [
            (m[0][2] - m[2][0]) / s,
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
        ]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
        [
            (m[1][0] - m[0][1]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
        ]
    };
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| x / n)
}

/// Parameter values of a closed or open direction sampled `n` times.
pub fn grid_params(n: usize, closed: bool) -> Vec<f64> {
    let n = n.max(2);
    (0..n)
        .map(|i| {
            if closed {
                i as f64 / n as f64
            } else {
                i as f64 / (n - 1) as f64
            }
        })
        .collect()
}

impl GenerativeModel {
    /// A model of `hierarchy` with the given slot values and extrinsics.
    pub fn new(
        hierarchy: Hierarchy,
        slots: Vec<SlotValue>,
        translation: [f64; 3],
        quaternion: [f64; 4],
    ) -> Result<GenerativeModel, FitError> {
        let mut m = GenerativeModel {
            hierarchy,
            slots,
            translation,
            quaternion,
            compiled: None,
        };
        m.validate()?;
        Ok(m)
    }

    /// The root model of `hierarchy`: every slot at its global value (free
    /// globals at `1`), identity extrinsics.
    pub fn root(hierarchy: Hierarchy) -> Result<GenerativeModel, FitError> {
        let slots = hierarchy
            .slots
            .iter()
            .map(|s| match &s.global {
                GlobalForm::Fixed(x) | GlobalForm::Deferred(x) => SlotValue::Global(*x),
                GlobalForm::Free(
                    crate::hierarchy::GlobalInit::Value(x)
                    | crate::hierarchy::GlobalInit::Released(x),
                ) => SlotValue::Global(*x),
                _ => SlotValue::Global(1.0),
            })
            .collect();
        GenerativeModel::new(hierarchy, slots, [0.0; 3], [1.0, 0.0, 0.0, 0.0])
    }

    /// Checks slots against the hierarchy and compiles the surface.
    pub fn validate(&mut self) -> Result<(), FitError> {
        let compiled = self.hierarchy.compile()?;
        if self.slots.len() != self.hierarchy.slots.len() {
            return Err(FitError::InvalidModel(format!(
                "hierarchy `{}` has {} slots, the model {}",
                self.hierarchy.name,
                self.hierarchy.slots.len(),
                self.slots.len()
            )));
        }
        for (spec, val) in self.hierarchy.slots.iter().zip(&self.slots) {
            match val {
                SlotValue::Global(x) if !x.is_finite() => {
                    return Err(FitError::InvalidModel(format!(
                        "slot `{}` has a non-finite value",
                        spec.name
                    )))
                }
                SlotValue::Curve(c) => {
                    c.validate().map_err(|e| {
                        FitError::InvalidModel(format!("slot `{}`: {e}", spec.name))
                    })?;
                    if c.dim != spec.dim || c.closed != spec.closed {
                        return Err(FitError::InvalidModel(format!(
                            "slot `{}` needs a {} curve of dimension {}",
                            spec.name,
                            if spec.closed { "closed" } else { "open" },
                            spec.dim
                        )));
                    }
                }
                _ => {}
            }
        }
        let q2: f64 = self.quaternion.iter().map(|x| x * x).sum();
        if self
            .translation
            .iter()
            .chain(&self.quaternion)
            .any(|x| !x.is_finite())
            || !(q2 > 0.0)
        {
            return Err(FitError::InvalidModel(
                "extrinsics must be finite with a non-zero quaternion".into(),
            ));
        }
        self.compiled = Some(compiled);
        Ok(())
    }

    pub(crate) fn surface(&self) -> &CompiledSurface {
        self.compiled.as_ref().expect("validated model")
    }

    /// Names of the slots that are curves (the node of the hierarchy).
    pub fn curve_names(&self) -> Vec<String> {
        self.hierarchy
            .slots
            .iter()
            .zip(&self.slots)
            .filter(|(_, v)| matches!(v, SlotValue::Curve(_)))
            .map(|(s, _)| s.name.clone())
            .collect()
    }

    /// The child of this model in which slot `k` is refined one step (fig. 3,
    /// step 3): a [`GlobalForm::Deferred`] slot becomes a free global
    /// starting at its held value; any other slot becomes a curve that starts
    /// as its current value (a planar slot as the unit circle with
    /// `initial_control_points`, a scalar as a constant — closed or open as
    /// the slot is — with that many control points).
    pub fn refined_child(&self, k: usize) -> Result<GenerativeModel, FitError> {
        let spec = self.hierarchy.slots.get(k).ok_or_else(|| {
            FitError::InvalidModel(format!("no slot {k} in `{}`", self.hierarchy.name))
        })?;
        let mut m = self.clone();
        let g = match self.slots[k] {
            SlotValue::Global(x) => x,
            SlotValue::Curve(_) => {
                return Err(FitError::InvalidModel(format!(
                    "slot `{}` is a curve already",
                    spec.name
                )))
            }
        };
        if let GlobalForm::Deferred(x) = spec.global {
            m.hierarchy.slots[k].global =
                GlobalForm::Free(crate::hierarchy::GlobalInit::Released(x));
            m.slots[k] = SlotValue::Global(x);
        } else {
            let n = spec.initial_control_points.max(4);
            let curve = if spec.dim == 2 {
                BSpline::circle(1.0, n)
            } else if spec.closed {
                BSpline::closed_uniform(1, vec![g; n])?
            } else {
                let mut c = BSpline::constant(g);
                for i in 1..n - 3 {
                    c.insert_knot(i as f64 / (n - 3) as f64);
                }
                c
            };
            m.slots[k] = SlotValue::Curve(curve);
        }
        m.validate()?;
        Ok(m)
    }

    /// Names of the refined slots: the curves, and the deferred slots freed
    /// as globals, written `name (global)` (a node's label).
    pub fn node_names(&self) -> Vec<String> {
        self.hierarchy
            .slots
            .iter()
            .zip(&self.slots)
            .filter_map(|(s, v)| match (v, &s.global) {
                (SlotValue::Curve(_), _) => Some(s.name.clone()),
                (
                    SlotValue::Global(_),
                    GlobalForm::Free(crate::hierarchy::GlobalInit::Released(_)),
                ) => Some(format!("{} (global)", s.name)),
                _ => None,
            })
            .collect()
    }

    /// Number of parameters: free globals, curve control values and the 7
    /// extrinsics.
    pub fn parameter_count(&self) -> usize {
        7 + self
            .hierarchy
            .slots
            .iter()
            .zip(&self.slots)
            .map(|(s, v)| match v {
                SlotValue::Curve(c) => c.control.len(),
                SlotValue::Global(_) => matches!(s.global, GlobalForm::Free(_)) as usize,
            })
            .sum::<usize>()
    }

    /// Slot components at (u, v), as plain values.
    pub fn slot_components(&self, u: f64, v: f64) -> [f64; MAX_PARTIALS] {
        let mut out = [0.0; MAX_PARTIALS];
        self.line_components(Param::U, u, &mut out);
        self.line_components(Param::V, v, &mut out);
        out
    }

    /// Writes the components of the slots over `param` (and their slopes)
    /// at parameter value `t` into `out`, leaving the others alone.
    fn line_components(&self, param: Param, t: f64, out: &mut [f64; MAX_PARTIALS]) {
        let offs = &self.surface().comp_offset;
        for (k, (spec, val)) in self.hierarchy.slots.iter().zip(&self.slots).enumerate() {
            if spec.param != param {
                continue;
            }
            let o = offs[k];
            match val {
                SlotValue::Curve(c) => {
                    let p = c.eval(t);
                    out[o..o + spec.dim].copy_from_slice(&p[..spec.dim]);
                }
                SlotValue::Global(x) => match spec.global {
                    GlobalForm::UnitCircle => {
                        let a = std::f64::consts::TAU * t;
                        out[o] = a.cos();
                        out[o + 1] = a.sin();
                    }
                    _ => out[o] = *x,
                },
            }
        }
        // Slopes of slots (Expr::SlotDeriv) follow the slot components.
        let surf = self.surface();
        let base = surf.n_comp - surf.derivs.len();
        for (j, &(k, d)) in surf.derivs.iter().enumerate() {
            let spec = &self.hierarchy.slots[k];
            if spec.param != param {
                continue;
            }
            out[base + j] = match (&self.slots[k], &spec.global) {
                (SlotValue::Curve(c), _) => c.eval_deriv(t, 1)[d],
                (SlotValue::Global(_), GlobalForm::UnitCircle) => {
                    let a = std::f64::consts::TAU * t;
                    std::f64::consts::TAU * if d == 0 { -a.sin() } else { a.cos() }
                }
                (SlotValue::Global(_), _) => 0.0,
            };
        }
    }

    /// The canonical point x0(u, v).
    pub fn canonical(&self, u: f64, v: f64) -> [f64; 3] {
        let s = self.slot_components(u, v);
        self.surface().eval(u, v, &s[..self.surface().n_comp])
    }

    /// The canonical point and its partials with respect to every slot
    /// component (forward-mode duals).
    pub fn canonical_partials(&self, u: f64, v: f64) -> ([f64; 3], [[f64; 3]; MAX_PARTIALS]) {
        let s = self.slot_components(u, v);
        let n = self.surface().n_comp;
        let mut d = [Dual::<MAX_PARTIALS>::cst(0.0); MAX_PARTIALS];
        for k in 0..n {
            d[k] = Dual::var(s[k], k);
        }
        let x = self.surface().eval(u, v, &d[..n]);
        let mut j = [[0.0; 3]; MAX_PARTIALS];
        for (k, jk) in j.iter_mut().enumerate().take(n) {
            for a in 0..3 {
                jk[a] = x[a].du[k];
            }
        }
        ([x[0].re, x[1].re, x[2].re], j)
    }

    /// Maps a canonical point to world coordinates (eq. 13).
    pub fn to_world(&self, x0: [f64; 3]) -> [f64; 3] {
        let r = quat_apply(self.quaternion, x0);
        [
            r[0] + self.translation[0],
            r[1] + self.translation[1],
            r[2] + self.translation[2],
        ]
    }

    /// The world point x(u, v).
    pub fn eval(&self, u: f64, v: f64) -> [f64; 3] {
        self.to_world(self.canonical(u, v))
    }

    /// Unit normal at (u, v) from central differences of the surface (zero
    /// where the surface is degenerate).
    pub fn normal(&self, u: f64, v: f64) -> [f64; 3] {
        let ((u0, u1), (v0, v1)) = (self.normal_steps_u(u), normal_steps_v(v));
        let a = sub(self.eval(u1, v), self.eval(u0, v));
        let b = sub(self.eval(u, v1), self.eval(u, v0));
        unit_cross(a, b)
    }

    /// The parameters either side of `u` that [`Self::normal`] differences.
    fn normal_steps_u(&self, u: f64) -> (f64, f64) {
        if self.hierarchy.closed_u {
            (u - NORMAL_STEP, u + NORMAL_STEP)
        } else {
            ((u - NORMAL_STEP).max(0.0), (u + NORMAL_STEP).min(1.0))
        }
    }

    /// [`Self::normal`] at every point of the grid `us` × `vs` (u fastest),
    /// the same values, with the slot components computed once per grid
    /// line instead of four times per point.
    pub fn grid_normals(&self, us: &[f64], vs: &[f64]) -> Vec<[f64; 3]> {
        use rayon::prelude::*;
        let surf = self.surface();
        let nc = surf.n_comp;
        let mut from_u = [false; MAX_PARTIALS];
        for (k, spec) in self.hierarchy.slots.iter().enumerate() {
            for d in 0..spec.dim {
                from_u[surf.comp_offset[k] + d] = spec.param == Param::U;
            }
        }
        let base = surf.n_comp - surf.derivs.len();
        for (j, &(k, _)) in surf.derivs.iter().enumerate() {
            from_u[base + j] = self.hierarchy.slots[k].param == Param::U;
        }
        let line = |param: Param, t: f64| {
            let mut c = [0.0; MAX_PARTIALS];
            self.line_components(param, t, &mut c);
            c
        };
        // Per line: the parameter and its two differencing neighbours, each
        // with its components.
        type Line = [(f64, [f64; MAX_PARTIALS]); 3];
        let lu: Vec<Line> = us
            .iter()
            .map(|&u| {
                let (u0, u1) = self.normal_steps_u(u);
                [u, u0, u1].map(|t| (t, line(Param::U, t)))
            })
            .collect();
        let lv: Vec<Line> = vs
            .iter()
            .map(|&v| {
                let (v0, v1) = normal_steps_v(v);
                [v, v0, v1].map(|t| (t, line(Param::V, t)))
            })
            .collect();
        let nu = us.len();
        (0..nu * vs.len())
            .into_par_iter()
            .with_min_len(256)
            .map_init(Vec::new, |regs, i| {
                let (lu, lv) = (&lu[i % nu], &lv[i / nu]);
                let mut at = |a: &(f64, [f64; MAX_PARTIALS]), b: &(f64, [f64; MAX_PARTIALS])| {
                    let s: [f64; MAX_PARTIALS] =
                        std::array::from_fn(|c| if from_u[c] { a.1[c] } else { b.1[c] });
                    self.to_world(surf.eval_with(regs, a.0, b.0, &s[..nc]))
                };
                let a = sub(at(&lu[2], &lv[0]), at(&lu[1], &lv[0]));
                let b = sub(at(&lu[0], &lv[2]), at(&lu[0], &lv[1]));
                unit_cross(a, b)
            })
            .collect()
    }

    /// Grid dimensions (nu, nv) with about `total` samples whose spacing is
    /// about equal in u and v, from the mean lengths of the u and v lines.
    /// Equal spacing lowers the sampling floor of D for a given sample count
    /// (a long thin spoon sampled 64 × 64 has samples 4× closer across than
    /// along).
    pub fn balanced_grid(&self, total: usize) -> (usize, usize) {
        let m = 16;
        let line = |f: &dyn Fn(f64) -> [f64; 3]| -> f64 {
            (0..m)
                .map(|i| norm(sub(f((i + 1) as f64 / m as f64), f(i as f64 / m as f64))))
                .sum()
        };
        let (mut lu, mut lv) = (0.0, 0.0);
        for k in 0..5 {
            let t = (k as f64 + 0.5) / 5.0;
            lu += line(&|u| self.eval(u, t));
            lv += line(&|v| self.eval(t, v));
        }
        let total = total.max(16) as f64;
        let ratio = if lu > 0.0 && lv > 0.0 {
            (lu / lv).clamp(1.0 / 16.0, 16.0)
        } else {
            1.0
        };
        let nu = (total * ratio).sqrt().round().max(4.0);
        let nv = (total / nu).round().max(4.0);
        (nu as usize, nv as usize)
    }

    /// World points on an nu × nv grid (u fastest).
    pub fn sample_grid(&self, nu: usize, nv: usize) -> Vec<[f64; 3]> {
        let us = grid_params(nu, self.hierarchy.closed_u);
        let vs = grid_params(nv, self.hierarchy.closed_v);
        vs.iter()
            .flat_map(|&v| us.iter().map(move |&u| (u, v)))
            .map(|(u, v)| self.eval(u, v))
            .collect()
    }

    /// A triangle mesh of the surface on an nu × nv grid; wraps around in
    /// closed directions. Every quad splits into two triangles with the same
    /// winding (normal along ∂x/∂u × ∂x/∂v), so orientation is consistent.
    pub fn tessellate(&self, nu: usize, nv: usize) -> TriangleMesh {
        let (cu, cv) = (self.hierarchy.closed_u, self.hierarchy.closed_v);
        let (nu, nv) = (nu.max(2), nv.max(2));
        let vertices = self.sample_grid(nu, nv);
        let (qu, qv) = (if cu { nu } else { nu - 1 }, if cv { nv } else { nv - 1 });
        let id = |i: usize, j: usize| ((j % nv) * nu + (i % nu)) as u32;
        let mut triangles = Vec::with_capacity(2 * qu * qv);
        for j in 0..qv {
            for i in 0..qu {
                let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                triangles.push([a, b, c]);
                triangles.push([a, c, d]);
            }
        }
        TriangleMesh {
            vertices,
            triangles,
        }
    }
}

/// Parameter step of the central differences in [`GenerativeModel::normal`].
const NORMAL_STEP: f64 = 1e-5;

/// The parameters either side of `v` that [`GenerativeModel::normal`]
/// differences (v is clamped to [0, 1]).
fn normal_steps_v(v: f64) -> (f64, f64) {
    ((v - NORMAL_STEP).max(0.0), (v + NORMAL_STEP).min(1.0))
}

/// a × b normalised, or 0 where it vanishes.
fn unit_cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let n = cross(a, b);
    let l = norm(n);
    if l > 0.0 {
        n.map(|x| x / l)
    } else {
        [0.0; 3]
    }
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_scales_and_rotates() {
        let q = [0.9f64, 0.2, -0.3, 0.4];
        let n2: f64 = q.iter().map(|x| x * x).sum();
        let p = [0.3, -1.0, 2.0];
        let r = quat_apply(q, p);
        assert!((norm(r) - n2 * norm(p)).abs() < 1e-12);
        let m = quat_matrix(q.map(|x| x / n2.sqrt()));
        let back = quat_from_matrix(m);
        let qn = q.map(|x| x / n2.sqrt());
        assert!(back.iter().zip(qn).all(|(a, b)| (a - b).abs() < 1e-12));
    }
}
