//! Superquadric roots: the probabilistic data→model recovery
//! ([`crate::superquadric_recovery`]) first; when the data cover only part
//! of its surface, it is the fit; when they cover it, it is the root's
//! start.
//!
//! Relation to the paper's symmetric Φ (eq. 8): on a whole object every
//! model sample has data near it and the model→data half only keeps the
//! model from growing past them, so the recovered model starts the root
//! and the paper's algorithm runs unchanged from there. On a
//! partial view the model→data half charges the unseen side and rewards a
//! model shrunk onto the cap; there the data→model likelihood alone is
//! the error, and recognition (which compares Φ) is not run: the
//! deformations stay held, as nothing on one side of an undeformed shape
//! can tell a bend from the missing side.

use std::time::Instant;

use super::{FitResult, FitStats, Fitter, Normalization, RecognitionNode, StageStats};
use crate::error::FitError;
use crate::hierarchy::Hierarchy;
use crate::model::GenerativeModel;
use crate::objective::Cloud;

/// A recovered superquadric root in the unit frame.
pub(super) struct Recovery {
    pub model: GenerativeModel,
    /// The data cover less than `partial_coverage` of its surface (and no
    /// sensor tells the view): the recovery is the fit.
    pub partial: bool,
    /// The data cover at least `partial_coverage` of its surface: a model
    /// of the whole object, the root's only start.
    pub whole: bool,
}

/// Tessellation (per direction) of the model probed for coverage.
const COVERAGE_GRID: usize = 40;

/// The fraction of the model's area with a datum within `reach` (by the
/// centroids of a tessellation, weighted by triangle area).
fn covered_fraction(m: &GenerativeModel, cloud: &Cloud, reach: f64) -> f64 {
    let mesh = m.tessellate(COVERAGE_GRID, COVERAGE_GRID);
    let (mut covered, mut total) = (0.0, 0.0);
    for t in &mesh.triangles {
        let [p, q, r] = t.map(|i| mesh.vertices[i as usize]);
        let e1 = [0, 1, 2].map(|k| q[k] - p[k]);
        let e2 = [0, 1, 2].map(|k| r[k] - p[k]);
        let area = 0.5 * crate::model::norm(crate::model::cross(e1, e2));
        let c = [0, 1, 2].map(|k| (p[k] + q[k] + r[k]) / 3.0);
        total += area;
        if cloud.nearest(&c).1 <= reach * reach {
            covered += area;
        }
    }
    if total > 0.0 {
        covered / total
    } else {
        0.0
    }
}

/// The fraction of the data a recovery must have within reach of its
/// surface to be taken as a one-sided view of it.
const EXPLAINED: f64 = 0.95;

/// Tessellation (per direction) of the model the data are measured to.
const EXPLAIN_GRID: usize = 96;

/// The fraction of the data with the model's surface within `reach` (by
/// the vertices of a fine tessellation).
fn explained_fraction(m: &GenerativeModel, cloud: &Cloud, reach: f64) -> Result<f64, FitError> {
    let mesh = m.tessellate(EXPLAIN_GRID, EXPLAIN_GRID);
    let surface = Cloud::new(mesh.vertices.clone())?;
    let near = cloud
        .points
        .iter()
        .filter(|p| surface.nearest(p).1 <= reach * reach)
        .count();
    Ok(near as f64 / cloud.points.len().max(1) as f64)
}

impl Fitter {
    /// The recovery of a superquadric hierarchy's root (None for other
    /// hierarchies or with [`super::FitOptions::recovery`] off).
    pub(super) fn recover(
        &self,
        h: &Hierarchy,
        ctx: &super::Ctx,
    ) -> Result<Option<Recovery>, FitError> {
        let Some(ro) = &self.options.recovery else {
            return Ok(None);
        };
        if !crate::superquadric_init::applies_to(h) {
            return Ok(None);
        }
        let mut ro = ro.clone();
        if let Some(b) = crate::superquadric_recovery::DomainBounds::of(h) {
            ro.bounds = b;
        }
        let floor = ctx
            .floor
            .unwrap_or_else(|| ctx.cloud.floor_estimate(super::FLOOR_PROBES));
        let attempt = |ro: &crate::superquadric_recovery::RecoveryOptions| {
            let rec = crate::superquadric_recovery::recover(&ctx.cloud.points, ro)?;
            let model = rec.model(h)?;
            let reach = 2.0 * floor.surface_nn2.sqrt() + 2.0 * rec.sigma;
            let explained = explained_fraction(&model, ctx.cloud, reach)?;
            Ok::<_, FitError>((model, reach, explained))
        };
        // Only a recovery that explains the data may stand for the whole
        // fit: a local minimum also leaves its surface bare. A recovery
        // that does not is tried again, switching from every start.
        let (mut model, mut reach, mut explained) = attempt(&ro)?;
        if explained < EXPLAINED && !ro.switch_every_start {
            ro.switch_every_start = true;
            let again = attempt(&ro)?;
            if again.2 > explained {
                (model, reach, explained) = again;
            }
        }
        // With a sensor the visibility-aware Φ knows the view; without,
        // a model whose surface the data leave bare is fitted to one side.
        if explained < EXPLAINED {
            return Ok(Some(Recovery {
                model,
                partial: false,
                whole: false,
            }));
        }
        let covered = covered_fraction(&model, ctx.cloud, reach) >= self.options.partial_coverage;
        Ok(Some(Recovery {
            model,
            partial: !covered && ctx.weighting.visibility.is_none(),
            whole: covered,
        }))
    }

    /// The fit result of a partial view: the recovered root, measured.
    pub(super) fn partial_result(
        &self,
        ctx: &super::Ctx,
        rec: Recovery,
        norm: Normalization,
        n_points: usize,
        start: Instant,
    ) -> Result<FitResult, FitError> {
        let o = &self.options;
        let (nu, nv) = self.dims(&rec.model, o.samples);
        let mut p = ctx.problem(rec.model, nu, nv);
        let (d, floor, error) = self.measure(ctx, &mut p);
        let seconds = start.elapsed().as_secs_f64();
        let unit_model = p.model;
        let tree = vec![RecognitionNode {
            parent: None,
            curves: vec![],
            level: 0,
            complexity: 0.0,
            d,
            floor,
            cost: self.cost(error, 0.0),
            parameters: unit_model.parameter_count(),
            iterations: p.stats.iterations,
            evaluations: p.stats.evaluations,
            seconds,
            chosen: true,
        }];
        let stages = vec![StageStats {
            stage: "root".into(),
            seconds,
            iterations: p.stats.iterations,
            evaluations: p.stats.evaluations,
            d,
        }];
        let mut model = unit_model.clone();
        norm.restore(&mut model)?;
        let unit = 1.0 / norm.scale;
        let stats = FitStats {
            d: d * unit,
            d_unit: d,
            cost: tree[0].cost,
            points: n_points,
            parameters: model.parameter_count(),
            iterations: p.stats.iterations,
            evaluations: p.stats.evaluations,
            seconds: start.elapsed().as_secs_f64(),
            unit_scale: unit,
            at_bounds: super::at_bounds(&unit_model),
            partial_view: true,
        };
        Ok(FitResult {
            model,
            tree,
            node_models: vec![unit_model],
            stages,
            stats,
        })
    }
}
