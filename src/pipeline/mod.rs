//! The scan pipeline: capture folders → decode → triangulate → merge →
//! segment → fit → model, mesh and report, all written into one output
//! folder that appears only when complete. Every stage calls the library
//! crates (the same functions the single-stage subcommands use).

mod content;
pub mod output;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use genscan_acquire::graycode::{Axis, FrameRole, GrayCodeLayout};
use genscan_acquire::{Capture, CaptureKind};
use genscan_calibration::{Calibration, Pose};
use genscan_fit::file::ModelFile;
use genscan_fit::recognise::{FitOptions, FitResult, Fitter};
use genscan_fit::{GenerativeModel, Hierarchy, Light, Sensor};
use genscan_reconstruct::icp::MultiViewIcp;
use genscan_reconstruct::io::{write_ply, write_range_exr, PlyFormat};
use genscan_reconstruct::merge::{load_view, nearest_view, Merger};
use genscan_reconstruct::{ProcamTriangulator, RangeImage};
use image::RgbImage;
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::{Point3, Vector3};

use crate::cli::decode::{CaptureArgs, DecoderArgs};
use crate::cli::shadow::ShadowTriangulateArgs;
use crate::report::render;
use crate::report::{self, CaptureSection, Figure};
use genscan_reconstruct::segment::{Segmentation, Segmenter};
use output::Staging;

pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// How several captures are placed in one frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Placement {
    /// All in the first capture's camera frame (one view, or a fixed rig).
    Identity,
    /// A genscan poses file listing every capture's range image by name
    /// (`range-NN.exr`) or in order.
    File(PathBuf),
    /// A turntable: axis and a point on it (first view's frame), one angle
    /// in degrees per capture.
    Turntable {
        axis: Vector3<f64>,
        centre: Point3<f64>,
        angles: Vec<f64>,
    },
}

/// Everything a scan needs; `Default` gives the documented defaults.
#[derive(Debug, Clone)]
pub struct ScanConfig {
    pub captures: Vec<PathBuf>,
    pub calib: PathBuf,
    pub hierarchy: Hierarchy,
    pub out: PathBuf,
    pub force: bool,
    pub placement: Placement,
    /// Refine several views' poses by multi-view ICP.
    pub icp: bool,
    /// Voxel size of the fused cloud (calibration units); None: keep all.
    pub voxel: Option<f64>,
    pub decoder: DecoderArgs,
    pub shadow: ShadowTriangulateArgs,
    /// Drops pixels at depth jumps before merging (None: keep them).
    pub discontinuity: Option<genscan_reconstruct::filters::DiscontinuityFilter>,
    pub segmenter: Segmenter,
    /// Drops isolated points from the object's cloud (None: keep them).
    pub outliers: Option<genscan_reconstruct::filters::StatisticalOutlierFilter>,
    /// Cap on the points handed to the fitter (an even subsample).
    pub max_fit_points: usize,
    pub fit: FitOptions,
    /// The true model in the first view's camera frame (synthetic data):
    /// the report and the outcome then state the accuracy.
    pub truth: Option<GenerativeModel>,
    pub title: String,
    /// Print one line per stage.
    pub log: bool,
}

/// A finished scan.
#[derive(Debug, Clone)]
pub struct ScanOutcome {
    pub out: PathBuf,
    pub report: PathBuf,
    pub model: ModelFile,
    /// Symmetric RMS of truth vs model as % of the truth's major axis.
    pub error_percent: Option<f64>,
}

/// One capture decoded and triangulated.
struct CaptureOutcome {
    name: String,
    section: CaptureSection,
    range: RangeImage,
    calib: Calibration,
}

/// How many object points `scan` and `fit` give the fitter by default.
pub const DEFAULT_MAX_FIT_POINTS: usize = 3000;

/// A spinner saying `what` with the elapsed time, on stderr while it is a
/// terminal (None otherwise, so logs and pipes stay clean); it clears when
/// dropped.
pub fn spinner(what: &str) -> Option<ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let pb = ProgressBar::new_spinner().with_finish(indicatif::ProgressFinish::AndClear);
    pb.set_style(
        ProgressStyle::with_template("{spinner} {msg} {elapsed}")
            .unwrap_or(ProgressStyle::default_spinner()),
    );
    pb.set_message(what.to_string());
    pb.enable_steady_tick(Duration::from_millis(120));
    Some(pb)
}

/// Stage log: a line per stage with its wall time.
struct Stages {
    log: bool,
    list: Vec<(String, f64, String)>,
    spinner: Option<ProgressBar>,
}

impl Stages {
    /// Starts a stage; long ones show a spinner when stderr is a terminal.
    fn begin(&mut self, what: &str, long: bool) -> Instant {
        if long && self.log {
            self.spinner = spinner(what);
        }
        Instant::now()
    }

    fn end(&mut self, name: &str, t0: Instant, detail: String) {
        if let Some(pb) = self.spinner.take() {
            pb.finish_and_clear();
        }
        let s = t0.elapsed().as_secs_f64();
        if self.log {
            crate::outln!("{name:<26} {s:>7.2} s  {detail}");
        }
        self.list.push((name.to_string(), s, detail));
    }
}

fn folder_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// A small picture of an image file (for the report's input row).
fn thumbnail(path: &Path, width: u32) -> Result<RgbImage, BoxError> {
    // The frame's header is checked before it is decoded, as for decoding.
    let img = genscan_acquire::open_image(path)?.to_rgb8();
    let h = (img.height() as f64 * width as f64 / img.width().max(1) as f64)
        .round()
        .max(1.0) as u32;
    Ok(image::imageops::thumbnail(&img, width, h))
}

/// A map in false colour over `lo..hi` (dark grey where undefined).
fn false_colour(w: u32, h: u32, values: &[f32], lo: f64, hi: f64) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        let v = values[(y * w + x) as usize];
        if v.is_finite() {
            let c = render::colormap((v as f64 - lo) / (hi - lo).max(1e-12));
            image::Rgb(c.map(|c| (c * 255.0) as u8))
        } else {
            image::Rgb([40, 40, 40])
        }
    })
}

/// A decoded map in false colour with its colour scale (`label`: what the
/// colour means, with its unit) under it.
#[allow(clippy::too_many_arguments)]
fn map_figure(
    title: &str,
    (w, h): (u32, u32),
    values: &[f32],
    (lo, hi): (f64, f64),
    label: &str,
    caption: &str,
) -> Result<Figure, BoxError> {
    let img = report::plot::with_colour_bar(&false_colour(w, h, values, lo, hi), lo, hi, label)?;
    Ok(Figure::new(title, img, caption.to_string()))
}

/// The range image shaded and tinted by depth, with its depth scale.
fn range_figure(range: &RangeImage, unit: &str) -> Result<Figure, BoxError> {
    let img = render::render_range(range, None);
    let (lo, hi) = render::depth_range(range).unwrap_or((0.0, 1.0));
    let img = report::plot::with_colour_bar(&img, lo, hi, &format!("depth z ({unit})"))?;
    Ok(Figure::new(
        "range image",
        img,
        "shaded by its normals, tinted by the distance along the camera's axis".into(),
    ))
}

fn image_size(first: &Path) -> Result<(u32, u32), BoxError> {
    Ok(image::image_dimensions(first).map_err(|e| format!("{}: {e}", first.display()))?)
}

fn check_size(
    calib_path: &Path,
    calib: &Calibration,
    capture: &Path,
    size: (u32, u32),
) -> Result<(), BoxError> {
    if (calib.camera.width, calib.camera.height) != size {
        return Err(format!(
            "{}: the calibration's camera is {}x{} but the images of {} are {}x{}: this calibration does not belong to these images",
            calib_path.display(),
            calib.camera.width,
            calib.camera.height,
            capture.display(),
            size.0,
            size.1
        )
        .into());
    }
    Ok(())
}

fn graycode_capture(dir: &Path, cfg: &ScanConfig) -> Result<CaptureOutcome, BoxError> {
    use genscan_calibration::{read_calibration_with, ImportOptions};
    let input = CaptureArgs {
        capture: dir.to_path_buf(),
        layout: None,
        projector: None,
        columns_only: false,
        no_white_black: false,
        centred: false,
    };
    let (layout, frames): (GrayCodeLayout, _) = crate::cli::decode::open_graycode(&input)?;
    let first = frames
        .files
        .values()
        .min()
        .ok_or_else(|| format!("{}: the capture holds no frames", dir.display()))?;
    let size = image_size(first)?;
    let calib = read_calibration_with(
        &cfg.calib,
        &ImportOptions {
            image_size: Some(size),
            projector_size: Some((layout.projector_width, layout.projector_height)),
        },
    )?;
    check_size(&cfg.calib, &calib, dir, size)?;
    let (codes, warnings) = crate::cli::decode::decoder(&cfg.decoder)
        .decode_checked(&layout, &frames)
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    for w in warnings {
        eprintln!("genscan: warning: {w}");
    }
    let (range, st) = ProcamTriangulator::default()
        .triangulate(&calib, &codes)
        .map_err(|e| format!("{}: {e}", cfg.calib.display()))?;
    if st.points == 0 {
        return Err(format!(
            "{}: no pixel triangulated ({} decoded); check that {} is the calibration of this rig",
            dir.display(),
            st.candidates,
            cfg.calib.display()
        )
        .into());
    }
    let s = codes.stats;
    let summary = format!(
        "Gray code, projector {}x{}: decoded {} of {} pixels ({:.1} %), {} points triangulated ({}; median ray gap {:.3} {u}, {} rejected by gap, {} by depth, {} by geometry)",
        layout.projector_width,
        layout.projector_height,
        s.decoded,
        s.pixels,
        100.0 * s.decoded as f64 / s.pixels.max(1) as f64,
        st.points,
        if codes.row.is_some() { "ray–ray" } else { "ray–plane" },
        st.median_gap,
        st.rejected_gap,
        st.rejected_depth,
        st.rejected_geometry,
        u = calib.unit
    );
    let mut thumbs = Vec::new();
    let mut want = vec![
        ("white frame".to_string(), FrameRole::White),
        (
            // Middle bits show stripes on the object (the top bits are one
            // half-image wide and may look all black or all white).
            "column bit 3".into(),
            FrameRole::Pattern {
                axis: Axis::Column,
                bit: 3,
                inverse: false,
            },
        ),
        (
            "column bit 6".into(),
            FrameRole::Pattern {
                axis: Axis::Column,
                bit: 6,
                inverse: false,
            },
        ),
    ];
    if layout.rows {
        want.push((
            "row bit 4".into(),
            FrameRole::Pattern {
                axis: Axis::Row,
                bit: 4,
                inverse: false,
            },
        ));
    }
    for (label, role) in want {
        if let Some(p) = frames.files.get(&role) {
            thumbs.push(Figure::new(label, thumbnail(p, 160)?, folder_name(p)));
        }
    }
    let size = (codes.width, codes.height);
    let mut maps = vec![map_figure(
        "decoded projector column",
        size,
        &codes.column,
        (0.0, layout.projector_width as f64),
        "projector column (px)",
        "dark: not decoded",
    )?];
    if let Some(r) = &codes.row {
        maps.push(map_figure(
            "decoded projector row",
            size,
            r,
            (0.0, layout.projector_height as f64),
            "projector row (px)",
            "dark: not decoded",
        )?);
    }
    let conf: Vec<f32> = codes
        .confidence
        .iter()
        .map(|&c| if c > 0.0 { c } else { f32::NAN })
        .collect();
    maps.push(map_figure(
        "confidence",
        size,
        &conf,
        (0.0, 1.0),
        "confidence (0–1)",
        "contrast, halved per uncertain bit",
    )?);
    Ok(CaptureOutcome {
        name: folder_name(dir),
        section: CaptureSection {
            name: folder_name(dir),
            kind: "Gray-code structured light".into(),
            summary,
            frames: thumbs,
            maps,
            range: range_figure(&range, &calib.unit)?,
        },
        range,
        calib,
    })
}

fn shadow_capture(dir: &Path, cfg: &ScanConfig) -> Result<CaptureOutcome, BoxError> {
    use crate::cli::shadow::{
        calibration_with_fiducials, configure_scanner, open_shadow, regions_of,
    };
    let sc = open_shadow(dir)?;
    let first = sc
        .files
        .first()
        .ok_or_else(|| format!("{}: the sweep holds no frames", dir.display()))?;
    let size = image_size(first)?;
    let (calib, fits) =
        calibration_with_fiducials(&cfg.calib, &sc, cfg.shadow.fiducials.as_deref())?;
    check_size(&cfg.calib, &calib, dir, size)?;
    let scanner = configure_scanner(&sc, &fits, &cfg.shadow)?;
    let regions = regions_of(&sc.manifest);
    let scan = scanner
        .scan_files(&sc.files, &regions, &calib)
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    let n = scan.range.valid_count();
    if n == 0 {
        return Err(format!(
            "{}: no pixel triangulated; check the reference regions, planes and contrast threshold",
            dir.display()
        )
        .into());
    }
    let s = &scan.stats;
    let t = &scan.decoding.times;
    let summary = format!(
        "shadow sweep of {} frames: {} pixels timed, {} points ({} from both edges, {} from one; rejected {} entering/leaving disagree, {} clipped, {} outside the planes' frames); {} entering shadow planes",
        t.frames,
        s.timed,
        n,
        s.both,
        s.single,
        s.disagree,
        s.clipped,
        s.no_plane,
        scan.planes.enter.iter().filter(|p| p.is_some()).count()
    );
    let mut thumbs = Vec::new();
    let k = sc.files.len();
    for f in [0.15, 0.5, 0.85] {
        let i = ((k - 1) as f64 * f).round() as usize;
        thumbs.push(Figure::new(
            format!("frame {i} (frames 0…{})", k - 1),
            thumbnail(&sc.files[i], 160)?,
            folder_name(&sc.files[i]),
        ));
    }
    let (w, h) = (t.width, t.height);
    let contrast: Vec<f32> = (0..t.t_enter.len()).map(|i| t.contrast(i)).collect();
    let maps = vec![
        map_figure(
            "shadow time (entering)",
            (w, h),
            &t.t_enter,
            (0.0, (t.frames.max(2) - 1) as f64),
            "frame the shadow's edge arrived",
            "dark: never shadowed",
        )?,
        map_figure(
            "contrast Imax − Imin",
            (w, h),
            &contrast,
            (0.0, 1.0),
            "contrast (0–1 of full scale)",
            "",
        )?,
    ];
    Ok(CaptureOutcome {
        name: folder_name(dir),
        section: CaptureSection {
            name: folder_name(dir),
            kind: "shadow sweep (Bouguet–Perona)".into(),
            summary,
            frames: thumbs,
            maps,
            range: range_figure(&scan.range, &calib.unit)?,
        },
        range: scan.range,
        calib,
    })
}

/// Decodes and triangulates one capture folder of either kind.
fn process_capture(dir: &Path, cfg: &ScanConfig) -> Result<CaptureOutcome, BoxError> {
    let cap = Capture::open(dir).map_err(|e| {
        format!(
            "{}: not a capture folder (neither Gray-code nor shadow sweep): {e}",
            dir.display()
        )
    })?;
    match cap.manifest.kind {
        CaptureKind::Graycode => graycode_capture(dir, cfg),
        CaptureKind::Shadow => shadow_capture(dir, cfg),
    }
}

/// The views' poses, checked against the captures before any is decoded.
fn poses_for(cfg: &ScanConfig) -> Result<Vec<Pose>, BoxError> {
    use genscan_reconstruct::poses::{read_pose_listing, turntable_poses, Listed};
    let n = cfg.captures.len();
    match &cfg.placement {
        Placement::Identity => {
            if n > 1 && !cfg.icp {
                eprintln!("genscan: warning: {n} captures without --poses or --turntable: they are assumed to share one frame");
            }
            Ok(vec![Pose::identity(); n])
        }
        Placement::Turntable {
            axis,
            centre,
            angles,
        } => {
            if angles.len() != n {
                return Err(
                    format!("--angles lists {} angles for {n} captures", angles.len()).into(),
                );
            }
            Ok(turntable_poses(*axis, *centre, angles)?)
        }
        Placement::File(f) => {
            let listing = read_pose_listing(f)?;
            if listing.views.len() != n {
                return Err(format!(
                    "{}: lists {} poses for {n} captures (one per capture, in order)",
                    f.display(),
                    listing.views.len()
                )
                .into());
            }
            if listing.listed == Listed::Captures {
                // A turntable file names its captures: they must be these, in order.
                for (v, c) in listing.views.iter().zip(&cfg.captures) {
                    if !same_path(&v.scan, c) {
                        return Err(format!(
                            "{}: lists {} where the captures given have {} (same folders, same order)",
                            f.display(),
                            v.scan.display(),
                            c.display()
                        )
                        .into());
                    }
                }
            }
            Ok(listing.views.into_iter().map(|v| v.pose).collect())
        }
    }
}

fn same_path(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// Whether the views' poses move a support plane of the calibration (the
/// object was moved on the desk, not turned about the desk's normal). With
/// no reference plane known, poses from a file are taken to.
fn moves_support(
    poses: &[Pose],
    planes: &[genscan_calibration::ReferencePlane],
    p: &Placement,
) -> bool {
    if poses.len() < 2 {
        return false;
    }
    if planes.is_empty() {
        return matches!(p, Placement::File(_));
    }
    poses.iter().any(|pose| {
        planes.iter().any(|r| {
            let n = r.plane.normal.normalize();
            // n·x = d in the view maps to (R n)·x = d + (R n)·t in the first frame.
            let rn = pose.rotation * n;
            let angle = rn.dot(&n).clamp(-1.0, 1.0).acos().to_degrees();
            let shift = rn.dot(&pose.translation);
            angle > 0.5 || shift.abs() > 2e-3 * r.plane.offset.abs().max(1.0)
        })
    })
}

/// The cameras that took the views and the lights their points needed
/// (the projector, the lamp), in the merged cloud's frame, so the fitter's
/// error leaves out model surface no view could have measured: the
/// underside of an object on a desk, and the side the light never reached.
fn sensors_of(outcomes: &[CaptureOutcome], poses: &[Pose]) -> Vec<Sensor> {
    let arr = |p: Point3<f64>| [p.x, p.y, p.z];
    let vec = |v: Vector3<f64>| [v.x, v.y, v.z];
    outcomes
        .iter()
        .zip(poses)
        .map(|(o, pose)| {
            let c = &o.calib.camera;
            let sensor = Sensor {
                origin: arr(pose.apply(&Point3::origin())),
                direction: Some(vec(pose.apply_vector(&Vector3::z()))),
                half_fov_deg: Some(c.half_diagonal_fov_deg()),
                light: None,
            };
            // The light the range image's points needed (camera frame).
            let light = o.range.light.map(|l| {
                let p = pose.apply(&Point3::from(l.position));
                Light {
                    origin: arr(p),
                    direction: l
                        .direction
                        .map(|d| vec(pose.apply_vector(&Vector3::from(d)))),
                    half_fov_deg: l.half_fov_deg,
                }
            });
            match light {
                Some(l) => sensor.with_light(l),
                None => sensor,
            }
        })
        .collect()
}

/// Distance from each point to the model surface: the nearest of 256 × 256
/// samples, refined by the tangent plane there (so the sample spacing does
/// not show up as error), falling back to the Euclidean distance beyond the
/// surface's edge.
fn distances_to_model(model: &GenerativeModel, pts: &[Point3<f64>]) -> Vec<f64> {
    use kiddo::{ImmutableKdTree, SquaredEuclidean};
    use rayon::prelude::*;
    let n = 256;
    let us = genscan_fit::model::grid_params(n, model.hierarchy.closed_u);
    let vs = genscan_fit::model::grid_params(n, false);
    let uv: Vec<(f64, f64)> = vs
        .iter()
        .flat_map(|&v| us.iter().map(move |&u| (u, v)))
        .collect();
    let samples: Vec<[f64; 3]> = uv.iter().map(|&(u, v)| model.eval(u, v)).collect();
    let normals: Vec<Vector3<f64>> = uv
        .iter()
        .map(|&(u, v)| Vector3::from(model.normal(u, v)))
        .collect();
    // Typical spacing between neighbouring samples along either parameter.
    let mut gaps: Vec<f64> = (0..samples.len() - 1)
        .step_by(97)
        .map(|i| (Vector3::from(samples[i + 1]) - Vector3::from(samples[i])).norm())
        .chain(
            (0..samples.len() - n)
                .step_by(89)
                .map(|i| (Vector3::from(samples[i + n]) - Vector3::from(samples[i])).norm()),
        )
        .collect();
    gaps.sort_by(f64::total_cmp);
    let h = gaps.get(gaps.len() * 3 / 4).copied().unwrap_or(0.0);
    let Ok(tree) = ImmutableKdTree::<f64, 3>::new_from_slice(&samples) else {
        return vec![f64::NAN; pts.len()];
    };
    pts.par_iter()
        .map(|p| {
            let r = tree
                .query(&[p.x, p.y, p.z])
                .nearest_one::<SquaredEuclidean<f64>>()
                .execute();
            let i = r.item as usize;
            let d = p.coords - Vector3::from(samples[i]);
            let nrm = normals[i];
            if nrm.norm() < 0.5 {
                // Degenerate normal (a pole of the surface).
                return r.distance.sqrt();
            }
            let along = nrm.dot(&d);
            let tangential = (d - nrm * along).norm();
            (along * along + (tangential - h).max(0.0).powi(2)).sqrt()
        })
        .collect()
}

/// How the views were placed, in words; a poses file is named relative to
/// the output folder `out`, like the captures (so the report stays right
/// when both move together, e.g. the demo's folder renamed into place).
fn placement_text(p: &Placement, views: usize, unit: &str, out: &Path) -> String {
    match p {
        Placement::Identity if views == 1 => "one view: the camera's own frame".into(),
        Placement::Identity => format!("{views} views taken as sharing the first camera's frame"),
        Placement::File(f) => format!("poses from {}", relative_to(out, f)),
        Placement::Turntable {
            axis,
            centre,
            angles,
        } => format!(
            "turntable: axis ({:.3}, {:.3}, {:.3}) through ({:.1}, {:.1}, {:.1}) {unit} in the first camera's frame; angles {}",
            axis.x,
            axis.y,
            axis.z,
            centre.x,
            centre.y,
            centre.z,
            angles
                .iter()
                .map(|a| format!("{a}°"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `path` as seen from the folder `from` (relative, so a report that moves
/// with its inputs stays right), or as given when that fails.
fn relative_to(from: &Path, path: &Path) -> String {
    let (Ok(f), Ok(p)) = (std::path::absolute(from), std::path::absolute(path)) else {
        return path.display().to_string();
    };
    let fc: Vec<_> = f.components().collect();
    let pc: Vec<_> = p.components().collect();
    let common = fc.iter().zip(&pc).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return path.display().to_string();
    }
    let mut r = PathBuf::new();
    for _ in common..fc.len() {
        r.push("..");
    }
    for c in &pc[common..] {
        r.push(c);
    }
    r.display().to_string()
}

fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * q).round() as usize]
}

/// Runs the whole scan.
pub fn scan(cfg: &ScanConfig) -> Result<ScanOutcome, BoxError> {
    if cfg.captures.is_empty() {
        return Err("give at least one capture folder".into());
    }
    cfg.hierarchy
        .compile()
        .map_err(|e| format!("hierarchy `{}`: {e}", cfg.hierarchy.name))?;
    if !cfg.calib.is_file() {
        return Err(format!("{}: no such calibration file", cfg.calib.display()).into());
    }
    let mut inputs = cfg.captures.clone();
    inputs.push(cfg.calib.clone());
    let staging = Staging::new(&cfg.out, cfg.force, &inputs)?;
    let dir = staging.path().to_path_buf();
    let mut st = Stages {
        log: cfg.log,
        list: Vec::new(),
        spinner: None,
    };
    let total = Instant::now();

    // Placement errors come before hours of decoding.
    let poses = poses_for(cfg)?;

    // Decode and triangulate every capture, writing its range image.
    let mut outcomes = Vec::new();
    let mut range_files = Vec::new();
    for (i, c) in cfg.captures.iter().enumerate() {
        let t0 = st.begin(&format!("decode + triangulate {}", folder_name(c)), true);
        let mut o = process_capture(c, cfg)?;
        // Mixed pixels at silhouettes lie between object and background.
        let removed = cfg.discontinuity.map_or(0, |f| f.apply(&mut o.range));
        let file = dir.join(format!("range-{i:02}.exr"));
        write_range_exr(&file, &o.range)?;
        range_files.push(file);
        let detail = format!(
            "{}: {} points ({removed} removed at depth discontinuities)",
            o.name,
            o.range.valid_count()
        );
        st.end(
            &format!(
                "capture {} ({})",
                i,
                if o.section.kind.starts_with("Gray") {
                    "gray code"
                } else {
                    "shadow"
                }
            ),
            t0,
            detail,
        );
        outcomes.push(o);
    }
    let calib = outcomes[0].calib.clone();
    let unit = calib.unit.clone();

    // Merge.
    let t0 = st.begin("merge", outcomes.len() > 1);
    let mut views = Vec::new();
    for f in &range_files {
        views.push(load_view(f)?);
    }
    // When the object was moved on the desk between views (turned over, not
    // turned on a turntable), the poses that bring the object together
    // scatter the desk into several planes: remove it in every view's own
    // frame first, where it is the calibration's desk.
    let per_view = moves_support(&poses, &calib.planes, &cfg.placement);
    let mut removed_per_view = 0;
    if per_view {
        for v in &mut views {
            let seg = cfg
                .segmenter
                .segment(&v.cloud.points, &calib.planes)
                .map_err(|e| format!("{}: {e}", v.name))?;
            let keep: Vec<usize> = (0..seg.label.len())
                .filter(|&i| seg.label[i] == 0 || seg.label[i] == 3)
                .collect();
            removed_per_view += v.cloud.len() - keep.len();
            v.cloud = v.cloud.select(&keep);
        }
    }
    let merger = Merger {
        icp: (cfg.icp && views.len() > 1).then(MultiViewIcp::default),
        anchor: 0,
        voxel: cfg.voxel,
    };
    let merged = merger.merge(&views, &poses)?;
    write_ply(
        dir.join("cloud.ply"),
        &merged.cloud,
        PlyFormat::BinaryLittleEndian,
    )?;
    let icp_note = match &merged.icp {
        Some(r) => format!(
            ", ICP {} rounds{}",
            r.rounds,
            if r.converged { "" } else { " (not converged)" }
        ),
        None => String::new(),
    };
    st.end(
        "merge",
        t0,
        format!(
            "{} view(s) → {} points{icp_note}",
            views.len(),
            merged.cloud.len()
        ),
    );

    // Segment.
    let t0 = st.begin("segment", false);
    let segmenter = if per_view {
        // The support is gone already; only the clusters are left to find,
        // and views seeing opposite sides may leave the object in pieces.
        Segmenter {
            max_planes: 0,
            also_keep: Some(0.2),
            ..cfg.segmenter.clone()
        }
    } else {
        cfg.segmenter.clone()
    };
    let seg: Segmentation = segmenter.segment(&merged.cloud.points, &calib.planes)?;
    let keep: Vec<usize> = (0..seg.keep.len()).filter(|&i| seg.keep[i]).collect();
    let object = merged.cloud.select(&keep);
    // Isolated stray points on the object would pull the nearest-neighbour
    // error of fit (eq. 4); a statistical outlier filter drops them.
    let before = object.len();
    let object = match cfg.outliers {
        Some(f) if object.len() > f.k + 1 => f.apply(&object)?,
        _ => object,
    };
    let dropped_outliers = before - object.len();
    if object.len() < 50 {
        return Err(format!(
            "only {} points left after removing the desk ({}); is there an object in view?",
            object.len(),
            seg.summary(&unit)
        )
        .into());
    }
    write_ply(
        dir.join("object.ply"),
        &object,
        PlyFormat::BinaryLittleEndian,
    )?;
    let mut seg_line = seg.summary(&unit);
    if per_view {
        seg_line = format!(
            "the object moved on the desk between views, so the support planes were removed in each view's own frame before merging ({removed_per_view} points); {seg_line}"
        );
    }
    if let Some(f) = cfg.outliers {
        seg_line += &format!(
            "; {dropped_outliers} statistical outliers dropped (k = {}, {}σ)",
            f.k, f.std_ratio
        );
    }
    if let Some(t) = &cfg.truth {
        // Synthetic data: how far the kept points are from the true surface
        // (measures triangulation and segmentation before any fitting).
        let d = distances_to_model(t, &object.points);
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        let far = d
            .iter()
            .filter(|&&x| x > 2.0 * percentile(&d, 0.99).max(1e-9))
            .count();
        seg_line += &format!(
            "; object points vs truth: RMS {rms:.3} {unit}, 99th percentile {:.3} {unit}, max {:.3} {unit} ({far} points beyond twice the 99th percentile)",
            percentile(&d, 0.99),
            percentile(&d, 1.0)
        );
    }
    st.end("segment", t0, seg_line.clone());

    // Fit.
    let t0 = st.begin(&format!("fit hierarchy {}", cfg.hierarchy.name), true);
    let (fit_cloud, voxel) =
        genscan_reconstruct::filters::VoxelGrid::even_sample(&object, cfg.max_fit_points, false)?;
    let pts: Vec<[f64; 3]> = fit_cloud.points.iter().map(|p| [p.x, p.y, p.z]).collect();
    let sensors = sensors_of(&outcomes, &merged.poses);
    let fit: FitResult = Fitter::new(cfg.fit.clone())
        .fit_with_sensors(&pts, &sensors, &cfg.hierarchy)
        .map_err(|e| format!("fit: {e}"))?;
    let mf = ModelFile::from_fit(&fit, Some(unit.clone()));
    mf.write(&dir.join("model.json"))?;
    let mesh = output::model_mesh(&fit.model.tessellate(64, 64), &unit);
    genscan_reconstruct::io::write_mesh(
        dir.join("model.ply"),
        &mesh,
        PlyFormat::BinaryLittleEndian,
    )?;
    genscan_reconstruct::io::write_mesh(
        dir.join("model.glb"),
        &mesh,
        PlyFormat::BinaryLittleEndian,
    )?;
    st.end(
        "fit",
        t0,
        format!(
            "{} points ({}); node {}; D = {:.4} {unit}",
            pts.len(),
            voxel.map_or("all object points".to_string(), |v| format!(
                "voxel grid {v:.2} {unit}"
            )),
            mf.node_in_words(),
            fit.stats.d,
        ),
    );

    // Accuracy against the truth, when known.
    let error = cfg
        .truth
        .as_ref()
        .map(|t| genscan_fit::metrics::error_percent(t, &fit.model));

    // Report.
    let t0 = st.begin("report", true);
    let view_labels = if views.len() > 1 {
        Some(content::ViewLabels {
            names: outcomes.iter().map(|o| o.name.clone()).collect(),
            of_point: nearest_view(&views, &merged.poses, &object.points)?,
        })
    } else {
        None
    };
    let rep = content::build_report(
        cfg,
        &outcomes,
        &merged.cloud,
        &seg,
        &seg_line,
        &object,
        &fit,
        error,
        &st.list,
        total.elapsed().as_secs_f64(),
        &unit,
        pts.len(),
        &sensors,
        view_labels.as_ref(),
    )?;
    let html = report::to_html(&rep);
    crate::cli::util::write_atomic(&dir.join("report.html"), html.as_bytes())?;
    st.end("report", t0, "report.html".into());

    let out = staging.commit()?;
    Ok(ScanOutcome {
        report: out.join("report.html"),
        out,
        model: mf,
        error_percent: error,
    })
}
