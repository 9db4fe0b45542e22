//! genscan: camera image sequences of a real object to a compact, editable
//! generative model. This binary is a thin layer over the library crates;
//! each subcommand lives in its own module under `cli/`.
#![forbid(unsafe_code)]

use clap::{Parser, Subcommand};

mod cli;
mod pipeline;
mod report;

#[derive(Parser)]
#[command(
    name = "genscan",
    version,
    about = "3-D scanning to editable generative models"
)]
struct Cli {
    /// More log lines on stderr.
    #[arg(short, long, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect and convert calibration files.
    #[command(subcommand)]
    Calib(cli::calib::CalibCommand),
    /// Calibrate a camera, projector, lamp or reference plane from images.
    #[command(subcommand)]
    Calibrate(cli::calibrate::CalibrateCommand),
    /// Write Gray-code patterns to project (and a manifest template).
    Patterns(cli::patterns::PatternsArgs),
    /// Decode a capture into per-pixel codes.
    #[command(subcommand)]
    Decode(cli::decode::DecodeCommand),
    /// Triangulate a capture into a range image (EXR) and point cloud (PLY).
    Triangulate(cli::triangulate::TriangulateArgs),
    /// Mesh a range image (grid or Delaunay triangles) to PLY or OBJ.
    Mesh(cli::mesh::MeshArgs),
    /// Merge scans into one cloud: poses, multi-view ICP, voxel fusion.
    Merge(cli::merge::MergeArgs),
    /// Convert between EXR range images and PLY clouds.
    Convert(cli::convert::ConvertArgs),
    /// Render synthetic captures with ground truth (graycode, shadow, checkerboard, …).
    Synth(cli::synth::SynthArgs),
    /// The whole pipeline: decode, triangulate, merge, segment, fit; model, mesh and HTML report.
    Scan(cli::scan::ScanArgs),
    /// Render two synthetic scans (spoon: structured light; banana: shadow sweep) and scan them.
    Demo(cli::demo::DemoArgs),
    /// Fit a generative model (recognition, refinement, smoothing) to clouds or range images.
    Fit(cli::fit::FitArgs),
    /// List the model hierarchies, one line each.
    Hierarchies(cli::fit::HierarchiesArgs),
    /// Inspect model files.
    #[command(subcommand)]
    Model(cli::fit::ModelCommand),
    /// Render a model file, PLY mesh/cloud or range image to a PNG.
    Show(cli::show::ShowArgs),
    // (new subcommands go here, one line each, in pipeline order)
}

/// An argument error as one line, like every other error: the parser's
/// first paragraph (the error and any list it gives), its tips and the
/// usage line. Help and version requests print as usual.
fn parse_args() -> Cli {
    use clap::error::ErrorKind;
    let e = match Cli::try_parse() {
        Ok(cli) => return cli,
        Err(e) => e,
    };
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        e.exit();
    }
    eprintln!("genscan: error: {}", one_line(&e.render().to_string()));
    std::process::exit(2);
}

/// Clap's rendered error folded into one line.
fn one_line(rendered: &str) -> String {
    let mut paragraphs = rendered
        .split("\n\n")
        .map(str::trim)
        .filter(|p| !p.is_empty());
    let first = paragraphs.next().unwrap_or("invalid arguments");
    let mut lines = first.lines().map(str::trim);
    let mut msg = lines
        .next()
        .unwrap_or_default()
        .trim_start_matches("error:")
        .trim()
        .to_string();
    let rest: Vec<&str> = lines.filter(|l| !l.is_empty()).collect();
    if !rest.is_empty() {
        msg = format!("{msg} {}", rest.join(", "));
    }
    let mut usage = String::new();
    for p in paragraphs {
        for l in p.lines().map(str::trim) {
            if let Some(tip) = l.strip_prefix("tip:") {
                msg = format!("{msg}; {}", tip.trim());
            } else if let Some(u) = l.strip_prefix("Usage:") {
                usage = format!("; usage: {}", u.trim());
            }
        }
    }
    format!("{msg}{usage} (see --help)")
}

fn main() {
    let cli = parse_args();
    cli::set_verbose(cli.verbose);
    let result = match cli.command {
        Command::Calib(c) => cli::calib::run(c),
        Command::Calibrate(c) => cli::calibrate::run(c),
        Command::Patterns(a) => cli::patterns::run(a),
        Command::Decode(c) => cli::decode::run(c),
        Command::Triangulate(a) => cli::triangulate::run(a),
        Command::Mesh(a) => cli::mesh::run(a),
        Command::Merge(a) => cli::merge::run(a),
        Command::Convert(a) => cli::convert::run(a),
        Command::Synth(a) => cli::synth::run(a),
        Command::Scan(a) => cli::scan::run(a),
        Command::Demo(a) => cli::demo::run(a),
        Command::Show(a) => cli::show::run(a),
        Command::Fit(a) => cli::fit::run_fit(a),
        Command::Hierarchies(a) => cli::fit::run_hierarchies(a),
        Command::Model(c) => cli::fit::run_model(c),
        // (and their dispatch here)
    };
    if let Err(e) = result {
        // One line whatever the message: a parser's excerpt or a list
        // folds onto it.
        let text = e.to_string();
        let lines: Vec<&str> = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect();
        eprintln!("genscan: error: {}", lines.join("; "));
        std::process::exit(2);
    }
}
