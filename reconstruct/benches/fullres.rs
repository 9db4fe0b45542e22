//! A Gray-code capture at full camera resolution, as JPEG files: 44 frames
//! of 2592×1944 (a 1280×800 projector, 11 column and 10 row bits with
//! inverses, white and black), rendered by genscan-datasets into a temporary
//! folder (a sphere on a desk, with the sensor's noise and blur).
//!
//! Measurements on the same files: the floor, decoding the 44 JPEGs
//! alone (zune-jpeg to 8-bit luma, two frames at a time, as the decoder
//! reads them); the Gray-code decode (files read, decoded, folded into
//! codes, sub-pixel refined); the same with integer codes only (no
//! sub-pixel refinement); decode + triangulate; and decode + triangulate +
//! writing the range image, the CLI's `genscan triangulate`. Then the EXR
//! writing alone for each compression. Quote the others as multiples of the
//! floor.

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use genscan_acquire::Capture;
use genscan_calibration::read_calibration;
use genscan_datasets::capture::render_graycode_capture;
use genscan_datasets::presets;
use genscan_reconstruct::io::{write_range_exr, write_range_exr_with, ExrCompression};
use genscan_reconstruct::ProcamTriangulator;
use rayon::prelude::*;

fn render(dir: &Path) {
    let mut scene = presets::scene("sphere-on-desk")
        .unwrap()
        .with_size(2592, 1944);
    scene.camera.jpeg_quality = Some(92);
    // One ray per pixel: the bench times reading, not rendering.
    scene.camera.supersampling = 1;
    render_graycode_capture(&scene, dir).unwrap();
}

/// Decodes a JPEG to luma bytes: the codec's work and nothing else.
fn jpeg_luma(path: &Path) -> Vec<u8> {
    use zune_core::bytestream::ZCursor;
    use zune_core::colorspace::ColorSpace;
    use zune_core::options::DecoderOptions;
    let bytes = std::fs::read(path).unwrap();
    let options = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::Luma);
    zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(&bytes), options)
        .decode()
        .unwrap()
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    render(dir.path());
    let capture = Capture::open(dir.path()).unwrap();
    let (layout, frames) = capture.graycode_frames().unwrap();
    let calib = read_calibration(&dir.path().join("rig.calib.json")).unwrap();
    let files: Vec<PathBuf> = {
        let mut f: Vec<PathBuf> = frames.files.values().cloned().collect();
        f.sort();
        f
    };
    assert_eq!(files.len(), 44);
    let mut g = c.benchmark_group("graycode 2592x1944 JPEG, projector 1280x800, 44 frames");
    g.sample_size(10);
    g.throughput(Throughput::Elements(2592 * 1944 * files.len() as u64));
    g.bench_function("JPEG decode alone (floor)", |b| {
        b.iter(|| {
            files.par_chunks(2).for_each(|pair| {
                for p in pair {
                    black_box(jpeg_luma(p));
                }
            })
        })
    });
    let dec = genscan_acquire::graycode::GrayCodeDecoder::default();
    g.bench_function("decode", |b| {
        b.iter(|| black_box(dec.decode(&layout, &frames).unwrap()))
    });
    let integer = genscan_acquire::graycode::GrayCodeDecoder {
        subpixel: None,
        ..Default::default()
    };
    g.bench_function("decode (integer codes)", |b| {
        b.iter(|| black_box(integer.decode(&layout, &frames).unwrap()))
    });
    let tri = ProcamTriangulator::default();
    g.bench_function("decode + triangulate", |b| {
        b.iter(|| {
            let codes = dec.decode(&layout, &frames).unwrap();
            black_box(tri.triangulate(&calib, &codes).unwrap())
        })
    });
    let out = dir.path().join("range.exr");
    g.bench_function("decode + triangulate + write EXR", |b| {
        b.iter(|| {
            let codes = dec.decode(&layout, &frames).unwrap();
            let (range, _) = tri.triangulate(&calib, &codes).unwrap();
            write_range_exr(&out, &range).unwrap();
        })
    });
    let (range, _) = tri
        .triangulate(&calib, &dec.decode(&layout, &frames).unwrap())
        .unwrap();
    for c in [
        ExrCompression::Piz,
        ExrCompression::Zip,
        ExrCompression::Rle,
        ExrCompression::None,
    ] {
        g.bench_function(format!("write EXR alone ({c:?})"), |b| {
            b.iter(|| write_range_exr_with(&out, &range, c).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
