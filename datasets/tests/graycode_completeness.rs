//! Completeness of the Gray-code decoder on a realistic render: a sphere on
//! a desk under OpenCV's patterns for an 800×600 projector, seen by a
//! 640×512 camera through lens blur, sensor noise and JPEG compression.
//! Truth (the projector coordinate each pixel's centre sees) only scores.

use genscan_acquire::graycode::{CodeMaps, GrayCodeDecoder, SubpixelRefinement};
use genscan_acquire::Capture;
use genscan_datasets::{presets, render_kind, Kind, Truth};

/// Lit pixels away from depth and shadow edges: the pixel and its eight
/// neighbours all see the projector on one object (so the footprint holds
/// one surface, not a mix the truth at its centre does not describe).
fn lit_interior(t: &Truth) -> Vec<bool> {
    let (w, h) = (t.width as usize, t.height as usize);
    let lit = |x: usize, y: usize| t.proj_col[y * w + x].is_finite();
    let mut m = vec![false; w * h];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let id = t.object_id[y * w + x];
            m[y * w + x] = (0..9).all(|k| {
                let (xx, yy) = (x + k % 3 - 1, y + k / 3 - 1);
                lit(xx, yy) && t.object_id[yy * w + xx] == id
            });
        }
    }
    m
}

struct Score {
    lit: usize,
    decoded: usize,
    /// Decoded pixels off by more than one projector pixel on either axis.
    gross: usize,
}

fn score(t: &Truth, mask: &[bool], c: &CodeMaps) -> Score {
    let row = c.row.as_ref().expect("row codes");
    let mut s = Score {
        lit: 0,
        decoded: 0,
        gross: 0,
    };
    for (i, &m) in mask.iter().enumerate() {
        if !m {
            continue;
        }
        s.lit += 1;
        if c.column[i].is_finite() && row[i].is_finite() {
            s.decoded += 1;
            let e = (c.column[i] - t.proj_col[i])
                .abs()
                .max((row[i] - t.proj_row[i]).abs());
            s.gross += (e > 1.0) as usize;
        }
    }
    s
}

fn percent(n: usize, of: usize) -> f64 {
    100.0 * n as f64 / of.max(1) as f64
}

#[test]
fn realistic_sphere_on_a_plane_decodes_almost_every_lit_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = presets::scene("sphere-on-desk")
        .unwrap()
        .with_size(640, 512);
    scene.projector.as_mut().unwrap().size = [800, 600];
    scene.camera.blur = 0.7;
    scene.camera.read_noise = 0.005;
    scene.camera.shot_noise = 0.01;
    scene.camera.jpeg_quality = Some(90);
    render_kind(Kind::Graycode, &scene, dir.path()).unwrap();
    let truth = Truth::read(dir.path()).unwrap();
    let mask = lit_interior(&truth);
    let (layout, frames) = Capture::open(dir.path())
        .unwrap()
        .graycode_frames()
        .unwrap();
    assert!(frames
        .files
        .values()
        .all(|p| p.extension().unwrap() == "jpg"));
    let with = |s: SubpixelRefinement| GrayCodeDecoder {
        subpixel: Some(s),
        ..Default::default()
    };
    // The default: pinholes filled where the neighbours' codes, the pixel's
    // own sure bits and the stripe edges around it agree.
    let s = score(
        &truth,
        &mask,
        &GrayCodeDecoder::default().decode(&layout, &frames).unwrap(),
    );
    // Without that pass, and with the looser opt-in code slack instead.
    let alone = score(
        &truth,
        &mask,
        &with(SubpixelRefinement {
            neighbour_consensus: false,
            ..Default::default()
        })
        .decode(&layout, &frames)
        .unwrap(),
    );
    let slack = score(
        &truth,
        &mask,
        &with(SubpixelRefinement {
            neighbour_consensus: false,
            code_slack: 1.0,
            ..Default::default()
        })
        .decode(&layout, &frames)
        .unwrap(),
    );
    for (name, x) in [
        ("default", &s),
        ("no consensus", &alone),
        ("code slack 1", &slack),
    ] {
        eprintln!(
            "{name}: lit {} decoded {:.4} % gross {:.4} %",
            x.lit,
            percent(x.decoded, x.lit),
            percent(x.gross, x.decoded)
        );
    }
    assert!(s.lit > 100_000, "{}", s.lit);
    assert!(s.decoded > alone.decoded, "the consensus fills pinholes");
    let decoded = s.decoded as f64 / s.lit as f64;
    let gross = s.gross as f64 / s.decoded.max(1) as f64;
    assert!(
        decoded >= 0.995,
        "decoded {:.3} % of lit pixels",
        100.0 * decoded
    );
    assert!(gross <= 0.0005, "gross errors {:.4} %", 100.0 * gross);
    // The opt-in slack still fills too (its cost shows on real data).
    assert!(slack.decoded > alone.decoded);
    assert!(slack.gross as f64 <= 0.0005 * slack.decoded as f64);
}
