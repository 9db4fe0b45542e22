//! Shared helpers for the end-to-end tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `genscan` binary built for this test run.
pub fn genscan() -> Command {
    Command::new(env!("CARGO_BIN_EXE_genscan"))
}

/// Runs genscan with the given arguments and returns its output.
pub fn run(args: &[&str]) -> Output {
    genscan()
        .args(args)
        .output()
        .expect("failed to start genscan")
}

/// Asserts a successful run and returns stdout.
/// Renders the datasets crate's sphere-on-desk Gray-code capture at `size`
/// into `dir/cap` and returns that folder.
pub fn sphere_on_desk(dir: &Path, size: &str) -> PathBuf {
    let cap = dir.join("cap");
    ok(&[
        "synth",
        "graycode",
        "--preset",
        "sphere-on-desk",
        "--size",
        size,
        "--out",
        s(&cap),
    ]);
    cap
}

/// Renders the datasets crate's six-view turntable scene (a box and a
/// sphere on a desk) at `size` into `dir`: its view folders, in order, and
/// its `turntable.json`.
pub fn synth_turntable(dir: &Path, size: &str) -> (Vec<PathBuf>, PathBuf) {
    ok(&[
        "synth",
        "turntable",
        "--preset",
        "turntable-6",
        "--out",
        s(dir),
        "--size",
        size,
    ]);
    let views = (0..6).map(|i| dir.join(format!("view_{i:02}"))).collect();
    (views, dir.join("turntable.json"))
}

/// A path as an argument (the tests' temporary paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

pub fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "genscan {args:?} failed ({:?}):\nstdout:\n{}\nstderr:\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Asserts a failed run with exit code 2, a single-line error on stderr, no
/// panic; returns stderr.
pub fn fails(args: &[&str]) -> String {
    let out = run(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(2),
        "genscan {args:?}: expected exit 2, stderr:\n{stderr}"
    );
    assert!(
        !stderr.contains("panicked"),
        "genscan {args:?} panicked:\n{stderr}"
    );
    stderr
}

/// A folder of the shared real data (`../shared/data` from the project
/// root). Tests that call it carry
/// `#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]`: the
/// build script sets `shared_data` only when the folder is there, so without
/// it they show as ignored rather than passing silently.
pub fn shared_data(sub: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(sub);
    assert!(p.exists(), "{} is absent", p.display());
    p
}
