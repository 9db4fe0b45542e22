//! Decoder tests on idealised synthetic captures (an analytic camera →
//! projector map, area-sampled) where the true projector coordinate of every
//! pixel is known.

use std::path::Path;

use super::*;
use crate::{AcquireError, Capture, Frame};

/// A smooth, slightly projective camera → projector map.
fn warp(x: f64, y: f64) -> (f64, f64) {
    let w = 1.0 + 0.0004 * x + 0.0002 * y;
    (
        (0.55 * x + 0.04 * y + 2.3) / w,
        (0.03 * x + 0.5 * y + 1.7) / w,
    )
}

const W: u32 = 160;
const H: u32 = 120;

fn layout() -> GrayCodeLayout {
    GrayCodeLayout::opencv(90, 64)
}

/// Deterministic noise in −1..1 from a hash (no RNG state to thread).
fn noise(i: usize, k: u64) -> f32 {
    let mut z =
        (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z ^= z >> 31;
    z = z.wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 29;
    (z >> 11) as f32 / (1u64 << 53) as f32 * 2.0 - 1.0
}

fn add_noise(frames: &mut MemoryFrames, sigma: f32) {
    // Keyed by role, not by map order (HashMap order differs per run).
    for (role, f) in frames.frames.iter_mut() {
        let key = format!("{role:?}")
            .bytes()
            .fold(7u64, |a, b| a.wrapping_mul(31).wrapping_add(b as u64));
        for (i, v) in f.data.iter_mut().enumerate() {
            // Sum of three uniforms ≈ Gaussian with σ = 1.
            let g = (noise(i, key) + noise(i, key + 1) + noise(i, key + 2)) * 1.0;
            *v = (*v + sigma * g).clamp(0.0, 1.0);
        }
    }
}

/// Pixels whose true projector point (and a margin around it) is on the projector.
fn inside(l: &GrayCodeLayout, x: u32, y: u32) -> Option<(f64, f64)> {
    let (u, v) = warp(x as f64, y as f64);
    let m = 1.5;
    (u > m
        && v > m
        && u < l.projector_width as f64 - 1.0 - m
        && v < l.projector_height as f64 - 1.0 - m)
        .then_some((u, v))
}

struct Scores {
    decoded: f64,
    within_one: f64,
    gross: f64,
    rms_col: f64,
    rms_row: f64,
}

fn score(l: &GrayCodeLayout, c: &CodeMaps) -> Scores {
    let (mut n, mut dec, mut near, mut gross, mut s2c, mut s2r) = (0, 0, 0, 0, 0.0, 0.0);
    for y in 0..H {
        for x in 0..W {
            let Some((u, v)) = inside(l, x, y) else {
                continue;
            };
            n += 1;
            let (Some(cu), Some(cv)) = (c.column_at(x, y), c.row_at(x, y)) else {
                continue;
            };
            dec += 1;
            let (eu, ev) = (cu as f64 - u, cv as f64 - v);
            if eu.abs() <= 1.0 && ev.abs() <= 1.0 {
                near += 1;
            } else {
                gross += 1;
            }
            s2c += eu * eu;
            s2r += ev * ev;
        }
    }
    Scores {
        decoded: dec as f64 / n as f64,
        within_one: near as f64 / dec as f64,
        gross: gross as f64 / dec as f64,
        rms_col: (s2c / dec as f64).sqrt(),
        rms_row: (s2r / dec as f64).sqrt(),
    }
}

#[test]
fn noise_free_capture_decodes_to_sub_pixel_accuracy() {
    let l = layout();
    let frames = MemoryFrames::render(&l, W, H, 4, warp);
    let integer = GrayCodeDecoder {
        subpixel: None,
        ..Default::default()
    }
    .decode(&l, &frames)
    .unwrap();
    let si = score(&l, &integer);
    assert!(si.decoded >= 0.995, "decoded {}", si.decoded);
    assert!(
        si.within_one >= 0.995 && si.gross < 0.0005,
        "{} {}",
        si.within_one,
        si.gross
    );
    let sub = GrayCodeDecoder::default().decode(&l, &frames).unwrap();
    let s = score(&l, &sub);
    eprintln!(
        "noise-free: integer RMS {:.3}/{:.3}, sub-pixel RMS {:.3}/{:.3} (col/row), refined {}/{}",
        si.rms_col, si.rms_row, s.rms_col, s.rms_row, sub.stats.refined_columns, sub.stats.decoded
    );
    assert!(s.decoded >= 0.995, "decoded {}", s.decoded);
    assert!(
        s.rms_col <= 0.1 && s.rms_row <= 0.1,
        "RMS {} {}",
        s.rms_col,
        s.rms_row
    );
    assert!(s.rms_col < si.rms_col / 2.0);
}

#[test]
fn noisy_capture_keeps_sub_pixel_accuracy() {
    let l = layout();
    let mut frames = MemoryFrames::render(&l, W, H, 4, warp);
    add_noise(&mut frames, 0.02);
    let sub = GrayCodeDecoder::default().decode(&l, &frames).unwrap();
    let s = score(&l, &sub);
    eprintln!(
        "noisy: decoded {:.4}, within one {:.4}, gross {:.5}, RMS {:.3}/{:.3}",
        s.decoded, s.within_one, s.gross, s.rms_col, s.rms_row
    );
    // Hard-edged area sampling with σ = 0.02 noise: a few pixels at
    // stripe edges are rejected as inconsistent (the 99.5 % bar is
    // asserted on the datasets renders in tests/cli/graycode.rs).
    assert!(s.decoded >= 0.99, "decoded {}", s.decoded);
    assert!(s.within_one >= 0.995 && s.gross < 0.0005);
    assert!(
        s.rms_col <= 0.2 && s.rms_row <= 0.2,
        "RMS {} {}",
        s.rms_col,
        s.rms_row
    );
}

#[test]
fn robust_classification_survives_global_light() {
    let l = layout();
    let mut frames = MemoryFrames::render(&l, W, H, 4, warp);
    // Global light: every pixel gets a share of the pattern's mean
    // brightness (half the projector is lit in every pattern frame), plus a
    // left-to-right ramp of scattered light that the plain rule trips on
    // only where the margin is tight.
    for f in frames.frames.values_mut() {
        for (i, v) in f.data.iter_mut().enumerate() {
            let x = (i % W as usize) as f32 / W as f32;
            *v = (*v * 0.6 + 0.15 + 0.1 * x).min(1.0);
        }
    }
    let d = GrayCodeDecoder {
        robust: Some(RobustClassification::default()),
        ..Default::default()
    };
    let c = d.decode(&l, &frames).unwrap();
    let s = score(&l, &c);
    assert!(
        s.decoded >= 0.99 && s.gross < 0.0005,
        "{} {}",
        s.decoded,
        s.gross
    );
    assert!(s.rms_col <= 0.15, "{}", s.rms_col);
}

fn save(
    dir: &Path,
    frames: &MemoryFrames,
    l: &GrayCodeLayout,
    sixteen: bool,
) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for (k, role) in l.frames().into_iter().enumerate() {
        let f = &frames.frames[&role];
        let p = dir.join(format!("img_{k:02}.png"));
        save_frame(&p, f, sixteen);
        out.push(p);
    }
    out
}

fn save_frame(p: &Path, f: &Frame, sixteen: bool) {
    if sixteen {
        let d: Vec<u16> = f
            .data
            .iter()
            .map(|v| (v * 65535.0).round() as u16)
            .collect();
        image::ImageBuffer::<image::Luma<u16>, _>::from_raw(f.width, f.height, d)
            .unwrap()
            .save(p)
            .unwrap();
    } else {
        let d: Vec<u8> = f.data.iter().map(|v| (v * 255.0).round() as u8).collect();
        image::GrayImage::from_raw(f.width, f.height, d)
            .unwrap()
            .save(p)
            .unwrap();
    }
}

#[test]
fn column_only_centred_capture_without_white_black_from_files() {
    for sixteen in [false, true] {
        let mut l = layout();
        l.rows = false;
        l.white_black = false;
        l.centred = true;
        l.order = LayoutOrder::Genscan;
        let frames = MemoryFrames::render(&l, W, H, 4, warp);
        let dir = tempfile::tempdir().unwrap();
        save(dir.path(), &frames, &l, sixteen);
        let src = FileFrames::in_name_order(&l, dir.path()).unwrap();
        let c = GrayCodeDecoder::default().decode(&l, &src).unwrap();
        assert!(c.row.is_none());
        assert_eq!(c.stats.bit_depth, if sixteen { 16 } else { 8 });
        let (mut n, mut s2) = (0, 0.0);
        for y in 0..H {
            for x in 0..W {
                if let (Some((u, _)), Some(cu)) = (inside(&l, x, y), c.column_at(x, y)) {
                    n += 1;
                    s2 += (cu as f64 - u).powi(2);
                }
            }
        }
        let rms = (s2 / n as f64).sqrt();
        assert!(n as f64 > 0.9 * (W * H) as f64 * 0.8, "{n}");
        assert!(rms < 0.12, "16-bit {sixteen}: RMS {rms}");
    }
}

#[test]
fn manifest_capture_with_explicit_frames_decodes() {
    let l = layout();
    let frames = MemoryFrames::render(&l, W, H, 2, warp);
    let dir = tempfile::tempdir().unwrap();
    // Files named by role in a shuffled order: only the explicit list says which is which.
    let mut entries = Vec::new();
    for (k, role) in l.frames().into_iter().enumerate().rev() {
        let name = format!("f{:03}.png", (k * 17) % 97);
        save_frame(&dir.path().join(&name), &frames.frames[&role], false);
        entries.push(crate::manifest::FrameEntry {
            file: name.into(),
            role,
        });
    }
    let m = crate::CaptureManifest {
        format: crate::manifest::MANIFEST_FORMAT.into(),
        version: crate::manifest::MANIFEST_VERSION,
        kind: crate::CaptureKind::Graycode,
        graycode: Some(crate::GrayCodeManifest {
            frames: entries,
            ..crate::GrayCodeManifest::from_layout(&l)
        }),
        shadow: None,
    };
    crate::capture::write_manifest(&dir.path().join("capture.toml"), &m).unwrap();
    let cap = Capture::open(dir.path()).unwrap();
    let (l2, src) = cap.graycode_frames().unwrap();
    assert_eq!(l2, l);
    let c = GrayCodeDecoder::default().decode(&l2, &src).unwrap();
    let s = score(&l, &c);
    assert!(
        s.decoded > 0.99 && s.rms_col < 0.15,
        "{} {}",
        s.decoded,
        s.rms_col
    );
}

#[test]
fn bad_captures_are_reported_clearly() {
    let l = layout();
    let frames = MemoryFrames::render(&l, 40, 30, 1, warp);
    let dir = tempfile::tempdir().unwrap();
    let files = save(dir.path(), &frames, &l, false);

    // A frame of another size.
    let odd = MemoryFrames::render(&l, 41, 30, 1, warp);
    save_frame(&files[5], &odd.frames[&l.frames()[5]], false);
    let src = FileFrames::in_name_order(&l, dir.path()).unwrap();
    let e = GrayCodeDecoder::default()
        .decode(&l, &src)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("img_05.png") && e.contains("41x30") && e.contains("40x30"),
        "{e}"
    );

    // A 16-bit frame among 8-bit ones.
    save_frame(&files[5], &frames.frames[&l.frames()[5]], true);
    let e = GrayCodeDecoder::default()
        .decode(&l, &src)
        .unwrap_err()
        .to_string();
    assert!(e.contains("img_05.png") && e.contains("16-bit"), "{e}");
    save_frame(&files[5], &frames.frames[&l.frames()[5]], false);
    assert!(GrayCodeDecoder::default().decode(&l, &src).is_ok());

    // Missing frames.
    std::fs::remove_file(&files[7]).unwrap();
    let e = FileFrames::in_name_order(&l, dir.path())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(": 27 images, the layout needs 28 (1 too few)"),
        "{e}"
    );
    let mut partial = frames.clone();
    partial.frames.remove(&l.frames()[7]);
    let e = GrayCodeDecoder::default()
        .decode(&l, &partial)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("missing frames") && e.contains("column bit 3 inverse"),
        "{e}"
    );

    // An all-dark capture.
    let mut dark = frames.clone();
    for f in dark.frames.values_mut() {
        for (i, v) in f.data.iter_mut().enumerate() {
            *v = 0.02 + 0.005 * noise(i, 3).abs();
        }
    }
    let e = GrayCodeDecoder::default().decode(&l, &dark).unwrap_err();
    assert!(matches!(e, AcquireError::NoContrast { .. }), "{e}");
    let e = e.to_string();
    assert!(
        e.contains("no pixel passes the contrast threshold") && e.contains("best contrast 0.00"),
        "{e}"
    );

    // Settings out of range.
    let d = GrayCodeDecoder {
        contrast_threshold: f32::NAN,
        ..Default::default()
    };
    assert!(d.decode(&l, &frames).is_err());
}

#[test]
fn codes_exr_round_trips() {
    let l = layout();
    let frames = MemoryFrames::render(&l, 40, 30, 2, warp);
    let c = GrayCodeDecoder::default().decode(&l, &frames).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("codes.exr");
    write_codes_exr(&p, &c).unwrap();
    let back = read_codes_exr(&p).unwrap();
    assert_eq!((back.width, back.height), (40, 30));
    let same = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
    };
    assert!(same(&back.column, &c.column));
    assert!(same(back.row.as_ref().unwrap(), c.row.as_ref().unwrap()));
    assert!(same(&back.confidence, &c.confidence));
    assert!(same(&back.luminance, &c.luminance));
    assert_eq!(back.stats.decoded, c.stats.decoded);
    let e = read_codes_exr(&dir.path().join("nope.exr"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.exr"), "{e}");
}

#[test]
fn decoding_is_deterministic_across_thread_counts() {
    let l = layout();
    let mut frames = MemoryFrames::render(&l, W, H, 2, warp);
    add_noise(&mut frames, 0.03);
    let d = GrayCodeDecoder::default();
    let a = d.decode(&l, &frames).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let b = pool.install(|| d.decode(&l, &frames).unwrap());
    assert_eq!(format!("{:?}", a.column), format!("{:?}", b.column));
    assert_eq!(format!("{:?}", a.row), format!("{:?}", b.row));
}

/// Stripes finer than camera pixels (a 640-wide camera under a 1280-wide
/// projector, or a small render): each pixel spans ~2.5 projector columns,
/// so its integer code may lie ±1.25 from the value at its centre. The
/// sub-pixel fit's consistency limits scale with the local code gradient;
/// with fixed limits a quarter of such pixels were rejected.
#[test]
fn stripes_finer_than_pixels_still_decode() {
    let fine = |x: f64, y: f64| (2.5 * x + 0.1 * y + 3.0, 0.1 * x + 2.2 * y + 2.0);
    let l = GrayCodeLayout::opencv(420, 280);
    let mut frames = MemoryFrames::render(&l, W, H, 4, fine);
    add_noise(&mut frames, 0.01);
    let c = GrayCodeDecoder::default().decode(&l, &frames).unwrap();
    let (mut n, mut dec, mut gross, mut s2) = (0, 0, 0, 0.0);
    for y in 2..H - 2 {
        for x in 2..W - 2 {
            let (u, v) = fine(x as f64, y as f64);
            n += 1;
            let (Some(cu), Some(cv)) = (c.column_at(x, y), c.row_at(x, y)) else {
                continue;
            };
            dec += 1;
            let (eu, ev) = (cu as f64 - u, cv as f64 - v);
            if eu.abs() > 3.0 || ev.abs() > 3.0 {
                gross += 1;
            } else {
                s2 += eu * eu + ev * ev;
            }
        }
    }
    let (decoded, rms) = (dec as f64 / n as f64, (s2 / (2 * dec) as f64).sqrt());
    eprintln!("fine stripes: decoded {decoded:.4}, gross {gross}, RMS {rms:.3} projector px");
    assert!(decoded >= 0.97, "decoded {decoded}");
    assert!(gross as f64 <= 0.001 * dec as f64, "{gross} gross errors");
    // Well under the pixel's own footprint of 2.5 columns.
    assert!(rms <= 0.5, "RMS {rms} projector pixels");
}

/// The integer codes, the tentative codes (pixels with too many uncertain
/// bits) and the kept finest-bit differences of one axis, as the decoder
/// hands them to the sub-pixel refinement.
fn refine_inputs(l: &GrayCodeLayout, frames: &MemoryFrames, axis: Axis, bits: u32) -> RefineInputs {
    let integer = |max_uncertain_bits| {
        let c = GrayCodeDecoder {
            subpixel: None,
            max_uncertain_bits,
            ..Default::default()
        }
        .decode(l, frames)
        .unwrap();
        let map = match axis {
            Axis::Column => c.column,
            Axis::Row => c.row.unwrap(),
        };
        map.iter()
            .map(|&c| if c.is_finite() { c as i32 } else { -1 })
            .collect::<Vec<i32>>()
    };
    let codes = integer(GrayCodeDecoder::default().max_uncertain_bits);
    let tentative = integer(u32::MAX)
        .iter()
        .zip(&codes)
        .map(|(&t, &c)| if c < 0 { t } else { -1 })
        .collect();
    let n = l.bits(axis);
    let diffs = (n - bits..n)
        .map(|bit| {
            let p = &frames.frames[&FrameRole::Pattern {
                axis,
                bit,
                inverse: false,
            }];
            let q = &frames.frames[&FrameRole::Pattern {
                axis,
                bit,
                inverse: true,
            }];
            let d = p.data.iter().zip(&q.data).map(|(a, b)| a - b).collect();
            (bit, d)
        })
        .collect();
    (codes, tentative, diffs)
}

type RefineInputs = (Vec<i32>, Vec<i32>, Vec<(u32, Vec<f32>)>);

/// The optimised refinement reproduces the straightforward one (kept in
/// `subpixel/reference.rs`) to the bit: smooth, noisy, finer-than-pixel
/// and depth-step scenes, plane-only fits and a wider window, so outlier
/// rejection, rejection of inconsistent fits and window growth all run.
#[test]
fn subpixel_refinement_matches_the_reference_bit_for_bit() {
    let step = |x: f64, y: f64| {
        let (u, v) = warp(x, y);
        if x + 0.3 * y > 90.0 {
            (u + 6.5, v - 3.0)
        } else {
            (u, v)
        }
    };
    let fine = |x: f64, y: f64| (2.5 * x + 0.1 * y + 3.0, 0.1 * x + 2.2 * y + 2.0);
    let wide = |x: f64, y: f64| (0.12 * x + 0.01 * y + 2.0, 0.02 * x + 0.1 * y + 1.0);
    type Map = Box<dyn Fn(f64, f64) -> (f64, f64) + Sync>;
    let scenes: Vec<(&str, GrayCodeLayout, Map, f32)> = vec![
        ("smooth", layout(), Box::new(warp), 0.0),
        ("noisy", layout(), Box::new(warp), 0.03),
        ("step", layout(), Box::new(step), 0.02),
        (
            "fine",
            GrayCodeLayout::opencv(420, 280),
            Box::new(fine),
            0.01,
        ),
        ("wide", layout(), Box::new(wide), 0.01),
    ];
    let settings = [
        SubpixelRefinement::default(),
        SubpixelRefinement {
            quadratic: false,
            radius: 3,
            max_residual: 0.2,
            code_slack: 1.0,
            ..Default::default()
        },
    ];
    let mut tentatives = 0;
    for (name, l, map, sigma) in &scenes {
        let mut frames = MemoryFrames::render(l, W, H, 2, map);
        add_noise(&mut frames, *sigma);
        for s in &settings {
            for axis in [Axis::Column, Axis::Row] {
                let (codes, tentative, diffs) = refine_inputs(l, &frames, axis, s.bits);
                let (fast, nf) = s.refine(l, axis, W, H, &codes, &tentative, &diffs, None);
                let (slow, ns) = s.refine_reference(l, axis, W, H, &codes, &tentative, &diffs);
                assert_eq!(nf, ns, "{name} {axis:?}: refined counts");
                let differ = fast
                    .iter()
                    .zip(&slow)
                    .filter(|(a, b)| a.to_bits() != b.to_bits())
                    .count();
                assert_eq!(differ, 0, "{name} {axis:?} {s:?}: {differ} pixels differ");
                let rejected = fast
                    .iter()
                    .zip(&codes)
                    .filter(|(v, &c)| c >= 0 && v.is_nan())
                    .count();
                let confirmed = fast
                    .iter()
                    .zip(&tentative)
                    .filter(|(v, &t)| t >= 0 && v.is_finite())
                    .count();
                tentatives += tentative.iter().filter(|&&t| t >= 0).count();
                eprintln!(
                    "{name} {axis:?}: refined {nf}, rejected {rejected}, tentative \
                     confirmed {confirmed}, identical"
                );
            }
        }
    }
    assert!(tentatives > 0, "no scene exercised the tentative codes");
}

/// Measurement run (not a check): the optimised and the reference
/// refinement on the benchmark's 1280×1024 capture of a 1280×800 projector,
/// timed alternately in one process so machine load affects both alike.
/// `cargo test -p genscan-acquire --release -- --ignored subpixel_speed --nocapture`
#[test]
#[ignore = "measurement run: prints timings"]
fn subpixel_speed_against_the_reference() {
    let l = GrayCodeLayout::opencv(1280, 800);
    let warp = |x: f64, y: f64| {
        let w = 1.0 + 0.0001 * x;
        (
            (0.95 * x + 0.03 * y + 20.0) / w,
            (0.02 * x + 0.76 * y + 10.0) / w,
        )
    };
    let frames = MemoryFrames::render(&l, 1280, 1024, 2, warp);
    let s = SubpixelRefinement::default();
    let inputs: Vec<_> = [Axis::Column, Axis::Row]
        .into_iter()
        .map(|a| (a, refine_inputs(&l, &frames, a, s.bits)))
        .collect();
    // Process CPU time (all threads) besides wall time: on a shared,
    // loaded machine the wall time swings, the CPU time much less.
    let cpu = || -> f64 {
        let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
        let after = stat.rsplit(')').next().unwrap_or("");
        let f: Vec<f64> = after
            .split_whitespace()
            .map(|v| v.parse().unwrap_or(0.0))
            .collect();
        // utime + stime (fields 14, 15), in clock ticks (100 per second).
        f.get(11)
            .zip(f.get(12))
            .map_or(0.0, |(u, s)| (u + s) / 100.0)
    };
    let (mut fast, mut slow, mut fast_cpu, mut slow_cpu) = (Vec::new(), Vec::new(), 0.0, 0.0);
    let (mut whole, mut whole_cpu) = (f64::MAX, 0.0);
    for _ in 0..3 {
        let (t, c) = (std::time::Instant::now(), cpu());
        std::hint::black_box(GrayCodeDecoder::default().decode(&l, &frames).unwrap());
        whole = whole.min(t.elapsed().as_secs_f64());
        whole_cpu += cpu() - c;
        for (axis, (codes, tentative, diffs)) in &inputs {
            let (t, c) = (std::time::Instant::now(), cpu());
            let a = s.refine(&l, *axis, 1280, 1024, codes, tentative, diffs, None);
            fast.push(t.elapsed().as_secs_f64());
            fast_cpu += cpu() - c;
            let (t, c) = (std::time::Instant::now(), cpu());
            let b = s.refine_reference(&l, *axis, 1280, 1024, codes, tentative, diffs);
            slow.push(t.elapsed().as_secs_f64());
            slow_cpu += cpu() - c;
            assert_eq!(a.1, b.1);
            assert!(a
                .0
                .iter()
                .zip(&b.0)
                .all(|(x, y)| x.to_bits() == y.to_bits()));
        }
    }
    let per_decode = |v: &[f64]| v.chunks(2).map(|c| c[0] + c[1]).fold(f64::MAX, f64::min);
    let (f, r) = (per_decode(&fast), per_decode(&slow));
    eprintln!(
        "sub-pixel refinement, both axes, best of 3 ({} threads): optimised {f:.3} s, \
         reference {r:.3} s, speed-up {:.2}x; CPU time per decode {:.3} s vs {:.3} s ({:.2}x)",
        rayon::current_num_threads(),
        r / f,
        fast_cpu / 3.0,
        slow_cpu / 3.0,
        slow_cpu / fast_cpu
    );
    // The whole decode as it is, and as it was with the reference
    // refinement in place of the optimised one.
    let was = whole - f + r;
    let was_cpu = (whole_cpu - fast_cpu + slow_cpu) / 3.0;
    eprintln!(
        "whole sub-pixel decode: {whole:.3} s (CPU {:.3} s); with the reference refinement \
         {was:.3} s (CPU {was_cpu:.3} s): {:.2}x",
        whole_cpu / 3.0,
        was_cpu / (whole_cpu / 3.0)
    );
}
