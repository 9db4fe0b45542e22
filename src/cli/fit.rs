//! `genscan fit`, `genscan hierarchies` and `genscan model show`: the
//! generative fitter of genscan-fit on point clouds and range images.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand, ValueEnum};
use genscan_fit::file::ModelFile;
use genscan_fit::hierarchy::builtin;
use genscan_fit::objective::RobustLoss;
use genscan_fit::optimize::Optimizer;
use genscan_fit::recognise::{FitOptions, Fitter, Search};
use genscan_fit::Sensor;

use super::CliResult;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum OptimizerArg {
    /// Nonlinear conjugate gradients (the paper's optimiser).
    Cg,
    /// Levenberg–Marquardt on the sparse residuals.
    Lm,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum CostArg {
    /// The paper's C = D + N·Q.
    Paper,
    /// D's floor (noise, data and sample spacing) taken out in quadrature:
    /// for sparse or noisy data.
    Floor,
}

/// What `fit` does with a support (desk, wall) under the object.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SupportArg {
    /// `remove` for range images (a view in its camera's frame, as `scan`
    /// segments it); for clouds, only a warning when one holds a plane that
    /// reaches beyond the rest (a desk), since a cloud from elsewhere is
    /// often the object alone.
    Auto,
    /// Remove support planes and keep the largest connected cluster, as
    /// `scan` does; seen from anywhere (a cloud), a plane counts as a
    /// support only if it reaches beyond what stands on it, so an object's
    /// own flat face stays.
    Remove,
    /// Fit every point (the input is already the object alone).
    Keep,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum OnOff {
    On,
    Off,
}

/// `x,y,z` in the input's coordinates.
fn parse_sensor(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("`{s}`: expected x,y,z (three numbers)"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|a| a.is_finite()) => Ok([x, y, z]),
        _ => Err(format!("`{s}`: expected x,y,z (three finite numbers)")),
    }
}

/// `fit`'s default `--max-fit-points`: large clouds (a whole range image)
/// are subsampled, the clouds of one object rarely.
const FIT_MAX_POINTS: usize = 20_000;

/// The largest `--mesh-resolution`: 2048² vertices are about 100 MB.
const MAX_MESH_RESOLUTION: usize = 2048;

fn parse_mesh_resolution(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (4..=MAX_MESH_RESOLUTION).contains(&n) => Ok(n),
        _ => Err(format!(
            "`{s}`: expected a whole number from 4 to {MAX_MESH_RESOLUTION}"
        )),
    }
}

/// Checks `fit`'s outputs and defers their writes to one commit.
fn fit_outputs(
    a: &FitArgs,
) -> Result<genscan_acquire::PendingOutputs, genscan_acquire::AcquireError> {
    let mut outputs: Vec<super::util::Output> = vec![("-o", &a.output, &["json"])];
    if let Some(m) = &a.mesh {
        outputs.push(("--mesh", m, genscan_reconstruct::io::MESH_FILE_EXTENSIONS));
    }
    let hierarchy = Path::new(&a.hierarchy);
    let inputs = a.inputs.iter().map(PathBuf::as_path);
    let inputs = inputs.chain(a.segmentation.as_deref());
    super::util::outputs(&outputs, inputs.chain([hierarchy]))
}

/// Writes a model file through the shared atomic writer (so it joins the
/// pending outputs), naming it in any error.
fn write_model_json(path: &Path, json: &str) -> CliResult {
    super::util::write_atomic(path, json.as_bytes())
        .map_err(|e| format!("{}: {e}", path.display()).into())
}

#[derive(Args, Debug)]
pub struct FitArgs {
    /// Point clouds (.ply) or range images (.exr), merged into one cloud.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Model hierarchy: a built-in name (see `genscan hierarchies`) or a
    /// hierarchy file (.toml, format genscan-hierarchy; or .json).
    #[arg(long)]
    pub hierarchy: String,
    /// Complexity penalty Q per curve at unit size (eq. 1).
    #[arg(long, default_value_t = 0.01)]
    pub q: f64,
    /// Fraction of Q charged for a level that frees one held global scalar
    /// (a superquadric's taper or bend) rather than adding a curve.
    #[arg(long, default_value_t = 0.25)]
    pub global_level_weight: f64,
    /// Optimiser of every pass.
    #[arg(long, value_enum, default_value = "lm")]
    pub optimizer: OptimizerArg,
    /// Output model file (*.model.json).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the tessellated model (.ply, .obj or .glb).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// For a composite hierarchy (e.g. cup): the part of each input point,
    /// one per line (index or name), instead of the split by initial guess.
    #[arg(long)]
    pub segmentation: Option<PathBuf>,
    /// Tessellation of --mesh, u × v (4 to 2048).
    #[arg(long, default_value_t = 64, value_parser = parse_mesh_resolution)]
    pub mesh_resolution: usize,
    /// Search of the hierarchy: greedy (the paper's), beam:K or exhaustive.
    #[arg(long, default_value = "greedy")]
    pub search: Search,
    /// Robust loss on the data→model error: none, huber:δ or trim:f
    /// (δ at unit size, where the data's major axis spans 2). Named as in
    /// `genscan scan`; `--robust` is the Gray-code decoder's robust bits.
    #[arg(long, default_value = "none")]
    pub robust_loss: RobustLoss,
    /// Leave model surface no sensor could have seen out of the error
    /// (sensors: the cameras of EXR range images and every --sensor).
    #[arg(long, value_enum, default_value = "on")]
    pub visibility: OnOff,
    /// Position x,y,z of a sensor that took the data, in the input's
    /// coordinates (repeatable; PLY clouds carry none).
    #[arg(long, value_parser = parse_sensor)]
    pub sensor: Vec<[f64; 3]>,
    /// Position x,y,z of the light (projector, lamp) the data of the k-th
    /// --sensor needed: model surface counts as seen only where it is lit
    /// too (repeatable, in --sensor order).
    #[arg(long, value_parser = parse_sensor)]
    pub light: Vec<[f64; 3]>,
    /// Recognition cost.
    #[arg(long, value_enum, default_value = "floor")]
    pub cost: CostArg,
    /// A support under the object (the desk of a range image): removed as
    /// `scan` does, kept, or (auto) removed from range images and reported
    /// in clouds.
    #[arg(long, value_enum, default_value = "auto")]
    pub support: SupportArg,
    /// At most this many points are given to the fitter (an even voxel
    /// subsample of real points, as `scan` takes). Higher than `scan`'s
    /// default: a cloud given to `fit` is often already the object alone,
    /// sampled in its parameters, and thin parts (a ladle's handle) lose
    /// accuracy at a few thousand even points.
    #[arg(long, default_value_t = FIT_MAX_POINTS)]
    pub max_fit_points: usize,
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

/// One input: its cloud, the sensor that took it (range images record
/// their camera) and whether its points are in that camera's frame.
struct Input {
    cloud: genscan_reconstruct::PointCloud,
    sensor: Option<Sensor>,
    camera_frame: bool,
}

fn read_input(path: &Path) -> Result<Input, Box<dyn std::error::Error + Send + Sync>> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let mut sensor = None;
    let mut cloud = match ext.as_deref() {
        Some("ply") => genscan_reconstruct::io::read_ply(path)?,
        Some("exr") => {
            let r = genscan_reconstruct::io::read_range_exr(path)?;
            // Range-image points are in their camera's frame: the camera
            // sits at the origin looking along +z.
            sensor = Some(Sensor {
                origin: [0.0; 3],
                direction: Some([0.0, 0.0, 1.0]),
                // Half the diagonal field of view, with a little margin.
                half_fov_deg: r
                    .camera
                    .as_ref()
                    .map(|c| (c.half_diagonal_fov_deg() * 1.05).min(179.0)),
                // The projector or lamp its points needed, when recorded.
                light: r.light.map(|l| genscan_fit::Light {
                    origin: l.position,
                    direction: l.direction,
                    half_fov_deg: l.half_fov_deg,
                }),
            });
            r.to_cloud()
        }
        _ => {
            return Err(format!(
                "{}: expected a .ply point cloud or an .exr range image",
                path.display()
            )
            .into())
        }
    };
    cloud.points.retain(|p| p.iter().all(|x| x.is_finite()));
    cloud.normals.clear();
    cloud.colors.clear();
    cloud.confidence.clear();
    if cloud.points.is_empty() {
        return Err(format!("{}: no valid points", path.display()).into());
    }
    Ok(Input {
        camera_frame: sensor.is_some(),
        cloud,
        sensor,
    })
}

/// The object's points of every input (its support removed unless
/// `--support keep`), then an even subsample of at most `--max-fit-points`;
/// prints what was kept.
fn object_points(a: &FitArgs, inputs: Vec<Input>) -> Result<Vec<[f64; 3]>, String> {
    use genscan_reconstruct::filters::VoxelGrid;
    use genscan_reconstruct::segment::{Segmenter, Viewpoint};
    // Labels name the input points in order: nothing may be taken away.
    let labelled = a.segmentation.is_some();
    let mut object = genscan_reconstruct::PointCloud::default();
    let mut total = 0;
    for (path, input) in a.inputs.iter().zip(inputs) {
        let cloud = input.cloud;
        total += cloud.len();
        object.unit = cloud.unit.clone();
        if labelled || matches!(a.support, SupportArg::Keep) {
            object.points.extend(cloud.points);
            continue;
        }
        let seg = Segmenter {
            viewpoint: if input.camera_frame {
                Viewpoint::Camera
            } else {
                Viewpoint::Unknown
            },
            ..Segmenter::default()
        }
        .segment(&cloud.points, &[]);
        if matches!(a.support, SupportArg::Auto) && !input.camera_frame {
            // Only a warning here: a cloud too small to segment is fitted
            // (or refused by the fitter) as it is.
            if let Some(p) = seg.as_ref().ok().and_then(|s| s.planes.first()) {
                eprintln!(
                    "warning: {}: {} of its {} points lie on one plane that reaches beyond the \
                     rest (a desk or wall?); fitting every point: `--support remove` takes the \
                     plane away, `--support keep` silences this",
                    path.display(),
                    p.inliers,
                    cloud.len()
                );
            }
            object.points.extend(cloud.points);
            continue;
        }
        let seg = seg.map_err(|e| format!("{}: {e}", path.display()))?;
        crate::outln!(
            "{}: {}{}",
            path.display(),
            seg.summary(&cloud.unit),
            if seg.planes.is_empty() {
                ""
            } else {
                " (--support keep fits every point)"
            }
        );
        object.points.extend(
            cloud
                .points
                .iter()
                .zip(&seg.keep)
                .filter(|(_, &k)| k)
                .map(|(p, _)| *p),
        );
    }
    if labelled {
        crate::outln!(
            "fitting all {total} points to `{}` (--segmentation labels every input point)",
            a.hierarchy
        );
        return Ok(object.points.iter().map(|p| [p.x, p.y, p.z]).collect());
    }
    let (fit, voxel) = VoxelGrid::even_sample(&object, a.max_fit_points, true)
        .map_err(|e| format!("{}: {e}", a.inputs[0].display()))?;
    let unit = &object.unit;
    crate::outln!(
        "fitting {} of {total} points{} to `{}`",
        fit.len(),
        match voxel {
            Some(v) => format!(
                " (one per {v:.3} {unit} voxel, --max-fit-points {})",
                a.max_fit_points
            ),
            None => String::new(),
        },
        a.hierarchy
    );
    Ok(fit.points.iter().map(|p| [p.x, p.y, p.z]).collect())
}

/// `--q` and `--global-level-weight`, checked before any input is read.
pub fn check_cost_args(q: f64, global_level_weight: f64) -> CliResult {
    if !(q >= 0.0 && q.is_finite()) {
        return Err(format!("--q {q}: must be a finite number ≥ 0").into());
    }
    if !(global_level_weight > 0.0 && global_level_weight <= 1.0) {
        return Err(format!(
            "--global-level-weight {global_level_weight}: must be in (0, 1] (the fraction of Q a freed global costs)"
        )
        .into());
    }
    Ok(())
}

pub fn run_fit(a: FitArgs) -> CliResult {
    check_cost_args(a.q, a.global_level_weight)?;
    let pending = fit_outputs(&a)?;
    let composite = genscan_fit::composite::CompositeHierarchy::is_composite(&a.hierarchy);
    if a.segmentation.is_some() && !composite {
        return Err(format!(
            "--segmentation needs a composite hierarchy (e.g. cup); `{}` is a single one",
            a.hierarchy
        )
        .into());
    }
    let hierarchy = if composite {
        None
    } else {
        Some(genscan_fit::Hierarchy::load(&a.hierarchy)?)
    };
    let mut unit = None;
    if a.light.len() > a.sensor.len() {
        return Err(format!(
            "{} --light but {} --sensor: each light belongs to the --sensor in the same place",
            a.light.len(),
            a.sensor.len()
        )
        .into());
    }
    let mut sensors: Vec<Sensor> = a
        .sensor
        .iter()
        .enumerate()
        .map(|(k, &o)| match a.light.get(k) {
            Some(&l) => Sensor::at(o).with_light(genscan_fit::Light::at(l)),
            None => Sensor::at(o),
        })
        .collect();
    let mut inputs = Vec::new();
    for p in &a.inputs {
        let input = read_input(p)?;
        unit.get_or_insert(input.cloud.unit.clone());
        if let Some(s) = input.sensor.clone() {
            if !sensors.contains(&s) {
                sensors.push(s);
            }
        }
        inputs.push(input);
    }
    let points = object_points(&a, inputs)?;
    let cloud_name = match &a.inputs[..] {
        [one] => one.display().to_string(),
        many => format!("the {} inputs", many.len()),
    };
    let options = FitOptions {
        q: a.q,
        global_level_weight: a.global_level_weight,
        optimizer: match a.optimizer {
            OptimizerArg::Cg => Optimizer::ConjugateGradient,
            OptimizerArg::Lm => Optimizer::LevenbergMarquardt,
        },
        search: a.search,
        floor_corrected_cost: matches!(a.cost, CostArg::Floor),
        robust: a.robust_loss,
        visibility: match a.visibility {
            OnOff::On => Some(Default::default()),
            OnOff::Off => None,
        },
        ..FitOptions::default()
    };
    let Some(hierarchy) = hierarchy else {
        run_composite(&a, &points, unit, options, &cloud_name)?;
        pending.commit()?;
        crate::outln!("wrote {}", a.output.display());
        return Ok(());
    };
    let spinner = crate::pipeline::spinner(&format!("fitting `{}`", a.hierarchy));
    let result = Fitter::new(options).fit_with_sensors(&points, &sensors, &hierarchy);
    drop(spinner);
    let result = result.map_err(|e| format!("{cloud_name}: {e}"))?;
    let unit = unit.filter(|u| !u.is_empty());
    let file = ModelFile::from_fit(&result, unit.clone());
    write_model_json(&a.output, &file.to_json())?;
    if let Some(mesh) = &a.mesh {
        let n = a.mesh_resolution;
        let u = unit.as_deref().unwrap_or("mm");
        crate::pipeline::output::write_model_mesh(&result.model.tessellate(n, n), u, mesh)?;
    }
    pending.commit()?;
    crate::out!("{}", file.describe());
    crate::outln!("wrote {}", a.output.display());
    Ok(())
}

/// `genscan fit --hierarchy cup`: a composite model, split by the initial
/// guess or by `--segmentation`.
fn run_composite(
    a: &FitArgs,
    points: &[[f64; 3]],
    unit: Option<String>,
    options: FitOptions,
    cloud_name: &str,
) -> CliResult {
    use genscan_fit::composite::{
        read_segmentation, CompositeFitter, CompositeHierarchy, CompositeModelFile,
    };
    let h = CompositeHierarchy::load(&a.hierarchy)?;
    let seg = a
        .segmentation
        .as_deref()
        .map(|p| read_segmentation(p, &h))
        .transpose()?;
    if let (Some(seg), Some(path)) = (&seg, &a.segmentation) {
        if seg.len() != points.len() {
            return Err(format!(
                "{}: {} labels, but {cloud_name} holds {} points (one label per point, in order)",
                path.display(),
                seg.len(),
                points.len()
            )
            .into());
        }
    }
    let fitter = CompositeFitter {
        fitter: Fitter::new(options),
    };
    let spinner = crate::pipeline::spinner(&format!("fitting `{}`", a.hierarchy));
    let fit = fitter.fit(points, &h, seg.as_deref());
    drop(spinner);
    let fit = fit.map_err(|e| format!("{cloud_name}: {e}"))?;
    let unit = unit.filter(|u| !u.is_empty());
    let file = CompositeModelFile::from_fit(&fit, unit.clone());
    write_model_json(&a.output, &file.to_json())?;
    if let Some(mesh) = &a.mesh {
        let n = a.mesh_resolution;
        let u = unit.as_deref().unwrap_or("mm");
        crate::pipeline::output::write_model_mesh(&fit.model.tessellate(n, n), u, mesh)?;
    }
    crate::out!("{}", file.describe());
    Ok(())
}

pub fn run_hierarchies(_: HierarchiesArgs) -> CliResult {
    let singles = builtin::all();
    let composites = genscan_fit::hierarchy_file::builtin_composites();
    // One column for the names, as wide as the longest.
    let w = singles
        .iter()
        .map(|h| h.name.len())
        .chain(composites.iter().map(|c| c.name.len()))
        .max()
        .unwrap_or(0);
    for h in singles {
        let slots: Vec<&str> = h.slots.iter().map(|s| s.name.as_str()).collect();
        let source = genscan_fit::hierarchy_file::builtin_file(&h.name)
            .map(|f| format!(" (file {f})"))
            .unwrap_or_default();
        crate::outln!(
            "{:<w$}  {} [slots: {}]{source}",
            h.name,
            h.description,
            slots.join(", ")
        );
    }
    for c in composites {
        let parts: Vec<String> = c
            .parts
            .iter()
            .map(|p| format!("{} = {}", p.name, p.hierarchy.name))
            .collect();
        crate::outln!(
            "{:<w$}  {} [parts: {}] (composite, file {}.toml)",
            c.name,
            c.description,
            parts.join(", "),
            c.name
        );
    }
    Ok(())
}

pub fn run_model(c: ModelCommand) -> CliResult {
    match c {
        ModelCommand::Show { file } => {
            let f = match ModelFile::read(&file) {
                Ok(f) => f,
                Err(e) => {
                    // A composite model file (`genscan fit --hierarchy cup`)?
                    use genscan_fit::composite::CompositeModelFile;
                    return match CompositeModelFile::read(&file) {
                        Ok(c) => {
                            crate::out!("{}", c.describe());
                            Ok(())
                        }
                        Err(_) => Err(e.into()),
                    };
                }
            };
            crate::out!("{}", f.describe());
            Ok(())
        }
    }
}
