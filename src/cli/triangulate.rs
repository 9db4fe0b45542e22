//! `genscan triangulate CAPTURE --calib FILE -o range.exr [--ply cloud.ply]`.
//! Reads the capture's manifest kind and dispatches: Gray-code captures are
//! triangulated against projector rays here; shadow sweeps in
//! `cli/shadow.rs`.

use std::path::PathBuf;

use clap::Args;

use super::decode::{CaptureArgs, DecoderArgs};
use super::CliResult;

#[derive(Args, Debug)]
pub struct TriangulateArgs {
    #[command(flatten)]
    pub input: CaptureArgs,
    /// Calibration: a genscan .calib.json or an OpenCV .yml/.xml file.
    #[arg(long)]
    pub calib: PathBuf,
    /// Output range image (EXR).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the valid points as a PLY point cloud.
    #[arg(long)]
    pub ply: Option<PathBuf>,
    /// The range image's compression (all lossless, all read by any
    /// OpenEXR tool): piz (small and fast), zip (slower), rle (fast, large),
    /// none (fastest, largest).
    #[arg(long, value_enum, default_value_t = Compression::Piz)]
    pub exr_compression: Compression,
    /// Reject points nearer than this (calibration units, camera z).
    #[arg(long)]
    pub min_depth: Option<f64>,
    /// Reject points farther than this (calibration units, camera z).
    #[arg(long)]
    pub max_depth: Option<f64>,
    #[command(flatten)]
    pub decoder: DecoderArgs,
    /// Gray-code: reject when the camera and projector rays pass farther
    /// apart than this (calibration units); default: --gap-factor times the
    /// median gap.
    #[arg(long)]
    pub max_gap: Option<f64>,
    /// Gray-code: the multiple of the median ray gap used without --max-gap.
    #[arg(long, default_value_t = 5.0)]
    pub gap_factor: f64,
    /// Gray-code: calibration projector pixels per pattern pixel (2 when the
    /// projector was calibrated at twice the patterns' resolution).
    #[arg(long, default_value_t = 1.0)]
    pub projector_scale: f64,
    /// Gray-code: use only the column codes (ray–plane) even when rows exist.
    #[arg(long)]
    pub columns: bool,
    #[command(flatten)]
    pub shadow: super::shadow::ShadowTriangulateArgs,
}

/// `--exr-compression`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Compression {
    Piz,
    Zip,
    Rle,
    None,
}

impl From<Compression> for genscan_reconstruct::io::ExrCompression {
    fn from(c: Compression) -> Self {
        match c {
            Compression::Piz => Self::Piz,
            Compression::Zip => Self::Zip,
            Compression::Rle => Self::Rle,
            Compression::None => Self::None,
        }
    }
}

/// The kind of capture a folder holds, from its manifest (a folder without
/// a manifest but with --layout is Gray-code).
enum Kind {
    Graycode,
    Shadow,
}

fn capture_kind(a: &TriangulateArgs) -> Result<Kind, Box<dyn std::error::Error + Send + Sync>> {
    use genscan_acquire::{Capture, CaptureKind};
    if a.input.layout.is_some() {
        return Ok(Kind::Graycode);
    }
    let c = Capture::open(&a.input.capture)?;
    Ok(match c.manifest.kind {
        CaptureKind::Graycode => Kind::Graycode,
        CaptureKind::Shadow => Kind::Shadow,
    })
}

pub fn run(a: TriangulateArgs) -> CliResult {
    match capture_kind(&a)? {
        Kind::Graycode => graycode(a),
        Kind::Shadow => super::shadow::triangulate(
            &a.input.capture,
            &a.calib,
            &a.output,
            a.ply.as_deref(),
            a.min_depth,
            a.max_depth,
            a.exr_compression.into(),
            &a.shadow,
        ),
    }
}

fn graycode(a: TriangulateArgs) -> CliResult {
    use genscan_calibration::{read_calibration_with, ImportOptions};
    use genscan_reconstruct::io::{write_ply, write_range_exr_with, PlyFormat};
    use genscan_reconstruct::ProcamTriangulator;

    let (layout, frames) = super::decode::open_graycode(&a.input)?;
    let mut outputs: Vec<super::util::Output> = vec![("-o", &a.output, &["exr"])];
    if let Some(p) = &a.ply {
        outputs.push(("--ply", p, &["ply"]));
    }
    let pending = super::util::outputs(
        &outputs,
        frames
            .files
            .values()
            .map(|p| p.as_path())
            .chain([a.calib.as_path()]),
    )?;
    // The image size fills in calibrations that lack it (OpenCV procam
    // files often do); the projector's size comes from the capture.
    let first = frames
        .files
        .values()
        .min()
        .ok_or("the capture holds no frames")?;
    let size = image::image_dimensions(first).map_err(|e| format!("{}: {e}", first.display()))?;
    let calib = read_calibration_with(
        &a.calib,
        &ImportOptions {
            image_size: Some(size),
            projector_size: Some((
                (layout.projector_width as f64 * a.projector_scale).round() as u32,
                (layout.projector_height as f64 * a.projector_scale).round() as u32,
            )),
        },
    )?;
    if (calib.camera.width, calib.camera.height) != size {
        return Err(format!(
            "{}: the calibration's camera is {}x{} but the images of {} are {}x{}",
            a.calib.display(),
            calib.camera.width,
            calib.camera.height,
            a.input.capture.display(),
            size.0,
            size.1
        )
        .into());
    }
    let (_, _, codes) = super::decode::decode_capture(&a.input, &a.decoder)?;
    let depth_range = match (a.min_depth, a.max_depth) {
        (None, None) => None,
        (lo, hi) => Some((lo.unwrap_or(0.0), hi.unwrap_or(f64::INFINITY))),
    };
    let t = ProcamTriangulator {
        max_gap: a.max_gap,
        gap_factor: a.gap_factor,
        code_scale: a.projector_scale,
        depth_range,
        use_rows: !a.columns,
        ..Default::default()
    };
    let (range, st) = t
        .triangulate(&calib, &codes)
        .map_err(|e| format!("{}: {e}", a.calib.display()))?;
    crate::outln!(
        "{} points from {} decoded pixels ({}; median ray gap {:.3} {u}; rejected: {} by ray \
         gap > {:.3} {u}{}, {} by depth, {} by geometry)",
        st.points,
        st.candidates,
        if codes.row.is_some() && !a.columns {
            "ray–ray"
        } else {
            "ray–plane"
        },
        st.median_gap,
        st.rejected_gap,
        st.gap_limit,
        if a.max_gap.is_none() {
            " and > 1 projector px"
        } else {
            ""
        },
        st.rejected_depth,
        st.rejected_geometry,
        u = calib.unit,
    );
    if st.points == 0 {
        return Err(format!(
            "{}: no pixel triangulated; check the calibration matches the rig and the --max-gap / depth limits",
            a.input.capture.display()
        )
        .into());
    }
    write_range_exr_with(&a.output, &range, a.exr_compression.into())?;
    if let Some(p) = &a.ply {
        write_ply(p, &range.to_cloud(), PlyFormat::BinaryLittleEndian)?;
    }
    pending.commit()?;
    crate::outln!("wrote {}", a.output.display());
    if let Some(p) = &a.ply {
        crate::outln!("wrote {}", p.display());
    }
    Ok(())
}
