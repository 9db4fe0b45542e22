//! Composite models (paper §4, the cup of fig. 1): several parts, each a
//! generative model of its own hierarchy with its own extrinsic and
//! intrinsic parameters; the model's samples are the union of the parts'.
//!
//! Data are split between the parts either by a user segmentation (one
//! label per point) or by the initial guess: the first part is fitted to
//! all the data with a trimmed error (so the other parts' points do not pull
//! it), points far from it go to the next part, and so on; then every point
//! is given to the part whose surface is nearest and each part is refitted
//! to its own points. The parts' extrinsics are left free (not constrained
//! to connect), as in the paper.
//!
//! ```
//! let cup = genscan_fit::composite::CompositeHierarchy::load("cup").unwrap();
//! assert_eq!(cup.parts.len(), 2);
//! ```

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::FitError;
use crate::hierarchy::Hierarchy;
use crate::mesh::TriangleMesh;
use crate::model::GenerativeModel;
use crate::objective::RobustLoss;
use crate::recognise::{FitResult, Fitter};

/// One part of a composite hierarchy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartSpec {
    pub name: String,
    pub hierarchy: Hierarchy,
    /// For the split by initial guess: the fraction of the remaining points
    /// this part's first fit may leave out (the other parts' share).
    pub trim: f64,
    /// For the split by initial guess: the only slots this part's first fit
    /// may refine (None: all), so it cannot grow into the other parts (a
    /// cup body kept a surface of revolution cannot wrap the handle).
    #[serde(default)]
    pub initial_node: Option<Vec<String>>,
}

/// A composite class of models: parts fitted together.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CompositeHierarchy {
    pub name: String,
    pub description: String,
    pub parts: Vec<PartSpec>,
}

/// A composite model: one generative model per part.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CompositeModel {
    pub name: String,
    /// (part name, model), in the hierarchy's order.
    pub parts: Vec<(String, GenerativeModel)>,
}

impl CompositeModel {
    /// The union of the parts' meshes.
    pub fn tessellate(&self, nu: usize, nv: usize) -> TriangleMesh {
        let mut out = TriangleMesh {
            vertices: Vec::new(),
            triangles: Vec::new(),
        };
        for (_, m) in &self.parts {
            let t = m.tessellate(nu, nv);
            let base = out.vertices.len() as u32;
            out.vertices.extend(t.vertices);
            out.triangles
                .extend(t.triangles.iter().map(|t| t.map(|i| i + base)));
        }
        out
    }

    /// Total parameters of all parts.
    pub fn parameter_count(&self) -> usize {
        self.parts.iter().map(|(_, m)| m.parameter_count()).sum()
    }
}

/// Options of the composite fitter.
#[derive(Clone, Debug, Default)]
pub struct CompositeFitter {
    /// The fitter of every part.
    pub fitter: Fitter,
}

/// What a composite fit produces.
#[derive(Clone, Debug)]
pub struct CompositeFit {
    pub model: CompositeModel,
    /// Part of each input point after the final assignment.
    pub labels: Vec<usize>,
    /// The final fit of each part (tree, stages, stats).
    pub parts: Vec<FitResult>,
    pub seconds: f64,
}

/// The part whose surface is nearest to each point.
fn nearest_parts(points: &[[f64; 3]], parts: &[FitResult]) -> Vec<usize> {
    let idx: Vec<PartIndex> = parts.iter().map(|r| PartIndex::new(&r.model)).collect();
    points
        .par_iter()
        .map(|p| {
            (0..parts.len())
                .min_by(|&a, &b| idx[a].dist2(p).total_cmp(&idx[b].dist2(p)))
                .expect("parts")
        })
        .collect()
}

/// Fit-and-claim rounds of the split by initial guess.
const INITIAL_ROUNDS: usize = 3;

/// Dense samples of a model with a kd-tree, for point-to-part distances.
struct PartIndex {
    tree: ImmutableKdTree<f64, 3>,
}

impl PartIndex {
    fn new(m: &GenerativeModel) -> PartIndex {
        let (nu, nv) = m.balanced_grid(40_000);
        let pts = m.sample_grid(nu, nv);
        PartIndex {
            tree: ImmutableKdTree::new_from_slice(&pts).expect("finite model samples"),
        }
    }
    fn dist2(&self, p: &[f64; 3]) -> f64 {
        self.tree
            .query(p)
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute()
            .distance
    }
}

fn subset(points: &[[f64; 3]], labels: &[usize], part: usize) -> Vec<[f64; 3]> {
    points
        .iter()
        .zip(labels)
        .filter(|(_, &l)| l == part)
        .map(|(p, _)| *p)
        .collect()
}

impl CompositeFitter {
    /// Fits every part of `h` to its share of `points`; `segmentation`
    /// (one part index per point) replaces the split by initial guess.
    pub fn fit(
        &self,
        points: &[[f64; 3]],
        h: &CompositeHierarchy,
        segmentation: Option<&[usize]>,
    ) -> Result<CompositeFit, FitError> {
        let start = std::time::Instant::now();
        let n_parts = h.parts.len();
        if n_parts == 0 {
            return Err(FitError::InvalidHierarchy {
                name: h.name.clone(),
                reason: "a composite hierarchy needs at least one part".into(),
            });
        }
        let labels: Vec<usize> = match segmentation {
            Some(s) => {
                if s.len() != points.len() {
                    return Err(FitError::BadPoints(format!(
                        "segmentation has {} labels for {} points",
                        s.len(),
                        points.len()
                    )));
                }
                if let Some(i) = s.iter().position(|&l| l >= n_parts) {
                    return Err(FitError::BadPoints(format!(
                        "segmentation label {} of point {i} names no part (the model has {n_parts})",
                        s[i]
                    )));
                }
                s.to_vec()
            }
            None => self.initial_split(points, h)?,
        };
        // Each part on its own points, then every point to its nearest part
        // and a final fit (the user's segmentation is kept as given).
        // After a split by initial guess a part may hold a few of another
        // part's points: its first fit leaves the farthest out.
        let first_trim = if segmentation.is_none() { 0.1 } else { 0.0 };
        let mut results = self.fit_parts(points, &labels, h, first_trim)?;
        let labels = if segmentation.is_none() {
            let relabel = nearest_parts(points, &results);
            if relabel != labels {
                results = self.fit_parts(points, &relabel, h, 0.0)?;
            }
            relabel
        } else {
            labels
        };
        let model = CompositeModel {
            name: h.name.clone(),
            parts: h
                .parts
                .iter()
                .zip(&results)
                .map(|(p, r)| (p.name.clone(), r.model.clone()))
                .collect(),
        };
        Ok(CompositeFit {
            model,
            labels,
            parts: results,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    fn fit_parts(
        &self,
        points: &[[f64; 3]],
        labels: &[usize],
        h: &CompositeHierarchy,
        trim: f64,
    ) -> Result<Vec<FitResult>, FitError> {
        let mut f = self.fitter.clone();
        if trim > 0.0 {
            f.options.robust = RobustLoss::Trimmed { fraction: trim };
        }
        h.parts
            .iter()
            .enumerate()
            .map(|(k, part)| {
                let pts = subset(points, labels, k);
                f.fit(&pts, &part.hierarchy).map_err(|e| match e {
                    FitError::BadPoints(r) => {
                        FitError::BadPoints(format!("part `{}`: {r}", part.name))
                    }
                    e => e,
                })
            })
            .collect()
    }

    /// The split by initial guess: each part in turn, fitted with its trim
    /// to the points not yet claimed, claims the points near it.
    fn initial_split(
        &self,
        points: &[[f64; 3]],
        h: &CompositeHierarchy,
    ) -> Result<Vec<usize>, FitError> {
        let last = h.parts.len() - 1;
        let mut labels = vec![last; points.len()];
        let mut open: Vec<usize> = (0..points.len()).collect();
        for (k, part) in h.parts.iter().enumerate().take(last) {
            let pts: Vec<[f64; 3]> = open.iter().map(|&i| points[i]).collect();
            let mut hk = part.hierarchy.clone();
            if let Some(node) = &part.initial_node {
                for slot in hk.slots.iter_mut() {
                    slot.refinable &= node.contains(&slot.name);
                }
            }
            // Fit with `trim` of the points left out, claim the points near
            // the fit, refit to the claimed points only (lightly trimmed) and
            // claim again: each round the other parts' points pull less.
            let mut mine: Vec<bool> = vec![true; pts.len()];
            for round in 0..INITIAL_ROUNDS {
                let trim = if round == 0 {
                    part.trim
                } else {
                    part.trim.min(0.05)
                };
                let mut f = self.fitter.clone();
                f.options.robust = RobustLoss::Trimmed { fraction: trim };
                let sub: Vec<[f64; 3]> = pts
                    .iter()
                    .zip(&mine)
                    .filter(|(_, &m)| m)
                    .map(|(p, _)| *p)
                    .collect();
                let r = f.fit(&sub, &hk)?;
                let idx = PartIndex::new(&r.model);
                let d: Vec<f64> = pts.par_iter().map(|p| idx.dist2(p).sqrt()).collect();
                // Points within a few RMS of the fit's best-fitting share are
                // its own, and never fewer than those within 1 % of its size
                // (unit_scale is half its major axis).
                let mut sorted: Vec<f64> = d
                    .iter()
                    .zip(&mine)
                    .filter(|(_, &m)| m)
                    .map(|(x, _)| *x)
                    .collect();
                sorted.sort_by(|a, b| a.total_cmp(b));
                let kept = (((1.0 - trim) * sorted.len() as f64) as usize).max(1);
                let rms = (sorted[..kept].iter().map(|x| x * x).sum::<f64>() / kept as f64).sqrt();
                let near = (3.0 * rms).max(0.02 * r.stats.unit_scale);
                mine = d.iter().map(|&x| x <= near).collect();
            }
            let mut rest = Vec::new();
            for (j, &i) in open.iter().enumerate() {
                if mine[j] {
                    labels[i] = k;
                } else {
                    rest.push(i);
                }
            }
            open = rest;
        }
        Ok(labels)
    }
}

/// The `format` field of a composite model file.
pub const COMPOSITE_FORMAT: &str = "genscan-composite-model";
/// The newest composite model file version this build reads and writes.
pub const COMPOSITE_VERSION: u32 = 1;

/// A composite model file (`*.model.json`): one ordinary model file per part.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CompositeModelFile {
    pub format: String,
    pub version: u32,
    /// Name of the composite hierarchy.
    pub name: String,
    /// (part name, model file with its own fit record), in order.
    pub parts: Vec<(String, crate::file::ModelFile)>,
}

impl CompositeModelFile {
    /// The file of a composite fit.
    pub fn from_fit(fit: &CompositeFit, units: Option<String>) -> CompositeModelFile {
        CompositeModelFile {
            format: COMPOSITE_FORMAT.into(),
            version: COMPOSITE_VERSION,
            name: fit.model.name.clone(),
            parts: fit
                .model
                .parts
                .iter()
                .zip(&fit.parts)
                .map(|((n, _), r)| {
                    (
                        n.clone(),
                        crate::file::ModelFile::from_fit(r, units.clone()),
                    )
                })
                .collect(),
        }
    }

    /// The composite model.
    pub fn model(&self) -> CompositeModel {
        CompositeModel {
            name: self.name.clone(),
            parts: self
                .parts
                .iter()
                .map(|(n, f)| (n.clone(), f.model.clone()))
                .collect(),
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("composite files serialise")
    }

    /// Parses a composite model file; `path` names it in errors.
    pub fn from_json(text: &str, path: &std::path::Path) -> Result<CompositeModelFile, FitError> {
        let err = |reason: String| FitError::ModelFile {
            path: path.into(),
            reason,
        };
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| err(format!("not JSON: {e}")))?;
        if v.get("format").and_then(|f| f.as_str()) != Some(COMPOSITE_FORMAT) {
            return Err(err(format!("`format` is not `{COMPOSITE_FORMAT}`")));
        }
        let version = v
            .get("version")
            .and_then(|x| x.as_u64())
            .ok_or_else(|| err("no integer `version` field".into()))?;
        if version > COMPOSITE_VERSION as u64 {
            return Err(FitError::NewerVersion {
                path: path.into(),
                found: version.min(u32::MAX as u64) as u32,
                supported: COMPOSITE_VERSION,
            });
        }
        let mut f: CompositeModelFile =
            serde_json::from_value(v).map_err(|e| err(e.to_string()))?;
        for (n, p) in f.parts.iter_mut() {
            p.model
                .validate()
                .map_err(|e| err(format!("part `{n}`: {e}")))?;
        }
        Ok(f)
    }

    /// Writes the file atomically.
    pub fn write(&self, path: &std::path::Path) -> Result<(), FitError> {
        crate::mesh::write_atomic(path, self.to_json().as_bytes())
    }

    /// Reads and validates a composite model file.
    pub fn read(path: &std::path::Path) -> Result<CompositeModelFile, FitError> {
        let text = std::fs::read_to_string(path).map_err(|source| FitError::Io {
            path: path.into(),
            source,
        })?;
        CompositeModelFile::from_json(&text, path)
    }

    /// Every part's description, one after another.
    pub fn describe(&self) -> String {
        let mut s = format!("composite {} ({} parts)\n", self.name, self.parts.len());
        for (n, f) in &self.parts {
            s += &format!("--- part {n}\n{}", f.describe());
        }
        s
    }
}

/// Reads a segmentation: one part label per line (a part index or name),
/// in the order of the input points; `#` starts a comment.
pub fn read_segmentation(
    path: &std::path::Path,
    h: &CompositeHierarchy,
) -> Result<Vec<usize>, FitError> {
    let text = std::fs::read_to_string(path).map_err(|source| FitError::Io {
        path: path.into(),
        source,
    })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.split('#').next().unwrap_or("").trim();
        if t.is_empty() {
            continue;
        }
        let k = t
            .parse::<usize>()
            .ok()
            .filter(|&k| k < h.parts.len())
            .or_else(|| h.parts.iter().position(|p| p.name == t))
            .ok_or_else(|| FitError::ModelFile {
                path: path.into(),
                reason: format!(
                    "line {}: `{t}` is not a part of `{}` (0..{} or {})",
                    i + 1,
                    h.name,
                    h.parts.len(),
                    h.parts
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })?;
        out.push(k);
    }
    Ok(out)
}

/// Symmetric RMS error of a composite fit as % of each truth part's major
/// axis (metrics::error_percent per part).
pub fn part_errors_percent(truth: &CompositeModel, fit: &CompositeModel) -> Vec<f64> {
    truth
        .parts
        .iter()
        .zip(&fit.parts)
        .map(|((_, t), (_, f))| crate::metrics::error_percent(t, f))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn composite_file_round_trips_and_rejects_bad_input() {
        let truth = crate::truth::cup();
        let cup = CompositeHierarchy::load("cup").unwrap();
        assert_eq!(
            cup.parts[0].initial_node.as_deref(),
            Some(&["scale".to_string()][..])
        );
        let f = CompositeModelFile {
            format: COMPOSITE_FORMAT.into(),
            version: COMPOSITE_VERSION,
            name: "cup".into(),
            parts: truth
                .parts
                .iter()
                .map(|(n, m)| {
                    (
                        n.clone(),
                        crate::file::ModelFile::from_model(m.clone(), None),
                    )
                })
                .collect(),
        };
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("cup.model.json");
        f.write(&p).unwrap();
        let back = CompositeModelFile::read(&p).unwrap();
        assert_eq!(back.model(), truth);
        assert_eq!(back.model().tessellate(8, 8), truth.tessellate(8, 8));
        let newer = f.to_json().replacen("\"version\": 1", "\"version\": 9", 1);
        assert!(matches!(
            CompositeModelFile::from_json(&newer, &p),
            Err(FitError::NewerVersion { found: 9, .. })
        ));
        let seg = dir.path().join("seg.txt");
        std::fs::write(&seg, "0\nhandle # a comment\n\n1\n").unwrap();
        assert_eq!(read_segmentation(&seg, &cup).unwrap(), [0, 1, 1]);
        std::fs::write(&seg, "0\nspout\n").unwrap();
        let e = read_segmentation(&seg, &cup).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("spout"), "{e}");
    }

    #[test]
    fn composite_file_errors_are_located() {
        let text = crate::hierarchy_file::BUILTIN_COMPOSITE_FILES[0].1;
        let bad = text.replace("initial_node = [\"scale\"]", "initial_node = [\"size\"]");
        let e = crate::hierarchy_file::parse_composite(&bad, "cup.toml", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("cup.toml:19:") && e.contains("part.body.initial_node"),
            "{e}"
        );
        let bad = text.replace("hierarchy = \"cup_handle\"", "hierarchy = \"teapot\"");
        let e = crate::hierarchy_file::parse_composite(&bad, "cup.toml", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("part.handle.hierarchy") && e.contains("teapot"),
            "{e}"
        );
    }
}
