//! The operators of a hierarchy file and their translation to [`Expr`].
//!
//! A surface is built as three optional coordinate expressions (`None` is a
//! coordinate that is identically 0), so operators never emit `0 + e` or
//! `0 · e` and a file can reproduce a hand-written hierarchy exactly.

use serde::Deserialize;
use toml::Spanned;

use super::{names, Locator, ParamDecl};
use crate::error::FitError;
use crate::hierarchy::ops::{abs, c, cos, sin, slot, slot_deriv, spow, sqrt, u, v};
use crate::hierarchy::{Expr, SlotSpec};

use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(crate) enum AxisName {
    X,
    Y,
    Z,
}

impl AxisName {
    pub(crate) fn index(self) -> usize {
        self as usize
    }
}

/// A number or the name of a scalar parameter.
type Operand = Spanned<toml::Value>;

#[derive(Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum SectionOp {
    /// (−w·cos πu, d·sin πu): through (−w, 0), (0, d), (w, 0); open.
    Arc(Arc),
    /// (a·cos 2πu, b·sin 2πu); closed.
    Ellipse(Ellipse),
    /// The rectangle [−w, w] × [−h, h] traced once; closed.
    Rectangle(Rectangle),
    /// (a·cos^e 2πu, b·sin^e 2πu) with signed powers: a superellipse,
    /// squarer for e < 1 (the superquadrics' cross-section); closed.
    Superellipse(Superellipse),
    /// A closed planar parameter C(u).
    Spline(SplineSec),
    /// by · section.
    Scale(ScaleSec),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Arc {
    half_width: Operand,
    depth: Operand,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Ellipse {
    a: Operand,
    b: Operand,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Superellipse {
    a: Operand,
    b: Operand,
    exponent: Operand,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Rectangle {
    half_width: Operand,
    half_height: Operand,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SplineSec {
    curve: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ScaleSec {
    by: Operand,
    section: Box<Spanned<SectionOp>>,
}

#[derive(Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum SurfaceOp {
    Sweep(Sweep),
    Place(Place),
    Rotate(Rotate),
    Translate(Translate),
    Scale(ScaleSurf),
    Blend(Blend),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Sweep {
    axis: AxisName,
    /// Length of the sweep (v = 0 … 1 maps to −length/2 … length/2).
    #[serde(default)]
    length: Option<f64>,
    #[serde(default)]
    section: Option<Box<Spanned<SectionOp>>>,
    #[serde(default)]
    of: Option<Box<Spanned<SurfaceOp>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Place {
    normal: AxisName,
    section: Box<Spanned<SectionOp>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Perpendicular {
    /// The scalar parameter whose curve the rotated planes stay normal to.
    curve: Spanned<String>,
    /// The axis the curve runs along and the axis it displaces toward.
    along: AxisName,
    toward: AxisName,
    /// d(along)/d(parameter): 2 for a sweep of length 2.
    #[serde(default)]
    run: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Rotate {
    axis: AxisName,
    #[serde(default)]
    by: Option<Operand>,
    #[serde(default)]
    perpendicular_to: Option<Spanned<Perpendicular>>,
    of: Box<Spanned<SurfaceOp>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Translate {
    axis: AxisName,
    by: Operand,
    of: Box<Spanned<SurfaceOp>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ScaleSurf {
    by: Operand,
    axes: Vec<AxisName>,
    of: Box<Spanned<SurfaceOp>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Blend {
    weight: Operand,
    a: Box<Spanned<SurfaceOp>>,
    b: Box<Spanned<SurfaceOp>>,
}

/// A built surface: coordinates (None ≡ 0) and whether it closes in u.
pub(crate) struct Built {
    pub point: [Option<Expr>; 3],
    pub closed_u: bool,
}

struct Section {
    a: Expr,
    b: Expr,
    closed: bool,
}

pub(crate) struct Builder<'a> {
    loc: &'a Locator<'a>,
    slots: &'a [SlotSpec],
    /// Which declared parameters the surface uses.
    pub used: Vec<bool>,
}

fn mul(a: Expr, b: Option<Expr>) -> Option<Expr> {
    b.map(|b| a * b)
}

fn add(a: Option<Expr>, b: Option<Expr>) -> Option<Expr> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a + b),
        (a, None) => a,
        (None, b) => b,
    }
}

/// The two axes after `a` in cyclic order (a right-handed pair).
fn plane(a: usize) -> (usize, usize) {
    ((a + 1) % 3, (a + 2) % 3)
}

impl<'a> Builder<'a> {
    pub(crate) fn new(
        loc: &'a Locator<'a>,
        params: &'a [ParamDecl],
        slots: &'a [SlotSpec],
    ) -> Self {
        Builder {
            loc,
            slots,
            used: vec![false; params.len()],
        }
    }

    fn param(&mut self, name: &Spanned<String>, key: &str, dim: usize) -> Result<usize, FitError> {
        let n = name.get_ref();
        let i = self
            .slots
            .iter()
            .position(|s| &s.name == n)
            .ok_or_else(|| {
                self.loc.error(
                    name.span(),
                    key,
                    format!("unknown parameter `{n}`; declared: {}", names(self.slots)),
                )
            })?;
        if self.slots[i].dim != dim {
            return Err(self.loc.error(
                name.span(),
                key,
                format!(
                    "`{n}` is {}, a {} parameter is needed here",
                    if self.slots[i].dim == 2 {
                        "planar"
                    } else {
                        "scalar"
                    },
                    if dim == 2 { "planar" } else { "scalar" }
                ),
            ));
        }
        self.used[i] = true;
        Ok(i)
    }

    fn operand(&mut self, o: &Operand, key: &str) -> Result<Expr, FitError> {
        match o.get_ref() {
            toml::Value::String(s) => {
                let name = Spanned::new(o.span(), s.clone());
                let i = self.param(&name, key, 1)?;
                Ok(slot(&self.slots[i].name, 0))
            }
            toml::Value::Float(x) if x.is_finite() => Ok(c(*x)),
            toml::Value::Integer(i) => Ok(c(*i as f64)),
            _ => Err(self.loc.error(
                o.span(),
                key,
                "expected a parameter name or a finite number",
            )),
        }
    }

    fn section(&mut self, s: &Spanned<SectionOp>, key: &str) -> Result<Section, FitError> {
        let turn = || c(2.0 * PI) * u();
        Ok(match s.get_ref() {
            SectionOp::Arc(a) => {
                let key = format!("{key}.arc");
                let w = self.operand(&a.half_width, &format!("{key}.half_width"))?;
                let d = self.operand(&a.depth, &format!("{key}.depth"))?;
                Section {
                    a: -(w * cos(c(PI) * u())),
                    b: d * sin(c(PI) * u()),
                    closed: false,
                }
            }
            SectionOp::Ellipse(e) => {
                let key = format!("{key}.ellipse");
                let a = self.operand(&e.a, &format!("{key}.a"))?;
                let b = self.operand(&e.b, &format!("{key}.b"))?;
                Section {
                    a: a * cos(turn()),
                    b: b * sin(turn()),
                    closed: true,
                }
            }
            SectionOp::Superellipse(e) => {
                let key = format!("{key}.superellipse");
                let a = self.operand(&e.a, &format!("{key}.a"))?;
                let b = self.operand(&e.b, &format!("{key}.b"))?;
                let x = self.operand(&e.exponent, &format!("{key}.exponent"))?;
                Section {
                    a: a * spow(cos(turn()), x.clone()),
                    b: b * spow(sin(turn()), x),
                    closed: true,
                }
            }
            SectionOp::Rectangle(r) => {
                let key = format!("{key}.rectangle");
                let w = self.operand(&r.half_width, &format!("{key}.half_width"))?;
                let h = self.operand(&r.half_height, &format!("{key}.half_height"))?;
                // clamp(√2·cos 2πu, −1, 1) = (|x + 1| − |x − 1|)/2 traces the
                // square's sides with corners at u = 1/8, 3/8, ...
                let clamp = |x: Expr| c(0.5) * (abs(x.clone() + c(1.0)) - abs(x - c(1.0)));
                let r2 = std::f64::consts::SQRT_2;
                Section {
                    a: w * clamp(c(r2) * cos(turn())),
                    b: h * clamp(c(r2) * sin(turn())),
                    closed: true,
                }
            }
            SectionOp::Spline(sp) => {
                let i = self.param(&sp.curve, &format!("{key}.spline.curve"), 2)?;
                if !self.slots[i].closed || self.slots[i].param != crate::hierarchy::Param::U {
                    return Err(self.loc.error(
                        sp.curve.span(),
                        &format!("{key}.spline.curve"),
                        "a cross-section curve must be closed and run along u",
                    ));
                }
                let n = &self.slots[i].name;
                Section {
                    a: slot(n, 0),
                    b: slot(n, 1),
                    closed: true,
                }
            }
            SectionOp::Scale(sc) => {
                let key = format!("{key}.scale");
                let by = self.operand(&sc.by, &format!("{key}.by"))?;
                let s = self.section(&sc.section, &format!("{key}.section"))?;
                Section {
                    a: by.clone() * s.a,
                    b: by * s.b,
                    closed: s.closed,
                }
            }
        })
    }

    fn place(
        &mut self,
        normal: usize,
        s: &Spanned<SectionOp>,
        key: &str,
    ) -> Result<Built, FitError> {
        let sec = self.section(s, key)?;
        let (i, j) = plane(normal);
        let mut point = [None, None, None];
        point[i] = Some(sec.a);
        point[j] = Some(sec.b);
        Ok(Built {
            point,
            closed_u: sec.closed,
        })
    }

    pub(crate) fn surface(&mut self, s: &Spanned<SurfaceOp>, key: &str) -> Result<Built, FitError> {
        let err = |loc: &Locator, r: &str, k: &str| loc.error(s.span(), k, r);
        match s.get_ref() {
            SurfaceOp::Sweep(sw) => {
                let key = format!("{key}.sweep");
                let a = sw.axis.index();
                let mut b = match (&sw.section, &sw.of) {
                    (Some(sec), None) => self.place(a, sec, &format!("{key}.section"))?,
                    (None, Some(of)) => self.surface(of, &format!("{key}.of"))?,
                    _ => {
                        return Err(err(
                            self.loc,
                            "a sweep takes exactly one of `section` and `of`",
                            &key,
                        ))
                    }
                };
                let len = sw.length.unwrap_or(2.0);
                if !(len > 0.0 && len.is_finite()) {
                    return Err(err(self.loc, "`length` must be > 0", &key));
                }
                let along = if len == 2.0 {
                    c(2.0) * v() - c(1.0)
                } else {
                    c(len) * v() - c(0.5 * len)
                };
                b.point[a] = add(b.point[a].take(), Some(along));
                Ok(b)
            }
            SurfaceOp::Place(p) => self.place(
                p.normal.index(),
                &p.section,
                &format!("{key}.place.section"),
            ),
            SurfaceOp::Rotate(r) => {
                let key = format!("{key}.rotate");
                let a = r.axis.index();
                let mut b = self.surface(&r.of, &format!("{key}.of"))?;
                match (&r.by, &r.perpendicular_to) {
                    (Some(by), None) => {
                        let t = self.operand(by, &format!("{key}.by"))?;
                        // Right-handed rotation about axis a in the plane (i, j).
                        let (i, j) = plane(a);
                        let (pi, pj) = (b.point[i].take(), b.point[j].take());
                        b.point[j] = add(
                            mul(cos(t.clone()), pj.clone()),
                            mul(sin(t.clone()), pi.clone()),
                        );
                        b.point[i] = add(mul(sin(t.clone()), pj).map(|e| -e), mul(cos(t), pi));
                    }
                    (None, Some(pp)) => {
                        let k = format!("{key}.perpendicular_to");
                        let p = pp.get_ref();
                        let (al, to) = (p.along.index(), p.toward.index());
                        let (i, j) = plane(a);
                        if !((al, to) == (i, j) || (al, to) == (j, i)) {
                            return Err(self.loc.error(
                                pp.span(),
                                &k,
                                "`along` and `toward` must be the two axes other than `axis`",
                            ));
                        }
                        let run = p.run.unwrap_or(2.0);
                        if !(run.is_finite() && run != 0.0) {
                            return Err(self.loc.error(
                                pp.span(),
                                &k,
                                "`run` must be finite and non-zero",
                            ));
                        }
                        let n = self.param(&p.curve, &format!("{k}.curve"), 1)?;
                        let name = self.slots[n].name.clone();
                        // tan θ = slope of the curve; (cos θ, sin θ) turns the
                        // `along` axis onto the curve's tangent (ladle, §4).
                        let t = slot_deriv(&name, 0) / c(run);
                        let w = sqrt(c(1.0) + t.clone() * t.clone());
                        let (cs, sn) = (c(1.0) / w.clone(), t / w);
                        let (pa, pt) = (b.point[al].take(), b.point[to].take());
                        b.point[al] = add(
                            mul(cs.clone(), pa.clone()),
                            mul(sn.clone(), pt.clone()).map(|e| -e),
                        );
                        b.point[to] = add(mul(sn, pa), mul(cs, pt));
                    }
                    _ => {
                        return Err(err(
                            self.loc,
                            "a rotation takes exactly one of `by` and `perpendicular_to`",
                            &key,
                        ))
                    }
                }
                Ok(b)
            }
            SurfaceOp::Translate(t) => {
                let key = format!("{key}.translate");
                let by = self.operand(&t.by, &format!("{key}.by"))?;
                let mut b = self.surface(&t.of, &format!("{key}.of"))?;
                let a = t.axis.index();
                b.point[a] = add(Some(by), b.point[a].take());
                Ok(b)
            }
            SurfaceOp::Scale(sc) => {
                let key = format!("{key}.scale");
                if sc.axes.is_empty() {
                    return Err(err(self.loc, "`axes` names at least one axis", &key));
                }
                let by = self.operand(&sc.by, &format!("{key}.by"))?;
                let mut b = self.surface(&sc.of, &format!("{key}.of"))?;
                let mut axes: Vec<usize> = sc.axes.iter().map(|a| a.index()).collect();
                axes.sort_unstable();
                axes.dedup();
                for a in axes {
                    b.point[a] = mul(by.clone(), b.point[a].take());
                }
                Ok(b)
            }
            SurfaceOp::Blend(bl) => {
                let key = format!("{key}.blend");
                let w = self.operand(&bl.weight, &format!("{key}.weight"))?;
                let a = self.surface(&bl.a, &format!("{key}.a"))?;
                let b = self.surface(&bl.b, &format!("{key}.b"))?;
                if a.closed_u != b.closed_u {
                    return Err(err(
                        self.loc,
                        "a blend needs two surfaces that are both closed or both open in u",
                        &key,
                    ));
                }
                let mut point = [None, None, None];
                for (k, (pa, pb)) in a.point.into_iter().zip(b.point).enumerate() {
                    point[k] = add(mul(w.clone(), pa), mul(c(1.0) - w.clone(), pb));
                }
                Ok(Built {
                    point,
                    closed_u: a.closed_u,
                })
            }
        }
    }
}
