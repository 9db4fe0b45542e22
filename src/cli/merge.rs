//! `genscan merge`: place several scans in one frame (poses file, Stanford
//! .conf, or turntable), optionally refine by multi-view ICP, fuse by voxel
//! averaging and write one PLY.

use std::path::{Path, PathBuf};

use clap::Args;
use genscan_calibration::Pose;
use genscan_reconstruct::icp::{Icp, MultiViewIcp};
use genscan_reconstruct::io::{write_ply, PlyFormat};
use genscan_reconstruct::merge::{load_view_as, Merger};
use genscan_reconstruct::poses::{
    parse_axis, read_pose_listing, read_poses, read_stanford_conf, turntable_poses, write_poses,
    Listed, ViewPose,
};
use nalgebra::Point3;

use super::{verbose, CliResult};

#[derive(Args)]
pub struct MergeArgs {
    /// Scans: EXR range images or PLY files (Stanford range scans too).
    /// With --poses or --conf they may be left out: every scan listed there
    /// is merged.
    pub inputs: Vec<PathBuf>,
    /// A genscan poses file (JSON) giving each scan's pose.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["conf", "turntable"])]
    pub poses: Option<PathBuf>,
    /// A Stanford 3D Scanning Repository .conf file (bmesh lines).
    #[arg(long, value_name = "FILE", conflicts_with = "turntable")]
    pub conf: Option<PathBuf>,
    /// Turntable axis (x, y, z, -y, or a,b,c) in the first view's frame.
    #[arg(
        long,
        value_name = "AXIS",
        allow_hyphen_values = true,
        requires = "angles"
    )]
    pub turntable: Option<String>,
    /// Turntable angle of each input in degrees (comma-separated, one per input).
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        allow_hyphen_values = true,
        requires = "turntable"
    )]
    pub angles: Vec<f64>,
    /// A point on the turntable axis (x,y,z in the first view's frame).
    #[arg(
        long,
        value_name = "X,Y,Z",
        value_parser = parse_point,
        allow_hyphen_values = true,
        requires = "turntable"
    )]
    pub center: Option<Point3<f64>>,
    /// Refine the poses by point-to-plane ICP (all views together; the first stays fixed).
    #[arg(long)]
    pub icp: bool,
    /// Coarsest ICP correspondence distance (file units); default from the data.
    #[arg(long, value_name = "D", requires = "icp")]
    pub max_distance: Option<f64>,
    /// Fuse by confidence-weighted voxel averaging with this voxel size (file units).
    #[arg(long, value_name = "SIZE")]
    pub voxel: Option<f64>,
    /// Write the final poses to this poses file.
    #[arg(long, value_name = "FILE")]
    pub poses_out: Option<PathBuf>,
    /// Length unit of input PLY files that do not state one (no `comment
    /// unit` line), e.g. `m` for Stanford scans; default mm. Files that state
    /// a unit keep it.
    #[arg(long, value_name = "UNIT", value_parser = super::util::parse_unit)]
    pub unit: Option<String>,
    /// PLY encoding: ascii, binary_little_endian or binary_big_endian.
    #[arg(long, default_value = "binary_little_endian")]
    pub format: PlyFormat,
    /// Output PLY file.
    #[arg(short, long)]
    pub output: PathBuf,
}

fn parse_point(s: &str) -> Result<Point3<f64>, String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|t| t.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => {
            Ok(Point3::new(v[0], v[1], v[2]))
        }
        _ => Err(format!("expected three numbers x,y,z, found `{s}`")),
    }
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Pairs each input scan, in order, with a turntable file's views (which
/// name capture folders, not scans).
fn match_turntable(
    inputs: &[PathBuf],
    listed: Vec<ViewPose>,
    file: &Path,
) -> Result<(Vec<PathBuf>, Vec<Pose>), String> {
    if inputs.len() != listed.len() {
        return Err(format!(
            "{}: a turntable file lists {} views (capture folders); give their {} scans, in the same order",
            file.display(),
            listed.len(),
            listed.len()
        ));
    }
    for input in inputs {
        if !input.exists() {
            return Err(format!("{}: no such scan", input.display()));
        }
    }
    Ok((
        inputs.to_vec(),
        listed.into_iter().map(|v| v.pose).collect(),
    ))
}

/// Pairs each input with its pose from a poses/conf listing.
fn match_listed(
    inputs: &[PathBuf],
    listed: Vec<ViewPose>,
    file: &Path,
) -> Result<(Vec<PathBuf>, Vec<Pose>), String> {
    if inputs.is_empty() {
        return Ok(listed.into_iter().map(|v| (v.scan, v.pose)).unzip());
    }
    let mut paths = Vec::new();
    let mut poses = Vec::new();
    for input in inputs {
        if !input.exists() {
            return Err(format!("{}: no such scan", input.display()));
        }
        let found = listed
            .iter()
            .find(|v| same_file(&v.scan, input))
            .ok_or_else(|| {
                format!(
                    "{}: {} gives no pose for this scan",
                    input.display(),
                    file.display()
                )
            })?;
        paths.push(input.clone());
        poses.push(found.pose);
    }
    Ok((paths, poses))
}

pub fn run(args: MergeArgs) -> CliResult {
    let (paths, poses) = if let Some(file) = &args.poses {
        let listing = read_pose_listing(file)?;
        match listing.listed {
            Listed::Captures => match_turntable(&args.inputs, listing.views, file)?,
            Listed::Scans => match_listed(&args.inputs, read_poses(file)?, file)?,
        }
    } else if let Some(file) = &args.conf {
        match_listed(&args.inputs, read_stanford_conf(file)?, file)?
    } else if let Some(axis) = &args.turntable {
        let axis = parse_axis(axis)?;
        if args.angles.len() != args.inputs.len() {
            return Err(format!(
                "--angles lists {} angles for {} inputs",
                args.angles.len(),
                args.inputs.len()
            )
            .into());
        }
        let centre = args.center.unwrap_or_else(Point3::origin);
        (
            args.inputs.clone(),
            turntable_poses(axis, centre, &args.angles)?,
        )
    } else {
        // No poses: the scans already share one frame.
        let n = args.inputs.len();
        (args.inputs.clone(), vec![Pose::identity(); n])
    };
    if paths.is_empty() {
        return Err("no scans to merge: give INPUTS or --poses/--conf".into());
    }
    let mut outputs: Vec<super::util::Output> = vec![("-o", &args.output, &["ply"])];
    if let Some(p) = &args.poses_out {
        outputs.push(("--poses-out", p, &[]));
    }
    let listings = [args.poses.as_deref(), args.conf.as_deref()];
    let pending = super::util::outputs(
        &outputs,
        paths
            .iter()
            .map(PathBuf::as_path)
            .chain(listings.into_iter().flatten()),
    )?;
    let mut views = Vec::with_capacity(paths.len());
    for p in &paths {
        let v = load_view_as(p, args.unit.as_deref())?;
        if verbose() {
            eprintln!("genscan: {}: {} points", p.display(), v.cloud.len());
        }
        views.push(v);
    }
    if let Some(v) = args.voxel {
        if !(v > 0.0 && v.is_finite()) {
            return Err(format!("--voxel {v} must be a positive size").into());
        }
    }
    let merger = Merger {
        icp: args.icp.then(|| MultiViewIcp {
            icp: Icp {
                max_distance: args.max_distance,
                ..Default::default()
            },
            ..Default::default()
        }),
        anchor: 0,
        voxel: args.voxel,
    };
    let merged = merger.merge(&views, &poses)?;
    if let Some(report) = &merged.icp {
        for (v, r) in views.iter().zip(&report.views) {
            if let Some(r) = r {
                eprintln!(
                    "genscan: icp {}: rmse {:.4} ({} pairs, overlap {:.0} %, {} iterations{})",
                    v.name,
                    r.rmse,
                    r.inliers,
                    r.overlap * 100.0,
                    r.iterations,
                    if r.converged { "" } else { ", NOT converged" }
                );
            }
        }
        if !report.converged {
            eprintln!(
                "genscan: warning: poses still changing after {} rounds",
                report.rounds
            );
        }
    }
    write_ply(&args.output, &merged.cloud, args.format)?;
    if let Some(out) = &args.poses_out {
        let listed: Vec<ViewPose> = paths
            .iter()
            .zip(&merged.poses)
            .map(|(p, pose)| ViewPose {
                scan: std::path::absolute(p).unwrap_or_else(|_| p.clone()),
                pose: *pose,
            })
            .collect();
        write_poses(out, &listed, &merged.cloud.unit)?;
    }
    pending.commit()?;
    crate::outln!(
        "merged {} scans into {} points -> {}",
        views.len(),
        merged.cloud.len(),
        args.output.display()
    );
    Ok(())
}
