//! The model file (`*.model.json`, DESIGN §4): format name and version,
//! hierarchy, chosen node, every slot (curves with knots and control
//! points, globals), extrinsics, fit statistics and the recognition tree.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::FitError;
use crate::mesh::write_atomic;
use crate::model::{GenerativeModel, SlotValue};
use crate::recognise::{FitResult, FitStats, RecognitionNode, StageStats};

/// The `format` field of every model file.
pub const MODEL_FORMAT: &str = "genscan-model";
/// The newest model file version this build reads and the one it writes.
pub const MODEL_VERSION: u32 = 1;

/// Contents of a model file.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelFile {
    pub format: String,
    pub version: u32,
    /// Name of the hierarchy (its full description is inside `model`).
    pub hierarchy: String,
    /// The chosen node: its refined slots (curves, and freed globals as
    /// `name (global)`).
    pub node: Vec<String>,
    /// Length unit of the model's coordinates, if known (e.g. "mm").
    #[serde(default)]
    pub units: Option<String>,
    /// The model: hierarchy description, slot values, translation and
    /// quaternion, in the input's coordinates.
    pub model: GenerativeModel,
    #[serde(default)]
    pub stats: Option<FitStats>,
    #[serde(default)]
    pub stages: Vec<StageStats>,
    #[serde(default)]
    pub tree: Vec<RecognitionNode>,
}

/// A time in a description; nothing for a file read back, whose model
/// records no wall-clock seconds (they would make its bytes differ run
/// to run).
fn seconds(s: f64, before: &str, after: &str) -> String {
    if s > 0.0 {
        format!("{before}{s:.2}{after}")
    } else {
        String::new()
    }
}

/// A node's name as every output writes it: its refined slots (curves,
/// and freed globals as `name (global)`) joined by " + ", or "root".
pub fn node_label(names: &[String]) -> String {
    if names.is_empty() {
        "root".into()
    } else {
        names.join(" + ")
    }
}

/// The chosen node and the final model's parameter count in words, the
/// same in the fit summary, `model show`, the scan's output and report.
/// The refinement stage after recognition may add control points, so the
/// final count can exceed the chosen node's in the tree; it is then said.
pub fn node_in_words(names: &[String], parameters: usize, tree: &[RecognitionNode]) -> String {
    let at_choice = tree
        .iter()
        .filter(|n| n.chosen)
        .max_by_key(|n| n.level)
        .map(|n| n.parameters);
    let added = match at_choice {
        Some(p) if p < parameters => format!(
            " ({p} when chosen; the refinement stage added {} control value{})",
            parameters - p,
            if parameters - p == 1 { "" } else { "s" }
        ),
        _ => String::new(),
    };
    format!("{}, {parameters} parameters{added}", node_label(names))
}

impl ModelFile {
    /// [`node_in_words`] for this file (the node alone without a fit record).
    pub fn node_in_words(&self) -> String {
        match &self.stats {
            Some(st) => node_in_words(&self.node, st.parameters, &self.tree),
            None => node_label(&self.node),
        }
    }

    /// A file for a bare model (no fit record).
    pub fn from_model(model: GenerativeModel, units: Option<String>) -> ModelFile {
        ModelFile {
            format: MODEL_FORMAT.into(),
            version: MODEL_VERSION,
            hierarchy: model.hierarchy.name.clone(),
            node: model.node_names(),
            units,
            model,
            stats: None,
            stages: vec![],
            tree: vec![],
        }
    }

    /// A file recording a whole fit.
    pub fn from_fit(r: &FitResult, units: Option<String>) -> ModelFile {
        let mut f = ModelFile::from_model(r.model.clone(), units);
        f.stats = Some(r.stats.clone());
        f.stages = r.stages.clone();
        f.tree = r.tree.clone();
        f
    }

    /// JSON text of the file.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("model files serialise")
    }

    /// Parses a model file; `path` names it in errors.
    pub fn from_json(text: &str, path: &Path) -> Result<ModelFile, FitError> {
        let err = |reason: String| FitError::ModelFile {
            path: path.into(),
            reason,
        };
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| err(format!("not JSON: {e}")))?;
        match v.get("format").and_then(|f| f.as_str()) {
            Some(MODEL_FORMAT) => {}
            Some(other) => {
                return Err(err(format!(
                    "format is `{other}`, expected `{MODEL_FORMAT}`"
                )))
            }
            None => {
                return Err(err(format!(
                    "no `format` field (expected `{MODEL_FORMAT}`)"
                )))
            }
        }
        let version = v
            .get("version")
            .and_then(|x| x.as_u64())
            .ok_or_else(|| err("no integer `version` field".into()))?;
        if version > MODEL_VERSION as u64 {
            return Err(FitError::NewerVersion {
                path: path.into(),
                found: version.min(u32::MAX as u64) as u32,
                supported: MODEL_VERSION,
            });
        }
        let mut f: ModelFile = serde_json::from_value(v).map_err(|e| err(e.to_string()))?;
        f.model.validate().map_err(|e| err(e.to_string()))?;
        if f.hierarchy != f.model.hierarchy.name {
            return Err(err(format!(
                "names the hierarchy `{}`, but its model is of `{}`",
                f.hierarchy, f.model.hierarchy.name
            )));
        }
        Ok(f)
    }

    /// Writes the file atomically.
    pub fn write(&self, path: &Path) -> Result<(), FitError> {
        write_atomic(path, self.to_json().as_bytes())
    }

    /// Reads and validates a model file.
    pub fn read(path: &Path) -> Result<ModelFile, FitError> {
        let text = std::fs::read_to_string(path).map_err(|source| FitError::Io {
            path: path.into(),
            source,
        })?;
        ModelFile::from_json(&text, path)
    }

    /// The model, its node and its recognition tree in words.
    pub fn describe(&self) -> String {
        let m = &self.model;
        let u = self.units.as_deref().unwrap_or("units");
        let mut s = format!(
            "hierarchy {} — {}\nnode: {}\n",
            m.hierarchy.name,
            m.hierarchy.description,
            self.node_in_words()
        );
        if let Some(st) = &self.stats {
            s += &format!(
                "fit: D = {:.4} {u} ({:.4} at unit size), cost C = {:.4}, {} points, {} parameters, {} iterations, {} evaluations{}\n",
                st.d, st.d_unit, st.cost, st.points, st.parameters, st.iterations, st.evaluations, seconds(st.seconds, ", ", " s")
            );
            if st.partial_view {
                s += "partial view: the data cover one side of the model; fitted by the data→model likelihood alone\n";
            }
            if !st.at_bounds.is_empty() {
                s += &format!(
                    "warning: {} at the bound of the valid domain (the data asked for a shape outside it)\n",
                    st.at_bounds.join(", ")
                );
            }
        }
        let q = m.quaternion;
        let scale: f64 = q.iter().map(|x| x * x).sum();
        s += &format!(
            "extrinsics: translation ({:.4}, {:.4}, {:.4}) {u}, quaternion ({:.5}, {:.5}, {:.5}, {:.5}) = scale {:.4} {u} per canonical unit\n",
            m.translation[0], m.translation[1], m.translation[2], q[0], q[1], q[2], q[3], scale
        );
        s += "slots:\n";
        for (spec, val) in m.hierarchy.slots.iter().zip(&m.slots) {
            match val {
                SlotValue::Global(x) => {
                    let what = match spec.global {
                        crate::hierarchy::GlobalForm::UnitCircle => "the unit circle".to_string(),
                        crate::hierarchy::GlobalForm::Fixed(_) => format!("held at {x:.5}"),
                        _ => format!("global {x:.5}"),
                    };
                    s += &format!("  {:<14} {} ({})\n", spec.name, what, spec.doc);
                }
                SlotValue::Curve(c) => {
                    let vals: Vec<f64> = (0..=64).map(|i| c.eval(i as f64 / 64.0)[0]).collect();
                    let lo = vals.iter().cloned().fold(f64::INFINITY, f64::min);
                    let hi = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                    s += &format!(
                        "  {:<14} {} {} curve over {:?}, {} control points, {} knots, {} from {:.4} to {:.4}, total curvature {:.3} ({})\n",
                        spec.name,
                        if c.closed { "closed" } else { "open" },
                        if c.dim == 2 { "planar" } else { "scalar" },
                        spec.param,
                        c.len(),
                        c.knots.len(),
                        if c.dim == 2 { "x" } else { "values" },
                        lo,
                        hi,
                        c.total_curvature(64),
                        spec.doc
                    );
                }
            }
        }
        if !self.tree.is_empty() {
            // With the floor-corrected cost (the default) C is not D + N·Q:
            // say which, and show each node's floor F.
            let floored = self.tree.iter().any(|n| n.floor > 0.0);
            s += if floored {
                "recognition tree (C = D less its noise floor F, + N·Q; * = chosen path):\n"
            } else {
                "recognition tree (C = D + N·Q; * = chosen path):\n"
            };
            fn walk(t: &[RecognitionNode], i: usize, depth: usize, out: &mut String) {
                let n = &t[i];
                let floor = if n.floor > 0.0 {
                    format!(" F={:.5}", n.floor)
                } else {
                    String::new()
                };
                // N only where it is not the level (freed globals count
                // as a fraction of a curve; files before it read 0).
                let complexity = if n.complexity > 0.0 && n.complexity != n.level as f64 {
                    format!(" N={:.2}", n.complexity)
                } else {
                    String::new()
                };
                *out += &format!(
                    "{}{} {} D={:.5}{floor}{complexity} C={:.5} params={} iterations={}{}\n",
                    "  ".repeat(depth + 1),
                    if n.chosen { "*" } else { "-" },
                    node_label(&n.curves),
                    n.d,
                    n.cost,
                    n.parameters,
                    n.iterations,
                    seconds(n.seconds, " ", "s")
                );
                for (j, c) in t.iter().enumerate() {
                    if c.parent == Some(i) {
                        walk(t, j, depth + 1, out);
                    }
                }
            }
            walk(&self.tree, 0, 0, &mut s);
        }
        if !self.stages.is_empty() {
            s += "stages:\n";
            for st in &self.stages {
                s += &format!(
                    "  {:<12} {}{} iterations, {} evaluations, D={:.5}\n",
                    st.stage,
                    seconds(st.seconds, "", "s, "),
                    st.iterations,
                    st.evaluations,
                    st.d
                );
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(curves: &[&str], level: usize, parameters: usize, chosen: bool) -> RecognitionNode {
        RecognitionNode {
            parent: None,
            curves: curves.iter().map(|c| c.to_string()).collect(),
            level,
            complexity: level as f64,
            d: 0.0,
            floor: 0.0,
            cost: 0.0,
            parameters,
            iterations: 0,
            evaluations: 0,
            seconds: 0.0,
            chosen,
        }
    }

    #[test]
    fn the_chosen_node_and_its_parameters_are_said_one_way() {
        let tree = [
            node(&[], 0, 9, true),
            node(&["width"], 1, 17, true),
            node(&["depth"], 1, 17, false),
            node(&["width", "taper (global)"], 2, 18, true),
        ];
        let names = ["width".to_string(), "taper (global)".to_string()];
        assert_eq!(node_label(&names), "width + taper (global)");
        assert_eq!(node_label(&[]), "root");
        assert_eq!(
            node_in_words(&names, 21, &tree),
            "width + taper (global), 21 parameters (18 when chosen; the refinement stage added 3 control values)"
        );
        assert_eq!(
            node_in_words(&names, 18, &tree),
            "width + taper (global), 18 parameters"
        );
    }

    #[test]
    fn model_file_roundtrips_to_the_same_mesh() {
        for m in [
            crate::truth::spoon(),
            crate::truth::banana(),
            crate::truth::bowl(),
        ] {
            let f = ModelFile::from_model(m.clone(), Some("mm".into()));
            let back = ModelFile::from_json(&f.to_json(), Path::new("x.model.json")).unwrap();
            assert_eq!(back.model, m);
            assert_eq!(back.model.tessellate(24, 16), m.tessellate(24, 16));
            assert!(f.describe().contains("control points"));
        }
    }

    #[test]
    fn newer_version_is_refused() {
        let f = ModelFile::from_model(crate::truth::banana(), None);
        let text = f.to_json().replacen("\"version\": 1", "\"version\": 7", 1);
        let e = ModelFile::from_json(&text, Path::new("new.model.json")).unwrap_err();
        assert!(matches!(e, FitError::NewerVersion { found: 7, .. }), "{e}");
        assert!(e.to_string().contains("new.model.json"));
    }

    #[test]
    fn wrong_format_is_refused() {
        let e = ModelFile::from_json("{\"format\":\"other\",\"version\":1}", Path::new("a.json"))
            .unwrap_err();
        assert!(e.to_string().contains("genscan-model"));
    }
}
