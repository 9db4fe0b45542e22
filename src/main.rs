//! genscan: camera image sequences of a real object to a compact, editable
//! generative model. This binary is a thin layer over the library crates;
//! each subcommand lives in its own module under `cli/`.
#![forbid(unsafe_code)]

use clap::{Parser, Subcommand};

mod cli;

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
    // (new subcommands go here, one line each, in pipeline order)
}

fn main() {
    let cli = Cli::parse();
    cli::set_verbose(cli.verbose);
    let result = match cli.command {
        Command::Calib(c) => cli::calib::run(c),
        // (and their dispatch here)
    };
    if let Err(e) = result {
        eprintln!("genscan: error: {e}");
        std::process::exit(2);
    }
}
