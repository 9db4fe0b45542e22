//! `genscan fit`, `genscan hierarchies` and `genscan model show`: the
//! generative fitter of genscan-fit on point clouds and range images.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand, ValueEnum};
use genscan_fit::file::ModelFile;
use genscan_fit::hierarchy::builtin;
use genscan_fit::optimize::Optimizer;
use genscan_fit::recognise::{FitOptions, Fitter};

use super::CliResult;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum OptimizerArg {
    /// Nonlinear conjugate gradients (the paper's optimiser).
    Cg,
    /// Levenberg–Marquardt on the sparse residuals.
    Lm,
}

#[derive(Args, Debug)]
pub struct FitArgs {
    /// Point clouds (.ply) or range images (.exr), merged into one cloud.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Model hierarchy (see `genscan hierarchies`).
    #[arg(long)]
    pub hierarchy: String,
    /// Complexity penalty Q per curve at unit size (eq. 1).
    #[arg(long, default_value_t = 0.01)]
    pub q: f64,
    /// Optimiser of every pass.
    #[arg(long, value_enum, default_value = "lm")]
    pub optimizer: OptimizerArg,
    /// Output model file (*.model.json).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the tessellated model (.obj or .ply).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Tessellation of --mesh, u × v.
    #[arg(long, default_value_t = 64)]
    pub mesh_resolution: usize,
}

#[derive(Args, Debug)]
pub struct HierarchiesArgs {}

#[derive(Subcommand, Debug)]
pub enum ModelCommand {
    /// Print a model file's hierarchy, node, curves and recognition tree.
    Show {
        /// A *.model.json file.
        file: PathBuf,
    },
}

/// Points of one input and its length unit.
type Points = (Vec<[f64; 3]>, String);

fn read_points(path: &Path) -> Result<Points, Box<dyn std::error::Error + Send + Sync>> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let cloud = match ext.as_deref() {
        Some("ply") => genscan_reconstruct::io::read_ply(path)?,
        Some("exr") => genscan_reconstruct::io::read_range_exr(path)?.to_cloud(),
        _ => {
            return Err(format!(
                "{}: expected a .ply point cloud or an .exr range image",
                path.display()
            )
            .into())
        }
    };
    let pts = cloud
        .points
        .iter()
        .map(|p| [p.x, p.y, p.z])
        .filter(|p| p.iter().all(|x| x.is_finite()))
        .collect();
    Ok((pts, cloud.unit))
}

pub fn run_fit(a: FitArgs) -> CliResult {
    let hierarchy = builtin::by_name(&a.hierarchy)?;
    let mut points = Vec::new();
    let mut unit = None;
    for p in &a.inputs {
        let (pts, u) = read_points(p)?;
        if pts.is_empty() {
            return Err(format!("{}: no valid points", p.display()).into());
        }
        points.extend(pts);
        unit.get_or_insert(u);
    }
    let options = FitOptions {
        q: a.q,
        optimizer: match a.optimizer {
            OptimizerArg::Cg => Optimizer::ConjugateGradient,
            OptimizerArg::Lm => Optimizer::LevenbergMarquardt,
        },
        ..FitOptions::default()
    };
    let result = Fitter::new(options).fit(&points, &hierarchy)?;
    let file = ModelFile::from_fit(&result, unit.filter(|u| !u.is_empty()));
    file.write(&a.output)?;
    if let Some(mesh) = &a.mesh {
        let n = a.mesh_resolution.max(4);
        result.model.tessellate(n, n).write(mesh)?;
    }
    print!("{}", file.describe());
    println!("wrote {}", a.output.display());
    Ok(())
}

pub fn run_hierarchies(_: HierarchiesArgs) -> CliResult {
    for h in builtin::all() {
        let slots: Vec<&str> = h.slots.iter().map(|s| s.name.as_str()).collect();
        println!(
            "{:<8} {} [slots: {}]",
            h.name,
            h.description,
            slots.join(", ")
        );
    }
    Ok(())
}

pub fn run_model(c: ModelCommand) -> CliResult {
    match c {
        ModelCommand::Show { file } => {
            let f = ModelFile::read(&file)?;
            print!("{}", f.describe());
            Ok(())
        }
    }
}
