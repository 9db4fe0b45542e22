//! Hierarchies written as files: a declarative TOML format
//! (`format = "genscan-hierarchy"`, `version = 1`) that composes surface
//! operators, names every parameter with its root value and constraints,
//! and gives the tree of refinements. It compiles to a plain
//! [`Hierarchy`], so the engine never knows where a hierarchy came from.
//!
//! ```toml
//! format = "genscan-hierarchy"
//! version = 1
//! name = "spoon"
//!
//! [frame]
//! principal_axes = ["x", "y", "z"]   # canonical axes of the data's major, middle, minor axes
//!
//! [[parameter]]
//! name = "width"
//! root = { spread = { axes = ["y"], factor = 1.4142135623730951 } }
//! constraints = [{ end_value = 0.0, at = "both" }, { positive = 0.0, weight = 100.0 }]
//!
//! [[parameter]]
//! name = "depth"
//! root = { spread = { axes = ["z"], factor = 3.2 } }
//!
//! [[parameter]]
//! name = "bend"
//! root = { fixed = 0.0 }
//! after = ["width"]        # bend becomes a curve only once width is one
//!
//! [surface.translate]
//! axis = "z"
//! by = "bend"
//! of.sweep = { axis = "x", section.arc = { half_width = "width", depth = "depth" } }
//! ```
//!
//! Operators (each a table with one key, the operator's name):
//! - sections, planar curves of u: `arc { half_width, depth }` (open, through
//!   (−w, 0), (0, d), (w, 0)), `ellipse { a, b }`, `superellipse { a, b,
//!   exponent }` (signed powers of cos and sin), `rectangle { half_width,
//!   half_height }`, `spline { curve }` (a closed planar parameter), `scale { by, section }`;
//! - surfaces: `sweep { axis, section | of }` (the section in the plane normal
//!   to `axis`, moved along it to 2v − 1), `place { normal, section }`,
//!   `rotate { axis, by | perpendicular_to = { curve, along, toward, run }, of }`,
//!   `translate { axis, by, of }`, `scale { by, axes, of }`,
//!   `blend { weight, a, b }` = weight·a + (1 − weight)·b.
//!
//! Operands (`by`, `half_width`, ...) name a scalar parameter or are numbers.
//!
//! Every error names the file, the line and column, and the key.
//!
//! ```
//! let h = genscan_fit::Hierarchy::load("ladle").unwrap();
//! assert_eq!(h.slots.len(), 3);
//! ```

mod ops;

use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use crate::composite::CompositeHierarchy;
use crate::error::FitError;
use crate::hierarchy::{
    builtin, Constraint, End, GlobalForm, GlobalInit, Hierarchy, Param, Refinement, SlotSpec,
};

/// The `format` field of every hierarchy file.
pub const HIERARCHY_FORMAT: &str = "genscan-hierarchy";
/// The newest hierarchy file version this build reads.
pub const HIERARCHY_VERSION: u32 = 1;

/// The built-in hierarchies shipped as files (name, TOML text).
pub const BUILTIN_FILES: &[(&str, &str)] = &[
    ("spoon.toml", include_str!("../../hierarchies/spoon.toml")),
    ("banana.toml", include_str!("../../hierarchies/banana.toml")),
    ("ladle.toml", include_str!("../../hierarchies/ladle.toml")),
    (
        "cup_handle.toml",
        include_str!("../../hierarchies/cup_handle.toml"),
    ),
];

/// The built-in composite hierarchies shipped as files.
pub const BUILTIN_COMPOSITE_FILES: &[(&str, &str)] =
    &[("cup.toml", include_str!("../../hierarchies/cup.toml"))];

/// Every built-in composite hierarchy, parsed.
pub fn builtin_composites() -> Vec<CompositeHierarchy> {
    BUILTIN_COMPOSITE_FILES
        .iter()
        .map(|(f, text)| {
            parse_composite(text, f, None).expect("built-in composite files are valid (tested)")
        })
        .collect()
}

/// Whether a hierarchy file's text describes a composite (`[[part]]`).
pub fn is_composite(text: &str) -> bool {
    toml::from_str::<toml::Table>(text).is_ok_and(|t| t.contains_key("part"))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CompositeDoc {
    format: Spanned<String>,
    version: Spanned<u32>,
    name: Spanned<String>,
    #[serde(default)]
    description: String,
    part: Vec<PartDecl>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PartDecl {
    name: Spanned<String>,
    /// A built-in hierarchy name or a hierarchy file (relative to this one).
    hierarchy: Spanned<String>,
    #[serde(default)]
    trim: Option<Spanned<f64>>,
    #[serde(default)]
    initial_node: Option<Vec<Spanned<String>>>,
}

/// Parses a composite hierarchy file; part files are found relative to `dir`.
pub fn parse_composite(
    text: &str,
    file: &str,
    dir: Option<&Path>,
) -> Result<CompositeHierarchy, FitError> {
    let loc = Locator { text, file };
    let doc: CompositeDoc = toml::from_str(text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let key: String = text
            .get(span.clone())
            .and_then(|s| s.lines().next())
            .unwrap_or("(document)")
            .trim()
            .chars()
            .take(40)
            .collect();
        loc.error(span, &key, e.message())
    })?;
    if doc.format.get_ref() != HIERARCHY_FORMAT {
        return Err(loc.error(
            doc.format.span(),
            "format",
            format!("expected \"{HIERARCHY_FORMAT}\""),
        ));
    }
    if *doc.version.get_ref() == 0 || *doc.version.get_ref() > HIERARCHY_VERSION {
        return Err(loc.error(doc.version.span(), "version", "unsupported version"));
    }
    if doc.part.is_empty() {
        return Err(loc.error(
            doc.name.span(),
            "part",
            "a composite needs at least one part",
        ));
    }
    let mut parts = Vec::new();
    for (i, p) in doc.part.iter().enumerate() {
        let key = format!("part.{}", p.name.get_ref());
        if doc.part[..i]
            .iter()
            .any(|q| q.name.get_ref() == p.name.get_ref())
        {
            return Err(loc.error(p.name.span(), &key, "two parts share this name"));
        }
        let spec = p.hierarchy.get_ref();
        let resolved = match dir {
            Some(d) if spec.ends_with(".toml") || spec.ends_with(".json") => {
                d.join(spec).display().to_string()
            }
            _ => spec.clone(),
        };
        if is_composite_path(&resolved) {
            return Err(loc.error(
                p.hierarchy.span(),
                &format!("{key}.hierarchy"),
                "a part is a single hierarchy, not a composite",
            ));
        }
        let hierarchy = Hierarchy::load(&resolved).map_err(|e| {
            loc.error(
                p.hierarchy.span(),
                &format!("{key}.hierarchy"),
                e.to_string(),
            )
        })?;
        let trim = match &p.trim {
            Some(t) if !(*t.get_ref() >= 0.0 && *t.get_ref() < 0.9) => {
                return Err(loc.error(t.span(), &format!("{key}.trim"), "must be in [0, 0.9)"))
            }
            Some(t) => *t.get_ref(),
            None => 0.2,
        };
        if let Some(bad) = p
            .initial_node
            .iter()
            .flatten()
            .find(|n| hierarchy.slot_index(n.get_ref()).is_none())
        {
            return Err(loc.error(
                bad.span(),
                &format!("{key}.initial_node"),
                format!(
                    "`{}` is not a parameter of `{}`; it has: {}",
                    bad.get_ref(),
                    hierarchy.name,
                    names(&hierarchy.slots)
                ),
            ));
        }
        let initial_node = p
            .initial_node
            .as_ref()
            .map(|v| v.iter().map(|n| n.get_ref().clone()).collect());
        parts.push(crate::composite::PartSpec {
            name: p.name.get_ref().clone(),
            hierarchy,
            trim,
            initial_node,
        });
    }
    Ok(CompositeHierarchy {
        name: doc.name.get_ref().trim().to_string(),
        description: doc.description.clone(),
        parts,
    })
}

fn is_composite_path(spec: &str) -> bool {
    let p = Path::new(spec);
    p.is_file() && std::fs::read_to_string(p).is_ok_and(|t| is_composite(&t))
}

impl CompositeHierarchy {
    /// A composite by built-in name (e.g. `cup`) or from a file.
    pub fn load(name_or_path: &str) -> Result<CompositeHierarchy, FitError> {
        let path = Path::new(name_or_path);
        if name_or_path.ends_with(".toml") || path.is_file() {
            let text = std::fs::read_to_string(path).map_err(|source| FitError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            return parse_composite(&text, &path.display().to_string(), path.parent());
        }
        builtin_composites()
            .into_iter()
            .find(|c| c.name == name_or_path)
            .ok_or_else(|| FitError::UnknownHierarchy {
                name: name_or_path.into(),
                known: builtin_composites()
                    .iter()
                    .map(|c| c.name.clone())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// Whether `name_or_path` names a composite (built-in or file).
    pub fn is_composite(name_or_path: &str) -> bool {
        BUILTIN_COMPOSITE_FILES
            .iter()
            .any(|(f, _)| f.trim_end_matches(".toml") == name_or_path)
            || is_composite_path(name_or_path)
    }
}

/// Every built-in hierarchy written as a file, parsed.
pub fn builtin_hierarchies() -> Vec<Hierarchy> {
    BUILTIN_FILES
        .iter()
        .map(|(f, text)| parse(text, f).expect("built-in hierarchy files are valid (tested)"))
        .collect()
}

/// The shipped file (under fit/hierarchies/) of a built-in hierarchy.
pub fn builtin_file(name: &str) -> Option<&'static str> {
    BUILTIN_FILES
        .iter()
        .map(|(f, _)| *f)
        .find(|f| f.trim_end_matches(".toml") == name)
}

impl Hierarchy {
    /// A hierarchy by built-in name or from a file: a path ending in
    /// `.json` is a serialised [`Hierarchy`]; one ending in `.toml`, or any
    /// other existing file, a hierarchy file.
    pub fn load(name_or_path: &str) -> Result<Hierarchy, FitError> {
        let path = Path::new(name_or_path);
        if name_or_path.ends_with(".json") {
            let text = std::fs::read_to_string(path).map_err(|source| FitError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            let h: Hierarchy = serde_json::from_str(&text).map_err(|e| FitError::ModelFile {
                path: path.to_path_buf(),
                reason: format!("not a hierarchy (JSON): {e}"),
            })?;
            h.compile()?;
            Ok(h)
        } else if name_or_path.ends_with(".toml") || path.is_file() {
            read(path)
        } else {
            builtin::by_name(name_or_path)
        }
    }
}

/// Reads and compiles one hierarchy file.
pub fn read(path: &Path) -> Result<Hierarchy, FitError> {
    let text = std::fs::read_to_string(path).map_err(|source| FitError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text, &path.display().to_string())
}

/// Parses and compiles a hierarchy file's text; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Hierarchy, FitError> {
    let loc = Locator { text, file };
    let doc: FileDoc = toml::from_str(text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let key = text
            .get(span.clone())
            .and_then(|s| s.lines().next())
            .unwrap_or("")
            .trim()
            .chars()
            .take(40)
            .collect::<String>();
        loc.error(
            span,
            if key.is_empty() { "(document)" } else { &key },
            e.message(),
        )
    })?;
    compile(&doc, &loc)
}

/// Turns byte spans into located errors.
pub(crate) struct Locator<'a> {
    text: &'a str,
    file: &'a str,
}

impl Locator<'_> {
    pub(crate) fn error(
        &self,
        span: std::ops::Range<usize>,
        key: &str,
        reason: impl Into<String>,
    ) -> FitError {
        let at = span.start.min(self.text.len());
        let before = &self.text[..at];
        let line = before.matches('\n').count() + 1;
        let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        FitError::HierarchyFile {
            file: self.file.into(),
            line,
            column,
            key: key.into(),
            reason: reason.into(),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDoc {
    format: Spanned<String>,
    version: Spanned<u32>,
    name: Spanned<String>,
    #[serde(default)]
    description: String,
    frame: Frame,
    #[serde(default)]
    parameter: Vec<ParamDecl>,
    surface: Spanned<ops::SurfaceOp>,
}

fn two() -> f64 {
    2.0
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Frame {
    /// Canonical axes of the data's major, middle and minor principal axes.
    principal_axes: Spanned<[ops::AxisName; 3]>,
    /// The root's canonical extent along its major axis.
    #[serde(default = "two")]
    major_length: f64,
    #[serde(default)]
    try_every_axis: bool,
    /// Sign flips of the axes that leave the root unchanged.
    #[serde(default)]
    symmetries: Vec<[i8; 3]>,
}

#[derive(Clone, Copy, Deserialize, Default, PartialEq)]
#[serde(rename_all = "snake_case")]
enum Kind {
    #[default]
    Scalar,
    Planar,
}

/// The largest root value a hierarchy file may give: models are fitted at
/// unit size (the data's major axis spans [−1, 1]), so anything near this is
/// a typing error, and far larger values overflow the error of fit.
const MAX_ROOT_VALUE: f64 = 1e6;
/// The largest `spread` factor (a multiple of the data's RMS spread).
const MAX_SPREAD_FACTOR: f64 = 1e3;

#[derive(Deserialize)]
#[serde(rename_all = "snake_case")]
enum Root {
    /// Held at this value until the parameter becomes a curve.
    Fixed(f64),
    /// A free global starting at this value.
    Value(f64),
    /// A free global starting at `factor` × the data's RMS spread along `axes`.
    Spread {
        axes: Vec<ops::AxisName>,
        factor: f64,
    },
    /// The unit circle, for planar cross-sections.
    UnitCircle,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ParamDecl {
    name: Spanned<String>,
    #[serde(default)]
    doc: String,
    #[serde(default)]
    kind: Kind,
    #[serde(default)]
    along: Option<Param>,
    #[serde(default)]
    closed: Option<bool>,
    #[serde(default)]
    root: Option<Spanned<Root>>,
    #[serde(default)]
    refine: Option<bool>,
    #[serde(default)]
    control_points: Option<Spanned<usize>>,
    /// The valid domain of the root value, [lo, hi] (unit frame).
    #[serde(default)]
    bounds: Option<Spanned<[f64; 2]>>,
    /// Parents in the refinement tree.
    #[serde(default)]
    after: Vec<Spanned<String>>,
    #[serde(default)]
    constraints: Vec<Spanned<ConstraintDecl>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ConstraintDecl {
    end_value: Option<f64>,
    end_slope: Option<f64>,
    positive: Option<f64>,
    at: Option<End>,
    weight: Option<f64>,
}

fn compile(doc: &FileDoc, loc: &Locator) -> Result<Hierarchy, FitError> {
    if doc.format.get_ref() != HIERARCHY_FORMAT {
        return Err(loc.error(
            doc.format.span(),
            "format",
            format!(
                "expected \"{HIERARCHY_FORMAT}\", found \"{}\"",
                doc.format.get_ref()
            ),
        ));
    }
    if *doc.version.get_ref() == 0 || *doc.version.get_ref() > HIERARCHY_VERSION {
        return Err(loc.error(
            doc.version.span(),
            "version",
            format!(
                "version {} is not supported (this genscan reads 1..={HIERARCHY_VERSION})",
                doc.version.get_ref()
            ),
        ));
    }
    let name = doc.name.get_ref().trim();
    if name.is_empty() {
        return Err(loc.error(doc.name.span(), "name", "must not be empty"));
    }
    if !(doc.frame.major_length > 0.0 && doc.frame.major_length.is_finite()) {
        return Err(loc.error(
            doc.frame.principal_axes.span(),
            "frame.major_length",
            "must be a finite number > 0",
        ));
    }
    let principal = doc.frame.principal_axes.get_ref().map(|a| a.index());
    let mut sorted = principal;
    sorted.sort_unstable();
    if sorted != [0, 1, 2] {
        return Err(loc.error(
            doc.frame.principal_axes.span(),
            "frame.principal_axes",
            "must name x, y and z once each",
        ));
    }
    if let Some(s) = doc
        .frame
        .symmetries
        .iter()
        .find(|s| s.iter().any(|&x| x != 1 && x != -1))
    {
        return Err(loc.error(
            doc.frame.principal_axes.span(),
            "frame.symmetries",
            format!("{s:?}: every entry must be 1 or −1"),
        ));
    }

    // Parameters: names, root values, kinds.
    let mut slots = Vec::new();
    let mut constraints = Vec::new();
    for (i, p) in doc.parameter.iter().enumerate() {
        let pname = p.name.get_ref();
        let key = format!("parameter.{pname}");
        if pname.is_empty() || !pname.chars().all(|c| c.is_alphanumeric() || c == '_') {
            return Err(loc.error(
                p.name.span(),
                &key,
                "parameter names are letters, digits and `_`",
            ));
        }
        if doc.parameter[..i].iter().any(|q| q.name.get_ref() == pname) {
            return Err(loc.error(
                p.name.span(),
                &key,
                format!("parameter `{pname}` is declared twice"),
            ));
        }
        let root = p.root.as_ref().ok_or_else(|| {
            loc.error(
                p.name.span(),
                &format!("{key}.root"),
                format!(
                    "parameter `{pname}` has no root value; give `root = {{ fixed = X }}`, \
                     `{{ value = X }}`, `{{ spread = {{ axes = [..], factor = F }} }}` or \"unit_circle\""
                ),
            )
        })?;
        let global = match root.get_ref() {
            Root::Fixed(x) | Root::Value(x) if !(x.abs() <= MAX_ROOT_VALUE) => {
                return Err(loc.error(
                    root.span(),
                    &format!("{key}.root"),
                    format!(
                    "must be a finite number within ±{MAX_ROOT_VALUE:e} (the data spans [−1, 1])"
                ),
                ))
            }
            Root::Fixed(x) => GlobalForm::Fixed(*x),
            Root::Value(x) => GlobalForm::Free(GlobalInit::Value(*x)),
            Root::Spread { axes, factor } => {
                if axes.is_empty() || !(*factor > 0.0 && *factor <= MAX_SPREAD_FACTOR) {
                    return Err(loc.error(
                        root.span(),
                        &format!("{key}.root.spread"),
                        format!("needs at least one axis and a factor in (0, {MAX_SPREAD_FACTOR}]"),
                    ));
                }
                GlobalForm::Free(GlobalInit::Spread {
                    axes: axes.iter().map(|a| a.index()).collect(),
                    factor: *factor,
                })
            }
            Root::UnitCircle => GlobalForm::UnitCircle,
        };
        if matches!(global, GlobalForm::UnitCircle) != (p.kind == Kind::Planar) {
            return Err(loc.error(
                root.span(),
                &format!("{key}.root"),
                "planar parameters (and only they) take the root value \"unit_circle\"",
            ));
        }
        let planar = p.kind == Kind::Planar;
        let cps = p
            .control_points
            .as_ref()
            .map(|c| (*c.get_ref(), c.span()))
            .unwrap_or((if planar { 8 } else { 4 }, p.name.span()));
        if cps.0 < 4 || cps.0 > 64 {
            return Err(loc.error(
                cps.1,
                &format!("{key}.control_points"),
                "a new curve needs 4 to 64 control points",
            ));
        }
        let bounds = match &p.bounds {
            Some(b) => {
                let [lo, hi] = *b.get_ref();
                if !(lo <= hi) || planar {
                    return Err(loc.error(
                        b.span(),
                        &format!("{key}.bounds"),
                        "needs [lo, hi] with lo ≤ hi, on a scalar parameter",
                    ));
                }
                Some([lo, hi])
            }
            None => None,
        };
        slots.push(SlotSpec {
            name: pname.clone(),
            doc: p.doc.clone(),
            param: p.along.unwrap_or(if planar { Param::U } else { Param::V }),
            dim: if planar { 2 } else { 1 },
            closed: p.closed.unwrap_or(planar),
            global,
            refinable: p.refine.unwrap_or(true),
            initial_control_points: cps.0,
            bounds,
        });
        for c in &p.constraints {
            constraints.push(constraint(pname, c, loc, &key)?);
        }
    }
    // End values first (held fixed), then penalties: a fixed order that does
    // not depend on how the file groups them.
    constraints.sort_by_key(|c| match c {
        Constraint::EndValue { .. } => 0,
        Constraint::EndSlope { .. } => 1,
        Constraint::Positive { .. } => 2,
    });

    // The surface.
    let mut b = ops::Builder::new(loc, &doc.parameter, &slots);
    let surf = b.surface(&doc.surface, "surface")?;
    let used = b.used.clone();
    for (p, used) in doc.parameter.iter().zip(used) {
        if !used {
            return Err(loc.error(
                p.name.span(),
                &format!("parameter.{}", p.name.get_ref()),
                format!(
                    "parameter `{}` is never used by the surface",
                    p.name.get_ref()
                ),
            ));
        }
    }
    let surface = surf
        .point
        .map(|e| e.unwrap_or(crate::hierarchy::Expr::Const(0.0)));

    // The refinement tree.
    let refinement = refinement_tree(doc, &slots, loc)?;

    let h = Hierarchy {
        name: name.into(),
        description: doc.description.clone(),
        slots,
        surface,
        closed_u: surf.closed_u,
        closed_v: false,
        principal_axes: principal,
        major_length: doc.frame.major_length,
        try_every_axis: doc.frame.try_every_axis,
        symmetries: doc.frame.symmetries.clone(),
        constraints,
        refinement,
    };
    h.compile()
        .map_err(|e| loc.error(doc.surface.span(), "surface", e.to_string()))?;
    Ok(h)
}

fn constraint(
    slot: &str,
    c: &Spanned<ConstraintDecl>,
    loc: &Locator,
    key: &str,
) -> Result<Constraint, FitError> {
    let d = c.get_ref();
    let key = format!("{key}.constraints");
    let err = |r: &str| loc.error(c.span(), &key, r);
    let kinds = [d.end_value, d.end_slope, d.positive]
        .iter()
        .filter(|x| x.is_some())
        .count();
    if kinds != 1 {
        return Err(err(
            "each constraint has exactly one of `end_value`, `end_slope`, `positive`",
        ));
    }
    if [d.end_value, d.end_slope, d.positive, d.weight]
        .iter()
        .flatten()
        .any(|x| !x.is_finite())
    {
        return Err(err("constraint values must be finite"));
    }
    if d.weight.is_some_and(|w| !(w > 0.0)) {
        return Err(err("`weight` must be > 0"));
    }
    let slot = slot.to_string();
    Ok(if let Some(value) = d.end_value {
        if d.weight.is_some() {
            return Err(err("`end_value` is held exactly and takes no `weight`"));
        }
        Constraint::EndValue {
            slot,
            at: d.at.unwrap_or(End::Both),
            value,
        }
    } else if let Some(slope) = d.end_slope {
        Constraint::EndSlope {
            slot,
            at: d.at.unwrap_or(End::Both),
            slope,
            weight: d.weight.unwrap_or(100.0),
        }
    } else {
        if d.at.is_some() {
            return Err(err("`positive` holds everywhere and takes no `at`"));
        }
        Constraint::Positive {
            slot,
            min: d.positive.expect("one kind"),
            weight: d.weight.unwrap_or(100.0),
        }
    })
}

/// Checks the `after` lists (known, refinable, acyclic) and returns them.
fn refinement_tree(
    doc: &FileDoc,
    slots: &[SlotSpec],
    loc: &Locator,
) -> Result<Vec<Refinement>, FitError> {
    let idx = |n: &str| slots.iter().position(|s| s.name == n);
    let mut parents: Vec<Vec<usize>> = vec![Vec::new(); slots.len()];
    for (i, p) in doc.parameter.iter().enumerate() {
        let key = format!("parameter.{}.after", p.name.get_ref());
        if !p.after.is_empty() && !slots[i].refinable {
            return Err(loc.error(
                p.after[0].span(),
                &key,
                "a parameter with `refine = false` has no place in the refinement tree",
            ));
        }
        for a in &p.after {
            let j = idx(a.get_ref()).ok_or_else(|| {
                loc.error(
                    a.span(),
                    &key,
                    format!(
                        "unknown parameter `{}`; declared: {}",
                        a.get_ref(),
                        names(slots)
                    ),
                )
            })?;
            if !slots[j].refinable {
                return Err(loc.error(
                    a.span(),
                    &key,
                    format!(
                        "`{}` has `refine = false`, so `{}` could never be refined",
                        a.get_ref(),
                        p.name.get_ref()
                    ),
                ));
            }
            parents[i].push(j);
        }
    }
    // Depth-first search for a cycle; report it at the edge that closes it.
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Active,
        Done,
    }
    fn visit(
        i: usize,
        parents: &[Vec<usize>],
        mark: &mut [Mark],
        stack: &mut Vec<usize>,
    ) -> Option<(usize, usize, Vec<usize>)> {
        mark[i] = Mark::Active;
        stack.push(i);
        for (e, &j) in parents[i].iter().enumerate() {
            match mark[j] {
                Mark::Active => {
                    let from = stack.iter().position(|&s| s == j).expect("on stack");
                    let mut cycle = stack[from..].to_vec();
                    cycle.push(j);
                    return Some((i, e, cycle));
                }
                Mark::New => {
                    if let Some(c) = visit(j, parents, mark, stack) {
                        return Some(c);
                    }
                }
                Mark::Done => {}
            }
        }
        stack.pop();
        mark[i] = Mark::Done;
        None
    }
    let mut mark = vec![Mark::New; slots.len()];
    for i in 0..slots.len() {
        if mark[i] == Mark::New {
            if let Some((at, edge, cycle)) = visit(i, &parents, &mut mark, &mut Vec::new()) {
                let p = &doc.parameter[at];
                let path: Vec<&str> = cycle.iter().map(|&k| slots[k].name.as_str()).collect();
                return Err(loc.error(
                    p.after[edge].span(),
                    &format!("parameter.{}.after", p.name.get_ref()),
                    format!(
                        "cycle in the refinement tree: {} (each waits for the next)",
                        path.join(" → ")
                    ),
                ));
            }
        }
    }
    Ok(doc
        .parameter
        .iter()
        .filter(|p| !p.after.is_empty())
        .map(|p| Refinement {
            slot: p.name.get_ref().clone(),
            after: p.after.iter().map(|a| a.get_ref().clone()).collect(),
        })
        .collect())
}

pub(crate) fn names(slots: &[SlotSpec]) -> String {
    slots
        .iter()
        .map(|s| s.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests;
