//! The one rig path (process 3 end to end): the reference's maps, both
//! faces' anchors and a target in, the target's per-vertex movements and a
//! report out. The command line, the GUI, the demo, the benches and the
//! accuracy evaluation all call [`rig_target`].
//!
//! ```text
//! AnchorPairs ──fit──▶ RbfTransform (W: target px → reference px)
//!      │ + mouth line of both faces (with_mouth_line)
//!      ▼
//! rig_with_warp ──Lookup::Map──▶ rig_vertices ─────────────┐
//!      └─────────Lookup::Surface─▶ rig_vertices_surface ───┴▶ RigResult ──into_rig──▶ Rig
//! ```
//!
//! **A failed mouth line.** The mouth line is an addition to the anchors of
//! every lookup, never a condition of it: where either face has no
//! mouth line (no `lips.00`/`lips.02` anchors, no surface between the lips)
//! or the warp with it cannot be fitted or folds where the anchors alone do
//! not, the rig uses the warp of the anchors alone, and
//! [`MouthLineFit::fallback`] says why. Every front end reports it.

use std::time::Instant;

use glam::Vec3;

use super::reference::{ReferenceMesh, ReferenceMeshError, ReferenceSurface};
use super::surface_lookup::SurfaceOptions;
use super::visibility::faces_the_viewer_in;
use super::{RigOptions, RigResult, VertexSource};
use crate::align::anchors::AnchorPairs;
use crate::align::mouth::with_mouth_line;
use crate::align::rbf::{Kernel, RbfError, RbfTransform};
use crate::maps::raster::{rasterize, Raster};
use crate::maps::{project, ScanDepth};
use crate::VertexDeltas;
use crate::{MapFrame, MovementMaps};

/// How each vertex finds its movement.
///
/// The default is [`Lookup::Registered`], decided on the evaluation's test
/// half (docs/rig-accuracy-people.md: 9.8 % visible and 9.7 % over the whole
/// face against the map lookup's 13.0 % and 17.8 %; inner lips 7.4 against
/// 36.5 %); it needs the reference's own mesh ([`super::ReferenceMesh`], stored
/// in every maps file `movemap build-maps` writes). The map lookup needs only
/// the maps and is 3–5× faster.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Lookup {
    /// The paper's rule: sample the frontal maps where the warp sends the
    /// vertex (moved to the nearest point of the maps' surface within
    /// [`super::RigOptions::nearest_px`]).
    Map,
    /// 3D correspondence with the reference's own mesh (issue 7).
    Surface,
    /// The surface lookup on the reference's surface fitted to the target
    /// first by non-rigid ICP (issue 17, [`super::register`]).
    #[default]
    Registered,
}

/// A warp, its mouth line and the share where it folds.
type ChosenWarp = (RbfTransform, Option<MouthLineFit>, f64);

const NO_MOUTH_LINE: &str = "no mouth line found (lip corner anchors lips.00/lips.02 missing on a face, or no surface between the lips)";
const MOUTH_LINE_FOLDS: &str =
    "the warp with the mouth line folds (the mouth line disagrees with the lip anchors)";

/// The target as the rig sees it.
#[derive(Clone, Copy, Debug)]
pub struct RigTarget<'a> {
    /// Vertex positions, target model space.
    pub positions: &'a [Vec3],
    /// Triangles (vertex ids).
    pub triangles: &'a [[u32; 3]],
    /// The frontal frame the target's anchors are given in.
    pub frame: &'a MapFrame,
}

/// Everything [`rig_target`] may be told.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigSettings {
    /// How each vertex finds its movement.
    pub lookup: Lookup,
    /// Radial function of the anchor warp. Default [`Kernel::Linear`]
    /// (g(r) = r): decided on the evaluation people's dev half
    /// (docs/rig-accuracy-people.md), where it beat the thin-plate spline
    /// on the visible face with every lookup (registered 8.8 → 8.3 %,
    /// eyelids 12.0 → 11.0 %, the cheek under the eyes 14.9 → 8.8 %, map
    /// lookup 11.9 → 11.5 %, no clicks 9.6 → 9.3 %; multiquadric c = 10 px
    /// was worse, 9.1 %); the test half agreeing (8.8 → 8.3 %), and the
    /// first subject (docs/rig-accuracy.md) within 0.3 point, no worse on
    /// its visible face. The thin-plate spline's r² log r spreads each
    /// anchor's pull across the face, r keeps it nearer the anchor.
    pub kernel: Kernel,
    /// Smoothing λ ≥ 0 of the anchor warp (0 interpolates the anchors).
    pub smoothing: f64,
    /// Add the mouth line of both faces to the anchors (every lookup).
    ///
    /// The map lookup took it too once the people's evaluation showed it
    /// helping there (docs/rig-accuracy-people.md; decided on its dev half:
    /// 11.5 → 11.5 % visible, the mean over the six 12.58 → 12.27 %, no
    /// person worse; the test half agreeing, 11.3 → 11.1 %, its mean 14.48 →
    /// 12.70 %; the first subject's 7.1 % unchanged): where the lips meet,
    /// the maps jump, and the anchors of the lips' contour leave the line
    /// between them to the warp. Off for a flat target (a photo's grid:
    /// no depth shows where its lips meet).
    pub mouth_line: bool,
    /// Vectors, fill, guards.
    pub options: RigOptions,
    /// Matching of the surface lookup.
    pub surface: SurfaceOptions,
}

impl Default for RigSettings {
    fn default() -> Self {
        RigSettings {
            lookup: Lookup::default(),
            kernel: Kernel::Linear,
            smoothing: 0.0,
            mouth_line: true,
            options: RigOptions::default(),
            surface: SurfaceOptions::default(),
        }
    }
}

/// The mouth line of the rig's warp.
#[derive(Clone, Debug, PartialEq)]
pub struct MouthLineFit {
    /// Target pixels of the points added to the anchors (empty: none).
    pub target_px: Vec<glam::DVec2>,
    /// Why the warp uses the anchors alone, where it does.
    pub fallback: Option<String>,
}

/// How many vertices took their movement from where.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SourceCounts {
    /// Sampled from the maps.
    pub sampled: usize,
    /// Hidden in the target's frontal view; filled.
    pub hidden: usize,
    /// Warped outside the maps' coverage; filled.
    pub outside_map: usize,
    /// On a line of the maps; filled.
    pub on_line: usize,
    /// Matched on the reference surface.
    pub matched_on_surface: usize,
}

impl SourceCounts {
    /// Share of all vertices that fell outside the reference's maps, 0–1.
    pub fn outside_share(&self) -> f64 {
        let all =
            self.sampled + self.hidden + self.outside_map + self.on_line + self.matched_on_surface;
        self.outside_map as f64 / all.max(1) as f64
    }

    /// Counts of `source`.
    pub fn of(source: &[VertexSource]) -> SourceCounts {
        let mut c = SourceCounts::default();
        for s in source {
            *match s {
                VertexSource::Sampled => &mut c.sampled,
                VertexSource::Hidden => &mut c.hidden,
                VertexSource::Uncovered => &mut c.outside_map,
                VertexSource::OnLine => &mut c.on_line,
                VertexSource::Surface => &mut c.matched_on_surface,
            } += 1;
        }
        c
    }
}

/// What [`rig_target`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct RigReport {
    /// Where the vertices' movements came from.
    pub counts: SourceCounts,
    /// The anchor names the warp was fitted on (without the mouth line).
    pub anchors: Vec<String>,
    /// The warp's mouth line (`None` with [`RigSettings::mouth_line`] off).
    pub mouth_line: Option<MouthLineFit>,
    /// Largest distance between W(target anchor) and its reference anchor, px.
    pub max_anchor_residual_px: f64,
    /// Share (0–1) of the target anchors' convex hull where the warp folds
    /// or mirrors (its Jacobian determinant is not positive); above
    /// [`MAX_FOLDED_SHARE`] the rig is refused.
    pub folded_share: f64,
    /// The share the warp folded with the neck's anchors, where they were
    /// left out because the face's anchors alone did not fold.
    pub neck_left_out: Option<f64>,
    /// How far the target's head is turned from the reference's frontal
    /// pose, from the feature anchors lifted onto both faces' depth (`None`
    /// where too few anchors have depth on both).
    pub head_rotation: Option<crate::align::pose::HeadRotation>,
    /// The face's yaw and roll against the reference's by the surface
    /// lookup's dense correspondence, which every movement was turned by
    /// (`None` for the map lookup, or where it could not be fitted).
    pub face_turn: Option<super::FaceTurn>,
    /// Channels that would have pushed an eye's lids through each other
    /// (the target's lids found from its eye anchors, [`super::Lids`]), each
    /// with the smallest factor its movements about an eye were scaled by,
    /// so that the lids close no further than where they meet, or than the
    /// reference's own lids close under the channel where that is further.
    pub lids_held: Vec<(String, f32)>,
    /// The target's triangles face away from the viewer in its frontal view
    /// (its winding is flipped); the rig took them the other way round.
    pub flipped_winding: bool,
    /// Fitting the warp, mouth line included, ms.
    pub warp_ms: f64,
    /// The lookup and the fill, ms.
    pub lookup_ms: f64,
    /// The faces' overall scale ([`crate::align::warp::warp_scale`]: target
    /// units per reference unit), what the default vectors scale movements by.
    pub face_scale: f64,
    /// Target units per reference unit by the two frames' units alone,
    /// where both are known ([`crate::align::warp::unit_ratio`]).
    pub unit_ratio: Option<f64>,
    /// What the rig's vectors scaled every movement by (target units per
    /// reference unit, [`crate::align::warp::movement_scale`]): for the
    /// default vectors the faces' scale drawn toward the change of units.
    pub movement_scale: f64,
}

/// Physical size of the target's face against the reference's (by the
/// feature anchors and both units) outside which the front ends warn that
/// the default vectors scale every movement by it.
pub const PHYSICAL_SCALE_RANGE: [f64; 2] = [0.8, 1.25];

impl RigReport {
    /// The target's face against the reference's in physical size (the
    /// faces' scale over the units' ratio), where both units are known.
    pub fn physical_scale(&self) -> Option<f64> {
        self.unit_ratio.map(|ratio| self.face_scale / ratio)
    }

    /// The target's movements against the reference's in physical length
    /// ([`RigReport::movement_scale`] over the units' ratio), where both
    /// units are known: for the default vectors
    /// [`RigReport::physical_scale`] to the power
    /// [`crate::align::warp::FACE_SCALE_SHARE`].
    pub fn physical_movement_scale(&self) -> Option<f64> {
        self.unit_ratio.map(|ratio| self.movement_scale / ratio)
    }

    /// [`RigReport::physical_scale`] where it lies outside
    /// [`PHYSICAL_SCALE_RANGE`]: a face far larger or smaller than the
    /// reference (or a wrong unit), whose movements the default vectors
    /// scale by much of it (a blink may cross the lids or leave them open).
    pub fn far_physical_scale(&self) -> Option<f64> {
        let [lo, hi] = PHYSICAL_SCALE_RANGE;
        self.physical_scale().filter(|s| !(lo..=hi).contains(s))
    }

    /// What the front ends say where [`RigReport::far_physical_scale`]
    /// holds (each adds its own remedy: the vectors that keep physical
    /// lengths).
    pub fn far_physical_scale_warning(&self) -> Option<String> {
        self.far_physical_scale().map(|physical| {
            let moved = self.physical_movement_scale().unwrap_or(physical);
            format!(
                "by its anchors the face is {physical:.2}× the reference's in physical size, and every movement is scaled by {moved:.2}× (a blink may cross the lids or leave them open)"
            )
        })
    }
}

/// A rigged target: per channel of the maps one displacement per vertex,
/// the warp used, and the report.
#[derive(Clone, Debug)]
pub struct RiggedTarget {
    /// Displacements and their sources.
    pub result: RigResult,
    /// W: target pixel → reference pixel, as used.
    pub warp: RbfTransform,
    /// What was done.
    pub report: RigReport,
}

/// Why a target could not be rigged.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RigError {
    /// The surface lookup was asked for without the reference's mesh.
    #[error("the surface lookup needs the reference's own mesh, which these maps do not hold (rebuild them with `movemap build-maps`)")]
    NoReferenceMesh,
    /// The reference's mesh does not fit the maps.
    #[error("the reference mesh: {0}")]
    Reference(#[from] ReferenceMeshError),
    /// The anchors give no warp.
    #[error("the anchor warp: {0}")]
    Warp(#[from] RbfError),
    /// The warp folds or mirrors inside the anchors.
    #[error("the anchor warp folds or mirrors {percent:.0} % of the face (mirrored or left/right-swapped anchors, or anchors under the wrong names?): check the target's anchors against the reference's{turned}")]
    Folded {
        /// Share of the anchors' hull where it does, %.
        percent: f64,
        /// Why, where the head is turned: what to do about it (or empty).
        turned: String,
    },
}

/// Points a side of the grid over the target anchors' hull where the fold
/// check evaluates W's Jacobian.
const FOLD_GRID_STEPS: u32 = 48;

/// Largest share of the target anchors' hull where the warp may fold before
/// [`rig_target`] refuses it.
pub const MAX_FOLDED_SHARE: f64 = 0.01;

/// Rigs `target` from the reference's `maps` (and, for the surface lookup,
/// its own mesh `reference`) through the warp fitted on the anchor `pairs`.
///
/// # Errors
/// [`RigError::NoReferenceMesh`] for the surface lookup without `reference`;
/// [`RigError::Reference`] when `reference` lacks one of the maps' channels;
/// [`RigError::Warp`] when the anchors cannot be fitted.
pub fn rig_target(
    maps: &MovementMaps,
    reference: Option<&ReferenceMesh>,
    target: &RigTarget,
    pairs: &AnchorPairs,
    settings: &RigSettings,
) -> Result<RiggedTarget, RigError> {
    let mut deltas = Vec::with_capacity(maps.channels.len());
    let mut rigged = rig_target_each(maps, reference, target, pairs, settings, &mut |_, d| {
        deltas.push(d)
    })?;
    rigged.result.deltas = deltas;
    Ok(rigged)
}

/// [`rig_target`], handing each channel's displacements to `sink` (channel
/// index, in order) as soon as its batch is done, so that a caller that
/// writes them out never holds the whole rig (a 2 M-vertex head's 86
/// channels are a gigabyte); the result's `deltas` are left empty.
///
/// # Errors
/// As [`rig_target`]; `sink` is called only once the warp is accepted.
pub fn rig_target_each(
    maps: &MovementMaps,
    reference: Option<&ReferenceMesh>,
    target: &RigTarget,
    pairs: &AnchorPairs,
    settings: &RigSettings,
    sink: &mut dyn FnMut(usize, VertexDeltas),
) -> Result<RiggedTarget, RigError> {
    let started = Instant::now();
    // A target wound inward (flipped normals) would put every vertex on the
    // wrong side of the line guard and the surface lookup's normal test: its
    // triangles are taken the other way round (the mesh itself is not changed).
    // One frontal raster of the target serves the winding, the head's turn
    // and the mouth line.
    let raster = rasterize(
        &project(target.frame, target.positions),
        target.triangles,
        target.frame.size_px,
    );
    let flipped: Vec<[u32; 3]>;
    let flipped_winding =
        faces_the_viewer_in(&raster, target.positions, target.triangles) == Some(false);
    let target_depth = ScanDepth::of_raster(target.frame.size_px, &raster);
    let target = &if flipped_winding {
        flipped = target
            .triangles
            .iter()
            .map(|&[a, b, c]| [a, c, b])
            .collect();
        RigTarget {
            triangles: &flipped,
            ..*target
        }
    } else {
        *target
    };
    let surface = match (settings.lookup, reference) {
        (Lookup::Map, _) => None,
        (Lookup::Surface | Lookup::Registered, None) => return Err(RigError::NoReferenceMesh),
        (Lookup::Surface, Some(mesh)) => {
            let names: Vec<&str> = maps.channels.iter().map(|c| c.name.as_str()).collect();
            Some(mesh.surface_for(&names, settings.surface)?)
        }
        (Lookup::Registered, Some(mesh)) => {
            let names: Vec<&str> = maps.channels.iter().map(|c| c.name.as_str()).collect();
            let options = SurfaceOptions {
                register: Some(settings.surface.register.unwrap_or_default()),
                ..settings.surface
            };
            Some(mesh.surface_for(&names, options)?)
        }
    };
    let fit = |p: &AnchorPairs| {
        RbfTransform::fit(&p.target, &p.reference, settings.kernel, settings.smoothing)
    };
    // Each warp's fold share is computed once: it decides the mouth line's
    // fallback and the refusal below.
    let share_of = |w: &RbfTransform, pairs: &AnchorPairs| {
        crate::align::fold::folded_share(w, &pairs.target, FOLD_GRID_STEPS)
    };
    let anchors_alone = |pairs: &AnchorPairs, why: String| -> Result<_, RigError> {
        let warp = fit(pairs)?;
        let share = share_of(&warp, pairs);
        let line = MouthLineFit {
            target_px: Vec::new(),
            fallback: Some(why),
        };
        Ok((warp, Some(line), share))
    };
    // The warp of `pairs`: with the mouth line where it is wanted and does
    // not fold, and its fold share.
    let choose = |pairs: &AnchorPairs| -> Result<ChosenWarp, RigError> {
        if !settings.mouth_line {
            let warp = fit(pairs)?;
            let share = share_of(&warp, pairs);
            return Ok((warp, None, share));
        }
        let with_line = with_mouth_line(pairs, maps, target.frame, &target_depth);
        let added = with_line.target[pairs.target.len()..].to_vec();
        if added.is_empty() {
            return anchors_alone(pairs, NO_MOUTH_LINE.into());
        }
        let warp = match fit(&with_line) {
            Ok(warp) => warp,
            Err(e) => {
                return anchors_alone(
                    pairs,
                    format!("the warp with the mouth line cannot be fitted ({e})"),
                )
            }
        };
        let share = share_of(&warp, pairs);
        let line = Some(MouthLineFit {
            target_px: added,
            fallback: None,
        });
        if share <= MAX_FOLDED_SHARE {
            return Ok((warp, line, share));
        }
        // The mouth line disagrees with the lip anchors so much that the
        // warp folds: the anchors alone, where they do not.
        let alone = anchors_alone(pairs, MOUTH_LINE_FOLDS.into())?;
        Ok(if alone.2 <= MAX_FOLDED_SHARE {
            alone
        } else {
            (warp, line, share)
        })
    };
    let (mut warp, mut mouth_line, mut folded_share) = choose(pairs)?;
    let head_rotation = crate::align::pose::head_rotation(maps, pairs, target.frame, &target_depth);
    // A neck that the target's silhouette puts far from where the
    // reference's is (a heavy jaw over the neck's top, a bust cut short) can
    // fold the warp under the jaw: the face's anchors alone, where they do
    // not. Not for a turned head: its fold is the turn's, not the neck's.
    let mut neck_left_out = None;
    let without_neck;
    let mut pairs = pairs;
    let turned = head_rotation.is_some_and(|t| t.is_turned());
    if folded_share > MAX_FOLDED_SHARE
        && !turned
        && pairs.names.iter().any(|n| n.starts_with("neck."))
    {
        without_neck = pairs.without_group("neck");
        let (w, m, share) = choose(&without_neck)?;
        if share <= MAX_FOLDED_SHARE {
            neck_left_out = Some(folded_share);
            (warp, mouth_line, folded_share) = (w, m, share);
            pairs = &without_neck;
        }
    }
    if folded_share > MAX_FOLDED_SHARE {
        return Err(RigError::Folded {
            percent: 100.0 * folded_share,
            turned: match head_rotation {
                Some(t) if t.is_turned() => format!(
                    "; the head is turned {:.0}° from the reference's frontal pose (yaw {:.0}°, pitch {:.0}°, roll {:.0}°): rotate it to face +z, y up, first",
                    t.angle_deg, t.yaw_deg, t.pitch_deg, t.roll_deg
                ),
                _ => String::new(),
            },
        });
    }
    let max_anchor_residual_px = pairs
        .target
        .iter()
        .zip(&pairs.reference)
        .map(|(t, r)| (warp.apply(*t) - *r).length())
        .fold(0.0, f64::max);
    let warp_ms = started.elapsed().as_secs_f64() * 1e3;
    let lookup_started = Instant::now();
    let options = RigOptions {
        face_scale_px: settings
            .options
            .face_scale_px
            .or_else(|| pairs.face_scale_px()),
        ..settings.options
    };
    // A channel that would push an eye's lids through each other is held
    // where they meet (or as far as it closes the reference's own).
    // Seam copies, welded once for the lids and the lookup.
    let twins = super::twins::Twins::of(target.positions, target.triangles);
    let lids = super::Lids::find(
        pairs,
        target.frame,
        target.positions,
        target.triangles,
        twins.as_ref(),
        &raster,
        options.depth_tolerance_px,
    );
    // The reference's own lids, where its mesh is there: a channel may close
    // the target's as far as it closes the reference's.
    let reference_lids = reference.map(|mesh| {
        let swapped = AnchorPairs {
            names: pairs.names.clone(),
            reference: pairs.target.clone(),
            target: pairs.reference.clone(),
        };
        let raster = rasterize(
            &project(&maps.frame, mesh.positions()),
            mesh.triangles(),
            maps.frame.size_px,
        );
        let lids = super::Lids::find(
            &swapped,
            &maps.frame,
            mesh.positions(),
            mesh.triangles(),
            super::twins::Twins::of(mesh.positions(), mesh.triangles()).as_ref(),
            &raster,
            options.depth_tolerance_px,
        );
        (mesh, lids)
    });
    let allowed = |c: usize, group: &str| -> f64 {
        reference_lids
            .as_ref()
            .and_then(|(mesh, lids)| {
                let k = mesh
                    .channels()
                    .iter()
                    .position(|n| *n == maps.channels[c].name)?;
                let deltas = &mesh.deltas()[k];
                lids.closure(group, &|v| deltas[v])
            })
            .unwrap_or(0.0)
    };
    let mut lids_held = Vec::new();
    let (source, face_turn) = rig_with_warp_each(
        maps,
        surface.as_ref(),
        target,
        twins.as_ref(),
        &warp,
        Some(&raster),
        &options,
        &mut |c, mut deltas| {
            if let Some(factor) = lids.hold(&mut deltas, &|group| allowed(c, group)) {
                lids_held.push((maps.channels[c].name.clone(), factor));
            }
            sink(c, deltas)
        },
    );
    let result = RigResult {
        deltas: Vec::new(),
        source,
    };
    let face_scale =
        crate::align::warp::warp_scale(&maps.frame, target.frame, &warp, options.face_scale_px);
    let unit_ratio = crate::align::warp::unit_ratio(&maps.frame, target.frame);
    let report = RigReport {
        counts: SourceCounts::of(&result.source),
        anchors: pairs.names.clone(),
        mouth_line,
        max_anchor_residual_px,
        folded_share,
        neck_left_out,
        head_rotation,
        face_turn,
        lids_held,
        flipped_winding,
        warp_ms,
        lookup_ms: lookup_started.elapsed().as_secs_f64() * 1e3,
        face_scale,
        unit_ratio,
        movement_scale: crate::align::warp::movement_scale(
            options.vectors,
            face_scale,
            unit_ratio,
            options.face_scale_share,
        ),
    };
    Ok(RiggedTarget {
        result,
        warp,
        report,
    })
}

/// The lookup of [`rig_target`] through a given warp: the surface lookup
/// where `reference` is given, else the map lookup. For evaluations that
/// compare warps (an affine part alone, no warp); everything else calls
/// [`rig_target`].
pub fn rig_with_warp(
    maps: &MovementMaps,
    reference: Option<&ReferenceSurface>,
    target: &RigTarget,
    reference_from_target: &RbfTransform,
    options: &RigOptions,
) -> RigResult {
    RigResult::collect(|sink| {
        let (source, _) = rig_with_warp_each(
            maps,
            reference,
            target,
            super::twins::Twins::of(target.positions, target.triangles).as_ref(),
            reference_from_target,
            None,
            options,
            sink,
        );
        source
    })
}

#[allow(clippy::too_many_arguments)]
fn rig_with_warp_each(
    maps: &MovementMaps,
    reference: Option<&ReferenceSurface>,
    target: &RigTarget,
    twins: Option<&super::twins::Twins>,
    reference_from_target: &RbfTransform,
    target_raster: Option<&Raster>,
    options: &RigOptions,
    sink: &mut dyn FnMut(usize, VertexDeltas),
) -> (Vec<VertexSource>, Option<super::FaceTurn>) {
    // Vertices that share a position (seam copies, `twins`: the target's
    // welded by the caller, where it has any) are rigged as one: the welded
    // mesh keeps the triangles' count and order, so the raster's triangle
    // ids still hold.
    if let Some(twins) = twins {
        let welded = RigTarget {
            positions: &twins.positions,
            triangles: &twins.triangles,
            frame: target.frame,
        };
        let (source, turn) = rig_with_warp_each(
            maps,
            reference,
            &welded,
            None,
            reference_from_target,
            target_raster,
            options,
            &mut |c, deltas| sink(c, twins.expand_deltas(&deltas)),
        );
        return (twins.expand(&source), turn);
    }
    match reference {
        None => super::map_lookup::rig_vertices_each(
            maps,
            target.frame,
            reference_from_target,
            target.positions,
            target.triangles,
            target_raster,
            options,
            sink,
        ),
        Some(surface) => super::surface_lookup::rig_vertices_surface_each(
            maps,
            target.frame,
            reference_from_target,
            target.positions,
            target.triangles,
            target_raster,
            surface,
            options,
            sink,
        ),
    }
}
