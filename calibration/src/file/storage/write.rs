//! FileStorage writers, laid out as OpenCV lays its files out: maps and
//! sequences of collections in block style, sequences of scalars in flow
//! style, matrices as `!!opencv-matrix` (YAML) or `type_id="opencv-matrix"`
//! (XML), empty collections as `[]`/`{}`.

use std::fmt::Write;

use super::{fmt_f64, Mat, Node};

/// Writes a top-level map as OpenCV FileStorage YAML.
pub(crate) fn write_yaml(root: &[(String, Node)]) -> String {
    let mut s = String::from("%YAML:1.0\n---\n");
    for (k, v) in root {
        yaml_entry(&mut s, 0, &format!("{}:", yaml_key(k)), v);
    }
    s
}

fn yaml_key(k: &str) -> String {
    if !k.is_empty() && k.chars().all(|c| c.is_alphanumeric() || "_-.".contains(c)) {
        k.to_string()
    } else {
        yaml_string(k)
    }
}

fn yaml_string(t: &str) -> String {
    let mut out = String::from("\"");
    for c in t.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn yaml_scalar(text: &str, quoted: bool) -> String {
    if quoted {
        yaml_string(text)
    } else {
        text.to_string()
    }
}

fn is_scalar(n: &Node) -> bool {
    matches!(n, Node::Scalar { .. })
}

/// One `head value` entry (`head` is `key:` or `-`) at `indent` spaces.
fn yaml_entry(s: &mut String, indent: usize, head: &str, v: &Node) {
    let pad = " ".repeat(indent);
    let inner = indent + 3;
    match v {
        Node::Scalar { text, quoted } => {
            let _ = writeln!(s, "{pad}{head} {}", yaml_scalar(text, *quoted));
        }
        Node::Seq(items) if items.iter().all(is_scalar) => {
            let parts: Vec<String> = items
                .iter()
                .map(|n| match n {
                    Node::Scalar { text, quoted } => yaml_scalar(text, *quoted),
                    _ => unreachable!("all scalars"),
                })
                .collect();
            if parts.is_empty() {
                let _ = writeln!(s, "{pad}{head} []");
            } else {
                let _ = writeln!(s, "{pad}{head} [ {} ]", parts.join(", "));
            }
        }
        Node::Seq(items) => {
            let _ = writeln!(s, "{pad}{head}");
            for it in items {
                yaml_entry(s, inner, "-", it);
            }
        }
        Node::Map(entries) if entries.is_empty() => {
            let _ = writeln!(s, "{pad}{head} {{}}");
        }
        Node::Map(entries) => {
            let _ = writeln!(s, "{pad}{head}");
            for (k, v) in entries {
                yaml_entry(s, inner, &format!("{}:", yaml_key(k)), v);
            }
        }
        Node::Mat(m) => {
            let _ = writeln!(s, "{pad}{head} !!opencv-matrix");
            yaml_mat(s, &" ".repeat(inner), m);
        }
        Node::Binary(b) => {
            use base64::Engine;
            let text = base64::engine::general_purpose::STANDARD.encode(b);
            let _ = writeln!(s, "{pad}{head} !!binary |");
            for chunk in text.as_bytes().chunks(64) {
                let _ = writeln!(s, "{pad}   {}", String::from_utf8_lossy(chunk));
            }
        }
    }
}

fn yaml_mat(s: &mut String, pad: &str, m: &Mat) {
    let dt = if m.dt.chars().all(char::is_alphabetic) {
        m.dt.clone()
    } else {
        yaml_string(&m.dt)
    };
    let _ = write!(
        s,
        "{pad}rows: {}\n{pad}cols: {}\n{pad}dt: {dt}\n{pad}data: [",
        m.rows, m.cols
    );
    if m.data.is_empty() {
        s.push_str("]\n");
        return;
    }
    s.push(' ');
    for (i, v) in m.data.iter().enumerate() {
        if i > 0 {
            if i % 4 == 0 {
                let _ = write!(s, ",\n{pad}    ");
            } else {
                s.push_str(", ");
            }
        }
        s.push_str(&fmt_f64(*v));
    }
    s.push_str(" ]\n");
}

/// Writes a top-level map as OpenCV FileStorage XML.
pub(crate) fn write_xml(root: &[(String, Node)]) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<opencv_storage>\n");
    for (k, v) in root {
        xml_element(&mut s, 0, k, v);
    }
    s.push_str("</opencv_storage>\n");
    s
}

fn xml_text(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn xml_scalar(n: &Node) -> String {
    match n {
        Node::Scalar { text, quoted: true } => format!(
            "\"{}\"",
            xml_text(text).replace('\\', "\\\\").replace('"', "\\\"")
        ),
        // Unquoted text with spaces would read back as a sequence.
        Node::Scalar { text, .. } if text.is_empty() || text.contains(char::is_whitespace) => {
            xml_scalar(&Node::string(text.clone()))
        }
        Node::Scalar { text, .. } => xml_text(text),
        _ => String::new(),
    }
}

fn xml_element(s: &mut String, indent: usize, name: &str, v: &Node) {
    let pad = " ".repeat(indent);
    let inner = indent + 2;
    let ipad = " ".repeat(inner);
    match v {
        Node::Scalar { .. } => {
            let _ = writeln!(s, "{pad}<{name}>{}</{name}>", xml_scalar(v));
        }
        Node::Seq(items) if items.iter().all(is_scalar) => {
            let parts: Vec<String> = items.iter().map(xml_scalar).collect();
            let _ = writeln!(s, "{pad}<{name}>\n{ipad}{}</{name}>", parts.join(" "));
        }
        Node::Seq(items) => {
            let _ = writeln!(s, "{pad}<{name}>");
            for it in items {
                xml_element(s, inner, "_", it);
            }
            let _ = writeln!(s, "{pad}</{name}>");
        }
        Node::Map(entries) => {
            let _ = writeln!(s, "{pad}<{name}>");
            for (k, v) in entries {
                xml_element(s, inner, k, v);
            }
            let _ = writeln!(s, "{pad}</{name}>");
        }
        Node::Mat(m) => {
            let _ = write!(
                s,
                "{pad}<{name} type_id=\"opencv-matrix\">\n{ipad}<rows>{}</rows>\n{ipad}<cols>{}</cols>\n{ipad}<dt>{}</dt>\n{ipad}<data>",
                m.rows,
                m.cols,
                if m.dt.chars().all(char::is_alphabetic) { m.dt.clone() } else { format!("\"{}\"", m.dt) }
            );
            for (i, v) in m.data.iter().enumerate() {
                if i % 4 == 0 {
                    let _ = write!(s, "\n{ipad}  ");
                } else {
                    s.push(' ');
                }
                s.push_str(&fmt_f64(*v));
            }
            let _ = writeln!(s, "</data></{name}>");
        }
        Node::Binary(b) => {
            use base64::Engine;
            let text = base64::engine::general_purpose::STANDARD.encode(b);
            let _ = writeln!(s, "{pad}<{name} type_id=\"binary\">");
            for chunk in text.as_bytes().chunks(64) {
                let _ = writeln!(s, "{ipad}{}", String::from_utf8_lossy(chunk));
            }
            let _ = writeln!(s, "{pad}</{name}>");
        }
    }
}
