// Numbers are copied digit for digit from OpenCV files on purpose.
#![allow(clippy::excessive_precision)]

use std::path::Path;

use nalgebra::{Matrix3, Point3, Vector3};

use super::*;
use crate::{
    CalibError, Calibration, CalibrationView, Camera, Distortion, DistortionModel, Lamp, Plane,
    Pose, Projector, ReferencePlane,
};

/// A rig with awkward numbers (long mantissas, tiny and negative values,
/// negative zero) so that round trips really test the number formatting.
fn sample() -> Calibration {
    let mut cam = Camera::new(
        1280,
        1024,
        3452.3929068729908,
        3449.924293099375,
        587.1731472728958,
        521.4460256551882,
    )
    .with_distortion(Distortion {
        k1: -0.22226531001384053,
        k2: -0.86613346033377336,
        p1: -7.2783909763891115e-4,
        p2: 1.0e-300,
        k3: 3.1254596570907323,
        ..Default::default()
    });
    cam.skew = -0.0;
    let proj = Camera::new(
        1024,
        768,
        3953.671558667771,
        3893.2555903450616,
        737.1701840754258,
        1357.8282322407788,
    )
    .with_distortion(Distortion {
        k1: -0.017162592057261047,
        k2: 0.1,
        p1: 0.0,
        p2: 2.2250738585072014e-308,
        k3: 1.6984855309227804,
        ..Default::default()
    });
    let pose = Pose::from_axis_angle(
        Vector3::new(0.0787, 0.00034, -0.00897),
        Vector3::new(85.737214348908466, -630.45718819563251, -100.84398390544085),
    );
    let mut c = Calibration::new(cam);
    c.projector = Some(Projector {
        intrinsics: proj,
        pose,
    });
    c.lamp = Some(Lamp {
        position: Point3::new(-310.25, -512.125, 101.0 / 3.0),
        std: Some(Vector3::new(0.5, 0.25, 1.0 / 7.0)),
    });
    c.planes = vec![
        ReferencePlane {
            name: "desk".into(),
            plane: Plane::new(Vector3::new(0.1, -0.9, 0.3), 412.0 / 3.0).unwrap(),
        },
        ReferencePlane {
            name: "back wall".into(),
            plane: Plane::new(Vector3::new(0.0, 0.1, -1.0), -800.5).unwrap(),
        },
    ];
    c.rms = Some(0.85657309970713724);
    c
}

fn bits(v: f64) -> u64 {
    v.to_bits()
}

fn assert_cam_bits(a: &Camera, b: &Camera) {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let fa = [a.fx, a.fy, a.cx, a.cy, a.skew];
    let fb = [b.fx, b.fy, b.cx, b.cy, b.skew];
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(bits(*x), bits(*y), "{x:e} vs {y:e}");
    }
    for (x, y) in a.distortion.as_array().iter().zip(&b.distortion.as_array()) {
        assert_eq!(bits(*x), bits(*y), "{x:e} vs {y:e}");
    }
}

/// Everything an OpenCV file carries, bit for bit (views are not exported).
fn assert_same_bits(a: &Calibration, b: &Calibration) {
    assert_cam_bits(&a.camera, &b.camera);
    assert_eq!(a.unit, b.unit);
    assert_eq!(a.rms.map(bits), b.rms.map(bits));
    let (pa, pb) = (a.projector.unwrap(), b.projector.unwrap());
    assert_cam_bits(&pa.intrinsics, &pb.intrinsics);
    for (x, y) in pa.pose.rotation.iter().zip(pb.pose.rotation.iter()) {
        assert_eq!(bits(*x), bits(*y));
    }
    for (x, y) in pa.pose.translation.iter().zip(pb.pose.translation.iter()) {
        assert_eq!(bits(*x), bits(*y));
    }
    let (la, lb) = (a.lamp.unwrap(), b.lamp.unwrap());
    assert_eq!(la.position.map(bits), lb.position.map(bits));
    assert_eq!(la.std.map(|s| s.map(bits)), lb.std.map(|s| s.map(bits)));
    assert_eq!(a.planes.len(), b.planes.len());
    for (x, y) in a.planes.iter().zip(&b.planes) {
        assert_eq!(x.name, y.name);
        assert_eq!(x.plane.normal.map(bits), y.plane.normal.map(bits));
        assert_eq!(bits(x.plane.offset), bits(y.plane.offset));
    }
}

fn parse(text: &str, name: &str) -> Result<Calibration, CalibError> {
    let p = Path::new(name);
    parse_calibration(
        text,
        FileKind::from_path(p).unwrap(),
        p,
        &ImportOptions::default(),
    )
}

#[test]
fn json_round_trip_is_exact() {
    let mut c = sample();
    c.views.push(CalibrationView {
        name: "view_0.png".into(),
        pose: Pose::from_axis_angle(Vector3::new(0.1, 0.2, 0.3), Vector3::new(1.0, 2.0, 500.0)),
        rms: Some(0.123),
    });
    let text = calibration_to_string(&c, FileKind::Genscan).unwrap();
    assert!(text.contains("\"format\": \"genscan-calibration\""));
    assert!(text.contains("\"version\": 1"));
    assert!(text.contains("\"unit\": \"mm\""));
    let back = parse(&text, "rig.calib.json").unwrap();
    assert_eq!(back, c);
    assert_same_bits(&back, &c);
}

#[test]
fn json_to_yaml_to_json_is_bit_exact() {
    let c = sample();
    let json = calibration_to_string(&c, FileKind::Genscan).unwrap();
    let a = parse(&json, "a.calib.json").unwrap();
    let yaml = calibration_to_string(&a, FileKind::OpenCvYaml).unwrap();
    assert!(yaml.starts_with("%YAML:1.0\n---\n"), "{yaml}");
    assert!(yaml.contains("cam_int: !!opencv-matrix"));
    let b = parse(&yaml, "a.yml").unwrap();
    let json2 = calibration_to_string(&b, FileKind::Genscan).unwrap();
    let c2 = parse(&json2, "b.calib.json").unwrap();
    assert_same_bits(&c2, &c);
    assert_eq!(json, json2);
}

#[test]
fn json_to_xml_to_json_is_bit_exact() {
    let c = sample();
    let xml = calibration_to_string(&c, FileKind::OpenCvXml).unwrap();
    assert!(xml.contains("<proj_int type_id=\"opencv-matrix\">"));
    let b = parse(&xml, "a.xml").unwrap();
    assert_same_bits(&b, &c);
    // and on through YAML
    let yaml = calibration_to_string(&b, FileKind::OpenCvYaml).unwrap();
    assert_same_bits(&parse(&yaml, "a.yaml").unwrap(), &c);
}

#[test]
fn single_camera_round_trip_uses_opencv_names() {
    let mut c = sample();
    c.projector = None;
    c.lamp = None;
    c.planes.clear();
    for kind in [FileKind::OpenCvYaml, FileKind::OpenCvXml] {
        let t = calibration_to_string(&c, kind).unwrap();
        assert!(t.contains("camera_matrix") && t.contains("distortion_coefficients"));
        assert!(t.contains("image_width") && !t.contains("cam_int"));
        let name = if kind == FileKind::OpenCvYaml {
            "c.yml"
        } else {
            "c.xml"
        };
        let b = parse(&t, name).unwrap();
        assert_cam_bits(&b.camera, &c.camera);
        assert!(b.projector.is_none());
    }
}

fn real_xml() -> std::path::PathBuf {
    crate::shared_data("procam-chessboard/calibration_result.xml")
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
fn imports_real_procam_xml() {
    let p = real_xml();
    // The file has the camera shape (img_shape = [h, w]) but no projector size.
    let e = read_calibration(&p).unwrap_err().to_string();
    assert!(
        e.contains("calibration_result.xml") && e.contains("--projector-size"),
        "{e}"
    );
    let opts = ImportOptions {
        image_size: None,
        projector_size: Some((1024, 768)),
    };
    let c = read_calibration_with(&p, &opts).unwrap();
    assert_eq!((c.camera.width, c.camera.height), (1280, 1024));
    assert!((c.camera.fx - 3452.39).abs() < 0.01, "{}", c.camera.fx);
    assert!((c.camera.fy - 3449.92).abs() < 0.01);
    assert!((c.camera.cx - 587.17).abs() < 0.01);
    assert!((c.camera.cy - 521.45).abs() < 0.01);
    assert!((c.camera.distortion.k3 - 3.12546).abs() < 1e-4);
    let pr = c.projector.unwrap();
    assert_eq!((pr.intrinsics.width, pr.intrinsics.height), (1024, 768));
    assert!((pr.intrinsics.fx - 3953.67).abs() < 0.01);
    assert!((pr.intrinsics.cy - 1357.83).abs() < 0.01);
    let t = pr.pose.translation;
    assert!(
        (t - Vector3::new(85.74, -630.46, -100.84)).norm() < 0.01,
        "{t}"
    );
    // `roration` row 0 is (0.99996, 0.0089873, 2.47e-5): row-major read.
    assert!((pr.pose.rotation[(0, 1)] - 8.9872990011441688e-03).abs() < 1e-15);
    assert!((pr.pose.rotation[(1, 0)] + 8.9613393813132575e-03).abs() < 1e-15);
    assert!((c.rms.unwrap() - 0.8566).abs() < 1e-4);
    // The projector centre sits about 645 mm from the camera's.
    let baseline = pr.center_in_camera().coords.norm();
    assert!((baseline - 644.3).abs() < 2.0, "{baseline}");
}

const TUTORIAL_YAML: &str = r#"%YAML:1.0
---
calibration_time: "Sun 13 Dec 2026 10:00:00 UTC"
nr_of_frames: 25
image_Width: 640
image_Height: 480
board_Width: 9
board_Height: 6
square_Size: 50.
# a comment line
FixAspectRatio: 1.
flags: 6158
fisheye_model: 0
Camera_Matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 6.6278599887122368e+02, 0., 3.1950000000000000e+02, 0.,
       6.6278599887122368e+02, 2.3950000000000000e+02, 0., 0., 1. ]
Distortion_Coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -1.8932947734719333e-01, 2.1747761888779223e+00, 0., 0.,
       -7.7378942865021610e+00 ]
Avg_Reprojection_Error: 3.9259109564815206e-01 # trailing comment
Per_View_Reprojection_Errors: !!opencv-matrix
   rows: 2
   cols: 1
   dt: f
   data: [ 3.72e-01, 4.1e-01 ]
Extrinsic_Parameters: !!opencv-matrix
   rows: 1
   cols: 6
   dt: d
   data: [ -7.8e-02, -2.0e-01, 3.1e+00, 2.1e+02, 1.3e+02, 6.5e+02 ]
image_points: !!opencv-nd-matrix
   sizes: [ 2, 1 ]
   dt: "2f"
   data: [ 1., 2., 3., 4. ]
nested:
   a: 1
   b: [ x, "y z" ]
   list:
      - { u: 1, v: 2 }
      - name: "three"
        value: 3
"#;

#[test]
fn reads_tutorial_spellings() {
    let c = parse(TUTORIAL_YAML, "out_camera_data.yml").unwrap();
    assert_eq!((c.camera.width, c.camera.height), (640, 480));
    assert_eq!(c.camera.fx, 6.6278599887122368e+02);
    assert_eq!(c.camera.cy, 2.3950000000000000e+02);
    assert_eq!(c.camera.distortion.k3, -7.7378942865021610e+00);
    assert_eq!(c.rms, Some(3.9259109564815206e-01));
    assert!(c.projector.is_none());
}

#[test]
fn yaml_rodrigues_rotation_and_space_directive() {
    let t = "%YAML 1.0\ncameraMatrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistCoeffs: [0.1, -0.2, 0, 0]\nimage_size: [640, 480]\nproj_int: { rows: 3, cols: 3, dt: d, data: [800, 0, 400, 0, 800, 300, 0, 0, 1] }\nproj_dist: [0, 0, 0, 0, 0]\nproj_size: [800, 600]\nR: [0, 0.1, 0]\nT: [-100, 0, 5]\n";
    // A flow-mapped matrix has no !!opencv-matrix tag; its numbers are still read.
    let r = parse(t, "x.yaml");
    let e = r.unwrap_err().to_string();
    assert!(e.contains("proj_int") && e.contains("map"), "{e}");
    let t = t.replace("proj_int: {", "proj_int: !!opencv-matrix {");
    let c = parse(&t, "x.yaml").unwrap();
    assert_eq!(c.camera.width, 640);
    assert_eq!(c.camera.distortion.k2, -0.2);
    let p = c.projector.unwrap();
    assert_eq!(p.intrinsics.width, 800);
    assert!((p.pose.angle() - 0.1).abs() < 1e-12);
}

#[test]
fn eight_coefficients_with_k4_k6_read_as_rational() {
    let t = "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistortion_coefficients: [0.1, -0.2, 0, 0, 0, 0.01, 0, 0]\nimage_width: 640\nimage_height: 480\n";
    let d = parse(t, "r.yml").unwrap().camera.distortion;
    assert_eq!(d.model, DistortionModel::Rational);
    assert_eq!((d.k1, d.k2, d.k4), (0.1, -0.2, 0.01));
    // A thin-prism term is in no model of ours: refused, not dropped.
    let prism = t.replace(
        "[0.1, -0.2, 0, 0, 0, 0.01, 0, 0]",
        "[0.1, -0.2, 0, 0, 0, 0.01, 0, 0, 0.003, 0, 0, 0]",
    );
    let e = parse(&prism, "r.yml").unwrap_err().to_string();
    assert!(
        e.contains("distortion_coefficients")
            && e.contains("coefficient 9")
            && e.contains("thin-prism"),
        "{e}"
    );
    // A model named against the numbers is refused too.
    let named = format!("{t}distortion_model: plumb_bob\n");
    let e = parse(&named, "r.yml").unwrap_err().to_string();
    assert!(e.contains("rational_polynomial"), "{e}");
}

#[test]
fn fisheye_needs_its_model_named_and_four_coefficients() {
    let t = "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\nD: [0.05, -0.01, 0.002, -0.0004]\ndistortion_model: equidistant\nimage_width: 640\nimage_height: 480\n";
    let d = parse(t, "f.yml").unwrap().camera.distortion;
    assert_eq!(d.model, DistortionModel::Fisheye);
    assert_eq!(d.coefficients(), vec![0.05, -0.01, 0.002, -0.0004]);
    let five = t.replace("-0.0004]", "-0.0004, 0]");
    let e = parse(&five, "f.yml").unwrap_err().to_string();
    assert!(e.contains("4 coefficients"), "{e}");
    let unknown = t.replace("equidistant", "kannala");
    let e = parse(&unknown, "f.yml").unwrap_err().to_string();
    assert!(
        e.contains("distortion_model") && e.contains("kannala"),
        "{e}"
    );
}

/// Every model through every format that can hold it, with OpenCV's
/// vector lengths (8 for rational, 4 for fisheye) in the OpenCV files.
#[test]
fn every_distortion_model_round_trips() {
    for model in [DistortionModel::Rational, DistortionModel::Fisheye] {
        let mut c = sample();
        c.camera.distortion = Distortion::from_coefficients(
            model,
            &[-0.21, 0.07, 0.0013, -0.0009, 0.011, 0.02, -0.003, 0.0004],
        );
        if let Some(p) = c.projector.as_mut() {
            p.intrinsics.distortion = c.camera.distortion;
        }
        for kind in [FileKind::Genscan, FileKind::OpenCvYaml, FileKind::OpenCvXml] {
            let text = calibration_to_string(&c, kind).unwrap();
            if kind != FileKind::Genscan {
                let n = model.coefficient_names().len();
                assert!(
                    text.contains(&format!("cols: {n}"))
                        || text.contains(&format!("<cols>{n}</cols>")),
                    "{text}"
                );
            }
            let back =
                parse_calibration(&text, kind, Path::new("m"), &ImportOptions::default()).unwrap();
            assert_eq!(
                back.camera.distortion, c.camera.distortion,
                "{kind:?} {model:?}"
            );
            assert_eq!(
                back.projector.map(|p| p.intrinsics.distortion),
                c.projector.map(|p| p.intrinsics.distortion),
                "{kind:?}"
            );
        }
        let e = calibration_to_string(&c, FileKind::Bouguet).unwrap_err();
        assert!(e.to_string().contains(model.name()), "{e}");
    }
}

#[test]
fn missing_image_size_names_the_option() {
    let t = "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistortion_coefficients: [0, 0, 0, 0, 0]\n";
    let e = parse(t, "nosize.yml").unwrap_err().to_string();
    assert!(
        e.contains("nosize.yml") && e.contains("--image-size"),
        "{e}"
    );
    let p = Path::new("nosize.yml");
    let opts = ImportOptions {
        image_size: Some((640, 480)),
        projector_size: None,
    };
    let c = parse_calibration(t, FileKind::OpenCvYaml, p, &opts).unwrap();
    assert_eq!((c.camera.width, c.camera.height), (640, 480));
}

// ------------------------------------------------------------ bad input

fn json_sample() -> String {
    calibration_to_string(&sample(), FileKind::Genscan).unwrap()
}

fn yaml_sample() -> String {
    calibration_to_string(&sample(), FileKind::OpenCvYaml).unwrap()
}

fn xml_sample() -> String {
    calibration_to_string(&sample(), FileKind::OpenCvXml).unwrap()
}

fn json_edit(f: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut v: serde_json::Value = serde_json::from_str(&json_sample()).unwrap();
    f(&mut v);
    serde_json::to_string_pretty(&v).unwrap()
}

fn err(text: &str, name: &str) -> String {
    let e = parse(text, name).unwrap_err().to_string();
    assert!(e.contains(name), "error does not name the file: {e}");
    e
}

#[test]
fn json_missing_field_is_named() {
    let t = json_edit(|v| {
        v["camera"].as_object_mut().unwrap().remove("fy");
    });
    let e = err(&t, "m.calib.json");
    assert!(e.contains("missing field `camera.fy`"), "{e}");
    let t = json_edit(|v| {
        v.as_object_mut().unwrap().remove("unit");
    });
    assert!(err(&t, "m.calib.json").contains("`unit`"));
    let t = json_edit(|v| {
        v["projector"]["pose"]
            .as_object_mut()
            .unwrap()
            .remove("translation");
    });
    assert!(err(&t, "m.calib.json").contains("projector.pose.translation"));
}

#[test]
fn json_nan_and_null_are_rejected_with_location() {
    // JSON has no NaN; a writer that emitted one gets a parse error quoting the line.
    let fx = format!("\"fx\": {}", sample().camera.fx);
    assert!(json_sample().contains(&fx));
    let t = json_sample().replacen(&fx, "\"fx\": NaN", 1);
    let e = err(&t, "n.calib.json");
    assert!(e.contains("line") && e.contains("\"fx\": NaN"), "{e}");
    // serde_json writes non-finite floats as null.
    let t = json_edit(|v| v["camera"]["cx"] = serde_json::Value::Null);
    let e = err(&t, "n.calib.json");
    assert!(e.contains("camera.cx"), "{e}");
}

#[test]
fn json_negative_focal_length() {
    let t = json_edit(|v| v["projector"]["intrinsics"]["fy"] = serde_json::json!(-3893.0));
    let e = err(&t, "neg.calib.json");
    assert!(e.contains("projector") && e.contains("fy = -3893"), "{e}");
}

#[test]
fn json_zero_size() {
    let t = json_edit(|v| v["camera"]["width"] = serde_json::json!(0));
    let e = err(&t, "z.calib.json");
    assert!(e.contains("camera") && e.contains("0x1024"), "{e}");
}

#[test]
fn json_non_orthonormal_rotation() {
    let t = json_edit(|v| v["projector"]["pose"]["rotation"][0][0] = serde_json::json!(1.01));
    let e = err(&t, "rot.calib.json");
    assert!(
        e.contains("projector pose") && e.contains("orthonormal"),
        "{e}"
    );
    // A reflection is orthonormal but has det −1.
    let t = json_edit(|v| {
        v["projector"]["pose"]["rotation"] =
            serde_json::json!([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
    });
    assert!(err(&t, "rot.calib.json").contains("det"));
}

#[test]
fn json_truncated_and_malformed() {
    let full = json_sample();
    let t = &full[..full.len() / 2];
    let e = err(t, "t.calib.json");
    assert!(e.contains("malformed") && e.contains("line"), "{e}");
    let e = err(
        "{\"format\": \"genscan-calibration\", \"version\": 1,, }",
        "m.calib.json",
    );
    assert!(e.contains("column"), "{e}");
    assert!(err("[1, 2]", "a.calib.json").contains("object"));
    assert!(err("", "empty.calib.json").contains("malformed"));
}

#[test]
fn json_unknown_version_and_format() {
    let t = json_edit(|v| v["version"] = serde_json::json!(2));
    let e = err(&t, "v.calib.json");
    assert!(e.contains("version 2") && e.contains("version 1"), "{e}");
    let t = json_edit(|v| v["format"] = serde_json::json!("something-else"));
    assert!(err(&t, "v.calib.json").contains("something-else"));
    let t = json_edit(|v| {
        v.as_object_mut().unwrap().remove("version");
    });
    assert!(err(&t, "v.calib.json").contains("missing field `version`"));
    let t = json_edit(|v| v["projecter"] = serde_json::json!({}));
    assert!(err(&t, "v.calib.json").contains("projecter"));
}

#[test]
fn yaml_bad_inputs() {
    let y = yaml_sample();
    let fx = format!("[ {:e}", sample().camera.fx);
    assert!(y.contains(&fx));
    // missing field
    let t: String = y
        .lines()
        .filter(|l| !l.starts_with("image_height"))
        .map(|l| format!("{l}\n"))
        .collect();
    let e = err(&t, "m.yml");
    assert!(
        e.contains("image_height") || e.contains("image size"),
        "{e}"
    );
    let t = y.replace("proj_dist", "proj_distortionx");
    assert!(err(&t, "m.yml").contains("proj_dist"));
    // NaN
    let t = y.replacen(&fx, "[ .nan", 1);
    let e = err(&t, "nan.yml");
    assert!(e.contains("camera") && e.contains("fx = NaN"), "{e}");
    // negative focal length
    let t = y.replacen(&fx, &fx.replace("[ ", "[ -"), 1);
    assert!(err(&t, "neg.yml").contains("focal lengths must be positive"));
    // non-orthonormal rotation
    let i = y.find("rotation: !!opencv-matrix").unwrap();
    let j = i + y[i..].find("data: [ ").unwrap() + 8;
    let t = format!("{}2e0{}", &y[..j], &y[j + y[j..].find(',').unwrap()..]);
    let e = err(&t, "rot.yml");
    assert!(e.contains("`rotation`") && e.contains("orthonormal"), "{e}");
    // truncated in a flow sequence, and inside a matrix block
    let k = y.find("data: [ ").unwrap() + 20;
    let e = err(&y[..k], "t.yml");
    assert!(e.contains("unterminated"), "{e}");
    let k = y.find("   dt: d").unwrap();
    let e = err(&y[..k], "t.yml");
    assert!(e.contains("missing `dt`"), "{e}");
    // malformed
    for bad in [
        "%YAML:1.0\ncamera_matrix !!opencv-matrix\n",
        "%YAML:1.0\na: 1\n    b: 2\n",
        "%YAML:1.0\na: [1, 2]]\n",
        "%YAML:1.0\na: \"open\n",
        "",
    ] {
        let e = err(bad, "bad.yml");
        assert!(e.contains("malformed"), "{bad:?}: {e}");
    }
    // wrong element count
    let t = y.replacen("   rows: 3\n   cols: 3", "   rows: 3\n   cols: 2", 1);
    assert!(err(&t, "cnt.yml").contains("needs 6 values"));
}

#[test]
fn xml_bad_inputs() {
    let x = xml_sample();
    let fx = format!("{:e}", sample().camera.fx);
    assert!(x.contains(&fx));
    let t = x
        .replace("<proj_dist", "<proj_distx")
        .replace("</proj_dist>", "</proj_distx>");
    assert!(err(&t, "m.xml").contains("missing field `proj_dist"));
    let t = x.replacen(&fx, "nan", 1);
    assert!(err(&t, "nan.xml").contains("fx = NaN"));
    let t = x.replacen(&fx, &format!("-{fx}"), 1);
    assert!(err(&t, "neg.xml").contains("focal lengths must be positive"));
    let i = x.find("<rotation type_id").unwrap();
    let j = i + x[i..].find("<data>").unwrap() + 6;
    let t = format!(
        "{}\n   2e0{}",
        &x[..j],
        &x[j + 5 + x[j + 5..].find(' ').unwrap()..]
    );
    let e = err(&t, "rot.xml");
    assert!(e.contains("`rotation`") && e.contains("orthonormal"), "{e}");
    let e = err(&x[..x.len() / 2], "t.xml");
    assert!(
        e.contains("malformed") && (e.contains("ends inside") || e.contains("unterminated")),
        "{e}"
    );
    for bad in [
        "<?xml version=\"1.0\"?><opencv_storage><a>1</b></opencv_storage>",
        "<?xml version=\"1.0\"?><storage><a>1</a></storage>",
        "<opencv_storage><a>1 &bogus; </a></opencv_storage>",
        "<opencv_storage><a type_id=opencv-matrix>1</a></opencv_storage>",
        "",
        "not xml at all",
    ] {
        let e = err(bad, "bad.xml");
        assert!(e.contains("malformed"), "{bad:?}: {e}");
    }
}

#[test]
fn unknown_extension_is_an_error() {
    let e = read_calibration(Path::new("rig.txt"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("rig.txt") && e.contains(".calib.json"), "{e}");
}

#[test]
fn write_is_atomic_and_refuses_invalid() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rig.calib.json");
    write_calibration(&p, &sample()).unwrap();
    assert_eq!(read_calibration(&p).unwrap(), sample());
    for name in ["rig.yml", "rig.xml"] {
        let q = dir.path().join(name);
        write_calibration(&q, &sample()).unwrap();
        assert_same_bits(&read_calibration(&q).unwrap(), &sample());
    }
    let mut bad = sample();
    bad.camera.fx = f64::NAN;
    let e = write_calibration(&p, &bad).unwrap_err().to_string();
    assert!(e.contains("rig.calib.json") && e.contains("fx"), "{e}");
    // the earlier good file is untouched, and no temporary files are left
    assert_eq!(read_calibration(&p).unwrap(), sample());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);
    let missing = dir.path().join("nope/rig.calib.json");
    assert!(write_calibration(&missing, &sample()).is_err());
    let _ = Matrix3::<f64>::identity();
}
