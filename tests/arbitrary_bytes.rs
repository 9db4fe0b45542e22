//! Every reader of a file genscan takes, fed arbitrary bytes: random ones,
//! and valid files truncated and with bytes overwritten, so the cases reach
//! past the first check. Each must return an error (or a value), never
//! panic. 64 cases per reader in CI; set `PROPTEST_CASES` for a longer run
//! (README, development).

use std::path::{Path, PathBuf};

use genscan_acquire::capture::read_manifest;
use genscan_acquire::graycode::read_codes_exr;
use genscan_acquire::shadow::read_times_exr;
use genscan_calibration::file::read_calibration;
use genscan_reconstruct::io::{
    read_ply_scan, read_range_exr, write_ply, write_range_exr, PlyFormat,
};
use nalgebra::Point3;
use proptest::prelude::*;

fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(64);
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// Random bytes, or `seed` cut at some point with some bytes overwritten.
fn damaged(seed: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let n = seed.len().max(1);
    prop_oneof![
        prop::collection::vec(any::<u8>(), 0..600),
        (
            0..=n,
            prop::collection::vec((0..n, any::<u8>()), 0..12),
            prop::collection::vec(any::<u8>(), 0..8),
        )
            .prop_map(move |(cut, edits, tail)| {
                let mut b = seed.clone();
                for (i, v) in edits {
                    if i < b.len() {
                        b[i] = v;
                    }
                }
                b.truncate(cut);
                b.extend(tail);
                b
            }),
    ]
}

/// Writes `bytes` as `name` in a fresh folder (kept alive by the guard).
fn file(name: &str, bytes: &[u8]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    (dir, p)
}

fn sample_cloud() -> genscan_reconstruct::PointCloud {
    let mut c = genscan_reconstruct::PointCloud::from_points(
        (0..6)
            .map(|i| Point3::new(i as f64, 1.0, 2.0 + i as f64))
            .collect(),
    );
    c.confidence = vec![0.5; 6];
    c
}

fn written(name: &str, write: impl FnOnce(&Path)) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    write(&p);
    std::fs::read(p).unwrap()
}

fn ply_seed(format: PlyFormat) -> Vec<u8> {
    written("c.ply", |p| write_ply(p, &sample_cloud(), format).unwrap())
}

fn exr_seed() -> Vec<u8> {
    let cloud = sample_cloud();
    let mut r = genscan_reconstruct::RangeImage::empty(3, 2);
    for (i, p) in cloud.points.iter().enumerate() {
        r.points[i] = [p.x as f32, p.y as f32, p.z as f32];
        r.confidence[i] = 1.0;
    }
    written("r.exr", |p| write_range_exr(p, &r).unwrap())
}

const MANIFEST: &str = "format = \"genscan-capture\"\nversion = 1\nkind = \"graycode\"\n\n\
    [graycode]\nprojector = [64, 32]\norder = \"opencv\"\nrows = true\nwhite_black = true\n\
    files = [\"a.png\", \"b.png\"]\n";

const OPENCV_YAML: &str = concat!(
    "%YAML:1.0\n---\nimage_width: 64\nimage_height: 48\n",
    "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n",
    "   data: [ 500., 0., 32., 0., 500., 24., 0., 0., 1. ]\n",
    "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n",
    "   data: [ 0.1, 0., 0., 0., 0. ]\n",
);

const OPENCV_XML: &str =
    "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>64</image_width>\n\
    <image_height>48</image_height>\n<camera_matrix type_id=\"opencv-matrix\"><rows>3</rows>\
    <cols>3</cols><dt>d</dt><data>500. 0. 32. 0. 500. 24. 0. 0. 1.</data></camera_matrix>\n\
    <distortion_coefficients type_id=\"opencv-matrix\"><rows>1</rows><cols>5</cols><dt>d</dt>\
    <data>0.1 0. 0. 0. 0.</data></distortion_coefficients>\n</opencv_storage>\n";

fn calib_json_seed() -> Vec<u8> {
    let (_d, p) = file("c.yml", OPENCV_YAML.as_bytes());
    let calib = read_calibration(&p).unwrap();
    written("c.calib.json", |out| {
        genscan_calibration::write_calibration(out, &calib).unwrap()
    })
}

fn png_seed() -> Vec<u8> {
    let img = image::GrayImage::from_fn(5, 3, |x, y| image::Luma([(x * 40 + y) as u8]));
    let mut b = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut b), image::ImageFormat::Png)
        .unwrap();
    b
}

fn model_seed() -> Vec<u8> {
    let m = genscan_fit::truth::banana();
    genscan_fit::file::ModelFile::from_model(m, Some("mm".into()))
        .to_json()
        .into_bytes()
}

fn hierarchy_seed() -> Vec<u8> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fit/hierarchies/banana.toml");
    std::fs::read(path).unwrap()
}

const POSES: &str = "{\"format\": \"genscan-poses\", \"version\": 1, \"unit\": \"mm\", \"views\": \
    [{\"scan\": \"a.ply\", \"rotation\": [[1,0,0],[0,1,0],[0,0,1]], \"translation\": [1, 2, 3]}]}";

#[test]
fn the_seeds_are_valid_files() {
    for (name, text) in [("c.yml", OPENCV_YAML), ("c.xml", OPENCV_XML)] {
        let (_d, p) = file(name, text.as_bytes());
        read_calibration(&p).unwrap();
    }
    let (_d, p) = file("c.calib.json", &calib_json_seed());
    read_calibration(&p).unwrap();
    let (_d, p) = file("c.ply", &ply_seed(PlyFormat::Ascii));
    read_ply_scan(&p).unwrap();
    let (_d, p) = file("r.exr", &exr_seed());
    read_range_exr(&p).unwrap();
    let (_d, p) = file("capture.toml", MANIFEST.as_bytes());
    read_manifest(&p).unwrap();
    let (_d, p) = file("poses.json", POSES.as_bytes());
    genscan_reconstruct::poses::read_pose_listing(&p).unwrap();
    let text = String::from_utf8(hierarchy_seed()).unwrap();
    genscan_fit::hierarchy_file::parse(&text, "banana.toml").unwrap();
    let text = String::from_utf8(model_seed()).unwrap();
    genscan_fit::file::ModelFile::from_json(&text, Path::new("m.model.json")).unwrap();
    let (_d, p) = file("f.png", &png_seed());
    genscan_acquire::load_frame(&p).unwrap();
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn ply_reader_never_panics(
        b in prop_oneof![
            damaged(ply_seed(PlyFormat::Ascii)),
            damaged(ply_seed(PlyFormat::BinaryLittleEndian)),
            damaged(ply_seed(PlyFormat::BinaryBigEndian)),
        ]
    ) {
        let (_d, p) = file("x.ply", &b);
        let _ = read_ply_scan(&p);
    }

    #[test]
    fn exr_readers_never_panic(b in damaged(exr_seed())) {
        let (_d, p) = file("x.exr", &b);
        let _ = genscan_acquire::check_exr_size(&b);
        let _ = read_range_exr(&p);
        let _ = read_codes_exr(&p);
        let _ = read_times_exr(&p);
    }

    #[test]
    fn image_reader_never_panics(b in damaged(png_seed())) {
        let (_d, p) = file("x.png", &b);
        let _ = genscan_acquire::load_frame(&p);
    }

    #[test]
    fn opencv_yaml_reader_never_panics(b in damaged(OPENCV_YAML.as_bytes().to_vec())) {
        let (_d, p) = file("x.yml", &b);
        let _ = read_calibration(&p);
    }

    #[test]
    fn opencv_xml_reader_never_panics(b in damaged(OPENCV_XML.as_bytes().to_vec())) {
        let (_d, p) = file("x.xml", &b);
        let _ = read_calibration(&p);
    }

    #[test]
    fn calibration_json_reader_never_panics(b in damaged(calib_json_seed())) {
        let (_d, p) = file("x.calib.json", &b);
        let _ = read_calibration(&p);
    }

    #[test]
    fn capture_manifest_reader_never_panics(b in damaged(MANIFEST.as_bytes().to_vec())) {
        let (_d, p) = file("capture.toml", &b);
        if read_manifest(&p).is_ok() {
            let _ = genscan_acquire::Capture::open(p.parent().unwrap())
                .and_then(|c| c.graycode_frames());
        }
    }

    #[test]
    fn hierarchy_reader_never_panics(b in damaged(hierarchy_seed())) {
        let text = String::from_utf8_lossy(&b);
        let _ = genscan_fit::hierarchy_file::parse(&text, "x.toml");
        let _ = genscan_fit::hierarchy_file::parse_composite(&text, "x.toml", None);
    }

    #[test]
    fn model_reader_never_panics(b in damaged(model_seed())) {
        let text = String::from_utf8_lossy(&b);
        let _ = genscan_fit::file::ModelFile::from_json(&text, Path::new("x.model.json"));
        let _ = genscan_fit::composite::CompositeModelFile::from_json(&text, Path::new("x.model.json"));
    }

    #[test]
    fn poses_reader_never_panics(b in damaged(POSES.as_bytes().to_vec())) {
        let (_d, p) = file("poses.json", &b);
        let _ = genscan_reconstruct::poses::read_pose_listing(&p);
    }
}
