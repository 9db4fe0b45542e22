//! Gray-code decoding of a 1280×1024 capture of a 1280×800 projector (44
//! frames): from frames in memory, and from 8-bit PNG files (the CLI's path,
//! image decoding included). Throughput in pixel-frames ("elements/s").
//! Decode + triangulate is in genscan-reconstruct's `procam` bench.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use genscan_acquire::graycode::{FileFrames, GrayCodeDecoder, GrayCodeLayout, MemoryFrames};

fn bench(c: &mut Criterion) {
    let layout = GrayCodeLayout::opencv(1280, 800);
    // A gently perspective view of the projector's field.
    let warp = |x: f64, y: f64| {
        let w = 1.0 + 0.0001 * x;
        (
            (0.95 * x + 0.03 * y + 20.0) / w,
            (0.02 * x + 0.76 * y + 10.0) / w,
        )
    };
    let frames = MemoryFrames::render(&layout, 1280, 1024, 2, warp);
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for (k, role) in layout.frames().into_iter().enumerate() {
        let f = &frames.frames[&role];
        let px: Vec<u8> = f.data.iter().map(|v| (v * 255.0).round() as u8).collect();
        let p = dir.path().join(format!("graycode_{k:02}.png"));
        image::GrayImage::from_raw(f.width, f.height, px)
            .unwrap()
            .save(&p)
            .unwrap();
        files.push(p);
    }
    let on_disk = FileFrames::in_order(&layout, files).unwrap();
    let n = 1280 * 1024 * layout.frames().len() as u64;
    let mut g = c.benchmark_group("decode 1280x1024, projector 1280x800, 44 frames");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n));
    let dec = GrayCodeDecoder::default();
    g.bench_function("in memory", |b| {
        b.iter(|| black_box(dec.decode(&layout, &frames).unwrap()))
    });
    g.bench_function("from PNG files", |b| {
        b.iter(|| black_box(dec.decode(&layout, &on_disk).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
