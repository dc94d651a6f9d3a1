//! Warping movement maps onto a target (paper §3): every target pixel looks
//! up the reference map where the anchor warp sends it (backward warp), and
//! the displacement found there is carried into the target's space and units.

use glam::{DMat2, DVec2, Vec2, Vec3};
use rayon::prelude::*;

use crate::align::rbf::RbfTransform;
use crate::maps::sample_bilinear;
use crate::maps::tiles::TILE_PIXELS;
use crate::maps::{VectorTiles, TILE_PX};
use crate::{MapChannel, MapFrame, MovementMaps};

/// How displacement vectors are carried from the reference to the target.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum VectorMode {
    /// By the local 2×2 Jacobian of the warp for x, y and its scale
    /// (√|det|) for z, including the change of units between the frames.
    #[default]
    Jacobian,
    /// By one scale on all three axes: the faces' overall scale
    /// ([`warp_scale`]: the ratio of the two faces' sizes by their feature
    /// anchors), drawn toward life size where both units are known
    /// ([`movement_scale`]: [`FACE_SCALE_SHARE`] of it from the faces'
    /// sizes, the rest from the change of units).
    Similarity,
    /// By the change of units alone: a movement keeps its physical length
    /// whatever the size of the face, as in statistical face models
    /// (ICT-FaceKit, FLAME) whose expression offsets do not depend on
    /// identity. For life-size models whose units are known; falls back to
    /// [`VectorMode::Similarity`] where either frame's unit is unknown.
    Units,
    /// Copied as they are.
    None,
}

/// How much of the movements' scale [`VectorMode::Similarity`] takes from
/// the faces' sizes where both units are known, on a log scale: the
/// movements are scaled by `face^share · units^(1 − share)` (`face`: the
/// faces' scale by their feature anchors, [`warp_scale`]; `units`: the
/// change of units, [`unit_ratio`]). A face's features measure its size
/// with the error of its own proportions (two extreme evaluation people's
/// features 14 % larger than the scale they were made at), and a face's
/// movements do not grow with its proportions; life size alone misses a
/// face made larger or smaller. Decided on the evaluation people's dev half
/// (docs/rig-accuracy-people.md): shares 1, 0.8, 0.7, 0.6, 0.5, 0.3, 0
/// gave the registered lookup 7.1, 6.8, 6.8, 7.0, 7.3, 7.9, 7.8 % visible,
/// the worst person 18.4, 14.7, 13.2, 12.1, 11.4, 11.4, 14.4 % (the mean
/// over the six, for 1 to 0.3: 8.68, 7.88, 7.62, 7.47, 7.47, 7.75 %; the
/// median decided, as it does the project's other settings).
pub const FACE_SCALE_SHARE: f64 = 0.7;

/// What vectors carried by `mode` are scaled by (target model units per
/// reference model unit), given the faces' scale (`face_scale`,
/// [`warp_scale`]), the change of units where both are known
/// (`unit_ratio`, [`unit_ratio`]) and the share of the faces' scale in it
/// for [`VectorMode::Similarity`] (`face_share`, [`FACE_SCALE_SHARE`] by
/// default; clamped to 0–1, 1 where it is not finite). Where either unit is
/// unknown, the faces' scale alone (also for [`VectorMode::Units`]).
/// [`VectorMode::Jacobian`] and [`VectorMode::None`] scale by the faces'
/// scale here (their own maps are the warp's).
///
/// ```
/// use movemap_core::align::warp::{movement_scale, VectorMode};
/// // A face 1.2× the reference's in mm against cm: 10 × 1.2^0.5.
/// let s = movement_scale(VectorMode::Similarity, 12.0, Some(10.0), 0.5);
/// assert!((s - 10.0 * 1.2f64.sqrt()).abs() < 1e-12);
/// assert_eq!(movement_scale(VectorMode::Units, 12.0, Some(10.0), 0.5), 10.0);
/// assert_eq!(movement_scale(VectorMode::Similarity, 12.0, None, 0.5), 12.0);
/// ```
pub fn movement_scale(
    mode: VectorMode,
    face_scale: f64,
    unit_ratio: Option<f64>,
    face_share: f64,
) -> f64 {
    let Some(ratio) = unit_ratio.filter(|r| r.is_finite() && *r > 0.0) else {
        return face_scale;
    };
    match mode {
        VectorMode::Units => ratio,
        VectorMode::Similarity if face_scale.is_finite() && face_scale > 0.0 => {
            let share = if face_share.is_finite() {
                face_share.clamp(0.0, 1.0)
            } else {
                1.0
            };
            ratio * (face_scale / ratio).powf(share)
        }
        _ => face_scale,
    }
}

/// Grid spacing, in pixels, at which the warp is evaluated exactly.
pub const WARP_GRID_STEP_PX: u32 = 4;

/// Target model units per reference model unit, when both units are known.
pub fn unit_ratio(reference: &MapFrame, target: &MapFrame) -> Option<f64> {
    Some(reference.unit.metres_per_unit()? / target.unit.metres_per_unit()?)
}

/// The faces' overall scale: target model units per reference model unit.
/// With `face_scale_px` (reference pixels per target pixel, the faces'
/// size ratio by their feature anchors: [`AnchorPairs::face_scale_px`]),
/// that ratio through both frames; without, the determinant of the warp's
/// affine part. What [`VectorMode::Similarity`] scales movements by, and
/// what registers the target's depths with the reference's.
///
/// The affine part alone misjudges faces of other shapes: the thin-plate
/// kernel grows faster than linearly and takes up part of a change of size
/// (the bundled MakeHuman head measures 0.62× the reference by it, 0.97× by
/// its eyes' width), and every movement with it
/// (docs/rig-accuracy-people.md).
///
/// [`AnchorPairs::face_scale_px`]: crate::align::anchors::AnchorPairs::face_scale_px
pub fn warp_scale(
    reference_frame: &MapFrame,
    target_frame: &MapFrame,
    reference_from_target: &RbfTransform,
    face_scale_px: Option<f64>,
) -> f64 {
    let (lr, lt_inv) = (linear(reference_frame), linear(target_frame).inverse());
    let m = match face_scale_px {
        Some(px) => DMat2::from_diagonal(DVec2::splat(px)),
        None => reference_from_target.affine_part().0,
    };
    (lt_inv * m.inverse() * lr).determinant().abs().sqrt()
}

pub(crate) fn linear(frame: &MapFrame) -> DMat2 {
    let [a, b] = frame.pixel_from_model;
    DMat2::from_cols(DVec2::new(a[0], b[0]), DVec2::new(a[1], b[1]))
}

/// Where each target pixel centre falls in the reference's pixel space, and
/// the 2×2 map (reference model units → target model units) for vectors there.
pub struct WarpField {
    /// Target frame.
    pub frame: MapFrame,
    /// Reference pixel position of every target pixel centre (row-major).
    pub reference_px: Vec<DVec2>,
    /// Per target pixel: the linear map for a displacement's x, y.
    pub vector_map: Vec<DMat2>,
}

/// A warp read at any target pixel point from its values on the target
/// frame's pixel centres (exact every few, bilinear between, as
/// [`warp_field`] makes them), exact off the grid: what the map lookup and
/// the surface lookups' carry read per vertex (a 2.2 M-vertex head's exact
/// warps were a second of its rig).
pub struct GridWarp<'a> {
    warp: &'a RbfTransform,
    grid: Vec<DVec2>,
    size: [i64; 2],
}

impl<'a> GridWarp<'a> {
    /// The grid of `warp` over a frame of `size_px`, exact every `step_px`
    /// pixel centres ([`WARP_GRID_STEP_PX`] for the map lookup).
    pub fn new(warp: &'a RbfTransform, size_px: [u32; 2], step_px: u32) -> GridWarp<'a> {
        GridWarp {
            warp,
            grid: warp.apply_to_pixel_centres_fast(size_px, step_px),
            size: size_px.map(i64::from),
        }
    }

    /// W(p), bilinear between pixel centres; exact outside them.
    pub fn apply(&self, p: DVec2) -> DVec2 {
        let (u, v) = (p.x - 0.5, p.y - 0.5);
        let [gw, gh] = self.size;
        if !(u.is_finite() && v.is_finite()) {
            return self.warp.apply(p);
        }
        let (i, j) = (u.floor() as i64, v.floor() as i64);
        if i < 0 || j < 0 || i + 1 >= gw || j + 1 >= gh {
            return self.warp.apply(p);
        }
        let (fx, fy) = (u - i as f64, v - j as f64);
        let at = |di: i64, dj: i64| self.grid[((j + dj) * gw + i + di) as usize];
        (at(0, 0) * (1.0 - fx) + at(1, 0) * fx) * (1.0 - fy)
            + (at(0, 1) * (1.0 - fx) + at(1, 1) * fx) * fy
    }
}

/// Builds the field of the backward warp `reference_from_target` (fitted from
/// target-pixel anchors to reference-pixel anchors) over the target frame;
/// `face_scale_px` as for [`warp_scale`].
pub fn warp_field(
    reference_frame: &MapFrame,
    target_frame: MapFrame,
    reference_from_target: &RbfTransform,
    mode: VectorMode,
    face_scale_px: Option<f64>,
) -> WarpField {
    let size = target_frame.size_px;
    let reference_px = reference_from_target.apply_to_pixel_centres_fast(size, WARP_GRID_STEP_PX);
    let (lr, lt_inv) = (linear(reference_frame), linear(&target_frame).inverse());
    let vector_map = match mode {
        VectorMode::None => vec![DMat2::IDENTITY; reference_px.len()],
        VectorMode::Similarity | VectorMode::Units => {
            let s = movement_scale(
                mode,
                warp_scale(
                    reference_frame,
                    &target_frame,
                    reference_from_target,
                    face_scale_px,
                ),
                unit_ratio(reference_frame, &target_frame),
                FACE_SCALE_SHARE,
            );
            vec![DMat2::from_diagonal(DVec2::splat(s)); reference_px.len()]
        }
        VectorMode::Jacobian => reference_from_target
            .jacobians_at_pixel_centres_fast(size, WARP_GRID_STEP_PX)
            .into_par_iter()
            .map(|back| lt_inv * back.inverse() * lr)
            .collect(),
    };
    WarpField {
        frame: target_frame,
        reference_px,
        vector_map,
    }
}

/// Bilinear taps of one target pixel into the reference map: four pixel
/// indices and weights over covered pixels only, renormalised.
#[derive(Clone, Copy, Default)]
pub(crate) struct Taps {
    pub(crate) index: [u32; 4],
    pub(crate) weight: [f32; 4],
}

/// The taps of a reference-pixel position, or `None` when no neighbour is covered.
pub(crate) fn taps(size_px: [u32; 2], covered: &[bool], p: DVec2) -> Option<Taps> {
    let (w, h) = (size_px[0] as i64, size_px[1] as i64);
    let (u, v) = (p.x - 0.5, p.y - 0.5);
    if !(u.is_finite() && v.is_finite()) {
        return None;
    }
    let (i0, j0) = (u.floor() as i64, v.floor() as i64);
    let (fx, fy) = ((u - i0 as f64) as f32, (v - j0 as f64) as f32);
    let mut out = Taps::default();
    let mut total = 0.0;
    for (k, (di, dj, wk)) in [
        (0, 0, (1.0 - fx) * (1.0 - fy)),
        (1, 0, fx * (1.0 - fy)),
        (0, 1, (1.0 - fx) * fy),
        (1, 1, fx * fy),
    ]
    .into_iter()
    .enumerate()
    {
        let (i, j) = (i0 + di, j0 + dj);
        if i < 0 || j < 0 || i >= w || j >= h || wk <= 0.0 {
            continue;
        }
        let at = (j * w + i) as usize;
        if covered[at] {
            out.index[k] = at as u32;
            out.weight[k] = wk;
            total += wk;
        }
    }
    if total <= 0.0 {
        return None;
    }
    for wk in &mut out.weight {
        *wk /= total;
    }
    Some(out)
}

/// The reference maps seen from the target: per target pixel, the reference
/// channel sampled (bilinear, coverage-aware) at the warped position, its
/// vector carried by the field. Target pixels whose position falls on an
/// uncovered reference pixel are uncovered.
///
/// # Performance
/// The bilinear taps are found once per target pixel and shared by all
/// channels; about 3 ms per channel at 512² on two cores.
pub fn warp_maps(maps: &MovementMaps, field: &WarpField) -> MovementMaps {
    let size = maps.frame.size_px;
    let (w, h) = (size[0] as i64, size[1] as i64);
    // Per target pixel: its taps (None: uncovered), and the z scale.
    let per_pixel: Vec<Option<(Taps, f32)>> = field
        .reference_px
        .par_iter()
        .zip(&field.vector_map)
        .map(|(p, t)| {
            let (i, j) = (p.x.floor() as i64, p.y.floor() as i64);
            let on = i >= 0 && j >= 0 && i < w && j < h && maps.covered[(j * w + i) as usize];
            if !on {
                return None;
            }
            taps(size, &maps.covered, *p).map(|taps| (taps, t.determinant().abs().sqrt() as f32))
        })
        .collect();
    // The channels' tiles (one layout for every channel of the maps).
    let layout = VectorTiles::zeros(size);
    // Per run of the output's tiles (16 pixels of a row): the reference
    // tiles its taps read, up to four (more: `None`, always evaluated). A
    // channel still in all of them leaves the whole run still unread (most
    // runs, for a channel that moves one part of the face).
    let [ow, oh] = field.frame.size_px.map(|v| v as usize);
    let runs_x = ow.div_ceil(TILE_PX);
    let run_tiles: Vec<Option<([u32; 4], usize)>> = (0..oh * runs_x)
        .into_par_iter()
        .map(|run| {
            let (y, x0) = (run / runs_x, (run % runs_x) * TILE_PX);
            let mut found = ([0u32; 4], 0usize);
            for (taps, _) in per_pixel[y * ow + x0..y * ow + (x0 + TILE_PX).min(ow)]
                .iter()
                .flatten()
            {
                for t in taps
                    .index
                    .map(|i| layout.tiled_index(i as usize) / TILE_PIXELS as u32)
                {
                    if !found.0[..found.1].contains(&t) {
                        if found.1 == 4 {
                            return None;
                        }
                        found.0[found.1] = t;
                        found.1 += 1;
                    }
                }
            }
            Some(found)
        })
        .collect();
    // Each channel is read densely (its tiles laid out in a buffer of the
    // thread's, reused from channel to channel): four taps per pixel read
    // straight from it, not through the tiles.
    let pixels = maps.frame.pixel_count();
    let channels = maps
        .channels
        .par_iter()
        .map_init(
            || vec![Vec3::ZERO; pixels],
            |dense, channel| {
                let values = &channel.displacement;
                let [rw, _] = size.map(|v| v as usize);
                for (y, row) in dense.chunks_mut(rw.max(1)).enumerate() {
                    values.row_into(y, 0, row);
                }
                let dense = &*dense;
                let displacement = VectorTiles::from_runs(field.frame.size_px, |x0, y, out| {
                    if let Some((tiles, n)) = run_tiles[y * runs_x + x0 / TILE_PX] {
                        let first = |t: u32| t * TILE_PIXELS as u32;
                        if !tiles[..n].iter().any(|&t| values.tile_moves(first(t))) {
                            return;
                        }
                    }
                    for (k, o) in out.iter_mut().enumerate() {
                        let at = y * ow + x0 + k;
                        let Some((taps, z_scale)) = &per_pixel[at] else {
                            continue;
                        };
                        let d: Vec3 = (0..4)
                            .map(|k| dense[taps.index[k] as usize] * taps.weight[k])
                            .sum();
                        let xy = field.vector_map[at] * DVec2::new(d.x as f64, d.y as f64);
                        *o = Vec3::new(xy.x as f32, xy.y as f32, d.z * z_scale);
                    }
                });
                MapChannel {
                    name: channel.name.clone(),
                    displacement,
                }
            },
        )
        .collect();
    let depth = per_pixel
        .iter()
        .map(|pixel| {
            pixel.map_or(0.0, |(taps, _)| {
                (0..4)
                    .map(|k| maps.depth[taps.index[k] as usize] * taps.weight[k])
                    .sum()
            })
        })
        .collect();
    MovementMaps {
        lines: None,
        frame: field.frame,
        covered: per_pixel.iter().map(Option::is_some).collect(),
        depth,
        channels,
    }
}

/// An RGB image warped by the field (bilinear; black outside the source).
pub fn warp_image_rgb(
    source: &[[u8; 3]],
    source_size: [u32; 2],
    field: &WarpField,
) -> Vec<[u8; 3]> {
    let covered = vec![true; source.len()];
    let as_f32: Vec<Vec3> = source
        .iter()
        .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
        .collect();
    field
        .reference_px
        .par_iter()
        .map(|p| {
            let inside = p.x >= 0.0
                && p.y >= 0.0
                && p.x <= source_size[0] as f64
                && p.y <= source_size[1] as f64;
            if !inside {
                return [0, 0, 0];
            }
            let c = sample_bilinear(
                source_size,
                &covered,
                &as_f32,
                Vec2::new(p.x as f32, p.y as f32),
            )
            .unwrap_or(Vec3::ZERO);
            [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8]
        })
        .collect()
}

/// The 50:50 blend of two images of one size (paper Fig. 7b).
pub fn blend_half(a: &[[u8; 3]], b: &[[u8; 3]]) -> Vec<[u8; 3]> {
    a.iter()
        .zip(b)
        .map(|(x, y)| std::array::from_fn(|k| (x[k] as u16 + y[k] as u16).div_ceil(2) as u8))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::align::rbf::Kernel;
    use crate::LengthUnit;

    fn plane_maps(frame: MapFrame) -> MovementMaps {
        MovementMaps::uniform(frame, "c", Vec3::new(0.1, 0.2, 0.3))
    }

    #[test]
    fn identity_warp_changes_nothing_and_units_convert() {
        let frame = MapFrame::fit_frontal(
            Vec2::splat(-10.0),
            Vec2::splat(10.0),
            64,
            0.05,
            LengthUnit::Centimetre,
        );
        let anchors: Vec<DVec2> = [
            (5.0, 5.0),
            (60.0, 8.0),
            (30.0, 50.0),
            (10.0, 40.0),
            (55.0, 55.0),
            (32.0, 20.0),
        ]
        .iter()
        .map(|&(x, y)| DVec2::new(x, y))
        .collect();
        let identity = RbfTransform::fit(&anchors, &anchors, Kernel::ThinPlate, 0.0).expect("fit");
        let maps = plane_maps(frame);
        let warped = warp_maps(
            &maps,
            &warp_field(&frame, frame, &identity, VectorMode::Jacobian, None),
        );
        for (a, b) in warped.channels[0]
            .displacement
            .to_dense()
            .iter()
            .zip(&maps.channels[0].displacement.to_dense())
        {
            assert!((*a - *b).length() < 1e-5);
        }
        // The same face in millimetres: the target frame has 10× fewer px per unit.
        let mut mm = frame;
        mm.unit = LengthUnit::Millimetre;
        for row in &mut mm.pixel_from_model {
            row[0] /= 10.0;
            row[1] /= 10.0;
        }
        let warped = warp_maps(
            &maps,
            &warp_field(&frame, mm, &identity, VectorMode::Jacobian, None),
        );
        let d = warped.channels[0].displacement.at(64 * 32 + 32);
        assert!((d - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-4, "{d}");
        let similar = warp_maps(
            &maps,
            &warp_field(&frame, mm, &identity, VectorMode::Similarity, None),
        );
        assert!(
            (similar.channels[0].displacement.at(100) - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-4
        );
    }
}
