//! Geometry movement maps (paper §2.3): per pixel of a frontal frame, the 3D
//! displacement of the face surface for each expression channel.
//!
//! Process 1 of the method, one concept a file: the frame ([`MapFrame`]),
//! the z-buffer ([`raster`]), normalisation by feature points
//! ([`normalise`]), the whole build ([`build`]), sampling
//! ([`sample_bilinear`]), depth from measured surfaces ([`ScanDepth`]) and
//! the reproduction errors ([`eval`]).

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::MapFrame;
use raster::{rasterize, Raster, NO_TRIANGLE};

pub mod build;
pub mod eval;
pub(crate) mod frame;
pub mod normalise;
pub mod raster;
mod sample;
mod scan_depth;
pub mod tiles;

pub use sample::{sample_bilinear, sample_bilinear_smooth, sample_bilinear_with};
pub use scan_depth::{apply_scan_depth, ScanDepth};
pub use tiles::{TiledIndex, VectorTiles, TILE_PX};

/// One channel's map: a displacement per pixel (model units; zero where the
/// map has no coverage).
#[derive(Clone, Debug, PartialEq)]
pub struct MapChannel {
    /// Channel name (`jawOpen`, `AU12`, …).
    pub name: String,
    /// The displacement vector of each pixel, stored by tiles.
    pub displacement: VectorTiles,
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
    /// Where the maps jump (closed lips, eyelids), found over the channels
    /// these maps were picked from, where that was done: lines belong to
    /// the maps, so a rig of a few channels guards the same lines as a rig
    /// of all. `None`: found over `channels` when needed.
    pub lines: Option<std::sync::Arc<crate::rig::LinePixels>>,
}

/// Displacement per pixel: the barycentric mix of the front triangle's
/// per-vertex `deltas` (Gouraud-style), zero where uncovered.
///
/// Built tile by tile ([`VectorTiles::from_runs`]): a tile where nothing
/// moves is never stored (a fifth of the 57 bundled channels' build went to
/// page faults and writing zeros when each channel was a dense buffer).
pub fn mix_channel(raster: &Raster, triangles: &[[u32; 3]], deltas: &[Vec3]) -> VectorTiles {
    let w = raster.size_px[0] as usize;
    VectorTiles::from_runs(raster.size_px, |x0, y, out| {
        let at = y * w + x0..y * w + x0 + out.len();
        let pixels = raster.triangle[at.clone()].iter().zip(&raster.weights[at]);
        for (o, (&t, weights)) in out.iter_mut().zip(pixels) {
            if t == NO_TRIANGLE {
                continue;
            }
            let [a, b, c] = triangles[t as usize];
            *o = deltas[a as usize] * weights[0]
                + deltas[b as usize] * weights[1]
                + deltas[c as usize] * weights[2];
        }
    })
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
        lines: None,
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

impl MovementMaps {
    /// Maps of one channel `name` that move every pixel of `frame` by
    /// `displacement`, all covered at depth 0 (a plane facing the viewer):
    /// the simplest maps, for examples and tests.
    pub fn uniform(frame: MapFrame, name: &str, displacement: Vec3) -> MovementMaps {
        let n = frame.pixel_count();
        MovementMaps {
            lines: None,
            frame,
            covered: vec![true; n],
            depth: vec![0.0; n],
            channels: vec![MapChannel {
                name: name.to_string(),
                displacement: VectorTiles::uniform(frame.size_px, displacement),
            }],
        }
    }

    /// The channel called `name`.
    pub fn channel(&self, name: &str) -> Option<&MapChannel> {
        self.channels.iter().find(|c| c.name == name)
    }

    /// Bilinear, coverage-aware sample of channel `channel` at a pixel-space point.
    pub fn sample(&self, channel: usize, pixel: Vec2) -> Option<Vec3> {
        let values = &self.channels.get(channel)?.displacement;
        sample_bilinear_with(self.frame.size_px, &self.covered, |at| values.at(at), pixel)
    }

    /// The largest displacement length over all pixels of a channel.
    pub fn max_length(&self, channel: usize) -> f32 {
        self.channels
            .get(channel)
            .map_or(0.0, |c| c.displacement.max_length())
    }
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
            assert!((maps.channels[0].displacement.at(at) - field(model)).length() < 1e-5);
            checked += 1;
        }
        assert!(checked > 64 * 64 / 2, "{checked}");
        let sampled = maps.sample(0, Vec2::new(32.0, 32.0)).expect("covered");
        assert!((sampled - field(Vec3::ZERO)).length() < 1e-5);
        assert_eq!(maps.sample(0, Vec2::new(-5.0, -5.0)), None);
    }
}
