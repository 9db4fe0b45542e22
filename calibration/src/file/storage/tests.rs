//! The FileStorage reader against files OpenCV wrote
//! (`bench/opencv_storage_corpus.py`), the writer round trip, and inputs
//! that must fail cleanly.

use super::*;

fn fixture(name: &str) -> (String, String) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/storage/");
    let text = std::fs::read_to_string(format!("{dir}{name}")).unwrap();
    (name.to_string(), text)
}

fn parse(name: &str, text: &str) -> Result<Node, String> {
    if name.ends_with(".xml") {
        parse_xml(text)
    } else {
        parse_yaml(text)
    }
}

/// The node at a `/`-separated path of map keys and sequence indices.
fn at<'a>(root: &'a Node, path: &str) -> &'a Node {
    let mut n = root;
    for part in path.split('/') {
        n = match n {
            Node::Map(m) => {
                &m.iter()
                    .find(|(k, _)| k == part)
                    .unwrap_or_else(|| panic!("{path}: no `{part}`"))
                    .1
            }
            Node::Seq(v) => &v[part.parse::<usize>().unwrap()],
            other => panic!("{path}: `{part}` inside {other:?}"),
        };
    }
    n
}

/// The tree with every scalar marked unquoted.
fn unquoted(n: &Node) -> Node {
    match n {
        Node::Scalar { text, .. } => Node::scalar(text.clone()),
        Node::Seq(v) => Node::Seq(v.iter().map(unquoted).collect()),
        Node::Map(m) => Node::Map(m.iter().map(|(k, v)| (k.clone(), unquoted(v))).collect()),
        other => other.clone(),
    }
}

const CORPUS: [&str; 4] = [
    "opencv_text.yml",
    "opencv_base64.yml",
    "opencv_text.xml",
    "opencv_base64.xml",
];

#[test]
fn reads_every_corpus_file_as_opencv_does() {
    let expected: serde_json::Value = serde_json::from_str(&fixture("expected.json").1).unwrap();
    for name in CORPUS {
        let (_, text) = fixture(name);
        let root = parse(name, &text).unwrap_or_else(|e| panic!("{name}: {e}"));
        let want = &expected[name];
        let mats = want["matrices"].as_array().unwrap();
        assert!(mats.len() >= 17, "{name}");
        for m in mats {
            let path = m["path"].as_str().unwrap();
            let Node::Mat(got) = at(&root, path) else {
                panic!("{name} {path}: not a matrix");
            };
            let data: Vec<f64> = m["data"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert_eq!(got.data.len(), data.len(), "{name} {path}");
            for (a, b) in got.data.iter().zip(&data) {
                assert_eq!(a.to_bits(), b.to_bits(), "{name} {path}: {a:e} vs {b:e}");
            }
            if !data.is_empty() {
                assert_eq!(
                    got.rows as u64,
                    m["rows"].as_u64().unwrap(),
                    "{name} {path}"
                );
                assert_eq!(
                    got.cols as u64,
                    m["cols"].as_u64().unwrap(),
                    "{name} {path}"
                );
                assert_eq!(
                    got.channels() as u64,
                    m["channels"].as_u64().unwrap(),
                    "{name} {path}"
                );
            }
        }
        for n in want["numbers"].as_array().unwrap() {
            let path = n["path"].as_str().unwrap();
            let Node::Scalar {
                text,
                quoted: false,
            } = at(&root, path)
            else {
                panic!("{name} {path}: not a number");
            };
            assert_eq!(parse_f64(text), n["value"].as_f64(), "{name} {path}");
        }
        for s in want["strings"].as_array().unwrap() {
            let path = s["path"].as_str().unwrap();
            let Node::Scalar { text, .. } = at(&root, path) else {
                panic!("{name} {path}: not a string");
            };
            assert_eq!(text, s["value"].as_str().unwrap(), "{name} {path}");
        }
        // Empty collections, wherever OpenCV put their brackets.
        for path in ["cam_rvecs", "nested/nothing"] {
            match at(&root, path) {
                Node::Seq(v) => assert!(v.is_empty(), "{name} {path}"),
                other => panic!("{name} {path}: {other:?}"),
            }
        }
    }
}

#[test]
fn text_and_base64_files_hold_the_same_tree() {
    for ext in ["yml", "xml"] {
        let (na, ta) = fixture(&format!("opencv_text.{ext}"));
        let (nb, tb) = fixture(&format!("opencv_base64.{ext}"));
        let (a, b) = (parse(&na, &ta).unwrap(), parse(&nb, &tb).unwrap());
        let Node::Mat(ma) = at(&a, "m_f64") else {
            panic!()
        };
        let Node::Mat(mb) = at(&b, "m_f64") else {
            panic!()
        };
        assert_eq!(ma, mb);
        assert_eq!(at(&a, "nested/list/2"), at(&b, "nested/list/2"));
    }
}

#[test]
fn writers_round_trip_every_corpus_tree() {
    for name in CORPUS {
        let root = parse(name, &fixture(name).1).unwrap();
        let Node::Map(entries) = &root else { panic!() };
        let yaml = write_yaml(entries);
        assert_eq!(
            parse_yaml(&yaml).as_ref(),
            Ok(&root),
            "{name} via YAML:\n{yaml}"
        );
        let xml = write_xml(entries);
        let back = parse_xml(&xml).unwrap();
        // XML cannot tell an empty map from an empty sequence, and quotes
        // strings YAML leaves plain.
        let Node::Map(b) = &back else { panic!() };
        for ((ka, va), (kb, vb)) in entries.iter().zip(b) {
            assert_eq!(ka, kb);
            if !matches!(va, Node::Map(m) if m.is_empty()) {
                assert_eq!(unquoted(va), unquoted(vb), "{name} via XML: {ka}");
            }
        }
    }
}

#[test]
fn yaml_headers_comments_and_empty_collections() {
    for header in ["%YAML:1.0\n---\n", "%YAML 1.2\n---\n", "", "---\n"] {
        let text = format!(
            "{header}# a comment\na: 1 # trailing\nb:\n   []\nc: []\nd:\n   {{}}\ne: {{}}\nf:\n- 1\n- 2\ng: [ 1,\n  2, 3 ]\n...\n"
        );
        let root = parse_yaml(&text).unwrap_or_else(|e| panic!("{header:?}: {e}"));
        assert_eq!(at(&root, "a"), &Node::scalar("1"));
        assert_eq!(at(&root, "b"), &Node::Seq(vec![]));
        assert_eq!(at(&root, "c"), &Node::Seq(vec![]));
        assert_eq!(at(&root, "d"), &Node::Map(vec![]));
        assert_eq!(at(&root, "e"), &Node::Map(vec![]));
        assert_eq!(at(&root, "f/1"), &Node::scalar("2"));
        assert_eq!(at(&root, "g/2"), &Node::scalar("3"));
    }
    let e = parse_yaml("a:\n   []\n   b: 1\n").unwrap_err();
    assert!(
        e.contains("line 3") && e.contains("after the value on line 2"),
        "{e}"
    );
}

#[test]
fn deep_nesting_is_a_clear_error_not_a_crash() {
    let n = 1_000_000;
    let cases = [
        ("flow", format!("a: {}{}", "[".repeat(n), "]".repeat(n))),
        (
            "flow map",
            format!("a: {}1{}", "{b: ".repeat(n), "}".repeat(n)),
        ),
        ("block seq", format!("a:\n{}x\n", "- ".repeat(n))),
        ("unclosed", format!("a: {}", "[".repeat(n))),
    ];
    for (what, text) in cases {
        let e = parse_yaml(&text).unwrap_err();
        assert!(
            e.contains("nested deeper than") || e.contains("unterminated"),
            "{what}: {e}"
        );
    }
    let block: String = (0..5000)
        .map(|i| format!("{}k{i}:\n", " ".repeat(i)))
        .collect();
    assert!(parse_yaml(&block)
        .unwrap_err()
        .contains("nested deeper than"));
    let xml = format!(
        "<opencv_storage>{}{}</opencv_storage>",
        "<a>".repeat(n),
        "</a>".repeat(n)
    );
    let e = parse_xml(&xml).unwrap_err();
    assert!(e.contains("line 1: nested deeper than"), "{e}");
    // Within the limit, deep files parse.
    let ok = format!(
        "a: {}1{}",
        "[".repeat(MAX_DEPTH - 2),
        "]".repeat(MAX_DEPTH - 2)
    );
    assert!(parse_yaml(&ok).is_ok());
    let okx = format!(
        "<opencv_storage><a>{}1{}</a></opencv_storage>",
        "<_>".repeat(MAX_DEPTH - 2),
        "</_>".repeat(MAX_DEPTH - 2)
    );
    assert!(parse_xml(&okx).is_ok(), "{:?}", parse_xml(&okx));
}

/// A 10 MB matrix in both forms, with many map keys and sequence items:
/// read whole (the time is in `benches/storage.rs`).
#[test]
fn large_files_parse() {
    let n = 640_000;
    let values: Vec<String> = (0..n).map(|i| fmt_f64(i as f64 * 1.37e-3)).collect();
    let m = Node::Mat(Mat {
        rows: n / 4,
        cols: 4,
        dt: "d".into(),
        data: values.iter().map(|v| v.parse().unwrap()).collect(),
    });
    let mut entries = vec![("big".to_string(), m.clone())];
    entries.extend((0..20_000).map(|i| (format!("k{i}"), Node::scalar(i.to_string()))));
    entries.push((
        "items".into(),
        Node::Seq((0..20_000).map(|i| Node::scalar(i.to_string())).collect()),
    ));
    let yaml = write_yaml(&entries);
    let xml = write_xml(&entries);
    assert!(
        yaml.len() > 10_000_000 && xml.len() > 10_000_000,
        "{}",
        yaml.len()
    );
    for root in [parse_yaml(&yaml).unwrap(), parse_xml(&xml).unwrap()] {
        assert_eq!(at(&root, "big"), &m);
        assert_eq!(at(&root, "k19999"), &Node::scalar("19999"));
        assert_eq!(at(&root, "items/19999"), &Node::scalar("19999"));
    }
}

#[test]
fn bad_matrices_name_the_problem() {
    let base = |dt: &str, data: &str| {
        format!(
            "%YAML:1.0\nm: !!opencv-matrix\n   rows: 1\n   cols: 2\n   dt: {dt}\n   data: {data}\n"
        )
    };
    let cases = [
        (base("q", "[ 1, 2 ]"), "unknown element type `q`"),
        (base("d", "[ 1 ]"), "needs 2 values, data has 1"),
        (base("d", "[ 1, x ]"), "`x` is not a number"),
        (
            base("d", "!!binary |\n      AAAA"),
            "shorter than OpenCV's 24-byte header",
        ),
        (base("d", "!!binary |\n      ***"), "bad base64"),
    ];
    for (text, want) in cases {
        let e = parse_yaml(&text).unwrap_err();
        assert!(e.contains(want), "{e} (wanted {want})");
    }
}

#[test]
fn numbers_in_opencv_spellings() {
    for (t, v) in [("1.", 1.0), ("-2.5e-3", -2.5e-3), ("+7", 7.0), (".5", 0.5)] {
        assert_eq!(parse_f64(t), Some(v), "{t}");
    }
    assert!(parse_f64(".Nan").unwrap().is_nan());
    assert!(parse_f64("nan").unwrap().is_nan());
    assert_eq!(parse_f64("-.Inf"), Some(f64::NEG_INFINITY));
    assert_eq!(parse_f64(".inf"), Some(f64::INFINITY));
    for bad in ["infinity", "-nan", "x", "", "1,5", ".x"] {
        assert_eq!(parse_f64(bad).map(f64::to_bits), None, "{bad}");
    }
}
