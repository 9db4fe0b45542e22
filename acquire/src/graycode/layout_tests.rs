//! Other tools' layouts (bit counts, LSB-first, plain binary, no inverses,
//! file-name templates) and the frame-statistics check.

use super::*;
use crate::{AcquireError, Capture};

fn warp(x: f64, y: f64) -> (f64, f64) {
    (0.55 * x + 0.04 * y + 2.3, 0.03 * x + 0.5 * y + 1.7)
}

fn render(l: &GrayCodeLayout) -> MemoryFrames {
    MemoryFrames::render(l, 160, 120, 3, warp)
}

fn same_codes(a: &CodeMaps, b: &CodeMaps) -> bool {
    let eq = |x: &[f32], y: &[f32]| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits());
    eq(&a.column, &b.column) && eq(a.row.as_ref().unwrap(), b.row.as_ref().unwrap())
}

#[test]
fn binary_codes_and_no_inverses_decode_the_same_coordinates() {
    let native = GrayCodeLayout::opencv(90, 64);
    let d = GrayCodeDecoder {
        subpixel: None,
        ..Default::default()
    };
    let a = d.decode(&native, &render(&native)).unwrap();
    for (code, inverses) in [
        (Code::Binary, true),
        (Code::Gray, false),
        (Code::Binary, false),
    ] {
        let l = GrayCodeLayout {
            code,
            inverses,
            bits: [Some(8), Some(7)],
            bit_order: BitOrder::Lsb,
            ..native
        };
        let (b, warnings) = d.decode_checked(&l, &render(&l)).unwrap();
        assert!(warnings.is_empty(), "{code:?} {inverses}: {warnings:?}");
        // Same integer coordinates wherever both decoded.
        let (mut both, mut differ) = (0, 0);
        for (x, y) in a.column.iter().zip(&b.column) {
            if x.is_finite() && y.is_finite() {
                both += 1;
                differ += (x != y) as usize;
            }
        }
        assert!(
            both > 15_000 && differ * 1000 <= both,
            "{code:?} {inverses}: {differ} of {both}"
        );
    }
}

#[test]
fn misassigned_frames_are_reported() {
    let l = GrayCodeLayout::opencv(90, 64);
    let clean = render(&l);
    let (_, w) = GrayCodeDecoder::default()
        .decode_checked(&l, &clean)
        .unwrap();
    assert!(w.is_empty(), "{w:?}");
    let black = clean.frames[&FrameRole::Black].clone();
    let p = |bit, inverse| FrameRole::Pattern {
        axis: Axis::Column,
        bit,
        inverse,
    };
    // A black frame where column bit 4's pattern belongs.
    let mut bad = clean.clone();
    bad.frames.insert(p(4, false), black.clone());
    let (_, w) = GrayCodeDecoder::default().decode_checked(&l, &bad).unwrap();
    assert!(
        w.len() == 1 && w[0].contains("column bit 4") && w[0].contains("darker than its inverse"),
        "{w:?}"
    );
    // The same frame as pattern and inverse.
    let mut flat = clean.clone();
    flat.frames
        .insert(p(3, true), clean.frames[&p(3, false)].clone());
    flat.frames.insert(p(3, false), black.clone());
    flat.frames.insert(p(3, true), black);
    let (_, w) = GrayCodeDecoder::default()
        .decode_checked(&l, &flat)
        .unwrap();
    assert!(
        w.iter()
            .any(|m| m.contains("column bit 3") && m.contains("constant frame")),
        "{w:?}"
    );
}

#[test]
fn frame_count_errors_say_how_many_too_many() {
    let l = GrayCodeLayout::opencv(1024, 768);
    let files: Vec<_> = (0..44)
        .map(|i| format!("/cap/f{i:02}.png").into())
        .collect();
    let e = FileFrames::in_order(&l, files).unwrap_err().to_string();
    assert!(
        e.contains("/cap: 44 images, the layout needs 42 (2 too many)"),
        "{e}"
    );
    let files: Vec<_> = (0..40)
        .map(|i| format!("/cap/f{i:02}.png").into())
        .collect();
    let e = FileFrames::in_order(&l, files).unwrap_err().to_string();
    assert!(
        e.contains("40 images, the layout needs 42 (2 too few): a 1024x768 projector"),
        "{e}"
    );
}

/// Another tool's capture: 11 + 11 bits for 1280 × 800, LSB first, no
/// white/black, named by axis, bit and inverse. A few manifest lines
/// describe it, and it decodes to exactly the native layout's codes.
#[test]
fn a_three_line_layout_reads_another_tools_capture() {
    let tool = GrayCodeLayout {
        bits: [Some(11), Some(11)],
        bit_order: BitOrder::Lsb,
        white_black: false,
        ..GrayCodeLayout::opencv(1280, 800)
    };
    let frames = MemoryFrames::render(&tool, 160, 120, 2, |x, y| {
        (0.7 * x + 400.0, 0.6 * y + 300.0)
    });
    let dir = tempfile::tempdir().unwrap();
    let mut in_order = Vec::new();
    for role in tool.frames() {
        let FrameRole::Pattern { axis, bit, inverse } = role else {
            unreachable!("no white/black")
        };
        let name = format!(
            "pattern_[{:02}-{:02}-{:02}]_img.png",
            (axis == Axis::Row) as u8,
            10 - bit,
            inverse as u8
        );
        let f = &frames.frames[&role];
        let px: Vec<u16> = f
            .data
            .iter()
            .map(|v| (v * 65535.0).round() as u16)
            .collect();
        let img =
            image::ImageBuffer::<image::Luma<u16>, _>::from_raw(f.width, f.height, px).unwrap();
        img.save(dir.path().join(&name)).unwrap();
        in_order.push(dir.path().join(name));
    }
    std::fs::write(dir.path().join("notes.txt"), "not a frame").unwrap();
    let head = "format = \"genscan-capture\"\nversion = 1\nkind = \"graycode\"\n[graycode]\n";
    std::fs::write(
        dir.path().join("capture.toml"),
        format!(
            "{head}projector = [1280, 800]\nbits = [11, 11]\nwhite_black = false\n\
             names = \"pattern_[{{axis:00|01}}-{{bit:lsb}}-{{inverse:00|01}}]_img.png\"\n"
        ),
    )
    .unwrap();
    let (layout, named) = Capture::open(dir.path())
        .unwrap()
        .graycode_frames()
        .unwrap();
    assert_eq!(named.files.len(), 44);
    let native = FileFrames::in_order(&tool, in_order).unwrap();
    assert_eq!(named, native);
    let d = GrayCodeDecoder::default();
    let (a, w) = d.decode_checked(&layout, &named).unwrap();
    assert!(w.is_empty(), "{w:?}");
    let b = d.decode(&tool, &frames).unwrap();
    assert!(a.stats.decoded > 5000, "{:?}", a.stats);
    assert!(same_codes(&a, &b));
    // A 42-frame layout for the same folder says so exactly.
    std::fs::write(
        dir.path().join("capture.toml"),
        format!(
            "{head}projector = [1024, 768]\nwhite_black = false\nfiles = [{}]\n",
            {
                let v: Vec<String> = named
                    .files
                    .values()
                    .map(|p| format!("{:?}", p.file_name().unwrap()))
                    .collect();
                v.join(", ")
            }
        ),
    )
    .unwrap();
    let e = Capture::open(dir.path())
        .unwrap()
        .graycode_frames()
        .unwrap_err();
    assert!(
        matches!(
            e,
            AcquireError::FrameCount {
                images: 44,
                needs: 40,
                ..
            }
        ),
        "{e}"
    );
}
