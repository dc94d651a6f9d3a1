//! Geometry movement maps (paper §2.3): per pixel of a frontal frame, the 3D
//! displacement of the face surface for each expression channel.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::raster::{rasterize, Raster, NO_TRIANGLE};
use crate::MapFrame;

/// One channel's map: a displacement per pixel (model units; zero where the
/// map has no coverage).
#[derive(Clone, Debug, PartialEq)]
pub struct MapChannel {
    /// Channel name (`jawOpen`, `AU12`, …).
    pub name: String,
    /// Row-major displacement vectors, one per pixel.
    pub displacement: Vec<Vec3>,
}

/// Movement maps of several channels over one frame.
///
/// # Invariants
/// `covered`, `depth` and every channel's `displacement` have one entry per
/// pixel of `frame`. Uncovered pixels have zero displacement and depth 0.
#[derive(Clone, Debug, PartialEq)]
pub struct MovementMaps {
    /// The frame: pixel size and `pixel_from_model`.
    pub frame: MapFrame,
    /// True where the neutral surface covers the pixel centre.
    pub covered: Vec<bool>,
    /// Model-space z of the neutral front surface at each covered pixel centre.
    pub depth: Vec<f32>,
    /// The channels, in order.
    pub channels: Vec<MapChannel>,
}

/// Displacement per pixel: the barycentric mix of the front triangle's
/// per-vertex `deltas` (Gouraud-style), zero where uncovered.
pub fn mix_channel(raster: &Raster, triangles: &[[u32; 3]], deltas: &[Vec3]) -> Vec<Vec3> {
    let mut out = vec![Vec3::ZERO; raster.triangle.len()];
    mix_channel_into(raster, triangles, deltas, &mut out);
    out
}

/// [`mix_channel`] into an existing buffer of one entry per pixel.
pub fn mix_channel_into(
    raster: &Raster,
    triangles: &[[u32; 3]],
    deltas: &[Vec3],
    out: &mut [Vec3],
) {
    for ((o, &t), w) in out.iter_mut().zip(&raster.triangle).zip(&raster.weights) {
        *o = if t == NO_TRIANGLE {
            Vec3::ZERO
        } else {
            let [a, b, c] = triangles[t as usize];
            deltas[a as usize] * w[0] + deltas[b as usize] * w[1] + deltas[c as usize] * w[2]
        };
    }
}

/// Points of a mesh in the frame: (pixel x, pixel y, model z).
pub fn project(frame: &MapFrame, positions: &[Vec3]) -> Vec<Vec3> {
    positions
        .iter()
        .map(|p| frame.pixel_from_model_point(p.truncate()).extend(p.z))
        .collect()
}

/// Builds the maps of `channels` (name, one delta per vertex) on the neutral
/// surface `positions` / `triangles`: one z-buffer pass gives the front
/// triangle and barycentric weights of every pixel, shared by all channels.
pub fn build_movement_maps(
    frame: MapFrame,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    channels: &[(String, Vec<Vec3>)],
) -> MovementMaps {
    let raster = rasterize(&project(&frame, positions), triangles, frame.size_px);
    let channels = channels
        .par_iter()
        .map(|(name, deltas)| MapChannel {
            name: name.clone(),
            displacement: mix_channel(&raster, triangles, deltas),
        })
        .collect();
    MovementMaps {
        frame,
        covered: raster.triangle.iter().map(|&t| t != NO_TRIANGLE).collect(),
        depth: raster
            .depth
            .iter()
            .map(|&d| if d.is_finite() { d } else { 0.0 })
            .collect(),
        channels,
    }
}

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
        let term = values[at] * wk;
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

impl MovementMaps {
    /// The channel called `name`.
    pub fn channel(&self, name: &str) -> Option<&MapChannel> {
        self.channels.iter().find(|c| c.name == name)
    }

    /// Bilinear, coverage-aware sample of channel `channel` at a pixel-space point.
    pub fn sample(&self, channel: usize, pixel: Vec2) -> Option<Vec3> {
        let values = &self.channels.get(channel)?.displacement;
        sample_bilinear(self.frame.size_px, &self.covered, values, pixel)
    }

    /// The largest displacement length over all pixels of a channel.
    pub fn max_length(&self, channel: usize) -> f32 {
        self.channels.get(channel).map_or(0.0, |c| {
            c.displacement
                .iter()
                .map(|d| d.length_squared())
                .fold(0.0, f32::max)
                .sqrt()
        })
    }
}

/// A depth image of a measured surface (a range scan of any topology) in the
/// map's frame, used for the z component of displacements (paper §2.3 step 5).
#[derive(Clone, Debug)]
pub struct ScanDepth {
    size_px: [u32; 2],
    covered: Vec<bool>,
    depth: Vec<f32>,
}

impl ScanDepth {
    /// Rasterises a scan (`positions` / `triangles`, model space) in `frame`.
    pub fn new(frame: &MapFrame, positions: &[Vec3], triangles: &[[u32; 3]]) -> ScanDepth {
        let raster = rasterize(&project(frame, positions), triangles, frame.size_px);
        ScanDepth {
            size_px: frame.size_px,
            covered: raster.triangle.iter().map(|&t| t != NO_TRIANGLE).collect(),
            depth: raster.depth,
        }
    }

    /// Bilinear depth at a pixel-space point, `None` off the scan.
    pub fn sample(&self, pixel: Vec2) -> Option<f32> {
        sample_bilinear(self.size_px, &self.covered, &self.depth, pixel)
    }

    /// Bilinear depth where the scan is smooth: `None` off the scan, at its
    /// edge (a neighbour uncovered), or where the four neighbouring depths
    /// spread by more than `max_spread` (a steep slope or a depth cliff, where
    /// a small error in x, y would give a large error in z).
    pub fn sample_smooth(&self, pixel: Vec2, max_spread: f32) -> Option<f32> {
        sample_bilinear_smooth(self.size_px, &self.covered, &self.depth, pixel, max_spread)
    }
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

/// Replaces the z component of `displacement` (one channel of `maps`) by
/// what the scans measured: at a covered pixel centre `c` with map
/// displacement `d`, `d.z = shape(c + d_xy) − neutral(c)`, the depth of the
/// expression scan where the surface point moved to minus the depth of the
/// neutral scan where it was. Pixels where either scan has no depth, or is
/// too steep there to be sampled reliably (neighbouring depths more than
/// 3 pixels' worth apart: slopes above ~70°, silhouettes, the sides of the
/// nose), keep the wireframe's z. Returns how many pixels took the scan's depth.
pub fn apply_scan_depth(
    maps_frame: &MapFrame,
    covered: &[bool],
    displacement: &mut [Vec3],
    neutral: &ScanDepth,
    shape: &ScanDepth,
) -> usize {
    let [w, _] = maps_frame.size_px;
    let [a, b] = maps_frame.pixel_from_model;
    let max_spread = (3.0 / maps_frame.px_per_unit()) as f32;
    let mut replaced = 0;
    for (at, d) in displacement.iter_mut().enumerate() {
        if !covered[at] {
            continue;
        }
        let c = Vec2::new((at as u32 % w) as f32 + 0.5, (at as u32 / w) as f32 + 0.5);
        let moved = c + Vec2::new(
            (a[0] * d.x as f64 + a[1] * d.y as f64) as f32,
            (b[0] * d.x as f64 + b[1] * d.y as f64) as f32,
        );
        if let (Some(before), Some(after)) = (
            neutral.sample_smooth(c, max_spread),
            shape.sample_smooth(moved, max_spread),
        ) {
            d.z = after - before;
            replaced += 1;
        }
    }
    replaced
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LengthUnit;

    #[test]
    fn linear_field_is_reproduced_exactly() {
        // A plane of two triangles with a displacement linear in x, y:
        // barycentric mixing must reproduce it at every covered pixel.
        let positions = vec![
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ];
        let field = |p: Vec3| Vec3::new(0.5 * p.x + 0.1, -0.25 * p.y, p.x * 0.3 + p.y * 0.2);
        let deltas: Vec<Vec3> = positions.iter().map(|&p| field(p)).collect();
        let frame = MapFrame::fit_frontal(
            Vec2::splat(-1.0),
            Vec2::splat(1.0),
            64,
            0.1,
            LengthUnit::Centimetre,
        );
        let maps = build_movement_maps(
            frame,
            &positions,
            &[[0, 1, 2], [0, 2, 3]],
            &[("f".into(), deltas)],
        );
        let mut checked = 0;
        for (at, &covered) in maps.covered.iter().enumerate() {
            if !covered {
                continue;
            }
            let c = Vec2::new((at % 64) as f32 + 0.5, (at / 64) as f32 + 0.5);
            let model = frame
                .model_from_pixel_point(c)
                .expect("invertible")
                .extend(0.0);
            assert!((maps.channels[0].displacement[at] - field(model)).length() < 1e-5);
            checked += 1;
        }
        assert!(checked > 64 * 64 / 2, "{checked}");
        let sampled = maps.sample(0, Vec2::new(32.0, 32.0)).expect("covered");
        assert!((sampled - field(Vec3::ZERO)).length() < 1e-5);
        assert_eq!(maps.sample(0, Vec2::new(-5.0, -5.0)), None);
    }
}
