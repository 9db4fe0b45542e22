//! `genscan scan CAPTURE... --calib FILE --hierarchy NAME|FILE -o OUTDIR`:
//! the whole pipeline (decode, triangulate, merge, segment, fit) into one
//! output folder holding range images, the merged cloud, the object's
//! points, the model file, the model mesh and an HTML report.

use std::path::PathBuf;

use clap::{Args, Parser};
use genscan_fit::file::ModelFile;
use genscan_fit::objective::RobustLoss;
use genscan_fit::recognise::{FitOptions, Search};
use genscan_fit::Hierarchy;
use nalgebra::Point3;

use super::decode::DecoderArgs;
use super::fit::OnOff;
use super::shadow::ShadowTriangulateArgs;
use super::CliResult;
use crate::pipeline::{self, Placement, ScanConfig};
use genscan_reconstruct::segment::Segmenter;

#[derive(Args, Debug)]
pub struct ScanArgs {
    /// Capture folders (Gray-code or shadow sweep, by their manifests), one
    /// per view.
    #[arg(required = true)]
    pub captures: Vec<PathBuf>,
    /// Calibration: a genscan .calib.json or an OpenCV .yml/.xml file.
    #[arg(long)]
    pub calib: PathBuf,
    /// Hierarchy: a built-in name (see `genscan hierarchies`) or a hierarchy
    /// file (.toml genscan-hierarchy, or .json).
    #[arg(long)]
    pub hierarchy: String,
    /// Output folder (must not exist or be empty, unless --force).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an output folder that holds earlier results.
    #[arg(long)]
    pub force: bool,
    /// A genscan poses file with one pose per capture, in order.
    #[arg(long, value_name = "FILE", conflicts_with = "turntable")]
    pub poses: Option<PathBuf>,
    /// Turntable axis (x, y, z, -y, or a,b,c) in the first view's frame.
    #[arg(long, value_name = "AXIS", requires = "angles")]
    pub turntable: Option<String>,
    /// Turntable angle of each capture in degrees (comma-separated).
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        requires = "turntable"
    )]
    pub angles: Vec<f64>,
    /// A point on the turntable axis (x,y,z in the first view's frame).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point, requires = "turntable", allow_hyphen_values = true)]
    pub center: Option<Point3<f64>>,
    /// Refine several views' poses by multi-view point-to-plane ICP.
    #[arg(long)]
    pub icp: bool,
    /// Fuse the views by voxel averaging with this voxel size.
    #[arg(long, value_name = "SIZE")]
    pub voxel: Option<f64>,
    /// At most this many object points are given to the fitter.
    #[arg(long, default_value_t = crate::pipeline::DEFAULT_MAX_FIT_POINTS)]
    pub max_fit_points: usize,
    /// Shadow: fiducial file giving reference planes (overrides the manifest's).
    #[arg(long)]
    pub fiducials: Option<PathBuf>,
    /// A true model (model file, same frame as the first capture's camera):
    /// the report then states the accuracy.
    #[arg(long, value_name = "MODEL")]
    pub truth: Option<PathBuf>,
    /// Complexity penalty Q per curve at unit size (eq. 1).
    #[arg(long, default_value_t = 0.01)]
    pub q: f64,
    /// Fraction of Q charged for a level that frees one held global scalar
    /// (a superquadric's taper or bend) rather than adding a curve.
    #[arg(long, default_value_t = 0.25)]
    pub global_level_weight: f64,
    /// Search of the hierarchy: greedy (the paper's), beam:K or exhaustive.
    #[arg(long, default_value = "greedy")]
    pub search: Search,
    /// Robust loss on the data→model error: none, huber:δ or trim:f
    /// (δ at unit size, where the object's major axis spans 2). (`--robust`
    /// is the Gray-code decoder's robust bit classification.)
    #[arg(long, default_value = "none")]
    pub robust_loss: RobustLoss,
    /// Leave model surface none of the cameras could have seen out of the
    /// error of fit (the underside of an object on a desk).
    #[arg(long, value_enum, default_value = "on")]
    pub visibility: OnOff,
    #[command(flatten)]
    pub decoder: DecoderArgs,
}

/// Parses `x,y,z`.
fn parse_point(s: &str) -> Result<Point3<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("expected three numbers x,y,z, found `{s}`"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Point3::new(x, y, z)),
        _ => Err(format!("expected three finite numbers x,y,z, found `{s}`")),
    }
}

/// A built-in hierarchy by name, or one read from a hierarchy file
/// (TOML genscan-hierarchy, or JSON).
pub fn load_hierarchy(spec: &str) -> Result<Hierarchy, String> {
    Hierarchy::load(spec).map_err(|e| format!("--hierarchy {spec}: {e}"))
}

/// The decoder options at their command-line defaults.
pub fn default_decoder() -> DecoderArgs {
    #[derive(Parser)]
    struct Wrapper {
        #[command(flatten)]
        d: DecoderArgs,
    }
    Wrapper::parse_from(["genscan"]).d
}

pub fn run(a: ScanArgs) -> CliResult {
    let hierarchy = load_hierarchy(&a.hierarchy)?;
    super::fit::check_cost_args(a.q, a.global_level_weight)?;
    let placement = if let Some(p) = &a.poses {
        Placement::File(p.clone())
    } else if let Some(axis) = &a.turntable {
        Placement::Turntable {
            axis: genscan_reconstruct::poses::parse_axis(axis)?,
            centre: a.center.unwrap_or_else(Point3::origin),
            angles: a.angles.clone(),
        }
    } else {
        Placement::Identity
    };
    if let Some(v) = a.voxel {
        if !(v > 0.0 && v.is_finite()) {
            return Err(format!("--voxel {v} must be a positive size").into());
        }
    }
    let truth = match &a.truth {
        Some(p) => Some(ModelFile::read(p)?.model),
        None => None,
    };
    let title = format!(
        "genscan scan: {} ({})",
        a.captures
            .iter()
            .map(|c| c
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default())
            .collect::<Vec<_>>()
            .join(", "),
        hierarchy.name
    );
    let cfg = ScanConfig {
        captures: a.captures,
        calib: a.calib,
        hierarchy,
        out: a.output,
        force: a.force,
        placement,
        icp: a.icp,
        voxel: a.voxel,
        decoder: a.decoder,
        shadow: ShadowTriangulateArgs {
            fiducials: a.fiducials,
            ..Default::default()
        },
        discontinuity: Some(Default::default()),
        segmenter: Segmenter::default(),
        outliers: Some(Default::default()),
        max_fit_points: a.max_fit_points,
        fit: FitOptions {
            q: a.q,
            global_level_weight: a.global_level_weight,
            search: a.search,
            robust: a.robust_loss,
            visibility: match a.visibility {
                OnOff::On => Some(Default::default()),
                OnOff::Off => None,
            },
            ..FitOptions::default()
        },
        truth,
        title,
        log: true,
    };
    let o = pipeline::scan(&cfg)?;
    crate::outln!(
        "model: hierarchy {}, node {}",
        o.model.hierarchy,
        o.model.node_in_words()
    );
    if let Some(e) = o.error_percent {
        crate::outln!("accuracy vs truth: {e:.3} % of the major axis");
    }
    crate::outln!("wrote {} (report: {})", o.out.display(), o.report.display());
    Ok(())
}
