//! Depth from measured surfaces (paper §2.3 step 5): a scan of any topology
//! rasterised in the maps' frame gives the z component of displacements.

use glam::{Vec2, Vec3};

use super::raster::{rasterize, Raster, NO_TRIANGLE};
use super::{project, sample_bilinear, sample_bilinear_smooth, VectorTiles};
use crate::MapFrame;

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
        ScanDepth::of_raster(frame.size_px, &raster)
    }

    /// The depth image of a raster already made (of `size_px` pixels).
    pub fn of_raster(size_px: [u32; 2], raster: &Raster) -> ScanDepth {
        ScanDepth {
            size_px,
            covered: raster.triangle.iter().map(|&t| t != NO_TRIANGLE).collect(),
            depth: raster.depth.clone(),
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
    displacement: &mut VectorTiles,
    neutral: &ScanDepth,
    shape: &ScanDepth,
) -> usize {
    let mut dense = displacement.to_dense();
    let replaced = apply_scan_depth_dense(maps_frame, covered, &mut dense, neutral, shape);
    *displacement = VectorTiles::from_dense(displacement.size_px(), &dense);
    replaced
}

/// [`apply_scan_depth`] on a dense channel, one vector per pixel.
fn apply_scan_depth_dense(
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
