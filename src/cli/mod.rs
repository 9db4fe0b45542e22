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

/// `print!` to stdout that ends the process quietly when stdout has been
/// closed (`genscan hierarchies | head`): `print!` itself panics there.
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => { $crate::cli::write_stdout(format_args!($($t)*), false) };
}

/// `println!` with [`out!`]'s handling of a closed stdout.
#[macro_export]
macro_rules! outln {
    () => { $crate::cli::write_stdout(format_args!(""), true) };
    ($($t:tt)*) => { $crate::cli::write_stdout(format_args!($($t)*), true) };
}

/// Writes to stdout; a closed pipe exits with status 0 (the reader has all
/// it wanted), any other write error is reported and exits with status 2.
pub fn write_stdout(args: std::fmt::Arguments, newline: bool) {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    let r = o
        .write_fmt(args)
        .and_then(|_| if newline { o.write_all(b"\n") } else { Ok(()) })
        .and_then(|_| o.flush());
    if let Err(e) = r {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("genscan: error: writing to stdout: {e}");
        std::process::exit(2);
    }
}

static VERBOSE: AtomicBool = AtomicBool::new(false);

pub fn set_verbose(v: bool) {
    VERBOSE.store(v, Ordering::Relaxed);
}

/// Whether `-v` was given.
pub fn verbose() -> bool {
    VERBOSE.load(Ordering::Relaxed)
}
