//! The images a projector shows: one per frame role of a layout.

use image::{GrayImage, ImageBuffer, Luma};

use super::{FrameRole, GrayCodeLayout};

/// The 8-bit projector image for a role (255 lit, 0 dark), projector-sized.
pub fn pattern_image(layout: &GrayCodeLayout, role: FrameRole) -> GrayImage {
    GrayImage::from_fn(layout.projector_width, layout.projector_height, |x, y| {
        Luma([if layout.is_lit(role, x, y) { 255 } else { 0 }])
    })
}

/// The 16-bit projector image for a role (65535 lit, 0 dark).
pub fn pattern_image_16(
    layout: &GrayCodeLayout,
    role: FrameRole,
) -> ImageBuffer<Luma<u16>, Vec<u16>> {
    ImageBuffer::from_fn(layout.projector_width, layout.projector_height, |x, y| {
        Luma([if layout.is_lit(role, x, y) {
            u16::MAX
        } else {
            0
        }])
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graycode::Axis;

    #[test]
    fn patterns_and_inverses_are_complementary_and_decode() {
        let mut l = GrayCodeLayout::opencv(20, 6);
        l.centred = true;
        let frames = l.frames();
        let imgs: Vec<GrayImage> = frames.iter().map(|r| pattern_image(&l, *r)).collect();
        for x in 0..20 {
            let mut g = 0u32;
            for (k, r) in frames.iter().enumerate() {
                if let FrameRole::Pattern {
                    axis: Axis::Column,
                    inverse: false,
                    ..
                } = r
                {
                    let p = imgs[k].get_pixel(x, 3).0[0];
                    let q = imgs[k + 1].get_pixel(x, 3).0[0];
                    assert_eq!(p as u32 + q as u32, 255);
                    g = (g << 1) | (p > q) as u32;
                }
            }
            assert_eq!(l.decode(Axis::Column, g), x as i64);
        }
    }
}
