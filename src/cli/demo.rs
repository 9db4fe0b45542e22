//! `genscan demo [--out DIR]`: the whole job on built-in data. Renders two
//! synthetic scenes — the fit crate's truth spoon on a desk under Gray-code
//! structured light, and its truth banana on a desk under a desk lamp's
//! shadow sweep — runs the scan pipeline on each, prints the recognition
//! trees and the accuracy against the known truth, and says where the
//! reports are.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use genscan_calibration::Pose;
use genscan_datasets::scene::{ObjectSpec, Scene, ShapeSpec};
use genscan_datasets::{presets, render_kind, Kind};
use genscan_fit::file::ModelFile;
use genscan_fit::hierarchy::builtin;
use genscan_fit::recognise::FitOptions;
use genscan_fit::GenerativeModel;
use nalgebra::Vector3;

use super::CliResult;
use crate::pipeline::output::Staging;
use crate::pipeline::segment::Segmenter;
use crate::pipeline::{self, Placement, ScanConfig};
use crate::report::render::transform_model;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

type CaseFn = fn(&Path, (u32, u32)) -> Result<DemoCase, BoxError>;

/// The marker a demo folder holds, so a later demo may replace it.
const MARKER: &str = "demo.json";

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder (default: ./genscan-demo). An earlier demo there is
    /// replaced; any other non-empty folder is refused unless --force.
    #[arg(long, default_value = "genscan-demo")]
    pub out: PathBuf,
    /// Replace a non-empty output folder even if it holds no earlier demo.
    #[arg(long)]
    pub force: bool,
    /// Camera image size of the renders.
    #[arg(long, value_parser = super::util::parse_size, default_value = "320x240")]
    pub size: (u32, u32),
    /// Only this case: `spoon` (structured light) or `banana` (shadow sweep).
    #[arg(long, value_parser = ["spoon", "banana"])]
    pub case: Option<String>,
    /// Only render the captures (and truth model files) and print the
    /// `genscan scan` command for each, to run the pipeline yourself.
    #[arg(long)]
    pub render_only: bool,
}

/// One demo case: a scene, the true model (camera frame) and the hierarchy.
pub struct DemoCase {
    pub name: &'static str,
    pub kind: Kind,
    pub scene: Scene,
    /// The true model in the camera frame.
    pub truth: GenerativeModel,
    pub hierarchy: &'static str,
    /// The node the truth was built at.
    pub truth_node: Vec<String>,
}

/// The model rotated by `axis_angle_deg` about its own origin and placed so
/// it rests on the desk (lowest point `lift` above z = 0) at (x, y).
fn on_desk(
    m: &GenerativeModel,
    axis_angle_deg: Vector3<f64>,
    x: f64,
    y: f64,
    lift: f64,
) -> GenerativeModel {
    let r = Pose::from_axis_angle(axis_angle_deg.map(f64::to_radians), Vector3::zeros());
    let turned = transform_model(m, &r);
    let pts = turned.sample_grid(120, 120);
    let (mut lo, mut c) = (f64::INFINITY, [0.0; 2]);
    for p in &pts {
        lo = lo.min(p[2]);
        c[0] += p[0] / pts.len() as f64;
        c[1] += p[1] / pts.len() as f64;
    }
    transform_model(
        &turned,
        &Pose::new(
            nalgebra::Matrix3::identity(),
            Vector3::new(x - c[0], y - c[1], lift - lo),
        ),
    )
}

/// Writes the model's tessellation as a PLY mesh and returns a scene object.
fn mesh_object(
    name: &str,
    m: &GenerativeModel,
    dir: &Path,
    albedo: f64,
) -> Result<ObjectSpec, BoxError> {
    let file = dir.join(format!("{name}.ply"));
    m.tessellate(160, 160).write(&file)?;
    Ok(ObjectSpec {
        name: Some(name.into()),
        shape: ShapeSpec::Mesh { file, scale: 1.0 },
        position: [0.0; 3],
        rotation_deg: [0.0; 3],
        albedo,
        texture: None,
    })
}

/// The spoon on a desk under Gray-code structured light, camera closer
/// than the preset's so the spoon fills a good part of a small image.
pub fn spoon_case(dir: &Path, size: (u32, u32)) -> Result<DemoCase, BoxError> {
    let mut s = presets::scene("sphere-on-desk")?;
    s.objects.clear();
    s.camera.eye = [0.0, -230.0, 250.0];
    s.camera.target = [0.0, 0.0, 0.0];
    let s = s.with_size(size.0, size.1);
    // Bowl up (the truth's arcs bulge toward +z), turned on the desk.
    let world = on_desk(
        &genscan_fit::truth::spoon(),
        Vector3::new(180.0, 0.0, 0.0),
        0.0,
        0.0,
        0.5,
    );
    let world = transform_model(
        &world,
        &Pose::from_axis_angle(Vector3::new(0.0, 0.0, 25f64.to_radians()), Vector3::zeros()),
    );
    let mut s = s;
    s.objects.push(mesh_object("spoon", &world, dir, 0.8)?);
    let truth = transform_model(&world, &s.camera.pose()?);
    Ok(DemoCase {
        name: "spoon-structured-light",
        kind: Kind::Graycode,
        scene: s,
        truth,
        hierarchy: "spoon",
        truth_node: vec!["width".into(), "depth".into(), "bend".into()],
    })
}

/// The banana (Snyder's rotating generalized cylinder) lying on a desk,
/// scanned by the shadow of a stick under a desk lamp: the camera sees its
/// upper side only, as in a real single-view scan.
pub fn banana_case(dir: &Path, size: (u32, u32)) -> Result<DemoCase, BoxError> {
    let mut s = presets::scene("desk-lamp-shadow")?;
    s.objects.clear();
    s.camera.eye = [0.0, -300.0, 330.0];
    s.camera.target = [0.0, 0.0, 0.0];
    let mut s = s.with_size(size.0, size.1);
    // Canonical axis (z) along the desk's x, the bend (canonical x) in the
    // desk plane, canonical y up: a 120° turn about (1, 1, 1).
    let a = 120.0 / 3f64.sqrt();
    let world = on_desk(
        &genscan_fit::truth::banana(),
        Vector3::new(a, a, a),
        0.0,
        10.0,
        0.5,
    );
    s.objects.push(mesh_object("banana", &world, dir, 0.8)?);
    let truth = transform_model(&world, &s.camera.pose()?);
    Ok(DemoCase {
        name: "banana-shadow-sweep",
        kind: Kind::Shadow,
        scene: s,
        truth,
        hierarchy: "banana",
        truth_node: vec!["rotation".into(), "scale".into(), "cross_section".into()],
    })
}

/// Renders a case and scans it into `dir/scan`; returns the outcome.
pub fn run_case(case: &DemoCase, dir: &Path, log: bool) -> Result<pipeline::ScanOutcome, BoxError> {
    let capture = dir.join("capture");
    let t0 = Instant::now();
    let summary = render_kind(case.kind, &case.scene, &capture)?;
    if log {
        println!(
            "{:<26} {:>7.2} s  {} images, {}x{}",
            "render (synthetic)",
            t0.elapsed().as_secs_f64(),
            summary.images,
            case.scene.camera.size[0],
            case.scene.camera.size[1]
        );
    }
    ModelFile::from_model(case.truth.clone(), Some("mm".into()))
        .write(&dir.join("truth.model.json"))?;
    let cfg = ScanConfig {
        captures: vec![capture.clone()],
        calib: capture.join(genscan_datasets::capture::RIG_CALIB),
        hierarchy: builtin::by_name(case.hierarchy)?,
        out: dir.join("scan"),
        force: false,
        placement: Placement::Identity,
        icp: false,
        voxel: None,
        decoder: super::scan::default_decoder(),
        shadow: Default::default(),
        discontinuity: Some(Default::default()),
        segmenter: Segmenter::default(),
        outliers: Some(Default::default()),
        max_fit_points: 3000,
        fit: FitOptions::default(),
        truth: Some(case.truth.clone()),
        title: format!("genscan demo: {}", case.name),
        log,
    };
    pipeline::scan(&cfg)
}

/// The recognition tree part of a model file's description.
fn tree_text(m: &ModelFile) -> String {
    let d = m.describe();
    let start = d.find("recognition tree").unwrap_or(d.len());
    let end = d[start..].find("stages:").map_or(d.len(), |e| start + e);
    d[start..end].to_string()
}

pub fn run(a: DemoArgs) -> CliResult {
    let t0 = Instant::now();
    let earlier_demo = a.out.join(MARKER).is_file();
    let staging = Staging::new(&a.out, a.force || earlier_demo, &[])?;
    let root = staging.path().to_path_buf();
    let mut results = Vec::new();
    let cases: [(&str, &str, CaseFn); 2] = [
        ("spoon", "spoon-structured-light", spoon_case),
        ("banana", "banana-shadow-sweep", banana_case),
    ];
    for (short, name, make) in cases {
        if a.case.as_deref().is_some_and(|c| c != short) {
            continue;
        }
        let dir = root.join(name);
        std::fs::create_dir_all(&dir)?;
        let case = make(&dir, a.size)?;
        if a.render_only {
            let capture = dir.join("capture");
            render_kind(case.kind, &case.scene, &capture)?;
            ModelFile::from_model(case.truth.clone(), Some("mm".into()))
                .write(&dir.join("truth.model.json"))?;
            let final_dir = a.out.join(name);
            println!(
                "{name}: genscan scan {c} --calib {c}/{} --hierarchy {} --truth {} -o {}",
                genscan_datasets::capture::RIG_CALIB,
                case.hierarchy,
                final_dir.join("truth.model.json").display(),
                final_dir.join("scan").display(),
                c = final_dir.join("capture").display(),
            );
            continue;
        }
        println!("== {} ({} hierarchy) ==", case.name, case.hierarchy);
        let o = run_case(&case, &dir, true)?;
        print!("{}", tree_text(&o.model));
        let node = if o.model.node.is_empty() {
            "root".to_string()
        } else {
            o.model.node.join(" + ")
        };
        println!(
            "chosen node: {node} (truth: {}); accuracy vs truth: {:.3} % of the major axis",
            case.truth_node.join(" + "),
            o.error_percent.unwrap_or(f64::NAN)
        );
        results.push((case, o));
    }
    if a.render_only {
        super::util::write_atomic(
            &root.join(MARKER),
            b"{\"format\": \"genscan-demo\", \"version\": 1, \"render_only\": true}\n",
        )?;
        staging.commit()?;
        return Ok(());
    }
    let marker = serde_json::json!({
        "format": "genscan-demo",
        "version": 1,
        "cases": results.iter().map(|(c, o)| serde_json::json!({
            "name": c.name,
            "hierarchy": c.hierarchy,
            "node": o.model.node,
            "truth_node": c.truth_node,
            "error_percent": o.error_percent,
            "report": format!("{}/scan/report.html", c.name),
        })).collect::<Vec<_>>(),
    });
    super::util::write_atomic(
        &root.join(MARKER),
        serde_json::to_string_pretty(&marker)?.as_bytes(),
    )?;
    let out = staging.commit()?;
    println!("== done in {:.1} s ==", t0.elapsed().as_secs_f64());
    for (c, o) in &results {
        println!(
            "{}: {:.3} % error; report {}",
            c.name,
            o.error_percent.unwrap_or(f64::NAN),
            out.join(c.name).join("scan").join("report.html").display()
        );
    }
    Ok(())
}
