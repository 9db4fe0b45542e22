//! `genscan decode graycode CAPTURE -o codes.exr`: per-pixel projector
//! coordinates from a capture folder. Other capture kinds add a variant to
//! [`DecodeCommand`] (the shadow sweep lives in `cli/shadow.rs`).

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use genscan_acquire::graycode::{
    write_codes_exr, CodeMaps, FileFrames, GrayCodeDecoder, GrayCodeLayout, LayoutOrder,
    RobustClassification, SubpixelRefinement,
};
use genscan_acquire::Capture;

use super::CliResult;

#[derive(Subcommand)]
pub enum DecodeCommand {
    /// Decode a Gray-code capture into column/row maps (codes.exr) and
    /// false-colour PNGs.
    Graycode(GraycodeArgs),
    /// Decode a shadow sweep into per-pixel shadow times (times.exr) and
    /// PNGs of shadow time and contrast.
    Shadow(super::shadow::ShadowDecodeArgs),
}

pub fn run(c: DecodeCommand) -> CliResult {
    match c {
        DecodeCommand::Graycode(a) => graycode(a),
        DecodeCommand::Shadow(a) => super::shadow::decode(a),
    }
}

/// Where the frames come from: a capture folder with a manifest, or
/// (`--layout` + `--projector`) its images in name order.
#[derive(Args, Debug, Clone)]
pub struct CaptureArgs {
    /// The capture folder.
    pub capture: PathBuf,
    /// Frame layout when the folder has no manifest (`opencv` or `genscan`).
    #[arg(long)]
    pub layout: Option<String>,
    /// Projector size WxH when the folder has no manifest.
    #[arg(long, value_parser = super::util::parse_size)]
    pub projector: Option<(u32, u32)>,
    /// With --layout: the capture has no row codes.
    #[arg(long)]
    pub columns_only: bool,
    /// With --layout: the capture has no white/black frames.
    #[arg(long)]
    pub no_white_black: bool,
    /// With --layout: codes are centred ((2^N − W)/2 offset).
    #[arg(long)]
    pub centred: bool,
}

/// Decoder settings (thresholds on a 0–1 scale).
#[derive(Args, Debug, Clone)]
pub struct DecoderArgs {
    /// Minimum white − black (or max − min) for a pixel to be decoded.
    #[arg(long, default_value_t = 0.04)]
    pub contrast_threshold: f32,
    /// A bit whose |pattern − inverse| is below this is uncertain.
    #[arg(long, default_value_t = 0.01)]
    pub margin: f32,
    /// Uncertain bits tolerated per axis (Gray codes keep one within ±1).
    #[arg(long, default_value_t = 1)]
    pub max_uncertain_bits: u32,
    /// Robust direct/global classification (Moreno & Taubin / Xu & Aliaga).
    #[arg(long)]
    pub robust: bool,
    /// Projector black level b (fraction of white) for --robust.
    #[arg(long, default_value_t = 0.2)]
    pub robust_black_level: f32,
    /// Integer codes only (no sub-pixel stripe-edge refinement).
    #[arg(long)]
    pub no_subpixel: bool,
    /// Whole codes a pixel's own code may be off from its neighbours'
    /// stripe edges and still take their value; above 0, pixels with too
    /// many uncertain bits are also kept where their neighbours confirm them
    /// (fewer pinholes, a longer error tail on dark or textured surfaces).
    #[arg(long, default_value_t = 0.0)]
    pub code_slack: f32,
    /// Leave pinholes: do not give a pixel without a code the one its
    /// neighbours agree on (where its own sure bits and the stripe edges
    /// around it confirm that code).
    #[arg(long)]
    pub no_neighbour_consensus: bool,
}

#[derive(Args, Debug)]
pub struct GraycodeArgs {
    #[command(flatten)]
    pub input: CaptureArgs,
    #[command(flatten)]
    pub decoder: DecoderArgs,
    /// Output EXR with channels col, row, confidence.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Skip the false-colour PNGs (written beside the EXR as
    /// NAME.col.png / NAME.row.png).
    #[arg(long)]
    pub no_png: bool,
}

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Opens a Gray-code capture: the folder's manifest, or with `--layout` and
/// `--projector` its images in name order.
pub fn open_graycode(a: &CaptureArgs) -> Result<(GrayCodeLayout, FileFrames), BoxError> {
    let Some(name) = &a.layout else {
        if a.projector.is_some() || a.columns_only || a.no_white_black || a.centred {
            return Err(format!(
                "{}: --projector, --columns-only, --no-white-black and --centred describe a \
                 capture without a manifest and need --layout opencv|genscan",
                a.capture.display()
            )
            .into());
        }
        let cap = Capture::open(&a.capture)?;
        return Ok(cap.graycode_frames()?);
    };
    let order = match name.to_ascii_lowercase().as_str() {
        "opencv" => LayoutOrder::Opencv,
        "genscan" => LayoutOrder::Genscan,
        other => {
            return Err(format!("--layout `{other}`: expected `opencv` or `genscan`").into());
        }
    };
    let (w, h) = a.projector.ok_or_else(|| {
        format!(
            "{}: --layout needs --projector WxH (the projector's size sets the number of bits)",
            a.capture.display()
        )
    })?;
    let layout = GrayCodeLayout {
        projector_width: w,
        projector_height: h,
        order,
        rows: !a.columns_only,
        white_black: !a.no_white_black,
        centred: a.centred,
        ..GrayCodeLayout::opencv(w, h)
    };
    layout.validate()?;
    let frames = FileFrames::in_name_order(&layout, &a.capture)?;
    Ok((layout, frames))
}

/// The decoder the options describe.
pub fn decoder(a: &DecoderArgs) -> GrayCodeDecoder {
    GrayCodeDecoder {
        contrast_threshold: a.contrast_threshold,
        margin: a.margin,
        max_uncertain_bits: a.max_uncertain_bits,
        robust: a.robust.then_some(RobustClassification {
            black_level: a.robust_black_level,
            ..Default::default()
        }),
        subpixel: (!a.no_subpixel).then_some(SubpixelRefinement {
            code_slack: a.code_slack,
            neighbour_consensus: !a.no_neighbour_consensus,
            ..Default::default()
        }),
    }
}

/// Decodes, printing a summary line.
pub fn decode_capture(
    input: &CaptureArgs,
    dec: &DecoderArgs,
) -> Result<(GrayCodeLayout, FileFrames, CodeMaps), BoxError> {
    let (layout, frames) = open_graycode(input)?;
    let d = decoder(dec);
    let t0 = std::time::Instant::now();
    let (codes, warnings) = d.decode_checked(&layout, &frames)?;
    for w in warnings {
        eprintln!("genscan: warning: {w}");
    }
    let s = codes.stats;
    crate::outln!(
        "decoded {} of {} pixels ({:.1} %; {} passed the contrast threshold), {}-bit frames, \
         {} column{} refined to sub-pixel, {:.2} s",
        s.decoded,
        s.pixels,
        100.0 * s.decoded as f64 / s.pixels.max(1) as f64,
        s.passed_contrast,
        s.bit_depth,
        s.refined_columns,
        if layout.rows {
            format!("s and {} rows", s.refined_rows)
        } else {
            "s".into()
        },
        t0.elapsed().as_secs_f64()
    );
    Ok((layout, frames, codes))
}

fn graycode(a: GraycodeArgs) -> CliResult {
    let (layout, frames) = open_graycode(&a.input)?;
    let stem = a.output.with_extension("");
    let png = |name: &str| PathBuf::from(format!("{}.{name}.png", stem.display()));
    let mut pngs = Vec::new();
    if !a.no_png {
        pngs.push(("col", png("col")));
        if layout.rows {
            pngs.push(("row", png("row")));
        }
    }
    let mut outputs: Vec<super::util::Output> = vec![("-o", &a.output, &["exr"])];
    outputs.extend(
        pngs.iter()
            .map(|(_, p)| ("the PNG beside -o", p.as_path(), &[][..])),
    );
    let pending = super::util::outputs(&outputs, frames.files.values().map(|p| p.as_path()))?;
    let (layout, _, codes) = decode_capture(&a.input, &a.decoder)?;
    write_codes_exr(&a.output, &codes)?;
    for (name, p) in &pngs {
        let (map, extent) = match (*name, &codes.row) {
            ("row", Some(r)) => (r, layout.projector_height),
            _ => (&codes.column, layout.projector_width),
        };
        write_false_colour(p, codes.width, codes.height, map, extent)?;
    }
    pending.commit()?;
    crate::outln!("wrote {}", a.output.display());
    for (_, p) in &pngs {
        crate::outln!("wrote {}", p.display());
    }
    Ok(())
}

/// A code map as a false-colour PNG: a rainbow over 0..extent, black where
/// not decoded.
pub fn write_false_colour(
    path: &Path,
    width: u32,
    height: u32,
    map: &[f32],
    extent: u32,
) -> Result<(), BoxError> {
    let img = image::RgbImage::from_fn(width, height, |x, y| {
        let v = map[y as usize * width as usize + x as usize];
        if !v.is_finite() {
            return image::Rgb([0, 0, 0]);
        }
        image::Rgb(rainbow((v / extent.max(1) as f32).clamp(0.0, 1.0)))
    });
    let mut bytes = Vec::new();
    image::DynamicImage::ImageRgb8(img)
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|e| format!("{}: {e}", path.display()))?;
    super::util::write_atomic(path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(())
}

/// Blue → cyan → green → yellow → red (hue 240° → 0°), full saturation.
fn rainbow(t: f32) -> [u8; 3] {
    let h = (1.0 - t) * 4.0; // 0..4 over the four hue segments
    let k = h.floor().min(3.0);
    let f = h - k;
    let (r, g, b) = match k as u32 {
        0 => (1.0, f, 0.0),
        1 => (1.0 - f, 1.0, 0.0),
        2 => (0.0, 1.0, f),
        _ => (0.0, 1.0 - f, 1.0),
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}
