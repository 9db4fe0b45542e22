//! Speed of the OpenCV FileStorage reader on large and deeply nested
//! inputs: a calibration file carrying a matrix of 1 MB and of 10 MB (the
//! ratio shows the reader is linear), in YAML and XML, and inputs nested
//! 1,000,000 levels deep (a clear error, in time linear in their size).
//! `cargo bench -p genscan-calibration --bench storage`.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use genscan_calibration::file::{parse_calibration, FileKind, ImportOptions};

const CALIB_YAML: &str = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n\
camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 800., 0., 320., 0., 800., 240., 0., 0., 1. ]\n\
distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n";

const CALIB_XML: &str = "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n<image_height>480</image_height>\n\
<camera_matrix type_id=\"opencv-matrix\"><rows>3</rows><cols>3</cols><dt>d</dt><data>800. 0. 320. 0. 800. 240. 0. 0. 1.</data></camera_matrix>\n\
<distortion_coefficients type_id=\"opencv-matrix\"><rows>1</rows><cols>5</cols><dt>d</dt><data>0. 0. 0. 0. 0.</data></distortion_coefficients>\n";

/// A calibration plus an `extra` matrix of about `bytes` bytes, as OpenCV
/// lays data out (a few values a line).
fn big(bytes: usize, xml: bool) -> String {
    let n = bytes / 22;
    let mut data = String::with_capacity(bytes + 64);
    for i in 0..n {
        if i > 0 {
            data.push_str(if xml { " " } else { ", " });
            if i % 4 == 0 {
                data.push_str("\n       ");
            }
        }
        data.push_str(&format!("{:.15e}", i as f64 * 1.37e-3));
    }
    if xml {
        format!(
            "{CALIB_XML}<extra type_id=\"opencv-matrix\"><rows>{n}</rows><cols>1</cols><dt>d</dt><data>{data}</data></extra>\n</opencv_storage>\n"
        )
    } else {
        format!("{CALIB_YAML}extra: !!opencv-matrix\n   rows: {n}\n   cols: 1\n   dt: d\n   data: [ {data} ]\n")
    }
}

fn parse(text: &str, kind: FileKind) -> bool {
    parse_calibration(text, kind, Path::new("bench"), &ImportOptions::default()).is_ok()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("filestorage");
    g.sample_size(10);
    for (name, kind, xml) in [
        ("yaml", FileKind::OpenCvYaml, false),
        ("xml", FileKind::OpenCvXml, true),
    ] {
        for mb in [1usize, 10] {
            let text = big(mb << 20, xml);
            assert!(parse(&text, kind), "{name} {mb} MB");
            g.bench_function(format!("{name}_{mb}MB"), |b| {
                b.iter(|| black_box(parse(&text, kind)))
            });
        }
    }
    let n = 1_000_000;
    let deep_yaml = format!("a: {}{}", "[".repeat(n), "]".repeat(n));
    let deep_xml = format!(
        "<opencv_storage>{}{}</opencv_storage>",
        "<a>".repeat(n),
        "</a>".repeat(n)
    );
    let wide_xml = format!(
        "{CALIB_XML}<x>{}{}</x></opencv_storage>",
        "<a>".repeat(60_000),
        "</a>".repeat(60_000)
    );
    g.bench_function("yaml_deep_1e6", |b| {
        b.iter(|| black_box(parse(&deep_yaml, FileKind::OpenCvYaml)))
    });
    g.bench_function("xml_deep_1e6", |b| {
        b.iter(|| black_box(parse(&deep_xml, FileKind::OpenCvXml)))
    });
    g.bench_function("xml_nested_60000", |b| {
        b.iter(|| black_box(parse(&wide_xml, FileKind::OpenCvXml)))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
