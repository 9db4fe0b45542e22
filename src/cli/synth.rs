//! `genscan synth KIND (--preset NAME | --scene FILE) --out DIR`: renders a
//! synthetic capture folder with ground truth.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use genscan_datasets::{presets, render_kind, Kind, Scene};

use super::CliResult;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SynthKind {
    /// A Gray-code capture (projector patterns).
    Graycode,
    /// A shadow sweep (desk + lamp, or desk + wall).
    Shadow,
    /// Checkerboard views for camera calibration.
    Checkerboard,
    /// A board under every Gray-code pattern, per pose.
    ProcamBoard,
    /// Pencil shots for lamp calibration.
    Pencil,
    /// Turntable views, one Gray-code capture each.
    Turntable,
}

impl From<SynthKind> for Kind {
    fn from(k: SynthKind) -> Self {
        match k {
            SynthKind::Graycode => Kind::Graycode,
            SynthKind::Shadow => Kind::Shadow,
            SynthKind::Checkerboard => Kind::Checkerboard,
            SynthKind::ProcamBoard => Kind::ProcamBoard,
            SynthKind::Pencil => Kind::Pencil,
            SynthKind::Turntable => Kind::Turntable,
        }
    }
}

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("source").required(true).args(["preset", "scene"]))]
pub struct SynthArgs {
    /// What to render.
    #[arg(value_enum)]
    pub kind: SynthKind,
    /// A built-in scene: plane, sphere-on-desk (graycode); desk-lamp-shadow,
    /// two-plane-shadow (shadow); checkerboard-12-views,
    /// checkerboard-coverage-24-views; procam-board-5-views;
    /// pencil-8-shots; turntable-6.
    #[arg(long)]
    pub preset: Option<String>,
    /// A scene file (TOML or JSON, format "genscan-scene").
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Output folder (created; must be empty or hold an earlier render).
    #[arg(long)]
    pub out: PathBuf,
    /// Camera image size WIDTHxHEIGHT (the field of view is kept).
    #[arg(long, value_parser = super::util::parse_size)]
    pub size: Option<(u32, u32)>,
    /// Random seed (noise, jitter, board and pencil placement).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Also write the scene used as OUT/scene.toml.
    #[arg(long)]
    pub save_scene: bool,
}

/// Refuses to write into a folder holding anything but an earlier render,
/// so a mistyped --out never mixes synthetic frames into real data.
fn check_out(dir: &Path) -> Result<(), String> {
    if !dir.exists() {
        return Ok(());
    }
    if !dir.is_dir() {
        return Err(format!(
            "--out {}: exists and is not a folder",
            dir.display()
        ));
    }
    let mut entries = std::fs::read_dir(dir)
        .map_err(|e| format!("--out {}: {e}", dir.display()))?
        .peekable();
    if entries.peek().is_none() {
        return Ok(());
    }
    let earlier = ["truth.json", "turntable.json"]
        .iter()
        .any(|f| dir.join(f).is_file());
    if earlier {
        Ok(())
    } else {
        Err(format!(
            "--out {}: folder is not empty and holds no earlier render (truth.json); choose an empty folder",
            dir.display()
        ))
    }
}

pub fn run(args: SynthArgs) -> CliResult {
    let kind: Kind = args.kind.into();
    let mut scene: Scene = match (&args.preset, &args.scene) {
        (Some(name), _) => presets::scene_for(kind, name)?,
        (None, Some(path)) => Scene::read(path)?,
        (None, None) => return Err("give --preset NAME or --scene FILE".into()),
    };
    if let Some((w, h)) = args.size {
        scene = scene.with_size(w, h);
    }
    if let Some(seed) = args.seed {
        scene.seed = seed;
    }
    scene.validate()?;
    check_out(&args.out)?;
    let summary = render_kind(kind, &scene, &args.out)?;
    if args.save_scene {
        super::util::write_atomic(&args.out.join("scene.toml"), scene.to_toml()?.as_bytes())
            .map_err(|e| format!("{}: {e}", args.out.join("scene.toml").display()))?;
    }
    crate::outln!(
        "wrote {} images in {} capture folder(s) to {} ({}x{}, seed {})",
        summary.images,
        summary.captures.len(),
        summary.dir.display(),
        scene.camera.size[0],
        scene.camera.size[1],
        scene.seed
    );
    if super::verbose() {
        for c in &summary.captures {
            eprintln!("  {}", c.display());
        }
    }
    Ok(())
}
