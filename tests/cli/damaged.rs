//! The damaged-input corpus (`tests/damaged/`, one folder per format):
//! every file, through every command that reads its format, must end with
//! exit status 2 and exactly one line `genscan: error: …` naming the file,
//! within a time and memory bound, leaving the outputs as they were.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Address space allowed to one run (KiB for `ulimit -v`): an allocation a
/// header asked for fails under it instead of succeeding on a large machine.
const MEMORY_KIB: u64 = 2 * 1024 * 1024;
/// A hang guard, not a speed measurement: a run past it is killed.
const TIME_LIMIT: Duration = Duration::from_secs(120);

fn corpus(kind: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/damaged")
        .join(kind);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{}: empty", dir.display());
    files
}

/// Runs genscan under the memory limit and the hang guard; returns the exit
/// code and stderr.
fn run_bounded(args: &[String]) -> (Option<i32>, String) {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {MEMORY_KIB}; exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_genscan"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("failed to start genscan");
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut stderr = String::new();
            use std::io::Read;
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut stderr)
                .unwrap();
            return (status.code(), stderr);
        }
        if start.elapsed() > TIME_LIMIT {
            let _ = child.kill();
            panic!("genscan {args:?} still running after {TIME_LIMIT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A small valid cloud for the commands whose damaged input is another
/// file (a hierarchy, a poses file).
fn valid_cloud(dir: &Path) -> PathBuf {
    let p = dir.join("cloud.ply");
    let mut s = String::from(
        "ply\nformat ascii 1.0\nelement vertex 200\nproperty float x\nproperty float y\n\
         property float z\nend_header\n",
    );
    for i in 0..200 {
        let (u, v) = (i as f64 * 0.7, i as f64 * 0.31);
        s += &format!("{} {} {}\n", u.cos() * v.sin(), u.sin() * v.sin(), v.cos());
    }
    std::fs::write(&p, s).unwrap();
    p
}

/// Three valid 4 × 4 grey frames and the damaged one, as a capture of a
/// 4-column projector (2 bits, pattern and inverse) without a manifest.
fn capture_with(dir: &Path, damaged: &Path) -> (PathBuf, String) {
    let cap = dir.join("frames");
    std::fs::create_dir(&cap).unwrap();
    for k in 0..3 {
        let img = image::GrayImage::from_fn(4, 4, |x, _| image::Luma([(x * 60 + k * 10) as u8]));
        img.save(cap.join(format!("f{k}.png"))).unwrap();
    }
    let name = format!("f3-{}", damaged.file_name().unwrap().to_string_lossy());
    std::fs::copy(damaged, cap.join(&name)).unwrap();
    (cap, name)
}

/// A command's arguments and the outputs it names.
type Run = (Vec<String>, Vec<PathBuf>);

/// The commands that read `file` of `kind`, with their output paths; and
/// the name the error must carry.
fn commands(kind: &str, file: &Path, dir: &Path) -> (Vec<Run>, String) {
    let f = file.to_string_lossy().into_owned();
    let name = file.file_name().unwrap().to_string_lossy().into_owned();
    let out = |n: &str| dir.join(n);
    let st = |p: &Path| p.to_string_lossy().into_owned();
    let v = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let model = out("out.model.json");
    let (png, ply, exr, glb) = (
        out("out.png"),
        out("out.ply"),
        out("out.exr"),
        out("out.glb"),
    );
    let list = match kind {
        "ply" | "exr" => {
            let mut l = vec![
                (
                    v(&["fit", &f, "--hierarchy", "banana", "-o", &st(&model)]),
                    vec![model.clone()],
                ),
                (v(&["show", &f, "-o", &st(&png)]), vec![png.clone()]),
                (v(&["mesh", &f, "-o", &st(&ply)]), vec![ply.clone()]),
            ];
            if kind == "exr" {
                l.push((v(&["convert", &f, &st(&ply)]), vec![ply.clone()]));
            } else {
                l.push((v(&["convert", &f, &st(&glb)]), vec![glb.clone()]));
                l.push((v(&["merge", &f, "-o", &st(&ply)]), vec![ply.clone()]));
            }
            l
        }
        "calib" => vec![
            (v(&["calib", "show", &f]), vec![]),
            (
                v(&["calib", "convert", &f, &st(&out("out.yml"))]),
                vec![out("out.yml")],
            ),
        ],
        "model" => vec![
            (v(&["model", "show", &f]), vec![]),
            (v(&["show", &f, "-o", &st(&png)]), vec![png.clone()]),
        ],
        "hierarchy" => {
            let cloud = valid_cloud(dir);
            vec![(
                v(&["fit", &st(&cloud), "--hierarchy", &f, "-o", &st(&model)]),
                vec![model.clone()],
            )]
        }
        "poses" => {
            let cloud = valid_cloud(dir);
            vec![(
                v(&["merge", &st(&cloud), "--poses", &f, "-o", &st(&ply)]),
                vec![ply.clone()],
            )]
        }
        "capture" => {
            let cap = dir.join("capture");
            std::fs::create_dir(&cap).unwrap();
            std::fs::copy(file, cap.join("capture.toml")).unwrap();
            let args = v(&["decode", "graycode", &st(&cap), "-o", &st(&exr)]);
            return (vec![(args, vec![exr.clone()])], "capture.toml".into());
        }
        "png" => {
            let (cap, name) = capture_with(dir, file);
            let args = v(&[
                "decode",
                "graycode",
                &st(&cap),
                "--layout",
                "opencv",
                "--projector",
                "4x2",
                "--columns-only",
                "--no-white-black",
                "--no-png",
                "-o",
                &st(&exr),
            ]);
            return (vec![(args, vec![exr.clone()])], name);
        }
        other => panic!("no commands for {other}"),
    };
    (list, name)
}

fn check_kind(kind: &str) {
    let mut failures = Vec::new();
    for file in corpus(kind) {
        let dir = tempfile::tempdir().unwrap();
        let (cmds, name) = commands(kind, &file, dir.path());
        let before = std::fs::read(&file).unwrap();
        for (args, outputs) in cmds {
            for o in &outputs {
                std::fs::write(o, b"earlier result").unwrap();
            }
            let listing = |d: &Path| {
                let mut v: Vec<_> = std::fs::read_dir(d)
                    .unwrap()
                    .map(|e| e.unwrap().file_name())
                    .collect();
                v.sort();
                v
            };
            let files_before = listing(dir.path());
            let (code, stderr) = run_bounded(&args);
            let lines: Vec<&str> = stderr.lines().collect();
            let ok = code == Some(2)
                && lines.len() == 1
                && lines[0].starts_with("genscan: error: ")
                && lines[0].contains(&name)
                && outputs
                    .iter()
                    .all(|o| std::fs::read(o).unwrap() == b"earlier result")
                && listing(dir.path()) == files_before;
            if !ok {
                failures.push(format!("{args:?}\n  exit {code:?}, stderr: {stderr}"));
            }
        }
        assert_eq!(std::fs::read(&file).unwrap(), before, "{}", file.display());
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[cfg(unix)]
#[test]
fn damaged_ply_files_fail_cleanly() {
    check_kind("ply");
}

#[cfg(unix)]
#[test]
fn damaged_exr_files_fail_cleanly() {
    check_kind("exr");
}

#[cfg(unix)]
#[test]
fn damaged_png_frames_fail_cleanly() {
    check_kind("png");
}

#[cfg(unix)]
#[test]
fn damaged_calibration_files_fail_cleanly() {
    check_kind("calib");
}

#[cfg(unix)]
#[test]
fn damaged_capture_manifests_fail_cleanly() {
    check_kind("capture");
}

#[cfg(unix)]
#[test]
fn damaged_hierarchy_files_fail_cleanly() {
    check_kind("hierarchy");
}

#[cfg(unix)]
#[test]
fn damaged_model_files_fail_cleanly() {
    check_kind("model");
}

#[cfg(unix)]
#[test]
fn damaged_poses_files_fail_cleanly() {
    check_kind("poses");
}
