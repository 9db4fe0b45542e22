//! Rendering speed at realistic sizes: a 1280×1024 Gray-code capture for a
//! 1280×800 projector (44 frames) and a 300-frame shadow sweep, each written
//! to a temporary folder exactly as the CLI writes it (PNG encoding
//! included).

use criterion::{criterion_group, criterion_main, Criterion};
use genscan_datasets::{presets, render_kind, Kind};

fn graycode_1280x1024(c: &mut Criterion) {
    let scene = presets::scene("sphere-on-desk")
        .unwrap()
        .with_size(1280, 1024);
    let mut g = c.benchmark_group("render");
    g.sample_size(10);
    g.bench_function("graycode 1280x1024, 44 frames", |b| {
        b.iter(|| {
            let dir = tempfile::tempdir().unwrap();
            render_kind(Kind::Graycode, &scene, dir.path()).unwrap()
        })
    });
    let mut shadow = presets::scene("desk-lamp-shadow").unwrap();
    shadow.stick.as_mut().unwrap().frames = 300;
    g.bench_function("shadow sweep 640x480, 300 frames", |b| {
        b.iter(|| {
            let dir = tempfile::tempdir().unwrap();
            render_kind(Kind::Shadow, &shadow, dir.path()).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, graycode_1280x1024);
criterion_main!(benches);
