//! `genscan calibrate camera|procam|lamp|plane`: calibration from images,
//! writing genscan calibration files and printing a summary a person can
//! judge (RMS, per-view errors, parameters ± std).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use genscan_calibration::camera_calib::{
    BoardSpec, CameraCalibration, CameraCalibrator, Dropped, IntrinsicsStd, OutlierRejection,
};
use genscan_calibration::checkerboard::CheckerboardDetector;
use genscan_calibration::views::{detect_views, SkipReason};
use genscan_calibration::{write_calibration, Camera, DistortionModel, Pose};
use image::{Rgb, RgbImage};
use nalgebra::Point2;

use super::util::parse_size;
use super::CliResult;

#[derive(Subcommand)]
pub enum CalibrateCommand {
    /// Camera intrinsics from checkerboard images.
    Camera(CameraArgs),
    /// Camera, projector and their relative pose from Gray-code captures of
    /// a board (one capture folder per board pose).
    Procam(ProcamArgs),
    /// The lamp position from pencil shots (Bouguet & Perona), added to a
    /// calibration that has the camera and the desk plane.
    Lamp(LampArgs),
    /// A reference plane (desk, wall) from a board lying on it, or from four
    /// fiducial corners of rectangles of known size, added to a calibration.
    Plane(PlaneArgs),
}

#[derive(Args)]
pub struct LampArgs {
    /// The calibration with the camera and the desk plane.
    #[arg(long)]
    pub calib: PathBuf,
    /// The pencil file (TOML: height and each shot's base and shadow-tip pixels).
    #[arg(long)]
    pub pencil: PathBuf,
    /// Name of the plane the pencil stands on.
    #[arg(long, default_value = "desk")]
    pub plane: String,
    /// Output calibration (a new file; the input is never overwritten).
    #[arg(short, long)]
    pub output: PathBuf,
}

#[derive(Args)]
#[command(group = clap::ArgGroup::new("source").required(true).args(["board_image", "fiducials"]))]
pub struct PlaneArgs {
    /// The calibration with the camera.
    #[arg(long)]
    pub calib: PathBuf,
    /// An image of a checkerboard lying on the plane.
    #[arg(long, requires_all = ["board", "square", "name"])]
    pub board_image: Option<PathBuf>,
    /// Inner corners of that board, COLSxROWS.
    #[arg(long, value_name = "COLSxROWS", value_parser = parse_size)]
    pub board: Option<(u32, u32)>,
    /// Its square size (in the calibration's unit).
    #[arg(long)]
    pub square: Option<f64>,
    /// Board thickness: the plane is moved this far behind the printed face.
    #[arg(long, default_value_t = 0.0)]
    pub thickness: f64,
    /// Name of the plane (e.g. desk, wall).
    #[arg(long)]
    pub name: Option<String>,
    /// A fiducial file (TOML/JSON rectangles with size and four corner pixels).
    #[arg(long)]
    pub fiducials: Option<PathBuf>,
    /// Output calibration (a new file; the input is never overwritten).
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Board and solver options shared by the calibrations.
#[derive(Args, Clone)]
pub struct BoardArgs {
    /// Inner corners of the board, COLSxROWS (a board of 10x7 squares has 9x6).
    #[arg(long, value_name = "COLSxROWS", value_parser = parse_size)]
    pub board: (u32, u32),
    /// Side of one square, in `--unit`.
    #[arg(long)]
    pub square: f64,
    /// Length unit of `--square` (stored in the file).
    #[arg(long, default_value = "mm")]
    pub unit: String,
    /// Lens model: brown-conrady (k1 k2 p1 p2 k3, OpenCV's default),
    /// rational (k1–k6 with p1 p2, OpenCV's CALIB_RATIONAL_MODEL) or
    /// fisheye (equidistant k1–k4, cv::fisheye) for wide-angle lenses.
    #[arg(long, default_value = "brown-conrady", value_parser = parse_model)]
    pub model: DistortionModel,
    /// Keep k3 at zero (usual for ordinary lenses).
    #[arg(long)]
    pub fix_k3: bool,
    /// Keep fx = fy (square pixels).
    #[arg(long)]
    pub fix_aspect: bool,
    /// Keep p1 = p2 = 0.
    #[arg(long)]
    pub zero_tangential: bool,
    /// Half size of the corner refinement window in pixels (default: from
    /// the corner spacing, 2..8).
    #[arg(long, value_name = "PX")]
    pub refine_window: Option<usize>,
    /// Keep every corner and view: no outlier rejection (see the summary's
    /// "dropped" lines for what it would leave out; for procam, of the
    /// camera's and the projector's points).
    #[arg(long)]
    pub keep_outliers: bool,
    /// Save a PNG per view with detected (green) and reprojected (red) corners.
    #[arg(long, value_name = "DIR")]
    pub preview_dir: Option<PathBuf>,
}

impl BoardArgs {
    fn spec(&self) -> Result<BoardSpec, String> {
        BoardSpec::new(self.board.0 as usize, self.board.1 as usize, self.square)
            .map_err(|e| e.to_string())
    }

    fn calibrator(&self) -> CameraCalibrator {
        CameraCalibrator {
            model: self.model,
            fix_k3: self.fix_k3,
            fix_aspect: self.fix_aspect,
            zero_tangential: self.zero_tangential,
            rejection: (!self.keep_outliers).then(OutlierRejection::default),
            ..Default::default()
        }
    }

    fn detector(&self) -> CheckerboardDetector {
        CheckerboardDetector {
            refine_half_window: self.refine_window,
            ..Default::default()
        }
    }
}

fn parse_model(s: &str) -> Result<DistortionModel, String> {
    DistortionModel::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = DistortionModel::NAMES.iter().map(|(n, _)| *n).collect();
        format!(
            "unknown lens model `{s}`; expected one of {}",
            names.join(", ")
        )
    })
}

#[derive(Args)]
pub struct CameraArgs {
    /// Checkerboard images (PNG, JPEG, TIFF; 8 or 16 bit).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    #[command(flatten)]
    pub board: BoardArgs,
    /// Output calibration file (.calib.json, .yml or .xml).
    #[arg(short, long)]
    pub output: PathBuf,
}

#[derive(Args)]
pub struct ProcamArgs {
    /// Capture folders, one per board pose (with a manifest, or see --layout).
    #[arg(required = true)]
    pub captures: Vec<PathBuf>,
    #[command(flatten)]
    pub board: BoardArgs,
    /// Frame layout for folders without a manifest (`opencv` or `genscan`).
    #[arg(long)]
    pub layout: Option<String>,
    /// Projector size WxH for folders without a manifest.
    #[arg(long, value_parser = parse_size)]
    pub projector: Option<(u32, u32)>,
    /// With --layout: codes are centred ((2^N − W)/2 offset).
    #[arg(long)]
    pub centred: bool,
    /// Half size (camera pixels) of the local-homography window per corner.
    #[arg(long, default_value_t = 24)]
    pub window: usize,
    #[command(flatten)]
    pub decoder: super::decode::DecoderArgs,
    /// Output calibration file (.calib.json, .yml or .xml).
    #[arg(short, long)]
    pub output: PathBuf,
}

pub fn run(c: CalibrateCommand) -> CliResult {
    match c {
        CalibrateCommand::Camera(a) => camera(a),
        CalibrateCommand::Procam(a) => procam(a),
        CalibrateCommand::Lamp(a) => lamp(a),
        CalibrateCommand::Plane(a) => plane(a),
    }
}

/// Checks the calibration output `-o` and the preview files (one per
/// possible view, `view_NN.png` in `--preview-dir`, created if missing)
/// before any work, refuses an output that is one of `inputs`, and defers
/// every write until the returned set is committed, so a failed run leaves
/// the earlier files as they were.
fn calibration_outputs<'a>(
    output: &Path,
    previews: Option<(&Path, usize)>,
    inputs: impl IntoIterator<Item = &'a Path>,
) -> Result<genscan_acquire::PendingOutputs, Box<dyn std::error::Error + Send + Sync>> {
    let mut names = Vec::new();
    if let Some((dir, n)) = previews {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        names = (0..n).map(|i| dir.join(preview_name(i))).collect();
    }
    let mut list: Vec<super::util::Output> = vec![(
        "-o",
        output,
        genscan_calibration::file::CALIBRATION_EXTENSIONS,
    )];
    list.extend(
        names
            .iter()
            .map(|p| ("--preview-dir", p.as_path(), &["png"][..])),
    );
    Ok(super::util::outputs(&list, inputs)?)
}

/// The preview of view `i` in `--preview-dir`.
fn preview_name(i: usize) -> String {
    format!("view_{i:02}.png")
}

fn lamp(a: LampArgs) -> CliResult {
    use genscan_calibration::lamp::{calibrate_lamp, read_pencil_file};
    let pending = calibration_outputs(&a.output, None, [a.calib.as_path(), a.pencil.as_path()])?;
    let mut calib = genscan_calibration::read_calibration(&a.calib)?;
    let pencil = read_pencil_file(&a.pencil)?;
    if pencil.unit != calib.unit {
        return Err(format!(
            "{}: pencil height is in {}, but {} uses {}",
            a.pencil.display(),
            pencil.unit,
            a.calib.display(),
            calib.unit
        )
        .into());
    }
    let desk = *calib.plane(&a.plane).ok_or_else(|| {
        let names: Vec<&str> = calib.planes.iter().map(|p| p.name.as_str()).collect();
        format!(
            "{}: no plane `{}` (has: {}); add one with `genscan calibrate plane`",
            a.calib.display(),
            a.plane,
            if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            }
        )
    })?;
    let r = calibrate_lamp(&calib.camera, &desk, &pencil)
        .map_err(|e| format!("{}: {e}", a.pencil.display()))?;
    let u = &calib.unit;
    let p = r.position;
    crate::outln!(
        "lamp from {} pencil shots ({} {u} pencil) on plane `{}`:",
        pencil.shots.len(),
        pencil.height,
        a.plane
    );
    crate::outln!(
        "  position ({:.2} ± {:.2}, {:.2} ± {:.2}, {:.2} ± {:.2}) {u} in the camera frame, {:.1} {u} from the camera, {:.1} {u} above the plane",
        p.x,
        r.std.x,
        p.y,
        r.std.y,
        p.z,
        r.std.z,
        p.coords.norm(),
        desk.signed_distance(&p).abs()
    );
    crate::outln!(
        "  RMS distance of the lamp from the shadow lines {:.3} {u}",
        r.rms_distance
    );
    for (i, d) in r.line_distances.iter().enumerate() {
        let name = pencil.shots[i]
            .image
            .clone()
            .unwrap_or_else(|| format!("shot {i}"));
        crate::outln!("  {name:<20} line distance {d:.3} {u}");
    }
    calib.lamp = Some(genscan_calibration::Lamp {
        position: p,
        std: Some(r.std),
    });
    write_calibration(&a.output, &calib)?;
    pending.commit()?;
    crate::outln!("wrote {}", a.output.display());
    Ok(())
}

fn plane(a: PlaneArgs) -> CliResult {
    let inputs = [Some(&a.calib), a.board_image.as_ref(), a.fiducials.as_ref()];
    let pending = calibration_outputs(
        &a.output,
        None,
        inputs.into_iter().flatten().map(|p| p.as_path()),
    )?;
    let mut calib = genscan_calibration::read_calibration(&a.calib)?;
    let mut new_planes = Vec::new();
    if let Some(img) = &a.board_image {
        let (b, sq, name) = (
            a.board.expect("clap"),
            a.square.expect("clap"),
            a.name.clone().expect("clap"),
        );
        let board = BoardSpec::new(b.0 as usize, b.1 as usize, sq)?;
        let frame = genscan_acquire::frames::load_frame(img)?;
        if (frame.width, frame.height) != (calib.camera.width, calib.camera.height) {
            return Err(format!(
                "{}: image is {}x{}, but the camera in {} is {}x{}",
                img.display(),
                frame.width,
                frame.height,
                a.calib.display(),
                calib.camera.width,
                calib.camera.height
            )
            .into());
        }
        let det =
            CheckerboardDetector::default().detect(&frame, &board, &img.display().to_string())?;
        let r = genscan_calibration::planes::plane_from_board(
            &calib.camera,
            &board,
            &det.corners,
            &name,
            a.thickness,
        )?;
        crate::outln!(
            "plane `{name}` from the board in {}: corner RMS {:.4} px, board {:.1} {} away",
            img.display(),
            r.rms,
            r.pose.translation.norm(),
            calib.unit
        );
        new_planes.push(r.plane);
    }
    if let Some(f) = &a.fiducials {
        let set = genscan_calibration::fiducial::read_fiducials(f)?;
        for rect in &set.rectangles {
            let fit = rect
                .solve(&calib.camera)
                .map_err(|e| format!("{}: {e}", f.display()))?;
            crate::outln!(
                "plane `{}` from fiducials in {}: corner RMS {:.3} px",
                fit.plane_name,
                f.display(),
                fit.rms
            );
            new_planes.push(fit.reference_plane());
        }
    }
    for p in new_planes {
        let n = p.plane.normal;
        crate::outln!(
            "  normal ({:.4}, {:.4}, {:.4}), {:.2} {} from the camera",
            n.x,
            n.y,
            n.z,
            p.plane.offset.abs(),
            calib.unit
        );
        if let Some(old) = calib.planes.iter_mut().find(|q| q.name == p.name) {
            crate::outln!("  (replaces the earlier plane `{}`)", p.name);
            *old = p;
        } else {
            calib.planes.push(p);
        }
    }
    write_calibration(&a.output, &calib)?;
    pending.commit()?;
    crate::outln!("wrote {}", a.output.display());
    Ok(())
}

fn procam(a: ProcamArgs) -> CliResult {
    use genscan_calibration::procam::{view_from_capture, ProcamCalibrator};
    let board = a.board.spec()?;
    let cal = ProcamCalibrator {
        camera: a.board.calibrator(),
        projector: a.board.calibrator(),
        window_half: a.window,
        ..Default::default()
    };
    let decoder = super::decode::decoder(&a.decoder);
    let mut views = Vec::new();
    let mut cam_size: Option<(u32, u32)> = None;
    let mut proj_size: Option<(u32, u32)> = None;
    let mut skipped = Vec::new();
    let mut used = Vec::new();
    let captures = a
        .captures
        .iter()
        .map(|dir| {
            super::decode::open_graycode(&super::decode::CaptureArgs {
                capture: dir.clone(),
                layout: a.layout.clone(),
                projector: a.projector,
                columns_only: false,
                no_white_black: false,
                centred: a.centred,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let pending = calibration_outputs(
        &a.output,
        a.board
            .preview_dir
            .as_deref()
            .map(|d| (d, a.captures.len())),
        captures
            .iter()
            .flat_map(|(_, frames)| frames.files.values().map(|p| p.as_path())),
    )?;
    for (k, (dir, (layout, frames))) in a.captures.iter().zip(&captures).enumerate() {
        let ps = (layout.projector_width, layout.projector_height);
        if let Some(p0) = proj_size.filter(|p0| *p0 != ps) {
            return Err(format!(
                "{}: projector is {}x{}, but the earlier captures say {}x{}",
                dir.display(),
                ps.0,
                ps.1,
                p0.0,
                p0.1
            )
            .into());
        }
        proj_size = Some(ps);
        let name = genscan_calibration::views::view_name(&dir.join("x"))
            .trim_end_matches("/x")
            .to_string();
        match view_from_capture(
            &name,
            layout,
            frames,
            &board,
            &a.board.detector(),
            &decoder,
            cal.window_half,
            cal.min_decoded_fraction,
        ) {
            Ok((v, size)) => {
                if let Some(s0) = cam_size.filter(|s0| *s0 != size) {
                    return Err(format!(
                        "{}: camera images are {}x{}, but the earlier captures are {}x{}",
                        dir.display(),
                        size.0,
                        size.1,
                        s0.0,
                        s0.1
                    )
                    .into());
                }
                cam_size = Some(size);
                let n = v.projector_points.iter().filter(|p| p.is_some()).count();
                eprintln!(
                    "{name}: {} corners, {n} with projector coordinates",
                    v.camera_points.len()
                );
                views.push(v);
                used.push(k);
            }
            Err(e @ genscan_calibration::CalibError::BoardNotFound { .. }) => {
                eprintln!("skipped {}: {e}", dir.display());
                skipped.push(dir.clone());
            }
            Err(e) => return Err(e.into()),
        }
    }
    if views.len() < 3 {
        return Err(format!(
            "only {} of {} captures show the {}x{} board; projector–camera calibration needs at least 3",
            views.len(),
            a.captures.len(),
            board.cols,
            board.rows
        )
        .into());
    }
    let (cs, ps) = (cam_size.expect("views"), proj_size.expect("views"));
    let r = cal.calibrate(&views, cs, ps)?;
    let u = &a.board.unit;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "projector–camera calibration from {} of {} captures ({}x{} corners, {} {u} squares); camera {}x{}, projector {}x{}",
        views.len(),
        a.captures.len(),
        board.cols,
        board.rows,
        board.square,
        cs.0,
        cs.1,
        ps.0,
        ps.1
    );
    let _ = writeln!(
        s,
        "RMS reprojection error: camera {:.4} px, projector {:.4} px, both {:.4} px ({} iterations)",
        r.rms_camera, r.rms_projector, r.rms, r.iterations
    );
    for (what, c, sd) in [
        ("camera", &r.camera, &r.std_camera),
        ("projector", &r.projector, &r.std_projector),
    ] {
        let _ = writeln!(
            s,
            "{what}: fx = {:.2} ± {:.2}, fy = {:.2} ± {:.2}, cx = {:.2} ± {:.2}, cy = {:.2} ± {:.2} px",
            c.fx, sd.fx, c.fy, sd.fy, c.cx, sd.cx, c.cy, sd.cy
        );
        let _ = writeln!(s, "  {}", distortion_line(c, sd));
    }
    let t = r.pose.translation;
    let _ = writeln!(
        s,
        "projector pose (X_proj = R·X_cam + T): T = ({:.2} ± {:.2}, {:.2} ± {:.2}, {:.2} ± {:.2}) {u}, rotation {:.2}°, baseline {:.2} {u}",
        t.x,
        r.std_translation.x,
        t.y,
        r.std_translation.y,
        t.z,
        r.std_translation.z,
        r.pose.angle().to_degrees(),
        r.pose.inverse().translation.norm()
    );
    let _ = writeln!(s, "per view:");
    for (i, n) in r.names.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {:<24} camera RMS {:.4} px, projector RMS {:.4} px ({} corners in the projector)",
            n, r.view_rms_camera[i], r.view_rms_projector[i], r.projector_corners[i]
        );
    }
    for (what, alone) in [
        ("camera", &r.camera_alone),
        ("projector", &r.projector_alone),
    ] {
        write_dropped(&mut s, what, &alone.dropped);
    }
    for p in &skipped {
        let _ = writeln!(s, "skipped (board not found): {}", p.display());
    }
    crate::out!("{s}");
    if let Some(dir) = &a.board.preview_dir {
        for (i, v) in views.iter().enumerate() {
            let frames = &captures[used[i]].1;
            if let Some(white) = frames
                .files
                .get(&genscan_acquire::graycode::FrameRole::White)
            {
                let out = dir.join(preview_name(i));
                write_preview(
                    white,
                    &out,
                    &v.camera_points,
                    &reproject(&r.camera, &r.board_poses[i], &board),
                )?;
            }
        }
        crate::outln!("previews in {}", dir.display());
    }
    let mut calib = r.to_calibration();
    calib.unit = u.clone();
    write_calibration(&a.output, &calib)?;
    pending.commit()?;
    crate::outln!("wrote {}", a.output.display());
    Ok(())
}

fn camera(a: CameraArgs) -> CliResult {
    let board = a.board.spec()?;
    let pending = calibration_outputs(
        &a.output,
        a.board.preview_dir.as_deref().map(|d| (d, a.images.len())),
        a.images.iter().map(|p| p.as_path()),
    )?;
    let det = detect_views(&a.images, &board, &a.board.detector())?;
    for (p, why) in &det.skipped {
        match why {
            // The detector's message names the image.
            SkipReason::NotFound(m) => eprintln!("skipped: {m}"),
            SkipReason::OtherSize { .. } => eprintln!("skipped {}: {why}", p.display()),
        }
    }
    if det.views.len() < 3 {
        return Err(format!(
            "only {} of {} images show the {}x{} board; calibration needs at least 3 usable views",
            det.views.len(),
            a.images.len(),
            board.cols,
            board.rows
        )
        .into());
    }
    let r = a.board.calibrator().calibrate(&det.views, det.size)?;
    crate::out!(
        "{}",
        summary(&r, &a.board, det.size, a.images.len(), &det.skipped)
    );
    if let Some(dir) = &a.board.preview_dir {
        for (k, &i) in r.view_indices.iter().enumerate() {
            let out = dir.join(preview_name(i));
            write_preview(
                &det.paths[i],
                &out,
                &det.views[i].image_points,
                &reproject(&r.camera, &r.poses[k], &board),
            )?;
        }
        crate::outln!("previews in {}", dir.display());
    }
    let mut calib = r.to_calibration();
    calib.unit = a.board.unit.clone();
    write_calibration(&a.output, &calib)?;
    pending.commit()?;
    crate::outln!("wrote {}", a.output.display());
    Ok(())
}

/// Projected board corners of a view.
pub fn reproject(cam: &Camera, pose: &Pose, board: &BoardSpec) -> Vec<Point2<f64>> {
    board
        .object_points()
        .iter()
        .filter_map(|p| cam.project(&pose.apply(p)).ok())
        .collect()
}

/// The calibration in words.
pub fn summary(
    r: &CameraCalibration,
    b: &BoardArgs,
    size: (u32, u32),
    n_images: usize,
    skipped: &[(PathBuf, SkipReason)],
) -> String {
    let mut s = String::new();
    let c = &r.camera;
    let u = &b.unit;
    let _ = writeln!(
        s,
        "camera calibrated from {} of {n_images} images ({}x{} inner corners, {} {u} squares, {}x{} px), {} iterations",
        r.poses.len(),
        b.board.0,
        b.board.1,
        b.square,
        size.0,
        size.1,
        r.iterations
    );
    let _ = writeln!(s, "RMS reprojection error {:.4} px", r.rms);
    let sd = &r.std;
    let _ = writeln!(
        s,
        "  fx = {:.3} ± {:.3} px    fy = {:.3} ± {:.3} px",
        c.fx, sd.fx, c.fy, sd.fy
    );
    let _ = writeln!(
        s,
        "  cx = {:.3} ± {:.3} px    cy = {:.3} ± {:.3} px",
        c.cx, sd.cx, c.cy, sd.cy
    );
    let _ = writeln!(s, "  {}", distortion_line(c, sd));
    let (h, v) = c.field_of_view_deg();
    let _ = writeln!(s, "  field of view {h:.2}° × {v:.2}°");
    let _ = writeln!(s, "per view:");
    for (i, name) in r.names.iter().enumerate() {
        let flag = if r.outliers.contains(&i) {
            "  <- outlier"
        } else {
            ""
        };
        let _ = writeln!(
            s,
            "  {:<28} RMS {:.4} px, board {:.0} {u} away{flag}",
            name,
            r.view_rms[i],
            r.poses[i].translation.norm()
        );
    }
    for &i in &r.outliers {
        let _ = writeln!(
            s,
            "warning: view {} has RMS {:.3} px, far above the others: check it for blur, a misdetected corner or a bent board, and consider leaving it out",
            r.names[i], r.view_rms[i]
        );
    }
    write_dropped(&mut s, "", &r.dropped);
    for (p, why) in skipped {
        let what = match why {
            SkipReason::NotFound(_) => "board not found",
            SkipReason::OtherSize { .. } => "other image size",
        };
        let _ = writeln!(s, "skipped ({what}): {}", p.display());
    }
    s
}

/// Draws detected corners as green crosses and reprojected ones as red
/// squares on the image, written as PNG.
pub fn write_preview(
    src: &Path,
    out: &Path,
    detected: &[Point2<f64>],
    projected: &[Point2<f64>],
) -> CliResult {
    let img = genscan_acquire::open_image(src)?;
    let mut rgb: RgbImage = img.to_rgb8();
    let (w, h) = (rgb.width() as i64, rgb.height() as i64);
    let mut put = |x: i64, y: i64, c: Rgb<u8>| {
        if x >= 0 && y >= 0 && x < w && y < h {
            rgb.put_pixel(x as u32, y as u32, c);
        }
    };
    for p in detected {
        let (x, y) = (p.x.round() as i64, p.y.round() as i64);
        for k in -4..=4 {
            put(x + k, y, Rgb([0, 255, 0]));
            put(x, y + k, Rgb([0, 255, 0]));
        }
    }
    for p in projected {
        let (x, y) = (p.x.round() as i64, p.y.round() as i64);
        for k in -3..=3 {
            put(x + k, y - 3, Rgb([255, 0, 0]));
            put(x + k, y + 3, Rgb([255, 0, 0]));
            put(x - 3, y + k, Rgb([255, 0, 0]));
            put(x + 3, y + k, Rgb([255, 0, 0]));
        }
    }
    let mut bytes = Vec::new();
    rgb.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| format!("{}: {e}", out.display()))?;
    super::util::write_atomic(out, &bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(())
}

/// The distortion model and its coefficients ± 1σ, a fixed one as such.
fn distortion_line(c: &Camera, sd: &IntrinsicsStd) -> String {
    let model = c.distortion.model;
    let d = c.distortion.coefficients();
    let parts: Vec<String> = model
        .coefficient_names()
        .iter()
        .enumerate()
        .map(|(i, name)| {
            if sd.distortion[i] == 0.0 && d[i] == 0.0 {
                format!("{name} = 0 (fixed)")
            } else {
                format!("{name} = {:.5} ± {:.5}", d[i], sd.distortion[i])
            }
        })
        .collect();
    format!("{} distortion: {}", model.name(), parts.join(", "))
}

/// One line per corner or view the outlier rejection left out; `what`
/// names whose points they were ("camera", "projector"; "" for a camera
/// alone).
fn write_dropped(s: &mut String, what: &str, dropped: &[Dropped]) {
    let what = if what.is_empty() {
        String::new()
    } else {
        format!(" ({what})")
    };
    for d in dropped {
        match d.corner {
            Some(c) => {
                let _ = writeln!(s, "dropped corner {c} of {}{what}: {}", d.name, d.reason);
            }
            None => {
                let _ = writeln!(s, "dropped view {}{what}: {}", d.name, d.reason);
            }
        }
    }
}
