//! `genscan synth`: renders capture folders readable as real ones.

use crate::util::{fails, ok};

#[test]
fn synth_graycode_writes_a_complete_capture_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cap");
    let o = out.to_str().unwrap();
    let stdout = ok(&[
        "synth", "graycode", "--preset", "plane", "--out", o, "--size", "64x48", "--seed", "3",
    ]);
    assert!(stdout.contains("wrote 44 images"), "{stdout}");
    for f in [
        "capture.toml",
        "rig.calib.json",
        "truth.exr",
        "truth.json",
        "graycode_00.png",
        "graycode_43.png",
        "preview/white.png",
        "preview/depth.png",
    ] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    // The manifest reads back through genscan-acquire, the calibration
    // through genscan-calibration.
    let cap = genscan_acquire::Capture::open(&out).unwrap();
    let gc = cap.manifest.graycode.unwrap();
    assert_eq!(gc.projector, [1280, 800]);
    assert_eq!(gc.files.len(), 44);
    let calib = genscan_calibration::file::read_calibration(&out.join("rig.calib.json")).unwrap();
    assert_eq!((calib.camera.width, calib.camera.height), (64, 48));
    assert!(calib.projector.is_some() && calib.plane("desk").is_some());
    // Rendering again into the same folder (an earlier render) is allowed.
    ok(&[
        "synth", "graycode", "--preset", "plane", "--out", o, "--size", "64x48",
    ]);
}

#[test]
fn synth_shadow_and_scene_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    let o = out.to_str().unwrap();
    ok(&[
        "synth",
        "shadow",
        "--preset",
        "two-plane-shadow",
        "--out",
        o,
        "--size",
        "80x60",
        "--save-scene",
    ]);
    let cap = genscan_acquire::Capture::open(&out).unwrap();
    let sh = cap.manifest.shadow.unwrap();
    assert_eq!(sh.files.len(), 120);
    // No regions in the manifest (the scanner chooses them); the
    // truth-placed boxes are in truth.json, for scoring.
    assert!(sh.regions.is_empty());
    let planes: Vec<String> = crate::shadow::truth_boxes(&out)
        .into_iter()
        .map(|r| r.plane)
        .collect();
    assert_eq!(planes, ["wall", "desk"]);
    // The saved scene renders again from a file.
    let out2 = dir.path().join("again");
    let scene = out.join("scene.toml");
    ok(&[
        "synth",
        "shadow",
        "--scene",
        scene.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert_eq!(
        std::fs::read(out.join("000060.png")).unwrap(),
        std::fs::read(out2.join("000060.png")).unwrap()
    );
}

#[test]
fn synth_bad_input_fails_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("x");
    let o = o.to_str().unwrap();
    let e = fails(&["synth", "graycode", "--preset", "nope", "--out", o]);
    assert!(
        e.contains("unknown preset `nope`") && e.contains("sphere-on-desk"),
        "{e}"
    );
    let e = fails(&[
        "synth",
        "graycode",
        "--preset",
        "desk-lamp-shadow",
        "--out",
        o,
    ]);
    assert!(e.contains("plane, sphere-on-desk"), "{e}");
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "format = \"genscan-scene\"\nversion = 1\nwhatever = 2\n",
    )
    .unwrap();
    let e = fails(&[
        "synth",
        "graycode",
        "--scene",
        bad.to_str().unwrap(),
        "--out",
        o,
    ]);
    assert!(e.contains("bad.toml") && e.contains("whatever"), "{e}");
    // A non-empty folder that is not an earlier render is refused.
    let busy = dir.path().join("busy");
    std::fs::create_dir(&busy).unwrap();
    std::fs::write(busy.join("holiday.jpg"), b"x").unwrap();
    let e = fails(&[
        "synth",
        "graycode",
        "--preset",
        "plane",
        "--size",
        "32x24",
        "--out",
        busy.to_str().unwrap(),
    ]);
    assert!(e.contains("not empty"), "{e}");
    assert!(std::fs::read_dir(&busy).unwrap().count() == 1);
}
