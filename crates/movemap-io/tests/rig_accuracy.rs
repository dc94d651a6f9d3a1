//! Accuracy of the rig (process 3) on a target with exact truth, written to
//! docs/rig-accuracy.md (regenerate with `MOVEMAP_UPDATE_DOCS=1`).
//!
//! The subject is another person built from ICT-FaceKit's identity modes
//! (`assets/eval/identity_skin.obj`), re-tessellated so that no vertex is
//! shared with the ICT topology: every new vertex is the midpoint of an ICT
//! edge (faces: the midpoint triangle of each triangle and the ring of
//! midpoints around each ICT vertex), in millimetres. ICT expressions are
//! additive deltas, so each new vertex's true displacement is the mean of
//! its edge's two ICT deltas, exactly. The rig is built the way `movemap rig`
//! builds it, from the bundled reference's maps.

#[path = "support/bundled_reference.rs"]
mod bundled;
#[path = "support/found_anchors.rs"]
mod found_anchors;
use found_anchors::{found_on, found_oriented};
#[path = "support/readme.rs"]
mod readme;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use movemap_core::align::anchors::{shared_pairs, AnchorPairs};
use movemap_core::align::mouth::{with_mouth_line, MOUTH_LINE_POINTS};
use movemap_core::align::placement::{filled_silhouette, inside_polygon, place_anchors};
use movemap_core::align::rbf::{Kernel, RbfTransform};
use movemap_core::align::warp::VectorMode;
use movemap_core::glam::{DMat3, DVec2, DVec3, EulerRot, Vec3};
use movemap_core::rig::{
    rig_target, rig_with_warp, visible_vertices, Lookup, ReferenceMesh, RigOptions, RigResult,
    RigSettings, RigTarget, SurfaceOptions,
};
use movemap_core::{LengthUnit, MapFrame, Mesh, MovementMaps};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// ICT vertices [0, FACE) are the face region.
const FACE: u32 = 9409;
const MM_PER_CM: f32 = 10.0;

#[path = "support/midpoint.rs"]
mod midpoint;
use midpoint::midpoint_mesh;

struct Variant<'a> {
    name: &'a str,
    /// Per channel: relative RMS over visible, hidden and all face vertices,
    /// the inner lips and the eyelids.
    errors: Vec<[f64; 5]>,
}

fn relative_rms(predicted: &[Vec3], truth: &[Vec3], set: &[u32]) -> f64 {
    let (mut e, mut t) = (0.0f64, 0.0f64);
    for &v in set {
        e += (predicted[v as usize] - truth[v as usize]).length_squared() as f64;
        t += truth[v as usize].length_squared() as f64;
    }
    (e / t.max(1e-30)).sqrt()
}

fn landmarks_of(positions: &[Vec3], ids: &[u32]) -> [DVec2; 68] {
    std::array::from_fn(|k| positions[ids[k] as usize].truncate().as_dvec2())
}
struct Setup {
    maps: MovementMaps,
    names: Vec<String>,
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    frame: MapFrame,
    truth: Vec<Vec<Vec3>>,
    face: Vec<u32>,
    face_visible: Vec<u32>,
    face_hidden: Vec<u32>,
    inner_lips: Vec<u32>,
    eyelids: Vec<u32>,
    /// Face vertices inside the outer lip contour.
    lips: std::collections::HashSet<u32>,
    scored: Vec<usize>,
    w110: RbfTransform,
    /// The 110 anchor pairs (what `movemap rig` fits, with the mouth line
    /// for the surface lookup).
    pairs110: AnchorPairs,
    /// The pairs with the anchors `movemap anchors detect` finds on the
    /// target's render (no template, no clicks).
    pairs_found: AnchorPairs,
    /// The pairs of anchors found on both faces' renders.
    pairs_found_both: AnchorPairs,
    /// The anchors found on the reference's render, in its maps' pixels.
    reference_found_px: BTreeMap<String, DVec2>,
    w68: RbfTransform,
    w178: RbfTransform,
    w_both: RbfTransform,
    no_warp: RbfTransform,
    reference_mesh: ReferenceMesh,
}

fn setup() -> Setup {
    let root = repo_root();
    let bundled::BundledReference {
        mesh: reference,
        landmark_ids,
        shapes,
        maps,
        reference_mesh,
    } = bundled::bundled_reference(&root);
    let subject =
        movemap_io::read_mesh(&root.join("assets/eval/identity_skin.obj")).expect("subject");
    let names: Vec<String> = maps.channels.iter().map(|c| c.name.clone()).collect();

    // The target: midpoints of the subject's ICT edges, in mm.
    let remesh = midpoint_mesh(subject.vertex_count(), &subject.triangles());
    let positions: Vec<Vec3> = remesh
        .edges
        .iter()
        .map(|[a, b]| {
            (subject.positions()[*a as usize] + subject.positions()[*b as usize]) * 0.5 * MM_PER_CM
        })
        .collect();
    let face: Vec<u32> = (0..remesh.edges.len() as u32)
        .filter(|&v| remesh.edges[v as usize].iter().all(|&i| i < FACE))
        .collect();
    let frame = MapFrame::fit_to_triangles(
        &positions,
        &remesh.triangles,
        512,
        0.05,
        LengthUnit::Millimetre,
    )
    .expect("frame");
    let visible = visible_vertices(
        &frame,
        &positions,
        &remesh.triangles,
        RigOptions::default().depth_tolerance_px,
    );
    let (face_visible, face_hidden): (Vec<u32>, Vec<u32>) =
        face.iter().partition(|&&v| visible[v as usize]);

    // Truth: ICT deltas (reference ids [0, 11248) are ICT's) at the midpoints, in mm.
    let neutral = reference.positions();
    let truth: Vec<Vec<Vec3>> = names
        .iter()
        .map(|name| {
            let (_, shape) = shapes.iter().find(|(n, _)| n == name).expect("shape");
            let delta = |i: u32| shape[i as usize] - neutral[i as usize];
            remesh
                .edges
                .iter()
                .map(|[a, b]| (delta(*a) + delta(*b)) * 0.5 * MM_PER_CM)
                .collect()
        })
        .collect();
    // Channels that move the face by at least 0.5 mm somewhere.
    let scored: Vec<usize> = (0..names.len())
        .filter(|&c| face.iter().any(|&v| truth[c][v as usize].length() >= 0.5))
        .collect();

    // Parts a frontal map cannot see well, by the target's own landmarks:
    // the inner lips (hidden vertices inside the outer lip contour, landmarks
    // 48–59) and the eyelids (inside each eye's ring, 36–41 and 42–47, widened
    // 1.3× and heightened 2.5× about its centre: both lids and their folds).
    let subject_lm = landmarks_of(
        &subject
            .positions()
            .iter()
            .map(|p| *p * MM_PER_CM)
            .collect::<Vec<_>>(),
        &landmark_ids,
    );
    let at = |v: u32| positions[v as usize].truncate().as_dvec2();
    let outer_lips: Vec<DVec2> = subject_lm[48..60].to_vec();
    let lips: std::collections::HashSet<u32> = face
        .iter()
        .copied()
        .filter(|&v| inside_polygon(&outer_lips, at(v)))
        .collect();
    let inner_lips: Vec<u32> = face_hidden
        .iter()
        .copied()
        .filter(|v| lips.contains(v))
        .collect();
    let lid_region = |ring: &[DVec2]| -> Vec<DVec2> {
        let centre = ring.iter().copied().sum::<DVec2>() / ring.len() as f64;
        ring.iter()
            .map(|p| centre + (*p - centre) * DVec2::new(1.3, 2.5))
            .collect()
    };
    let (lids_l, lids_r) = (
        lid_region(&subject_lm[36..42]),
        lid_region(&subject_lm[42..48]),
    );
    let eyelids: Vec<u32> = face
        .iter()
        .copied()
        .filter(|&v| inside_polygon(&lids_l, at(v)) || inside_polygon(&lids_r, at(v)))
        .collect();

    // Anchors. Reference: the committed 110, and the 68 landmarks. Target:
    // the same rule on its own landmarks and silhouettes.
    let reference_anchors =
        movemap_io::anchors_json::read_anchors(&root.join("assets/ict/anchors.json"))
            .expect("anchors");
    let ref_px = reference_anchors.in_pixels(&maps.frame).expect("pixels");
    let subject_mm: Vec<Vec3> = subject.positions().iter().map(|p| *p * MM_PER_CM).collect();
    let lm_target = landmarks_of(&subject_mm, &landmark_ids);
    let face_triangles: Vec<[u32; 3]> = remesh
        .triangles
        .iter()
        .filter(|t| {
            t.iter()
                .all(|v| remesh.edges[*v as usize].iter().all(|&i| i < FACE))
        })
        .copied()
        .collect();
    let face_outline =
        filled_silhouette(&positions, &face_triangles, LengthUnit::Millimetre).expect("face");
    let neck_outline =
        filled_silhouette(&positions, &remesh.triangles, LengthUnit::Millimetre).expect("neck");
    let target_model =
        place_anchors(&lm_target, &face_outline, Some(&neck_outline)).expect("placed");
    let to_px = |points: &BTreeMap<String, DVec2>, f: &MapFrame| -> BTreeMap<String, DVec2> {
        points
            .iter()
            .map(|(n, p)| (n.clone(), f.pixel_from_model_point(p.as_vec2()).as_dvec2()))
            .collect()
    };
    let lm_names = |lm: &[DVec2; 68]| -> BTreeMap<String, DVec2> {
        (0..68).map(|k| (format!("lm.{k:02}"), lm[k])).collect()
    };
    let fit = |r: &BTreeMap<String, DVec2>, t: &BTreeMap<String, DVec2>| {
        let pairs = shared_pairs(r, t).expect("pairs");
        RbfTransform::fit(&pairs.target, &pairs.reference, Kernel::ThinPlate, 0.0).expect("fit")
    };
    let w110 = fit(&ref_px, &to_px(&target_model, &frame));
    let found_px = {
        let mut mesh = Mesh::from_triangles(positions.clone(), &remesh.triangles).expect("mesh");
        mesh.set_unit(LengthUnit::Millimetre);
        found_on(&mesh, &frame).unwrap_or_else(|e| panic!("the target: {e}"))
    };
    let pairs_found = shared_pairs(&ref_px, &found_px).expect("pairs");
    let reference_found_px =
        found_on(&reference, &maps.frame).unwrap_or_else(|e| panic!("the reference: {e}"));
    let pairs_found_both = shared_pairs(&reference_found_px, &found_px).expect("pairs");
    let pairs110 = shared_pairs(&ref_px, &to_px(&target_model, &frame)).expect("pairs");
    {
        let pairs = &pairs110;
        let depth = movemap_core::maps::ScanDepth::new(&frame, &positions, &remesh.triangles);
        let with_line = with_mouth_line(pairs, &maps, &frame, &depth);
        assert_eq!(
            with_line.names.len(),
            110 + MOUTH_LINE_POINTS,
            "a mouth line on both faces"
        );
        // The target's mouth line lies on the inner lip contour its landmarks
        // mark (60–67: where the closed lips meet), within 0.5 mm (measured: ≤ 0.15).
        let inner: Vec<DVec2> = lm_target[60..68]
            .iter()
            .map(|p| frame.pixel_from_model_point(p.as_vec2()).as_dvec2())
            .collect();
        let to_segment = |p: DVec2, a: DVec2, b: DVec2| {
            let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
            (a + (b - a) * t - p).length()
        };
        for p in &with_line.target[110..] {
            let d = (0..8)
                .map(|k| to_segment(*p, inner[k], inner[(k + 1) % 8]))
                .fold(f64::INFINITY, f64::min)
                / frame.px_per_unit();
            assert!(
                d <= 0.5,
                "mouth-line point {p} is {d:.2} mm off the inner lips"
            );
        }
    }
    let features_only = |a: &BTreeMap<String, DVec2>| -> BTreeMap<String, DVec2> {
        a.iter()
            .filter(|(n, _)| !n.starts_with("face.") && !n.starts_with("neck."))
            .map(|(n, p)| (n.clone(), *p))
            .collect()
    };
    // 110 anchors plus the landmarks that do not coincide with one (≥ 1 px apart).
    let with_landmarks = |anchors: &BTreeMap<String, DVec2>, lm: &BTreeMap<String, DVec2>| {
        let mut out = anchors.clone();
        for (n, p) in lm {
            if out.values().all(|q| (*q - *p).length() >= 1.0) {
                out.insert(n.clone(), *p);
            }
        }
        out
    };
    let ref_lm = to_px(
        &lm_names(&landmarks_of(neutral, &landmark_ids)),
        &maps.frame,
    );
    let tgt_lm = to_px(&lm_names(&lm_target), &frame);
    let ref_both = with_landmarks(&ref_px, &ref_lm);
    let tgt_both: BTreeMap<String, DVec2> = with_landmarks(&to_px(&target_model, &frame), &tgt_lm)
        .into_iter()
        .filter(|(n, _)| ref_both.contains_key(n))
        .collect();
    let ref_both: BTreeMap<String, DVec2> = ref_both
        .into_iter()
        .filter(|(n, _)| tgt_both.contains_key(n))
        .collect();
    let w_both = fit(&ref_both, &tgt_both);
    let w178 = fit(
        &features_only(&ref_px),
        &features_only(&to_px(&target_model, &frame)),
    );
    let w68 = fit(
        &to_px(
            &lm_names(&landmarks_of(neutral, &landmark_ids)),
            &maps.frame,
        ),
        &to_px(&lm_names(&lm_target), &frame),
    );
    // No warp: the target's own model coordinates (already registered with
    // ICT's) looked up directly: an affine map through four corners.
    let corners: Vec<DVec2> = [(-80.0, -80.0), (80.0, -80.0), (80.0, 80.0), (-80.0, 80.0)]
        .iter()
        .map(|&(x, y)| DVec2::new(x, y))
        .collect();
    let model_px = |f: &MapFrame, scale: f64| -> Vec<DVec2> {
        corners
            .iter()
            .map(|p| f.pixel_from_model_point((*p * scale).as_vec2()).as_dvec2())
            .collect()
    };
    let no_warp = RbfTransform::fit(
        &model_px(&frame, 1.0),
        &model_px(&maps.frame, 1.0 / MM_PER_CM as f64),
        Kernel::ThinPlate,
        0.0,
    )
    .expect("no-warp");
    Setup {
        maps,
        names,
        positions,
        triangles: remesh.triangles,
        frame,
        truth,
        face,
        face_visible,
        face_hidden,
        inner_lips,
        eyelids,
        lips,
        scored,
        w110,
        pairs110,
        pairs_found,
        pairs_found_both,
        reference_found_px,
        w68,
        w178,
        w_both,
        no_warp,
        reference_mesh,
    }
}

fn result_is_flipped(s: &Setup, settings: &RigSettings) -> bool {
    rig_target(
        &s.maps,
        Some(&s.reference_mesh),
        &s.target(),
        &s.pairs110,
        settings,
    )
    .expect("rig")
    .report
    .flipped_winding
}

impl Setup {
    fn target(&self) -> RigTarget<'_> {
        RigTarget {
            positions: &self.positions,
            triangles: &self.triangles,
            frame: &self.frame,
        }
    }

    /// The rig `movemap rig` makes with `settings` on the 110 anchors.
    fn rig(&self, settings: &RigSettings) -> RigResult {
        self.rig_on(&self.pairs110, settings)
    }

    /// The rig `movemap rig` makes of the subject turned by `turn` (and
    /// moved), with no anchors given: its head frame found, the anchors
    /// found in it on both faces, rigged standing, and the movements turned
    /// back into the subject's frame (so that they compare with the truth);
    /// with the angle (degrees) between the frame found and the true one.
    fn rig_turned(&self, turn: DMat3, settings: &RigSettings) -> (RigResult, f64) {
        let offset = DVec3::new(30.0, -20.0, 50.0);
        let turned: Vec<Vec3> = self
            .positions
            .iter()
            .map(|p| (turn * p.as_dvec3() + offset).as_vec3())
            .collect();
        let mut mesh = Mesh::from_triangles(turned, &self.triangles).expect("mesh");
        mesh.set_unit(LengthUnit::Millimetre);
        let found = found_oriented(&mesh).expect("a face");
        let pairs = shared_pairs(&self.reference_found_px, &found.anchors_px).expect("pairs");
        let mut rigged = rig_target(
            &self.maps,
            Some(&self.reference_mesh),
            &RigTarget {
                positions: &found.head,
                triangles: &self.triangles,
                frame: &found.map_frame,
            },
            &pairs,
            settings,
        )
        .expect("rig")
        .result;
        // head = F (turn · subject): back by (F · turn)ᵀ.
        let left = found.frame.rotation * turn;
        let back = left.transpose();
        for deltas in &mut rigged.deltas {
            deltas.map_stored(|v| (back * v.as_dvec3()).as_vec3());
        }
        let angle = ((left.x_axis.x + left.y_axis.y + left.z_axis.z - 1.0) / 2.0)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
        (rigged, angle)
    }

    /// The rig `movemap rig` makes with `settings` on anchor `pairs`.
    fn rig_on(&self, pairs: &AnchorPairs, settings: &RigSettings) -> RigResult {
        let rigged = rig_target(
            &self.maps,
            Some(&self.reference_mesh),
            &self.target(),
            pairs,
            settings,
        )
        .expect("rig");
        if settings.lookup == Lookup::Surface && settings.mouth_line {
            let line = rigged.report.mouth_line.as_ref().expect("mouth line");
            assert_eq!(
                line.target_px.len(),
                MOUTH_LINE_POINTS,
                "{:?}",
                line.fallback
            );
        }
        rigged.result
    }
}

#[test]
fn rig_accuracy_on_another_person_with_exact_truth() {
    let s = setup();
    let default = RigOptions::default();
    let plain = RigOptions {
        occlusion_px: 0.0,
        line_guard_px: 0,
        ..default
    };
    let jacobian = RigOptions {
        vectors: VectorMode::Jacobian,
        ..default
    };
    let affine = s.w110.affine_only();
    let names: Vec<&str> = s.names.iter().map(String::as_str).collect();
    let reference = s
        .reference_mesh
        .surface_for(&names, SurfaceOptions::default())
        .expect("surface");
    let target = s.target();
    // What `movemap rig` does (the one rig path), with these settings.
    let rig = |lookup: Lookup, options: RigOptions, mouth_line: bool| {
        s.rig(&RigSettings {
            lookup,
            options,
            mouth_line,
            ..RigSettings::default()
        })
    };
    // Through a given warp, for the rows that compare warps.
    let map = |warp: &RbfTransform, options: &RigOptions| {
        rig_with_warp(&s.maps, None, &target, warp, options)
    };
    let units = RigOptions {
        vectors: VectorMode::Units,
        ..default
    };
    let surface =
        |warp: &RbfTransform| rig_with_warp(&s.maps, Some(&reference), &target, warp, &default);
    // Turned as a z-up export has it (the face looking along −y), then
    // turned 30° to its left and tilted 10° down: found and rigged standing.
    let turn = DMat3::from_rotation_x(std::f64::consts::FRAC_PI_2)
        * DMat3::from_euler(EulerRot::YXZ, 30f64.to_radians(), -10f64.to_radians(), 0.0);
    let (turned, turned_left) = s.rig_turned(turn, &RigSettings::default());
    let turned_name = format!(
        "registered lookup, anchors found on both faces, the subject turned (yaw 30°, pitch −10°, z up; frame found {turned_left:.1}° off)"
    );
    let map_lookup = RigSettings {
        lookup: Lookup::Map,
        ..RigSettings::default()
    };
    let cases: Vec<(&str, RigResult)> = vec![
        ("110 anchors, map lookup (the paper's)", rig(Lookup::Map, default, true)),
        ("110 anchors, Jacobian vectors", map(&s.w110, &jacobian)),
        ("110 anchors, plain sampling", map(&s.w110, &plain)),
        ("68 landmarks", map(&s.w68, &default)),
        (
            "84 anchors (no face or neck contour)",
            map(&s.w178, &default),
        ),
        ("110 anchors, affine part only", map(&affine, &default)),
        ("no warp", map(&s.no_warp, &default)),
        ("110 anchors, unit vectors", map(&s.w110, &units)),
        ("110 anchors + landmarks", map(&s.w_both, &default)),
        (
            "surface lookup (110 anchors + mouth line)",
            rig(Lookup::Surface, default, true),
        ),
        (
            "surface lookup, unit vectors",
            rig(Lookup::Surface, units, true),
        ),
        (
            "registered lookup (non-rigid ICP first), unit vectors",
            rig(Lookup::Registered, units, true),
        ),
        (
            "registered lookup (default)",
            rig(Lookup::Registered, default, true),
        ),
        (
            "surface lookup without the mouth line",
            rig(Lookup::Surface, default, false),
        ),
        (
            "surface lookup without the mouth line, unit vectors",
            rig(Lookup::Surface, units, false),
        ),
        ("surface lookup, 68 landmarks", surface(&s.w68)),
        (
            "surface lookup, 68 landmarks, unit vectors",
            rig_with_warp(&s.maps, Some(&reference), &target, &s.w68, &units),
        ),
        (
            "surface lookup, 110 anchors + landmarks",
            surface(&s.w_both),
        ),
        (
            "anchors found on the target, placed by hand on the reference",
            s.rig_on(&s.pairs_found, &map_lookup),
        ),
        (
            "map lookup, anchors found on both faces",
            s.rig_on(&s.pairs_found_both, &map_lookup),
        ),
        (
            "registered lookup, anchors found on both faces (no clicks: the default given no anchors)",
            s.rig_on(&s.pairs_found_both, &RigSettings::default()),
        ),
        (&turned_name, turned),
        (
            "surface lookup, anchors found on both faces",
            s.rig_on(
                &s.pairs_found_both,
                &RigSettings {
                    lookup: Lookup::Surface,
                    ..RigSettings::default()
                },
            ),
        ),
        (
            "surface lookup, anchors found on the target, placed by hand on the reference",
            s.rig_on(
                &s.pairs_found,
                &RigSettings {
                    lookup: Lookup::Surface,
                    ..RigSettings::default()
                },
            ),
        ),
    ];
    let variants: Vec<Variant> = cases
        .iter()
        .map(|(name, result)| {
            let errors = s
                .scored
                .iter()
                .map(|&c| {
                    let (p, t) = (&result.deltas[c].to_dense(), &s.truth[c]);
                    [
                        relative_rms(p, t, &s.face_visible),
                        relative_rms(p, t, &s.face_hidden),
                        relative_rms(p, t, &s.face),
                        relative_rms(p, t, &s.inner_lips),
                        relative_rms(p, t, &s.eyelids),
                    ]
                })
                .collect();
            Variant { name, errors }
        })
        .collect();
    // Sets 0–2 average over every scored channel; the inner lips and the
    // eyelids over the scored channels that move them by ≥ 0.5 mm.
    let moves = |set: &[u32], c: usize| set.iter().any(|&v| s.truth[c][v as usize].length() >= 0.5);
    let counted: [Vec<bool>; 5] = std::array::from_fn(|k| {
        s.scored
            .iter()
            .map(|&c| match k {
                3 => moves(&s.inner_lips, c),
                4 => moves(&s.eyelids, c),
                _ => true,
            })
            .collect()
    });
    let mean = |v: &Variant, k: usize| {
        let (sum, n) = v
            .errors
            .iter()
            .zip(&counted[k])
            .filter(|(_, c)| **c)
            .fold((0.0, 0usize), |(s, n), (e, _)| (s + e[k], n + 1));
        sum / n.max(1) as f64
    };

    // The document.
    let mut doc = String::new();
    writeln!(
        doc,
        "# Rig accuracy on another person\n\n\
         Generated by `crates/movemap-io/tests/rig_accuracy.rs` (`MOVEMAP_UPDATE_DOCS=1 cargo test \
         -p movemap-io --test rig_accuracy`); the test fails when this file is stale, the map \
         lookup exceeds 8 % on visible face vertices or the default (registered) lookup does not \
         beat it on every set. The rig's thresholds were chosen on this \
         subject: for figures on twelve people nothing was tuned on, see \
         [rig-accuracy-people.md](rig-accuracy-people.md).\n"
    )
    .ok();
    writeln!(
        doc,
        "**Target**: ICT-FaceKit's neutral plus its three identity modes \
         (`assets/eval/identity_skin.obj`, another person), re-tessellated at the midpoints of its \
         edges ({} vertices, {} triangles, none shared with the ICT topology), in millimetres (the \
         reference is in centimetres). **Truth**: the mean of the two ICT deltas of each vertex's \
         edge, exact because ICT expressions are additive deltas. **Rig**: the paper's map lookup \
         (`movemap rig --lookup map`: maps 512² of the reference's skin, anchors placed by the \
         rule on both faces, thin-plate warp, diffuse fill) unless the row says otherwise; \
         `movemap rig`'s default is the registered lookup (row *registered lookup (default)*), \
         chosen on twelve people nothing was tuned on (rig-accuracy-people.md). **Face vertices**: {} ({} visible in the \
         target's frontal view, {} hidden: inner lips, nostrils, under the chin, eyelid folds). \
         **Inner lips**: the {} hidden vertices inside the outer lip contour (the target's \
         landmarks 48–59). **Eyelids**: the {} face vertices inside each eye's landmark ring \
         (36–41, 42–47) widened 1.3× and heightened 2.5× about its centre, both lids with their \
         folds, visible or not. **Error**: per channel, relative RMS ‖predicted − true‖ / ‖true‖ \
         over the set, averaged over the {} channels that move the face by ≥ 0.5 mm (inner lips: \
         the {} of them that move the inner lips by ≥ 0.5 mm; eyelids: the {} that move the \
         eyelids so).\n",
        s.positions.len(),
        s.triangles.len(),
        s.face.len(),
        s.face_visible.len(),
        s.face_hidden.len(),
        s.inner_lips.len(),
        s.eyelids.len(),
        s.scored.len(),
        counted[3].iter().filter(|c| **c).count(),
        counted[4].iter().filter(|c| **c).count(),
    )
    .ok();
    writeln!(
        doc,
        "| rig | visible | hidden | all face | inner lips | eyelids |\n|---|---|---|---|---|---|"
    )
    .ok();
    for v in &variants {
        writeln!(
            doc,
            "| {} | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.1} % |",
            v.name,
            100.0 * mean(v, 0),
            100.0 * mean(v, 1),
            100.0 * mean(v, 2),
            100.0 * mean(v, 3),
            100.0 * mean(v, 4)
        )
        .ok();
    }
    // The faces' scale the default rig carried its vectors by.
    let physical_scale = rig_target(
        &s.maps,
        Some(&s.reference_mesh),
        &s.target(),
        &s.pairs110,
        &RigSettings::default(),
    )
    .expect("rig")
    .report
    .physical_scale()
    .expect("both units known");
    writeln!(
        doc,
        "\n*Plain sampling*: the paper's rule alone, bilinear taps wherever the vertex lands. The \
         default adds two guards: taps whose depth disagrees with the vertex's (the inside of the \
         head through an eye opening) are dropped, and a vertex landing on a line where the maps \
         jump (closed lips, eyelids) steps off it to the side its normal says it belongs to. \
         *Jacobian vectors* stretch each vector by the warp's local Jacobian instead of its overall \
         scale. *Surface lookup* (`movemap rig --lookup surface`, issue 7): each vertex \
         is carried into the reference's space in 3D (x, y by the warp, z by a registered depth) and \
         takes the displacement of the closest point of the reference surface whose normal agrees \
         with its own, exactly (barycentric), so the lips and the hidden parts keep their own \
         movement. *Unit vectors* (`movemap rig --vectors units`) carry each movement by the \
         change of units alone (cm to mm), keeping its physical length, where the default scales \
         it by the faces' scale (the ratio of the two faces' sizes by the spread of their \
         feature anchors, here {physical:.3} in physical size): ICT's expressions, like those of other statistical face models, do not \
         depend on identity, so a smaller face moves by as many millimetres. *Mouth line*: every lookup's warp \
         (what `movemap rig` fits) adds to the anchors 5 points where the lips \
         meet on each face, found in its frontal depth image (the deepest point between the lips, \
         or the middle of the gap of an open mouth) at sixths of the way between the lip corners: \
         the paper's anchors follow only the outer lip contour, and between the lips, where the \
         movements of the two lips part, a warp of those alone slides by a millimetre. \
         *Anchors found* (`movemap anchors detect`, issue 15): MediaPipe's face detector and face \
         mesh on a grey frontal render of each face, the 68 landmarks they give (the mean of \
         those on the render and on its mirror image), then the same \
         placement rule, the face contour on the render's silhouette between the ears and no neck \
         (100 anchors); no template, no clicks. *On both faces* is what `movemap rig` does when \
         given no anchors (the reference's are found when the maps are built and stored in \
         them); *on the target, placed by hand on the reference* pairs two conventions (ICT's \
         face region against the head's silhouette, the templates' brows against MediaPipe's), \
         which is why `rig` pairs like with like. None of the detector's settings was tuned on \
         this subject.\n\nPer channel (visible / hidden / all face), %:\n",
        physical = physical_scale,
    )
    .ok();
    write!(doc, "| channel |").ok();
    for v in &variants {
        write!(doc, " {} |", v.name).ok();
    }
    writeln!(doc).ok();
    writeln!(doc, "|---|{}", "---|".repeat(variants.len())).ok();
    for (row, &c) in s.scored.iter().enumerate() {
        write!(doc, "| {} |", s.names[c]).ok();
        for v in &variants {
            let e = v.errors[row];
            write!(
                doc,
                " {:.1} / {:.1} / {:.1} |",
                100.0 * e[0],
                100.0 * e[1],
                100.0 * e[2]
            )
            .ok();
        }
        writeln!(doc).ok();
    }
    let path = repo_root().join("docs/rig-accuracy.md");
    if std::env::var("MOVEMAP_UPDATE_DOCS").is_ok_and(|v| v == "1") {
        std::fs::write(&path, &doc).expect("write doc");
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert_eq!(
        committed, doc,
        "docs/rig-accuracy.md is stale: run with MOVEMAP_UPDATE_DOCS=1"
    );

    // The goal: ≤ 8 % on visible face vertices with the default rig; the
    // full warp beats its affine part and no warp; the guards help.
    let best = mean(&variants[0], 0);
    assert!(best <= 0.08, "visible mean {best}");
    for worse in [2, 5, 6] {
        assert!(best < mean(&variants[worse], 0), "{}", variants[worse].name);
    }
    let named = |name: &str| {
        variants
            .iter()
            .find(|v| v.name == name)
            .expect("a variant of that name")
    };
    // The default (registered) lookup beats the map lookup on every set.
    let registered = named("registered lookup (default)");
    for k in 0..5 {
        assert!(
            mean(registered, k) < mean(&variants[0], k),
            "registered, set {k}"
        );
    }
    // The surface lookup (issue 7) beats the map on every set, and the
    // mouth line helps it; with unit vectors it meets issue 7's goal:
    // ≤ 3 % on visible face vertices, ≤ 6 % on all.
    let surface = named("surface lookup (110 anchors + mouth line)");
    for k in 0..5 {
        assert!(mean(surface, k) < mean(&variants[0], k), "surface, set {k}");
    }
    assert!(mean(surface, 0) < mean(named("surface lookup without the mouth line"), 0));
    let goal = named("surface lookup, unit vectors");
    assert!(mean(goal, 0) <= 0.03, "visible {}", mean(goal, 0));
    assert!(mean(goal, 2) <= 0.06, "all face {}", mean(goal, 2));
    let pct = |name: &str, k: usize| format!("{:.1} %", 100.0 * mean(named(name), k));
    let d = "110 anchors, map lookup (the paper's)";
    let r = "registered lookup (default)";
    let found =
        "registered lookup, anchors found on both faces (no clicks: the default given no anchors)";
    let u = "surface lookup, unit vectors";
    let sl = "surface lookup (110 anchors + mouth line)";
    readme::check_readme_block(
        "rig-accuracy",
        &format!(
            "**Accuracy** ([docs/rig-accuracy.md](docs/rig-accuracy.md); this paragraph and the \
             table are generated by `crates/movemap-io/tests/rig_accuracy.rs`, which fails above \
             8 % visible for the map lookup, where the default does not beat it on every set, and \
             above 3 % visible / 6 % all face for the surface lookup with unit vectors): on another \
             person built from ICT-FaceKit's identity modes, re-tessellated so that no vertex is \
             shared with the ICT topology and given in millimetres, with exact truth (ICT \
             expressions are additive), the mean relative RMS error over {channels} channels of \
             the default rig (`--lookup registered`: the reference's surface fitted to the target \
             by non-rigid ICP, then each vertex's movement from the closest point of it) is \
             **{rv} visible / {rh} hidden / {ra} all face, inner lips {ri}, eyelids {re}**; \
             with the anchors found on both faces by the face detector (`movemap rig` given no \
             anchors: no template, no clicks, nothing tuned on this subject) {fv} visible, {fa} \
             all face. The paper's map lookup (`--lookup map`): {dv} visible, {dh} hidden, {da} \
             all face; for comparison on the same target: its plain sampling {plain}; the warp's \
             affine part only {affine}; no warp {none}; the 68 landmarks as anchors {lm} (exact \
             correspondences on this subject); Jacobian vectors {jac}; with the anchors found \
             {fmv} / {fma}. `--lookup surface` (3D correspondence with the reference mesh the \
             maps file carries, its warp with the 5 points of the mouth line of each face added to \
             the anchors): {sv} visible / {sh} hidden / {sa} all face, inner lips {si}, eyelids \
             {se}; with `--vectors units` {uv} visible / {uh} hidden / {ua} all face, inner lips \
             {ui}, eyelids {ue}. These figures are tuned and reported on the same subject.",
            channels = s.scored.len(),
            dv = pct(d, 0),
            dh = pct(d, 1),
            da = pct(d, 2),
            plain = pct("110 anchors, plain sampling", 0),
            affine = pct("110 anchors, affine part only", 0),
            none = pct("no warp", 0),
            lm = pct("68 landmarks", 0),
            jac = pct("110 anchors, Jacobian vectors", 0),
            sv = pct(sl, 0),
            sh = pct(sl, 1),
            sa = pct(sl, 2),
            si = pct(sl, 3),
            se = pct(sl, 4),
            uv = pct(u, 0),
            uh = pct(u, 1),
            ua = pct(u, 2),
            ui = pct(u, 3),
            ue = pct(u, 4),
            rv = pct(r, 0),
            rh = pct(r, 1),
            ra = pct(r, 2),
            ri = pct(r, 3),
            re = pct(r, 4),
            fv = pct(found, 0),
            fa = pct(found, 2),
            fmv = pct("map lookup, anchors found on both faces", 0),
            fma = pct("map lookup, anchors found on both faces", 2),
        ),
    );
    let _ = Mesh::from_triangles(s.positions, &s.triangles).expect("a valid mesh");
}

/// Lips open (issue 7): with `jawOpen` at 1 the target's upper and lower
/// lips separate in the surface lookup, inner lips included: no vertex of one
/// lip follows the other. The lips are the face vertices inside the outer
/// lip contour; which lip a vertex belongs to comes from the exact truth
/// (the upper lip stays within 15 % of the largest drop, the lower lip drops
/// by more than half of it; the corners in between are not judged).
#[test]
fn jaw_open_separates_the_lips_of_the_ict_derived_target() {
    let s = setup();
    let jaw = s
        .names
        .iter()
        .position(|n| n == "jawOpen")
        .expect("jawOpen");
    let truth = &s.truth[jaw];
    let lips: Vec<u32> = s
        .face
        .iter()
        .copied()
        .filter(|&v| s.lips.contains(&v))
        .collect();
    let max_drop = lips
        .iter()
        .map(|&v| -truth[v as usize].y)
        .fold(0.0f32, f32::max);
    assert!(
        max_drop > 5.0,
        "jawOpen drops the lower lip by {max_drop} mm"
    );
    let upper: Vec<u32> = lips
        .iter()
        .copied()
        .filter(|&v| -truth[v as usize].y < 0.15 * max_drop)
        .collect();
    let lower: Vec<u32> = lips
        .iter()
        .copied()
        .filter(|&v| -truth[v as usize].y > 0.5 * max_drop)
        .collect();
    let hidden = |set: &[u32]| set.iter().filter(|v| s.inner_lips.contains(v)).count();
    assert!(
        upper.len() > 100 && lower.len() > 100,
        "{} upper, {} lower",
        upper.len(),
        lower.len()
    );
    assert!(
        hidden(&upper) > 20 && hidden(&lower) > 20,
        "inner lips on both sides"
    );
    let settings = RigSettings {
        lookup: Lookup::Surface,
        ..RigSettings::default()
    };
    let result = s.rig(&settings);
    // The same target with its winding flipped gives the same rig (issue 14:
    // it gave jawOpen 63 % instead of 8 % before the winding was checked).
    let flipped: Vec<[u32; 3]> = s.triangles.iter().map(|&[a, b, c]| [a, c, b]).collect();
    let flipped_rig = rig_target(
        &s.maps,
        Some(&s.reference_mesh),
        &RigTarget {
            triangles: &flipped,
            ..s.target()
        },
        &s.pairs110,
        &settings,
    )
    .expect("rig");
    assert!(flipped_rig.report.flipped_winding && !result_is_flipped(&s, &settings));
    assert_eq!(flipped_rig.result.deltas[jaw], result.deltas[jaw]);
    let predicted = &result.deltas[jaw];
    let mut drops: Vec<f32> = lower.iter().map(|&v| predicted[v as usize].y).collect();
    drops.sort_by(f32::total_cmp);
    let lower_drop = drops[drops.len() / 2];
    assert!(
        lower_drop < -0.5 * max_drop,
        "lower lip median drop {lower_drop} mm"
    );
    for &v in &upper {
        let y = predicted[v as usize].y;
        assert!(
            y > 0.5 * lower_drop,
            "upper-lip vertex {v} follows the lower lip: {y} mm"
        );
    }
    for &v in &lower {
        let y = predicted[v as usize].y;
        assert!(y < 0.5 * lower_drop, "lower-lip vertex {v} stays: {y} mm");
    }
}
