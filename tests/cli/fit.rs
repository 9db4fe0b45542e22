//! `genscan fit`, `genscan hierarchies`, `genscan model show`.

use crate::util::{fails, ok};

fn write_ascii_ply(path: &std::path::Path, pts: &[[f64; 3]]) {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
        pts.len()
    );
    for p in pts {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn fit_writes_a_model_that_reloads_to_the_same_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let truth = genscan_fit::truth::banana();
    let ply = dir.path().join("banana.ply");
    write_ascii_ply(&ply, &genscan_fit::metrics::sample_random(&truth, 3000, 1));
    let model = dir.path().join("banana.model.json");
    let mesh = dir.path().join("banana.obj");
    let out = ok(&[
        "fit",
        ply.to_str().unwrap(),
        "--hierarchy",
        "banana",
        "-o",
        model.to_str().unwrap(),
        "--mesh",
        mesh.to_str().unwrap(),
    ]);
    assert!(out.contains("recognition tree"), "{out}");
    let f = genscan_fit::file::ModelFile::read(&model).unwrap();
    assert_eq!(f.format, "genscan-model");
    assert!(!f.tree.is_empty() && f.stats.is_some());
    let err = genscan_fit::metrics::error_percent(&truth, &f.model);
    assert!(err < 1.0, "error {err} %");
    // The OBJ is the model file's own tessellation.
    let obj = std::fs::read_to_string(&mesh).unwrap();
    assert_eq!(obj, f.model.tessellate(64, 64).to_obj());
    let shown = ok(&["model", "show", model.to_str().unwrap()]);
    assert!(
        shown.contains("cross_section") && shown.contains("control points"),
        "{shown}"
    );
}

#[test]
fn hierarchies_are_listed() {
    let out = ok(&["hierarchies"]);
    assert!(out.lines().any(|l| l.starts_with("spoon")), "{out}");
    assert!(out.lines().any(|l| l.starts_with("banana")), "{out}");
}

#[test]
fn fit_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let ply = dir.path().join("one.ply");
    write_ascii_ply(&ply, &[[1.0, 2.0, 3.0]]);
    let model = dir.path().join("m.model.json");
    let e = fails(&[
        "fit",
        ply.to_str().unwrap(),
        "--hierarchy",
        "banana",
        "-o",
        model.to_str().unwrap(),
    ]);
    assert!(e.contains("1 points"), "{e}");
    let e = fails(&[
        "fit",
        ply.to_str().unwrap(),
        "--hierarchy",
        "teapot",
        "-o",
        model.to_str().unwrap(),
    ]);
    assert!(e.contains("spoon, banana"), "{e}");
    assert!(!model.exists());
    let newer = dir.path().join("new.model.json");
    let f = genscan_fit::file::ModelFile::from_model(genscan_fit::truth::spoon(), None);
    std::fs::write(
        &newer,
        f.to_json().replacen("\"version\": 1", "\"version\": 99", 1),
    )
    .unwrap();
    let e = fails(&["model", "show", newer.to_str().unwrap()]);
    assert!(e.contains("newer") && e.contains("new.model.json"), "{e}");
}
