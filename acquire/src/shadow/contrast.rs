//! A contrast threshold chosen from the sweep itself, for captures whose
//! manifest gives none.
//!
//! Pixels the shadow never crossed (outside the sweep, in the object's cast
//! shadow) keep a contrast `Imax − Imin` of noise and flicker; pixels it
//! crossed have the contrast of the lamp on their albedo. Otsu's split of
//! the contrast histogram (Otsu 1979: the threshold maximising the
//! between-class variance) separates the two. When nearly every pixel was
//! crossed the histogram has one mode and Otsu would cut it in the middle,
//! so the split is capped at half the median contrast of the pixels above
//! it: a crossed pixel keeps its place unless it is less than half as
//! contrasted as the typical crossed pixel.

/// Histogram bins over the 0–1 contrast scale.
const BINS: usize = 256;

/// Lowest threshold returned (0–1 scale): two 8-bit grey levels, below
/// which quantisation alone makes a "crossing".
pub const MIN_AUTO_CONTRAST: f32 = 2.0 / 255.0;

/// The automatic contrast threshold for per-pixel levels `imin`, `imax`
/// (0–1 scale). Non-finite levels are ignored; an image without any
/// contrast gives [`MIN_AUTO_CONTRAST`].
pub fn auto_contrast_threshold(imin: &[f32], imax: &[f32]) -> f32 {
    let mut hist = [0u64; BINS];
    let mut n = 0u64;
    for (&lo, &hi) in imin.iter().zip(imax) {
        let c = hi - lo;
        if c.is_finite() {
            let b = ((c.clamp(0.0, 1.0) * BINS as f32) as usize).min(BINS - 1);
            hist[b] += 1;
            n += 1;
        }
    }
    if n == 0 {
        return MIN_AUTO_CONTRAST;
    }
    let centre = |b: usize| (b as f64 + 0.5) / BINS as f64;
    let total: f64 = (0..BINS).map(|b| hist[b] as f64 * centre(b)).sum();
    let (mut w0, mut s0) = (0.0f64, 0.0f64);
    let (mut best, mut split) = (-1.0f64, 0usize);
    for (b, &count) in hist.iter().enumerate().take(BINS - 1) {
        w0 += count as f64;
        s0 += count as f64 * centre(b);
        let w1 = n as f64 - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let (m0, m1) = (s0 / w0, (total - s0) / w1);
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            split = b + 1;
        }
    }
    if best < 0.0 {
        return MIN_AUTO_CONTRAST;
    }
    // Median bin of the upper class.
    let upper: u64 = hist[split..].iter().sum();
    let mut seen = 0u64;
    let mut median = split;
    for (b, &count) in hist.iter().enumerate().skip(split) {
        seen += count;
        if 2 * seen >= upper {
            median = b;
            break;
        }
    }
    let otsu = split as f32 / BINS as f32;
    let cap = 0.5 * centre(median) as f32;
    otsu.min(cap).max(MIN_AUTO_CONTRAST)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Levels with `dark` pixels of contrast `c0` and `lit` ones of `c1`.
    fn levels(dark: usize, c0: f32, lit: usize, c1: f32) -> (Vec<f32>, Vec<f32>) {
        let mut hi = vec![c0; dark];
        hi.extend(std::iter::repeat_n(c1, lit));
        (vec![0.0; hi.len()], hi)
    }

    #[test]
    fn separates_never_crossed_from_crossed_pixels() {
        let (lo, hi) = levels(500, 0.03, 500, 0.4);
        let t = auto_contrast_threshold(&lo, &hi);
        assert!(t > 0.03 && t < 0.2, "{t}");
    }

    #[test]
    fn a_single_mode_is_not_cut_in_its_middle() {
        // Crossed pixels spread over 0.3–0.8 (albedo), a few never crossed.
        let mut hi: Vec<f32> = (0..1000).map(|i| 0.3 + 0.5 * i as f32 / 1000.0).collect();
        hi.extend([0.01; 10]);
        let lo = vec![0.0; hi.len()];
        let t = auto_contrast_threshold(&lo, &hi);
        // Otsu alone would split near 0.55; the cap keeps all but the
        // dimmest tenth (half the upper class's median, 0.67).
        assert!(t > 0.01 && t <= 0.35, "{t}");
    }

    #[test]
    fn no_contrast_gives_the_floor() {
        assert_eq!(auto_contrast_threshold(&[], &[]), MIN_AUTO_CONTRAST);
        let (lo, hi) = levels(10, 0.0, 0, 0.0);
        assert_eq!(auto_contrast_threshold(&lo, &hi), MIN_AUTO_CONTRAST);
    }
}
