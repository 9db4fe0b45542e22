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
use crate::objective::{Cloud, Residual};
use crate::optimize::{Optimizer, Problem, SolveLimits, SolveStats};
use crate::spline::BSpline;

/// Options of the fitter (the paper's constants are the defaults).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FitOptions {
    /// Complexity penalty per curve, Q of eq. 1, at unit size.
    pub q: f64,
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
    /// K of eq. 22 (0 switches smoothing off).
    pub smoothness_k: f64,
    /// Data→model residual of steps 5–6 (recognition always uses eq. 8).
    pub final_residual: Residual,
    /// Correspondence renewals per pass and iterations per frozen solve.
    pub max_renewals: usize,
    pub max_inner: usize,
    /// A pass stops when a renewal improves Φ by less than this fraction
    /// (ten times looser during recognition).
    pub tolerance: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            q: 0.01,
            optimizer: Optimizer::LevenbergMarquardt,
            samples: (64, 64),
            final_samples: (80, 80),
            balanced_samples: true,
            child_interior_points: 5,
            tau: 1e-3,
            max_refine_points: 8,
            max_parameters: 99,
            smoothness_k: 10.0,
            final_residual: Residual::PointToPlane,
            max_renewals: 12,
            max_inner: 6,
            tolerance: 1e-4,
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
    /// Level N (number of curves).
    pub level: usize,
    /// D of eq. 5 at unit size.
    pub d: f64,
    /// C = D + N·Q (eq. 1).
    pub cost: f64,
    /// Free parameters.
    pub parameters: usize,
    pub iterations: usize,
    pub evaluations: usize,
    pub seconds: f64,
    /// On the chosen path.
    pub chosen: bool,
}

/// Time and work of one stage of the algorithm.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StageStats {
    pub stage: String,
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
    pub seconds: f64,
    /// The input's units per unit of the normalised frame (major axis / 2).
    pub unit_scale: f64,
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

/// Similarity taking input coordinates to the unit frame: p' = (p − c)·s.
#[derive(Clone, Copy, Debug)]
struct Normalization {
    center: [f64; 3],
    scale: f64,
}

/// The normalisation, the normalised points, the principal axes (major
/// first) and the extents along them.
type Normalized = (Normalization, Vec<[f64; 3]>, [[f64; 3]; 3], [f64; 3]);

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
        if !(o.tau > 0.0) {
            return bad("tau", "must be > 0");
        }
        if o.samples.0 < 4 || o.samples.1 < 4 || o.final_samples.0 < 4 || o.final_samples.1 < 4 {
            return bad("samples", "need at least 4 × 4 model samples");
        }
        if !(o.smoothness_k >= 0.0) {
            return bad("smoothness_k", "must be ≥ 0");
        }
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

    /// Recognises and fits a model of `hierarchy` to `points` (fig. 3).
    pub fn fit(&self, points: &[[f64; 3]], hierarchy: &Hierarchy) -> Result<FitResult, FitError> {
        self.check()?;
        hierarchy.compile()?;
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
        let mut stages = Vec::new();
        let mut tree: Vec<RecognitionNode> = Vec::new();
        let mut node_models: Vec<GenerativeModel> = Vec::new();

        // Step 2: the root, from every distinct initial pose.
        let t0 = Instant::now();
        let candidates = root_candidates(hierarchy, &cloud.points, &axes, &ext)?;
        let coarse: Vec<(f64, GenerativeModel, SolveStats)> = candidates
            .into_par_iter()
            .map(|m| {
                let (nu, nv) = self.dims(&m, (24, 24));
                let mut p = Problem::new(&cloud, m, nu, nv);
                p.solve(o.optimizer, self.coarse_limits(6));
                let (_, d) = p.phi_and_d();
                (d, p.model, p.stats)
            })
            .collect();
        let mut root_stats = SolveStats::default();
        for c in &coarse {
            root_stats += c.2;
        }
        let (_, root, _) = coarse
            .into_iter()
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .expect("at least one root candidate");
        let (nu, nv) = self.dims(&root, o.samples);
        let mut p = Problem::new(&cloud, root, nu, nv);
        p.solve(o.optimizer, self.limits(o.max_renewals));
        let (_, d) = p.phi_and_d();
        root_stats += p.stats;
        let mut current = p.model;
        node_models.push(current.clone());
        tree.push(RecognitionNode {
            parent: None,
            curves: vec![],
            level: 0,
            d,
            cost: d,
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

        // Steps 3–4: greedy descent.
        let t1 = Instant::now();
        let mut cur_idx = 0;
        let mut cur_cost = d;
        let mut rec_stats = SolveStats::default();
        loop {
            let kids: Vec<usize> = hierarchy
                .slots
                .iter()
                .enumerate()
                .filter(|(k, s)| s.refinable && matches!(current.slots[*k], SlotValue::Global(_)))
                .map(|(k, _)| k)
                .collect();
            if kids.is_empty() {
                break;
            }
            let level = tree[cur_idx].level + 1;
            // All children of a node share one grid, so their D compare fairly.
            let dims = self.dims(&current, o.samples);
            let results: Vec<(GenerativeModel, f64, SolveStats, f64)> = kids
                .par_iter()
                .map(|&k| {
                    let tk = Instant::now();
                    let (m, d, st) = self.fit_child(&cloud, &current, k, dims);
                    (m, d, st, tk.elapsed().as_secs_f64())
                })
                .collect();
            let mut best: Option<(usize, f64)> = None;
            for (m, d, st, secs) in &results {
                rec_stats += *st;
                let cost = d + level as f64 * o.q;
                node_models.push(m.clone());
                tree.push(RecognitionNode {
                    parent: Some(cur_idx),
                    curves: m.curve_names(),
                    level,
                    d: *d,
                    cost,
                    parameters: m.parameter_count(),
                    iterations: st.iterations,
                    evaluations: st.evaluations,
                    seconds: *secs,
                    chosen: false,
                });
                if best.is_none_or(|b| cost < b.1) {
                    best = Some((tree.len() - 1, cost));
                }
            }
            let (bi, bc) = best.expect("children");
            if bc < cur_cost {
                let first = tree.len() - results.len();
                current = results.into_iter().nth(bi - first).expect("child").0;
                tree[bi].chosen = true;
                cur_idx = bi;
                cur_cost = bc;
            } else {
                break;
            }
        }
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
        let mut p = Problem::new(&cloud, current, nu, nv);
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
        let mut model = p.model;
        // Back to the input frame: x = c + (t' + M(q')x0)/s.
        let s = norm.scale;
        model.translation = [
            norm.center[0] + model.translation[0] / s,
            norm.center[1] + model.translation[1] / s,
            norm.center[2] + model.translation[2] / s,
        ];
        model.quaternion = model.quaternion.map(|x| x / s.sqrt());
        model.validate()?;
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
        };
        Ok(FitResult {
            model,
            tree,
            node_models,
            stages,
            stats,
        })
    }

    /// Step 3 for one child: the new curve starts as the parent's constant,
    /// a coarse pass, interior control points where |E_u| is large, a pass.
    fn fit_child(
        &self,
        cloud: &Cloud,
        parent: &GenerativeModel,
        k: usize,
        dims: (usize, usize),
    ) -> (GenerativeModel, f64, SolveStats) {
        let o = &self.options;
        let spec = &parent.hierarchy.slots[k];
        let mut m = parent.clone();
        let g = match m.slots[k] {
            SlotValue::Global(x) => x,
            _ => 0.0,
        };
        let curve = if spec.dim == 2 {
            BSpline::circle(1.0, spec.initial_control_points)
        } else {
            let mut c = BSpline::constant(g);
            for i in 1..spec.initial_control_points.saturating_sub(3) {
                c.insert_knot(i as f64 / (spec.initial_control_points - 3) as f64);
            }
            c
        };
        m.slots[k] = SlotValue::Curve(curve);
        m.validate().expect("child of a valid model");
        let mut p = Problem::new(cloud, m, dims.0, dims.1);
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
        let (_, d) = p.phi_and_d();
        (p.model, d, p.stats)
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
fn apply_constraints(p: &mut Problem, h: &Hierarchy) {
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
