//! Shadow decoding of a 1920×1080 sweep of 200 frames, the frames made in
//! memory as they are asked for (streamed: the decoder holds a few at a
//! time, so memory stays flat in the frame count). Throughput in
//! pixel-frames ("elements/s") per full decode (all passes). The baseline
//! is Bouguet & Perona's plain temporal timing (two samples, extremes as
//! levels); the default adds robust levels and the spatio-temporal ramp fit.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use genscan_acquire::manifest::PixelBox;
use genscan_acquire::shadow::{RegionSpec, ShadowDecoder};
use genscan_acquire::Frame;

const W: u32 = 1920;
const H: u32 = 1080;
const N: usize = 200;

/// A slanted dark band 40 px wide sweeping across at 11 px per frame, with
/// a 3-px ramp, a textured background and hash noise of σ ≈ 0.01.
fn frame(k: usize) -> Frame {
    let mut data = Vec::with_capacity((W * H) as usize);
    for y in 0..H {
        let front = -60.0 + 11.0 * k as f32 + 0.2 * y as f32;
        for x in 0..W {
            let xf = x as f32;
            let a = ((front - xf) / 3.0 + 0.5).clamp(0.0, 1.0)
                * ((xf - front + 40.0) / 3.0 + 0.5).clamp(0.0, 1.0);
            let albedo = 0.55 + 0.3 * (((x * 7 + y * 13) % 11) as f32 / 11.0);
            let h = (x as u64 * 0x9E37_79B9 + y as u64 * 0x85EB_CA6B + k as u64 * 0xC2B2_AE35)
                .wrapping_mul(0x2545_F491_4F6C_DD1D);
            let noise = ((h >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.035;
            data.push(albedo * (1.0 - 0.75 * a) + 0.03 + noise);
        }
    }
    Frame {
        width: W,
        height: H,
        bit_depth: 8,
        data,
    }
}

fn bench(c: &mut Criterion) {
    let regions = [
        RegionSpec {
            name: "top".into(),
            area: PixelBox {
                x0: 0,
                y0: 0,
                x1: W - 1,
                y1: 120,
            },
        },
        RegionSpec {
            name: "bottom".into(),
            area: PixelBox {
                x0: 0,
                y0: H - 121,
                x1: W - 1,
                y1: H - 1,
            },
        },
    ];
    let ident = |p: [f64; 2]| Some(p);
    let mut g = c.benchmark_group("shadow decode 1920x1080, 200 frames");
    g.sample_size(10);
    g.throughput(Throughput::Elements(W as u64 * H as u64 * N as u64));
    let baseline = ShadowDecoder {
        spatial_times: false,
        robust_levels: None,
        ..Default::default()
    };
    g.bench_function("baseline: temporal two-sample", |b| {
        b.iter(|| {
            black_box(
                baseline
                    .decode(N, |k| Ok(frame(k)), &regions, &ident)
                    .unwrap(),
            )
        })
    });
    let dec = ShadowDecoder::default();
    g.bench_function("default: robust levels, spatio-temporal", |b| {
        b.iter(|| black_box(dec.decode(N, |k| Ok(frame(k)), &regions, &ident).unwrap()))
    });
    // The frames alone: what making them costs inside the figures above
    // (each decode asks for every frame once per pass).
    g.bench_function("frame generation only (one pass)", |b| {
        b.iter(|| {
            for k in 0..N {
                black_box(frame(k));
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
