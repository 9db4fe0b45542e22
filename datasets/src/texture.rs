//! Albedo textures on a surface's (u, v) coordinates in millimetres:
//! printed checkerboards and fiducial squares.

use serde::{Deserialize, Serialize};

/// A printed texture. The albedo replaces the surface's plain albedo where
/// the print is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Texture {
    /// An unbounded checkerboard of `square`-millimetre squares whose corner
    /// grid passes through `origin`.
    Checker {
        square: f64,
        #[serde(default)]
        origin: [f64; 2],
        #[serde(default = "dark")]
        dark: f64,
        #[serde(default = "light")]
        light: f64,
    },
    /// A finite board: `corners = [cols, rows]` inner corners of `square`
    /// millimetre squares, centred on the origin, inside a white margin of
    /// one square. Inner corner (i, j) sits at
    /// `((i − (cols−1)/2)·square, (j − (rows−1)/2)·square)`.
    Board {
        corners: [u32; 2],
        square: f64,
        #[serde(default = "dark")]
        dark: f64,
        #[serde(default = "light")]
        light: f64,
    },
    /// Four dark squares of side `square` inside the corners of a
    /// `size[0] × size[1]` rectangle centred at `center`; the rectangle's
    /// corners are the squares' outer corners.
    Fiducials {
        size: [f64; 2],
        square: f64,
        #[serde(default)]
        center: [f64; 2],
        #[serde(default = "dark")]
        dark: f64,
    },
}

fn dark() -> f64 {
    0.05
}
fn light() -> f64 {
    0.85
}

impl Texture {
    /// The albedo at `uv`, or `base` where the texture prints nothing.
    pub fn albedo(&self, uv: [f64; 2], base: f64) -> f64 {
        match *self {
            Texture::Checker {
                square,
                origin,
                dark,
                light,
            } => {
                let i = ((uv[0] - origin[0]) / square).floor() as i64;
                let j = ((uv[1] - origin[1]) / square).floor() as i64;
                if (i + j).rem_euclid(2) == 0 {
                    dark
                } else {
                    light
                }
            }
            Texture::Board {
                corners,
                square,
                dark,
                light,
            } => {
                // Squares span corners+1 in each direction; the corner grid is
                // centred on the origin.
                let half = [
                    (corners[0] as f64 + 1.0) * square / 2.0,
                    (corners[1] as f64 + 1.0) * square / 2.0,
                ];
                if uv[0].abs() > half[0] || uv[1].abs() > half[1] {
                    return light;
                }
                let i = ((uv[0] + half[0]) / square).floor() as i64;
                let j = ((uv[1] + half[1]) / square).floor() as i64;
                if (i + j).rem_euclid(2) == 0 {
                    dark
                } else {
                    light
                }
            }
            Texture::Fiducials {
                size,
                square,
                center,
                dark,
            } => {
                let x = (uv[0] - center[0]).abs();
                let y = (uv[1] - center[1]).abs();
                let (hx, hy) = (size[0] / 2.0, size[1] / 2.0);
                if x <= hx && x >= hx - square && y <= hy && y >= hy - square {
                    dark
                } else {
                    base
                }
            }
        }
    }

    /// Checks the numbers; `field` names the texture in the message.
    pub fn validate(&self, field: &str) -> Result<(), crate::DatasetError> {
        let bad = |m: String| crate::DatasetError::invalid(field, m);
        let albedo_ok = |a: f64| (0.0..=1.0).contains(&a);
        match *self {
            Texture::Checker {
                square,
                dark,
                light,
                ..
            }
            | Texture::Board {
                square,
                dark,
                light,
                ..
            } => {
                if !(square > 0.0 && square.is_finite()) {
                    return Err(bad(format!("square = {square} must be > 0")));
                }
                if !albedo_ok(dark) || !albedo_ok(light) {
                    return Err(bad(format!(
                        "albedos dark = {dark}, light = {light} must be in 0..=1"
                    )));
                }
                if let Texture::Board { corners, .. } = self {
                    if corners[0] < 2 || corners[1] < 2 {
                        return Err(bad(format!(
                            "corners = {corners:?}: a board needs at least 2×2 inner corners"
                        )));
                    }
                }
            }
            Texture::Fiducials {
                size, square, dark, ..
            } => {
                if !(square > 0.0 && 2.0 * square < size[0].min(size[1])) {
                    return Err(bad(format!(
                        "square = {square} must be > 0 and fit twice in size {size:?}"
                    )));
                }
                if !albedo_ok(dark) {
                    return Err(bad(format!("dark = {dark} must be in 0..=1")));
                }
            }
        }
        Ok(())
    }

    /// The board's inner corners in its (u, v) plane, row-major (rows of
    /// `cols` corners), for [`Texture::Board`].
    pub fn board_corners(&self) -> Option<Vec<[f64; 2]>> {
        match *self {
            Texture::Board {
                corners, square, ..
            } => {
                let (c, r) = (corners[0], corners[1]);
                let mut out = Vec::with_capacity((c * r) as usize);
                for j in 0..r {
                    for i in 0..c {
                        out.push([
                            (i as f64 - (c as f64 - 1.0) / 2.0) * square,
                            (j as f64 - (r as f64 - 1.0) / 2.0) * square,
                        ]);
                    }
                }
                Some(out)
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn board_corners_sit_where_squares_meet() {
        let t = Texture::Board {
            corners: [4, 3],
            square: 10.0,
            dark: 0.0,
            light: 1.0,
        };
        for c in t.board_corners().unwrap() {
            let e = 1e-6;
            let a = t.albedo([c[0] - e, c[1] - e], 0.5);
            let b = t.albedo([c[0] + e, c[1] - e], 0.5);
            let d = t.albedo([c[0] + e, c[1] + e], 0.5);
            assert_ne!(a, b);
            assert_eq!(a, d);
        }
    }
}
