//! Coverage-aware bilinear sampling of per-pixel values (pixel centres at +0.5).

use glam::Vec2;

/// Bilinear sample of per-pixel `values` at a pixel-space point (pixel
/// centres at +0.5), using only covered pixels (weights renormalised).
/// `None` when none of the four neighbours is covered.
pub fn sample_bilinear<T>(
    size_px: [u32; 2],
    covered: &[bool],
    values: &[T],
    pixel: Vec2,
) -> Option<T>
where
    T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
{
    sample_bilinear_with(size_px, covered, |at| values[at], pixel)
}

/// [`sample_bilinear`] of values read by `value_at` (a row-major pixel
/// index): for values not held in a slice, such as a channel's tiles.
pub fn sample_bilinear_with<T>(
    size_px: [u32; 2],
    covered: &[bool],
    value_at: impl Fn(usize) -> T,
    pixel: Vec2,
) -> Option<T>
where
    T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
{
    let (w, h) = (size_px[0] as i64, size_px[1] as i64);
    let u = pixel.x - 0.5;
    let v = pixel.y - 0.5;
    if !(u.is_finite() && v.is_finite()) {
        return None;
    }
    let (i0, j0) = (u.floor() as i64, v.floor() as i64);
    let (fx, fy) = (u - i0 as f32, v - j0 as f32);
    let mut sum: Option<T> = None;
    let mut weight = 0.0f32;
    for (di, dj, wk) in [
        (0, 0, (1.0 - fx) * (1.0 - fy)),
        (1, 0, fx * (1.0 - fy)),
        (0, 1, (1.0 - fx) * fy),
        (1, 1, fx * fy),
    ] {
        let (i, j) = (i0 + di, j0 + dj);
        if i < 0 || j < 0 || i >= w || j >= h || wk <= 0.0 {
            continue;
        }
        let at = (j * w + i) as usize;
        if !covered[at] {
            continue;
        }
        let term = value_at(at) * wk;
        sum = Some(match sum {
            Some(s) => s + term,
            None => term,
        });
        weight += wk;
    }
    if weight <= 0.0 {
        return None;
    }
    sum.map(|s| s * (1.0 / weight))
}

/// [`sample_bilinear`] of a depth image where it is smooth: `None` off it, at
/// its edge (a neighbour uncovered), or where the four neighbouring depths
/// spread by more than `max_spread`.
pub fn sample_bilinear_smooth(
    size_px: [u32; 2],
    covered: &[bool],
    depth: &[f32],
    pixel: Vec2,
    max_spread: f32,
) -> Option<f32> {
    let (w, h) = (size_px[0] as i64, size_px[1] as i64);
    let (i0, j0) = (
        (pixel.x - 0.5).floor() as i64,
        (pixel.y - 0.5).floor() as i64,
    );
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for (di, dj) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
        let (i, j) = (i0 + di, j0 + dj);
        if i < 0 || j < 0 || i >= w || j >= h {
            return None;
        }
        let at = (j * w + i) as usize;
        if !covered[at] {
            return None;
        }
        lo = lo.min(depth[at]);
        hi = hi.max(depth[at]);
    }
    if hi - lo > max_spread {
        return None;
    }
    sample_bilinear(size_px, covered, depth, pixel)
}
