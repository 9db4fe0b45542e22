//! `genscan calib show|convert`.

use std::path::PathBuf;

use clap::Subcommand;

use super::CliResult;

#[derive(Subcommand)]
pub enum CalibCommand {
    /// Print the rig in words.
    Show { file: PathBuf },
}

pub fn run(c: CalibCommand) -> CliResult {
    match c {
        CalibCommand::Show { file } => {
            Err(format!("{}: not implemented yet", file.display()).into())
        }
    }
}
