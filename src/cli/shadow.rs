//! Shadow sweeps: `genscan decode shadow CAPTURE -o times.exr` and the
//! shadow branch of `genscan triangulate`.

use std::path::{Path, PathBuf};

use clap::Args;
use genscan_acquire::shadow::{write_times_exr, RegionEdges, ShadowDecoder, ShadowTimes};
use genscan_acquire::{Capture, CaptureKind, ShadowManifest};
use genscan_calibration::fiducial::{read_fiducials, FiducialFit};
use genscan_calibration::{Calibration, Pose, ReferencePlane};
use genscan_reconstruct::shadow::{
    undistorted_pixel, ClipBox, FoundRegions, LampUse, ShadowRegion, ShadowScan, ShadowScanner,
};
use genscan_reconstruct::RangeImage;

use super::CliResult;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

#[derive(Args, Debug)]
pub struct ShadowDecodeArgs {
    /// The capture folder (manifest kind = "shadow").
    pub capture: PathBuf,
    /// Output shadow times (EXR: t_enter, t_leave, imin, imax, contrast).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Contrast threshold (0–1), overriding the manifest's.
    #[arg(long)]
    pub contrast_threshold: Option<f32>,
    /// Calibration: fit edge lines in undistorted coordinates.
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// Also write every frame's edge lines per region (JSON).
    #[arg(long)]
    pub edges: Option<PathBuf>,
    /// Do not write the PNG visualisations (OUTPUT stem + `-time.png`,
    /// `-contrast.png`).
    #[arg(long)]
    pub no_png: bool,
}

/// Shadow-only options of `genscan triangulate`.
#[derive(Args, Debug, Clone, Default)]
pub struct ShadowTriangulateArgs {
    /// Shadow: fiducial file (TOML/JSON rectangles: plane, size, corners)
    /// giving reference planes; overrides the manifest's `fiducials`.
    #[arg(long)]
    pub fiducials: Option<PathBuf>,
    /// Shadow: reject a pixel whose entering and leaving points are farther
    /// apart than this (calibration units; default: manifest, else 2).
    #[arg(long)]
    pub max_enter_leave: Option<f64>,
    /// Shadow: drop pixels whose intensity dips twice, each time by more
    /// than this fraction of their contrast (two shadow passages: a pixel
    /// straddling a depth edge); 0 keeps them (default 0.15).
    #[arg(long)]
    pub second_dip: Option<f32>,
    /// Shadow: use the lamp only where the edges alone do not fix a plane
    /// (default: every plane passes through the calibrated or estimated lamp).
    #[arg(long)]
    pub lamp_when_needed: bool,
    /// Shadow: write a shaded PNG preview of the range image.
    #[arg(long)]
    pub preview: Option<PathBuf>,
}

/// A shadow capture opened: its manifest part and the sweep's files.
pub(crate) struct ShadowCapture {
    pub(crate) capture: Capture,
    pub(crate) manifest: ShadowManifest,
    pub(crate) files: Vec<PathBuf>,
    pub(crate) first_frame: usize,
}

pub(crate) fn open_shadow(dir: &Path) -> Result<ShadowCapture, BoxError> {
    let capture = Capture::open(dir)?;
    let path = capture.manifest_path.display().to_string();
    if capture.manifest.kind != CaptureKind::Shadow {
        return Err(format!("{path}: kind is not \"shadow\"").into());
    }
    let manifest = capture
        .manifest
        .shadow
        .clone()
        .ok_or_else(|| format!("{path}: no [shadow] table"))?;
    let all: Vec<PathBuf> = if manifest.files.is_empty() {
        capture.images_in_name_order()?
    } else {
        manifest.files.iter().map(|f| dir.join(f)).collect()
    };
    let (a, b) = match manifest.frames {
        Some([a, b]) => (a, b),
        None => (0, all.len().saturating_sub(1)),
    };
    if !all.is_empty() && (a > b || b >= all.len()) {
        return Err(format!(
            "{path}: field `shadow.frames`: expected a range within 0–{} (first ≤ last), found [{a}, {b}]",
            all.len() - 1
        )
        .into());
    }
    let files: Vec<PathBuf> = all.get(a..=b).map(|s| s.to_vec()).unwrap_or_default();
    if let Some(t) = manifest
        .contrast_threshold
        .filter(|t| !(0.0..1.0).contains(t))
    {
        return Err(format!(
            "{path}: field `shadow.contrast_threshold`: expected a fraction in 0–1, found {t}"
        )
        .into());
    }
    Ok(ShadowCapture {
        capture,
        manifest,
        files,
        first_frame: a,
    })
}

pub(crate) fn regions_of(m: &ShadowManifest) -> Vec<ShadowRegion> {
    m.regions
        .iter()
        .map(|r| ShadowRegion {
            name: r.name.clone(),
            plane: r.plane.clone(),
            area: r.area,
        })
        .collect()
}

/// Checks a shadow command's outputs against the capture's files and
/// defers their writes to one commit.
fn shadow_outputs(
    outputs: &[super::util::Output],
    sc: &ShadowCapture,
    more_inputs: &[&Path],
) -> Result<genscan_acquire::PendingOutputs, BoxError> {
    let inputs = sc.files.iter().map(PathBuf::as_path);
    let inputs = inputs.chain([sc.capture.manifest_path.as_path()]);
    Ok(super::util::outputs(
        outputs,
        inputs.chain(more_inputs.iter().copied()),
    )?)
}

/// `genscan decode shadow`.
pub fn decode(a: ShadowDecodeArgs) -> CliResult {
    let sc = open_shadow(&a.capture)?;
    let stem = a.output.with_extension("");
    let tp = PathBuf::from(format!("{}-time.png", stem.display()));
    let cp = PathBuf::from(format!("{}-contrast.png", stem.display()));
    let mut outputs: Vec<super::util::Output> = vec![("-o", &a.output, &["exr"])];
    if !a.no_png {
        outputs.push(("the PNG beside -o", &tp, &[]));
        outputs.push(("the PNG beside -o", &cp, &[]));
    }
    if let Some(p) = &a.edges {
        outputs.push(("--edges", p, &[]));
    }
    let calib_input: Vec<&Path> = a.calib.as_deref().into_iter().collect();
    let pending = shadow_outputs(&outputs, &sc, &calib_input)?;
    let given = a
        .contrast_threshold
        .or(sc.manifest.contrast_threshold.map(|t| t as f32));
    let decoder = ShadowDecoder {
        contrast_threshold: given.unwrap_or(ShadowDecoder::default().contrast_threshold),
        auto_contrast: given.is_none(),
        ..Default::default()
    };
    let calib = a
        .calib
        .as_deref()
        .map(genscan_calibration::read_calibration)
        .transpose()?;
    let specs: Vec<_> = regions_of(&sc.manifest)
        .into_iter()
        .map(|r| genscan_acquire::shadow::RegionSpec {
            name: r.name,
            area: r.area,
        })
        .collect();
    let cam = calib.as_ref().map(|c| c.camera);
    let map = move |p: [f64; 2]| match &cam {
        Some(c) => undistorted_pixel(c, p),
        None => Some(p),
    };
    let mut out = decoder.decode_files(&sc.files, &specs, &map)?;
    out.times.first_frame = sc.first_frame;
    write_times_exr(&a.output, &out.times)?;
    print_threshold(out.contrast_threshold, decoder.auto_contrast);
    if specs.is_empty() {
        crate::outln!(
            "no reference regions in the manifest: times only (triangulate chooses regions on the calibration's planes)"
        );
    }
    let (e, l, any) = out.times.counts();
    crate::outln!(
        "{} frames; {} pixels timed ({} entering, {} leaving) of {}",
        out.times.frames,
        any,
        e,
        l,
        out.times.width * out.times.height
    );
    print_regions(&out.regions);
    if !a.no_png {
        write_time_png(&tp, &out.times)?;
        write_contrast_png(&cp, &out.times, out.contrast_threshold)?;
    }
    if let Some(p) = &a.edges {
        let json = serde_json::to_vec_pretty(&out.regions)?;
        super::util::write_atomic(p, &json).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    pending.commit()?;
    crate::outln!("wrote {}", a.output.display());
    if !a.no_png {
        crate::outln!("wrote {} and {}", tp.display(), cp.display());
    }
    if let Some(p) = &a.edges {
        crate::outln!("wrote {}", p.display());
    }
    Ok(())
}

fn print_threshold(t: f32, automatic: bool) {
    if automatic {
        crate::outln!(
            "contrast threshold {t:.3} (chosen from the sweep's contrast histogram; set `shadow.contrast_threshold` to override)"
        );
    } else {
        crate::outln!("contrast threshold {t:.3}");
    }
}

/// Prints the regions the scanner chose, or why it could not.
fn print_found(found: &FoundRegions) {
    for r in &found.regions {
        let a = r.area;
        crate::outln!(
            "reference region `{}` chosen on plane `{}`: x {}–{}, y {}–{} ({} pixels fit the plane, edge seen in {:.0} % of the frames)",
            r.name,
            r.plane,
            a.x0,
            a.x1,
            a.y0,
            a.y1,
            r.plane_pixels,
            100.0 * r.coverage
        );
    }
    for (p, why) in &found.failures {
        crate::outln!("no reference region on plane `{p}`: {why}");
    }
}

fn print_regions(regions: &[RegionEdges]) {
    for r in regions {
        crate::outln!(
            "region `{}`: entering edge in {} of {} frames, leaving edge in {}; scanned along {}, shadow moving {}",
            r.name,
            r.enter_count(),
            r.enter.len(),
            r.leave.iter().filter(|l| l.is_some()).count(),
            match r.scan {
                genscan_acquire::shadow::ScanOrder::Rows => "rows",
                genscan_acquire::shadow::ScanOrder::Columns => "columns",
            },
            match (r.scan, r.direction > 0) {
                (genscan_acquire::shadow::ScanOrder::Rows, true) => "right",
                (genscan_acquire::shadow::ScanOrder::Rows, false) => "left",
                (_, true) => "down",
                (_, false) => "up",
            }
        );
    }
}

/// Loads the calibration and adds the fiducial rectangles' planes.
pub(crate) fn calibration_with_fiducials(
    calib_path: &Path,
    sc: &ShadowCapture,
    fiducials: Option<&Path>,
) -> Result<(Calibration, Vec<FiducialFit>), BoxError> {
    let mut calib = genscan_calibration::read_calibration(calib_path)?;
    let fid_path = fiducials.map(Path::to_path_buf).or_else(|| {
        sc.manifest
            .fiducials
            .as_ref()
            .map(|f| sc.capture.dir.join(f))
    });
    let mut fits = Vec::new();
    if let Some(fp) = fid_path {
        let set = read_fiducials(&fp)?;
        for r in &set.rectangles {
            let fit = r
                .solve(&calib.camera)
                .map_err(|e| format!("{}: {e}", fp.display()))?;
            calib.planes.retain(|p| p.name != fit.plane_name);
            calib.planes.push(ReferencePlane {
                name: fit.plane_name.clone(),
                plane: fit.plane,
            });
            fits.push(fit);
        }
    }
    Ok((calib, fits))
}

/// The shadow branch of `genscan triangulate`.
#[allow(clippy::too_many_arguments)]
pub fn triangulate(
    capture: &Path,
    calib_path: &Path,
    output: &Path,
    ply: Option<&Path>,
    min_depth: Option<f64>,
    max_depth: Option<f64>,
    compression: genscan_reconstruct::io::ExrCompression,
    opts: &ShadowTriangulateArgs,
) -> CliResult {
    let sc = open_shadow(capture)?;
    let mut outputs: Vec<super::util::Output> = vec![("-o", output, &["exr"])];
    if let Some(p) = ply {
        outputs.push(("--ply", p, &["ply"]));
    }
    if let Some(p) = &opts.preview {
        outputs.push(("--preview", p, &["png"]));
    }
    // With regions to choose, the preview gets a second picture beside it.
    let regions_png = opts
        .preview
        .as_ref()
        .filter(|_| sc.manifest.regions.is_empty())
        .map(|p| PathBuf::from(format!("{}-regions.png", p.with_extension("").display())));
    if let Some(q) = &regions_png {
        outputs.push(("the PNG beside --preview", q, &[]));
    }
    let mut inputs = vec![calib_path];
    inputs.extend(opts.fiducials.as_deref());
    let pending = shadow_outputs(&outputs, &sc, &inputs)?;
    let (calib, fits) = calibration_with_fiducials(calib_path, &sc, opts.fiducials.as_deref())?;
    for f in &fits {
        let n = f.plane.normal;
        crate::outln!(
            "fiducial `{}`: plane normal ({:.4}, {:.4}, {:.4}), {:.1} {} from the camera, corner RMS {:.2} px",
            f.plane_name,
            n.x,
            n.y,
            n.z,
            f.plane.offset.abs(),
            calib.unit,
            f.rms
        );
    }
    if fits.len() >= 2 {
        crate::outln!(
            "angle between `{}` and `{}`: {:.2}° (the dihedral angle on the camera's side)",
            fits[0].plane_name,
            fits[1].plane_name,
            dihedral_deg(&fits[0].plane, &fits[1].plane)
        );
    }
    let scanner = configure_scanner(&sc, &fits, opts)?;
    let regions = regions_of(&sc.manifest);
    let mut scan = scanner
        .scan_files(&sc.files, &regions, &calib)
        .map_err(|e| format!("{}: {e}", sc.capture.dir.display()))?;
    apply_depth_range(&mut scan.range, min_depth, max_depth);
    print_threshold(
        scan.decoding.contrast_threshold,
        scanner.decoder.auto_contrast,
    );
    if let Some(f) = &scan.found {
        print_found(f);
    }
    report(&scan, &calib, &scan.regions);
    let n = scan.range.valid_count();
    if n == 0 {
        return Err(format!(
            "{}: no pixel triangulated; check the reference regions, planes and contrast threshold",
            capture.display()
        )
        .into());
    }
    finish_outputs(output, ply, compression, opts, &scan)?;
    if let Some(q) = &regions_png {
        write_regions_png(q, &scanner, &calib, &scan)?;
    }
    pending.commit()?;
    crate::outln!("wrote {}", output.display());
    if let Some(q) = &regions_png {
        crate::outln!("wrote {} (pixels fitting each plane's shadow times, the object in red, the chosen regions outlined)", q.display());
    }
    for p in ply.iter().chain(opts.preview.as_deref().iter()) {
        crate::outln!("wrote {}", p.display());
    }
    Ok(())
}

/// The shadow scanner a capture's manifest and the options describe (clip
/// box, thresholds, lamp use).
pub(crate) fn configure_scanner(
    sc: &ShadowCapture,
    fits: &[FiducialFit],
    opts: &ShadowTriangulateArgs,
) -> Result<ShadowScanner, BoxError> {
    let m = &sc.manifest;
    let clip = match &m.clip {
        None => None,
        Some(c) => {
            let pose = match &m.clip_frame {
                None => Pose::identity(),
                Some(name) => fits
                    .iter()
                    .find(|f| &f.plane_name == name)
                    .map(|f| f.pose)
                    .ok_or_else(|| {
                        format!(
                            "{}: field `shadow.clip_frame`: no fiducial rectangle named `{name}`",
                            sc.capture.manifest_path.display()
                        )
                    })?,
            };
            Some(ClipBox::from_array(*c, pose)?)
        }
    };
    let mut scanner = ShadowScanner::default();
    match m.contrast_threshold {
        Some(t) => {
            scanner.decoder.contrast_threshold = t as f32;
            scanner.triangulator.contrast_threshold = t as f32;
        }
        None => scanner.decoder.auto_contrast = true,
    }
    scanner.triangulator.clip = clip;
    if let Some(d) = opts.max_enter_leave.or(m.max_enter_leave_distance) {
        scanner.triangulator.max_enter_leave_distance = d;
    }
    if opts.lamp_when_needed {
        scanner.planes.lamp_use = LampUse::WhenNeeded;
    }
    match opts.second_dip {
        Some(0.0) => scanner.decoder.second_dip = None,
        Some(f) if (0.0..1.0).contains(&f) => scanner.decoder.second_dip = Some(f),
        Some(f) => {
            return Err(format!("--second-dip {f}: expected a fraction in 0–1 (0 = off)").into())
        }
        None => {}
    }
    Ok(scanner)
}

fn finish_outputs(
    output: &Path,
    ply: Option<&Path>,
    compression: genscan_reconstruct::io::ExrCompression,
    opts: &ShadowTriangulateArgs,
    scan: &ShadowScan,
) -> CliResult {
    genscan_reconstruct::io::write_range_exr_with(output, &scan.range, compression)?;
    if let Some(p) = ply {
        genscan_reconstruct::io::write_ply(
            p,
            &scan.range.to_cloud(),
            genscan_reconstruct::io::PlyFormat::BinaryLittleEndian,
        )?;
    }
    if let Some(p) = &opts.preview {
        write_preview_png(p, &scan.range, &scan.regions)?;
    }
    Ok(())
}

fn apply_depth_range(r: &mut RangeImage, lo: Option<f64>, hi: Option<f64>) {
    if lo.is_none() && hi.is_none() {
        return;
    }
    let (lo, hi) = (lo.unwrap_or(f64::NEG_INFINITY), hi.unwrap_or(f64::INFINITY));
    for (p, c) in r.points.iter_mut().zip(r.confidence.iter_mut()) {
        let z = p[2] as f64;
        if z.is_finite() && !(lo..=hi).contains(&z) {
            *p = [f32::NAN; 3];
            *c = 0.0;
        }
    }
}

fn report(scan: &ShadowScan, calib: &Calibration, regions: &[ShadowRegion]) {
    let s = &scan.stats;
    crate::outln!(
        "{} frames; {} points from {} timed pixels ({} from both edges, {} from one; rejected: {} entering/leaving disagree, {} clipped, {} outside the planes' frames, {} time outliers; {} pixels untimed for seeing two shadow passages)",
        scan.decoding.times.frames,
        scan.range.valid_count(),
        s.timed,
        s.both,
        s.single,
        s.disagree,
        s.clipped,
        s.no_plane,
        s.outlier,
        scan.decoding.ambiguous
    );
    print_regions(&scan.decoding.regions);
    let planes = scan.planes.enter.iter().filter(|p| p.is_some()).count();
    crate::outln!(
        "shadow planes: {planes} entering, {} leaving ({} bridged across gaps)",
        scan.planes.leave.iter().filter(|p| p.is_some()).count(),
        scan.planes.filled
    );
    if let Some(e) = scan.planes.lamp_estimate.filter(|e| !e.determined) {
        crate::outln!(
            "lamp not determined by this sweep: the shadow planes share one line (normals spread {:.2}° at most; tilt the stick while sweeping)",
            e.spread.to_degrees()
        );
    }
    if let Some(e) = scan.planes.lamp_estimate.filter(|e| e.determined) {
        let p = e.position;
        crate::outln!(
            "lamp estimated from {} of {} two-plane shadow planes: ({:.1}, {:.1}, {:.1}) {u}, {:.1} {u} from the camera, planes pass it at {:.2} {u} RMS (normal spread {:.1}°)",
            e.planes,
            e.offered,
            p.x,
            p.y,
            p.z,
            p.coords.norm(),
            e.rms,
            e.spread.to_degrees(),
            u = calib.unit
        );
    }
    if let Some(l) = &calib.lamp {
        let p = l.position;
        crate::outln!(
            "calibrated lamp: ({:.1}, {:.1}, {:.1}) {}",
            p.x,
            p.y,
            p.z,
            calib.unit
        );
    }
    // Flatness of the reconstructed reference regions: a check on the whole
    // chain (planes, times, calibration).
    for r in regions {
        let a = r.area;
        let mut pts = Vec::new();
        for y in a.y0..=a.y1.min(scan.range.height - 1) {
            for x in a.x0..=a.x1.min(scan.range.width - 1) {
                if let Some(p) = scan.range.get(x, y) {
                    pts.push(p);
                }
            }
        }
        if let Some((_, rms)) = genscan_calibration::Plane::fit(&pts) {
            crate::outln!(
                "region `{}`: {} points, RMS {:.3} {} to their best-fit plane",
                r.name,
                pts.len(),
                rms,
                calib.unit
            );
        }
    }
}

/// The angle between two planes measured on the camera's side: 180° minus
/// the angle between their normals, both turned towards the camera.
pub fn dihedral_deg(a: &genscan_calibration::Plane, b: &genscan_calibration::Plane) -> f64 {
    // n·x = d: the camera (origin) is on the normal's side when d < 0.
    let face = |p: &genscan_calibration::Plane| if p.offset > 0.0 { -p.normal } else { p.normal };
    let c = face(a).dot(&face(b)).clamp(-1.0, 1.0);
    180.0 - c.acos().to_degrees()
}

/// A false-colour ramp (blue → cyan → green → yellow → red).
fn ramp(v: f32) -> [u8; 3] {
    let v = v.clamp(0.0, 1.0) * 4.0;
    let (r, g, b) = match v as u32 {
        0 => (0.0, v, 1.0),
        1 => (0.0, 1.0, 2.0 - v),
        2 => (v - 2.0, 1.0, 0.0),
        _ => (1.0, (4.0 - v).max(0.0), 0.0),
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

fn save_rgb(path: &Path, w: u32, h: u32, data: Vec<u8>) -> Result<(), BoxError> {
    let img = image::RgbImage::from_raw(w, h, data).ok_or("image buffer size mismatch")?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    super::util::write_atomic(path, bytes.get_ref())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(())
}

/// Entering time in false colour (black: never shadowed).
fn write_time_png(path: &Path, t: &ShadowTimes) -> Result<(), BoxError> {
    let span = (t.frames.max(2) - 1) as f32;
    let data = t
        .t_enter
        .iter()
        .flat_map(|&v| {
            if v.is_finite() {
                ramp(v / span)
            } else {
                [0, 0, 0]
            }
        })
        .collect();
    save_rgb(path, t.width, t.height, data)
}

/// Contrast as grey; pixels below the threshold tinted red.
fn write_contrast_png(path: &Path, t: &ShadowTimes, thr: f32) -> Result<(), BoxError> {
    let data = (0..t.t_enter.len())
        .flat_map(|i| {
            let c = t.contrast(i).clamp(0.0, 1.0);
            let g = (c * 255.0) as u8;
            if c < thr {
                [g.saturating_add(80), g / 2, g / 2]
            } else {
                [g, g, g]
            }
        })
        .collect();
    save_rgb(path, t.width, t.height, data)
}

/// A shaded view of a range image (the report's range rendering: Lambert
/// shading of per-pixel normals, tinted by depth), with the reference
/// regions outlined in yellow.
pub fn write_preview_png(
    path: &Path,
    r: &RangeImage,
    regions: &[ShadowRegion],
) -> Result<(), BoxError> {
    let mut img = crate::report::render::render_range(r, None);
    for reg in regions {
        outline(&mut img, reg.area, [255, 220, 0]);
    }
    save_rgb(path, r.width, r.height, img.into_raw())
}

/// How the region finder judged the pixels: on each plane the pixels whose
/// shadow times fit the plane's in green or blue, the ones off it (the
/// object) in red, the rest grey by brightness; regions outlined.
fn write_regions_png(
    path: &Path,
    scanner: &ShadowScanner,
    calib: &Calibration,
    scan: &ShadowScan,
) -> Result<(), BoxError> {
    let t = &scan.decoding.times;
    let map = scanner.regions.pixel_map(
        &calib.camera,
        &calib.planes,
        t,
        scan.decoding.contrast_threshold,
    )?;
    let tints = [
        [60u8, 200, 80],
        [60, 120, 230],
        [200, 200, 60],
        [200, 80, 200],
    ];
    let data: Vec<u8> = map
        .iter()
        .zip(&t.imax)
        .flat_map(|(&m, &v)| {
            let g = (v.clamp(0.0, 1.0) * 160.0) as u8;
            match m {
                0 => [g, g, g],
                m if m % 2 == 1 => tints[((m - 1) / 2) as usize % tints.len()],
                _ => [220, 40, 40],
            }
        })
        .collect();
    let mut img =
        image::RgbImage::from_raw(t.width, t.height, data).ok_or("image buffer size mismatch")?;
    for r in &scan.regions {
        outline(&mut img, r.area, [255, 220, 0]);
    }
    save_rgb(path, t.width, t.height, img.into_raw())
}

/// Draws a box's outline (clipped to the image).
fn outline(img: &mut image::RgbImage, a: genscan_acquire::manifest::PixelBox, c: [u8; 3]) {
    let (w, h) = img.dimensions();
    if w == 0 || h == 0 {
        return;
    }
    let (x1, y1) = (a.x1.min(w - 1), a.y1.min(h - 1));
    for x in a.x0.min(x1)..=x1 {
        img.put_pixel(x, a.y0.min(y1), image::Rgb(c));
        img.put_pixel(x, y1, image::Rgb(c));
    }
    for y in a.y0.min(y1)..=y1 {
        img.put_pixel(a.x0.min(x1), y, image::Rgb(c));
        img.put_pixel(x1, y, image::Rgb(c));
    }
}
