//! The surface lookup (issue 7): 3D correspondence with the reference's own
//! mesh for what a frontal map cannot see.

use glam::{DVec2, Vec3};
use rayon::prelude::*;

use crate::align::rbf::RbfTransform;
use crate::align::warp::{movement_scale, unit_ratio, warp_scale, GridWarp};
use crate::{MapFrame, MovementMaps, VertexDeltas};

use super::batches::channels_in_batches;
use super::depth::{DepthOffsets, SURFACE_DEPTH_CELL_PX, SURFACE_DEPTH_SPREAD_PX};
use super::face_turn::{FaceTurn, OrientedPoints};
use super::fill::FillPlan;
use super::map_lookup::MapSamples;
use super::options::{RigOptions, VertexSource};
use super::reference::ReferenceSurface;
use super::surface::SurfaceLookup;
use super::RigResult;

/// At most about this many of the matched pairs (every k-th) fit each
/// face's plane of symmetry for its turn ([`FaceTurn::by_symmetry`]): 2000
/// found the same turns as 4000 on the evaluation people.
const SYMMETRY_POINTS: usize = 2000;

/// At most about this many of the matched pairs (every k-th) stand for
/// each face's surface, among which the mirror partners are sought.
const SYMMETRY_CLOUD_POINTS: usize = 20_000;

/// How far a point's mirror image may lie from the surface when its partner
/// is sought, in reference pixels (as a length; the registration's reach).
const SYMMETRY_REACH_PX: f64 = 12.0;

/// Settings of the surface lookup.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceOptions {
    /// Farthest match, in reference pixels (as a length).
    pub max_distance_px: f64,
    /// Least dot product between the target vertex's normal and the
    /// reference triangle's.
    pub min_normal_dot: f32,
    /// Fit the reference's surface to the target first (dense registration,
    /// [`super::register`]; `movemap rig --lookup registered`), then match
    /// on the fitted surface.
    pub register: Option<super::register::RegisterOptions>,
}

impl Default for SurfaceOptions {
    fn default() -> Self {
        SurfaceOptions {
            max_distance_px: 6.0,
            min_normal_dot: 0.3,
            register: None,
        }
    }
}

/// Carries each target vertex into the reference's model space for the
/// surface lookup: x, y by the anchor warp, z by the faces' scale
/// (returned: target units per reference unit) and the local depth offset
/// between target and reference (the median over 8-px cells of the
/// vertices the map pass `source` marks sampled, where the reference's depth
/// is smooth, interpolated bilinearly between cell centres). NaN where a vertex leaves the maps' frame; `None` when the warp
/// is degenerate.
fn carry_into_reference(
    maps: &MovementMaps,
    target_frame: &MapFrame,
    reference_from_target: &RbfTransform,
    positions: &[Vec3],
    source: &[VertexSource],
    face_scale_px: Option<f64>,
) -> Option<(f64, Vec<Vec3>)> {
    let scale = warp_scale(
        &maps.frame,
        target_frame,
        reference_from_target,
        face_scale_px,
    );
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    // x, y in the reference's model space; z by the warp's scale. A target
    // with more vertices than its frame has pixels reads the warp from its
    // values at the pixel centres (bilinear between), the rest exactly: a
    // 2.2 M-vertex head's exact warps took a second of its rig.
    let [w, h] = target_frame.size_px.map(|s| s as usize);
    let grid = (positions.len() > w * h)
        .then(|| GridWarp::new(reference_from_target, target_frame.size_px, 1));
    let carried: Vec<Option<(DVec2, glam::Vec2)>> = positions
        .par_iter()
        .map(|q| {
            let p = target_frame.pixel_from_model_point(q.truncate()).as_dvec2();
            let r = match &grid {
                Some(grid) => grid.apply(p),
                None => reference_from_target.apply(p),
            };
            let model = maps.frame.model_from_pixel_point(r.as_vec2())?;
            Some((r, model))
        })
        .collect();
    // Depth offset per 8-px target cell: median of (map depth − z / scale)
    // over sampled vertices where the reference's depth is smooth,
    // interpolated between cell centres.
    let max_spread = (SURFACE_DEPTH_SPREAD_PX / maps.frame.px_per_unit()) as f32;
    let samples = positions
        .iter()
        .zip(&carried)
        .zip(source)
        .filter(|(_, s)| **s == VertexSource::Sampled)
        .filter_map(|((q, c), _)| {
            let (r, _) = c.as_ref()?;
            let depth = crate::maps::sample_bilinear_smooth(
                maps.frame.size_px,
                &maps.covered,
                &maps.depth,
                r.as_vec2(),
                max_spread,
            )?;
            Some((*q, depth - (q.z as f64 / scale) as f32))
        });
    let registration = DepthOffsets::new(target_frame, SURFACE_DEPTH_CELL_PX, samples);
    let points: Vec<Vec3> = positions
        .iter()
        .zip(&carried)
        .map(|(q, c)| match c {
            Some((_, model)) => {
                model.extend((q.z as f64 / scale) as f32 + registration.smooth_at(*q))
            }
            None => Vec3::splat(f32::NAN),
        })
        .collect();
    Some((scale, points))
}

/// Rigs a target by 3D correspondence (issue 7): each vertex is carried into
/// the reference's space (x, y by the anchor warp; z by the warp's scale and
/// the local depth offset between target and reference, the median over
/// 8-px cells of the vertices the maps see where the reference's depth is
/// smooth, interpolated between cell centres), matched to the closest point of the reference surface whose
/// normal agrees with its own ([`crate::rig::surface::SurfaceLookup`]), and takes
/// the reference's displacement there exactly, scaled by the warp's overall
/// scale (or by the change of units alone with [`VectorMode::Units`](crate::align::warp::VectorMode::Units)).
/// Vertices without a match keep [`super::rig_vertices`]'s result. `movemap rig
/// --lookup surface` fits `reference_from_target` on the anchors and the
/// mouth line ([`super::rig_target`] with [`super::Lookup::Surface`]).
pub fn rig_vertices_surface(
    maps: &MovementMaps,
    target_frame: &MapFrame,
    reference_from_target: &RbfTransform,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    reference: &ReferenceSurface,
    options: &RigOptions,
) -> RigResult {
    RigResult::collect(|sink| {
        let (source, _) = rig_vertices_surface_each(
            maps,
            target_frame,
            reference_from_target,
            positions,
            triangles,
            None,
            reference,
            options,
            sink,
        );
        source
    })
}

/// [`rig_vertices_surface`], handing each channel to `sink` as it is done
/// (in channel order); returns where each vertex's displacement came from
/// and the face's turn that every movement was turned by ([`FaceTurn`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn rig_vertices_surface_each(
    maps: &MovementMaps,
    target_frame: &MapFrame,
    reference_from_target: &RbfTransform,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    target_raster: Option<&crate::maps::raster::Raster>,
    reference: &ReferenceSurface,
    options: &RigOptions,
    sink: &mut dyn FnMut(usize, VertexDeltas),
) -> (Vec<VertexSource>, Option<FaceTurn>) {
    let surface = &reference.options;
    // The map pass for what the surface cannot match, without its line
    // guard (the fill is planned below, for the unmatched vertices only).
    let mut samples = MapSamples::new(
        maps,
        target_frame,
        reference_from_target,
        positions,
        triangles,
        target_raster,
        &RigOptions {
            line_guard_px: 0,
            // Where the warp sends them: the vertices left to the maps here
            // lie at the surface's ends, and moved to the nearest point of
            // the maps' surface the people's hidden vertices lost (dev
            // half 8.4 → 8.6 %).
            nearest_px: 0.0,
            ..*options
        },
    );
    let mut source = samples.source.clone();
    let Some((scale, points)) = carry_into_reference(
        maps,
        target_frame,
        reference_from_target,
        positions,
        &source,
        options.face_scale_px,
    ) else {
        channels_in_batches(
            maps.channels.len(),
            positions.len(),
            options.still_fraction,
            || None,
            |start, out| samples.channels(&maps.channels[start..start + out.len()], out),
            sink,
        );
        return (source, None);
    };
    // With the registration, the reference's surface as fitted to the
    // target: the same triangles and movements, where the target lies; with
    // its second fit, the target matched as it is shaped.
    let (points, fitted, shaped) = match surface.register {
        None => (points, None, false),
        Some(register) => {
            let first = super::register::register(
                reference.positions,
                reference.triangles,
                &points,
                triangles,
                maps.frame.px_per_unit(),
                &register,
            )
            .positions;
            let second = register.shaped.and_then(|shaped| {
                super::shaped::fit_shaped(
                    &super::shaped::ReferenceSide {
                        positions: reference.positions,
                        triangles: reference.triangles,
                        frame: &maps.frame,
                    },
                    &super::shaped::TargetSide {
                        positions,
                        triangles,
                        frame: target_frame,
                        reference_from_target,
                        carried: &points,
                        raster: target_raster,
                    },
                    &first,
                    &register,
                    &shaped,
                )
            });
            match second {
                Some(fit) => (fit.target, Some(fit.fitted), true),
                None => (points, Some(first), false),
            }
        }
    };
    // The target's normals as matched: its own (the warped copy's x and y
    // are stretched, its normals not), or the shaped copy's (turned by the
    // similarity).
    let normals = crate::vertex_normals(if shaped { &points } else { positions }, triangles);
    let lookup_cell = (surface.max_distance_px / maps.frame.px_per_unit()) as f32;
    let lookup = SurfaceLookup::new(
        fitted.as_deref().unwrap_or(reference.positions),
        reference.triangles,
        lookup_cell,
    );
    let max_distance = (surface.max_distance_px / maps.frame.px_per_unit()) as f32;
    let matches = lookup.closest_all(&points, &normals, max_distance, surface.min_normal_dot);
    // Vectors by the warp's scale, or by the change of units alone.
    let vector_scale = movement_scale(
        options.vectors,
        scale,
        unit_ratio(&maps.frame, target_frame),
        options.face_scale_share,
    ) as f32;
    // The face's yaw and roll against the reference's, by the matched
    // pairs: every movement, matched, sampled or filled, is turned by it.
    let (from, to): (Vec<Vec3>, Vec<Vec3>) = positions
        .iter()
        .zip(&matches)
        .filter_map(|(p, m)| Some((lookup.interpolate(m.as_ref()?, reference.positions), *p)))
        .unzip();
    // Its yaw and roll from the two faces' planes of symmetry, which the
    // correspondence's own errors do not tip.
    let turn = FaceTurn::fit(&from, &to).map(|turn| {
        // Every k-th matched pair stands for each face's surface, every
        // k'-th of those is mirrored.
        let reference_normals: Vec<Vec3> = matches
            .iter()
            .filter_map(|m| m.as_ref())
            .map(|m| {
                let [a, b, c] = reference.triangles[m.triangle as usize]
                    .map(|v| reference.positions[v as usize]);
                (b - a).cross(c - a).normalize_or_zero()
            })
            .collect();
        let target_normals: Vec<Vec3> = matches
            .iter()
            .zip(&normals)
            .filter(|(m, _)| m.is_some())
            .map(|(_, n)| *n)
            .collect();
        let sample = |values: &[Vec3], count: usize| -> Vec<Vec3> {
            values
                .iter()
                .step_by((values.len() / count).max(1))
                .copied()
                .collect()
        };
        let reach = (SYMMETRY_REACH_PX / maps.frame.px_per_unit()) as f32;
        let target_reach = reach * scale as f32;
        let target_cloud = OrientedPoints::new(
            &sample(&to, SYMMETRY_CLOUD_POINTS),
            &sample(&target_normals, SYMMETRY_CLOUD_POINTS),
            target_reach,
        );
        let reference_cloud = OrientedPoints::new(
            &sample(&from, SYMMETRY_CLOUD_POINTS),
            &sample(&reference_normals, SYMMETRY_CLOUD_POINTS),
            reach,
        );
        let (target_points, target_normals) = (
            sample(&to, SYMMETRY_POINTS),
            sample(&target_normals, SYMMETRY_POINTS),
        );
        let (reference_points, reference_normals) = (
            sample(&from, SYMMETRY_POINTS),
            sample(&reference_normals, SYMMETRY_POINTS),
        );
        turn.by_symmetry(
            (&target_cloud, &target_points, &target_normals),
            target_reach,
            (&reference_cloud, &reference_points, &reference_normals),
            reach,
        )
    });
    let rotation = turn.map_or(glam::Mat3::IDENTITY, |t| t.rotation());
    for (s, m) in source.iter_mut().zip(&matches) {
        if m.is_some() {
            *s = VertexSource::Surface;
        }
    }
    // The matched vertices' map samples would be overwritten: not read.
    samples.leave_out(|v| matches[v].is_some());
    let known: Vec<bool> = source
        .iter()
        .map(|s| matches!(s, VertexSource::Surface | VertexSource::Sampled))
        .collect();
    let fade = (options.fade_px / target_frame.px_per_unit()) as f32;
    channels_in_batches(
        maps.channels.len(),
        positions.len(),
        options.still_fraction,
        || FillPlan::new(positions, triangles, &known, fade, options),
        |start, batch| {
            samples.channels(&maps.channels[start..start + batch.len()], batch);
            for (c, out) in batch.iter_mut().enumerate() {
                let reference_deltas = &reference.deltas[start + c];
                out.par_iter_mut().zip(&matches).for_each(|(out, m)| {
                    if let Some(m) = m {
                        *out = lookup.interpolate(m, reference_deltas) * vector_scale;
                    }
                    *out = rotation * *out;
                });
            }
        },
        sink,
    );
    (source, turn)
}
