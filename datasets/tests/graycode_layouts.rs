//! A capture rendered in another tool's layout (11 + 11 bits for a
//! 1280 × 800 projector, LSB first, no white/black, frames named by axis,
//! bit and inverse) is described by a few manifest lines and decodes to
//! exactly the codes of the same frames read in the native layout order.

use genscan_acquire::graycode::{BitOrder, GrayCodeDecoder};
use genscan_acquire::{Capture, FrameRole};
use genscan_datasets::{presets, render_kind, Kind};

#[test]
fn another_tools_layout_decodes_from_a_three_line_description() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = presets::scene("sphere-on-desk")
        .unwrap()
        .with_size(200, 150);
    scene.projector.as_mut().unwrap().size = [1280, 800];
    scene.graycode.bits = Some([11, 11]);
    scene.graycode.bit_order = BitOrder::Lsb;
    scene.graycode.white_black = false;
    render_kind(Kind::Graycode, &scene, dir.path()).unwrap();
    let native = Capture::open(dir.path()).unwrap();
    let (layout, frames) = native.graycode_frames().unwrap();
    assert_eq!(frames.files.len(), 44);
    let d = GrayCodeDecoder::default();
    let (a, warnings) = d.decode_checked(&layout, &frames).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert!(a.stats.decoded > 10_000, "{:?}", a.stats);

    // The same images under another tool's names, in a folder of their own.
    let other = tempfile::tempdir().unwrap();
    for (role, file) in &frames.files {
        let FrameRole::Pattern { axis, bit, inverse } = *role else {
            panic!("no white/black frames")
        };
        let name = format!(
            "scan_[{:02}-{:02}-{:02}]_img.png",
            (axis == genscan_acquire::Axis::Row) as u8,
            10 - bit,
            inverse as u8
        );
        std::fs::copy(file, other.path().join(name)).unwrap();
    }
    std::fs::write(
        other.path().join("capture.toml"),
        "format = \"genscan-capture\"\nversion = 1\nkind = \"graycode\"\n[graycode]\n\
         projector = [1280, 800]\nbits = [11, 11]\nwhite_black = false\n\
         names = \"scan_[{axis:00|01}-{bit:lsb}-{inverse:00|01}]_img.png\"\n",
    )
    .unwrap();
    let (l2, f2) = Capture::open(other.path())
        .unwrap()
        .graycode_frames()
        .unwrap();
    let b = d.decode(&l2, &f2).unwrap();
    let same = |x: &[f32], y: &[f32]| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits());
    assert!(same(&a.column, &b.column));
    assert!(same(a.row.as_ref().unwrap(), b.row.as_ref().unwrap()));
}
