//! `genscan demo [--out DIR]`: the whole job on built-in data. Renders two
//! synthetic scenes — the fit crate's truth spoon on a desk under Gray-code
//! structured light, seen from four turntable views, and its truth banana
//! on a desk under a desk lamp's shadow sweep, swept four times (rolled
//! over and turned end for end between sweeps) — runs the scan pipeline on
//! each (the views merged by their known poses), prints the recognition
//! trees and the accuracy against the known truth, and says where the
//! reports are. `--case bowl` scans the truth bowl the same way.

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
use crate::pipeline::{self, Placement, ScanConfig};
use crate::report::render::transform_model;
use genscan_reconstruct::segment::Segmenter;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

type CaseFn = fn(&Path, (u32, u32)) -> Result<DemoCase, BoxError>;

/// Complexity penalty of the demo's fits (unit size). The paper's 0.01
/// asks a curve to lower the cost by 0.5 % of the object's size. With the
/// floor-corrected cost the merged spoon views gain 0.0078 from the `bend`
/// curve (√(D² − F²): 0.0137 → 0.0059), so at 0.01 the spoon still stops at
/// width + depth (1.69 % from the truth; the banana keeps all three curves
/// at either Q). The data are far finer than that (0.13 mm RMS on a 137 mm
/// spoon, 0.1 %), so the demo asks for a quarter-percent step instead
/// (`genscan scan --q`).
pub const DEMO_Q: f64 = 0.005;

/// Object points given to the fitter: the voxel-averaged cloud's spacing
/// is part of D's floor, which shrinks the gain of each curve.
pub const DEMO_FIT_POINTS: usize = 6000;

/// Voxel size (mm) fusing overlapping views: one averaged point per cell
/// about a camera pixel's footprint on the object (≈ 1 mm), which keeps the
/// density even where views overlap and quarters the desk's points.
pub const DEMO_VOXEL: f64 = 1.0;

/// The marker a demo folder holds, so a later demo may replace it.
const MARKER: &str = "demo.json";

/// With --render-only, each case folder holds the `genscan scan` arguments
/// for it as a JSON list of strings.
pub const SCAN_ARGS: &str = "scan-args.json";

/// The poses file of a case scanned several times with the object moved.
pub const POSES: &str = "poses.json";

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
    /// Only this case: `spoon` (structured light), `banana` or `bowl`
    /// (shadow sweeps). Without it the demo runs the spoon and the banana
    /// (--render-only renders all three).
    #[arg(long, value_parser = ["spoon", "banana", "bowl"])]
    pub case: Option<String>,
    /// Only render the captures (and truth model files) and print the
    /// `genscan scan` command for each, to run the pipeline yourself (also
    /// written to each case folder as scan-args.json).
    #[arg(long)]
    pub render_only: bool,
}

/// One demo case: a scene, the true model (camera frame) and the hierarchy.
pub struct DemoCase {
    pub name: &'static str,
    /// Graycode or Shadow for one view; Turntable for several Gray-code
    /// views of the object turned on a turntable (`scene.turntable`).
    pub kind: Kind,
    pub scene: Scene,
    /// The true model in the camera frame.
    pub truth: GenerativeModel,
    pub hierarchy: &'static str,
    /// The node the truth was built at.
    pub truth_node: Vec<String>,
    /// For several scans of one kind: the object's rigid motion (world
    /// frame) before each (the first is the identity); empty for one scan.
    pub moves: Vec<Pose>,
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

/// Turntable views of the demo spoon: one view from 47° elevation leaves
/// about a quarter of its surface unseen (the bowl's far wall hides part
/// of its inside from the camera, the near wall shades part from the
/// projector), so, as a person with a turntable would, the demo scans it
/// from this many directions and merges them.
pub const SPOON_VIEWS: u32 = 4;

/// The spoon on a desk under Gray-code structured light, camera closer
/// than the preset's so the spoon fills a good part of a small image,
/// turned on a turntable through [`SPOON_VIEWS`] views.
pub fn spoon_case(dir: &Path, size: (u32, u32)) -> Result<DemoCase, BoxError> {
    let mut s = presets::scene("sphere-on-desk")?;
    s.objects.clear();
    s.camera.eye = [0.0, -230.0, 250.0];
    s.camera.target = [0.0, 0.0, 0.0];
    let mut s = s.with_size(size.0, size.1);
    // A projector matched to the camera: about one projector column per
    // camera pixel on the spoon (a 1280-wide projector would put four
    // stripes of the finest code into each pixel of a 320-wide image).
    if let Some(p) = &mut s.projector {
        let w = (2 * size.0).clamp(64, 4096);
        p.size = [w, (w * 5 / 8).max(2)];
    }
    s.turntable = Some(genscan_datasets::scene::TurntableSpec {
        views: SPOON_VIEWS,
        center: [0.0, 0.0],
        step_deg: 360.0 / SPOON_VIEWS as f64,
    });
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
    s.objects.push(mesh_object("spoon", &world, dir, 0.8)?);
    let truth = transform_model(&world, &s.camera.pose()?);
    Ok(DemoCase {
        name: "spoon-structured-light",
        kind: Kind::Turntable,
        scene: s,
        truth,
        hierarchy: "spoon",
        truth_node: vec!["width".into(), "depth".into(), "bend".into()],
        moves: vec![],
    })
}

/// How the demo places the banana for each shadow sweep: (roll about its
/// length, turn about the vertical), degrees, applied to its first pose.
/// The lamp and the camera are above the desk, so one sweep measures only
/// a band of a lying banana (a third of its surface): the top and the
/// upper part of the side facing lamp and camera. Rolling it over shows
/// the underside; turning it end for end shows the other side and the
/// other end (each end faces away from the lamp or from the camera in one
/// heading). Four sweeps measure 89 % of the surface (0.46 % error, all
/// three curves). Two sweeps, only rolled over, measured 61 %: bands along
/// both sides were missing and the fit traded the bend for an off-centre
/// cross-section (node scale + cross_section, 1.26 %).
pub const BANANA_SWEEPS: [(f64, f64); 4] = [(0.0, 0.0), (180.0, 0.0), (0.0, 180.0), (180.0, 180.0)];

/// The banana's heading on the desk (degrees about the vertical from the
/// desk's x axis). The lamp shines from −x and the camera looks from −y:
/// at heading 0° a long side faces the camera but takes the lamp's light
/// at grazing incidence; at −45° it faces both.
pub const BANANA_HEADING_DEG: f64 = -45.0;

/// The banana (Snyder's rotating generalized cylinder) lying on a desk,
/// scanned by the shadow of a stick under a desk lamp. The lamp shines from
/// above, so a banana lying on the desk never shows its lower half lit (a
/// turntable does not help). As a person would, the demo sweeps it, rolls
/// it over about its length or turns it end for end, and sweeps again
/// ([`BANANA_SWEEPS`]); every sweep's pose is written to a poses file.
pub fn banana_case(dir: &Path, size: (u32, u32)) -> Result<DemoCase, BoxError> {
    let mut s = presets::scene("desk-lamp-shadow")?;
    s.objects.clear();
    s.camera.eye = [0.0, -300.0, 330.0];
    s.camera.target = [0.0, 0.0, 0.0];
    let mut s = s.with_size(size.0, size.1);
    // Canonical axis (z) along the desk's x, the bend (canonical x) in the
    // desk plane, canonical y up: a 120° turn about (1, 1, 1); then turned
    // to its heading about the vertical.
    let a = (120f64 / 3f64.sqrt()).to_radians();
    let lay = nalgebra::Rotation3::new(Vector3::new(a, a, a));
    let head =
        nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), BANANA_HEADING_DEG.to_radians());
    let turn = nalgebra::UnitQuaternion::from_rotation_matrix(&(head * lay));
    let world = on_desk(
        &genscan_fit::truth::banana(),
        turn.scaled_axis().map(f64::to_degrees),
        0.0,
        10.0,
        0.5,
    );
    s.objects.push(mesh_object("banana", &world, dir, 0.8)?);
    let length = head * Vector3::x();
    let moves = BANANA_SWEEPS
        .iter()
        .map(|&(roll, turn)| placed(&world, &length, roll.to_radians(), turn.to_radians(), 0.5))
        .collect();
    let truth = transform_model(&world, &s.camera.pose()?);
    Ok(DemoCase {
        name: "banana-shadow-sweep",
        kind: Kind::Shadow,
        scene: s,
        truth,
        hierarchy: "banana",
        truth_node: vec!["rotation".into(), "scale".into(), "cross_section".into()],
        moves,
    })
}

/// How the demo places the bowl for each shadow sweep (roll about the
/// desk's x axis, turn about the vertical; degrees): mouth up, then turned
/// upside down. A turn about the vertical alone would show a surface of
/// revolution exactly as before.
pub const BOWL_SWEEPS: [(f64, f64); 2] = [(0.0, 0.0), (180.0, 0.0)];

/// The fit crate's truth bowl (a surface of revolution in the banana
/// hierarchy, node `scale`) standing on the desk, mouth up, under the same
/// lamp and stick as the banana; swept, turned upside down and swept again.
pub fn bowl_case(dir: &Path, size: (u32, u32)) -> Result<DemoCase, BoxError> {
    let mut s = presets::scene("desk-lamp-shadow")?;
    s.objects.clear();
    s.camera.eye = [0.0, -300.0, 330.0];
    s.camera.target = [0.0, 0.0, 0.0];
    let mut s = s.with_size(size.0, size.1);
    // The truth's mouth faces −z (toward a camera looking along +z): a
    // half turn about x stands it on the desk, mouth up.
    let world = on_desk(
        &genscan_fit::truth::bowl(),
        Vector3::new(180.0, 0.0, 0.0),
        0.0,
        10.0,
        0.5,
    );
    s.objects.push(mesh_object("bowl", &world, dir, 0.8)?);
    let moves = BOWL_SWEEPS
        .iter()
        .map(|&(roll, turn)| {
            placed(
                &world,
                &Vector3::x(),
                roll.to_radians(),
                turn.to_radians(),
                0.5,
            )
        })
        .collect();
    let truth = transform_model(&world, &s.camera.pose()?);
    Ok(DemoCase {
        name: "bowl-shadow-sweep",
        kind: Kind::Shadow,
        scene: s,
        truth,
        hierarchy: "banana",
        truth_node: vec!["scale".into()],
        moves,
    })
}

/// The rigid motion (world frame) that rolls `m` by `roll` about the
/// horizontal direction `axis` through its centre, turns it by `turn`
/// about the vertical through its centre, and sets it back on the desk,
/// lowest point `lift` above it. The identity for no roll and no turn.
fn placed(m: &GenerativeModel, axis: &Vector3<f64>, roll: f64, turn: f64, lift: f64) -> Pose {
    if roll == 0.0 && turn == 0.0 {
        return Pose::identity();
    }
    let pts = m.sample_grid(120, 120);
    let n = pts.len() as f64;
    let c = pts.iter().fold(Vector3::zeros(), |a, p| {
        a + Vector3::new(p[0], p[1], p[2]) / n
    });
    let r = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), turn)
        * nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(*axis), roll);
    let moved = Pose::new(*r.matrix(), c - r * c);
    let lo = pts
        .iter()
        .map(|p| moved.apply(&nalgebra::Point3::new(p[0], p[1], p[2])).z)
        .fold(f64::INFINITY, f64::min);
    Pose::new(
        moved.rotation,
        moved.translation + Vector3::new(0.0, 0.0, lift - lo),
    )
}

/// What `genscan scan` is given for a case rendered into `capture`.
pub struct ScanPlan {
    pub captures: Vec<PathBuf>,
    pub calib: PathBuf,
    pub placement: Placement,
    /// Voxel fusion of several views ([`DEMO_VOXEL`]); None for one view.
    pub voxel: Option<f64>,
}

impl ScanPlan {
    pub fn of(case: &DemoCase, capture: &Path) -> Result<ScanPlan, BoxError> {
        let calib_name = genscan_datasets::capture::RIG_CALIB;
        Ok(match &case.scene.turntable {
            Some(t) => {
                // The renderer's turntable turns the objects about the world's
                // vertical through `center`; the scan wants that axis in the
                // first view's camera frame (the camera stays put).
                let cam = case.scene.camera.pose()?;
                let axis = cam.apply_vector(&Vector3::z());
                let centre = cam.apply(&nalgebra::Point3::new(t.center[0], t.center[1], 0.0));
                let captures: Vec<PathBuf> = (0..t.views)
                    .map(|i| capture.join(format!("view_{i:02}")))
                    .collect();
                ScanPlan {
                    calib: captures[0].join(calib_name),
                    captures,
                    placement: Placement::Turntable {
                        axis,
                        centre,
                        angles: (0..t.views).map(|i| t.step_deg * i as f64).collect(),
                    },
                    voxel: (t.views > 1).then_some(DEMO_VOXEL),
                }
            }
            None if case.moves.len() > 1 => {
                let captures: Vec<PathBuf> = (0..case.moves.len())
                    .map(|i| capture.join(format!("view_{i:02}")))
                    .collect();
                ScanPlan {
                    calib: captures[0].join(calib_name),
                    captures,
                    placement: Placement::File(capture.join(POSES)),
                    voxel: Some(DEMO_VOXEL),
                }
            }
            None => ScanPlan {
                captures: vec![capture.to_path_buf()],
                calib: capture.join(calib_name),
                placement: Placement::Identity,
                voxel: None,
            },
        })
    }

    /// The `genscan scan` arguments (without the output folder).
    pub fn args(&self, hierarchy: &str, truth: &Path) -> Vec<String> {
        let mut a: Vec<String> = vec!["scan".into()];
        a.extend(self.captures.iter().map(|c| c.display().to_string()));
        a.push(format!("--calib={}", self.calib.display()));
        a.push(format!("--hierarchy={hierarchy}"));
        if let Placement::File(f) = &self.placement {
            a.push(format!("--poses={}", f.display()));
        }
        if let Placement::Turntable {
            axis,
            centre,
            angles,
        } = &self.placement
        {
            a.push(format!("--turntable={},{},{}", axis.x, axis.y, axis.z));
            a.push(format!("--center={},{},{}", centre.x, centre.y, centre.z));
            a.push(format!(
                "--angles={}",
                angles
                    .iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            ));
        }
        if let Some(v) = self.voxel {
            a.push(format!("--voxel={v}"));
        }
        a.push(format!("--q={DEMO_Q}"));
        a.push(format!("--max-fit-points={DEMO_FIT_POINTS}"));
        a.push(format!("--truth={}", truth.display()));
        a
    }
}

/// Renders a case's capture(s) into `capture`; returns the image count.
/// Gray-code turntables use the datasets renderer; other kinds with a
/// turntable are rendered view by view with the objects turned the same
/// way (about the world's vertical through the centre; desk, camera and
/// lights stay put), into `view_00`, `view_01`, ….
pub fn render_case(case: &DemoCase, capture: &Path) -> Result<usize, BoxError> {
    if case.moves.len() > 1 {
        return render_moves(case, capture);
    }
    let t = match (&case.kind, &case.scene.turntable) {
        (Kind::Turntable, _) | (_, None) => {
            return Ok(render_kind(case.kind, &case.scene, capture)?.images)
        }
        (_, Some(t)) => t,
    };
    std::fs::create_dir_all(capture)?;
    let centre = Vector3::new(t.center[0], t.center[1], 0.0);
    let mut images = 0;
    for i in 0..t.views {
        let rz = nalgebra::Rotation3::from_axis_angle(
            &Vector3::z_axis(),
            (t.step_deg * i as f64).to_radians(),
        );
        let mut s = case.scene.clone();
        s.turntable = None;
        for o in &mut s.objects {
            let r =
                rz * nalgebra::Rotation3::new(Vector3::from(o.rotation_deg).map(f64::to_radians));
            o.rotation_deg = r.scaled_axis().map(f64::to_degrees).into();
            o.position = (centre + rz * (Vector3::from(o.position) - centre)).into();
        }
        images += render_kind(case.kind, &s, &capture.join(format!("view_{i:02}")))?.images;
    }
    Ok(images)
}

/// One capture per rigid motion of the objects (`view_00`, …) and the
/// poses file placing every view in the first one's camera frame: a point
/// of view k maps by C·M_k⁻¹·C⁻¹ (C the camera's T_cam_world, M_k the
/// motion in the world).
fn render_moves(case: &DemoCase, capture: &Path) -> Result<usize, BoxError> {
    use genscan_reconstruct::poses::{write_poses, ViewPose};
    std::fs::create_dir_all(capture)?;
    let cam = case.scene.camera.pose()?;
    let mut images = 0;
    let mut poses = Vec::new();
    for (i, m) in case.moves.iter().enumerate() {
        let mut s = case.scene.clone();
        for o in &mut s.objects {
            let r = m.rotation
                * nalgebra::Rotation3::new(Vector3::from(o.rotation_deg).map(f64::to_radians))
                    .matrix();
            // Through a quaternion: a half turn's axis is lost by the
            // rotation matrix's skew part but kept by the quaternion.
            let r = nalgebra::UnitQuaternion::from_matrix(&r);
            o.rotation_deg = r.scaled_axis().map(f64::to_degrees).into();
            o.position = m
                .apply(&nalgebra::Point3::from(Vector3::from(o.position)))
                .coords
                .into();
        }
        let name = format!("view_{i:02}");
        images += render_kind(case.kind, &s, &capture.join(&name))?.images;
        poses.push(ViewPose {
            scan: PathBuf::from(&name),
            pose: cam.compose(&m.inverse()).compose(&cam.inverse()),
        });
    }
    write_poses(capture.join(POSES), &poses, "mm")?;
    Ok(images)
}

/// Renders a case and scans it into `dir/scan`; returns the outcome.
pub fn run_case(case: &DemoCase, dir: &Path, log: bool) -> Result<pipeline::ScanOutcome, BoxError> {
    let capture = dir.join("capture");
    let t0 = Instant::now();
    let images = render_case(case, &capture)?;
    if log {
        crate::outln!(
            "{:<26} {:>7.2} s  {} images, {}x{}",
            "render (synthetic)",
            t0.elapsed().as_secs_f64(),
            images,
            case.scene.camera.size[0],
            case.scene.camera.size[1]
        );
    }
    ModelFile::from_model(case.truth.clone(), Some("mm".into()))
        .write(&dir.join("truth.model.json"))?;
    let plan = ScanPlan::of(case, &capture)?;
    let cfg = ScanConfig {
        captures: plan.captures,
        calib: plan.calib,
        hierarchy: builtin::by_name(case.hierarchy)?,
        out: dir.join("scan"),
        force: false,
        placement: plan.placement,
        icp: false,
        voxel: plan.voxel,
        decoder: super::scan::default_decoder(),
        shadow: Default::default(),
        discontinuity: Some(Default::default()),
        segmenter: Segmenter::default(),
        outliers: Some(Default::default()),
        max_fit_points: DEMO_FIT_POINTS,
        fit: FitOptions {
            q: DEMO_Q,
            ..FitOptions::default()
        },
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
    // (short name, folder, scene, run by default)
    let cases: [(&str, &str, CaseFn, bool); 3] = [
        ("spoon", "spoon-structured-light", spoon_case, true),
        ("banana", "banana-shadow-sweep", banana_case, true),
        ("bowl", "bowl-shadow-sweep", bowl_case, false),
    ];
    for (short, name, make, default) in cases {
        let wanted = match a.case.as_deref() {
            Some(c) => c == short,
            None => default || a.render_only,
        };
        if !wanted {
            continue;
        }
        let dir = root.join(name);
        std::fs::create_dir_all(&dir)?;
        let case = make(&dir, a.size)?;
        if a.render_only {
            let capture = dir.join("capture");
            render_case(&case, &capture)?;
            ModelFile::from_model(case.truth.clone(), Some("mm".into()))
                .write(&dir.join("truth.model.json"))?;
            // The command (and its arguments as JSON, for scripts and the
            // end-to-end tests) with the folder's final paths.
            let final_dir = a.out.join(name);
            let plan = ScanPlan::of(&case, &final_dir.join("capture"))?;
            let mut args = plan.args(case.hierarchy, &final_dir.join("truth.model.json"));
            args.push(format!("--output={}", final_dir.join("scan").display()));
            super::util::write_atomic(
                &dir.join(SCAN_ARGS),
                serde_json::to_string_pretty(&args)?.as_bytes(),
            )?;
            crate::outln!("{name}: genscan {}", args.join(" "));
            continue;
        }
        crate::outln!("== {} ({} hierarchy) ==", case.name, case.hierarchy);
        let o = run_case(&case, &dir, true)?;
        crate::out!("{}", tree_text(&o.model));
        crate::outln!(
            "chosen node: {} (truth: {}); accuracy vs truth: {:.3} % of the major axis",
            o.model.node_in_words(),
            genscan_fit::file::node_label(&case.truth_node),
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
    crate::outln!("== done in {:.1} s ==", t0.elapsed().as_secs_f64());
    for (c, o) in &results {
        crate::outln!(
            "{}: {:.3} % error; report {}",
            c.name,
            o.error_percent.unwrap_or(f64::NAN),
            out.join(c.name).join("scan").join("report.html").display()
        );
    }
    Ok(())
}
