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

/// Writes `points` to `dir/NAME.ply`, runs `genscan fit` on it with
/// `--hierarchy hierarchy` and the `extra` flags, writing
/// `dir/NAME.model.json`; returns stdout and the model file read back.
fn fit_cloud(
    dir: &std::path::Path,
    name: &str,
    points: &[[f64; 3]],
    hierarchy: &str,
    extra: &[&str],
) -> (String, genscan_fit::file::ModelFile) {
    let ply = dir.join(format!("{name}.ply"));
    write_ascii_ply(&ply, points);
    let model = dir.join(format!("{name}.model.json"));
    let mut args = vec![
        "fit",
        ply.to_str().unwrap(),
        "--hierarchy",
        hierarchy,
        "-o",
        model.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = ok(&args);
    assert!(out.contains("recognition tree"), "{out}");
    (out, genscan_fit::file::ModelFile::read(&model).unwrap())
}

#[test]
fn fit_writes_a_model_that_reloads_to_the_same_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let truth = genscan_fit::truth::banana();
    let pts = genscan_fit::metrics::sample_random(&truth, 3000, 1);
    let mesh = dir.path().join("banana.obj");
    let (_, f) = fit_cloud(
        dir.path(),
        "banana",
        &pts,
        "banana",
        &["--mesh", mesh.to_str().unwrap()],
    );
    let model = dir.path().join("banana.model.json");
    assert_eq!(f.format, "genscan-model");
    assert!(!f.tree.is_empty() && f.stats.is_some());
    let err = genscan_fit::metrics::error_percent(&truth, &f.model);
    assert!(err < 1.0, "error {err} %");
    // The OBJ is the model file's own tessellation (comments aside).
    let obj = std::fs::read_to_string(&mesh).unwrap();
    let body = |s: &str| -> Vec<String> {
        s.lines()
            .filter(|l| !l.starts_with('#'))
            .map(String::from)
            .collect()
    };
    assert_eq!(body(&obj), body(&f.model.tessellate(64, 64).to_obj()));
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
    // The fitter's complaint names the cloud it is about.
    assert!(e.contains("1 points") && e.contains("one.ply"), "{e}");
    let labels = dir.path().join("labels.txt");
    std::fs::write(&labels, "body\nhandle\n").unwrap();
    let twelve = dir.path().join("twelve.ply");
    let pts: Vec<[f64; 3]> = (0..12).map(|i| [i as f64, (i * i) as f64, 1.0]).collect();
    write_ascii_ply(&twelve, &pts);
    let e = fails(&[
        "fit",
        twelve.to_str().unwrap(),
        "--hierarchy",
        "cup",
        "--segmentation",
        labels.to_str().unwrap(),
        "-o",
        model.to_str().unwrap(),
    ]);
    assert!(
        e.contains("labels.txt") && e.contains("2 labels") && e.contains("12 points"),
        "{e}"
    );
    for (flag, value) in [
        ("--q", "-1"),
        ("--global-level-weight", "0"),
        ("--global-level-weight", "2"),
    ] {
        let e = fails(&[
            "fit",
            ply.to_str().unwrap(),
            "--hierarchy",
            "superquadric",
            "-o",
            model.to_str().unwrap(),
            &format!("{flag}={value}"),
        ]);
        assert!(e.contains(flag) && e.contains(value), "{flag} {value}: {e}");
    }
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

#[test]
fn fit_with_a_hierarchy_file_recovers_the_cup_handle() {
    let dir = tempfile::tempdir().unwrap();
    let truth = genscan_fit::truth::cup_handle();
    // The shipped file, copied: loaded as a file, not by name.
    let file = dir.path().join("my_handle.toml");
    std::fs::write(
        &file,
        genscan_fit::hierarchy_file::BUILTIN_FILES
            .iter()
            .find(|(f, _)| *f == "cup_handle.toml")
            .unwrap()
            .1,
    )
    .unwrap();
    let pts = genscan_fit::metrics::sample_random(&truth, 8000, 1);
    let (_, f) = fit_cloud(dir.path(), "handle", &pts, file.to_str().unwrap(), &[]);
    let (ply, model) = (
        dir.path().join("handle.ply"),
        dir.path().join("handle.model.json"),
    );
    assert_eq!(f.hierarchy, "cup_handle");
    let err = genscan_fit::metrics::error_percent(&truth, &f.model);
    eprintln!("cup handle through the CLI: {err:.3} %");
    assert!(err <= 0.5, "error {err} %");
    // A broken file: the error names the file, line and key.
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        std::fs::read_to_string(&file)
            .unwrap()
            .replace("section.rectangle", "section.hexagon"),
    )
    .unwrap();
    let e = fails(&[
        "fit",
        ply.to_str().unwrap(),
        "--hierarchy",
        bad.to_str().unwrap(),
        "-o",
        model.to_str().unwrap(),
    ]);
    assert!(e.contains("bad.toml:") && e.contains("hexagon"), "{e}");
    let listed = ok(&["hierarchies"]);
    for name in ["ladle", "cup_handle", "spoon"] {
        assert!(listed.lines().any(|l| l.starts_with(name)), "{listed}");
    }
    assert!(listed.contains("(file ladle.toml)"), "{listed}");
}

#[test]
fn fit_recovers_a_deformed_superquadric() {
    let dir = tempfile::tempdir().unwrap();
    let truth = genscan_fit::truth::superquadric();
    let pts = genscan_fit::metrics::sample_random(&truth, 3000, 2);
    let (out, f) = fit_cloud(dir.path(), "sq", &pts, "superquadric", &[]);
    assert_eq!(f.hierarchy, "superquadric");
    // Freeing the taper or a bend is charged a quarter of a curve's Q, and
    // the tree says so.
    assert!(
        out.contains("taper (global)") && out.contains("N=0.25"),
        "{out}"
    );
    assert!(f.tree.iter().any(|n| n.complexity == 0.25), "{:?}", f.tree);
    // Chamfer distance over the truth's mean semi-axis (40 mm × 2/3).
    let ratio = genscan_fit::metrics::chamfer(&truth, &f.model, 48) / (40.0 * 2.0 / 3.0);
    eprintln!("superquadric through the CLI: Chamfer / mean semi-axis {ratio:.4}");
    assert!(ratio < 0.05, "Chamfer ratio {ratio}");
}

#[test]
fn fit_a_composite_cup_with_a_segmentation_and_by_the_initial_guess() {
    let dir = tempfile::tempdir().unwrap();
    let truth = genscan_fit::truth::cup();
    let mut pts = genscan_fit::metrics::sample_random(&truth.parts[0].1, 6000, 2);
    let n_body = pts.len();
    pts.extend(genscan_fit::metrics::sample_random(
        &truth.parts[1].1,
        4000,
        3,
    ));
    let ply = dir.path().join("cup.ply");
    write_ascii_ply(&ply, &pts);
    let seg = dir.path().join("cup.labels");
    let labels: String = (0..pts.len())
        .map(|i| if i < n_body { "body\n" } else { "handle\n" })
        .collect();
    std::fs::write(&seg, labels).unwrap();
    let model = dir.path().join("cup.model.json");
    let mesh = dir.path().join("cup.obj");
    let out = ok(&[
        "fit",
        ply.to_str().unwrap(),
        "--hierarchy",
        "cup",
        "--segmentation",
        seg.to_str().unwrap(),
        "-o",
        model.to_str().unwrap(),
        "--mesh",
        mesh.to_str().unwrap(),
    ]);
    assert!(out.contains("part handle"), "{out}");
    let f = genscan_fit::composite::CompositeModelFile::read(&model).unwrap();
    let e = genscan_fit::composite::part_errors_percent(&truth, &f.model());
    eprintln!(
        "cup through the CLI: body {:.3} %, handle {:.3} %",
        e[0], e[1]
    );
    assert!(e[0] <= 0.5 && e[1] <= 0.5, "{e:?}");
    assert!(mesh.exists());
    let shown = ok(&["model", "show", model.to_str().unwrap()]);
    assert!(shown.contains("composite cup"), "{shown}");
    // Without a segmentation: the split by the initial guess.
    let guessed = dir.path().join("guess.model.json");
    ok(&[
        "fit",
        ply.to_str().unwrap(),
        "--hierarchy",
        "cup",
        "-o",
        guessed.to_str().unwrap(),
    ]);
    let f = genscan_fit::composite::CompositeModelFile::read(&guessed).unwrap();
    let e = genscan_fit::composite::part_errors_percent(&truth, &f.model());
    eprintln!(
        "cup through the CLI, split by the initial guess: body {:.3} %, handle {:.3} %",
        e[0], e[1]
    );
    assert!(e[0] <= 0.5 && e[1] <= 0.5, "{e:?}");
    // A label that names no part.
    std::fs::write(&seg, "body\nspout\n").unwrap();
    let e = fails(&[
        "fit",
        ply.to_str().unwrap(),
        "--hierarchy",
        "cup",
        "--segmentation",
        seg.to_str().unwrap(),
        "-o",
        model.to_str().unwrap(),
    ]);
    assert!(e.contains("cup.labels") && e.contains("spout"), "{e}");
}

#[test]
fn fit_takes_search_robust_visibility_and_cost_options() {
    let dir = tempfile::tempdir().unwrap();
    let truth = genscan_fit::truth::banana();
    let pts = genscan_fit::metrics::sample_random(&truth, 2000, 2);
    let options = [
        "--search",
        "beam:2",
        "--robust-loss",
        "trim:0.05",
        // The cloud covers the banana all round: sensors on four sides.
        "--sensor",
        "0,0,500",
        "--sensor",
        "0,0,-500",
        "--sensor",
        "0,500,0",
        "--sensor",
        "0,-500,0",
        "--visibility",
        "on",
        "--cost",
        "floor",
    ];
    let (_, f) = fit_cloud(dir.path(), "banana", &pts, "banana", &options);
    let (ply, model) = (
        dir.path().join("banana.ply"),
        dir.path().join("banana.model.json"),
    );
    let err = genscan_fit::metrics::error_percent(&truth, &f.model);
    // 2 000 points: beam search with the floor-corrected cost settles for
    // scale + cross-section here (a lower C than greedy's three curves).
    assert!(err < 5.0, "error {err} %");
    for (flag, bad, says) in [
        ("--search", "beam:0", "beam:K"),
        ("--robust-loss", "huber:-1", "huber"),
        ("--sensor", "1,2", "x,y,z"),
        ("--light", "1,2", "x,y,z"),
        ("--light", "0,0,500", "each light belongs to the --sensor"),
        ("--visibility", "maybe", "maybe"),
    ] {
        let e = fails(&[
            "fit",
            ply.to_str().unwrap(),
            "--hierarchy",
            "banana",
            "-o",
            model.to_str().unwrap(),
            flag,
            bad,
        ]);
        assert!(e.contains(says), "{flag} {bad}: {e}");
    }
}

/// Fits `points` with `genscan fit --hierarchy name` and returns the model
/// file's error against `truth` (% of its major axis, metrics::error_percent).
fn fit_error_through_the_cli(
    name: &str,
    truth: &genscan_fit::GenerativeModel,
    points: &[[f64; 3]],
) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let (_, f) = fit_cloud(dir.path(), name, points, name, &[]);
    assert_eq!(f.hierarchy, name);
    let err = genscan_fit::metrics::error_percent(truth, &f.model);
    let mut node = f.model.node_names();
    node.sort();
    eprintln!("{name} through the CLI: node {node:?}, error {err:.3} %");
    err
}

#[test]
fn fit_recovers_the_ladle_through_the_cli() {
    let truth = genscan_fit::truth::ladle();
    let pts = genscan_fit::metrics::sample_random(&truth, 8000, 5);
    let err = fit_error_through_the_cli("ladle", &truth, &pts);
    assert!(err <= 0.5, "ladle error {err:.3} %");
}

#[test]
fn fit_recovers_the_blend_through_the_cli() {
    let truth = genscan_fit::truth::blend();
    let pts = genscan_fit::metrics::sample_random(&truth, 4000, 5);
    let err = fit_error_through_the_cli("blend", &truth, &pts);
    assert!(err <= 0.5, "blend error {err:.3} %");
}

/// The side lengths of the box around a model's surface.
fn model_extent(f: &genscan_fit::file::ModelFile) -> [f64; 3] {
    let mesh = f.model.tessellate(24, 24);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in &mesh.vertices {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]]
}

#[test]
fn fit_on_a_range_image_removes_the_desk_and_fits_what_stands_on_it() {
    use crate::util::s;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cap = crate::util::sphere_on_desk(d, "160x120");
    let range = d.join("range.exr");
    let calib = cap.join("rig.calib.json");
    ok(&[
        "triangulate",
        s(&cap),
        "--calib",
        s(&calib),
        "-o",
        s(&range),
    ]);
    let model = d.join("sphere.model.json");
    let out = ok(&[
        "fit",
        s(&range),
        "--hierarchy",
        "superquadric",
        "-o",
        s(&model),
    ]);
    assert!(out.contains("removed plane of"), "{out}");
    // The sphere is 120 mm across and seen from above; the desk spans
    // the whole view (several hundred mm).
    let f = genscan_fit::file::ModelFile::read(&model).unwrap();
    let extent = model_extent(&f);
    assert!(
        extent.iter().all(|&e| (60.0..180.0).contains(&e)),
        "{extent:?}\n{out}"
    );

    // The same points as a cloud, whose viewpoint fit cannot know: a
    // warning by default, the desk taken away when asked.
    let cloud = d.join("range.ply");
    ok(&["convert", s(&range), s(&cloud)]);
    let few = ["--max-fit-points", "300", "-o", s(&model)];
    let mut args = vec!["fit", s(&cloud), "--hierarchy", "superquadric"];
    args.extend(few);
    let o = crate::util::run(&args);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning:") && stderr.contains("--support remove"),
        "{stderr}"
    );
    args.extend(["--support", "remove"]);
    let out = ok(&args);
    assert!(out.contains("removed plane of"), "{out}");
    let f = genscan_fit::file::ModelFile::read(&model).unwrap();
    let extent = model_extent(&f);
    assert!(extent.iter().all(|&e| e < 180.0), "{extent:?}\n{out}");
}

#[test]
fn a_large_cloud_is_subsampled_and_fits_as_with_the_option_given() {
    let dir = tempfile::tempdir().unwrap();
    // 250,000 points on an ellipsoid (a Fibonacci lattice).
    let n = 250_000;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let pts: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let (r, t) = ((1.0 - z * z).sqrt(), golden * i as f64);
            [
                50.0 * r * t.cos() + 10.0,
                30.0 * r * t.sin(),
                40.0 * z + 300.0,
            ]
        })
        .collect();
    let (out, by_default) = fit_cloud(dir.path(), "big", &pts, "superquadric", &[]);
    assert!(out.contains("of 250000 points"), "{out}");
    let (_, explicit) = fit_cloud(
        dir.path(),
        "big",
        &pts,
        "superquadric",
        &["--max-fit-points", "20000"],
    );
    assert_eq!(by_default.to_json(), explicit.to_json());
    let extent = model_extent(&by_default);
    for (e, truth) in extent.iter().zip([100.0, 60.0, 80.0]) {
        assert!((e - truth).abs() < 0.02 * truth, "{extent:?}");
    }
}
