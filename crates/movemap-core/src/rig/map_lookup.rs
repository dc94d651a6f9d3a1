//! The paper's lookup (§4): each vertex samples the frontal maps where the
//! anchor warp sends it, moved to the nearest point of the maps' surface in
//! 3D (within [`super::RigOptions::nearest_px`]), with the depth and line
//! guards.

use glam::{DMat2, DVec2, Vec3};
use rayon::prelude::*;

use crate::align::rbf::RbfTransform;
use crate::align::warp::{
    linear, movement_scale, taps, unit_ratio, warp_scale, GridWarp, Taps, VectorMode,
    WARP_GRID_STEP_PX,
};
use crate::{MapFrame, MovementMaps, VertexDeltas};

use super::batches::channels_in_batches;
use super::depth::{DepthOffsets, DEPTH_CELL_PX};
use super::face_turn::FaceTurn;
use super::fill::FillPlan;
use super::lines::lines_for;
use super::options::{RigOptions, VertexSource};
use super::visibility::{visible_vertices, visible_vertices_in};
use super::RigResult;
use crate::maps::raster::Raster;
use crate::maps::TiledIndex;

/// The maps' depth at `p` (reference pixels) and its gradient per pixel,
/// bilinear between the four pixel centres around it; `None` unless all
/// four are covered.
fn bilinear_depth(maps: &MovementMaps, p: DVec2) -> Option<(f64, DVec2)> {
    let [w, h] = maps.frame.size_px.map(i64::from);
    let (u, v) = (p.x - 0.5, p.y - 0.5);
    if !(u.is_finite() && v.is_finite()) {
        return None;
    }
    let (i, j) = (u.floor() as i64, v.floor() as i64);
    if i < 0 || j < 0 || i + 1 >= w || j + 1 >= h {
        return None;
    }
    let at = |di: i64, dj: i64| {
        let k = ((j + dj) * w + i + di) as usize;
        maps.covered[k].then(|| maps.depth[k] as f64)
    };
    let (d00, d10, d01, d11) = (at(0, 0)?, at(1, 0)?, at(0, 1)?, at(1, 1)?);
    let (fx, fy) = (u - i as f64, v - j as f64);
    let depth = (d00 * (1.0 - fx) + d10 * fx) * (1.0 - fy) + (d01 * (1.0 - fx) + d11 * fx) * fy;
    let gradient = DVec2::new(
        (d10 - d00) * (1.0 - fy) + (d11 - d01) * fy,
        (d01 - d00) * (1.0 - fx) + (d11 - d10) * fx,
    );
    Some((depth, gradient))
}

/// Gauss–Newton steps of [`nearest_on_map`] at most (on the people's dev
/// half, none: map lookup 12.7 % visible, four: 12.3 %, at a reach of 4 px).
const NEAREST_STEPS: usize = 4;

/// The point of the maps' frontal surface, as (x, y) reference pixels and
/// [`MovementMaps::depth`], nearest in 3D to `at_px` at `depth` within
/// `reach_px` of it (at most the maps' size): the nearer of the point itself
/// and the covered pixel centres in reach, then Gauss–Newton steps on the
/// bilinear depth (its gradient exact within each cell of four pixel
/// centres).
fn nearest_on_map(maps: &MovementMaps, at_px: DVec2, depth: f64, reach_px: f64) -> Option<DVec2> {
    let size = maps.frame.size_px;
    let [w, h] = size.map(i64::from);
    let reach_px = reach_px.min(w.max(h) as f64);
    if !(reach_px >= 0.0 && at_px.is_finite() && depth.is_finite()) {
        return None;
    }
    // Squared pixel lengths as squared depths.
    let px2 = 1.0 / (maps.frame.px_per_unit() * maps.frame.px_per_unit());
    let depth_at = |q: DVec2| {
        let t = crate::align::warp::taps(size, &maps.covered, q)?;
        Some(
            (0..4)
                .map(|k| maps.depth[t.index[k] as usize] as f64 * t.weight[k] as f64)
                .sum::<f64>(),
        )
    };
    // The start: the point itself, or a covered pixel centre nearer in 3D.
    let mut best: Option<(f64, DVec2)> = depth_at(at_px).map(|d| ((d - depth).powi(2), at_px));
    let reach = reach_px.ceil() as i64;
    let reach2 = reach_px * reach_px;
    let (ci, cj) = (at_px.x.floor() as i64, at_px.y.floor() as i64);
    for j in (cj - reach).max(0)..=(cj + reach).min(h - 1) {
        for i in (ci - reach).max(0)..=(ci + reach).min(w - 1) {
            let at = (j * w + i) as usize;
            let centre = DVec2::new(i as f64 + 0.5, j as f64 + 0.5);
            let apart = (centre - at_px).length_squared();
            if apart > reach2 || !maps.covered[at] {
                continue;
            }
            let d = apart * px2 + (maps.depth[at] as f64 - depth).powi(2);
            if best.is_none_or(|(b, _)| d < b) {
                best = Some((d, centre));
            }
        }
    }
    let mut p = best?.1;
    for _ in 0..NEAREST_STEPS {
        let Some((d, g)) = bilinear_depth(maps, p) else {
            break;
        };
        // Minimise |p − at|² px2 + (D(p) − depth)²: J = [√px2 I; ∇D].
        let normal = DMat2::from_cols(
            DVec2::new(px2 + g.x * g.x, g.x * g.y),
            DVec2::new(g.x * g.y, px2 + g.y * g.y),
        );
        let step = normal.inverse() * -((p - at_px) * px2 + g * (d - depth));
        if !step.is_finite() {
            break;
        }
        let next = at_px + (p + step.clamp_length_max(1.0) - at_px).clamp_length_max(reach_px);
        let moved = (next - p).length();
        p = next;
        if moved < 0.01 {
            break;
        }
    }
    Some(p)
}

/// Keeps, of each vertex's four bilinear taps, those whose reference depth
/// agrees with the vertex's own: where the map's pixels hold another surface
/// (the inside of the head seen through an eye opening, a fold), that
/// surface's movement is not mixed in. Target depths are put into the
/// reference's depth by the vector map's scale and a local offset, the
/// median of (reference depth − target depth) over the sampled vertices of
/// the surrounding 3×3 cells of 16 px; taps more than `tolerance_px`
/// reference pixels (as a depth) away are dropped, and a vertex left without
/// taps is hidden.
fn keep_consistent_taps(
    per_vertex: &mut [Sample],
    maps: &MovementMaps,
    target_frame: &MapFrame,
    positions: &[Vec3],
    tolerance_px: f64,
    nearest: Option<(&[DVec2], f64)>,
) {
    // Per sampled vertex: reference depth minus its own depth in reference units.
    let offsets: Vec<Option<f32>> = per_vertex
        .par_iter()
        .zip(positions)
        .map(|(r, q)| {
            let (taps, map) = r.as_ref().ok()?;
            let depth: f32 = (0..4)
                .map(|k| maps.depth[taps.index[k] as usize] * taps.weight[k])
                .sum();
            let scale = map.determinant().abs().sqrt();
            (scale > 0.0).then(|| depth - (q.z as f64 / scale) as f32)
        })
        .collect();
    let registration = DepthOffsets::new(
        target_frame,
        DEPTH_CELL_PX,
        positions
            .iter()
            .zip(&offsets)
            .filter_map(|(q, o)| o.map(|o| (*q, o))),
    );
    let tolerance = (tolerance_px / maps.frame.px_per_unit()) as f32;
    per_vertex
        .par_iter_mut()
        .zip(positions)
        .zip(&offsets)
        .enumerate()
        .for_each(|(v, ((r, q), o))| {
            let (Some(_), Ok((taps, map))) = (o, r.as_mut()) else {
                return;
            };
            let Some(m) = registration.local(*q) else {
                return;
            };
            let expected = (q.z as f64 / map.determinant().abs().sqrt()) as f32 + m;
            let consistent = |t: &Taps| {
                (0..4).any(|k| {
                    t.weight[k] > 0.0
                        && (maps.depth[t.index[k] as usize] - expected).abs() <= tolerance
                })
            };
            if let Some((warped, reach_px)) = nearest {
                let moved = nearest_on_map(maps, warped[v], expected as f64, reach_px)
                    .and_then(|p| crate::align::warp::taps(maps.frame.size_px, &maps.covered, p))
                    .filter(|t| consistent(t));
                if let Some(t) = moved {
                    *taps = t;
                }
            }
            let mut total = 0.0;
            for k in 0..4 {
                if taps.weight[k] > 0.0
                    && (maps.depth[taps.index[k] as usize] - expected).abs() > tolerance
                {
                    taps.weight[k] = 0.0;
                }
                total += taps.weight[k];
            }
            if total <= 0.0 {
                *r = Err(VertexSource::Hidden);
            } else {
                taps.weight.iter_mut().for_each(|w| *w /= total);
            }
        });
}

/// Rigs a target: per channel of `maps`, one displacement per vertex of the
/// target mesh (`positions`, `triangles`), in the target's model space and
/// units. `target_frame` is the target's frontal frame (the one its anchors
/// were given in) and `reference_from_target` the backward anchor warp from
/// target pixels to the maps' pixels.
pub fn rig_vertices(
    maps: &MovementMaps,
    target_frame: &MapFrame,
    reference_from_target: &RbfTransform,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    options: &RigOptions,
) -> RigResult {
    RigResult::collect(|sink| {
        rig_vertices_each(
            maps,
            target_frame,
            reference_from_target,
            positions,
            triangles,
            None,
            options,
            sink,
        )
        .0
    })
}

/// [`rig_vertices`], handing each channel to `sink` as it is done (in
/// channel order) instead of holding them all; returns where each vertex's
/// displacement came from and the face's turn every movement was turned by
/// ([`FaceTurn`]: fitted to the sampled vertices and the points of the
/// maps' surface they sample).
#[allow(clippy::too_many_arguments)]
pub(super) fn rig_vertices_each(
    maps: &MovementMaps,
    target_frame: &MapFrame,
    reference_from_target: &RbfTransform,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    target_raster: Option<&Raster>,
    options: &RigOptions,
    sink: &mut dyn FnMut(usize, VertexDeltas),
) -> (Vec<VertexSource>, Option<FaceTurn>) {
    let samples = MapSamples::new(
        maps,
        target_frame,
        reference_from_target,
        positions,
        triangles,
        target_raster,
        options,
    );
    let sampled: Vec<bool> = samples
        .source
        .iter()
        .map(|s| *s == VertexSource::Sampled)
        .collect();
    // Turned as the surface lookups turn (decided on the people's dev half:
    // map lookup 12.5 → 11.9 % visible, its turned people p04 11.6 → 10.9 %
    // and p08 13.3 → 12.9 %, the others within 0.1 point).
    // A photo's flat depth (no occlusion test) says nothing of its yaw.
    let turn = (options.occlusion_px > 0.0)
        .then(|| samples.face_turn(maps, positions))
        .flatten();
    let rotation = turn.map(|t| t.rotation());
    let fade = (options.fade_px / target_frame.px_per_unit()) as f32;
    channels_in_batches(
        maps.channels.len(),
        positions.len(),
        options.still_fraction,
        || FillPlan::new(positions, triangles, &sampled, fade, options),
        |start, out| {
            samples.channels(&maps.channels[start..start + out.len()], out);
            if let Some(rotation) = rotation {
                for values in out.iter_mut() {
                    values.par_iter_mut().for_each(|d| *d = rotation * *d);
                }
            }
        },
        sink,
    );
    (samples.source, turn)
}

/// A vertex's taps into the maps and its vector map, or why it has none.
type Sample = Result<(Taps, DMat2), VertexSource>;

/// Per target vertex, what the map lookup reads: its four taps into the
/// reference maps and its vector map (x, y rows and the z scale), or why it
/// has none.
pub(super) struct MapSamples {
    carried: Vec<Option<(Taps, glam::Mat2, f32)>>,
    units_factor: f32,
    /// Per vertex, where its displacement comes from.
    pub(super) source: Vec<VertexSource>,
}

impl MapSamples {
    /// The taps of every vertex (the warp, visibility, depth and line
    /// guards of [`rig_vertices`]).
    pub(super) fn new(
        maps: &MovementMaps,
        target_frame: &MapFrame,
        reference_from_target: &RbfTransform,
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        target_raster: Option<&Raster>,
        options: &RigOptions,
    ) -> MapSamples {
        let visible = match target_raster {
            Some(raster) => visible_vertices_in(
                raster,
                target_frame,
                positions,
                triangles,
                options.depth_tolerance_px,
            ),
            None => visible_vertices(
                target_frame,
                positions,
                triangles,
                options.depth_tolerance_px,
            ),
        };
        let (lr, lt_inv) = (linear(&maps.frame), linear(target_frame).inverse());
        // The faces' scale: the vector map of `Similarity`, and what
        // registers target depths with the reference's for every mode.
        let (affine_map, units_factor) = {
            let s = warp_scale(
                &maps.frame,
                target_frame,
                reference_from_target,
                options.face_scale_px,
            );
            let factor = (movement_scale(
                options.vectors,
                s,
                unit_ratio(&maps.frame, target_frame),
                options.face_scale_share,
            ) / s) as f32;
            (DMat2::from_diagonal(DVec2::splat(s)), factor)
        };
        let size = maps.frame.size_px;
        let [w, h] = size.map(i64::from);
        // W on the target's pixel grid (exact every 4 px, bilinear between, as
        // `align` does), read bilinearly at each vertex; exact off the grid.
        let grid = GridWarp::new(
            reference_from_target,
            target_frame.size_px,
            WARP_GRID_STEP_PX,
        );
        let warp_at = |p: DVec2| grid.apply(p);
        // Per vertex: its taps into the reference map and its vector map.
        // Per vertex also where the warp sends it (NaN where hidden), for
        // the nearest point of the maps' surface below.
        let (mut per_vertex, warped): (Vec<Sample>, Vec<DVec2>) = positions
            .par_iter()
            .zip(&visible)
            .map(|(q, visible)| {
                if !visible {
                    return (Err(VertexSource::Hidden), DVec2::NAN);
                }
                let p = target_frame.pixel_from_model_point(q.truncate()).as_dvec2();
                let r = warp_at(p);
                let (i, j) = (r.x.floor() as i64, r.y.floor() as i64);
                let on = i >= 0 && j >= 0 && i < w && j < h && maps.covered[(j * w + i) as usize];
                let Some(taps) = on.then(|| taps(size, &maps.covered, r)).flatten() else {
                    return (Err(VertexSource::Uncovered), r);
                };
                let map = match options.vectors {
                    VectorMode::None => DMat2::IDENTITY,
                    VectorMode::Similarity | VectorMode::Units => affine_map,
                    VectorMode::Jacobian => {
                        lt_inv * reference_from_target.jacobian(p).inverse() * lr
                    }
                };
                (Ok((taps, map)), r)
            })
            .unzip();
        // Jacobian vectors scale depth by the warp's local stretch, which
        // leaves the registered depth too uneven to measure 3D distances by
        // (the first subject's map lookup with them: 9.9 → 12.2 % visible).
        let nearest_px = match options.vectors {
            VectorMode::Jacobian => 0.0,
            _ => options.nearest_px,
        };
        if options.occlusion_px > 0.0 {
            keep_consistent_taps(
                &mut per_vertex,
                maps,
                target_frame,
                positions,
                options.occlusion_px,
                (nearest_px > 0.0).then_some((warped.as_slice(), nearest_px)),
            );
        }
        if options.line_guard_px > 0 {
            let line = lines_for(maps, options.line_guard_px, options.line_jump);
            let normals = crate::vertex_normals(positions, triangles);
            let on_line = |t: &Taps| (0..4).any(|k| t.weight[k] > 0.0 && line[t.index[k] as usize]);
            per_vertex
                .par_iter_mut()
                .zip(positions)
                .zip(&normals)
                .for_each(|((r, q), n)| {
                    let Ok((taps, _)) = r else {
                        return;
                    };
                    if !on_line(taps) {
                        return;
                    }
                    // Step off the line toward the vertex's own side: against its
                    // normal as seen in the frontal view (the upper lip's edge faces
                    // down, so its side of the line is up).
                    let p = target_frame.pixel_from_model_point(q.truncate()).as_dvec2();
                    let facing = DVec2::new(n.x as f64, -(n.y as f64));
                    let escaped = (facing.length() > options.line_side_min).then(|| {
                        let step = -facing.normalize() * 0.5;
                        (1..=options.line_escape_px * 2).find_map(|k| {
                            let r = warp_at(p + step * k as f64);
                            let (i, j) = (r.x.floor() as i64, r.y.floor() as i64);
                            let on = i >= 0
                                && j >= 0
                                && i < w
                                && j < h
                                && maps.covered[(j * w + i) as usize];
                            on.then(|| crate::align::warp::taps(size, &maps.covered, r))
                                .flatten()
                                .filter(|t| !on_line(t))
                        })
                    });
                    match escaped.flatten() {
                        Some(t) => *taps = t,
                        None => *r = Err(VertexSource::OnLine),
                    }
                });
        }
        let source: Vec<VertexSource> = per_vertex
            .iter()
            .map(|r| r.as_ref().map_or_else(|s| *s, |_| VertexSource::Sampled))
            .collect();
        // Per vertex, once: its taps and the vector map as f32 (x, y rows and z scale).
        let carried: Vec<Option<(Taps, glam::Mat2, f32)>> = per_vertex
            .par_iter()
            .map(|r| {
                r.as_ref().ok().map(|(taps, map)| {
                    let z = map.determinant().abs().sqrt() as f32;
                    (*taps, map.as_mat2(), z)
                })
            })
            .collect();
        drop(per_vertex);
        MapSamples {
            carried,
            units_factor,
            source,
        }
    }

    /// The face's yaw and roll against the reference's ([`FaceTurn`]),
    /// fitted to each sampled vertex and the point of the maps' surface it
    /// samples (the taps' mean pixel and depth, in the reference's model
    /// space).
    pub(super) fn face_turn(&self, maps: &MovementMaps, positions: &[Vec3]) -> Option<FaceTurn> {
        let w = maps.frame.size_px[0] as usize;
        let (from, to): (Vec<Vec3>, Vec<Vec3>) = self
            .carried
            .iter()
            .zip(positions)
            .filter_map(|(c, q)| {
                let (taps, _, _) = c.as_ref()?;
                let (mut px, mut depth) = (glam::Vec2::ZERO, 0.0f32);
                for k in 0..4 {
                    let i = taps.index[k] as usize;
                    let centre = glam::Vec2::new((i % w) as f32 + 0.5, (i / w) as f32 + 0.5);
                    px += centre * taps.weight[k];
                    depth += maps.depth[i] * taps.weight[k];
                }
                let xy = maps.frame.model_from_pixel_point(px)?;
                Some((xy.extend(depth), *q))
            })
            .unzip();
        FaceTurn::fit(&from, &to)
    }

    /// Forgets the taps of the vertices where `taken(v)`, whose movements
    /// come from elsewhere: [`MapSamples::channels`] gives them zero without
    /// reading the maps (the surface lookups match all but a few vertices;
    /// a 2.2 M-vertex head's map samples were 0.7 s of its rig).
    /// Their [`MapSamples::source`] is kept.
    pub(super) fn leave_out(&mut self, taken: impl Fn(usize) -> bool + Sync) {
        self.carried
            .par_iter_mut()
            .enumerate()
            .filter(|(v, _)| taken(*v))
            .for_each(|(_, c)| *c = None);
    }

    /// The displacements of `channels` at every vertex (zero where the
    /// vertex has no sample), written into `out` (one buffer per channel).
    /// Vertices in parallel blocks, every channel at each: a vertex's taps
    /// are read once for all of them.
    pub(super) fn channels(&self, channels: &[crate::MapChannel], out: &mut [Vec<Vec3>]) {
        debug_assert_eq!(channels.len(), out.len());
        const BLOCK: usize = 4096;
        let n = self.carried.len();
        let mut blocks: Vec<Vec<&mut [Vec3]>> =
            (0..n.div_ceil(BLOCK)).map(|_| Vec::new()).collect();
        for values in out.iter_mut() {
            for (k, part) in values[..n].chunks_mut(BLOCK).enumerate() {
                blocks[k].push(part);
            }
        }
        blocks
            .into_par_iter()
            .enumerate()
            .for_each(|(k, mut parts)| {
                let carried = &self.carried[k * BLOCK..(k * BLOCK + BLOCK).min(n)];
                // Where each tap lies in the channels' tiles (one layout
                // for all channels of the maps), found once for all of them.
                let tiled: Vec<[TiledIndex; 4]> = match channels.first() {
                    None => Vec::new(),
                    Some(first) => carried
                        .iter()
                        .map(|r| match r {
                            None => [0; 4],
                            Some((taps, _, _)) => std::array::from_fn(|k| {
                                first.displacement.tiled_index(taps.index[k] as usize)
                            }),
                        })
                        .collect(),
                };
                for (c, channel) in channels.iter().enumerate() {
                    let d = &channel.displacement;
                    for ((out, r), at) in parts[c].iter_mut().zip(carried).zip(&tiled) {
                        *out = match r {
                            None => Vec3::ZERO,
                            // A vertex whose taps all lie in still tiles is
                            // still, without reading the map (most
                            // vertices, for a channel that moves one part
                            // of the face).
                            Some((taps, _, _))
                                if !(0..4)
                                    .any(|k| taps.weight[k] != 0.0 && d.tile_moves(at[k])) =>
                            {
                                Vec3::ZERO
                            }
                            Some((taps, map, z_scale)) => {
                                let d: Vec3 =
                                    (0..4).map(|k| d.at_tiled(at[k]) * taps.weight[k]).sum();
                                (*map * d.truncate()).extend(d.z * z_scale) * self.units_factor
                            }
                        };
                    }
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::align::rbf::Kernel;
    use crate::rig::HiddenFill;

    /// A flat square of 2×2 cm in a 64 px frame, moving uniformly by (1, 2, 3).
    fn flat_maps() -> MovementMaps {
        let frame = MapFrame {
            size_px: [64, 64],
            pixel_from_model: [[16.0, 0.0, 32.0], [0.0, -16.0, 32.0]],
            unit: crate::LengthUnit::Centimetre,
        };
        MovementMaps::uniform(frame, "up", Vec3::new(1.0, 2.0, 3.0))
    }

    #[test]
    fn the_nearest_point_of_a_steep_ramp_is_found_along_its_normal() {
        // Depth rising 2 units per unit of x (63° from the view): a point in
        // front of the ramp lies nearest to it along its normal, not below
        // it along the view.
        let mut maps = flat_maps();
        let frame = maps.frame;
        let slope = 2.0f64;
        let ppu = frame.px_per_unit();
        for j in 0..64 {
            for i in 0..64 {
                let x = (i as f64 + 0.5 - 32.0) / ppu;
                maps.depth[j * 64 + i] = (slope * x) as f32;
            }
        }
        let at = DVec2::new(32.0, 32.0);
        let depth = 0.1;
        // The plane z = s x and the point (0, d): x* = s d / (1 + s²).
        let x_nearest = slope * depth / (1.0 + slope * slope);
        let p = nearest_on_map(&maps, at, depth, 4.0).expect("a point");
        assert!(
            (p.x - (32.0 + x_nearest * ppu)).abs() < 1e-3 && (p.y - 32.0).abs() < 1e-3,
            "{p:?}, want x {}",
            32.0 + x_nearest * ppu
        );
        // No further than the reach.
        let far = nearest_on_map(&maps, at, 2.0, 0.5).expect("a point");
        assert!((far - at).length() <= 0.5 + 1e-9, "{far:?}");
        // On a flat map the point stays where it is.
        let flat = flat_maps();
        let still = nearest_on_map(&flat, DVec2::new(20.3, 40.7), 0.0, 4.0).expect("a point");
        assert!(
            (still - DVec2::new(20.3, 40.7)).length() < 1e-6,
            "{still:?}"
        );
    }

    #[test]
    fn a_turned_face_gets_its_movements_turned_with_it() {
        // The maps of a lumpy, asymmetric surface moving straight forward;
        // the target is that surface turned 4° about y: its forward is
        // turned so too.
        let height =
            |x: f32, y: f32| 0.4 * (-(x * x + 1.5 * y * y)).exp() + 0.1 * (2.0 * x + y).sin();
        let (reference, triangles) = grid(41, height);
        let frame = MapFrame {
            size_px: [128, 128],
            pixel_from_model: [[48.0, 0.0, 64.0], [0.0, -48.0, 64.0]],
            unit: crate::LengthUnit::Centimetre,
        };
        let forward = vec![Vec3::Z; reference.len()];
        let maps = crate::maps::build_movement_maps(
            frame,
            &reference,
            &triangles,
            &[("forward".to_string(), forward)],
        );
        let turn = glam::Mat3::from_rotation_y(4f32.to_radians());
        let target: Vec<Vec3> = reference.iter().map(|p| turn * *p).collect();
        let warp = identity_warp(&frame);
        let options = RigOptions {
            face_scale_px: Some(1.0),
            ..RigOptions::default()
        };
        let mut deltas = Vec::new();
        let (source, found) = rig_vertices_each(
            &maps,
            &frame,
            &warp,
            &target,
            &triangles,
            None,
            &options,
            &mut |_, d| deltas.push(d.to_dense()),
        );
        let found = found.expect("a turn");
        assert!((found.yaw_deg - 4.0).abs() < 0.5, "{found:?}");
        assert!(found.roll_deg.abs() < 0.5, "{found:?}");
        let want = turn * Vec3::Z;
        let sampled: Vec<usize> = (0..target.len())
            .filter(|&v| source[v] == VertexSource::Sampled)
            .collect();
        assert!(
            sampled.len() > target.len() / 2,
            "{} sampled",
            sampled.len()
        );
        for &v in &sampled {
            assert!(
                (deltas[0][v] - want).length() < 0.01,
                "{v}: {}",
                deltas[0][v]
            );
        }
    }

    fn grid(n: usize, z: impl Fn(f32, f32) -> f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (
                    -1.0 + 2.0 * i as f32 / (n - 1) as f32,
                    -1.0 + 2.0 * j as f32 / (n - 1) as f32,
                );
                p.push(Vec3::new(x, y, z(x, y)));
            }
        }
        let mut t = Vec::new();
        for j in 0..n - 1 {
            for i in 0..n - 1 {
                let a = (j * n + i) as u32;
                t.push([a, a + 1, a + n as u32 + 1]);
                t.push([a, a + n as u32 + 1, a + n as u32]);
            }
        }
        (p, t)
    }

    fn identity_warp(frame: &MapFrame) -> RbfTransform {
        let pts: Vec<DVec2> = [
            (-1.0, -1.0),
            (1.0, -1.0),
            (1.0, 1.0),
            (-1.0, 1.0),
            (0.0, 0.3),
            (0.4, -0.2),
        ]
        .iter()
        .map(|(x, y)| {
            frame
                .pixel_from_model_point(glam::Vec2::new(*x, *y))
                .as_dvec2()
        })
        .collect();
        RbfTransform::fit(&pts, &pts, Kernel::ThinPlate, 0.0).expect("fit")
    }

    #[test]
    fn identity_rig_copies_the_map_and_converts_units() {
        let maps = flat_maps();
        let (positions, triangles) = grid(9, |_, _| 0.0);
        let warp = identity_warp(&maps.frame);
        let result = rig_vertices(
            &maps,
            &maps.frame,
            &warp,
            &positions,
            &triangles,
            &RigOptions::default(),
        );
        assert!(result.source.iter().all(|s| *s == VertexSource::Sampled));
        for d in result.deltas[0].iter() {
            assert!((d - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-4, "{d}");
        }
        // The same target in millimetres: the vectors come out ten times longer.
        let mm: Vec<Vec3> = positions.iter().map(|p| *p * 10.0).collect();
        let mut frame_mm = maps.frame;
        frame_mm.pixel_from_model[0][0] /= 10.0;
        frame_mm.pixel_from_model[1][1] /= 10.0;
        frame_mm.unit = crate::LengthUnit::Millimetre;
        let result = rig_vertices(
            &maps,
            &frame_mm,
            &warp,
            &mm,
            &triangles,
            &RigOptions::default(),
        );
        for d in result.deltas[0].iter() {
            assert!((d - Vec3::new(10.0, 20.0, 30.0)).length() < 1e-3, "{d}");
        }
    }

    #[test]
    fn unit_vectors_keep_the_physical_length_on_a_smaller_face() {
        // A face 0.8 times the reference's size, in millimetres: the faces'
        // scale alone shrinks vectors to 8 mm per reference cm, units alone
        // keep 10, the default similarity takes 0.8^share of the 10.
        let maps = flat_maps();
        let (positions, triangles) = grid(9, |_, _| 0.0);
        let small: Vec<Vec3> = positions.iter().map(|p| *p * 8.0).collect();
        let mut frame = maps.frame;
        frame.pixel_from_model[0][0] /= 8.0;
        frame.pixel_from_model[1][1] /= 8.0;
        frame.unit = crate::LengthUnit::Millimetre;
        let warp = identity_warp(&maps.frame);
        let rig = |frame: &MapFrame, vectors, face_scale_share| {
            let options = RigOptions {
                vectors,
                face_scale_share,
                ..RigOptions::default()
            };
            rig_vertices(&maps, frame, &warp, &small, &triangles, &options)
        };
        let share = crate::align::warp::FACE_SCALE_SHARE;
        for (mode, share, factor) in [
            (
                VectorMode::Similarity,
                share,
                10.0 * 0.8f32.powf(share as f32),
            ),
            (VectorMode::Similarity, 1.0, 8.0),
            (VectorMode::Similarity, 0.0, 10.0),
            (VectorMode::Units, share, 10.0),
        ] {
            let result = rig(&frame, mode, share);
            assert!(result.source.iter().all(|s| *s == VertexSource::Sampled));
            for d in result.deltas[0].iter() {
                let want = Vec3::new(1.0, 2.0, 3.0) * factor;
                assert!((d - want).length() < 1e-3, "{mode:?} {share}: {d}");
            }
        }
        // Without a known unit, both fall back to the faces' scale alone.
        frame.unit = crate::LengthUnit::Unknown;
        for mode in [VectorMode::Units, VectorMode::Similarity] {
            let result = rig(&frame, mode, share);
            assert!((result.deltas[0][0] - Vec3::new(8.0, 16.0, 24.0)).length() < 1e-3);
        }
    }

    #[test]
    fn vertices_behind_a_surface_are_hidden_and_filled_smoothly() {
        let maps = flat_maps();
        // A sheet at z = 0 and, in front of its left half, a cover at z = 0.5.
        let (mut positions, triangles) = grid(21, |_, _| 0.0);
        let cover_offset = positions.len() as u32;
        let (cover, cover_t) = grid(21, |_, _| 0.5);
        for p in &cover {
            positions.push(Vec3::new(p.x * 0.5 - 0.5, p.y, 0.5));
        }
        let mut all_t = triangles.clone();
        all_t.extend(cover_t.iter().map(|t| t.map(|i| i + cover_offset)));
        let warp = identity_warp(&maps.frame);
        let result = rig_vertices(
            &maps,
            &maps.frame,
            &warp,
            &positions,
            &all_t,
            &RigOptions::default(),
        );
        let hidden: Vec<usize> = (0..cover_offset as usize)
            .filter(|&v| result.source[v] == VertexSource::Hidden)
            .collect();
        // Vertices of the sheet under the cover (x < 0) are hidden, the others not.
        assert!(
            hidden.iter().all(|&v| positions[v].x < 0.01),
            "hidden at x > 0"
        );
        assert!(result.source[cover_offset as usize..]
            .iter()
            .all(|s| *s == VertexSource::Sampled));
        assert!(hidden.len() >= 21 * 9, "{} hidden", hidden.len());
        // Filled values never exceed the sampled ones and fade with distance.
        for &v in &hidden {
            let d = result.deltas[0][v];
            assert!(d.length() <= Vec3::new(1.0, 2.0, 3.0).length() + 1e-4);
        }
        let zero = rig_vertices(
            &maps,
            &maps.frame,
            &warp,
            &positions,
            &all_t,
            &RigOptions {
                hidden: HiddenFill::Zero,
                ..RigOptions::default()
            },
        );
        assert!(hidden.iter().all(|&v| zero.deltas[0][v] == Vec3::ZERO));
    }
}
