//! What every command does with its outputs and arguments: all outputs
//! checked before the work and committed together, never one over an input,
//! the format the extension names, one-line errors, bounded size options,
//! and the same bytes whatever the run or thread count.

use std::path::{Path, PathBuf};

use crate::util::{fails, genscan, ok, run};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A small synthetic Gray-code capture in `dir/cap` (64 × 48 pixels).
fn small_capture(dir: &Path) -> PathBuf {
    crate::util::sphere_on_desk(dir, "64x48")
}

/// Asserts a refusal that came before any decoding (nothing on stdout) and
/// returns the error line.
fn refused_up_front(args: &[&str]) -> String {
    let out = run(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(
        out.stdout.is_empty(),
        "{args:?}: worked before refusing:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    stderr
}

#[test]
fn a_refused_side_output_leaves_every_output_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cap = small_capture(d);
    let calib = cap.join("rig.calib.json");
    let old = d.join("old.exr");
    std::fs::write(&old, "earlier result").unwrap();
    std::fs::create_dir(d.join("a-folder.ply")).unwrap();
    for ply in [d.join("missing/cloud.ply"), d.join("a-folder.ply")] {
        let e = refused_up_front(&[
            "triangulate",
            s(&cap),
            "--calib",
            s(&calib),
            "-o",
            s(&old),
            "--ply",
            s(&ply),
        ]);
        assert!(e.contains(s(&ply)) && e.contains("--ply"), "{e}");
    }
    // decode graycode: the PNG beside the EXR cannot be written.
    let codes = d.join("codes.exr");
    std::fs::write(&codes, "earlier codes").unwrap();
    std::fs::create_dir(d.join("codes.col.png")).unwrap();
    let e = refused_up_front(&["decode", "graycode", s(&cap), "-o", s(&codes)]);
    assert!(e.contains("codes.col.png"), "{e}");
    // The successful run writes both; the earlier files stay until then.
    let cloud = d.join("cloud.ply");
    ok(&[
        "triangulate",
        s(&cap),
        "--calib",
        s(&calib),
        "-o",
        s(&old),
        "--ply",
        s(&cloud),
    ]);
    assert!(std::fs::read(&old)
        .unwrap()
        .starts_with(&[0x76, 0x2f, 0x31, 0x01]));
    // fit and merge with a side output that cannot be written.
    let model = d.join("old.model.json");
    std::fs::write(&model, "earlier model").unwrap();
    let e = refused_up_front(&[
        "fit",
        s(&cloud),
        "--hierarchy",
        "banana",
        "-o",
        s(&model),
        "--mesh",
        s(&d.join("m.stl")),
    ]);
    assert!(e.contains("m.stl") && e.contains(".ply, .obj, .glb"), "{e}");
    let merged = d.join("merged.ply");
    std::fs::write(&merged, "earlier cloud").unwrap();
    refused_up_front(&[
        "merge",
        s(&cloud),
        "-o",
        s(&merged),
        "--poses-out",
        s(&d.join("missing/poses.json")),
    ]);
    assert_eq!(std::fs::read_to_string(&codes).unwrap(), "earlier codes");
    assert_eq!(std::fs::read_to_string(&model).unwrap(), "earlier model");
    assert_eq!(std::fs::read_to_string(&merged).unwrap(), "earlier cloud");
    // No temporary file is left behind.
    let names: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!names.iter().any(|n| n.starts_with('.')), "{names:?}");
}

#[test]
fn an_output_that_is_an_input_is_refused_by_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cloud = d.join("in.ply");
    std::fs::write(
        &cloud,
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
         property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n",
    )
    .unwrap();
    let link = d.join("link.ply");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&cloud, &link).unwrap();
    #[cfg(not(unix))]
    let link = cloud.clone();
    let before = std::fs::read(&cloud).unwrap();
    for args in [
        vec!["convert", s(&cloud), s(&cloud)],
        vec!["convert", s(&cloud), s(&link)],
        vec!["merge", s(&cloud), "-o", s(&link)],
        vec![
            "fit",
            s(&cloud),
            "--hierarchy",
            "banana",
            "-o",
            "m.model.json",
            "--mesh",
            s(&cloud),
        ],
    ] {
        let e = refused_up_front(&args);
        assert!(e.contains("is also an input"), "{args:?}: {e}");
    }
    assert_eq!(std::fs::read(&cloud).unwrap(), before);
}

#[test]
fn the_format_written_matches_the_extension() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cap = small_capture(d);
    let calib = cap.join("rig.calib.json");
    let e = refused_up_front(&[
        "triangulate",
        s(&cap),
        "--calib",
        s(&calib),
        "-o",
        s(&d.join("x.ply")),
    ]);
    assert!(e.contains("x.ply") && e.contains(".exr"), "{e}");
    let e = refused_up_front(&["mesh", "r.exr", "-o", s(&d.join("m.stl"))]);
    assert!(e.contains("m.stl") && e.contains(".ply, .obj, .glb"), "{e}");
    let e = refused_up_front(&["convert", "r.exr", s(&d.join("c.stl"))]);
    assert!(e.contains("c.stl") && e.contains(".exr, .ply, .glb"), "{e}");
    assert_eq!(std::fs::read_dir(d).unwrap().count(), 1);
}

#[test]
fn argument_errors_are_one_line_with_the_prefix_and_help_stays_whole() {
    for args in [
        vec!["fit"],
        vec![
            "fit",
            "a.ply",
            "--hierarchy",
            "banana",
            "-o",
            "m.json",
            "--nope",
        ],
        vec!["mesh", "a.exr", "-o", "m.ply", "stray"],
        vec!["fitt"],
        vec!["show", "a.ply", "-o", "a.png", "--size", "12"],
    ] {
        let e = fails(&args);
        assert_eq!(e.lines().count(), 1, "{args:?}: {e}");
        assert!(e.starts_with("genscan: error: "), "{args:?}: {e}");
    }
    let help = genscan().args(["fit", "--help"]).output().unwrap();
    assert!(help.status.success());
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(
        text.lines().count() > 10 && text.contains("Usage:"),
        "{text}"
    );
}

#[test]
fn every_size_option_has_a_stated_maximum() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    for args in [
        vec![
            "synth",
            "graycode",
            "--preset",
            "plane",
            "--size",
            "100000x100000",
            "--out",
            s(&out),
        ],
        vec!["show", "a.ply", "-o", "a.png", "--size", "100000x100000"],
        vec!["patterns", "--projector", "100000x10", "--out", s(&out)],
    ] {
        let e = fails(&args);
        assert!(e.contains("at most 16384"), "{args:?}: {e}");
    }
    for n in ["0", "100000"] {
        let e = fails(&[
            "fit",
            "a.ply",
            "--hierarchy",
            "banana",
            "-o",
            "m.model.json",
            "--mesh-resolution",
            n,
        ]);
        assert!(e.contains("from 4 to 2048"), "{e}");
    }
    assert!(!out.exists());
}

#[test]
fn a_capture_listing_one_file_twice_is_refused_naming_both_frames() {
    let dir = tempfile::tempdir().unwrap();
    let cap = small_capture(dir.path());
    let manifest = cap.join("capture.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    assert!(text.contains("\"graycode_05.png\""));
    std::fs::write(
        &manifest,
        text.replace("\"graycode_05.png\"", "\"graycode_04.png\""),
    )
    .unwrap();
    let e = fails(&[
        "decode",
        "graycode",
        s(&cap),
        "-o",
        s(&dir.path().join("codes.exr")),
    ]);
    assert!(
        e.contains("capture.toml") && e.contains("graycode_04.png") && e.contains("listed twice"),
        "{e}"
    );
}

#[test]
fn outputs_are_byte_identical_across_runs_and_thread_counts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cap = small_capture(d);
    let calib = cap.join("rig.calib.json");
    // A small cloud keeps the three fits quick.
    let pts = genscan_fit::metrics::sample_random(&genscan_fit::truth::banana(), 400, 1);
    let banana = d.join("banana.ply");
    let mut text = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nend_header\n",
        pts.len()
    );
    for p in &pts {
        text += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    std::fs::write(&banana, text).unwrap();
    let mut runs = Vec::new();
    for threads in ["1", "2", "3"] {
        let (exr, ply, model) = (
            d.join(format!("r{threads}.exr")),
            d.join(format!("r{threads}.ply")),
            d.join(format!("m{threads}.model.json")),
        );
        let status = genscan()
            .env("RAYON_NUM_THREADS", threads)
            .args(["triangulate", s(&cap), "--calib", s(&calib), "-o", s(&exr)])
            .args(["--ply", s(&ply)])
            .output()
            .unwrap();
        assert!(status.status.success());
        let status = genscan()
            .env("RAYON_NUM_THREADS", threads)
            .args(["fit", s(&banana), "--hierarchy", "banana", "-o", s(&model)])
            .output()
            .unwrap();
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        runs.push([exr, ply, model].map(|p| std::fs::read(p).unwrap()));
    }
    for (k, r) in runs.iter().enumerate().skip(1) {
        for (i, what) in ["range image", "cloud", "model file"].iter().enumerate() {
            assert!(r[i] == runs[0][i], "the {what} of run {k} differs");
        }
    }
    let model = String::from_utf8_lossy(&runs[0][2]);
    assert!(
        !model.contains("seconds"),
        "wall-clock time in the model file"
    );
}

#[test]
fn calibrate_and_patterns_check_their_outputs_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let calib = d.join("rig.calib.json");
    std::fs::write(&calib, "earlier calibration").unwrap();
    let pencil = d.join("pencil.toml");
    std::fs::write(&pencil, "earlier clicks").unwrap();
    let images: Vec<PathBuf> = (0..3).map(|i| d.join(format!("v{i}.png"))).collect();
    for p in &images {
        std::fs::write(p, "an image").unwrap();
    }
    let board = ["--board", "9x6", "--square", "25"];
    let mut camera = vec!["calibrate", "camera"];
    camera.extend(images.iter().map(|p| s(p)));
    camera.extend(board);
    let over_input = [
        vec![
            "calibrate",
            "lamp",
            "--calib",
            s(&calib),
            "--pencil",
            s(&pencil),
            "-o",
            s(&calib),
        ],
        vec![
            "calibrate",
            "plane",
            "--calib",
            s(&calib),
            "--fiducials",
            s(&pencil),
            "-o",
            s(&calib),
        ],
    ];
    for args in over_input {
        let e = refused_up_front(&args);
        assert!(e.contains("is also an input"), "{args:?}: {e}");
    }
    let mut missing = camera.clone();
    let out = d.join("missing/cam.calib.json");
    missing.extend(["-o", s(&out)]);
    let e = refused_up_front(&missing);
    assert!(e.contains("does not exist"), "{e}");
    let mut bad_kind = camera.clone();
    bad_kind.extend(["-o", s(&images[0])]);
    let e = refused_up_front(&bad_kind);
    assert!(e.contains("unsupported file kind"), "{e}");
    // A preview that would land on a folder is refused before detection.
    let previews = d.join("previews");
    std::fs::create_dir_all(previews.join("view_01.png")).unwrap();
    let mut on_folder = camera.clone();
    let out = d.join("cam.calib.json");
    on_folder.extend(["-o", s(&out), "--preview-dir", s(&previews)]);
    let e = refused_up_front(&on_folder);
    assert!(
        e.contains("view_01.png") && e.contains("is a folder"),
        "{e}"
    );
    assert!(!out.exists());

    // `patterns` writes no pattern when its manifest cannot be written.
    let pat = d.join("patterns");
    std::fs::create_dir_all(pat.join("capture.toml")).unwrap();
    let e = refused_up_front(&["patterns", "--projector", "64x32", "--out", s(&pat)]);
    assert!(e.contains("capture.toml"), "{e}");
    assert_eq!(std::fs::read_dir(&pat).unwrap().count(), 1);
    assert_eq!(
        std::fs::read_to_string(&calib).unwrap(),
        "earlier calibration"
    );
}
