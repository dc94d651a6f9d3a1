//! Image resampling into the models' input tensors (channels first, RGB,
//! f32). Pixel centres are at +0.5, as everywhere in movemap.

use glam::DVec2;
use movemap_core::render::RgbImage;

use crate::similarity2d::Similarity2;

/// For each of `n_out` output pixels, the source pixels it averages and
/// their weights: a box `max(1, 1/scale)` source pixels wide centred on the
/// output pixel's centre (an area average when shrinking, linear
/// interpolation between pixel centres when enlarging).
fn box_weights(n_out: usize, n_in: usize, scale: f64) -> Vec<Vec<(usize, f32)>> {
    let half = (0.5 / scale).max(0.5);
    (0..n_out)
        .map(|i| {
            let c = (i as f64 + 0.5) / scale;
            let (lo, hi) = (c - half, c + half);
            let first = lo.floor().max(0.0) as usize;
            let last = (hi.ceil() as usize).min(n_in);
            let mut taps: Vec<(usize, f32)> = (first..last)
                .filter_map(|j| {
                    let overlap = (hi.min(j as f64 + 1.0) - lo.max(j as f64)).max(0.0);
                    (overlap > 0.0).then_some((j, overlap as f32))
                })
                .collect();
            if taps.is_empty() {
                taps.push((c.floor().clamp(0.0, n_in as f64 - 1.0) as usize, 1.0));
            }
            let total: f32 = taps.iter().map(|t| t.1).sum();
            taps.iter_mut().for_each(|t| t.1 /= total);
            taps
        })
        .collect()
}

/// `image` scaled to fit a `side`×`side` square at its top-left corner, the
/// rest black, as a 3×side×side tensor of 0–255 values; with the scale
/// (square pixels per image pixel).
pub(crate) fn fit_square(image: &RgbImage, side: usize) -> (Vec<f32>, f64) {
    let [w, h] = image.size_px.map(|v| v as usize);
    let scale = (side as f64 / w as f64).min(side as f64 / h as f64);
    let (nw, nh) = (
        ((w as f64 * scale).round() as usize).clamp(1, side),
        ((h as f64 * scale).round() as usize).clamp(1, side),
    );
    let (xs, ys) = (box_weights(nw, w, scale), box_weights(nh, h, scale));
    let mut out = vec![0.0f32; 3 * side * side];
    let mut row = vec![[0.0f32; 3]; w];
    for (y, ytaps) in ys.iter().enumerate() {
        row.iter_mut().for_each(|p| *p = [0.0; 3]);
        for &(j, wy) in ytaps {
            for (acc, p) in row.iter_mut().zip(&image.pixels[j * w..(j + 1) * w]) {
                for c in 0..3 {
                    acc[c] += wy * p[c] as f32;
                }
            }
        }
        for (x, xtaps) in xs.iter().enumerate() {
            let mut v = [0.0f32; 3];
            for &(i, wx) in xtaps {
                for c in 0..3 {
                    v[c] += wx * row[i][c];
                }
            }
            for c in 0..3 {
                out[c * side * side + y * side + x] = v[c];
            }
        }
    }
    (out, scale)
}

/// The `side`×`side` crop whose pixel `q` shows the image at
/// `crop_from_image⁻¹(q)`, bilinear, black outside, as a 3×side×side tensor
/// of 0–1 values.
pub(crate) fn crop(image: &RgbImage, crop_from_image: &Similarity2, side: usize) -> Vec<f32> {
    let Some(image_from_crop) = crop_from_image.inverse() else {
        return vec![0.0; 3 * side * side];
    };
    let [w, h] = image.size_px.map(|v| v as i64);
    let at = |x: i64, y: i64| -> [f32; 3] {
        if x < 0 || y < 0 || x >= w || y >= h {
            [0.0; 3]
        } else {
            image.pixels[(y * w + x) as usize].map(|c| c as f32)
        }
    };
    let mut out = vec![0.0f32; 3 * side * side];
    for y in 0..side {
        for x in 0..side {
            let p = image_from_crop.apply(DVec2::new(x as f64 + 0.5, y as f64 + 0.5))
                - DVec2::splat(0.5);
            let (x0, y0) = (p.x.floor(), p.y.floor());
            let (fx, fy) = ((p.x - x0) as f32, (p.y - y0) as f32);
            let (x0, y0) = (x0 as i64, y0 as i64);
            let (a, b, c, d) = (
                at(x0, y0),
                at(x0 + 1, y0),
                at(x0, y0 + 1),
                at(x0 + 1, y0 + 1),
            );
            for k in 0..3 {
                let top = a[k] + (b[k] - a[k]) * fx;
                let bottom = c[k] + (d[k] - c[k]) * fx;
                out[k * side * side + y * side + x] = (top + (bottom - top) * fy) / 255.0;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: u32, h: u32) -> RgbImage {
        RgbImage {
            size_px: [w, h],
            pixels: (0..w * h)
                .map(|i| [(i % w) as u8, (i / w) as u8, 7])
                .collect(),
        }
    }

    #[test]
    fn fit_square_averages_and_pads() {
        // 8×4 onto 4: scale 0.5, each output pixel the mean of a 2×2 block.
        let (t, scale) = fit_square(&gradient(8, 4), 4);
        assert_eq!(scale, 0.5);
        assert_eq!(t[0], 0.5); // red: mean of x = 0, 1
        assert_eq!(t[3], 6.5);
        assert_eq!(t[16 + 4], 2.5); // green, row 1: mean of y = 2, 3
        assert_eq!(t[2 * 4], 0.0); // rows 2–3 are padding
        assert_eq!(t[32], 7.0);
    }

    #[test]
    fn crop_of_the_identity_reproduces_pixels() {
        let image = gradient(6, 6);
        let identity = Similarity2 {
            ab: DVec2::X,
            t: DVec2::ZERO,
        };
        let t = crop(&image, &identity, 6);
        for y in 0..6 {
            for x in 0..6 {
                assert_eq!(t[y * 6 + x] * 255.0, x as f32);
                assert_eq!(t[36 + y * 6 + x] * 255.0, y as f32);
            }
        }
        // Half size: a shift of the centres by half a pixel, linear.
        let half = Similarity2 {
            ab: DVec2::new(0.5, 0.0),
            t: DVec2::ZERO,
        };
        let t = crop(&image, &half, 3);
        assert!((t[0] * 255.0 - 0.5).abs() < 1e-5);
        assert!((t[1] * 255.0 - 2.5).abs() < 1e-5);
    }
}
