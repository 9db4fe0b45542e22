//! genscan's files and other tools' files through the commands that take
//! them: a turntable file as the poses of `scan` and `merge`, calibration
//! files of other tools converted in their own key style.

use std::path::{Path, PathBuf};

use crate::util::{fails, ok, s, synth_turntable};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("calibration/tests/fixtures/tools")
        .join(name)
}

#[test]
fn calib_convert_writes_each_tools_key_names() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("rig.calib.json");
    ok(&["calib", "convert", s(&fixture("procam.yaml")), s(&json)]);
    for (style, keys) in [
        ("scan3d", ["cam_K:", "proj_kc:", "\nR:"]),
        ("kamino410", ["cam_int:", "roration:", "img_shape:"]),
        ("opencv-stereo", ["M1:", "D2:", "\nT:"]),
    ] {
        let out = dir.path().join(format!("{style}.yml"));
        ok(&["calib", "convert", s(&json), s(&out), "--keys", style]);
        let text = std::fs::read_to_string(&out).unwrap();
        for k in keys {
            assert!(text.contains(k), "{style}: no {k}\n{text}");
        }
        // Back without size options: the export carries its sizes.
        ok(&["calib", "show", s(&out)]);
    }
    let m = dir.path().join("Calib_Results_stereo.m");
    ok(&["calib", "convert", s(&json), s(&m)]);
    let shown = ok(&["calib", "show", s(&m)]);
    assert!(shown.contains("projector: 1280 × 800"), "{shown}");
    let e = fails(&[
        "calib",
        "convert",
        s(&json),
        s(&dir.path().join("x.yml")),
        "--keys",
        "nope",
    ]);
    assert!(
        e.contains("unknown key style `nope`") && e.contains("scan3d"),
        "{e}"
    );
    let e = fails(&[
        "calib",
        "convert",
        s(&m),
        s(&dir.path().join("x.json")),
        "--keys",
        "scan3d",
    ]);
    assert!(e.contains("the output must be .yml"), "{e}");
}

/// `genscan synth turntable` writes `turntable.json`; `scan --poses` and
/// `merge --poses` take it, and a mismatch is reported before decoding.
#[test]
fn turntable_file_is_a_poses_file_for_scan_and_merge() {
    let dir = tempfile::tempdir().unwrap();
    let (views, tt) = synth_turntable(&dir.path().join("syn"), "96x72");
    let calib = views[0].join("rig.calib.json");
    let scan = |caps: &[&PathBuf]| {
        let mut a = vec!["scan".to_string()];
        a.extend(caps.iter().map(|p| s(p).to_string()));
        for x in [
            "--calib",
            s(&calib),
            "--hierarchy",
            "superquadric",
            "--poses",
            s(&tt),
            "-o",
        ] {
            a.push(x.into());
        }
        a.push(s(&dir.path().join("out")).into());
        a
    };
    let five: Vec<&PathBuf> = views.iter().take(5).collect();
    let a = scan(&five);
    let e = fails(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(e.contains("lists 6 poses for 5 captures"), "{e}");
    let mut swapped: Vec<&PathBuf> = views.iter().collect();
    swapped.swap(0, 1);
    let a = scan(&swapped);
    let e = fails(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(e.contains("view_00") && e.contains("same order"), "{e}");
    assert!(!dir.path().join("out").exists());

    // Merge: each view's range image, in the file's order.
    let mut ranges = Vec::new();
    for (i, v) in views.iter().enumerate() {
        let r = dir.path().join(format!("range-{i}.exr"));
        ok(&["triangulate", s(v), "--calib", s(&calib), "-o", s(&r)]);
        ranges.push(r);
    }
    let merged = dir.path().join("merged.ply");
    let mut a = vec!["merge"];
    a.extend(ranges.iter().map(|p| s(p)));
    a.extend(["--poses", s(&tt), "-o", s(&merged)]);
    let out = ok(&a);
    assert!(out.contains("merged 6 scans"), "{out}");
    let e = fails(&["merge", s(&ranges[0]), "--poses", s(&tt), "-o", s(&merged)]);
    assert!(
        e.contains("lists 6 views") && e.contains("give their 6 scans"),
        "{e}"
    );
}
