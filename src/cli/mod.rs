//! One module per subcommand. Every `run` returns [`CliResult`]; `main`
//! prints the error on one line and exits with status 2.

use std::sync::atomic::{AtomicBool, Ordering};

pub mod calib;
pub mod calibrate;
pub mod convert;
pub mod decode;
pub mod demo;
pub mod fit;
pub mod merge;
pub mod mesh;
pub mod patterns;
pub mod scan;
pub mod shadow;
pub mod show;
pub mod synth;
pub mod triangulate;
pub mod util;

/// Result of a subcommand: any error is printed as one line.
pub type CliResult = Result<(), Box<dyn std::error::Error + Send + Sync>>;

static VERBOSE: AtomicBool = AtomicBool::new(false);

pub fn set_verbose(v: bool) {
    VERBOSE.store(v, Ordering::Relaxed);
}

/// Whether `-v` was given.
pub fn verbose() -> bool {
    VERBOSE.load(Ordering::Relaxed)
}
