//! Growing a checkerboard's corner grid from saddle candidates.
//!
//! A seed corner and its nearest neighbours along its two lines make a 2×2
//! cell; the rectangle then grows a whole row or column at a time, each new
//! corner predicted by linear extrapolation from the two before it (which
//! follows perspective and lens bending closely over one square) and
//! accepted only when it lies near the prediction and its own lines run
//! along the grid. A board's inner-corner grid ends where its outer squares
//! meet the white margin: there the X-junctions stop, and so does the
//! growth. The grid found is then checked: every pair of neighbouring
//! squares must alternate dark/bright.

use nalgebra::{Point2, Vector2};

use crate::saddle::{ring_at, Candidate, Plane};

/// A grown rectangular grid: `width × height` corners, row-major, with the
/// candidate index of each (`None` for a corner found by probing).
#[derive(Debug, Clone)]
pub struct Grid {
    pub width: usize,
    pub height: usize,
    pub points: Vec<Point2<f64>>,
}

/// Bucketed candidate positions for neighbour queries.
struct Buckets {
    cell: f64,
    nx: usize,
    ny: usize,
    items: Vec<Vec<usize>>,
}

impl Buckets {
    fn new(c: &[Candidate], w: usize, h: usize) -> Self {
        let cell = 16.0;
        let (nx, ny) = (w / 16 + 1, h / 16 + 1);
        let mut items = vec![Vec::new(); nx * ny];
        for (i, k) in c.iter().enumerate() {
            let (bx, by) = ((k.pos.x / cell) as usize, (k.pos.y / cell) as usize);
            items[by.min(ny - 1) * nx + bx.min(nx - 1)].push(i);
        }
        Self {
            cell,
            nx,
            ny,
            items,
        }
    }

    /// Candidates within `r` of `p`.
    fn near(&self, p: Point2<f64>, r: f64, out: &mut Vec<usize>) {
        out.clear();
        let lo = |v: f64| ((v - r) / self.cell).floor().max(0.0) as usize;
        let hi = |v: f64, n: usize| (((v + r) / self.cell).floor().max(0.0) as usize).min(n - 1);
        if p.x + r < 0.0 || p.y + r < 0.0 {
            return;
        }
        for by in lo(p.y)..=hi(p.y, self.ny) {
            for bx in lo(p.x)..=hi(p.x, self.nx) {
                out.extend_from_slice(&self.items[by * self.nx + bx]);
            }
        }
    }
}

/// The step from `a` to the next corner after `c`, `b`, `a` along a grid
/// line: the last step turned and scaled as the step before it was
/// (complex ratio (a−b)/(b−c), so a perspective shrink and a bend by lens
/// distortion carry on), within bounds; the last step alone without `c`.
fn next_step(a: Point2<f64>, b: Point2<f64>, c: Option<Point2<f64>>) -> Vector2<f64> {
    let last = a - b;
    let Some(c) = c else { return last };
    let prev = b - c;
    let n = prev.norm_squared();
    if n < 1e-12 {
        return last;
    }
    // q = last / prev as complex numbers.
    let (qr, qi) = (
        (last.x * prev.x + last.y * prev.y) / n,
        (last.y * prev.x - last.x * prev.y) / n,
    );
    let (mag, ang) = (qr.hypot(qi).clamp(0.5, 2.0), qi.atan2(qr).clamp(-0.5, 0.5));
    let (qr, qi) = (mag * ang.cos(), mag * ang.sin());
    Vector2::new(last.x * qr - last.y * qi, last.x * qi + last.y * qr)
}

/// Whether `d` (unit) runs along one of the lines (within ~18°).
fn along(lines: &[Vector2<f64>; 2], d: Vector2<f64>) -> bool {
    lines.iter().any(|l| l.dot(&d).abs() > 0.95)
}

/// Settings of the grid growing.
#[derive(Debug, Clone, Copy)]
pub struct GridGrower {
    /// A corner is accepted within this share of the local square size of
    /// its prediction.
    pub tolerance: f64,
    /// Seeds tried at most (strongest candidates first).
    pub max_seeds: usize,
}

impl Default for GridGrower {
    fn default() -> Self {
        Self {
            tolerance: 0.35,
            max_seeds: 400,
        }
    }
}

/// The growing state: a rectangle of corners in grid coordinates.
struct Growth<'a> {
    cands: &'a [Candidate],
    buckets: &'a Buckets,
    smooth: &'a Plane,
    tolerance: f64,
    /// rows[j][i]
    rows: Vec<Vec<Point2<f64>>>,
    used: Vec<usize>,
    scratch: Vec<usize>,
}

impl Growth<'_> {
    /// The best candidate for a corner predicted at `pred`, coming from
    /// `from` (the grid neighbour it continues).
    fn pick(&mut self, pred: Point2<f64>, from: Point2<f64>, step: f64) -> Option<usize> {
        let r = self.tolerance * step;
        let mut near = std::mem::take(&mut self.scratch);
        self.buckets.near(pred, r, &mut near);
        let mut best: Option<(f64, usize)> = None;
        for &i in &near {
            let c = &self.cands[i];
            let d = (c.pos - pred).norm();
            if d > r || self.used.contains(&i) {
                continue;
            }
            let dir = c.pos - from;
            if dir.norm() < 1e-9 || !along(&c.lines, dir.normalize()) {
                continue;
            }
            if best.is_none_or(|b| d < b.0) {
                best = Some((d, i));
            }
        }
        self.scratch = near;
        best.map(|b| b.1)
    }

    /// A corner not among the candidates (too weak, merged by the peak
    /// search): accepted when a circle at the prediction shows a corner
    /// whose lines run along the grid.
    fn probe(&self, pred: Point2<f64>, from: Point2<f64>, step: f64) -> Option<Point2<f64>> {
        let r = (0.25 * step).clamp(3.0, 12.0);
        let lines = ring_at(self.smooth, pred, r, 0.03)?;
        along(&lines, (pred - from).normalize()).then_some(pred)
    }

    /// Tries to add a line of corners beyond the last row (the caller
    /// rotates the grid so every side is "the last row"). Whether it did.
    fn extend_last_row(&mut self) -> bool {
        let h = self.rows.len();
        let preds: Vec<(Point2<f64>, Point2<f64>, f64)> = (0..self.rows[0].len())
            .map(|i| {
                let (a, b) = (self.rows[h - 1][i], self.rows[h - 2][i]);
                let c = (h >= 3).then(|| self.rows[h - 3][i]);
                (a + next_step(a, b, c), a, (a - b).norm())
            })
            .collect();
        let mut row = Vec::with_capacity(preds.len());
        let mut picked = Vec::new();
        let mut probed = 0;
        for &(pred, from, step) in &preds {
            if let Some(i) = self.pick(pred, from, step) {
                picked.push(i);
                row.push(self.cands[i].pos);
            } else if let Some(p) = (probed == 0 && preds.len() >= 3)
                .then(|| self.probe(pred, from, step))
                .flatten()
            {
                probed += 1;
                row.push(p);
            } else {
                return false;
            }
        }
        self.used.extend(picked);
        self.rows.push(row);
        true
    }

    /// Quarter turn of the grid (rows become columns, order kept
    /// right-handed), so one routine grows every side.
    fn rotate(&mut self) {
        let (h, w) = (self.rows.len(), self.rows[0].len());
        self.rows = (0..w)
            .map(|i| (0..h).rev().map(|j| self.rows[j][i]).collect())
            .collect();
    }

    fn grow(&mut self) {
        let mut stuck = 0;
        while stuck < 4 {
            if self.extend_last_row() {
                stuck = 0;
            } else {
                stuck += 1;
                self.rotate();
            }
        }
    }
}

impl GridGrower {
    /// Every grid grown from the candidates (largest first), none sharing a
    /// corner, each having passed the alternation check.
    pub fn grids(&self, cands: &[Candidate], smooth: &Plane) -> Vec<Grid> {
        let buckets = Buckets::new(cands, smooth.width, smooth.height);
        let mut taken = vec![false; cands.len()];
        let mut out: Vec<Grid> = Vec::new();
        for s in 0..cands.len().min(self.max_seeds) {
            if taken[s] {
                continue;
            }
            let Some(seed) = self.seed(cands, &buckets, s, &taken) else {
                continue;
            };
            let mut g = Growth {
                cands,
                buckets: &buckets,
                smooth,
                tolerance: self.tolerance,
                rows: vec![
                    vec![cands[seed[0]].pos, cands[seed[1]].pos],
                    vec![cands[seed[2]].pos, cands[seed[3]].pos],
                ],
                used: seed.to_vec(),
                scratch: Vec::new(),
            };
            g.grow();
            for &i in &g.used {
                taken[i] = true;
            }
            let (h, w) = (g.rows.len(), g.rows[0].len());
            if w < 3 || h < 3 {
                continue;
            }
            let points: Vec<Point2<f64>> = g.rows.into_iter().flatten().collect();
            let grid = Grid {
                width: w,
                height: h,
                points,
            };
            if alternates(&grid, smooth) {
                out.push(grid);
            }
        }
        out.sort_by_key(|g| std::cmp::Reverse(g.width * g.height));
        out
    }

    /// Candidate `s`, its nearest neighbours along each of its lines and the
    /// diagonal corner closing the cell: [s, along line 0, along line 1,
    /// diagonal].
    fn seed(&self, c: &[Candidate], b: &Buckets, s: usize, taken: &[bool]) -> Option<[usize; 4]> {
        let p = c[s].pos;
        let mut near = Vec::new();
        let mut nbr = [0usize; 2];
        for (k, l) in c[s].lines.iter().enumerate() {
            let mut r = 24.0;
            let found = loop {
                b.near(p, r, &mut near);
                let best = near
                    .iter()
                    .filter(|&&i| i != s && !taken[i])
                    .filter_map(|&i| {
                        let d = c[i].pos - p;
                        let n = d.norm();
                        (n > 3.0
                            && n <= r
                            && (d.dot(l) / n).abs() > 0.95
                            && along(&c[i].lines, d / n))
                        .then_some((n, i))
                    })
                    .min_by(|x, y| x.0.total_cmp(&y.0));
                if let Some(bst) = best {
                    break Some(bst.1);
                }
                if r > 400.0 {
                    break None;
                }
                r *= 2.0;
            };
            nbr[k] = found?;
        }
        let (u, v) = (c[nbr[0]].pos - p, c[nbr[1]].pos - p);
        let (nu, nv) = (u.norm(), v.norm());
        if nu > 3.0 * nv || nv > 3.0 * nu {
            return None;
        }
        let diag = p + u + v;
        let r = self.tolerance * nu.min(nv);
        b.near(diag, r, &mut near);
        let d = near
            .iter()
            .filter(|&&i| i != s && !nbr.contains(&i) && !taken[i])
            .map(|&i| ((c[i].pos - diag).norm(), i))
            .filter(|x| x.0 <= r)
            .min_by(|x, y| x.0.total_cmp(&y.0))?
            .1;
        Some([s, nbr[0], nbr[1], d])
    }
}

/// Whether the squares between the corners alternate dark and bright: each
/// pair of neighbouring squares differs in the expected direction (local
/// comparisons, so uneven light does not matter).
pub fn alternates(g: &Grid, img: &Plane) -> bool {
    let at = |i: usize, j: usize| g.points[j * g.width + i];
    let (cw, ch) = (g.width - 1, g.height - 1);
    let mut val = vec![0.0; cw * ch];
    for j in 0..ch {
        for i in 0..cw {
            let c = Point2::from(
                (at(i, j).coords
                    + at(i + 1, j).coords
                    + at(i, j + 1).coords
                    + at(i + 1, j + 1).coords)
                    / 4.0,
            );
            match img.sample(c.x, c.y) {
                Some(v) => val[j * cw + i] = v,
                None => return false,
            }
        }
    }
    // Which parity is bright: the sign of the first pair, then all agree.
    let bright_even = val[0] > val[1.min(cw * ch - 1)];
    let is_bright = |i: usize, j: usize| (i + j).is_multiple_of(2) == bright_even;
    for j in 0..ch {
        for i in 0..cw {
            let v = val[j * cw + i];
            for (ni, nj) in [(i + 1, j), (i, j + 1)] {
                if ni >= cw || nj >= ch {
                    continue;
                }
                let u = val[nj * cw + ni];
                let ok = if is_bright(i, j) { v > u } else { u > v };
                if !ok {
                    return false;
                }
            }
        }
    }
    true
}
