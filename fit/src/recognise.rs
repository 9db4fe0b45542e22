//! The whole algorithm of fig. 3: normalise the data, fit the root (step 2),
//! greedy descent through the hierarchy by C = D + N·Q (steps 3–4, eq. 1),
//! refinement with constraints (step 5, eq. 18–19) and smoothness (step 6,
//! eq. 20–22). Results come back in the input's own coordinates.

use std::time::Instant;

use nalgebra::{Matrix3, SymmetricEigen};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::FitError;
use crate::hierarchy::{Constraint, End, GlobalForm, GlobalInit, Hierarchy};
use crate::model::{quat_from_matrix, GenerativeModel, SlotValue};
use crate::objective::{Cloud, Residual, RobustLoss, Weighting};
use crate::optimize::{Optimizer, Problem, SolveLimits, SolveStats};
use crate::spline::BSpline;
use crate::visibility::{Sensor, VisibilityOptions};

mod partial;

/// How recognition walks the hierarchy (steps 3–4 of fig. 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Search {
    /// The paper's: move to the cheapest child while it beats its parent.
    #[default]
    Greedy,
    /// Keep the `width` cheapest nodes of each level and expand them all;
    /// the result is the cheapest node seen.
    Beam { width: usize },
    /// Every reachable set of curves (the paper's future work), level by
    /// level, pruning nodes whose children cannot beat the best cost
    /// (a child costs at least its level × Q, as D ≥ 0). Bounded by
    /// [`FitOptions::max_search_nodes`].
    Exhaustive,
}

impl std::str::FromStr for Search {
    type Err = String;
    /// `greedy`, `beam:K` or `exhaustive`.
    fn from_str(s: &str) -> Result<Search, String> {
        match s {
            "greedy" => Ok(Search::Greedy),
            "exhaustive" => Ok(Search::Exhaustive),
            _ => match s.strip_prefix("beam:").map(str::parse::<usize>) {
                Some(Ok(k)) if k >= 1 => Ok(Search::Beam { width: k }),
                _ => Err(format!(
                    "`{s}`: expected greedy, beam:K (K ≥ 1) or exhaustive"
                )),
            },
        }
    }
}

impl std::str::FromStr for RobustLoss {
    type Err = String;
    /// `none`, `huber:δ` (unit size) or `trim:f` (fraction of the points).
    fn from_str(s: &str) -> Result<RobustLoss, String> {
        let err = || format!("`{s}`: expected none, huber:δ (δ > 0) or trim:f (0 ≤ f < 0.5)");
        if s == "none" {
            return Ok(RobustLoss::None);
        }
        let (kind, val) = s.split_once(':').ok_or_else(err)?;
        let x: f64 = val.parse().map_err(|_| err())?;
        let r = match kind {
            "huber" => RobustLoss::Huber { delta: x },
            "trim" => RobustLoss::Trimmed { fraction: x },
            _ => return Err(err()),
        };
        r.validate().map_err(|_| err())?;
        Ok(r)
    }
}

/// Options of the fitter (the paper's constants are the defaults).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct FitOptions {
    /// Complexity penalty per curve, Q of eq. 1, at unit size.
    pub q: f64,
    /// The fraction of Q charged for a level that frees one held global
    /// ([`crate::hierarchy::GlobalForm::Deferred`]: a superquadric's taper
    /// or bend) instead of adding a curve. The paper's Δ(N) = N·Q counts
    /// levels because each of its levels adds one curve of at least four
    /// control values; such a level adds a single scalar, and at the full Q
    /// a single view's evidence for it (e drops by 0.004–0.007 at unit size
    /// on tapered and bent superquadrics seen 30 %) never pays. 1 charges
    /// it as a curve.
    pub global_level_weight: f64,
    /// Optimiser of every pass.
    pub optimizer: Optimizer,
    /// Model samples (u × v) during recognition (the paper: 64 × 64).
    pub samples: (usize, usize),
    /// Model samples for refinement and smoothing (the final accuracy).
    pub final_samples: (usize, usize),
    /// Spend the same number of samples on a grid with equal spacing in u
    /// and v (measured on the current model) instead of the fixed shape.
    pub balanced_samples: bool,
    /// Interior control points a new child curve gets after its coarse pass.
    pub child_interior_points: usize,
    /// τ of eq. 19 at unit size.
    pub tau: f64,
    /// At most this many control points added to one curve in step 5.
    pub max_refine_points: usize,
    /// Keep the final model below this many parameters.
    pub max_parameters: usize,
    /// K of eq. 22 (0 switches smoothing off). The paper's K = 10
    /// over-smooths with our κ (∫|curvature| per curve, eq. 20): on the
    /// spoon it raised the error from 0.095 % to 0.148 % on clean data and
    /// from 0.17 % to 0.70 % with σ = 0.5 % noise; K = 1 costs
    /// 0.01–0.02 % there and still damps wiggles.
    pub smoothness_k: f64,
    /// Data→model residual of steps 5–6 (recognition always uses eq. 8).
    pub final_residual: Residual,
    /// Correspondence renewals per pass and iterations per frozen solve.
    pub max_renewals: usize,
    pub max_inner: usize,
    /// A pass stops when a renewal improves Φ by less than this fraction
    /// (ten times looser during recognition).
    pub tolerance: f64,
    /// How recognition searches the hierarchy.
    pub search: Search,
    /// Exhaustive search refuses hierarchies with more nodes than this.
    pub max_search_nodes: usize,
    /// With sensors given ([`Fitter::fit_with_sensors`]): leave model
    /// samples no sensor could have seen out of the model→data half of Φ.
    /// None switches it off.
    pub visibility: Option<VisibilityOptions>,
    /// Robust loss on the data→model half (δ at unit size).
    pub robust: RobustLoss,
    /// Compare recognition costs with D's floor (what the true surface
    /// would score: noise, data spacing, sample spacing) taken out in
    /// quadrature, per half of Φ (the default; see `Fitter::measure`);
    /// false gives the paper's C = D + N·Q.
    /// Sparse or noisy data need it: the floor sits in D and eats the Q a
    /// curve must buy (the spoon's depth curve is refused at 1 500 points
    /// or σ = 0.5 % noise with the paper's cost).
    pub floor_corrected_cost: bool,
    /// Roots with the superquadric surface: this many of the best
    /// inside–outside fits ([`crate::superquadric_init`], with the
    /// sensors' free space) join the root candidates, and their taper and
    /// bend estimates start those slots when recognition releases them.
    /// 0 switches it off.
    pub inside_outside_starts: usize,
    /// Roots with the superquadric surface: the probabilistic recovery
    /// ([`crate::superquadric_recovery`]) joins the root candidates; when
    /// it explains the data and they cover at least
    /// [`FitOptions::partial_coverage`] of its surface it is the only one
    /// (the other starts, inside–outside fits included, are not made), and
    /// when they cover less (one side of the object: the symmetric Φ
    /// would shrink the model onto it) its result is the fit. None
    /// switches it off.
    pub recovery: Option<crate::superquadric_recovery::RecoveryOptions>,
    /// Without sensors: the fraction of the recovered surface the data
    /// must cover (a datum within two data spacings and 2σ) for the cloud
    /// to be treated as a whole object (below it: one side, fitted by the
    /// recovery alone).
    pub partial_coverage: f64,
}

/// Data points probed to estimate D's floor.
const FLOOR_PROBES: usize = 3000;

/// Start values per slot for deferred slots when they are released.
type SlotHints = Vec<Option<f64>>;

/// D, its floor F and the error e the cost charges ([`Fitter::measure`]).
type Measured = (f64, f64, f64);

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            q: 0.01,
            global_level_weight: 0.25,
            optimizer: Optimizer::LevenbergMarquardt,
            samples: (64, 64),
            final_samples: (80, 80),
            balanced_samples: true,
            child_interior_points: 5,
            tau: 1e-3,
            max_refine_points: 8,
            max_parameters: 99,
            smoothness_k: 1.0,
            final_residual: Residual::PointToPlane,
            max_renewals: 12,
            max_inner: 6,
            tolerance: 1e-4,
            search: Search::Greedy,
            max_search_nodes: 64,
            visibility: Some(VisibilityOptions::default()),
            robust: RobustLoss::None,
            floor_corrected_cost: true,
            inside_outside_starts: 2,
            recovery: Some(Default::default()),
            partial_coverage: 0.9,
        }
    }
}

/// One node visited during recognition.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RecognitionNode {
    /// Index of the parent node in the tree list (None for the root).
    pub parent: Option<usize>,
    /// Slots that are curves at this node.
    pub curves: Vec<String>,
    /// Level N (refinements from the root: curves and freed globals).
    pub level: usize,
    /// N of Δ(N) = N·Q: the level, with each freed global counted as
    /// [`FitOptions::global_level_weight`] of a curve.
    #[serde(default)]
    pub complexity: f64,
    /// D of eq. 5 at unit size.
    pub d: f64,
    /// D's floor F (what the true surface would score with these data and
    /// samples). 0 when not estimated.
    #[serde(default)]
    pub floor: f64,
    /// C = D + N·Q (eq. 1, N the complexity); with the floor-corrected
    /// cost, C = e + N·Q with e ≤ D the model's error above the floor (per
    /// half of Φ, the larger).
    pub cost: f64,
    /// Free parameters.
    pub parameters: usize,
    pub iterations: usize,
    pub evaluations: usize,
    /// Wall-clock time: shown in summaries but never written to a model
    /// file, so the same fit gives the same bytes from run to run.
    #[serde(skip_serializing, default)]
    pub seconds: f64,
    /// On the chosen path.
    pub chosen: bool,
}

/// Time and work of one stage of the algorithm.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StageStats {
    pub stage: String,
    /// Wall-clock time: shown in summaries but never written to a model
    /// file, so the same fit gives the same bytes from run to run.
    #[serde(skip_serializing, default)]
    pub seconds: f64,
    pub iterations: usize,
    pub evaluations: usize,
    /// D (eq. 5, unit size) after the stage.
    pub d: f64,
}

/// Summary statistics of a fit.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FitStats {
    /// D of eq. 5 in the input's units.
    pub d: f64,
    /// D at unit size (major axis spanning [−1, 1]).
    pub d_unit: f64,
    /// C of the chosen node (eq. 1, unit size).
    pub cost: f64,
    pub points: usize,
    pub parameters: usize,
    pub iterations: usize,
    pub evaluations: usize,
    /// Wall-clock time: shown in summaries but never written to a model
    /// file, so the same fit gives the same bytes from run to run.
    #[serde(skip_serializing, default)]
    pub seconds: f64,
    /// The input's units per unit of the normalised frame (major axis / 2).
    pub unit_scale: f64,
    /// Globals of the result resting on a bound of their valid domain
    /// (e.g. a superquadric's exponent at 2 or a semi-axis at its floor):
    /// the data asked for a shape outside it.
    #[serde(default)]
    pub at_bounds: Vec<String>,
    /// The data covered only part of the model's surface (one view): the
    /// fit is the probabilistic data→model recovery.
    #[serde(default)]
    pub partial_view: bool,
}

/// Everything a fit produces.
#[derive(Clone, Debug)]
pub struct FitResult {
    /// The final model in the input's coordinates.
    pub model: GenerativeModel,
    pub tree: Vec<RecognitionNode>,
    /// The model fitted at each node of `tree` (same order), in the
    /// normalised frame (major axis spanning [−1, 1]); for thumbnails.
    pub node_models: Vec<GenerativeModel>,
    pub stages: Vec<StageStats>,
    pub stats: FitStats,
}

/// The fitter: a configured, reusable object.
#[derive(Clone, Debug, Default)]
pub struct Fitter {
    pub options: FitOptions,
}

/// The data and the per-renewal weighting every problem of one fit shares.
struct Ctx<'a> {
    cloud: &'a Cloud,
    weighting: &'a Weighting,
    /// What the true surface would score (None: the paper's plain cost).
    floor: Option<crate::objective::DataFloor>,
    /// Start values for deferred slots when they are released (per slot),
    /// from the root candidate that won (e.g. an inside–outside fit that
    /// estimated the deformations); None: the hierarchy's held values.
    hints: std::sync::OnceLock<SlotHints>,
    /// A whole-model estimate (unit frame, deferred slots at estimated
    /// values; e.g. the best inside–outside fit): children that release
    /// a deferred slot also start from it, with the parent's structure.
    estimate: Option<GenerativeModel>,
}

impl<'a> Ctx<'a> {
    fn problem(&self, m: GenerativeModel, nu: usize, nv: usize) -> Problem<'a> {
        let mut p = Problem::new(self.cloud, m, nu, nv);
        p.weighting = self.weighting.clone();
        p
    }
}

/// Similarity taking input coordinates to the unit frame: p' = (p − c)·s.
#[derive(Clone, Copy, Debug)]
struct Normalization {
    center: [f64; 3],
    scale: f64,
}

/// The normalisation, the normalised points, the principal axes (major
/// first) and the extents along them.
type Normalized = (Normalization, Vec<[f64; 3]>, [[f64; 3]; 3], [f64; 3]);

impl Normalization {
    /// Moves a model from the unit frame back to the input's:
    /// x = c + (t' + M(q')x0)/s.
    fn restore(&self, m: &mut GenerativeModel) -> Result<(), FitError> {
        let s = self.scale;
        m.translation = [0, 1, 2].map(|k| self.center[k] + m.translation[k] / s);
        m.quaternion = m.quaternion.map(|x| x / s.sqrt());
        m.validate()
    }
}

/// Names of the globals of `m` (in the unit frame) resting on a bound of
/// their slot's valid domain.
fn at_bounds(m: &GenerativeModel) -> Vec<String> {
    m.hierarchy
        .slots
        .iter()
        .zip(&m.slots)
        .filter_map(|(spec, v)| match (spec.bounds, v) {
            (Some([lo, hi]), SlotValue::Global(x)) => {
                let tol = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
                (*x <= lo + tol || *x >= hi - tol).then(|| spec.name.clone())
            }
            _ => None,
        })
        .collect()
}

fn normalize(points: &[[f64; 3]]) -> Result<Normalized, FitError> {
    let n = points.len() as f64;
    let mut c = [0.0; 3];
    for p in points {
        for k in 0..3 {
            c[k] += p[k] / n;
        }
    }
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = nalgebra::Vector3::new(p[0] - c[0], p[1] - c[1], p[2] - c[2]);
        cov += d * d.transpose() / n;
    }
    let eig = SymmetricEigen::new(cov);
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let mut axes = [[0.0; 3]; 3];
    for (k, &i) in idx.iter().enumerate() {
        let v = eig.eigenvectors.column(i);
        axes[k] = [v[0], v[1], v[2]];
    }
    // Extent along the major axis defines the unit size.
    let proj = |p: &[f64; 3]| (0..3).map(|k| (p[k] - c[k]) * axes[0][k]).sum::<f64>();
    let lo = points.iter().map(proj).fold(f64::INFINITY, f64::min);
    let hi = points.iter().map(proj).fold(f64::NEG_INFINITY, f64::max);
    let size = c.iter().map(|x| x.abs()).fold(1.0, f64::max);
    if !(hi - lo > 1e-9 * size) {
        return Err(FitError::BadPoints(
            "all points are (nearly) identical; nothing to fit".into(),
        ));
    }
    let scale = 2.0 / (hi - lo);
    let pts = points
        .iter()
        .map(|p| {
            [
                (p[0] - c[0]) * scale,
                (p[1] - c[1]) * scale,
                (p[2] - c[2]) * scale,
            ]
        })
        .collect();
    // Extents along every axis (unit frame), used for the root's scale.
    let mut ext = [0.0; 3];
    for (k, a) in axes.iter().enumerate() {
        let pr = |p: &[f64; 3]| (0..3).map(|j| (p[j] - c[j]) * a[j]).sum::<f64>() * scale;
        let lo = points.iter().map(pr).fold(f64::INFINITY, f64::min);
        let hi = points.iter().map(pr).fold(f64::NEG_INFINITY, f64::max);
        ext[k] = hi - lo;
    }
    Ok((Normalization { center: c, scale }, pts, axes, ext))
}

fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

impl Fitter {
    pub fn new(options: FitOptions) -> Fitter {
        Fitter { options }
    }

    fn check(&self) -> Result<(), FitError> {
        let o = &self.options;
        let bad = |name, reason: &str| {
            Err(FitError::InvalidOption {
                name,
                reason: reason.into(),
            })
        };
        if !(o.q >= 0.0 && o.q.is_finite()) {
            return bad("q", "must be a finite number ≥ 0");
        }
        if !(o.global_level_weight > 0.0 && o.global_level_weight <= 1.0) {
            return bad("global_level_weight", "must be in (0, 1]");
        }
        if !(o.tau > 0.0) {
            return bad("tau", "must be > 0");
        }
        if o.samples.0 < 4 || o.samples.1 < 4 || o.final_samples.0 < 4 || o.final_samples.1 < 4 {
            return bad("samples", "need at least 4 × 4 model samples");
        }
        if !(o.smoothness_k >= 0.0) {
            return bad("smoothness_k", "must be ≥ 0");
        }
        if o.search == (Search::Beam { width: 0 }) {
            return bad("search", "beam width must be ≥ 1");
        }
        if let Some(v) = &o.visibility {
            v.validate()?;
        }
        o.robust.validate()?;
        Ok(())
    }

    /// Grid dimensions for `m` with the sample budget `n`.
    fn dims(&self, m: &GenerativeModel, n: (usize, usize)) -> (usize, usize) {
        if self.options.balanced_samples {
            m.balanced_grid(n.0 * n.1)
        } else {
            n
        }
    }

    fn limits(&self, outer: usize) -> SolveLimits {
        SolveLimits {
            max_outer: outer,
            max_inner: self.options.max_inner,
            tol: self.options.tolerance,
        }
    }

    /// Recognition only needs coarse curves (§2, step 4): looser stopping.
    fn coarse_limits(&self, outer: usize) -> SolveLimits {
        SolveLimits {
            tol: self.options.tolerance * 10.0,
            ..self.limits(outer)
        }
    }

    /// Refuses exhaustive search over hierarchies with more nodes than
    /// [`FitOptions::max_search_nodes`], before any fitting.
    fn check_search(&self, h: &Hierarchy) -> Result<(), FitError> {
        let o = &self.options;
        if o.search != Search::Exhaustive {
            return Ok(());
        }
        // Nodes it could visit: a slot is held or a curve (2 states), a
        // deferred one held, a free global or a curve (3).
        let refinable = h.slots.iter().filter(|s| s.refinable);
        let three = refinable
            .clone()
            .filter(|s| matches!(s.global, GlobalForm::Deferred(_)))
            .count() as u32;
        let two = refinable.count() as u32 - three;
        let nodes = 2usize
            .checked_pow(two)
            .and_then(|a| 3usize.checked_pow(three).and_then(|b| a.checked_mul(b)));
        if nodes.is_some_and(|n| n <= o.max_search_nodes) {
            return Ok(());
        }
        let count = match three {
            0 => format!("2^{two}"),
            _ => format!("2^{two}·3^{three}"),
        };
        Err(FitError::InvalidOption {
            name: "search",
            reason: format!(
                "exhaustive search over the {} refinable slots of `{}` could visit {count} nodes, more than max_search_nodes = {}; use beam:K",
                two + three,
                h.name,
                o.max_search_nodes
            ),
        })
    }

    /// Recognises and fits a model of `hierarchy` to `points` (fig. 3).
    pub fn fit(&self, points: &[[f64; 3]], hierarchy: &Hierarchy) -> Result<FitResult, FitError> {
        self.fit_with_sensors(points, &[], hierarchy)
    }

    /// Like [`Fitter::fit`], for data taken by known sensors (in the
    /// points' coordinates): with [`FitOptions::visibility`] on, model
    /// samples no sensor could have seen do not count in Φ's model→data
    /// half, so a model fitted to a partial view keeps its unseen shape.
    pub fn fit_with_sensors(
        &self,
        points: &[[f64; 3]],
        sensors: &[Sensor],
        hierarchy: &Hierarchy,
    ) -> Result<FitResult, FitError> {
        self.fit_with_starts(points, sensors, hierarchy, &[])
    }

    /// Like [`Fitter::fit_with_sensors`], with extra root candidates
    /// `starts` (root models of `hierarchy` in the points' coordinates,
    /// e.g. from a hierarchy-specific initialiser or a previous fit) that
    /// compete with the automatic ones in step 2.
    pub fn fit_with_starts(
        &self,
        points: &[[f64; 3]],
        sensors: &[Sensor],
        hierarchy: &Hierarchy,
        starts: &[GenerativeModel],
    ) -> Result<FitResult, FitError> {
        self.check()?;
        for (i, s) in sensors.iter().enumerate() {
            s.validate(i)?;
        }
        hierarchy.compile()?;
        self.check_search(hierarchy)?;
        if points.len() < 10 {
            return Err(FitError::BadPoints(format!(
                "{} points; at least 10 are needed to fit a model",
                points.len()
            )));
        }
        if let Some(i) = points.iter().position(|p| p.iter().any(|x| !x.is_finite())) {
            return Err(FitError::BadPoints(format!(
                "point {i} is not finite: {:?}",
                points[i]
            )));
        }
        let start = Instant::now();
        let (norm, pts, axes, ext) = normalize(points)?;
        let cloud = Cloud::new(pts)?;
        let o = &self.options;
        let weighting = Weighting {
            sensors: sensors
                .iter()
                .map(|s| s.normalized(norm.center, norm.scale))
                .collect(),
            visibility: o.visibility.filter(|_| !sensors.is_empty()),
            robust: o.robust,
        };
        let mut ctx = Ctx {
            cloud: &cloud,
            weighting: &weighting,
            floor: o
                .floor_corrected_cost
                .then(|| cloud.floor_estimate(FLOOR_PROBES)),
            hints: std::sync::OnceLock::new(),
            estimate: None,
        };
        let mut stages = Vec::new();
        let mut tree: Vec<RecognitionNode> = Vec::new();
        let mut node_models: Vec<GenerativeModel> = Vec::new();

        // Step 2: the root, from every distinct initial pose.
        let t0 = Instant::now();
        let recovery = self.recover(hierarchy, &ctx)?;
        // A recovery of the whole object is the root's start: the other
        // starts can only find worse minima of the same error.
        let whole = recovery.as_ref().is_some_and(|r| r.whole);
        let mut candidates = if whole {
            vec![]
        } else {
            root_candidates(hierarchy, &cloud.points, &axes, &ext)?
        };
        // Partial views: also start behind the visible cap.
        if weighting.visibility.is_some() && !whole {
            candidates.extend(behind_view_candidates(
                hierarchy,
                &cloud.points,
                &weighting.sensors,
            )?);
        }
        // Deferred-slot hints of each candidate (None for most).
        let mut hints: Vec<Option<SlotHints>> = vec![None; candidates.len()];
        if let Some(rec) = recovery {
            if rec.partial {
                return self.partial_result(&ctx, rec, norm, points.len(), start);
            }
            candidates.push(rec.model);
            hints.push(None);
        }
        if o.inside_outside_starts > 0 && !whole && crate::superquadric_init::applies_to(hierarchy)
        {
            let fits = crate::superquadric_init::inside_outside_fits(
                &cloud.points,
                &weighting.sensors,
                &candidates,
                &crate::superquadric_init::InsideOutsideOptions::default(),
            );
            for (i, (_, full)) in fits.into_iter().take(o.inside_outside_starts).enumerate() {
                let (root, h) = deferred_held(hierarchy, &full)?;
                if i == 0 {
                    let mut e = root.clone();
                    for (k, x) in h.iter().enumerate() {
                        if let Some(x) = x {
                            e.slots[k] = SlotValue::Global(*x);
                        }
                    }
                    ctx.estimate = Some(e);
                }
                candidates.push(root);
                hints.push(Some(h));
            }
        }
        for m in starts {
            hints.push(None);
            // Into the unit frame: x' = (x − c)·s.
            let mut m = m.clone();
            m.translation = [0, 1, 2].map(|k| (m.translation[k] - norm.center[k]) * norm.scale);
            m.quaternion = m.quaternion.map(|x| x * norm.scale.sqrt());
            m.validate()?;
            candidates.push(m);
        }
        // Choose at the working sample density: D's data→model half carries
        // the grid's spacing (h²/12 per datum, see `measure`), which on a
        // 24 × 24 grid outweighs shape and favours small models — the bowl
        // then starts across its diameter and needs a rotation curve.
        let select_samples = o.samples;
        // A single candidate needs no choosing: the full solve follows.
        let single = candidates.len() == 1;
        let coarse: Vec<(f64, GenerativeModel, SolveStats, Option<SlotHints>)> = candidates
            .into_par_iter()
            .zip(hints)
            .map(|(m, hint)| {
                if single {
                    return (0.0, m, SolveStats::default(), hint);
                }
                let (nu, nv) = self.dims(&m, select_samples);
                let mut p = ctx.problem(m, nu, nv);
                p.solve(o.optimizer, self.coarse_limits(6));
                let (_, d) = p.phi_and_d();
                (d, p.model, p.stats, hint)
            })
            .collect();
        let mut root_stats = SolveStats::default();
        for c in &coarse {
            root_stats += c.2;
        }
        let (_, root, _, hint) = coarse
            .into_iter()
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .expect("at least one root candidate");
        let _ = ctx
            .hints
            .set(hint.unwrap_or_else(|| vec![None; hierarchy.slots.len()]));
        let (nu, nv) = self.dims(&root, o.samples);
        let mut p = ctx.problem(root, nu, nv);
        p.solve(o.optimizer, self.limits(o.max_renewals));
        let (d, floor, error) = self.measure(&ctx, &mut p);
        root_stats += p.stats;
        let current = p.model;
        node_models.push(current.clone());
        tree.push(RecognitionNode {
            parent: None,
            curves: vec![],
            level: 0,
            complexity: 0.0,
            d,
            floor,
            cost: self.cost(error, 0.0),
            parameters: current.parameter_count(),
            iterations: root_stats.iterations,
            evaluations: root_stats.evaluations,
            seconds: t0.elapsed().as_secs_f64(),
            chosen: true,
        });
        stages.push(StageStats {
            stage: "root".into(),
            seconds: t0.elapsed().as_secs_f64(),
            iterations: root_stats.iterations,
            evaluations: root_stats.evaluations,
            d,
        });

        // Steps 3–4: search the hierarchy.
        let t1 = Instant::now();
        let (cur_idx, rec_stats) = self.search(&ctx, hierarchy, &mut tree, &mut node_models)?;
        let current = node_models[cur_idx].clone();
        stages.push(StageStats {
            stage: "recognition".into(),
            seconds: t1.elapsed().as_secs_f64(),
            iterations: rec_stats.iterations,
            evaluations: rec_stats.evaluations,
            d: tree[cur_idx].d,
        });

        // Step 5: refine the curves, impose the constraints.
        let t2 = Instant::now();
        let (nu, nv) = self.dims(&current, o.final_samples);
        let mut p = ctx.problem(current, nu, nv);
        p.residual = o.final_residual;
        self.refine(&mut p);
        apply_constraints(&mut p, hierarchy);
        p.solve(o.optimizer, self.limits(o.max_renewals));
        let (_, d5) = p.phi_and_d();
        stages.push(StageStats {
            stage: "refinement".into(),
            seconds: t2.elapsed().as_secs_f64(),
            iterations: p.stats.iterations,
            evaluations: p.stats.evaluations,
            d: d5,
        });

        // Step 6: smoothness, a = K·Φ0/κ0 (eq. 22).
        let t3 = Instant::now();
        let before = p.stats;
        if o.smoothness_k > 0.0 {
            let corr = p.correspond();
            let phi0 = crate::objective::objective(
                &p.model,
                &p.layout,
                &p.grid,
                p.cloud,
                &corr,
                &p.penalties,
            );
            let kappa0: f64 = p
                .model
                .slots
                .iter()
                .filter_map(|s| match s {
                    SlotValue::Curve(c) => Some(c.total_curvature(crate::objective::KAPPA_SAMPLES)),
                    _ => None,
                })
                .sum();
            if kappa0 > 0.0 {
                p.penalties.smooth_a = o.smoothness_k * phi0 / kappa0;
                p.solve(o.optimizer, self.limits(o.max_renewals));
            }
        }
        let (_, d6) = p.phi_and_d();
        stages.push(StageStats {
            stage: "smoothing".into(),
            seconds: t3.elapsed().as_secs_f64(),
            iterations: p.stats.iterations - before.iterations,
            evaluations: p.stats.evaluations - before.evaluations,
            d: d6,
        });

        let unit = 1.0 / norm.scale;
        let at_bounds = at_bounds(&p.model);
        let mut model = p.model;
        norm.restore(&mut model)?;
        let (iters, evals) = stages
            .iter()
            .fold((0, 0), |a, s| (a.0 + s.iterations, a.1 + s.evaluations));
        let stats = FitStats {
            d: d6 * unit,
            d_unit: d6,
            cost: tree[cur_idx].cost,
            points: points.len(),
            parameters: model.parameter_count(),
            iterations: iters,
            evaluations: evals,
            seconds: start.elapsed().as_secs_f64(),
            unit_scale: unit,
            at_bounds,
            partial_view: false,
        };
        Ok(FitResult {
            model,
            tree,
            node_models,
            stages,
            stats,
        })
    }

    /// Steps 3–4 from the root (tree node 0): greedy, beam or exhaustive
    /// search by C = D + N·Q (eq. 1). Appends every fitted node to `tree`
    /// and `models`, marks the path to the chosen node, returns its index.
    fn search(
        &self,
        ctx: &Ctx,
        h: &Hierarchy,
        tree: &mut Vec<RecognitionNode>,
        models: &mut Vec<GenerativeModel>,
    ) -> Result<(usize, SolveStats), FitError> {
        let o = &self.options;
        let width = match o.search {
            Search::Greedy => 1,
            Search::Beam { width } => width,
            Search::Exhaustive => usize::MAX,
        };
        // Node labels: curves and released deferred globals (`taper (global)`).
        let curve_set = |m: &GenerativeModel| {
            let mut c = m.node_names();
            c.sort();
            c
        };
        let mut seen: std::collections::HashSet<Vec<String>> = std::collections::HashSet::new();
        seen.insert(curve_set(&models[0]));
        let mut stats = SolveStats::default();
        let mut best = 0usize;
        // The cheapest step any node can take (for beam pruning).
        let cheapest_step = if h
            .slots
            .iter()
            .any(|s| matches!(s.global, GlobalForm::Deferred(_)))
        {
            o.global_level_weight
        } else {
            1.0
        };
        let mut frontier = vec![0usize];
        loop {
            // Children of the frontier (cheapest parent first). A set of
            // curves reached from several parents is fitted from each and
            // the cheapest fit kept: the cheaper parent is not always the
            // better start (the demo banana's rotation + scale +
            // cross_section fitted from scale + cross_section ended 0.0003
            // above greedy's fit from rotation + scale, and beam:2 lost to
            // greedy). A parent whose children cost at least N·Q (its
            // complexity plus the cheapest step) cannot beat the best node:
            // pruned (not for greedy, which compares with the parent only).
            let best_cost = tree[best].cost;
            let mut jobs: Vec<(usize, usize)> = Vec::new();
            let mut job_sets: Vec<Vec<String>> = Vec::new();
            let mut level_sets: std::collections::HashSet<Vec<String>> =
                std::collections::HashSet::new();
            for &pi in &frontier {
                if o.search != Search::Greedy
                    && (tree[pi].complexity + cheapest_step) * o.q >= best_cost
                {
                    continue;
                }
                let pm = &models[pi];
                for (k, spec) in h.slots.iter().enumerate() {
                    if !spec.refinable
                        || !matches!(pm.slots[k], SlotValue::Global(_))
                        || !h.may_refine(k, pm)
                    {
                        continue;
                    }
                    let Ok(child) = pm.refined_child(k) else {
                        continue;
                    };
                    let set = curve_set(&child);
                    if !seen.contains(&set) {
                        level_sets.insert(set.clone());
                        jobs.push((pi, k));
                        job_sets.push(set);
                    }
                }
            }
            if jobs.is_empty() {
                break;
            }
            // Children of one parent share one grid, so their D compare fairly.
            let dims: Vec<(usize, usize)> = jobs
                .iter()
                .map(|&(pi, _)| self.dims(&models[pi], o.samples))
                .collect();
            let results: Vec<(GenerativeModel, Measured, SolveStats, f64)> = jobs
                .par_iter()
                .zip(dims.par_iter())
                .map(|(&(pi, k), &d)| {
                    let tk = Instant::now();
                    let (m, dd, st) = self.fit_child(ctx, &models[pi], k, d);
                    (m, dd, st, tk.elapsed().as_secs_f64())
                })
                .collect();
            seen.extend(level_sets);
            // Per set of curves, the cheapest of its fits (first on ties:
            // jobs are in frontier order, so deterministic).
            let mut keep: std::collections::HashMap<&[String], usize> =
                std::collections::HashMap::new();
            // Same set, same steps: the complexity is the set's.
            let complexity: Vec<f64> = jobs
                .iter()
                .map(|&(pi, k)| tree[pi].complexity + self.step_weight(&models[pi], k))
                .collect();
            for (j, (r, set)) in results.iter().zip(&job_sets).enumerate() {
                let cost = self.cost(r.1 .2, complexity[j]);
                match keep.entry(set.as_slice()) {
                    std::collections::hash_map::Entry::Vacant(e) => {
                        e.insert(j);
                    }
                    std::collections::hash_map::Entry::Occupied(mut e) => {
                        let kept = &results[*e.get()];
                        if cost < self.cost(kept.1 .2, complexity[*e.get()]) {
                            e.insert(j);
                        }
                    }
                }
            }
            let kept: std::collections::HashSet<usize> = keep.into_values().collect();
            let mut level_nodes = Vec::new();
            for (j, ((m, (d, floor, error), st, secs), &(pi, _))) in
                results.into_iter().zip(&jobs).enumerate()
            {
                stats += st;
                if !kept.contains(&j) {
                    continue;
                }
                tree.push(RecognitionNode {
                    parent: Some(pi),
                    curves: m.node_names(),
                    level: tree[pi].level + 1,
                    complexity: complexity[j],
                    d,
                    floor,
                    cost: self.cost(error, complexity[j]),
                    parameters: m.parameter_count(),
                    iterations: st.iterations,
                    evaluations: st.evaluations,
                    seconds: secs,
                    chosen: false,
                });
                models.push(m);
                level_nodes.push(tree.len() - 1);
            }
            // Cheapest first; ties by order of creation (deterministic).
            level_nodes.sort_by(|&a, &b| tree[a].cost.total_cmp(&tree[b].cost).then(a.cmp(&b)));
            let cheapest = level_nodes[0];
            if o.search == Search::Greedy {
                if tree[cheapest].cost < tree[best].cost {
                    best = cheapest;
                    frontier = vec![cheapest];
                    continue;
                }
                break;
            }
            if tree[cheapest].cost < tree[best].cost {
                best = cheapest;
            }
            level_nodes.truncate(width);
            frontier = level_nodes;
        }
        let mut i = Some(best);
        while let Some(k) = i {
            tree[k].chosen = true;
            i = tree[k].parent;
        }
        Ok((best, stats))
    }

    /// Step 3 for one child: the new curve starts as the parent's constant,
    /// a coarse pass, interior control points where |E_u| is large, a pass.
    fn fit_child(
        &self,
        ctx: &Ctx,
        parent: &GenerativeModel,
        k: usize,
        dims: (usize, usize),
    ) -> (GenerativeModel, Measured, SolveStats) {
        let o = &self.options;
        let spec = &parent.hierarchy.slots[k];
        // A curve (or a released deferred global: then no knots are added).
        let mut m = parent.refined_child(k).expect("child of a valid model");
        if let (GlobalForm::Deferred(_), Some(Some(x))) =
            (&spec.global, ctx.hints.get().and_then(|h| h.get(k)))
        {
            m.slots[k] = SlotValue::Global(*x);
        }
        let mut p = ctx.problem(m, dims.0, dims.1);
        p.solve(o.optimizer, self.coarse_limits(o.max_renewals / 2));
        let (eu, _) = p.curve_errors();
        if let (Some(e), SlotValue::Curve(c)) = (&eu[k], &mut p.model.slots[k]) {
            let ts = if spec.param == crate::hierarchy::Param::U {
                &p.grid.us
            } else {
                &p.grid.vs
            };
            insert_equidistributed(c, ts, e, o.child_interior_points);
        }
        p.rebuild();
        p.solve(o.optimizer, self.coarse_limits(o.max_renewals));
        let m = self.measure(ctx, &mut p);
        // Releasing a deferred global: also start from the whole-model
        // estimate (the parent's drift at coarser levels may have left its
        // basin), when the parent holds globals only; keep the better.
        if let (GlobalForm::Deferred(_), Some(e)) = (&spec.global, &ctx.estimate) {
            let child = &p.model;
            if child
                .slots
                .iter()
                .all(|s| matches!(s, SlotValue::Global(_)))
            {
                let mut alt = child.clone();
                for (j, sp) in child.hierarchy.slots.iter().enumerate() {
                    if matches!(sp.global, GlobalForm::Free(_)) {
                        alt.slots[j] = e.slots[j].clone();
                    }
                }
                alt.translation = e.translation;
                alt.quaternion = e.quaternion;
                let mut q = ctx.problem(alt, dims.0, dims.1);
                q.solve(o.optimizer, self.coarse_limits(o.max_renewals));
                let ma = self.measure(ctx, &mut q);
                let mut stats = p.stats;
                stats += q.stats;
                if ma.2 < m.2 {
                    return (q.model, ma, stats);
                }
                return (p.model, m, stats);
            }
        }
        (p.model, m, p.stats)
    }

    /// D of eq. 5 at the current model, its floor F (the D the true
    /// surface itself would score with these data and this sample grid:
    /// noise along the normal and the data's spacing for the model→data
    /// half; noise and the grid's spacing for the data→model half), and the
    /// model's error e that the cost charges (D itself without a floor).
    fn measure(&self, ctx: &Ctx, p: &mut Problem) -> Measured {
        let (phi_m, n_model, phi_d, n_data) = p.phi_halves();
        let n = (n_model + n_data).max(1) as f64;
        let d = ((phi_m + phi_d) / n).sqrt();
        let Some(fl) = ctx.floor else {
            return (d, 0.0, d);
        };
        let (fm2, fd2) = (fl.surface_nn2, fl.noise2 + p.sample_spacing_floor());
        let f2 = (n_model as f64 * fm2 + n_data as f64 * fd2) / n;
        // Errors add in squares, so each half's excess over its own floor
        // estimates the model's squared error e². Noise along the normal
        // hides an offset smaller than σ from the model→data half (the
        // nearest datum is one the noise moved toward the model), so there
        // the data→model half sees more; without noise the halves agree.
        // Each is a lower bound in its own way: the larger is taken, but
        // never above D (the paper's charge), so e = D as the floor → 0
        // (the larger half always exceeds the pooled D² then).
        let em2 = phi_m / n_model.max(1) as f64 - fm2;
        let ed2 = phi_d / n_data.max(1) as f64 - fd2;
        // min/max rather than clamp: a non-finite D (a diverged model) must
        // reach the caller's checks, not panic here.
        (d, f2.sqrt(), em2.max(ed2).min(d * d).max(0.0).sqrt())
    }

    /// C of eq. 1 with the error e from [`Fitter::measure`] in place of D
    /// (they agree without a floor): a floor F (noise, sparse data) in D
    /// shrinks the drop a curve buys from e to √(F² + e²) − F, and the
    /// paper's Q would refuse curves the data clearly need.
    fn cost(&self, error: f64, complexity: f64) -> f64 {
        error + complexity * self.options.q
    }

    /// What refining slot `k` of `parent` adds to N: 1 for a curve,
    /// [`FitOptions::global_level_weight`] for freeing a held global.
    fn step_weight(&self, parent: &GenerativeModel, k: usize) -> f64 {
        match parent.hierarchy.slots[k].global {
            GlobalForm::Deferred(_) => self.options.global_level_weight,
            _ => 1.0,
        }
    }

    /// Step 5's refinement: Nc = E/τ new control points per curve (eq. 18–19),
    /// equidistributing |E_u|, within the parameter budget.
    fn refine(&self, p: &mut Problem) {
        let o = &self.options;
        let (eu, n_total) = p.curve_errors();
        let mut budget = o.max_parameters.saturating_sub(p.model.parameter_count());
        let mut wants: Vec<(usize, usize)> = Vec::new();
        for (k, e) in eu.iter().enumerate() {
            let Some(e) = e else { continue };
            let total: f64 = e.iter().map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt()).sum();
            let big_e = total / n_total as f64;
            let nc = ((big_e / o.tau).floor() as usize).min(o.max_refine_points);

            wants.push((k, nc));
        }
        for (k, nc) in wants {
            let spec = &p.model.hierarchy.slots[k].clone();
            let nc = nc.min(budget / spec.dim);
            if nc == 0 {
                continue;
            }
            let ts = if spec.param == crate::hierarchy::Param::U {
                p.grid.us.clone()
            } else {
                p.grid.vs.clone()
            };
            if let SlotValue::Curve(c) = &mut p.model.slots[k] {
                let before = c.len();
                insert_equidistributed(c, &ts, eu[k].as_ref().expect("curve"), nc);
                budget -= (c.len() - before) * spec.dim;
            }
        }
        p.rebuild();
    }
}

/// Inserts `n` knots where the cumulative |E_u| crosses equal fractions, so
/// the segments between them carry equal error (§3.3).
fn insert_equidistributed(c: &mut BSpline, ts: &[f64], e: &[[f64; 2]], n: usize) {
    let mag: Vec<f64> = e
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt())
        .collect();
    let mut cum = vec![0.0; ts.len()];
    for i in 1..ts.len() {
        cum[i] = cum[i - 1] + 0.5 * (mag[i] + mag[i - 1]) * (ts[i] - ts[i - 1]);
    }
    let total = *cum.last().unwrap_or(&0.0);
    for j in 1..=n {
        let target = j as f64 / (n + 1) as f64;
        let t = if total > 0.0 {
            let want = target * total;
            let i = cum.partition_point(|&c| c < want).clamp(1, ts.len() - 1);
            let f = if cum[i] > cum[i - 1] {
                (want - cum[i - 1]) / (cum[i] - cum[i - 1])
            } else {
                0.5
            };
            ts[i - 1] + f * (ts[i] - ts[i - 1])
        } else {
            target
        };
        // Keep knots apart so the basis stays well conditioned.
        let min_gap = 0.25 / (c.len() as f64 + n as f64);
        let mut t = t;
        for _ in 0..8 {
            match c.knots.iter().find(|&&k| (k - t).abs() < min_gap) {
                Some(&k) => {
                    // Move to the middle of the larger neighbouring gap.
                    let lo = c
                        .knots
                        .iter()
                        .cloned()
                        .filter(|&x| x < k)
                        .fold(0.0, f64::max);
                    let hi = c
                        .knots
                        .iter()
                        .cloned()
                        .filter(|&x| x > k)
                        .fold(1.0, f64::min);
                    t = if k - lo > hi - k {
                        0.5 * (lo + k)
                    } else {
                        0.5 * (k + hi)
                    };
                }
                None => break,
            }
        }
        if c.knots.iter().all(|&k| (k - t).abs() >= min_gap * 0.5) {
            c.insert_knot(t);
        }
    }
}

/// Applies the hierarchy's constraints: end values are set and held fixed,
/// slopes and positivity become penalties.
pub(crate) fn apply_constraints(p: &mut Problem, h: &Hierarchy) {
    let mut pens = Vec::new();
    for con in &h.constraints {
        match con {
            Constraint::EndValue { slot, at, value } => {
                let Some(k) = h.slot_index(slot) else {
                    continue;
                };
                let Some(o) = p.layout.slot_param[k] else {
                    continue;
                };
                if let SlotValue::Curve(c) = &mut p.model.slots[k] {
                    if c.closed {
                        continue;
                    }
                    let n = c.len();
                    let ends: &[usize] = match at {
                        End::Start => &[0],
                        End::End => &[n - 1],
                        End::Both => &[0, n - 1],
                    };
                    for &i in ends {
                        c.control[i * c.dim] = *value;
                        p.layout.fixed[o + i * c.dim] = true;
                    }
                }
            }
            other => pens.push(other.clone()),
        }
    }
    p.penalties.constraints = pens;
}

/// Initial root models: the data's principal axes, each in turn as the
/// model's major axis, with every proper axis flip not made equivalent by
/// the root's symmetries.
fn root_candidates(
    h: &Hierarchy,
    pts: &[[f64; 3]],
    axes: &[[f64; 3]; 3],
    ext: &[f64; 3],
) -> Result<Vec<GenerativeModel>, FitError> {
    let mut flips: Vec<[i8; 3]> = Vec::new();
    for s in 0..8u8 {
        let f = [
            1 - 2 * (s & 1) as i8,
            1 - 2 * ((s >> 1) & 1) as i8,
            1 - 2 * ((s >> 2) & 1) as i8,
        ];
        if f[0] * f[1] * f[2] != 1 {
            continue;
        }
        let equivalent = flips.iter().any(|g| {
            let prod = [f[0] * g[0], f[1] * g[1], f[2] * g[2]];
            h.symmetries.contains(&prod)
        });
        if !equivalent {
            flips.push(f);
        }
    }
    let mut out = Vec::new();
    let mut orders: Vec<[usize; 3]> = Vec::new();
    for major in 0..if h.try_every_axis { 3 } else { 1 } {
        let rest: Vec<usize> = (0..3).filter(|&a| a != major).collect();
        orders.push([major, rest[0], rest[1]]);
    }
    for order in orders {
        for f in &flips {
            // Column principal_axes[k] of R is ±(data axis order[k]).
            let mut r = [[0.0; 3]; 3];
            for k in 0..3 {
                let ca = h.principal_axes[k];
                for row in 0..3 {
                    r[row][ca] = axes[order[k]][row] * f[ca] as f64;
                }
            }
            if det3(&r) < 0.0 {
                // Data axes from the eigen-solver may be left-handed.
                for row in r.iter_mut() {
                    row[h.principal_axes[2]] = -row[h.principal_axes[2]];
                }
            }
            let scale = (ext[order[0]] / h.major_length).max(1e-6);
            let mut m = GenerativeModel::root(h.clone())?;
            // Spreads of the data along each canonical axis, canonical units.
            let mut sigma = [0.0; 3];
            for k in 0..3 {
                let a = axes[order[k]];
                let var = pts
                    .iter()
                    .map(|p| (p[0] * a[0] + p[1] * a[1] + p[2] * a[2]).powi(2))
                    .sum::<f64>()
                    / pts.len() as f64;
                sigma[h.principal_axes[k]] = var.sqrt() / scale;
            }
            for (spec, val) in h.slots.iter().zip(m.slots.iter_mut()) {
                if let GlobalForm::Free(GlobalInit::Spread { axes, factor }) = &spec.global {
                    let ms = axes.iter().map(|&a| sigma[a.min(2)].powi(2)).sum::<f64>()
                        / axes.len().max(1) as f64;
                    *val = SlotValue::Global(factor * ms.sqrt().max(1e-3));
                }
            }
            let q = quat_from_matrix(r).map(|x| x * scale.sqrt());
            m.quaternion = q;
            // Centre the model's samples on the data's centroid (the origin).
            let c = m
                .sample_grid(12, 12)
                .iter()
                .fold([0.0; 3], |a, x| [a[0] + x[0], a[1] + x[1], a[2] + x[2]]);
            m.translation = [-c[0] / 144.0, -c[1] / 144.0, -c[2] / 144.0];
            m.validate()?;
            out.push(m);
        }
    }
    Ok(out)
}

/// A root of `h` from a model whose deferred slots were fitted too: the
/// deferred slots go back to their held values, which are returned as
/// hints (per slot) for when they are released.
fn deferred_held(
    h: &Hierarchy,
    full: &GenerativeModel,
) -> Result<(GenerativeModel, SlotHints), FitError> {
    let mut root = full.clone();
    root.hierarchy = h.clone();
    let mut hints = vec![None; h.slots.len()];
    for (k, spec) in h.slots.iter().enumerate() {
        if let (GlobalForm::Deferred(x), SlotValue::Global(v)) = (&spec.global, &full.slots[k]) {
            hints[k] = Some(*v);
            root.slots[k] = SlotValue::Global(*x);
        }
    }
    root.validate()?;
    Ok((root, hints))
}

/// Inside–outside fits of a superquadric root (see
/// [`crate::superquadric_init`]) to `points` seen by `sensors`, from the
/// fitter's principal-axis and behind-the-view starts, in the points'
/// coordinates, best (lowest RMS radial distance) first. Empty for
/// hierarchies without the superquadric surface.
pub fn superquadric_starts(
    points: &[[f64; 3]],
    sensors: &[Sensor],
    h: &Hierarchy,
    opts: &crate::superquadric_init::InsideOutsideOptions,
) -> Result<Vec<(f64, GenerativeModel)>, FitError> {
    if !crate::superquadric_init::applies_to(h) {
        return Ok(vec![]);
    }
    let (norm, pts, axes, ext) = normalize(points)?;
    let sens: Vec<Sensor> = sensors
        .iter()
        .map(|s| s.normalized(norm.center, norm.scale))
        .collect();
    let mut starts = root_candidates(h, &pts, &axes, &ext)?;
    starts.extend(behind_view_candidates(h, &pts, &sens)?);
    let mut out = crate::superquadric_init::inside_outside_fits(&pts, &sens, &starts, opts);
    for (c, m) in &mut out {
        *c /= norm.scale;
        m.translation = [0, 1, 2].map(|k| norm.center[k] + m.translation[k] / norm.scale);
        m.quaternion = m.quaternion.map(|x| x / norm.scale.sqrt());
    }
    Ok(out)
}

/// Sensors whose line of sight seeds [`behind_view_candidates`] (each adds
/// `VIEW_DEPTHS.len()` completions × the root's axis orders).
const MAX_VIEW_SENSORS: usize = 4;

/// Where the object's centre may lie behind the centroid of a one-sided
/// view, as fractions of the view's lateral radius. A sphere of radius r
/// showing a cap of a fraction k < ½ of its area has its centre r(1 − k)
/// behind the cap's centroid and a lateral radius r·√(1 − (1 − 2k)²):
/// 0.5 radii for k = ½, 0.76 for k = 0.3, 1.19 for k = 0.15. The fractions
/// bracket that range; the fit chooses among them by D.
const VIEW_DEPTHS: [f64; 3] = [0.5, 0.8, 1.1];

/// Initial root models for data seen from one side (unit frame, centroid
/// at the origin): a sensor sees only the near side of an object, so the
/// data's centroid lies in front of the object's centre and its spread
/// along the line of sight is far less than the object's. For each sensor
/// and each assumed depth δ of the centre behind the centroid along the
/// line of sight v, the data are completed by their mirror image in the
/// plane through the centroid + δ·v perpendicular to v, and the usual
/// principal-axis candidates ([`root_candidates`]) are built from that
/// completed cloud. The completion is only a guess for the start; the fit
/// itself sees the real data. None for roots that are not mirror-symmetric.
fn behind_view_candidates(
    h: &Hierarchy,
    pts: &[[f64; 3]],
    sensors: &[Sensor],
) -> Result<Vec<GenerativeModel>, FitError> {
    // The view's direction in the object's frame is unknown, so completing
    // by a mirror image is consistent with the root only if the root is
    // mirror-symmetric in each of its canonical planes (an ellipsoid, a
    // superquadric; not a spoon, whose bowl is one-sided in depth).
    let mirror_symmetric = (0..3).all(|k| {
        let mut f = [1i8; 3];
        f[k] = -1;
        h.symmetries.contains(&f)
    });
    let mut out = Vec::new();
    if !mirror_symmetric {
        return Ok(out);
    }
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    for s in sensors.iter().take(MAX_VIEW_SENSORS) {
        // Line of sight from the sensor to the data's centroid (the origin).
        let l = dot(s.origin, s.origin).sqrt();
        if !(l > 1e-9) {
            continue;
        }
        let v = s.origin.map(|x| -x / l);
        // Lateral radius: a uniform disc of radius R has RMS radius R/√2.
        let ms = pts
            .iter()
            .map(|p| {
                let d = dot(*p, v);
                dot(*p, *p) - d * d
            })
            .sum::<f64>()
            / pts.len() as f64;
        let radius = (2.0 * ms).sqrt();
        for f in VIEW_DEPTHS {
            let delta = f * radius;
            let mut completed = pts.to_vec();
            completed.extend(pts.iter().map(|p| {
                let k = 2.0 * (dot(*p, v) - delta);
                [p[0] - k * v[0], p[1] - k * v[1], p[2] - k * v[2]]
            }));
            let (n, cpts, axes, ext) = normalize(&completed)?;
            for mut m in root_candidates(h, &cpts, &axes, &ext)? {
                // From the completed cloud's unit frame back to the data's:
                // x = c + x'/s.
                let t = m.translation;
                m.translation = [0, 1, 2].map(|k| n.center[k] + t[k] / n.scale);
                m.quaternion = m.quaternion.map(|x| x / n.scale.sqrt());
                m.validate()?;
                out.push(m);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` points of a Fibonacci sphere (area-uniform) scaled to `axes`.
    fn fibonacci_ellipsoid(n: usize, axes: [f64; 3]) -> Vec<[f64; 3]> {
        (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let a = i as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
                let s = (1.0 - z * z).sqrt();
                [axes[0] * s * a.cos(), axes[1] * s * a.sin(), axes[2] * z]
            })
            .collect()
    }

    /// The data→model half's grid floor is what the true surface itself
    /// scores on dense noise-free data: on a sphere and a flat ellipsoid,
    /// whose rings shrink toward the poles. Measured: within 0.1 % and 2 %;
    /// the former mean-spacing floor was 1.38× and 1.24× low.
    #[test]
    fn sample_spacing_floor_is_what_the_true_surface_scores() {
        use crate::truth::{superquadric_with, SuperquadricShape};
        for axes in [[1.0, 1.0, 1.0], [0.4, 0.7, 1.0]] {
            let shape = SuperquadricShape {
                eps: [1.0, 1.0],
                axes,
                taper: 0.0,
                bend: [0.0, 0.0],
            };
            let m = superquadric_with(&shape, [0.0; 3], [1.0, 0.0, 0.0, 0.0]);
            // Area-uniform on the sphere, mapped onto the ellipsoid (close
            // enough to area-uniform for a spacing check).
            let cloud = Cloud::new(fibonacci_ellipsoid(20_000, axes)).unwrap();
            let mut p = Problem::new(&cloud, m, 64, 64);
            let (_, _, phi_d, n_d) = p.phi_halves();
            let scored = phi_d / n_d as f64;
            let floor = p.sample_spacing_floor();
            assert!(
                (floor / scored - 1.0).abs() < 0.05,
                "axes {axes:?}: floor {floor:.3e}, true surface {scored:.3e}"
            );
        }
    }

    #[test]
    fn global_level_weight_outside_zero_to_one_is_refused() {
        let pts: Vec<[f64; 3]> = (0..50)
            .map(|i| [i as f64, (i * i % 7) as f64, 0.5])
            .collect();
        let h = crate::hierarchy::builtin::by_name("superquadric").unwrap();
        for w in [0.0, -0.5, 1.5, f64::NAN] {
            let f = Fitter::new(FitOptions {
                global_level_weight: w,
                ..FitOptions::default()
            });
            match f.fit(&pts, &h) {
                Err(FitError::InvalidOption { name, .. }) => {
                    assert_eq!(name, "global_level_weight")
                }
                other => panic!("weight {w}: {:?}", other.map(|r| r.stats)),
            }
        }
    }

    /// Seen from one side, a sphere's cap has its centroid well in front of
    /// the centre; one of the behind-the-view candidates starts near the
    /// true centre with about the true radius, the ordinary ones do not.
    #[test]
    fn behind_view_candidates_start_behind_a_one_sided_cap() {
        let h = crate::hierarchy::builtin::by_name("superquadric").unwrap();
        let (r, sensor) = (1.0, [0.3, -0.4, 4.0]);
        // Front-facing points of a Fibonacci sphere (area-uniform).
        let cap: Vec<[f64; 3]> = fibonacci_ellipsoid(2000, [r; 3])
            .into_iter()
            .filter(|p| {
                let d = [sensor[0] - p[0], sensor[1] - p[1], sensor[2] - p[2]];
                p[0] * d[0] + p[1] * d[1] + p[2] * d[2] > 0.0
            })
            .collect();
        let m = cap.len() as f64;
        let c = cap.iter().fold([0.0; 3], |a, p| {
            [a[0] + p[0] / m, a[1] + p[1] / m, a[2] + p[2] / m]
        });
        let pts: Vec<[f64; 3]> = cap.iter().map(|p| [0, 1, 2].map(|k| p[k] - c[k])).collect();
        let centre = c.map(|x| -x);
        let s = Sensor::at([0, 1, 2].map(|k| sensor[k] - c[k]));
        let err = |m: &GenerativeModel| {
            let t = m.translation;
            let e = [0, 1, 2].map(|k| t[k] - centre[k]);
            (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
        };
        let behind = behind_view_candidates(&h, &pts, std::slice::from_ref(&s)).unwrap();
        assert_eq!(behind.len(), VIEW_DEPTHS.len() * 3);
        let best = behind.iter().map(err).fold(f64::INFINITY, f64::min);
        assert!(best < 0.15 * r, "closest behind-view centre {best}");
        // The ordinary principal-axis start sits on the cap's centroid.
        assert!(
            err(&root_candidates(
                &h,
                &pts,
                &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                &[2.0; 3]
            )
            .unwrap()[0])
                > 0.5 * r
        );
        // Not for roots without mirror symmetry in every canonical plane.
        let spoon = crate::hierarchy::builtin::by_name("spoon").unwrap();
        assert!(behind_view_candidates(&spoon, &pts, &[s])
            .unwrap()
            .is_empty());
    }
}
