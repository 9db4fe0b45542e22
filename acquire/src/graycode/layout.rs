//! Gray-code pattern layouts: which frame shows which bit of which axis.
//!
//! A projector of width W needs N = ceil(log2 W) column bits (and likewise
//! rows); a layout may project more (another tool's 11 row bits for 800
//! rows). Column x is encoded as the reflected binary Gray code (or plain
//! binary) of `x + offset`, where the optional centring offset
//! `(2^N − W) / 2` puts the code's symmetric middle on the projector's
//! middle column. Bit 0 is the most significant (the coarsest stripes),
//! whatever order the frames were captured in.

use serde::{Deserialize, Serialize};

use crate::AcquireError;

/// A projector axis: columns (codes vary along x) or rows (along y).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    Column,
    Row,
}

/// What one captured frame shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(tag = "role", rename_all = "lowercase")]
pub enum FrameRole {
    /// Projector all on.
    White,
    /// Projector all off.
    Black,
    /// One bit plane of one axis, or its inverse. `bit` 0 is the MSB.
    Pattern { axis: Axis, bit: u32, inverse: bool },
}

/// Frame orders that are built in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LayoutOrder {
    /// OpenCV's `structured_light::GrayCodePattern`: columns then rows, MSB
    /// first, each pattern followed by its inverse; then white, then black.
    #[default]
    Opencv,
    /// genscan's own: white, black, then columns then rows, MSB first, each
    /// pattern followed by its inverse.
    Genscan,
}

/// The order bits were captured in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BitOrder {
    /// Coarsest stripes first.
    #[default]
    Msb,
    /// Finest stripes first.
    Lsb,
}

/// How coordinates are coded in the bit planes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Code {
    /// Reflected binary Gray code: neighbours differ in one bit.
    #[default]
    Gray,
    /// Plain binary.
    Binary,
}

/// The full description of a Gray-code sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct GrayCodeLayout {
    pub projector_width: u32,
    pub projector_height: u32,
    pub order: LayoutOrder,
    /// Whether row codes are projected (column codes always are).
    pub rows: bool,
    /// Whether the all-white and all-black frames are part of the capture.
    pub white_black: bool,
    /// Whether codes are centred: `x + (2^N − W)/2` is encoded.
    pub centred: bool,
    /// Bits projected per axis (columns, rows); `None`: ceil(log2 extent).
    pub bits: [Option<u32>; 2],
    /// The order bits were captured in.
    pub bit_order: BitOrder,
    /// Gray or plain binary coding.
    pub code: Code,
    /// Whether each pattern is followed by its inverse. Without inverses a
    /// bit is read against the mean of the white and black frames.
    pub inverses: bool,
}

impl GrayCodeLayout {
    /// OpenCV's layout for a projector of the given size (both axes,
    /// white/black frames, no centring).
    pub fn opencv(width: u32, height: u32) -> Self {
        Self {
            projector_width: width,
            projector_height: height,
            order: LayoutOrder::Opencv,
            rows: true,
            white_black: true,
            centred: false,
            bits: [None, None],
            bit_order: BitOrder::Msb,
            code: Code::Gray,
            inverses: true,
        }
    }

    /// The fewest bits that code every coordinate of an axis: ceil(log2 extent).
    pub fn min_bits(&self, axis: Axis) -> u32 {
        let n = self.extent(axis);
        32 - (n - 1).leading_zeros()
    }

    pub fn validate(&self) -> Result<(), AcquireError> {
        if self.projector_width < 2 || self.projector_height < 2 {
            return Err(AcquireError::Layout(format!(
                "projector size {}x{} must be at least 2x2",
                self.projector_width, self.projector_height
            )));
        }
        if self.projector_width > 1 << 16 || self.projector_height > 1 << 16 {
            return Err(AcquireError::Layout(format!(
                "projector size {}x{} is larger than 65536",
                self.projector_width, self.projector_height
            )));
        }
        for axis in self.axes() {
            let (n, min) = (self.bits(axis), self.min_bits(axis));
            if n < min || n > 24 {
                return Err(AcquireError::Layout(format!(
                    "{n} {} bits: a {} of {} pixels needs {min} to 24",
                    axis_name(axis),
                    axis_name(axis),
                    self.extent(axis)
                )));
            }
        }
        if !self.inverses && !self.white_black {
            return Err(AcquireError::Layout(
                "a layout without inverse frames needs the white and black frames (each bit is \
                 read against their mean)"
                    .into(),
            ));
        }
        Ok(())
    }

    /// Projector extent along an axis.
    pub fn extent(&self, axis: Axis) -> u32 {
        match axis {
            Axis::Column => self.projector_width,
            Axis::Row => self.projector_height,
        }
    }

    /// Number of bits for an axis: as set, else ceil(log2 extent).
    pub fn bits(&self, axis: Axis) -> u32 {
        let i = match axis {
            Axis::Column => 0,
            Axis::Row => 1,
        };
        self.bits[i].unwrap_or_else(|| self.min_bits(axis))
    }

    /// The centring offset for an axis (0 when not centred).
    pub fn offset(&self, axis: Axis) -> u32 {
        if self.centred {
            ((1u32 << self.bits(axis)) - self.extent(axis)) / 2
        } else {
            0
        }
    }

    /// The axes projected, columns first.
    pub fn axes(&self) -> Vec<Axis> {
        if self.rows {
            vec![Axis::Column, Axis::Row]
        } else {
            vec![Axis::Column]
        }
    }

    /// Every frame's role, in capture order.
    pub fn frames(&self) -> Vec<FrameRole> {
        let mut patterns = Vec::new();
        let inverses: &[bool] = if self.inverses {
            &[false, true]
        } else {
            &[false]
        };
        for axis in self.axes() {
            let n = self.bits(axis);
            for k in 0..n {
                let bit = match self.bit_order {
                    BitOrder::Msb => k,
                    BitOrder::Lsb => n - 1 - k,
                };
                for &inverse in inverses {
                    patterns.push(FrameRole::Pattern { axis, bit, inverse });
                }
            }
        }
        let wb = if self.white_black {
            vec![FrameRole::White, FrameRole::Black]
        } else {
            vec![]
        };
        match self.order {
            LayoutOrder::Opencv => patterns.into_iter().chain(wb).collect(),
            LayoutOrder::Genscan => wb.into_iter().chain(patterns).collect(),
        }
    }

    /// The code of a projector coordinate (with the offset applied): its
    /// Gray code, or the coordinate itself for plain binary.
    pub fn gray(&self, axis: Axis, coord: u32) -> u32 {
        let c = coord + self.offset(axis);
        match self.code {
            Code::Gray => c ^ (c >> 1),
            Code::Binary => c,
        }
    }

    /// Inverse of [`GrayCodeLayout::gray`]: the projector coordinate of a
    /// code (may fall outside the projector for invalid codes).
    pub fn decode(&self, axis: Axis, gray: u32) -> i64 {
        let mut b = gray;
        if self.code == Code::Gray {
            let mut shift = 1;
            while shift < 32 {
                b ^= b >> shift;
                shift <<= 1;
            }
        }
        b as i64 - self.offset(axis) as i64
    }

    /// Whether the projector pixel (x, y) is lit in the frame with `role`.
    pub fn is_lit(&self, role: FrameRole, x: u32, y: u32) -> bool {
        match role {
            FrameRole::White => true,
            FrameRole::Black => false,
            FrameRole::Pattern { axis, bit, inverse } => {
                let n = self.bits(axis);
                let coord = match axis {
                    Axis::Column => x,
                    Axis::Row => y,
                };
                let on = (self.gray(axis, coord) >> (n - 1 - bit)) & 1 == 1;
                on != inverse
            }
        }
    }
}

/// An axis in words.
pub(crate) fn axis_name(axis: Axis) -> &'static str {
    match axis {
        Axis::Column => "column",
        Axis::Row => "row",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn other_tools_layouts() {
        let mut l = GrayCodeLayout::opencv(1280, 800);
        l.bits = [None, Some(11)];
        l.bit_order = BitOrder::Lsb;
        l.white_black = false;
        assert_eq!(l.bits(Axis::Row), 11);
        let f = l.frames();
        assert_eq!(f.len(), 44);
        assert_eq!(
            f[0],
            FrameRole::Pattern {
                axis: Axis::Column,
                bit: 10,
                inverse: false
            }
        );
        assert_eq!(
            f[21],
            FrameRole::Pattern {
                axis: Axis::Column,
                bit: 0,
                inverse: true
            }
        );
        l.validate().unwrap();
        // Row 799 < 1024: the 11-bit code's top bit is never lit.
        assert_eq!(
            f[42],
            FrameRole::Pattern {
                axis: Axis::Row,
                bit: 0,
                inverse: false
            }
        );
        assert!((0..800).all(|y| !l.is_lit(f[42], 0, y)));
        l.bits = [Some(10), None];
        let e = l.validate().unwrap_err().to_string();
        assert!(
            e.contains("10 column bits: a column of 1280 pixels needs 11"),
            "{e}"
        );
        let mut b = GrayCodeLayout::opencv(1000, 600);
        b.code = Code::Binary;
        b.inverses = false;
        assert_eq!(b.frames().len(), 10 + 10 + 2);
        for x in 0..1000 {
            assert_eq!(b.gray(Axis::Column, x), x);
            assert_eq!(b.decode(Axis::Column, x), x as i64);
        }
        b.white_black = false;
        assert!(b
            .validate()
            .unwrap_err()
            .to_string()
            .contains("white and black"));
    }

    #[test]
    fn bit_counts_and_offsets() {
        let l = GrayCodeLayout::opencv(1024, 768);
        assert_eq!(l.bits(Axis::Column), 10);
        assert_eq!(l.bits(Axis::Row), 10);
        assert_eq!(l.frames().len(), 42);
        let mut c = GrayCodeLayout::opencv(1280, 800);
        assert_eq!(c.bits(Axis::Column), 11);
        assert_eq!(c.frames().len(), 44);
        c.centred = true;
        assert_eq!(c.offset(Axis::Column), (2048 - 1280) / 2);
    }

    #[test]
    fn gray_decode_round_trip_and_single_bit_steps() {
        let mut l = GrayCodeLayout::opencv(1280, 800);
        for centred in [false, true] {
            l.centred = centred;
            for x in 0..1280 {
                assert_eq!(l.decode(Axis::Column, l.gray(Axis::Column, x)), x as i64);
                if x > 0 {
                    let d = l.gray(Axis::Column, x) ^ l.gray(Axis::Column, x - 1);
                    assert_eq!(d.count_ones(), 1);
                }
            }
        }
    }

    #[test]
    fn opencv_order_puts_white_black_last() {
        let l = GrayCodeLayout::opencv(1024, 768);
        let f = l.frames();
        assert_eq!(
            f[0],
            FrameRole::Pattern {
                axis: Axis::Column,
                bit: 0,
                inverse: false
            }
        );
        assert_eq!(
            f[1],
            FrameRole::Pattern {
                axis: Axis::Column,
                bit: 0,
                inverse: true
            }
        );
        assert_eq!(
            f[20],
            FrameRole::Pattern {
                axis: Axis::Row,
                bit: 0,
                inverse: false
            }
        );
        assert_eq!(f[40], FrameRole::White);
        assert_eq!(f[41], FrameRole::Black);
    }
}
