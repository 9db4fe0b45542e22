//! Checkerboard inner-corner detection.
//!
//! The grid is found from saddle points of the smoothed image, each checked
//! on circles for four alternating sectors ([`crate::saddle`]), and grown
//! from a seed cell one row or column at a time ([`crate::board_grid`]);
//! only a grid of exactly the board's size whose squares alternate is
//! accepted, so a board whose inner corners are cut by the image edge is
//! not found rather than found in part (one whose outer squares alone are
//! cut is found: its inner corners are all there). Where that search finds nothing the `calib-targets`
//! detector (ChESS response + its own grid growing) is tried. Each corner
//! is then refined with the gradient-orthogonality iteration of OpenCV's
//! `cornerSubPix` (Förstner style: at the corner q every gradient g(p) in
//! the window is orthogonal to p − q, so q solves Σ g gᵀ · q = Σ g gᵀ · p).
//!
//! Ordering is canonical: corner `i = r·cols + c`, the column direction runs
//! along the board's `cols` side, the grid is right-handed in the image
//! (columns × rows turns clockwise on screen, as x × y does), and when the
//! board is not symmetric under a half turn (cols + rows odd) corner 0 is the
//! one whose outer corner square is dark, so the same physical corner is
//! index 0 whichever way up the board is. A board with cols + rows even looks
//! the same after a half turn; then corner 0 is the one nearer the image's
//! top-left.

use calib_targets::chessboard::ChessboardParams;
use calib_targets::detect;
use genscan_acquire::frames::Frame;
use image::GrayImage;
use nalgebra::{Matrix2, Point2, Vector2};

use crate::board_grid::{Grid, GridGrower};
use crate::camera_calib::BoardSpec;
use crate::saddle::{Plane, SaddleFinder};
use crate::CalibError;

/// Settings for [`CheckerboardDetector::detect`].
#[derive(Debug, Clone, Copy)]
pub struct CheckerboardDetector {
    /// Half size of the refinement window in pixels (window 2n+1); `None`
    /// picks 0.3 × the smallest corner spacing, clamped to 2..=8. Larger
    /// windows average more noise away but on real photos reach the
    /// neighbouring squares' far edges and the board's margin, and the
    /// iteration then settles pixels away from the corner.
    pub refine_half_window: Option<usize>,
    /// Refinement stops after this many iterations...
    pub max_iterations: usize,
    /// ...or when a corner moves less than this (pixels).
    pub epsilon: f64,
    /// A grid of the board's size missing at most this share of its
    /// corners is completed (see `fill_missing`); more gaps: not found.
    pub max_missing_fraction: f64,
}

impl Default for CheckerboardDetector {
    fn default() -> Self {
        Self {
            refine_half_window: None,
            max_iterations: 30,
            epsilon: 1e-3,
            max_missing_fraction: 0.05,
        }
    }
}

/// Detected corners of one image.
#[derive(Debug, Clone)]
pub struct BoardDetection {
    /// `cols × rows` corners in canonical order.
    pub corners: Vec<Point2<f64>>,
    /// The refinement half window used.
    pub half_window: usize,
}

/// Converts a 0–1 luminance frame to 8 bits for the grid detector.
pub fn frame_to_gray8(f: &Frame) -> GrayImage {
    let data = f
        .data
        .iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    GrayImage::from_raw(f.width, f.height, data).expect("frame size matches data")
}

impl CheckerboardDetector {
    /// Finds the board in a frame; `name` names the image in errors.
    pub fn detect(
        &self,
        frame: &Frame,
        board: &BoardSpec,
        name: &str,
    ) -> Result<BoardDetection, CalibError> {
        let not_found = |detail: String| CalibError::BoardNotFound {
            image: name.to_string(),
            cols: board.cols,
            rows: board.rows,
            detail,
        };
        let grid = match self.saddle_grid(frame, board) {
            Ok(g) => g,
            Err(Miss::Several(count)) => {
                return Err(CalibError::SeveralBoards {
                    image: name.to_string(),
                    cols: board.cols,
                    rows: board.rows,
                    count,
                })
            }
            Err(Miss::NotFound(ours)) => self
                .calib_targets_grid(frame, board)
                .map_err(|theirs| not_found(ours.or(theirs).unwrap_or_default()))?,
        };
        // A filled gap may be extrapolated past the image edge: a corner
        // not in the image was not seen, and the grid is only part of the
        // board.
        let (w, h) = (frame.width as f64, frame.height as f64);
        let outside = grid
            .iter()
            .filter(|p| !(p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0))
            .count();
        if outside > 0 {
            return Err(not_found(format!(
                "; {outside} of its corners would lie outside the image: part of the board is cut off by the image edge"
            )));
        }
        let grid = canonical_order(grid, board, frame);
        let spacing = min_spacing(&grid, board);
        let half = self
            .refine_half_window
            .unwrap_or_else(|| ((0.3 * spacing).floor() as usize).clamp(2, 8));
        let corners: Vec<Point2<f64>> = grid
            .iter()
            .map(|p| refine_corner(frame, *p, half, self.max_iterations, self.epsilon))
            .collect();
        Ok(BoardDetection {
            corners,
            half_window: half,
        })
    }

    /// The board's corners (in board order, not yet canonical) from saddle
    /// points and grid growing; on failure what was seen instead, if
    /// anything worth saying.
    ///
    /// Large images are searched at half size first (the squares of a
    /// board that fills a phone photo are 100+ px, while the test circles
    /// reach 18 px; and a quarter of the pixels is a quarter of the
    /// smoothing, the bulk of the work); the corners are refined at full
    /// size afterwards. Images of 1000–2000 px whose board is not found at
    /// half size (small, far boards) are searched again at full size.
    fn saddle_grid(&self, frame: &Frame, board: &BoardSpec) -> Result<Vec<Point2<f64>>, Miss> {
        let big = frame.width.max(frame.height);
        if big < 1000 {
            return search_plane(&Plane::from_frame(frame), board, 1.0);
        }
        let half = search_plane(&Plane::half_of_frame(frame), board, 2.0);
        if big > 2000 || half.is_ok() {
            return half;
        }
        search_plane(&Plane::from_frame(frame), board, 1.0)
    }

    /// The board's corners from the `calib-targets` detector (ChESS
    /// response + its own grid growing), gaps of a few corners filled.
    fn calib_targets_grid(
        &self,
        frame: &Frame,
        board: &BoardSpec,
    ) -> Result<Vec<Point2<f64>>, Option<String>> {
        let gray = frame_to_gray8(frame);
        let found = detect::detect_chessboard(
            &gray,
            &detect::default_chess_config(),
            &ChessboardParams::default(),
        )
        .map_err(|_| None)?;
        let (mut umin, mut umax, mut vmin, mut vmax) = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
        for c in &found.corners {
            let (u, v) = (c.grid.u as i64, c.grid.v as i64);
            umin = umin.min(u);
            umax = umax.max(u);
            vmin = vmin.min(v);
            vmax = vmax.max(v);
        }
        let (nu, nv) = ((umax - umin + 1) as usize, (vmax - vmin + 1) as usize);
        let n = found.corners.len();
        // The grid grower sometimes misses a corner or two of a full-size
        // grid (small, tilted squares); a few gaps are filled below.
        let fillable =
            n == nu * nv || n as f64 >= (1.0 - self.max_missing_fraction) * (nu * nv) as f64;
        let gaps = |n: usize| {
            Some(format!(
                "; a {nu}x{nv} grid was seen but only {n} of its {} corners could be located (blur, glare or occlusion?)",
                nu * nv
            ))
        };
        let transposed = if (nu, nv) == (board.cols, board.rows) {
            false
        } else if (nu, nv) == (board.rows, board.cols) {
            true
        } else {
            return Err(Some(size_hint(board, nu, nv)));
        };
        if !fillable {
            return Err(gaps(n));
        }
        let mut grid: Vec<Option<Point2<f64>>> = vec![None; board.len()];
        for c in &found.corners {
            let (u, v) = (
                (c.grid.u as i64 - umin) as usize,
                (c.grid.v as i64 - vmin) as usize,
            );
            let (col, row) = if transposed { (v, u) } else { (u, v) };
            grid[row * board.cols + col] =
                Some(Point2::new(c.position.x as f64, c.position.y as f64));
        }
        fill_missing(&grid, board).ok_or_else(|| gaps(n))
    }
}

/// The saddle-point grid search on `work`, an image `scale` times smaller
/// than the frame; corners are returned in frame pixels.
fn search_plane(work: &Plane, board: &BoardSpec, scale: f64) -> Result<Vec<Point2<f64>>, Miss> {
    let (cands, smooth) = SaddleFinder::default().find_smoothed(work);
    let grids = GridGrower::default().grids(&cands, &smooth);
    let fits = |g: &&Grid| {
        (g.width, g.height) == (board.cols, board.rows)
            || (g.width, g.height) == (board.rows, board.cols)
    };
    let boards: Vec<&Grid> = grids.iter().filter(fits).collect();
    match boards.as_slice() {
        [] => Err(Miss::NotFound(
            grids.first().map(|g| size_hint(board, g.width, g.height)),
        )),
        [g] => {
            // Pixel centres: half-size pixel i covers full-size 2i and 2i + 1.
            let at = |i: usize, j: usize| {
                let p = g.points[j * g.width + i];
                Point2::new(
                    scale * p.x + 0.5 * (scale - 1.0),
                    scale * p.y + 0.5 * (scale - 1.0),
                )
            };
            let transposed = g.width != board.cols;
            Ok((0..board.rows)
                .flat_map(|r| {
                    (0..board.cols).map(move |c| if transposed { at(r, c) } else { at(c, r) })
                })
                .collect())
        }
        more => Err(Miss::Several(more.len())),
    }
}

/// Why the saddle-point search gave no board.
enum Miss {
    /// No grid of the board's size; what was seen instead, if anything.
    NotFound(Option<String>),
    /// More than one (how many): which to use is not ours to guess.
    Several(usize),
}

/// Fills grid cells the detector left empty: each from a homography of
/// the nearest found corners (in grid steps; local, so lens distortion
/// hardly biases it), to be refined like the others. `None` when a gap has
/// too few found neighbours.
fn fill_missing(g: &[Option<Point2<f64>>], b: &BoardSpec) -> Option<Vec<Point2<f64>>> {
    let at = |i: usize| (i % b.cols, i / b.cols);
    let mut out = Vec::with_capacity(g.len());
    for (i, p) in g.iter().enumerate() {
        if let Some(p) = p {
            out.push(*p);
            continue;
        }
        let (c, r) = at(i);
        let mut near: Vec<(usize, usize)> = g
            .iter()
            .enumerate()
            .filter(|(_, q)| q.is_some())
            .map(|(j, _)| {
                let (cj, rj) = at(j);
                (cj.abs_diff(c).max(rj.abs_diff(r)), j)
            })
            .filter(|(d, _)| *d <= 2)
            .collect();
        near.sort_unstable();
        if near.len() < 8 {
            return None;
        }
        let (grid_pts, img): (Vec<_>, Vec<_>) = near
            .iter()
            .map(|&(_, j)| {
                let (cj, rj) = at(j);
                (Point2::new(cj as f64, rj as f64), g[j].expect("found"))
            })
            .unzip();
        let h = crate::zhang::homography(&grid_pts, &img).ok()?;
        let q = crate::zhang::apply_h(&h, Point2::new(c as f64, r as f64));
        if !(q.x.is_finite() && q.y.is_finite()) {
            return None;
        }
        out.push(q);
    }
    Some(out)
}

/// The message when the largest grid found (`nu × nv` corners) is not the
/// board given.
fn size_hint(board: &BoardSpec, nu: usize, nv: usize) -> String {
    let (c, r) = (board.cols, board.rows);
    // Name the grid turned as the board was given.
    let (nu, nv) = if (nu > nv) != (c > r) {
        (nv, nu)
    } else {
        (nu, nv)
    };
    let mut s = format!("; the largest grid found has {nu}x{nv} inner corners");
    let fits = |a: usize, b: usize| (nu, nv) == (a, b) || (nu, nv) == (b, a);
    if c >= 2 && r >= 2 && fits(c - 1, r - 1) {
        s += &format!(
            " — did you count squares? A board of {c}x{r} squares has {}x{} inner corners: try --board {}x{}",
            c - 1,
            r - 1,
            c - 1,
            r - 1
        );
    } else if nu * nv > c * r {
        s += &format!(
            " — is the board {nu}x{nv}? try --board {nu}x{nv} (or {nv}x{nu}, the same board turned)"
        );
    } else if nu <= c.max(r) && nv <= c.max(r) {
        s += " — part of the board may be outside the image, blurred or occluded";
    } else {
        s += &format!(" — is the board {nu}x{nv}? try --board {nu}x{nv}");
    }
    s
}

/// Makes the ordering right-handed and, where the board allows, puts index 0
/// at the physical corner with a dark outer square.
fn canonical_order(mut g: Vec<Point2<f64>>, b: &BoardSpec, frame: &Frame) -> Vec<Point2<f64>> {
    let at = |g: &[Point2<f64>], c: usize, r: usize| g[r * b.cols + c];
    let dx = at(&g, b.cols - 1, 0) - at(&g, 0, 0);
    let dy = at(&g, 0, b.rows - 1) - at(&g, 0, 0);
    if dx.x * dy.y - dx.y * dy.x < 0.0 {
        // Mirrored: reverse the columns of every row.
        for r in 0..b.rows {
            g[r * b.cols..(r + 1) * b.cols].reverse();
        }
    }
    let half_turn = |g: &mut Vec<Point2<f64>>| g.reverse();
    if (b.cols + b.rows) % 2 == 1 {
        if !outer_square_is_dark(&g, b, frame) {
            half_turn(&mut g);
        }
    } else {
        let last = g[g.len() - 1];
        if last.x + last.y < g[0].x + g[0].y {
            half_turn(&mut g);
        }
    }
    g
}

/// Whether the corner square outside corner 0 is darker than the one outside
/// the last corner (on a board with cols + rows odd these two differ in
/// colour; the two squares diagonal at one corner never do). Each is read
/// from its diagonal neighbour inside the grid, the square between the
/// first (last) two corners of the first (last) two rows: that one lies
/// between found corners, so it is in the image even where the board's
/// outer squares are cut by the image edge.
fn outer_square_is_dark(g: &[Point2<f64>], b: &BoardSpec, frame: &Frame) -> bool {
    let n = g.len();
    let (p0, pl) = (g[0], g[n - 1]);
    let (ex0, ey0) = (g[1] - p0, g[b.cols] - p0);
    let (exl, eyl) = (pl - g[n - 2], pl - g[n - 1 - b.cols]);
    let in0 = p0 + 0.5 * (g[b.cols + 1] - p0);
    let inl = pl + 0.5 * (g[n - 2 - b.cols] - pl);
    mean_around(frame, in0, ex0, ey0) < mean_around(frame, inl, exl, eyl)
}

fn mean_around(f: &Frame, c: Point2<f64>, ex: Vector2<f64>, ey: Vector2<f64>) -> f64 {
    let mut s = 0.0;
    let mut n = 0.0;
    for i in -2..=2 {
        for j in -2..=2 {
            let p = c + ex * (i as f64 * 0.07) + ey * (j as f64 * 0.07);
            if let Some(v) = bilinear(f, p.x, p.y) {
                s += v;
                n += 1.0;
            }
        }
    }
    if n > 0.0 {
        s / n
    } else {
        0.5
    }
}

/// The smallest distance between neighbouring corners of a grid of `b`
/// (corners in row-major order).
pub fn min_spacing(g: &[Point2<f64>], b: &BoardSpec) -> f64 {
    let mut m = f64::INFINITY;
    for r in 0..b.rows {
        for c in 0..b.cols {
            let p = g[r * b.cols + c];
            if c + 1 < b.cols {
                m = m.min((g[r * b.cols + c + 1] - p).norm());
            }
            if r + 1 < b.rows {
                m = m.min((g[(r + 1) * b.cols + c] - p).norm());
            }
        }
    }
    m
}

/// Bilinear sample; `None` outside the image.
fn bilinear(f: &Frame, x: f64, y: f64) -> Option<f64> {
    if !(x >= 0.0 && y >= 0.0 && x <= (f.width - 1) as f64 && y <= (f.height - 1) as f64) {
        return None;
    }
    // x, y ≥ 0 here: truncation is the floor (and no libm call).
    let (x0, y0) = (x as u32, y as u32);
    let (x1, y1) = ((x0 + 1).min(f.width - 1), (y0 + 1).min(f.height - 1));
    let (ax, ay) = (x - x0 as f64, y - y0 as f64);
    let g = |x, y| f.get(x, y) as f64;
    Some(
        (1.0 - ay) * ((1.0 - ax) * g(x0, y0) + ax * g(x1, y0))
            + ay * ((1.0 - ax) * g(x0, y1) + ax * g(x1, y1)),
    )
}

/// Sub-pixel corner position by the gradient-orthogonality iteration (the
/// method of OpenCV's `cornerSubPix`): the patch around the current
/// estimate is resampled bilinearly, its gradients weighted by
/// exp(−(x² + y²)) over the window normalised to [−1, 1]², and the estimate
/// moved to the solution of Σ w g gᵀ · q = Σ w g gᵀ · p.
pub fn refine_corner(
    f: &Frame,
    start: Point2<f64>,
    half: usize,
    max_iter: usize,
    eps: f64,
) -> Point2<f64> {
    let h = half as i64;
    let side = 2 * half + 3;
    // The Gaussian weights over the window, and the resampled patch (one
    // pixel wider each side for the central differences): every sample of
    // an iteration shares q's sub-pixel offset, so neighbouring patch
    // samples are the bilinear values one pixel apart.
    let weights: Vec<f64> = (-h..=h)
        .flat_map(|j| {
            (-h..=h).map(move |i| {
                let (nx, ny) = (i as f64 / h as f64, j as f64 / h as f64);
                (-(nx * nx + ny * ny)).exp()
            })
        })
        .collect();
    let mut patch: Vec<Option<f64>> = vec![None; side * side];
    let mut q = start;
    for _ in 0..max_iter {
        for (k, slot) in patch.iter_mut().enumerate() {
            let (i, j) = ((k % side) as i64 - h - 1, (k / side) as i64 - h - 1);
            *slot = bilinear(f, q.x + i as f64, q.y + j as f64);
        }
        let at = |i: i64, j: i64| patch[((j + h + 1) as usize) * side + (i + h + 1) as usize];
        let mut a = Matrix2::zeros();
        let mut bv = Vector2::zeros();
        for j in -h..=h {
            for i in -h..=h {
                let (Some(l), Some(r), Some(u), Some(d)) =
                    (at(i - 1, j), at(i + 1, j), at(i, j - 1), at(i, j + 1))
                else {
                    continue;
                };
                let g = Vector2::new(0.5 * (r - l), 0.5 * (d - u));
                let w = weights[((j + h) * (2 * h + 1) + i + h) as usize];
                let ggt = g * g.transpose() * w;
                a += ggt;
                // Offsets relative to q keep the numbers small.
                bv += ggt * Vector2::new(i as f64, j as f64);
            }
        }
        let Some(ai) = a.try_inverse() else { break };
        let step = ai * bv;
        if !step.iter().all(|v| v.is_finite()) || step.norm() > half as f64 {
            break;
        }
        q += step;
        if step.norm() < eps {
            break;
        }
    }
    // Never wander further than the window from the detector's estimate.
    if (q - start).norm() > half as f64 {
        start
    } else {
        q
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::Camera;
    use crate::Pose;
    use nalgebra::{Point3, Vector3};

    /// Renders a checkerboard of `b` (inner corners) through `cam` at `pose`
    /// with 4×4 supersampling; outer squares included. Square (i, j) with
    /// i + j even is dark, so the square outside corner 0 is dark.
    pub fn render_board(cam: &Camera, pose: &Pose, b: &BoardSpec) -> Frame {
        let n = 4;
        let inv = pose.inverse();
        let (w, h) = (cam.width, cam.height);
        let mut data = vec![0.0f32; (w * h) as usize];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for sy in 0..n {
                    for sx in 0..n {
                        let px = Point2::new(
                            x as f64 - 0.5 + (sx as f64 + 0.5) / n as f64,
                            y as f64 - 0.5 + (sy as f64 + 0.5) / n as f64,
                        );
                        let Ok(ray) = cam.unproject(px) else { continue };
                        // Ray in board frame, intersect z = 0.
                        let o = inv.apply(&Point3::origin());
                        let d: Vector3<f64> = inv.apply_vector(&ray);
                        if d.z.abs() < 1e-12 {
                            continue;
                        }
                        let t = -o.z / d.z;
                        let p = o + d * t;
                        let (u, v) = (p.x / b.square + 1.0, p.y / b.square + 1.0);
                        let inside = u >= 0.0
                            && v >= 0.0
                            && u < (b.cols + 1) as f64
                            && v < (b.rows + 1) as f64;
                        let val = if !inside {
                            0.85
                        } else if (u.floor() as i64 + v.floor() as i64) % 2 == 0 {
                            0.1
                        } else {
                            0.9
                        };
                        acc += val;
                    }
                }
                data[(y * w + x) as usize] = (acc / (n * n) as f64) as f32;
            }
        }
        Frame {
            width: w,
            height: h,
            bit_depth: 8,
            data,
        }
    }

    fn cam() -> Camera {
        Camera::new(320, 240, 300.0, 300.0, 159.5, 119.5)
    }

    fn truth(cam: &Camera, pose: &Pose, b: &BoardSpec) -> Vec<Point2<f64>> {
        b.object_points()
            .iter()
            .map(|p| cam.project(&pose.apply(p)).unwrap())
            .collect()
    }

    fn pose_for(b: &BoardSpec, angle: f64, tilt: f64) -> Pose {
        let c = Vector3::new(
            (b.cols - 1) as f64 * b.square / 2.0,
            (b.rows - 1) as f64 * b.square / 2.0,
            0.0,
        );
        let rot = nalgebra::Rotation3::new(Vector3::new(tilt, 0.1, angle));
        Pose::new(*rot.matrix(), Vector3::new(3.0, -2.0, 330.0) - rot * c)
    }

    #[test]
    fn finds_and_refines_rendered_board() {
        let b = BoardSpec::new(7, 6, 25.0).unwrap();
        let c = cam();
        let pose = pose_for(&b, 0.15, 0.3);
        let f = render_board(&c, &pose, &b);
        let d = CheckerboardDetector::default()
            .detect(&f, &b, "render")
            .unwrap();
        let t = truth(&c, &pose, &b);
        let worst = d
            .corners
            .iter()
            .zip(&t)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(worst < 0.1, "worst corner error {worst} px");
    }

    #[test]
    fn half_turn_keeps_physical_corner_zero_on_asymmetric_board() {
        let b = BoardSpec::new(7, 6, 25.0).unwrap(); // 7 + 6 odd: not half-turn symmetric
        let c = cam();
        for angle in [0.1, 0.1 + std::f64::consts::PI, 1.5, -1.6] {
            let pose = pose_for(&b, angle, 0.2);
            let f = render_board(&c, &pose, &b);
            let d = CheckerboardDetector::default()
                .detect(&f, &b, "render")
                .unwrap();
            let t = truth(&c, &pose, &b);
            assert!(
                (d.corners[0] - t[0]).norm() < 0.2,
                "angle {angle}: corner 0 at {} not {}",
                d.corners[0],
                t[0]
            );
            assert!((d.corners[8] - t[8]).norm() < 0.2);
        }
    }

    #[test]
    fn a_smaller_board_size_names_the_grid_seen() {
        let b = BoardSpec::new(9, 6, 20.0).unwrap();
        let c = cam();
        let f = render_board(&c, &pose_for(&b, 0.1, 0.2), &b);
        let wrong = BoardSpec::new(8, 6, 20.0).unwrap();
        let e = CheckerboardDetector::default()
            .detect(&f, &wrong, "photo.jpg")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("photo.jpg") && e.contains("9x6 inner corners") && e.contains("--board 9x6"),
            "{e}"
        );
        assert!(!e.contains("labelled"), "{e}");
    }

    #[test]
    fn two_boards_in_one_photo_are_refused() {
        let b = BoardSpec::new(7, 6, 25.0).unwrap();
        let c = cam();
        let one = render_board(&c, &pose_for(&b, 0.1, 0.2), &b);
        let two = render_board(&c, &pose_for(&b, -0.2, 0.3), &b);
        let (w, h) = (c.width as usize, c.height as usize);
        let mut data = Vec::with_capacity(2 * w * h);
        for y in 0..h {
            data.extend_from_slice(&one.data[y * w..(y + 1) * w]);
            data.extend_from_slice(&two.data[y * w..(y + 1) * w]);
        }
        let both = Frame {
            width: 2 * c.width,
            height: c.height,
            bit_depth: 8,
            data,
        };
        let e = CheckerboardDetector::default()
            .detect(&both, &b, "pair.png")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("pair.png") && e.contains("2 7x6 checkerboards"),
            "{e}"
        );
    }

    #[test]
    fn counting_squares_gets_a_hint() {
        let b = BoardSpec::new(7, 6, 25.0).unwrap();
        let c = cam();
        let f = render_board(&c, &pose_for(&b, 0.1, 0.2), &b);
        let wrong = BoardSpec::new(8, 7, 25.0).unwrap();
        let e = CheckerboardDetector::default()
            .detect(&f, &wrong, "view3.png")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("view3.png") && e.contains("8x7") && e.contains("--board 7x6"),
            "{e}"
        );
        // A swapped size is the same board: it is found, columns along the given side.
        let swapped = BoardSpec::new(6, 7, 25.0).unwrap();
        let d = CheckerboardDetector::default()
            .detect(&f, &swapped, "v")
            .unwrap();
        assert_eq!(d.corners.len(), 42);
    }

    #[test]
    fn missing_corners_are_filled_and_refined() {
        let c = cam();
        let b = BoardSpec::new(9, 6, 20.0).unwrap();
        let pose = pose_for(&b, 0.3, 0.35);
        let frame = render_board(&c, &pose, &b);
        let want = truth(&c, &pose, &b);
        let mut grid: Vec<Option<Point2<f64>>> = want
            .iter()
            .map(|p| Some(Point2::new(p.x + 0.3, p.y - 0.2)))
            .collect();
        // An inner gap and one at the grid's corner.
        grid[2 * 9 + 4] = None;
        grid[0] = None;
        let filled = fill_missing(&grid, &b).unwrap();
        for i in [0, 2 * 9 + 4] {
            let q = refine_corner(&frame, filled[i], 4, 30, 1e-3);
            assert!((q - want[i]).norm() < 0.1, "corner {i}: {q} vs {}", want[i]);
        }
        // A gap without 8 found neighbours within two steps is refused.
        let mut sparse = vec![None; b.len()];
        sparse[0] = grid[1];
        assert!(fill_missing(&sparse, &b).is_none());
    }

    #[test]
    fn blank_image_is_not_found() {
        let f = Frame {
            width: 160,
            height: 120,
            bit_depth: 8,
            data: vec![0.5; 160 * 120],
        };
        let b = BoardSpec::new(9, 6, 25.0).unwrap();
        let e = CheckerboardDetector::default()
            .detect(&f, &b, "blank.png")
            .unwrap_err()
            .to_string();
        assert!(e.contains("blank.png") && e.contains("9x6"), "{e}");
    }
}
