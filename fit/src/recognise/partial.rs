//! Superquadric roots from one side of an object: the probabilistic
//! data→model recovery ([`crate::superquadric_recovery`]) first; when the
//! data cover only part of its surface, it is the fit.
//!
//! Relation to the paper's symmetric Φ (eq. 8): on a whole object every
//! model sample has data near it and the model→data half only keeps the
//! model from growing past them, so the recovered model competes as one
//! more root candidate and the paper's algorithm runs unchanged. On a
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
    /// The data cover less than `partial_coverage` of its surface.
    pub partial: bool,
    pub at_bounds: Vec<String>,
}

/// Model samples probed for coverage.
const COVERAGE_SAMPLES: usize = 1500;

impl Fitter {
    /// The recovery of a superquadric hierarchy's root (None for other
    /// hierarchies or with [`super::FitOptions::recovery`] off).
    pub(super) fn recover(
        &self,
        h: &Hierarchy,
        cloud: &Cloud,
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
        let rec = crate::superquadric_recovery::recover(&cloud.points, &ro)?;
        let model = rec.model(h)?;
        let spacing = cloud.floor_estimate(super::FLOOR_PROBES).surface_nn2.sqrt();
        let reach = 3.0 * spacing + 3.0 * rec.sigma;
        let samples = crate::metrics::sample_area_uniform(&model, COVERAGE_SAMPLES, 1);
        let covered = samples
            .iter()
            .filter(|x| cloud.nearest(x).1 <= reach * reach)
            .count();
        let coverage = covered as f64 / samples.len().max(1) as f64;
        Ok(Some(Recovery {
            model,
            partial: coverage < self.options.partial_coverage,
            at_bounds: rec.at_bounds,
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
        norm.to_input(&mut model)?;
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
            at_bounds: rec.at_bounds,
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
