//! Point-to-plane ICP (Chen & Medioni 1991), coarse to fine, with trimming
//! for partial overlap, and its multi-view form (each view against the union
//! of the others).
//!
//! Each iteration pairs every source point with its nearest target point,
//! keeps pairs within the level's distance gate whose normals agree, trims
//! the worst `1 − trim` of them, and solves the linearised problem
//! min Σ (nᵢ·(R pᵢ + t − qᵢ))² for a small rotation ω and translation t
//! (rotation taken about the centroid of the pairs for conditioning). A
//! level ends when the update is below both tolerances; the gate shrinks by
//! `gate_shrink` per level and the source is voxel-subsampled more coarsely
//! at the coarse levels.
//!
//! ```
//! use genscan_calibration::Pose;
//! use genscan_reconstruct::icp::Icp;
//! use genscan_reconstruct::normals::GridNormals;
//! use genscan_reconstruct::synthetic::Scene;
//! use nalgebra::Vector3;
//!
//! let (range, _) = Scene::default().view(120, 90, 0.0, 0.0, 1);
//! let cloud = GridNormals::default().cloud(&range).unwrap();
//! // Start 1° and 2 mm off; ICP brings the cloud back onto itself.
//! let start = Pose::from_axis_angle(Vector3::new(0.0, 1f64.to_radians(), 0.0), Vector3::new(2.0, 0.0, 0.0));
//! let r = Icp::default().register(&cloud, &cloud, &start).unwrap();
//! assert!(r.converged && r.pose.angle().to_degrees() < 0.01 && r.pose.translation.norm() < 0.1);
//! ```

use genscan_calibration::Pose;
use nalgebra::{Matrix3, Matrix6, Point3, Rotation3, Vector3, Vector6};
use rayon::prelude::*;

use crate::filters::VoxelGrid;
use crate::spatial::{median_spacing, PointIndex};
use crate::{PointCloud, ReconstructError};

/// Point-to-plane ICP settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Icp {
    /// Correspondence gate at the coarsest level (length units). `None`:
    /// 10 % of the target's bounding-box diagonal.
    pub max_distance: Option<f64>,
    /// Gate divisor from one level to the next.
    pub gate_shrink: f64,
    /// The gate never drops below this many target point spacings (nearest
    /// samples of a surface are up to about one spacing apart).
    pub min_gate_spacings: f64,
    /// Number of coarse-to-fine levels (≥ 1).
    pub levels: usize,
    /// Source subsampling voxel at the finest level (`None`: every point);
    /// coarser levels double it per level (from the source's median spacing
    /// when `None`).
    pub fine_voxel: Option<f64>,
    /// Iteration cap per level.
    pub max_iterations: usize,
    /// Fraction of the gated pairs kept (the closest ones).
    pub trim: f64,
    /// Fraction of source points that must find a neighbour within the gate
    /// on the first iteration, else [`ReconstructError::NoOverlap`].
    pub min_overlap: f64,
    /// Pairs whose lateral offset (the part of the pair's separation along
    /// the target's tangent plane) exceeds this many target spacings are
    /// rejected: they pair a source point beyond the edge of the target's
    /// coverage with the target's border (Turk & Levoy's boundary rule).
    pub max_lateral_spacings: f64,
    /// Symmetric point-to-plane (Rusinkiewicz 2019): measure each pair along
    /// the sum of its source and target normals instead of the target's
    /// alone. On a locally spherical surface this cancels the second-order
    /// error of the tangent plane, so sparse samples of curved surfaces no
    /// longer bias the pose. Needs source normals (else plain point-to-plane).
    pub symmetric: bool,
    /// Pairs whose normals differ by more than this are rejected (needs
    /// source normals; both sets oriented outwards/towards their sensors).
    pub max_normal_angle_deg: f64,
    /// Convergence: a level stops when the update rotates less than this...
    pub rotation_tol_deg: f64,
    /// ...and moves the pairs' centroid less than this (length units).
    pub translation_tol: f64,
}

impl Default for Icp {
    fn default() -> Self {
        Self {
            max_distance: None,
            gate_shrink: 4.0,
            min_gate_spacings: 3.0,
            levels: 3,
            fine_voxel: None,
            max_iterations: 60,
            trim: 0.9,
            min_overlap: 0.1,
            max_lateral_spacings: 2.0,
            symmetric: true,
            max_normal_angle_deg: 60.0,
            rotation_tol_deg: 1e-5,
            translation_tol: 1e-6,
        }
    }
}

/// The outcome of one registration.
#[derive(Debug, Clone, PartialEq)]
pub struct IcpResult {
    /// `T_target_source`: maps source points onto the target.
    pub pose: Pose,
    /// RMS point-to-plane residual of the kept pairs at the final pose.
    pub rmse: f64,
    /// RMS point-to-point distance of the kept pairs.
    pub point_rmse: f64,
    /// Pairs kept in the last iteration.
    pub inliers: usize,
    /// Fraction of (finest-level) source points with a gated neighbour.
    pub overlap: f64,
    /// Iterations over all levels.
    pub iterations: usize,
    /// Whether the finest level met both tolerances before its cap.
    pub converged: bool,
}

/// A target prepared for registration: its points, normals and kd-tree.
pub struct IcpTarget<'a> {
    cloud: &'a PointCloud,
    index: PointIndex,
    spacing: f64,
    diagonal: f64,
}

impl<'a> IcpTarget<'a> {
    pub fn new(cloud: &'a PointCloud) -> Result<Self, ReconstructError> {
        cloud.validate("ICP target")?;
        if cloud.len() < 6 {
            return Err(ReconstructError::Empty(format!(
                "ICP target has {} points, needs at least 6",
                cloud.len()
            )));
        }
        if cloud.normals.len() != cloud.len() {
            return Err(ReconstructError::Invalid(
                "ICP target needs normals for point-to-plane (estimate them first)".into(),
            ));
        }
        let index = PointIndex::new(&cloud.points, "ICP target")?;
        let stride = (cloud.len() / 2000).max(1);
        let spacing = median_spacing(&cloud.points, stride)?;
        let (lo, hi) = cloud.bounds().unwrap_or_default();
        Ok(Self {
            cloud,
            index,
            spacing,
            diagonal: (hi - lo).norm(),
        })
    }
}

struct Pair {
    p: Point3<f64>,
    q: Point3<f64>,
    n: Vector3<f64>,
    d2: f64,
}

impl Icp {
    fn check(&self) -> Result<(), ReconstructError> {
        let bad = |m: String| Err(ReconstructError::Invalid(format!("ICP settings: {m}")));
        if self.levels == 0 || self.max_iterations == 0 {
            return bad("levels and max_iterations must be at least 1".into());
        }
        if !(self.trim > 0.0 && self.trim <= 1.0) {
            return bad(format!("trim {} must be in (0, 1]", self.trim));
        }
        if self.gate_shrink.is_nan() || self.gate_shrink < 1.0 {
            return bad(format!("gate_shrink {} must be ≥ 1", self.gate_shrink));
        }
        if let Some(d) = self.max_distance {
            if !(d > 0.0 && d.is_finite()) {
                return bad(format!("max_distance {d} must be positive"));
            }
        }
        Ok(())
    }

    /// Registers `source` onto `target` starting from `initial`
    /// (`T_target_source`).
    pub fn register(
        &self,
        source: &PointCloud,
        target: &PointCloud,
        initial: &Pose,
    ) -> Result<IcpResult, ReconstructError> {
        let t = IcpTarget::new(target)?;
        self.register_to(source, &t, initial, "source", "target")
    }

    /// As [`Icp::register`] with a prepared target; the names go into errors.
    pub fn register_to(
        &self,
        source: &PointCloud,
        target: &IcpTarget<'_>,
        initial: &Pose,
        source_name: &str,
        target_name: &str,
    ) -> Result<IcpResult, ReconstructError> {
        self.check()?;
        source.validate(source_name)?;
        if source.len() < 6 {
            return Err(ReconstructError::Empty(format!(
                "ICP {source_name} has {} points, needs at least 6",
                source.len()
            )));
        }
        let levels = self.levels;
        let gate0 = self.max_distance.unwrap_or(0.1 * target.diagonal);
        let min_gate = self.min_gate_spacings * target.spacing;
        let gate_at = |level: usize| {
            (gate0 / self.gate_shrink.powi(level as i32))
                .max(min_gate)
                .min(gate0)
        };
        let src_spacing = match self.fine_voxel {
            Some(v) => v,
            None => median_spacing(&source.points, (source.len() / 2000).max(1))?,
        };
        let cos_limit = self.max_normal_angle_deg.to_radians().cos();
        let use_normals = source.normals.len() == source.len();
        let mut pose = *initial;
        let mut iterations = 0;
        let mut last = None;
        let mut converged = false;
        for level in 0..levels {
            let coarse = levels - 1 - level;
            let gate = gate_at(level);
            let src = if coarse == 0 && self.fine_voxel.is_none() {
                source.clone()
            } else {
                let voxel = src_spacing * 2f64.powi(coarse as i32 + 1);
                VoxelGrid {
                    use_confidence: false,
                    ..VoxelGrid::new(voxel)
                }
                .downsample(source)?
            };
            converged = false;
            for it in 0..self.max_iterations {
                iterations += 1;
                let (pairs, matched) =
                    self.pairs(&src, target, &pose, gate, use_normals, cos_limit);
                let needed = ((self.min_overlap * src.len() as f64).ceil() as usize).max(6);
                if (level == 0 && it == 0 && matched < needed) || pairs.len() < 6 {
                    return Err(ReconstructError::NoOverlap {
                        source_name: source_name.into(),
                        target_name: target_name.into(),
                        matched,
                        total: src.len(),
                        needed,
                        gate,
                    });
                }
                let (delta, stats) = solve(&pairs)?;
                last = Some((stats, pairs.len(), matched as f64 / src.len() as f64));
                pose = delta.compose(&pose);
                let centroid =
                    pairs.iter().fold(Vector3::zeros(), |a, p| a + p.p.coords) / pairs.len() as f64;
                let moved = (delta.apply(&Point3::from(centroid)).coords - centroid).norm();
                if delta.angle().to_degrees() < self.rotation_tol_deg
                    && moved < self.translation_tol
                {
                    converged = true;
                    break;
                }
            }
        }
        // Statistics at the final pose (the last solve's were before its step).
        let gate = gate_at(levels - 1);
        let (pairs, matched) = self.pairs(source, target, &pose, gate, use_normals, cos_limit);
        let (rmse, point_rmse) = if pairs.is_empty() {
            let (s, _, _) = last.unwrap_or(((f64::NAN, f64::NAN), 0, 0.0));
            s
        } else {
            let n = pairs.len() as f64;
            (
                (pairs
                    .iter()
                    .map(|p| p.n.dot(&(p.p - p.q)).powi(2))
                    .sum::<f64>()
                    / n)
                    .sqrt(),
                (pairs.iter().map(|p| p.d2).sum::<f64>() / n).sqrt(),
            )
        };
        Ok(IcpResult {
            pose,
            rmse,
            point_rmse,
            inliers: pairs.len(),
            overlap: matched as f64 / source.len() as f64,
            iterations,
            converged,
        })
    }

    /// Gated, normal-compatible, trimmed pairs (in source order), and how
    /// many source points had a neighbour within the gate.
    fn pairs(
        &self,
        src: &PointCloud,
        target: &IcpTarget<'_>,
        pose: &Pose,
        gate: f64,
        use_normals: bool,
        cos_limit: f64,
    ) -> (Vec<Pair>, usize) {
        let gate2 = gate * gate;
        let lateral_limit2 = (self.max_lateral_spacings * target.spacing).powi(2);
        let found: Vec<Option<(Pair, bool)>> = (0..src.len())
            .into_par_iter()
            .map(|i| {
                let p = pose.apply(&src.points[i]);
                let (j, d2) = target.index.nearest(&p);
                if d2 > gate2 {
                    return None;
                }
                let nt = target.cloud.normals[j];
                let q = target.cloud.points[j];
                let along = nt.dot(&(p - q));
                let ns = use_normals.then(|| pose.apply_vector(&src.normals[i]));
                let ok = ns.is_none_or(|ns| ns.dot(&nt) >= cos_limit)
                    && d2 - along * along <= lateral_limit2;
                // The pair's normal, held fixed during one linearised step.
                let n = match ns {
                    Some(ns) if self.symmetric && ok => (ns + nt).normalize(),
                    _ => nt,
                };
                Some((Pair { p, q, n, d2 }, ok))
            })
            .collect();
        let matched = found.iter().filter(|f| f.is_some()).count();
        let mut pairs: Vec<Pair> = found
            .into_iter()
            .flatten()
            .filter(|(_, ok)| *ok)
            .map(|(p, _)| p)
            .collect();
        if self.trim < 1.0 && pairs.len() > 6 {
            let keep = ((pairs.len() as f64 * self.trim).round() as usize).max(6);
            let mut d: Vec<f64> = pairs.iter().map(|p| p.d2).collect();
            let (_, &mut limit, _) = d.select_nth_unstable_by(keep - 1, f64::total_cmp);
            // Ties at the limit are kept: the result does not depend on order.
            pairs.retain(|p| p.d2 <= limit);
        }
        (pairs, matched)
    }
}

/// One Gauss–Newton step of point-to-plane: the incremental pose and the
/// (point-to-plane, point-to-point) RMS before it.
fn solve(pairs: &[Pair]) -> Result<(Pose, (f64, f64)), ReconstructError> {
    let n = pairs.len() as f64;
    let c = pairs.iter().fold(Vector3::zeros(), |a, p| a + p.p.coords) / n;
    // Fixed-order sum (chunks in order) so results do not depend on threads.
    let chunk = 4096;
    // (JᵀJ, Jᵀr, Σr², Σd², Σ|arm|²) per chunk.
    type Sums = (Matrix6<f64>, Vector6<f64>, f64, f64, f64);
    let partial: Vec<Sums> = pairs
        .par_chunks(chunk)
        .map(|ps| {
            let mut a = Matrix6::zeros();
            let mut b = Vector6::zeros();
            let (mut r2, mut d2, mut rad2) = (0.0, 0.0, 0.0);
            for p in ps {
                let arm = p.p.coords - c;
                let r = p.n.dot(&(p.p - p.q));
                let jr = arm.cross(&p.n);
                let j = Vector6::new(jr.x, jr.y, jr.z, p.n.x, p.n.y, p.n.z);
                a += j * j.transpose();
                b += j * r;
                r2 += r * r;
                d2 += p.d2;
                rad2 += arm.norm_squared();
            }
            (a, b, r2, d2, rad2)
        })
        .collect();
    let (mut a, mut b) = (Matrix6::zeros(), Vector6::zeros());
    let (mut r2, mut d2, mut rad2) = (0.0, 0.0, 0.0);
    for (pa, pb, pr, pd, prad) in partial {
        a += pa;
        b += pb;
        r2 += pr;
        d2 += pd;
        rad2 += prad;
    }
    // Make rotation and translation commensurate (rotation × radius is a
    // length) before judging the conditioning.
    let radius = (rad2 / n).sqrt().max(f64::MIN_POSITIVE);
    let s = Matrix6::from_diagonal(&Vector6::new(
        1.0 / radius,
        1.0 / radius,
        1.0 / radius,
        1.0,
        1.0,
        1.0,
    ));
    let scaled = s * a * s;
    let eig = scaled.symmetric_eigenvalues();
    let (lo, hi) = (eig.min(), eig.max());
    if hi.is_nan() || hi <= 0.0 || lo / hi < 1e-7 {
        return Err(ReconstructError::Degenerate(format!(
            "the {} correspondences do not constrain all six degrees of freedom \
             (condition {:.1e}): the overlap is planar, a line or symmetric",
            pairs.len(),
            if hi > 0.0 { lo / hi } else { 0.0 }
        )));
    }
    let x = scaled
        .cholesky()
        .ok_or_else(|| ReconstructError::Degenerate("normal equations are singular".into()))?
        .solve(&(s * -b));
    let x = s * x;
    let omega = Vector3::new(x[0], x[1], x[2]);
    let t = Vector3::new(x[3], x[4], x[5]);
    let r: Matrix3<f64> = *Rotation3::new(omega).matrix();
    // p ↦ R (p − c) + c + t
    let delta = Pose::new(r, c + t - r * c);
    Ok((delta, ((r2 / n).sqrt(), (d2 / n).sqrt())))
}

/// Multi-view registration: every view (but the anchor) against the union
/// of all the others in their current poses, round after round, until no
/// pose changes by more than the tolerances.
#[derive(Debug, Clone, PartialEq)]
pub struct MultiViewIcp {
    pub icp: Icp,
    /// Rounds over all views at most.
    pub max_rounds: usize,
    /// Stop when no view's pose changed by more than this in a round...
    pub rotation_tol_deg: f64,
    /// ...and no view's centroid moved by more than this.
    pub translation_tol: f64,
}

impl Default for MultiViewIcp {
    fn default() -> Self {
        Self {
            icp: Icp::default(),
            max_rounds: 8,
            rotation_tol_deg: 1e-3,
            translation_tol: 1e-3,
        }
    }
}

/// The outcome of a multi-view registration.
#[derive(Debug, Clone, PartialEq)]
pub struct MultiViewResult {
    /// `T_common_view` per view (the anchor's unchanged).
    pub poses: Vec<Pose>,
    /// The last ICP of each view (`None` for the anchor).
    pub views: Vec<Option<IcpResult>>,
    pub rounds: usize,
    /// Whether the last round changed no pose beyond the tolerances.
    pub converged: bool,
}

impl MultiViewIcp {
    /// Registers `views` (each in its own frame, with normals) starting from
    /// `poses` (`T_common_view`); view `anchor` stays fixed.
    pub fn register(
        &self,
        views: &[PointCloud],
        poses: &[Pose],
        anchor: usize,
        names: &[String],
    ) -> Result<MultiViewResult, ReconstructError> {
        if views.len() < 2 || views.len() != poses.len() || anchor >= views.len() {
            return Err(ReconstructError::Invalid(format!(
                "multi-view ICP needs at least two views with one pose each and a valid anchor \
                 ({} views, {} poses, anchor {anchor})",
                views.len(),
                poses.len()
            )));
        }
        let name = |i: usize| names.get(i).cloned().unwrap_or_else(|| format!("view {i}"));
        let mut poses = poses.to_vec();
        let mut results = vec![None; views.len()];
        let union_of = |members: &[usize], poses: &[Pose]| -> PointCloud {
            let mut union = PointCloud::default();
            for &j in members {
                union.append(&views[j].transformed(&poses[j]));
            }
            union
        };
        // Pass 1, incremental: grow the registered set from the anchor, each
        // time adding the view that overlaps it most, registered against all
        // views placed so far. Joint rounds started straight from the initial
        // poses would average every view against misplaced neighbours.
        let mut placed = vec![anchor];
        let mut pending: Vec<usize> = (0..views.len()).filter(|&i| i != anchor).collect();
        while !pending.is_empty() {
            let union = union_of(&placed, &poses);
            let target = IcpTarget::new(&union)?;
            let gate = self.icp.max_distance.unwrap_or(0.1 * target.diagonal);
            let overlap = |i: usize| -> usize {
                views[i]
                    .points
                    .par_iter()
                    .filter(|p| target.index.nearest(&poses[i].apply(p)).1 <= gate * gate)
                    .count()
            };
            let scores: Vec<usize> = pending.iter().map(|&i| overlap(i)).collect();
            let k = (0..pending.len())
                .max_by_key(|&k| (scores[k], std::cmp::Reverse(pending[k])))
                .unwrap_or(0);
            let i = pending.remove(k);
            let placed_names: Vec<String> = placed.iter().map(|&j| name(j)).collect();
            let r = self.icp.register_to(
                &views[i],
                &target,
                &poses[i],
                &name(i),
                &placed_names.join(" + "),
            )?;
            poses[i] = r.pose;
            results[i] = Some(r);
            placed.push(i);
        }
        // Pass 2, joint: every view against the union of all the others,
        // until no pose changes beyond the tolerances.
        let mut converged = false;
        let mut rounds = 0;
        for _ in 0..self.max_rounds {
            rounds += 1;
            let (mut worst_rot, mut worst_move) = (0.0f64, 0.0f64);
            for i in 0..views.len() {
                if i == anchor {
                    continue;
                }
                let others: Vec<usize> = (0..views.len()).filter(|&j| j != i).collect();
                let union = union_of(&others, &poses);
                let target = IcpTarget::new(&union)?;
                let r = self.icp.register_to(
                    &views[i],
                    &target,
                    &poses[i],
                    &name(i),
                    &format!("the other {} views", views.len() - 1),
                )?;
                let change = r.pose.compose(&poses[i].inverse());
                let c = centroid(&views[i].transformed(&poses[i]));
                worst_rot = worst_rot.max(change.angle().to_degrees());
                worst_move = worst_move.max((change.apply(&c) - c).norm());
                poses[i] = r.pose;
                results[i] = Some(r);
            }
            if worst_rot < self.rotation_tol_deg && worst_move < self.translation_tol {
                converged = true;
                break;
            }
        }
        Ok(MultiViewResult {
            poses,
            views: results,
            rounds,
            converged,
        })
    }
}

fn centroid(c: &PointCloud) -> Point3<f64> {
    Point3::from(
        c.points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / c.len().max(1) as f64,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::normals::GridNormals;
    use crate::synthetic::Scene;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(8))]

        /// ICP of a view onto itself moved by a small rigid motion recovers
        /// that motion, whatever its axis and direction.
        #[test]
        fn recovers_small_rigid_motions(
            ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
            deg in 0.0f64..3.0,
            tx in -4.0f64..4.0, ty in -4.0f64..4.0, tz in -4.0f64..4.0,
        ) {
            let (r, _) = Scene::default().view(100, 75, 20.0, 0.0, 1);
            let cloud = GridNormals::default().cloud(&r).unwrap();
            let axis = Vector3::new(ax, ay, az);
            let axis = if axis.norm() > 1e-3 { axis.normalize() } else { Vector3::x() };
            let truth = Pose::from_axis_angle(axis * deg.to_radians(), Vector3::new(tx, ty, tz));
            let moved = cloud.transformed(&truth);
            let got = Icp::default().register(&cloud, &moved, &Pose::identity()).unwrap();
            let err = got.pose.compose(&truth.inverse());
            prop_assert!(err.angle().to_degrees() < 0.05, "{}°", err.angle().to_degrees());
            let c = Point3::new(0.0, 0.0, 400.0);
            prop_assert!((got.pose.apply(&c) - truth.apply(&c)).norm() < 0.05);
        }
    }

    #[test]
    fn same_result_whatever_the_thread_count() {
        let (r, _) = Scene::default().view(100, 75, 0.0, 0.05, 2);
        let cloud = GridNormals::default().cloud(&r).unwrap();
        let start =
            Pose::from_axis_angle(Vector3::new(0.0, 0.02, 0.0), Vector3::new(1.0, 0.0, 0.0));
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| Icp::default().register(&cloud, &cloud, &start).unwrap())
        };
        assert_eq!(run(1), run(3));
    }
}
