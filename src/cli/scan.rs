//! `genscan scan CAPTURE... --calib FILE --hierarchy NAME|FILE -o OUTDIR`:
//! the whole pipeline (decode, triangulate, merge, segment, fit) into one
//! output folder holding range images, the merged cloud, the object's
//! points, the model file, the model mesh and an HTML report.

use std::path::{Path, PathBuf};

use clap::{Args, Parser};
use genscan_fit::file::ModelFile;
use genscan_fit::hierarchy::builtin;
use genscan_fit::recognise::FitOptions;
use genscan_fit::Hierarchy;
use nalgebra::Point3;

use super::decode::DecoderArgs;
use super::shadow::ShadowTriangulateArgs;
use super::CliResult;
use crate::pipeline::segment::Segmenter;
use crate::pipeline::{self, Placement, ScanConfig};

#[derive(Args, Debug)]
pub struct ScanArgs {
    /// Capture folders (Gray-code or shadow sweep, by their manifests), one
    /// per view.
    #[arg(required = true)]
    pub captures: Vec<PathBuf>,
    /// Calibration: a genscan .calib.json or an OpenCV .yml/.xml file.
    #[arg(long)]
    pub calib: PathBuf,
    /// Hierarchy: a built-in name (spoon, banana) or a hierarchy file (JSON).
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
    #[arg(long, default_value_t = 3000)]
    pub max_fit_points: usize,
    /// Shadow: fiducial file giving reference planes (overrides the manifest's).
    #[arg(long)]
    pub fiducials: Option<PathBuf>,
    /// A true model (model file, same frame as the first capture's camera):
    /// the report then states the accuracy.
    #[arg(long, value_name = "MODEL")]
    pub truth: Option<PathBuf>,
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

/// A built-in hierarchy by name, or one read from a JSON file.
pub fn load_hierarchy(spec: &str) -> Result<Hierarchy, String> {
    let p = Path::new(spec);
    if p.is_file() {
        let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
        let h: Hierarchy = serde_json::from_str(&text)
            .map_err(|e| format!("{}: not a hierarchy file: {e}", p.display()))?;
        h.compile().map_err(|e| format!("{}: {e}", p.display()))?;
        return Ok(h);
    }
    builtin::by_name(spec).map_err(|e| format!("--hierarchy {spec}: not a file, and {e}"))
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
        fit: FitOptions::default(),
        truth,
        title,
        log: true,
    };
    let o = pipeline::scan(&cfg)?;
    let node = if o.model.node.is_empty() {
        "root".to_string()
    } else {
        o.model.node.join(" + ")
    };
    println!("model: hierarchy {}, node {node}", o.model.hierarchy);
    if let Some(e) = o.error_percent {
        println!("accuracy vs truth: {e:.3} % of the major axis");
    }
    println!("wrote {} (report: {})", o.out.display(), o.report.display());
    Ok(())
}
