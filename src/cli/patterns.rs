//! `genscan patterns --projector WxH [--layout opencv|genscan] --out DIR`:
//! the Gray-code images to project, plus a manifest template.

use std::path::PathBuf;

use clap::Args;

use genscan_acquire::capture::write_manifest;
use genscan_acquire::graycode::pattern_image;
use genscan_acquire::manifest::{MANIFEST_FORMAT, MANIFEST_VERSION};
use genscan_acquire::{
    Axis, CaptureKind, CaptureManifest, GrayCodeLayout, GrayCodeManifest, LayoutOrder,
};

use super::util::write_atomic;
use super::CliResult;

#[derive(Args, Debug)]
pub struct PatternsArgs {
    /// Projector size WxH.
    #[arg(long, value_parser = super::util::parse_size)]
    pub projector: (u32, u32),
    /// Frame order: `opencv` (columns, rows, then white, black) or `genscan`.
    #[arg(long, default_value = "opencv")]
    pub layout: String,
    /// Column codes only.
    #[arg(long)]
    pub columns_only: bool,
    /// Leave out the white and black frames.
    #[arg(long)]
    pub no_white_black: bool,
    /// Centre the codes ((2^N − W)/2 offset).
    #[arg(long)]
    pub centred: bool,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(a: PatternsArgs) -> CliResult {
    let order = match a.layout.to_ascii_lowercase().as_str() {
        "opencv" => LayoutOrder::Opencv,
        "genscan" => LayoutOrder::Genscan,
        other => return Err(format!("--layout `{other}`: expected `opencv` or `genscan`").into()),
    };
    let layout = GrayCodeLayout {
        projector_width: a.projector.0,
        projector_height: a.projector.1,
        order,
        rows: !a.columns_only,
        white_black: !a.no_white_black,
        centred: a.centred,
        ..GrayCodeLayout::opencv(a.projector.0, a.projector.1)
    };
    layout.validate()?;
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    let roles = layout.frames();
    let digits = roles.len().to_string().len().max(2);
    let names: Vec<String> = (0..roles.len())
        .map(|k| format!("graycode_{k:0digits$}.png"))
        .collect();
    let paths: Vec<PathBuf> = names.iter().map(|n| a.out.join(n)).collect();
    let mpath = a.out.join("capture.toml");
    let mut outputs: Vec<super::util::Output> = paths
        .iter()
        .map(|p| ("--out", p.as_path(), &["png"][..]))
        .collect();
    outputs.push(("--out", &mpath, &["toml"]));
    let pending = super::util::outputs(&outputs, [])?;
    for (role, path) in roles.iter().zip(&paths) {
        let mut bytes = Vec::new();
        image::DynamicImage::ImageLuma8(pattern_image(&layout, *role))
            .write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .map_err(|e| format!("{}: {e}", path.display()))?;
        write_atomic(path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    // The template describes a capture taken with these patterns in this
    // order; it also makes the pattern folder itself a decodable capture.
    let manifest = CaptureManifest {
        format: MANIFEST_FORMAT.into(),
        version: MANIFEST_VERSION,
        kind: CaptureKind::Graycode,
        graycode: Some(GrayCodeManifest::from_layout(&layout)),
        shadow: None,
    };
    write_manifest(&mpath, &manifest)?;
    pending.commit()?;
    crate::outln!(
        "wrote {} patterns ({} column bits{}{}) and {} to {}",
        roles.len(),
        layout.bits(Axis::Column),
        if layout.rows {
            format!(", {} row bits", layout.bits(Axis::Row))
        } else {
            String::new()
        },
        if layout.white_black {
            ", white, black"
        } else {
            ""
        },
        mpath.display(),
        a.out.display()
    );
    Ok(())
}
