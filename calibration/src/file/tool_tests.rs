//! Other tools' calibration files (`bench/calib_tool_fixtures.py`): each
//! imports as the rig it was written from, and exports in its own key style
//! back to the same numbers.

use std::path::{Path, PathBuf};

use super::*;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tools")
}

struct Rig {
    cam_size: (u32, u32),
    proj_size: (u32, u32),
    k_cam: Vec<f64>,
    d_cam: Vec<f64>,
    k_proj: Vec<f64>,
    d_proj: Vec<f64>,
    r: Vec<f64>,
    t: Vec<f64>,
}

fn expected() -> Rig {
    let text = std::fs::read_to_string(dir().join("expected.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let nums = |k: &str| -> Vec<f64> {
        v[k].as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let size = |k: &str| {
        let s = nums(k);
        (s[0] as u32, s[1] as u32)
    };
    Rig {
        cam_size: size("camera_size"),
        proj_size: size("projector_size"),
        k_cam: nums("camera_matrix"),
        d_cam: nums("camera_distortion"),
        k_proj: nums("projector_matrix"),
        d_proj: nums("projector_distortion"),
        r: nums("rotation"),
        t: nums("translation"),
    }
}

fn k_of(c: &crate::Camera) -> Vec<f64> {
    vec![c.fx, c.skew, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0]
}

fn close(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (x, y) in a.iter().zip(b) {
        assert!(
            (x - y).abs() <= tol * y.abs().max(1.0),
            "{what}: {x:e} vs {y:e}"
        );
    }
}

fn check_rig(name: &str, c: &Calibration, want: &Rig, projector: bool, tol: f64) {
    assert_eq!((c.camera.width, c.camera.height), want.cam_size, "{name}");
    close(&format!("{name} K"), &k_of(&c.camera), &want.k_cam, tol);
    close(
        &format!("{name} D"),
        &c.camera.distortion.as_array(),
        &want.d_cam,
        tol,
    );
    match (&c.projector, projector) {
        (Some(p), true) => {
            assert_eq!(
                (p.intrinsics.width, p.intrinsics.height),
                want.proj_size,
                "{name}"
            );
            close(
                &format!("{name} proj K"),
                &k_of(&p.intrinsics),
                &want.k_proj,
                tol,
            );
            close(
                &format!("{name} proj D"),
                &p.intrinsics.distortion.as_array(),
                &want.d_proj,
                tol,
            );
            let r: Vec<f64> = (0..9).map(|i| p.pose.rotation[(i / 3, i % 3)]).collect();
            close(&format!("{name} R"), &r, &want.r, tol);
            close(
                &format!("{name} T"),
                p.pose.translation.as_slice(),
                &want.t,
                tol,
            );
        }
        (None, false) => {}
        (p, _) => panic!("{name}: projector {:?}", p.is_some()),
    }
}

/// (file, style, has a projector, sizes to pass, tolerance).
fn cases(w: &Rig) -> Vec<(&'static str, &'static str, bool, ImportOptions, f64)> {
    let none = ImportOptions::default();
    let both = ImportOptions {
        image_size: Some(w.cam_size),
        projector_size: Some(w.proj_size),
    };
    let proj = ImportOptions {
        image_size: None,
        projector_size: Some(w.proj_size),
    };
    vec![
        ("opencv_calibration.yml", "opencv", false, none, 0.0),
        ("opencv_tutorial.xml", "opencv", false, none, 0.0),
        ("opencv_stereo.yml", "opencv-stereo", true, both, 0.0),
        ("scan3d_calibration.yml", "scan3d", true, both, 0.0),
        ("procam.yaml", "procam", true, none, 0.0),
        (
            "kamino410_calibration_result.xml",
            "kamino410",
            true,
            proj,
            0.0,
        ),
        // 15 decimals, and R from the Rodrigues vector.
        ("Calib_Results.m", "", false, none, 1e-14),
        ("Calib_Results_stereo.m", "", true, proj, 1e-12),
    ]
}

#[test]
fn every_tool_file_imports_as_its_rig() {
    let w = expected();
    for (file, _, projector, opts, tol) in cases(&w) {
        let c = read_calibration_with(&dir().join(file), &opts)
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        check_rig(file, &c, &w, projector, tol);
    }
}

#[test]
fn every_tool_file_round_trips_through_json_and_its_own_style() {
    let w = expected();
    let tmp = tempfile::tempdir().unwrap();
    for (file, style, projector, opts, tol) in cases(&w) {
        let c = read_calibration_with(&dir().join(file), &opts).unwrap();
        let json = tmp.path().join("rig.calib.json");
        write_calibration(&json, &c).unwrap();
        let c = read_calibration(&json).unwrap();
        let (out, style) = match KeyStyle::by_name(style) {
            Some(s) => (tmp.path().join(format!("back-{file}.yml")), Some(s)),
            None => (tmp.path().join(file), None),
        };
        write_calibration_styled(&out, &c, style).unwrap();
        // Back without any size options: every export carries its sizes.
        let back = read_calibration(&out).unwrap_or_else(|e| panic!("{file}: {e}"));
        check_rig(file, &back, &w, projector, tol);
        if let Some(s) = style {
            let text = std::fs::read_to_string(&out).unwrap();
            for f in [keys::Field::CameraMatrix, keys::Field::CameraDistortion] {
                let k = s.key(f).unwrap();
                assert!(
                    text.contains(&format!("\n{k}: !!opencv-matrix")),
                    "{file}: no {k}\n{text}"
                );
            }
        }
    }
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
fn real_bouguet_file_imports() {
    let p = crate::shared_data("shadow-two-plane-lowres/calib/Calib_Results.m");
    let c = read_calibration(&p).unwrap();
    assert_eq!((c.camera.width, c.camera.height), (512, 384));
    // As Matlab would read the file's text.
    assert_eq!(c.camera.fx, "1029.088963049301100".parse::<f64>().unwrap());
    assert_eq!(c.camera.cy, "204.931308136716550".parse::<f64>().unwrap());
    assert_eq!(c.camera.distortion.p2, 0.004877209469556);
    // The ten board poses, the first as the file states it.
    assert_eq!(c.views.len(), 10);
    assert_eq!(c.views[0].name, "Image_1");
    let om = nalgebra::Rotation3::from_matrix_unchecked(c.views[0].pose.rotation).scaled_axis();
    close(
        "omc_1",
        om.as_slice(),
        &[2.036578e+000, 3.580816e-003, -5.042894e-003],
        1e-12,
    );
    close(
        "Tc_1",
        c.views[0].pose.translation.as_slice(),
        &[-1.492369e+002, 1.808440e+002, 1.603248e+003],
        1e-9,
    );
    assert!(c.views.iter().all(|v| v.rms.is_none()));
    // Out as the toolbox's script and back: the same poses.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("Calib_Results.m");
    write_calibration(&out, &c).unwrap();
    let back = read_calibration(&out).unwrap();
    assert_eq!(back.views.len(), 10);
    for (a, b) in c.views.iter().zip(&back.views) {
        assert_eq!(a.name, b.name);
        assert!((a.pose.rotation - b.pose.rotation).abs().max() < 1e-12);
        assert!((a.pose.translation - b.pose.translation).abs().max() < 1e-9);
    }
}

#[test]
fn bouguet_inactive_views_are_skipped() {
    let c = parse_calibration(
        "fc = [ 100 ; 100 ];\ncc = [ 2 ; 2 ];\nnx = 4;\nny = 4;\nn_ima = 3;\n\
         omc_1 = [ 0.1 ; 0 ; 0 ];\nTc_1 = [ 1 ; 2 ; 300 ];\n\
         omc_2 = [ NaN ; NaN ; NaN ];\nTc_2 = [ NaN ; NaN ; NaN ];\n\
         omc_3 = [ 0 ; 0.2 ; 0 ];\nTc_3 = [ 3 ; 2 ; 310 ];\n",
        FileKind::Bouguet,
        Path::new("x.m"),
        &ImportOptions::default(),
    )
    .unwrap();
    let names: Vec<&str> = c.views.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["Image_1", "Image_3"]);
    assert_eq!(c.views[1].pose.translation.z, 310.0);
}

#[test]
fn bouguet_errors_name_the_variable() {
    let e = parse_calibration(
        "fc = [ 1 ; 2 ; 3 ];\ncc = [ 1 ; 1 ];\nnx = 4;\nny = 4;\n",
        FileKind::Bouguet,
        Path::new("x.m"),
        &ImportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("x.m") && e.contains("fc") && e.contains("expected 2 numbers, found 3"),
        "{e}"
    );
    let e = parse_calibration(
        "fc = [ 1 ; 2 ];\n",
        FileKind::Bouguet,
        Path::new("x.m"),
        &ImportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--image-size"), "{e}");
}
