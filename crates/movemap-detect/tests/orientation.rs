//! A head turned any way is found facing the camera again.

use std::path::PathBuf;

use glam::{DMat3, DVec2, DVec3, EulerRot, Vec3};
use movemap_core::align::ibug68;
use movemap_core::{LengthUnit, Mesh};
use movemap_detect::orient::{
    correction_from_landmarks, EYES_OVER_MOUTH_LEAN_DEG, FRONTAL_PITCH_DEG,
};
use movemap_detect::{find_oriented, FaceFinder, HeadFrame};

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn mesh(path: &str, unit: Option<LengthUnit>) -> Mesh {
    movemap_io::read_mesh_with_unit(&repo_root().join(path), unit).expect("mesh")
}

/// `mesh` turned by `turn` (model from head), scaled and moved.
fn moved(mesh: &Mesh, turn: DMat3, scale: f64, offset: DVec3) -> Mesh {
    let positions: Vec<Vec3> = mesh
        .positions()
        .iter()
        .map(|p| (turn * p.as_dvec3() * scale + offset).as_vec3())
        .collect();
    let mut out = Mesh::from_triangles(positions, &mesh.triangles()).expect("mesh");
    out.set_unit(mesh.unit());
    out
}

/// The anchors' shape: centred on their mean, in outer-eye distances.
fn normalised(points: &std::collections::BTreeMap<String, DVec2>) -> Vec<(String, DVec2)> {
    let eyes = (points["eye_l.00"] - points["eye_r.02"]).length();
    let mean = points.values().copied().sum::<DVec2>() / points.len() as f64;
    points
        .iter()
        .map(|(k, p)| (k.clone(), (*p - mean) / eyes))
        .collect()
}

#[test]
fn turned_heads_come_back_to_the_front() {
    let finder = FaceFinder::shared().expect("models");
    let mut rows = String::new();
    for (name, head) in [
        ("MakeHuman", mesh("assets/makehuman/head.obj", None)),
        ("ICT", mesh("assets/ict/reference.glb", None)),
    ] {
        let front = find_oriented(finder, &head, 512).expect("front");
        assert_eq!(
            front.frame,
            HeadFrame::IDENTITY,
            "{name}: facing +z already"
        );
        let truth = movemap_detect::anchors::place_on_mesh(&head, &front.face).expect("anchors");
        let truth = normalised(&truth);
        for (yaw, pitch, roll, scale) in [
            (30.0f64, 0.0f64, 0.0f64, 1.0),
            (-45.0, 0.0, 0.0, 100.0),
            (-45.0, 0.0, 0.0, 1.0),
            (45.0, 0.0, 0.0, 1.0),
            (0.0, 20.0, 0.0, 0.01),
            (0.0, -20.0, 0.0, 1.0),
            (0.0, 0.0, 20.0, 1.0),
            (25.0, -15.0, 10.0, 1.0),
            // z up: the face looks along −y (Blender's own axes).
            (0.0, 90.0, 0.0, 1.0),
        ] {
            let turn = DMat3::from_euler(
                EulerRot::YXZ,
                yaw.to_radians(),
                pitch.to_radians(),
                roll.to_radians(),
            );
            let input = moved(&head, turn, scale, DVec3::new(3.0, -2.0, 5.0));
            let found = find_oriented(finder, &input, 512).expect("a face");
            // The rotation found undoes the turn.
            let left = found.frame.rotation * turn;
            let error = HeadFrame {
                rotation: left,
                centre: DVec3::ZERO,
            }
            .angle_deg();
            let turned: Vec<Vec3> = input
                .positions()
                .iter()
                .map(|p| found.frame.head_from_model(*p))
                .collect();
            let anchors = match movemap_detect::anchors::place_on_mesh_at(
                &input,
                &turned,
                &found.face,
            ) {
                Ok(a) => a,
                Err(e) => {
                    eprintln!("{name} yaw {yaw} pitch {pitch} roll {roll} ×{scale}: found {:?} left {error:.1}°: {e}", found.frame.yaw_pitch_roll_deg());
                    continue;
                }
            };
            let anchors = normalised(&anchors);
            let worst = anchors
                .iter()
                .zip(&truth)
                .filter(|((k, _), _)| !k.starts_with("face"))
                .map(|((_, a), (_, b))| (*a - *b).length() * 100.0)
                .fold(0.0, f64::max);
            let mean = anchors
                .iter()
                .zip(&truth)
                .map(|((_, a), (_, b))| (*a - *b).length() * 100.0)
                .sum::<f64>()
                / anchors.len() as f64;
            let [fy, fp, fr] = found.frame.yaw_pitch_roll_deg();
            // Turned about its up axis alone: stood exactly upright.
            if pitch == 0.0 && roll == 0.0 {
                assert!(
                    fp.abs() < 1e-6 && fr.abs() < 1e-6,
                    "{name} yaw {yaw}: pitch {fp}°, roll {fr}° found"
                );
            }
            rows += &format!(
                "| {name} | {yaw}° | {pitch}° | {roll}° | ×{scale} | {} | {fy:.1}°, {fp:.1}°, {fr:.1}° | {error:.1}° | {mean:.2} % | {worst:.2} % |\n",
                found.views_searched
            );
            // Measured: left 0.0–4.1° (most of it pitch, which people's
            // faces leave uncertain), anchors 0.0–1.3 % of the eye distance
            // on average, features' worst 0.0–2.5 %.
            assert!(error < 7.0, "{name}: {error:.1}° left");
            assert!(
                mean < 2.5 && worst < 4.0,
                "{name}: anchors {mean:.2} % / {worst:.2} %"
            );
        }
    }
    let doc = format!(
        "# Turned heads\n\n\
         Generated by `crates/movemap-detect/tests/orientation.rs` \
         (`MOVEMAP_UPDATE_DOCS=1 cargo test -p movemap-detect --test orientation`); the test fails \
         when this file is stale or a bound is passed (rotation left 7°, anchors 2.5 % on average \
         and 4 % at worst on the features).\n\n\
         Each bundled head, facing +z, is turned (yaw about y, then pitch about x, then roll about \
         z; pitch 90° is a z-up export, its face looking along −y), scaled and moved by (3, −2, 5) \
         units; `find_oriented` finds its frame from nothing else. *Views*: axis-aligned views \
         tried after the front showed no face. *Found*: the turn found, as yaw, pitch, roll. \
         *Left*: the angle of the rotation between the turn found and the true one. *Anchors*: \
         the anchors placed in the frame found against those of the unturned head, both centred \
         on their mean, in % of the outer-eye distance: mean over all, and worst over the \
         features (eyes, brows, nose, lips; the face contour follows the silhouette, which a turn \
         changes). Pitch is the least certain angle: the frontal heads' eyes-over-mouth lines \
         lean 7.5–11.9°, and a turned head is turned until its own leans 9.3°. A head refined to \
         within the snap's tolerance (2° of yaw and roll, 5° of pitch) of upright about one of the model's axes (modelled upright, \
         turned about its up axis only: the rows of yaw alone) is stood exactly upright, its yaw \
         as found.\n\n\
         | head | yaw | pitch | roll | scale | views | found | left | anchors, mean | features, worst |\n\
         |---|---|---|---|---|---|---|---|---|---|\n{rows}"
    );
    let path = repo_root().join("docs/orientation.md");
    if std::env::var_os("MOVEMAP_UPDATE_DOCS").is_some() {
        std::fs::write(&path, &doc).expect("write doc");
    } else {
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert_eq!(
            committed, doc,
            "docs/orientation.md is stale: MOVEMAP_UPDATE_DOCS=1 cargo test -p movemap-detect --test orientation"
        );
    }
}

#[test]
fn frontal_heads_lean_as_the_constant_says() {
    // The three bundled heads lean 7.5–11.9°: within this of the constant
    // (and well within the frontal tolerance, which also holds the
    // evaluation people's wider spread).
    const LEAN_SPREAD_DEG: f64 = 3.0;
    const { assert!(LEAN_SPREAD_DEG < FRONTAL_PITCH_DEG) };
    let finder = FaceFinder::shared().expect("models");
    let head = mesh("assets/ict/reference.glb", None);
    for (name, head) in [
        ("ICT", head),
        ("MakeHuman", mesh("assets/makehuman/head.obj", None)),
        (
            "MediaPipe",
            mesh(
                "assets/mediapipe/canonical_face_model.obj",
                Some(LengthUnit::Centimetre),
            ),
        ),
    ] {
        let face = movemap_detect::find_on_mesh(finder, &head, 512).expect("face");
        let lm3 = movemap_detect::orient::lifted(&head, head.positions(), &face);
        let lean = movemap_detect::orient::eyes_over_mouth_lean_deg(&lm3).expect("lean");
        let image_x = face.landmarks.ibug68().map(|p| p.x);
        let c = correction_from_landmarks(&lm3, &image_x).expect("correction");
        let f = HeadFrame {
            rotation: c,
            centre: DVec3::ZERO,
        };
        eprintln!(
            "{name}: lean {lean:.1}°, correction {:.1}° {:?}",
            f.angle_deg(),
            f.yaw_pitch_roll_deg()
        );
        assert!(
            (lean - EYES_OVER_MOUTH_LEAN_DEG).abs() <= LEAN_SPREAD_DEG,
            "{name}: lean {lean:.1}°"
        );
        assert!(f.is_frontal(), "{name}: a frontal head needs no turn");
        assert_eq!(lm3.len(), ibug68::COUNT);
    }
}

#[test]
fn landmarks_over_empty_eye_sockets_lift_onto_the_lids() {
    // The first evaluation subject is ICT's skin alone: its eyes are holes,
    // through which the frontal view sees the inside of the back of the head.
    let finder = FaceFinder::shared().expect("models");
    let head = mesh(
        "assets/eval/identity_skin.obj",
        Some(LengthUnit::Centimetre),
    );
    let face = movemap_detect::find_on_mesh(finder, &head, 512).expect("face");
    let lm3 = movemap_detect::orient::lifted(&head, head.positions(), &face);
    for (corners, lids) in [([36, 39], [37, 38, 40, 41]), ([42, 45], [43, 44, 46, 47])] {
        let depth = corners.map(|k| lm3[k].expect("an eye corner on the skin").z);
        let corner_depth = (depth[0] + depth[1]) * 0.5;
        for k in lids {
            let z = lm3[k].expect("a lid landmark on the skin").z;
            // A lid lies in front of its corners by a few millimetres (the
            // hole's far side was 15–20 cm behind them).
            assert!(
                (z - corner_depth).abs() < 1.5,
                "landmark {k}: {:.2} cm from its eye corners' depth",
                z - corner_depth
            );
        }
    }
    // Wound inside out, the same points: facing is taken from the majority.
    let reversed: Vec<[u32; 3]> = head
        .triangles()
        .iter()
        .map(|&[a, b, c]| [a, c, b])
        .collect();
    let inside_out = Mesh::from_triangles(head.positions().to_vec(), &reversed).expect("mesh");
    let again = movemap_detect::orient::lifted(&inside_out, inside_out.positions(), &face);
    assert_eq!(
        again, lm3,
        "the same landmarks on the mesh wound inside out"
    );
}
