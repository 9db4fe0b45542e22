use super::*;
use crate::hierarchy::Expr;

fn err(text: &str) -> (usize, String, String) {
    match parse(text, "bad.toml").unwrap_err() {
        FitError::HierarchyFile {
            line, key, reason, ..
        } => (line, key, reason),
        e => panic!("expected a located error, got {e}"),
    }
}

/// A small valid file; tests break one thing at a time.
const GOOD: &str = r#"format = "genscan-hierarchy"
version = 1
name = "test"

[frame]
principal_axes = ["x", "y", "z"]

[[parameter]]
name = "width"
root = { value = 0.3 }

[[parameter]]
name = "bend"
root = { fixed = 0.0 }
after = ["width"]

[surface.translate]
axis = "z"
by = "bend"
of.sweep = { axis = "x", section.ellipse = { a = "width", b = 0.1 } }
"#;

#[test]
fn good_file_compiles_with_its_refinement_tree() {
    let h = parse(GOOD, "good.toml").unwrap();
    assert_eq!(h.slots.len(), 2);
    assert!(h.closed_u);
    assert_eq!(
        h.refinement,
        vec![Refinement {
            slot: "bend".into(),
            after: vec!["width".into()]
        }]
    );
    // bend may not be refined while width is a constant.
    let mut m = crate::GenerativeModel::root(h.clone()).unwrap();
    assert!(h.may_refine(0, &m) && !h.may_refine(1, &m));
    m.slots[0] = crate::SlotValue::Curve(crate::BSpline::constant(0.3));
    assert!(h.may_refine(1, &m));
}

#[test]
fn spoon_and_banana_files_equal_the_rust_builtins() {
    assert_eq!(Hierarchy::load("spoon").unwrap(), builtin::spoon());
    assert_eq!(Hierarchy::load("banana").unwrap(), builtin::banana());
}

#[test]
fn every_builtin_file_parses_and_lists() {
    let all = builtin::all();
    for (f, _) in BUILTIN_FILES {
        let name = f.trim_end_matches(".toml");
        assert!(all.iter().any(|h| h.name == name), "{name} not listed");
        Hierarchy::load(name).unwrap().compile().unwrap();
    }
}

#[test]
fn load_reads_a_path() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mine.toml");
    std::fs::write(&p, GOOD).unwrap();
    assert_eq!(Hierarchy::load(p.to_str().unwrap()).unwrap().name, "test");
    let missing = dir.path().join("nope.toml");
    let e = Hierarchy::load(missing.to_str().unwrap()).unwrap_err();
    assert!(e.to_string().contains("nope.toml"), "{e}");
}

#[test]
fn unknown_operator_names_line_and_key() {
    let bad = GOOD.replace("of.sweep", "of.twist");
    let (line, key, reason) = err(&bad);
    assert_eq!(line, 20, "{key}: {reason}");
    assert!(reason.contains("unknown variant `twist`"), "{reason}");
    assert!(key.contains("twist"), "{key}");
    let bad = GOOD.replace("section.ellipse", "section.hexagon");
    let (line, _, reason) = err(&bad);
    assert_eq!(line, 20);
    assert!(
        reason.contains("hexagon") && reason.contains("rectangle"),
        "{reason}"
    );
}

#[test]
fn cycle_in_refinement_tree_names_line_and_key() {
    let bad = GOOD.replace(
        "name = \"width\"\nroot = { value = 0.3 }",
        "name = \"width\"\nroot = { value = 0.3 }\nafter = [\"bend\"]",
    );
    let (line, key, reason) = err(&bad);
    assert!(
        reason.contains("cycle") && reason.contains("width → bend → width"),
        "{reason}"
    );
    assert_eq!(key, "parameter.bend.after");
    assert_eq!(line, 16);
}

#[test]
fn missing_root_value_names_line_and_key() {
    let bad = GOOD.replace("root = { fixed = 0.0 }\n", "");
    let (line, key, reason) = err(&bad);
    assert_eq!((line, key.as_str()), (13, "parameter.bend.root"));
    assert!(reason.contains("no root value"), "{reason}");
}

#[test]
fn unused_parameter_names_line_and_key() {
    let bad = GOOD.replace(
        "[surface.translate]",
        "[[parameter]]\nname = \"twist\"\nroot = { fixed = 0.0 }\n\n[surface.translate]",
    );
    let (line, key, reason) = err(&bad);
    assert_eq!((line, key.as_str()), (18, "parameter.twist"));
    assert!(reason.contains("never used"), "{reason}");
}

#[test]
fn unknown_parameter_reference_names_line_and_key() {
    let bad = GOOD.replace("by = \"bend\"", "by = \"bent\"");
    let (line, key, reason) = err(&bad);
    assert_eq!((line, key.as_str()), (19, "surface.translate.by"));
    assert!(
        reason.contains("unknown parameter `bent`") && reason.contains("width, bend"),
        "{reason}"
    );
    let bad = GOOD.replace("after = [\"width\"]", "after = [\"widht\"]");
    let (line, key, _) = err(&bad);
    assert_eq!((line, key.as_str()), (15, "parameter.bend.after"));
}

#[test]
fn other_bad_inputs_are_located() {
    let (line, key, _) = err(&GOOD.replace("genscan-hierarchy", "genscan-model"));
    assert_eq!((line, key.as_str()), (1, "format"));
    let (line, key, _) = err(&GOOD.replace("version = 1", "version = 7"));
    assert_eq!((line, key.as_str()), (2, "version"));
    // A planar parameter used as a scalar operand.
    let bad = GOOD.replace(
        "name = \"width\"\nroot = { value = 0.3 }",
        "name = \"width\"\nkind = \"planar\"\nroot = \"unit_circle\"",
    );
    let (line, key, reason) = err(&bad);
    assert!(reason.contains("scalar parameter is needed"), "{reason}");
    assert_eq!(
        (line, key.as_str()),
        (21, "surface.translate.of.sweep.section.ellipse.a")
    );
    // Unknown field.
    let (line, _, reason) = err(&GOOD.replace("axis = \"z\"", "axis = \"z\"\nangle = 3"));
    assert!(reason.contains("angle"), "{reason}");
    assert_eq!(line, 19);
    // Two kinds in one constraint.
    let bad = GOOD.replace(
        "root = { value = 0.3 }",
        "root = { value = 0.3 }\nconstraints = [{ end_value = 0.0, positive = 0.0 }]",
    );
    let (line, key, _) = err(&bad);
    assert_eq!((line, key.as_str()), (11, "parameter.width.constraints"));
    // Error text names the file and line.
    let e = parse(&GOOD.replace("of.sweep", "of.twist"), "bad.toml").unwrap_err();
    assert!(e.to_string().starts_with("bad.toml:20:"), "{e}");
}

#[test]
fn operators_build_the_expected_expressions() {
    // A rotation about z by a constant quarter turn maps x to y.
    let text = GOOD.replace(
        "[surface.translate]\naxis = \"z\"\nby = \"bend\"\nof.sweep",
        "[surface.rotate]\naxis = \"z\"\nby = 1.5707963267948966\nof.translate = { axis = \"x\", by = \"bend\", of = { scale = { by = 2.0, axes = [\"x\"], of.sweep",
    )
    .replace("b = 0.1 } }", "b = 0.1 } } } } }");
    let h = parse(&text, "rot.toml").unwrap();
    let s = h.compile().unwrap();
    // u = 0, v = 1, width 0.3, bend 0.25.
    let x = s.eval(0.0, 1.0, &[0.3, 0.25]);
    // Section (a, b) = (0.3, 0) in (y, z); sweep x = 1; scale x by 2 → 2;
    // translate x by 0.25 → 2.25; rotate a quarter turn about z: (x, y) → (−y, x).
    assert!(
        (x[0] + 0.3).abs() < 1e-12 && (x[1] - 2.25).abs() < 1e-12 && x[2].abs() < 1e-12,
        "{x:?}"
    );
    assert!(matches!(h.surface[2], Expr::Mul(..)), "{:?}", h.surface[2]);
}

#[test]
fn rectangle_section_traces_a_rectangle() {
    let h = Hierarchy::load("cup_handle").unwrap();
    let s = h.compile().unwrap();
    for i in 0..64 {
        let u = i as f64 / 64.0;
        // width 0.2, thickness 0.05, no bend: a point on the rectangle's boundary.
        let p = s.eval(u, 0.5, &[0.2, 0.05, 0.0, 0.0]);
        let (y, z) = (p[1] / 0.2, p[2] / 0.05);
        assert!(y.abs() <= 1.0 + 1e-12 && z.abs() <= 1.0 + 1e-12);
        assert!((y.abs().max(z.abs()) - 1.0).abs() < 1e-12, "u {u}: {y} {z}");
        assert!(p[0].abs() < 1e-12);
    }
}

#[test]
fn ladle_arcs_stay_perpendicular_to_the_bend() {
    use crate::model::{GenerativeModel, SlotValue};
    use crate::spline::BSpline;
    let h = Hierarchy::load("ladle").unwrap();
    let curve = |c: &[f64]| SlotValue::Curve(BSpline::open_uniform(1, c.to_vec()).unwrap());
    let m = GenerativeModel::new(
        h,
        vec![
            curve(&[0.0, 0.3, 0.3, 0.3, 0.0]),
            curve(&[0.0, 0.2, 0.2, 0.2, 0.0]),
            curve(&[0.0, 0.1, 0.4, 0.9, 1.2]),
        ],
        [0.0; 3],
        [1.0, 0.0, 0.0, 0.0],
    )
    .unwrap();
    let bend = match &m.slots[2] {
        SlotValue::Curve(c) => c.clone(),
        _ => unreachable!(),
    };
    for &v in &[0.2, 0.5, 0.8] {
        let tangent = [2.0, 0.0, bend.eval_deriv(v, 1)[0]];
        // The arc at v lies in the plane through the spine point normal to the tangent.
        let spine = [2.0 * v - 1.0, 0.0, bend.eval(v)[0]];
        for &u in &[0.0, 0.3, 0.5, 0.9] {
            let p = m.eval(u, v);
            let d: f64 = (0..3).map(|k| (p[k] - spine[k]) * tangent[k]).sum();
            assert!(d.abs() < 1e-12, "v {v} u {u}: {d}");
        }
    }
}

#[test]
fn superellipse_section_uses_signed_powers() {
    let text = GOOD.replace(
        "section.ellipse = { a = \"width\", b = 0.1 }",
        "section.superellipse = { a = \"width\", b = 0.1, exponent = 0.5 }",
    );
    let h = parse(&text, "se.toml").unwrap();
    let s = h.compile().unwrap();
    for i in 0..16 {
        let u = (i as f64 + 0.5) / 16.0;
        let p = s.eval(u, 0.5, &[0.3, 0.0]);
        let (cu, su) = (
            (std::f64::consts::TAU * u).cos(),
            (std::f64::consts::TAU * u).sin(),
        );
        // |y/a|^(2/e) + |z/b|^(2/e) = cos² + sin² = 1.
        let r = (p[1] / 0.3).abs().powf(4.0) + (p[2] / 0.1).abs().powf(4.0);
        assert!((r - 1.0).abs() < 1e-9, "{r}");
        assert_eq!(p[1].signum(), cu.signum());
        assert_eq!(p[2].signum(), su.signum());
    }
}
