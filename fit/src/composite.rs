//! Composite models (paper §4, the cup of fig. 1): several parts, each a
//! generative model of its own hierarchy with its own extrinsic and
//! intrinsic parameters; the model's samples are the union of the parts'.
//!
//! Data are split between the parts either by a user segmentation (one
//! label per point) or by the initial guess: the first part is fitted to
//! all the data with a trimmed error (so the other parts' points do not
//! pull it), the points it leaves far away are clustered and the largest
//! cluster starts the next part; then the parts alternate (every point is
//! claimed by the nearest part, every part refitted) until the claims
//! settle. Each part is then recognised on its own points and a joint
//! refinement minimises the composite's Φ (eq. 8 over the union of the
//! parts: each point to its nearest part, each part's samples to their
//! nearest point) by Gauss–Seidel sweeps over the parts. The parts'
//! extrinsics are left free (not constrained to connect), as in the paper.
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
use crate::model::SlotValue;
use crate::objective::{objective, Cloud, RobustLoss, KAPPA_SAMPLES};
use crate::optimize::{Problem, SolveLimits};
use crate::recognise::{apply_constraints, FitResult, Fitter};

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
    /// The final fit of each part (tree, stages, stats; its model after the
    /// joint refinement).
    pub parts: Vec<FitResult>,
    /// The composite's D (eq. 5 over all parts, points' units) before and
    /// after the joint refinement (empty for one part).
    pub joint_d: Vec<f64>,
    pub seconds: f64,
}

/// Rounds of the alternation (claim, refit every part) after the initial
/// guess; it stops earlier once fewer than [`SETTLED`] of the points change part.
const ALTERNATION_ROUNDS: usize = 4;
/// Fraction of points whose part may still change when the alternation stops.
const SETTLED: f64 = 1e-3;
/// Gauss–Seidel sweeps of the joint refinement over all parts.
const JOINT_SWEEPS: usize = 2;
/// Neighbours searched when clustering the body fit's residual points.
const CLUSTER_NEIGHBOURS: usize = 12;
/// Residual points closer than this many median data spacings are linked.
const CLUSTER_RADIUS: f64 = 3.0;

/// Dense samples of a model with a kd-tree, for point-to-part distances.
struct PartIndex {
    tree: ImmutableKdTree<f64, 3>,
}

impl PartIndex {
    fn new(m: &GenerativeModel, samples: usize) -> PartIndex {
        let (nu, nv) = m.balanced_grid(samples);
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

/// Samples per part when deciding which part a point is nearest.
const DENSE_SAMPLES: usize = 40_000;

/// Squared distance of every point to every part: `d[k][i]`.
fn part_distances(
    points: &[[f64; 3]],
    models: &[GenerativeModel],
    samples: usize,
) -> Vec<Vec<f64>> {
    models
        .iter()
        .map(|m| {
            let idx = PartIndex::new(m, samples);
            points.par_iter().map(|p| idx.dist2(p)).collect()
        })
        .collect()
}

/// The part whose surface is nearest to each point (ties to the lower index).
fn nearest_parts(d: &[Vec<f64>]) -> Vec<usize> {
    (0..d[0].len())
        .map(|i| {
            (0..d.len())
                .min_by(|&a, &b| d[a][i].total_cmp(&d[b][i]).then(a.cmp(&b)))
                .expect("parts")
        })
        .collect()
}

fn subset(points: &[[f64; 3]], labels: &[usize], part: usize) -> Vec<[f64; 3]> {
    points
        .iter()
        .zip(labels)
        .filter(|(_, &l)| l == part)
        .map(|(p, _)| *p)
        .collect()
}

/// A part's working frame p' = (p − c)·s: the unit size its own fit used,
/// so constraint and smoothness weights keep their balance against Φ.
#[derive(Clone, Copy, Debug)]
struct Frame {
    center: [f64; 3],
    scale: f64,
}

impl Frame {
    fn new(points: &[[f64; 3]], unit_scale: f64) -> Frame {
        let n = points.len().max(1) as f64;
        let mut center = [0.0; 3];
        for p in points {
            for k in 0..3 {
                center[k] += p[k] / n;
            }
        }
        Frame {
            center,
            scale: 1.0 / unit_scale,
        }
    }
    fn point(&self, p: &[f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|k| (p[k] - self.center[k]) * self.scale)
    }
    /// x = t + M(q)x0 in the input frame → (t − c)s + M(q√s)x0.
    fn model_in(&self, m: &GenerativeModel) -> GenerativeModel {
        let mut m = m.clone();
        m.translation = self.point(&m.translation);
        m.quaternion = m.quaternion.map(|x| x * self.scale.sqrt());
        m
    }
    fn model_out(&self, m: &GenerativeModel) -> GenerativeModel {
        let mut m = m.clone();
        m.translation = [0, 1, 2].map(|k| self.center[k] + m.translation[k] / self.scale);
        m.quaternion = m.quaternion.map(|x| x / self.scale.sqrt());
        m
    }
}

/// Connected clusters of `pts` (links shorter than `radius`), largest first;
/// each a list of indices into `pts` in increasing order.
fn clusters(pts: &[[f64; 3]], radius: f64) -> Vec<Vec<usize>> {
    if pts.is_empty() {
        return Vec::new();
    }
    let tree: ImmutableKdTree<f64, 3> =
        ImmutableKdTree::new_from_slice(pts).expect("finite points");
    let k = std::num::NonZeroUsize::new(CLUSTER_NEIGHBOURS).expect("> 0");
    let links: Vec<Vec<usize>> = pts
        .par_iter()
        .map(|p| {
            tree.query(p)
                .nearest_n::<SquaredEuclidean<f64>>(k)
                .within(radius * radius)
                .execute()
                .into_iter()
                .map(|r| r.item as usize)
                .collect()
        })
        .collect();
    // Union–find; the root of a set is its smallest index (deterministic).
    let mut parent: Vec<usize> = (0..pts.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for (i, l) in links.iter().enumerate() {
        for &j in l {
            let (a, b) = (root(&mut parent, i), root(&mut parent, j));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut sets: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for i in 0..pts.len() {
        let r = root(&mut parent, i);
        sets.entry(r).or_default().push(i);
    }
    let mut out: Vec<Vec<usize>> = sets.into_values().collect();
    out.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    out
}

/// Median distance from a point to its nearest other point.
fn median_spacing(points: &[[f64; 3]]) -> f64 {
    let tree: ImmutableKdTree<f64, 3> =
        ImmutableKdTree::new_from_slice(points).expect("finite points");
    let two = std::num::NonZeroUsize::new(2).expect("> 0");
    let step = points.len().div_ceil(2000).max(1);
    let mut d: Vec<f64> = points
        .par_iter()
        .step_by(step)
        .map(|p| {
            tree.query(p)
                .nearest_n::<SquaredEuclidean<f64>>(two)
                .execute()
                .last()
                .map_or(0.0, |r| r.distance.sqrt())
        })
        .collect();
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// The joint Φ of a composite model (eq. 8 over the union of the parts):
/// every point to its nearest part, every part's samples to their nearest
/// point; returned as its RMS D (eq. 5) in the points' units.
pub fn joint_rms(points: &[[f64; 3]], model: &CompositeModel, samples_per_part: usize) -> f64 {
    let models: Vec<GenerativeModel> = model.parts.iter().map(|(_, m)| m.clone()).collect();
    let d = part_distances(points, &models, samples_per_part);
    let data: f64 = (0..points.len())
        .map(|i| d.iter().map(|dk| dk[i]).fold(f64::INFINITY, f64::min))
        .sum();
    let tree: ImmutableKdTree<f64, 3> =
        ImmutableKdTree::new_from_slice(points).expect("finite points");
    let (mut model_phi, mut n_model) = (0.0, 0usize);
    for m in &models {
        let (nu, nv) = m.balanced_grid(samples_per_part);
        let s = m.sample_grid(nu, nv);
        n_model += s.len();
        let d2: Vec<f64> = s
            .par_iter()
            .map(|p| {
                tree.query(p)
                    .nearest_one::<SquaredEuclidean<f64>>()
                    .execute()
                    .distance
            })
            .collect();
        // Summed in order: the same whatever the thread count.
        model_phi += d2.iter().sum::<f64>();
    }
    ((data + model_phi) / (points.len() + n_model) as f64).sqrt()
}

impl CompositeFitter {
    /// Fits every part of `h` to its share of `points`; `segmentation`
    /// (one part index per point) replaces the split by initial guess.
    ///
    /// Split by initial guess: the first part is fitted to all points with
    /// its `trim` (and `initial_node`), the points it leaves far away are
    /// clustered and the largest cluster starts the next part (and so on);
    /// then the parts alternate — each point is claimed by the part whose
    /// surface is nearest, each part refitted at its node — until the claims
    /// settle. Every part is then recognised on its own points, and a joint
    /// refinement minimises the composite's Φ: data→model distances to the
    /// nearest part, each part's model→data half against all the points.
    /// With a segmentation the user's labels are kept throughout.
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
        if let Some(s) = segmentation {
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
        }
        if points.len() < 10 {
            return Err(FitError::BadPoints(format!(
                "{} points; at least 10 are needed to fit a model",
                points.len()
            )));
        }
        let labels: Vec<usize> = match segmentation {
            Some(s) => s.to_vec(),
            None => self.initial_guess(points, h)?,
        };
        // Recognition of every part on its own points.
        let mut results = self.fit_parts(points, &labels, h)?;
        // The joint refinement (with a segmentation, the claims are the labels).
        let fixed = segmentation.map(|_| labels.as_slice());
        let mut models: Vec<GenerativeModel> = results.iter().map(|r| r.model.clone()).collect();
        let frames: Vec<Frame> = (0..n_parts)
            .map(|k| Frame::new(&subset(points, &labels, k), results[k].stats.unit_scale))
            .collect();
        let mut joint = Vec::new();
        if n_parts > 1 {
            let before = self.joint_d(points, &models);
            for _ in 0..JOINT_SWEEPS {
                self.sweep(points, &mut models, &frames, fixed, true)?;
            }
            joint = vec![before, self.joint_d(points, &models)];
        }
        let labels = match segmentation {
            Some(s) => s.to_vec(),
            None => nearest_parts(&part_distances(points, &models, DENSE_SAMPLES)),
        };
        for (r, m) in results.iter_mut().zip(&models) {
            r.model = m.clone();
        }
        let model = CompositeModel {
            name: h.name.clone(),
            parts: h
                .parts
                .iter()
                .zip(&models)
                .map(|(p, m)| (p.name.clone(), m.clone()))
                .collect(),
        };
        Ok(CompositeFit {
            model,
            labels,
            parts: results,
            joint_d: joint,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// The composite's D (eq. 5 over the union of the parts, points' units)
    /// at the final sample density.
    fn joint_d(&self, points: &[[f64; 3]], models: &[GenerativeModel]) -> f64 {
        let n = self.fitter.options.final_samples;
        let cm = CompositeModel {
            name: String::new(),
            parts: models.iter().map(|m| (String::new(), m.clone())).collect(),
        };
        joint_rms(points, &cm, n.0 * n.1)
    }

    /// One Gauss–Seidel sweep over the parts (last first: the parts found
    /// later by the initial guess are the ones missing their borders). Each
    /// part's problem holds every point, in its own frame; a point counts
    /// in its data→model half while it is nearer this part than the others
    /// (renewed with the correspondences) or, with `fixed` labels, when it
    /// is labelled this part. `smooth`: the fitter's smoothness term on.
    fn sweep(
        &self,
        points: &[[f64; 3]],
        models: &mut [GenerativeModel],
        frames: &[Frame],
        fixed: Option<&[usize]>,
        smooth: bool,
    ) -> Result<(), FitError> {
        let o = &self.fitter.options;
        let samples = o.final_samples.0 * o.final_samples.1;
        for k in (0..models.len()).rev() {
            let f = frames[k];
            let s2 = f.scale * f.scale;
            let claims: Vec<f64> = match fixed {
                Some(l) => l
                    .iter()
                    .map(|&lk| if lk == k { f64::INFINITY } else { 0.0 })
                    .collect(),
                None => {
                    let others: Vec<GenerativeModel> = models
                        .iter()
                        .enumerate()
                        .filter(|(j, _)| *j != k)
                        .map(|(_, m)| m.clone())
                        .collect();
                    let d = part_distances(points, &others, samples);
                    (0..points.len())
                        .map(|i| d.iter().map(|dj| dj[i]).fold(f64::INFINITY, f64::min) * s2)
                        .collect()
                }
            };
            let cloud =
                Cloud::new(points.iter().map(|p| f.point(p)).collect())?.with_claims(claims);
            let m = f.model_in(&models[k]);
            let (nu, nv) = if o.balanced_samples {
                m.balanced_grid(samples)
            } else {
                o.final_samples
            };
            let h = m.hierarchy.clone();
            let mut p = Problem::new(&cloud, m, nu, nv);
            p.residual = o.final_residual;
            apply_constraints(&mut p, &h);
            let limits = SolveLimits {
                max_outer: o.max_renewals,
                max_inner: o.max_inner,
                tol: o.tolerance,
            };
            if smooth && o.smoothness_k > 0.0 {
                // a = K·Φ0/κ0 (eq. 22), as in the fitter's last stage.
                let corr = p.correspond();
                let phi0 = objective(&p.model, &p.layout, &p.grid, p.cloud, &corr, &p.penalties);
                let kappa0: f64 = p
                    .model
                    .slots
                    .iter()
                    .filter_map(|s| match s {
                        SlotValue::Curve(c) => Some(c.total_curvature(KAPPA_SAMPLES)),
                        _ => None,
                    })
                    .sum();
                if kappa0 > 0.0 {
                    p.penalties.smooth_a = o.smoothness_k * phi0 / kappa0;
                }
            }
            p.solve(o.optimizer, limits);
            let mut out = f.model_out(&p.model);
            out.validate()?;
            models[k] = out;
        }
        Ok(())
    }

    /// Fits every part on its labelled points (recognition included).
    fn fit_parts(
        &self,
        points: &[[f64; 3]],
        labels: &[usize],
        h: &CompositeHierarchy,
    ) -> Result<Vec<FitResult>, FitError> {
        h.parts
            .iter()
            .enumerate()
            .map(|(k, part)| {
                let pts = subset(points, labels, k);
                self.fitter
                    .fit(&pts, &part.hierarchy)
                    .map_err(|e| part_error(&part.name, e))
            })
            .collect()
    }

    /// The split by initial guess (see [`CompositeFitter::fit`]): labels.
    fn initial_guess(
        &self,
        points: &[[f64; 3]],
        h: &CompositeHierarchy,
    ) -> Result<Vec<usize>, FitError> {
        let n_parts = h.parts.len();
        if n_parts == 1 {
            return Ok(vec![0; points.len()]);
        }
        let link = CLUSTER_RADIUS * median_spacing(points);
        let mut open: Vec<usize> = (0..points.len()).collect();
        let mut models: Vec<GenerativeModel> = Vec::new();
        let mut frames: Vec<Frame> = Vec::new();
        for (k, part) in h.parts.iter().enumerate() {
            let pts: Vec<[f64; 3]> = open.iter().map(|&i| points[i]).collect();
            let mut hk = part.hierarchy.clone();
            if let Some(node) = &part.initial_node {
                for slot in hk.slots.iter_mut() {
                    slot.refinable &= node.contains(&slot.name);
                }
            }
            let mut f = self.fitter.clone();
            if k + 1 < n_parts && part.trim > 0.0 {
                f.options.robust = RobustLoss::Trimmed {
                    fraction: part.trim,
                };
            }
            let r = f.fit(&pts, &hk).map_err(|e| part_error(&part.name, e))?;
            frames.push(Frame::new(&pts, r.stats.unit_scale));
            if k + 1 == n_parts {
                models.push(r.model);
                break;
            }
            // The points this part leaves far away — beyond 3 × the RMS
            // residual of its best-fitting (1 − trim) share, and never
            // nearer than 2 % of its size — are the other parts'; of those,
            // the largest connected cluster starts the next part (smaller
            // ones are stray bits near this part's surface).
            let idx = PartIndex::new(&r.model, DENSE_SAMPLES);
            let d: Vec<f64> = pts.par_iter().map(|p| idx.dist2(p).sqrt()).collect();
            let mut sorted = d.clone();
            sorted.sort_by(f64::total_cmp);
            let kept = (((1.0 - part.trim) * sorted.len() as f64) as usize).max(1);
            let rms = (sorted[..kept].iter().map(|x| x * x).sum::<f64>() / kept as f64).sqrt();
            let near = (3.0 * rms).max(0.02 * r.stats.unit_scale);
            let far: Vec<usize> = (0..pts.len()).filter(|&j| d[j] > near).collect();
            let far_pts: Vec<[f64; 3]> = far.iter().map(|&j| pts[j]).collect();
            let next = clusters(&far_pts, link)
                .into_iter()
                .next()
                .unwrap_or_default();
            if next.len() < 10 {
                return Err(FitError::BadPoints(format!(
                    "the initial guess of part `{}` leaves {} points for part `{}`; give a segmentation",
                    part.name,
                    next.len(),
                    h.parts[k + 1].name
                )));
            }
            models.push(r.model);
            open = next.into_iter().map(|j| open[far[j]]).collect();
        }
        // Alternate claims and refits at the parts' initial nodes.
        let samples = self.fitter.options.final_samples.0 * self.fitter.options.final_samples.1;
        let mut labels = nearest_parts(&part_distances(points, &models, samples));
        for _ in 0..ALTERNATION_ROUNDS {
            self.sweep(points, &mut models, &frames, None, false)?;
            let next = nearest_parts(&part_distances(points, &models, samples));
            let changed = next.iter().zip(&labels).filter(|(a, b)| a != b).count();
            labels = next;
            if (changed as f64) < SETTLED * points.len() as f64 {
                break;
            }
        }
        Ok(nearest_parts(&part_distances(
            points,
            &models,
            DENSE_SAMPLES,
        )))
    }
}

/// A part's error, naming the part.
fn part_error(name: &str, e: FitError) -> FitError {
    match e {
        FitError::BadPoints(r) => FitError::BadPoints(format!("part `{name}`: {r}")),
        e => e,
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
    fn clusters_split_separate_pieces_largest_first() {
        // Two lines of points 1 apart, 10 apart from each other.
        let mut pts: Vec<[f64; 3]> = (0..5).map(|i| [i as f64, 0.0, 0.0]).collect();
        pts.extend((0..8).map(|i| [i as f64, 10.0, 0.0]));
        let c = clusters(&pts, 1.5);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0], (5..13).collect::<Vec<_>>());
        assert_eq!(c[1], (0..5).collect::<Vec<_>>());
        assert!(clusters(&pts, 0.5).iter().all(|k| k.len() == 1));
        assert!((median_spacing(&pts) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn part_frames_map_the_surface_by_the_similarity() {
        let m = crate::truth::cup_handle();
        let pts = m.sample_grid(6, 5);
        let f = Frame::new(&pts, 17.0);
        let inside = f.model_in(&m);
        for (p, q) in pts.iter().zip(inside.sample_grid(6, 5)) {
            let want = f.point(p);
            assert!(
                (0..3).all(|k| (want[k] - q[k]).abs() < 1e-9),
                "{want:?} {q:?}"
            );
        }
        let back = f.model_out(&inside);
        for (p, q) in pts.iter().zip(back.sample_grid(6, 5)) {
            assert!((0..3).all(|k| (p[k] - q[k]).abs() < 1e-9));
        }
    }

    #[test]
    fn joint_rms_is_zero_only_on_the_parts() {
        let t = crate::truth::cup();
        let mut pts = t.parts[0].1.sample_grid(80, 80);
        pts.extend(t.parts[1].1.sample_grid(80, 80));
        // Points on the surfaces, 3600 part samples each: D is the spacing.
        let d = joint_rms(&pts, &t, 3600);
        assert!(d < 1.0, "{d}");
        let mut moved = t.clone();
        moved.parts[1].1.translation[0] += 10.0;
        let dm = joint_rms(&pts, &moved, 3600);
        assert!(dm > 3.0 * d, "{dm} vs {d}");
    }

    #[test]
    fn composite_file_errors_are_located() {
        let text = crate::hierarchy_file::BUILTIN_COMPOSITE_FILES[0].1;
        let bad = text.replace("initial_node = [\"scale\"]", "initial_node = [\"size\"]");
        let e = crate::hierarchy_file::parse_composite(&bad, "cup.toml", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("cup.toml:21:") && e.contains("part.body.initial_node"),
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
