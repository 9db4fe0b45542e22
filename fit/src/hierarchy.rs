//! Model hierarchies as data: named parameter slots and the surface x(u, v)
//! written as an expression over them (DESIGN §5.4).
//!
//! A [`Hierarchy`] is a plain, serialisable description; the engine never
//! needs to know which one it is fitting. Adding a hierarchy means writing a
//! new description (in Rust with the [`Expr`] operators, or — since it is
//! serde data — in a file), never changing the engine.

use std::ops::{Add, Div, Mul, Neg, Sub};

use serde::{Deserialize, Serialize};

use crate::dual::{Scalar, MAX_PARTIALS};
use crate::error::FitError;

/// Which surface parameter a curve slot runs along.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Param {
    U,
    V,
}

/// How a slot's initial global value is guessed from the data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GlobalInit {
    /// A fixed starting value.
    Value(f64),
    /// `factor` × the RMS spread of the data along the listed canonical axes
    /// (in canonical units, after the initial pose is applied).
    Spread { axes: Vec<usize>, factor: f64 },
    /// A [`GlobalForm::Deferred`] slot released by a refinement, starting
    /// at this value (set by the engine, not written in hierarchies).
    Released(f64),
}

/// The value of a slot while it is not (yet) a curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GlobalForm {
    /// A free global scalar, optimised.
    Free(GlobalInit),
    /// A scalar held at this value until the slot becomes a curve.
    Fixed(f64),
    /// The unit circle (cos 2πu, sin 2πu), for planar cross-sections.
    UnitCircle,
    /// Held at this value at the root; the slot's first refinement frees it
    /// as a global scalar (starting here), the next makes it a curve. For
    /// global deformations that come before their curves (a superquadric's
    /// taper and bend, paper §4).
    Deferred(f64),
}

/// One named parameter of a generative model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlotSpec {
    pub name: String,
    /// What the slot means, in words (for `genscan hierarchies`).
    pub doc: String,
    /// The parameter its curve runs along.
    pub param: Param,
    /// 1 for a scalar curve, 2 for a planar curve.
    pub dim: usize,
    /// Whether its curve is closed (periodic).
    pub closed: bool,
    /// The value at shallow levels.
    pub global: GlobalForm,
    /// Whether the slot can be refined into a curve.
    pub refinable: bool,
    /// Control points a new curve starts with (a constant needs 4).
    pub initial_control_points: usize,
    /// The valid domain [lo, hi] of the slot's global value in the unit
    /// frame (the data's major extent spans 2, so bounds on lengths are
    /// relative to the data's extent): the optimisers project onto it and
    /// a fit resting on it says so. None: unbounded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounds: Option<[f64; 2]>,
}

/// Where on an open curve a constraint applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum End {
    Start,
    End,
    Both,
}

/// A constraint the final curves must satisfy (step 5 of fig. 3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Constraint {
    /// The curve takes `value` at its end(s) (its end control points are
    /// set and held: a clamped cubic interpolates them).
    EndValue { slot: String, at: End, value: f64 },
    /// The curve's derivative at its end(s) is `slope` (penalty).
    EndSlope {
        slot: String,
        at: End,
        slope: f64,
        weight: f64,
    },
    /// The curve stays at or above `min` everywhere (penalty).
    Positive { slot: String, min: f64, weight: f64 },
}

/// A user-defined class of generative models.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hierarchy {
    pub name: String,
    pub description: String,
    pub slots: Vec<SlotSpec>,
    /// x, y, z of the canonical surface as expressions of u, v and the slots.
    pub surface: [Expr; 3],
    /// Whether the surface wraps around in u (or v).
    pub closed_u: bool,
    pub closed_v: bool,
    /// Canonical axis that the data's major, middle and minor principal
    /// axes map to in the root's initial guess.
    pub principal_axes: [usize; 3],
    /// The root's canonical extent along its major axis.
    pub major_length: f64,
    /// Whether the initial guess also tries the data's middle and minor axes
    /// as the model's major axis (for classes such as surfaces of revolution, whose axis may be their
    /// shortest extent, e.g. a bowl).
    #[serde(default)]
    pub try_every_axis: bool,
    /// Sign flips of the canonical axes that leave the root unchanged; the
    /// initial guess tries every proper flip not made equivalent by these.
    pub symmetries: Vec<[i8; 3]>,
    /// Constraints of the final model.
    pub constraints: Vec<Constraint>,
    /// The tree of refinements: a slot listed here becomes a curve only once
    /// every slot in its `after` is a curve (slots not listed are free).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub refinement: Vec<Refinement>,
}

/// One edge set of the refinement tree (see [`Hierarchy::refinement`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Refinement {
    pub slot: String,
    pub after: Vec<String>,
}

/// A surface expression over u, v and slot components.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Expr {
    Const(f64),
    U,
    V,
    /// Component `1` of the slot named `0`.
    Slot(String, usize),
    Add(Box<Expr>, Box<Expr>),
    Sub(Box<Expr>, Box<Expr>),
    Mul(Box<Expr>, Box<Expr>),
    Div(Box<Expr>, Box<Expr>),
    Neg(Box<Expr>),
    Sin(Box<Expr>),
    Cos(Box<Expr>),
    Sqrt(Box<Expr>),
    Abs(Box<Expr>),
    /// e^x.
    Exp(Box<Expr>),
    /// ln x, guarded: arguments below 1e-300 count as 1e-300
    /// ([`crate::dual::LN_FLOOR`]).
    Ln(Box<Expr>),
    /// Signed power sgn(x)·|x|^e of `0` to the exponent `1`, the superquadric
    /// operator (Barr 1981). Exponents below 0.02 are held there; at x ≈ 0
    /// its derivatives stay finite ([`crate::dual::spow_parts`]).
    SignedPow(Box<Expr>, Box<Expr>),
    /// sin(t)/t (1 at t = 0): Barr's bend written without 1/curvature.
    Sinc(Box<Expr>),
    /// (1 − cos t)/t² (1/2 at t = 0).
    Cosc(Box<Expr>),
    /// Derivative of component `1` of slot `0` with respect to the slot's
    /// own parameter (0 while the slot is a constant), e.g. the slope of a
    /// bend curve for arcs that stay perpendicular to it (the ladle).
    SlotDeriv(String, usize),
}

/// Shorthands for writing hierarchies.
pub mod ops {
    use super::Expr;
    pub fn c(x: f64) -> Expr {
        Expr::Const(x)
    }
    pub fn u() -> Expr {
        Expr::U
    }
    pub fn v() -> Expr {
        Expr::V
    }
    pub fn slot(name: &str, comp: usize) -> Expr {
        Expr::Slot(name.into(), comp)
    }
    pub fn sin(e: Expr) -> Expr {
        Expr::Sin(Box::new(e))
    }
    pub fn cos(e: Expr) -> Expr {
        Expr::Cos(Box::new(e))
    }
    pub fn sqrt(e: Expr) -> Expr {
        Expr::Sqrt(Box::new(e))
    }
    pub fn abs(e: Expr) -> Expr {
        Expr::Abs(Box::new(e))
    }
    pub fn exp(e: Expr) -> Expr {
        Expr::Exp(Box::new(e))
    }
    pub fn ln(e: Expr) -> Expr {
        Expr::Ln(Box::new(e))
    }
    /// sgn(x)·|x|^e.
    pub fn spow(x: Expr, e: Expr) -> Expr {
        Expr::SignedPow(Box::new(x), Box::new(e))
    }
    pub fn sinc(e: Expr) -> Expr {
        Expr::Sinc(Box::new(e))
    }
    pub fn cosc(e: Expr) -> Expr {
        Expr::Cosc(Box::new(e))
    }
    pub fn slot_deriv(name: &str, comp: usize) -> Expr {
        Expr::SlotDeriv(name.into(), comp)
    }
}

macro_rules! expr_op {
    ($tr:ident, $f:ident, $v:ident) => {
        impl $tr for Expr {
            type Output = Expr;
            fn $f(self, o: Expr) -> Expr {
                Expr::$v(Box::new(self), Box::new(o))
            }
        }
    };
}
expr_op!(Add, add, Add);
expr_op!(Sub, sub, Sub);
expr_op!(Mul, mul, Mul);
expr_op!(Div, div, Div);
impl Neg for Expr {
    type Output = Expr;
    fn neg(self) -> Expr {
        Expr::Neg(Box::new(self))
    }
}

/// One instruction of a compiled surface: operands are earlier registers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Op {
    Const(u64),
    U,
    V,
    Comp(usize),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Neg(u32),
    Sin(u32),
    Cos(u32),
    Sqrt(u32),
    Abs(u32),
    Exp(u32),
    Ln(u32),
    SignedPow(u32, u32),
    Sinc(u32),
    Cosc(u32),
}

/// Most registers a compiled surface may use.
const MAX_REGISTERS: usize = 512;

/// A hierarchy's surface compiled to straight-line code with common
/// subexpressions shared between the three coordinates.
#[derive(Clone, Debug)]
pub struct CompiledSurface {
    ops: Vec<Op>,
    out: [u32; 3],
    /// First component index of each slot.
    pub comp_offset: Vec<usize>,
    /// Total scalar inputs: slot components, then the derivative inputs.
    pub n_comp: usize,
    /// (slot, component) of each derivative input; input `n_comp −
    /// derivs.len() + j` is d(slot component)/d(its parameter).
    pub derivs: Vec<(usize, usize)>,
}

impl CompiledSurface {
    /// Evaluates the canonical surface at (u, v) with slot components `s`.
    pub fn eval<S: Scalar>(&self, u: f64, v: f64, s: &[S]) -> [S; 3] {
        let mut regs = Vec::with_capacity(self.ops.len());
        self.eval_with(&mut regs, u, v, s)
    }

    /// As [`Self::eval`], reusing `regs` as scratch space.
    pub fn eval_with<S: Scalar>(&self, regs: &mut Vec<S>, u: f64, v: f64, s: &[S]) -> [S; 3] {
        regs.clear();
        for op in &self.ops {
            let r = |i: u32| regs[i as usize];
            let x = match *op {
                Op::Const(b) => S::cst(f64::from_bits(b)),
                Op::U => S::cst(u),
                Op::V => S::cst(v),
                Op::Comp(k) => s[k],
                Op::Add(a, b) => r(a) + r(b),
                Op::Sub(a, b) => r(a) - r(b),
                Op::Mul(a, b) => r(a) * r(b),
                Op::Div(a, b) => r(a) / r(b),
                Op::Neg(a) => -r(a),
                Op::Sin(a) => r(a).sin(),
                Op::Cos(a) => r(a).cos(),
                Op::Sqrt(a) => r(a).sqrt(),
                Op::Abs(a) => r(a).abs(),
                Op::Exp(a) => r(a).exp(),
                Op::Ln(a) => r(a).ln(),
                Op::SignedPow(a, b) => r(a).spow(r(b)),
                Op::Sinc(a) => r(a).sinc(),
                Op::Cosc(a) => r(a).cosc(),
            };
            regs.push(x);
        }
        self.out.map(|i| regs[i as usize])
    }
}

impl Hierarchy {
    /// Index of the slot called `name`.
    pub fn slot_index(&self, name: &str) -> Option<usize> {
        self.slots.iter().position(|s| s.name == name)
    }

    fn invalid(&self, reason: String) -> FitError {
        FitError::InvalidHierarchy {
            name: self.name.clone(),
            reason,
        }
    }

    /// Checks the description and compiles its surface.
    pub fn compile(&self) -> Result<CompiledSurface, FitError> {
        let mut comp_offset = Vec::new();
        let mut n_comp = 0;
        for s in &self.slots {
            if !(1..=2).contains(&s.dim) {
                return Err(self.invalid(format!("slot `{}` has dimension {}", s.name, s.dim)));
            }
            if matches!(s.global, GlobalForm::UnitCircle) != (s.dim == 2) {
                return Err(self.invalid(format!(
                    "slot `{}`: planar slots (and only they) take the unit-circle global form",
                    s.name
                )));
            }
            if s.initial_control_points < 4 {
                return Err(self.invalid(format!("slot `{}` needs ≥ 4 control points", s.name)));
            }
            if let Some([lo, hi]) = s.bounds {
                if !(lo <= hi) || (s.dim != 1) {
                    return Err(self.invalid(format!(
                        "slot `{}`: bounds need lo ≤ hi on a scalar slot, found [{lo}, {hi}]",
                        s.name
                    )));
                }
            }
            comp_offset.push(n_comp);
            n_comp += s.dim;
        }
        if n_comp > MAX_PARTIALS {
            return Err(self.invalid(format!(
                "{n_comp} slot components, at most {MAX_PARTIALS} are supported"
            )));
        }
        let mut names: Vec<&str> = self.slots.iter().map(|s| s.name.as_str()).collect();
        names.sort_unstable();
        if names.windows(2).any(|w| w[0] == w[1]) {
            return Err(self.invalid("two slots share a name".into()));
        }
        for c in &self.constraints {
            let name = match c {
                Constraint::EndValue { slot, .. }
                | Constraint::EndSlope { slot, .. }
                | Constraint::Positive { slot, .. } => slot,
            };
            if self.slot_index(name).is_none() {
                return Err(self.invalid(format!("constraint on unknown slot `{name}`")));
            }
        }
        let mut axes = self.principal_axes;
        axes.sort_unstable();
        if axes != [0, 1, 2] || !(self.major_length > 0.0) {
            return Err(self.invalid("principal_axes must be a permutation of 0, 1, 2".into()));
        }
        for r in &self.refinement {
            for name in std::iter::once(&r.slot).chain(&r.after) {
                if self.slot_index(name).is_none() {
                    return Err(self.invalid(format!("refinement names unknown slot `{name}`")));
                }
            }
        }
        let mut derivs = Vec::new();
        self.surface
            .iter()
            .for_each(|e| collect_derivs(self, e, &mut derivs));
        let n_slot = n_comp;
        n_comp += derivs.len();
        if n_comp > MAX_PARTIALS {
            return Err(self.invalid(format!(
                "{n_comp} slot components and slopes, at most {MAX_PARTIALS} are supported"
            )));
        }
        let mut ops = Vec::new();
        let mut seen = std::collections::HashMap::new();
        let mut out = [0u32; 3];
        let inputs = Inputs {
            offs: &comp_offset,
            derivs: &derivs,
            n_slot,
        };
        for (k, e) in self.surface.iter().enumerate() {
            out[k] = self.emit(e, &inputs, &mut ops, &mut seen)?;
        }
        if ops.len() > MAX_REGISTERS {
            return Err(self.invalid("surface expression too large".into()));
        }
        Ok(CompiledSurface {
            ops,
            out,
            comp_offset,
            n_comp,
            derivs,
        })
    }

    /// Whether slot `k` may become a curve in `m` (its refinement-tree
    /// parents are all curves already).
    pub fn may_refine(&self, k: usize, m: &crate::model::GenerativeModel) -> bool {
        let name = &self.slots[k].name;
        self.refinement
            .iter()
            .filter(|r| &r.slot == name)
            .flat_map(|r| &r.after)
            .all(|a| {
                self.slot_index(a)
                    .is_some_and(|i| matches!(m.slots[i], crate::model::SlotValue::Curve(_)))
            })
    }

    fn emit(
        &self,
        e: &Expr,
        inp: &Inputs,
        ops: &mut Vec<Op>,
        seen: &mut std::collections::HashMap<Op, u32>,
    ) -> Result<u32, FitError> {
        let op = match e {
            Expr::Const(x) => Op::Const(x.to_bits()),
            Expr::U => Op::U,
            Expr::V => Op::V,
            Expr::Slot(name, c) => {
                let i = self
                    .slot_index(name)
                    .ok_or_else(|| self.invalid(format!("surface uses unknown slot `{name}`")))?;
                if *c >= self.slots[i].dim {
                    return Err(self.invalid(format!("slot `{name}` has no component {c}")));
                }
                Op::Comp(inp.offs[i] + c)
            }
            Expr::SlotDeriv(name, c) => {
                let i = self
                    .slot_index(name)
                    .ok_or_else(|| self.invalid(format!("surface uses unknown slot `{name}`")))?;
                if *c >= self.slots[i].dim {
                    return Err(self.invalid(format!("slot `{name}` has no component {c}")));
                }
                let j = inp
                    .derivs
                    .iter()
                    .position(|&d| d == (i, *c))
                    .expect("collected");
                Op::Comp(inp.n_slot + j)
            }
            Expr::Neg(a) => Op::Neg(self.emit(a, inp, ops, seen)?),
            Expr::Sin(a) => Op::Sin(self.emit(a, inp, ops, seen)?),
            Expr::Cos(a) => Op::Cos(self.emit(a, inp, ops, seen)?),
            Expr::Sqrt(a) => Op::Sqrt(self.emit(a, inp, ops, seen)?),
            Expr::Abs(a) => Op::Abs(self.emit(a, inp, ops, seen)?),
            Expr::Exp(a) => Op::Exp(self.emit(a, inp, ops, seen)?),
            Expr::Ln(a) => Op::Ln(self.emit(a, inp, ops, seen)?),
            Expr::Sinc(a) => Op::Sinc(self.emit(a, inp, ops, seen)?),
            Expr::Cosc(a) => Op::Cosc(self.emit(a, inp, ops, seen)?),
            Expr::SignedPow(a, b) => {
                let (x, y) = (self.emit(a, inp, ops, seen)?, self.emit(b, inp, ops, seen)?);
                Op::SignedPow(x, y)
            }
            Expr::Add(a, b) | Expr::Sub(a, b) | Expr::Mul(a, b) | Expr::Div(a, b) => {
                let (x, y) = (self.emit(a, inp, ops, seen)?, self.emit(b, inp, ops, seen)?);
                match e {
                    Expr::Add(..) => Op::Add(x, y),
                    Expr::Sub(..) => Op::Sub(x, y),
                    Expr::Mul(..) => Op::Mul(x, y),
                    _ => Op::Div(x, y),
                }
            }
        };
        // Common subexpressions get one register.
        Ok(*seen.entry(op).or_insert_with(|| {
            ops.push(op);
            (ops.len() - 1) as u32
        }))
    }
}

/// Where the inputs of a compiled surface live.
struct Inputs<'a> {
    offs: &'a [usize],
    derivs: &'a [(usize, usize)],
    n_slot: usize,
}

/// The (slot, component) pairs whose derivative `e` uses, in first-use order.
fn collect_derivs(h: &Hierarchy, e: &Expr, out: &mut Vec<(usize, usize)>) {
    match e {
        Expr::SlotDeriv(name, c) => {
            if let Some(i) = h.slot_index(name) {
                if !out.contains(&(i, *c)) {
                    out.push((i, *c));
                }
            }
        }
        Expr::Add(a, b) | Expr::Sub(a, b) | Expr::Mul(a, b) | Expr::Div(a, b) => {
            collect_derivs(h, a, out);
            collect_derivs(h, b, out);
        }
        Expr::SignedPow(a, b) => {
            collect_derivs(h, a, out);
            collect_derivs(h, b, out);
        }
        Expr::Neg(a)
        | Expr::Sin(a)
        | Expr::Cos(a)
        | Expr::Sqrt(a)
        | Expr::Abs(a)
        | Expr::Exp(a)
        | Expr::Ln(a)
        | Expr::Sinc(a)
        | Expr::Cosc(a) => collect_derivs(h, a, out),
        _ => {}
    }
}

pub mod blend;
pub mod superquadric;

/// Every sign flip of the canonical axes: the symmetry group of a root
/// that is mirror-symmetric in all three canonical planes (an ellipsoid, a
/// straight circular cylinder), for [`Hierarchy::symmetries`].
pub fn every_axis_flip() -> Vec<[i8; 3]> {
    vec![
        [-1, 1, 1],
        [1, -1, 1],
        [1, 1, -1],
        [-1, -1, 1],
        [-1, 1, -1],
        [1, -1, -1],
        [-1, -1, -1],
    ]
}

/// The built-in hierarchies.
pub mod builtin {
    use super::ops::*;
    use super::*;
    use std::f64::consts::PI;

    /// Every built-in hierarchy, by name.
    pub fn all() -> Vec<Hierarchy> {
        // The ones shipped as files first (spoon and banana among them, so
        // by name they come from their files); Rust-only ones after.
        let mut v = crate::hierarchy_file::builtin_hierarchies();
        let rust = [
            spoon(),
            banana(),
            super::superquadric::superquadric(),
            super::blend::blend(),
        ];
        for h in rust {
            if !v.iter().any(|x| x.name == h.name) {
                v.push(h);
            }
        }
        v
    }

    /// Looks a built-in hierarchy up by name; the error lists the known ones.
    pub fn by_name(name: &str) -> Result<Hierarchy, FitError> {
        all()
            .into_iter()
            .find(|h| h.name == name)
            .ok_or_else(|| FitError::UnknownHierarchy {
                name: name.into(),
                known: all()
                    .iter()
                    .map(|h| h.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// A refinable scalar slot along v that starts its curve with four
    /// control points (the common case; the other built-ins reuse it).
    pub(crate) fn scalar_slot(name: &str, doc: &str, global: GlobalForm) -> SlotSpec {
        SlotSpec {
            name: name.into(),
            doc: doc.into(),
            param: Param::V,
            dim: 1,
            closed: false,
            global,
            refinable: true,
            initial_control_points: 4,
            bounds: None,
        }
    }

    /// Snyder's spoon (paper §4): arcs through (−s, 0), (0, d), (s, 0) swept
    /// along x and lifted by the bend b:
    /// spoon(u, v) = (2v − 1, −s(v)·cos πu, b(v) + d(v)·sin πu).
    /// The root is a half-cylinder with global width and depth, no bend.
    pub fn spoon() -> Hierarchy {
        let s = || slot("width", 0);
        let d = || slot("depth", 0);
        let b = || slot("bend", 0);
        Hierarchy {
            name: "spoon".into(),
            description: "Snyder's spoon: a half-elliptic arc of width s(v) and depth d(v) swept along the handle and lifted by the bend b(v)".into(),
            slots: vec![
                scalar_slot(
                    "width",
                    "half-width of the arc along the length",
                    GlobalForm::Free(GlobalInit::Spread { axes: vec![1], factor: 2f64.sqrt() }),
                ),
                scalar_slot(
                    "depth",
                    "depth of the arc along the length",
                    GlobalForm::Free(GlobalInit::Spread { axes: vec![2], factor: 3.2 }),
                ),
                scalar_slot("bend", "height of the arcs' rim along the length", GlobalForm::Fixed(0.0)),
            ],
            surface: [
                c(2.0) * v() - c(1.0),
                -(s() * cos(c(PI) * u())),
                b() + d() * sin(c(PI) * u()),
            ],
            closed_u: false,
            closed_v: false,
            principal_axes: [0, 1, 2],
            major_length: 2.0,
            try_every_axis: false,
            // The root is symmetric in the length and the width.
            symmetries: vec![[-1, 1, 1], [1, -1, 1], [-1, -1, 1]],
            constraints: vec![
                Constraint::EndValue { slot: "width".into(), at: End::Both, value: 0.0 },
                Constraint::EndValue { slot: "depth".into(), at: End::Both, value: 0.0 },
                Constraint::Positive { slot: "width".into(), min: 0.0, weight: 100.0 },
            ],
            refinement: vec![],
        }
    }

    /// Snyder's rotating generalized cylinder, the "banana" (paper §4):
    /// banana(u, v) = yrot(R(v)) · (S(v)·Cx(u), S(v)·Cy(u), 2v − 1).
    /// The root is a unit circular cylinder (global scale, no rotation).
    pub fn banana() -> Hierarchy {
        let r = || slot("rotation", 0);
        let px = || slot("scale", 0) * slot("cross_section", 0);
        let py = || slot("scale", 0) * slot("cross_section", 1);
        let z = || c(2.0) * v() - c(1.0);
        Hierarchy {
            name: "banana".into(),
            description: "rotating generalized cylinder: cross-section C(u) scaled by S(v) along the axis and rotated about y by R(v); surfaces of revolution are a case of it".into(),
            slots: vec![
                scalar_slot("rotation", "rotation angle about y along the axis (radians)", GlobalForm::Fixed(0.0)),
                scalar_slot(
                    "scale",
                    "scale of the cross-section along the axis",
                    GlobalForm::Free(GlobalInit::Spread { axes: vec![0, 1], factor: 2f64.sqrt() }),
                ),
                SlotSpec {
                    name: "cross_section".into(),
                    doc: "closed planar cross-section".into(),
                    param: Param::U,
                    dim: 2,
                    closed: true,
                    global: GlobalForm::UnitCircle,
                    refinable: true,
                    initial_control_points: 8,
                    bounds: None,
                },
            ],
            surface: [
                cos(r()) * px() + sin(r()) * z(),
                py(),
                -(sin(r()) * px()) + cos(r()) * z(),
            ],
            closed_u: true,
            closed_v: false,
            principal_axes: [2, 0, 1],
            major_length: 2.0,
            try_every_axis: true,
            symmetries: every_axis_flip(),
            constraints: vec![Constraint::Positive { slot: "scale".into(), min: 0.0, weight: 100.0 }],
            refinement: vec![],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_compile_and_roundtrip() {
        for h in builtin::all() {
            h.compile().unwrap();
            let s = serde_json::to_string(&h).unwrap();
            let back: Hierarchy = serde_json::from_str(&s).unwrap();
            assert_eq!(back, h);
        }
    }

    #[test]
    fn unknown_hierarchy_lists_known() {
        let e = builtin::by_name("teapot").unwrap_err().to_string();
        assert!(e.contains("spoon") && e.contains("banana"), "{e}");
    }
}
