//! Z-buffer rasterisation of a triangle mesh in a frontal frame: per pixel,
//! the front-most triangle and the barycentric weights of the pixel centre.

use glam::Vec3;
use rayon::prelude::*;

/// Marks a pixel no triangle covers.
pub const NO_TRIANGLE: u32 = u32::MAX;

/// The result of [`rasterize`]: one entry per pixel, row-major from the top-left.
///
/// # Invariants
/// Where `triangle[p] != NO_TRIANGLE`, `weights[p]` are the barycentric
/// coordinates of the pixel centre in that triangle (each at least −1e-9,
/// summing to one) and `depth[p]` is the triangle's z there, the largest of
/// all triangles covering the centre (z points toward the viewer). Elsewhere
/// the weights are zero and the depth is −∞.
#[derive(Clone, Debug, PartialEq)]
pub struct Raster {
    /// Width and height in pixels.
    pub size_px: [u32; 2],
    /// Front-most triangle per pixel, or [`NO_TRIANGLE`].
    pub triangle: Vec<u32>,
    /// Barycentric weights of the triangle's corners at the pixel centre.
    pub weights: Vec<[f32; 3]>,
    /// Model-space z of the front surface at the pixel centre.
    pub depth: Vec<f32>,
}

impl Raster {
    /// True where some triangle covers the pixel centre.
    pub fn is_covered(&self, pixel: usize) -> bool {
        self.triangle.get(pixel).is_some_and(|&t| t != NO_TRIANGLE)
    }

    /// Number of covered pixels.
    pub fn covered_count(&self) -> usize {
        self.triangle.iter().filter(|&&t| t != NO_TRIANGLE).count()
    }
}

fn edge(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

const BAND_ROWS: u32 = 16;

/// Rasterises `triangles` whose corners are `points` = (pixel x, pixel y,
/// model z) into a `size_px` grid, keeping per pixel the triangle with the
/// largest z at the pixel centre (ties: the first triangle). Both windings
/// are drawn; triangles with no area are skipped.
///
/// # Performance
/// One pass over the triangles, binned into bands of 16 rows that are filled
/// in parallel; about 4 ms for the 28k triangles of the ICT face at 512².
pub fn rasterize(points: &[Vec3], triangles: &[[u32; 3]], size_px: [u32; 2]) -> Raster {
    let [width, height] = size_px;
    let band_count = height.div_ceil(BAND_ROWS) as usize;
    // Bin triangles by the bands their bounding boxes touch.
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); band_count];
    for (t, tri) in triangles.iter().enumerate() {
        let ys = tri.map(|v| points[v as usize].y);
        let (lo, hi) = (ys[0].min(ys[1]).min(ys[2]), ys[0].max(ys[1]).max(ys[2]));
        if !(lo.is_finite() && hi.is_finite()) || hi < 0.0 || lo > height as f32 {
            continue;
        }
        let first = ((lo.max(0.0) as u32) / BAND_ROWS) as usize;
        let last = ((hi.min(height as f32 - 1.0).max(0.0) as u32) / BAND_ROWS) as usize;
        for bin in &mut bins[first..=last.min(band_count - 1)] {
            bin.push(t as u32);
        }
    }
    let pixels = width as usize * height as usize;
    let mut raster = Raster {
        size_px,
        triangle: vec![NO_TRIANGLE; pixels],
        weights: vec![[0.0; 3]; pixels],
        depth: vec![f32::NEG_INFINITY; pixels],
    };
    let band_pixels = (BAND_ROWS * width) as usize;
    raster
        .triangle
        .par_chunks_mut(band_pixels)
        .zip(raster.weights.par_chunks_mut(band_pixels))
        .zip(raster.depth.par_chunks_mut(band_pixels))
        .enumerate()
        .for_each(|(band, ((tri_out, weight_out), depth_out))| {
            let row0 = band as u32 * BAND_ROWS;
            let rows = (tri_out.len() / width as usize) as u32;
            for &t in &bins[band] {
                let tri = triangles[t as usize];
                let p = tri.map(|v| {
                    let q = points[v as usize];
                    [q.x as f64, q.y as f64]
                });
                let z = tri.map(|v| points[v as usize].z);
                let area = edge(p[0], p[1], p[2]);
                if area.abs() < 1e-12 {
                    continue;
                }
                let xs = [p[0][0], p[1][0], p[2][0]];
                let ys = [p[0][1], p[1][1], p[2][1]];
                let min_x = xs.iter().copied().fold(f64::INFINITY, f64::min);
                let max_x = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let min_y = ys.iter().copied().fold(f64::INFINITY, f64::min);
                let max_y = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                // pixel i has its centre at i + 0.5
                let i0 = ((min_x - 0.5).ceil().max(0.0)) as u32;
                let i1 = ((max_x - 0.5).floor().min(width as f64 - 1.0)) as i64;
                let j0 = ((min_y - 0.5).ceil().max(row0 as f64)) as u32;
                let j1 = ((max_y - 0.5).floor().min((row0 + rows) as f64 - 1.0)) as i64;
                if i1 < i0 as i64 || j1 < j0 as i64 {
                    continue;
                }
                for j in j0..=j1 as u32 {
                    let cy = j as f64 + 0.5;
                    for i in i0..=i1 as u32 {
                        let c = [i as f64 + 0.5, cy];
                        let w0 = edge(p[1], p[2], c) / area;
                        let w1 = edge(p[2], p[0], c) / area;
                        let w2 = 1.0 - w0 - w1;
                        if w0 < -1e-9 || w1 < -1e-9 || w2 < -1e-9 {
                            continue;
                        }
                        let depth = (w0 * z[0] as f64 + w1 * z[1] as f64 + w2 * z[2] as f64) as f32;
                        let at = ((j - row0) * width + i) as usize;
                        if depth > depth_out[at] {
                            depth_out[at] = depth;
                            tri_out[at] = t;
                            weight_out[at] = [w0 as f32, w1 as f32, w2 as f32];
                        }
                    }
                }
            }
        });
    raster
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn front_triangle_wins_and_weights_interpolate() {
        // Two overlapping triangles; the second is in front.
        let points = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(8.0, 0.0, 0.0),
            Vec3::new(0.0, 8.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(4.0, 0.0, 1.0),
            Vec3::new(0.0, 4.0, 1.0),
        ];
        let raster = rasterize(&points, &[[0, 1, 2], [3, 4, 5]], [8, 8]);
        let at = |i: usize, j: usize| i + 8 * j;
        assert_eq!(raster.triangle[at(0, 0)], 1);
        assert_eq!(raster.triangle[at(5, 1)], 0);
        assert_eq!(raster.triangle[at(7, 7)], NO_TRIANGLE);
        let w = raster.weights[at(5, 1)];
        // centre (5.5, 1.5) in triangle 0: weights of (0,0), (8,0), (0,8)
        assert!(
            (w[1] - 5.5 / 8.0).abs() < 1e-6 && (w[2] - 1.5 / 8.0).abs() < 1e-6,
            "{w:?}"
        );
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(raster.depth[at(0, 0)], 1.0);
    }
}
