//! The registration's second fit, on the target as it is shaped (issue 17).
//!
//! The first fit ([`super::register`]) matches the reference to the target
//! *carried* into the reference's space by the anchor warp: x and y warped
//! in the frontal projection, z scaled. That copy's shape is the target's
//! distorted by the warp (stretched across, not in depth), so between the
//! anchors the correspondence follows the frontal projection: on a steep
//! part (the sides of the nose, the cheeks towards the ears, under the jaw)
//! a pixel of the warp is a long way along the surface.
//!
//! Here the target is carried by a similarity alone (the one that takes it
//! nearest its warped copy), keeping its shape, and the reference is fitted
//! to it again, starting from where the first fit left it (each fitted
//! vertex at its point of the warped copy, taken to the same point of the
//! shaped one), with
//! - *pins*: every correspondence the warp was fitted on (the anchors and
//!   the mouth line's points) held in 3D, the reference's front surface
//!   under the point's reference pixel at the target's front surface under
//!   its target pixel ([`ShapedOptions::pin_weight`]);
//! - *holds*: the reference's vertices near its own borders (the lids' and
//!   the lips' margins, where the first fit's border matches, mouth line and
//!   relief put the two faces' openings together) kept where the first fit
//!   put them ([`ShapedOptions::hold_radius_px`], [`ShapedOptions::hold_weight`]);
//!
//! and a membrane that now interpolates the displacements along the
//! surface in 3D. Decided on the evaluation people's dev half
//! (docs/rig-accuracy-people.md).

use glam::{Vec2, Vec3};

use crate::align::rbf::RbfTransform;
use crate::maps::project;
use crate::maps::raster::{rasterize, Raster, NO_TRIANGLE};
use crate::{MapFrame, Similarity};

use super::point_grid::PointGrid;
use super::register::{border_vertices, register_constrained, Constraints, Pin, RegisterOptions};
use super::surface::SurfaceLookup;

/// Settings of the second fit ([`RegisterOptions::shaped`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapedOptions {
    /// Stiffness of its first step (it ends at the first fit's
    /// [`RegisterOptions::stiffness_end`], in [`ShapedOptions::steps`]
    /// steps): it starts from a fitted surface, not from the reference.
    pub stiffness_start: f64,
    /// Steps from its first stiffness to the last (geometric), each of the
    /// first fit's [`RegisterOptions::passes`]: on the evaluation people's
    /// dev half, 5, 3, 2 and 1 steps gave 7.1, 7.1, 7.1 and 7.3 % visible.
    pub steps: usize,
    /// Weight of each of the warp's correspondences, against an inner
    /// match's 1. Started from the first fit, which already holds them, the
    /// pins need little weight, and a face detector's anchors are a
    /// millimetre or two off: on the evaluation people's dev half, weights
    /// 0, 1, 3, 10, 100 gave the registered lookup 6.8, 6.8, 6.7, 6.7,
    /// 6.8 % visible and with anchors found 7.5, 7.5, 7.6, 7.8, 8.2 %.
    pub pin_weight: f64,
    /// Reference vertices within this distance (reference pixels, as a
    /// length) of one of its border vertices are held where the first fit
    /// put them.
    pub hold_radius_px: f64,
    /// Weight of each hold, against an inner match's 1.
    pub hold_weight: f64,
}

impl Default for ShapedOptions {
    fn default() -> Self {
        ShapedOptions {
            stiffness_start: 20.0,
            steps: 2,
            pin_weight: 3.0,
            hold_radius_px: 8.0,
            hold_weight: 10.0,
        }
    }
}

/// The target as it is shaped, in the reference's space, and the reference
/// fitted to it.
pub(super) struct ShapedFit {
    /// The target's positions by the similarity (reference units).
    pub target: Vec<Vec3>,
    /// The reference's positions fitted to `target`.
    pub fitted: Vec<Vec3>,
}

/// The reference's surface and the frame of its maps, for [`fit_shaped`].
pub(super) struct ReferenceSide<'a> {
    pub positions: &'a [Vec3],
    pub triangles: &'a [[u32; 3]],
    pub frame: &'a MapFrame,
}

/// The target as the rig sees it: its own positions and frame, the warp
/// from its pixels into the reference's, and its copy carried by that warp.
pub(super) struct TargetSide<'a> {
    pub positions: &'a [Vec3],
    pub triangles: &'a [[u32; 3]],
    pub frame: &'a MapFrame,
    pub reference_from_target: &'a RbfTransform,
    /// Per vertex, its point in the reference's space by the warp (NaN
    /// where it has none).
    pub carried: &'a [Vec3],
    /// The target's frontal raster in `frame`, where the rig has one
    /// (`None`: rasterised here).
    pub raster: Option<&'a Raster>,
}

/// Above this many triangles the second fit is left out (the first fit's
/// stands): its closest-point grid over the warped copy and the target's
/// raster took a 2.2 M-vertex head's rig from 5.5–5.7 to 7.3–8.2 s
/// (alternated in one run), where the first fit works on a clustered copy
/// ([`super::register::CLUSTER_ABOVE_TRIANGLES`], the same bound).
pub const SHAPED_MAX_TRIANGLES: usize = super::register::CLUSTER_ABOVE_TRIANGLES;

/// The second fit: `first` is the reference fitted to `target.carried`.
/// `None` where no similarity takes the target near its warped copy (fewer
/// than three carried vertices), or for a target of more than
/// [`SHAPED_MAX_TRIANGLES`].
pub(super) fn fit_shaped(
    reference: &ReferenceSide,
    target: &TargetSide,
    first: &[Vec3],
    register: &RegisterOptions,
    shaped: &ShapedOptions,
) -> Option<ShapedFit> {
    if target.triangles.len() > SHAPED_MAX_TRIANGLES {
        return None;
    }
    let px_per_unit = reference.frame.px_per_unit();
    let (from, to): (Vec<Vec3>, Vec<Vec3>) = target
        .positions
        .iter()
        .zip(target.carried)
        .filter(|(p, q)| p.is_finite() && q.is_finite())
        .map(|(p, q)| (*p, *q))
        .unzip();
    let (similarity, _) = Similarity::fit(&from, &to, true)?;
    let shaped_target: Vec<Vec3> = target
        .positions
        .iter()
        .map(|p| similarity.transform_point(*p))
        .collect();
    let reach = (register.max_distance_px / px_per_unit) as f32;

    // Where the first fit left each reference vertex: its point of the
    // warped copy, at the same point of the shaped one.
    let carried_triangles: Vec<[u32; 3]> = target
        .triangles
        .iter()
        .filter(|t| t.iter().all(|&v| target.carried[v as usize].is_finite()))
        .copied()
        .collect();
    let on_carried = SurfaceLookup::new(target.carried, &carried_triangles, reach);
    let first_normals = crate::vertex_normals(first, reference.triangles);
    let on_first = on_carried.closest_all(first, &first_normals, reach, -1.0);
    let start: Vec<Vec3> = first
        .iter()
        .zip(&on_first)
        .map(|(f, m)| match m {
            Some(m) => on_carried.interpolate(m, &shaped_target),
            None => *f,
        })
        .collect();

    // The warp's correspondences, each between the two faces' front
    // surfaces.
    let target_projected = project(target.frame, target.positions);
    let own_raster;
    let target_raster = match target.raster {
        Some(raster) => raster,
        None => {
            own_raster = rasterize(&target_projected, target.triangles, target.frame.size_px);
            &own_raster
        }
    };
    let reference_projected = project(reference.frame, reference.positions);
    let reference_raster = rasterize(
        &reference_projected,
        reference.triangles,
        reference.frame.size_px,
    );
    let pins: Vec<Pin> = target
        .reference_from_target
        .centres()
        .into_iter()
        .filter_map(|c| {
            let (tt, tw) = front_point(
                target_raster,
                &target_projected,
                target.triangles,
                c.as_vec2(),
            )?;
            let r = target.reference_from_target.apply(c);
            let (rt, rw) = front_point(
                &reference_raster,
                &reference_projected,
                reference.triangles,
                r.as_vec2(),
            )?;
            let held: Vec3 = (0..3).map(|k| shaped_target[tt[k] as usize] * tw[k]).sum();
            let at: Vec3 = (0..3)
                .map(|k| reference.positions[rt[k] as usize] * rw[k])
                .sum();
            // A pixel that shows another part on one face (the far side of
            // an opening): no pin.
            ((held - at).length() <= reach).then_some(Pin {
                triangle: rt,
                weights: rw,
                target: held,
            })
        })
        .collect();

    // The reference's vertices near its borders, held where the first fit
    // put them.
    let radius = (shaped.hold_radius_px / px_per_unit) as f32;
    let on_border = border_vertices(reference.positions.len(), reference.triangles);
    let holds: Vec<(u32, Vec3)> = if radius > 0.0 {
        let grid = PointGrid::new(reference.positions, radius, |v| on_border[v]);
        (0..reference.positions.len())
            .filter(|&v| on_first[v].is_some())
            .filter(|&v| {
                let p = reference.positions[v];
                let mut near = false;
                grid.for_each_near(p, |b| {
                    near |= (reference.positions[b as usize] - p).length() <= radius;
                });
                near
            })
            .map(|v| (v as u32, start[v]))
            .collect()
    } else {
        Vec::new()
    };

    let options = RegisterOptions {
        stiffness_start: shaped.stiffness_start,
        steps: shaped.steps,
        ..*register
    };
    let fitted = register_constrained(
        reference.positions,
        reference.triangles,
        &shaped_target,
        target.triangles,
        px_per_unit,
        &options,
        &Constraints {
            start: Some(&start),
            pins: &pins,
            pin_weight: shaped.pin_weight,
            holds: &holds,
            hold_weight: shaped.hold_weight,
        },
    )
    .positions;
    Some(ShapedFit {
        target: shaped_target,
        fitted,
    })
}

/// The front triangle of `raster` at the pixel `p` lies in, and `p`'s
/// barycentric weights in it (`projected`: the triangles' corners in the
/// raster's pixels; weights outside the triangle, where `p` lies in the
/// pixel but off its centre's triangle, clamped onto it).
fn front_point(
    raster: &Raster,
    projected: &[Vec3],
    triangles: &[[u32; 3]],
    p: Vec2,
) -> Option<([u32; 3], [f32; 3])> {
    let [w, h] = raster.size_px;
    if !(p.x >= 0.0 && p.y >= 0.0 && p.x < w as f32 && p.y < h as f32) {
        return None;
    }
    let at = p.y as usize * w as usize + p.x as usize;
    let t = raster.triangle[at];
    if t == NO_TRIANGLE {
        return None;
    }
    let tri = triangles[t as usize];
    let [a, b, c] = tri.map(|v| projected[v as usize].truncate().as_dvec2());
    let q = p.as_dvec2();
    let area = (b - a).perp_dot(c - a);
    if area == 0.0 || !area.is_finite() {
        return Some((tri, raster.weights[at]));
    }
    let wb = (q - a).perp_dot(c - a) / area;
    let wc = (b - a).perp_dot(q - a) / area;
    let weights = [1.0 - wb - wc, wb, wc].map(|x: f64| x.max(0.0));
    let sum: f64 = weights.iter().sum();
    if sum <= 0.0 {
        return Some((tri, raster.weights[at]));
    }
    Some((tri, weights.map(|x| (x / sum) as f32)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_front_point_is_the_pixels_point_of_its_front_triangle() {
        // Two triangles over each other: the front one (z 1) is found, and
        // the point's weights reproduce it.
        let projected = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(8.0, 0.0, 0.0),
            Vec3::new(0.0, 8.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(8.0, 0.0, 1.0),
            Vec3::new(0.0, 8.0, 1.0),
        ];
        let triangles = [[0, 1, 2], [3, 4, 5]];
        let raster = rasterize(&projected, &triangles, [8, 8]);
        let p = Vec2::new(2.3, 1.7);
        let (tri, w) = front_point(&raster, &projected, &triangles, p).expect("covered");
        assert_eq!(tri, [3, 4, 5]);
        let at: Vec2 = (0..3)
            .map(|k| projected[tri[k] as usize].truncate() * w[k])
            .sum();
        assert!((at - p).length() < 1e-5, "{at}");
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!(front_point(&raster, &projected, &triangles, Vec2::new(7.5, 7.5)).is_none());
        assert!(front_point(&raster, &projected, &triangles, Vec2::new(-1.0, 2.0)).is_none());
    }

    #[test]
    fn border_vertices_are_those_of_edges_used_once() {
        // A square of two triangles: every vertex is on the border; a fan
        // of four around a centre: the centre is not.
        assert_eq!(border_vertices(4, &[[0, 1, 2], [0, 2, 3]]), vec![true; 4]);
        let fan = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]];
        assert_eq!(
            border_vertices(5, &fan),
            vec![false, true, true, true, true]
        );
    }
}
