//! The committed 68-landmark templates against their meshes.

use std::path::PathBuf;

use movemap_core::align::ibug68::{FROM_MEDIAPIPE468, MIRROR};

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn template_vertices(path: &str) -> Vec<u32> {
    let text = std::fs::read_to_string(repo_root().join(path)).expect("template");
    let json: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    (0..68)
        .map(|k| {
            json["points"][format!("lm.{k:02}")]["vertex"]
                .as_u64()
                .expect("a vertex id") as u32
        })
        .collect()
}

/// The canonical face is symmetric under x → −x: every landmark and its
/// mirror partner must be mirror images (py-feat's table missed by up to
/// 8 cm on the jaw).
#[test]
fn mediapipe_landmarks_are_mirror_images_of_their_partners() {
    let vertices = template_vertices("assets/mediapipe/landmarks68.template.json");
    assert_eq!(vertices, FROM_MEDIAPIPE468.to_vec(), "template and table");
    let mesh =
        movemap_io::read_mesh(&repo_root().join("assets/mediapipe/canonical_face_model.obj"))
            .expect("canonical face");
    let p = |k: usize| mesh.positions()[vertices[k] as usize];
    for (k, &partner) in MIRROR.iter().enumerate() {
        let (a, b) = (p(k), p(partner));
        let mirrored = glam::Vec3::new(-b.x, b.y, b.z);
        assert!(
            (a - mirrored).length() < 0.05,
            "lm.{k:02} at {a} and its partner lm.{partner:02} at {b} (cm)"
        );
    }
    // The jaw runs monotonically from the right ear (−x) to the left (+x),
    // and the chin is the lowest point.
    for k in 0..16 {
        assert!(p(k).x < p(k + 1).x, "jaw {k} → {}", k + 1);
    }
    assert!((0..17).all(|k| p(8).y <= p(k).y));
}

/// The placement rule runs in the face's own axes: the same head drawn
/// rolled gets the anchors of the head upright, rolled with it (its brows',
/// face's (and neck's) extremes were found along the frame's horizontal and
/// vertical lines, which slid them along their contours: a head rolled 6°
/// moved the chin by 8.6 % of the face's width).
#[test]
fn the_placement_rule_rolls_with_the_face() {
    use movemap_core::align::placement::{filled_silhouette, place_anchors};
    use movemap_core::glam::DVec2;
    let root = repo_root();
    let mesh = movemap_io::read_mesh(&root.join("assets/mediapipe/canonical_face_model.obj"))
        .expect("canonical face");
    let vertices = template_vertices("assets/mediapipe/landmarks68.template.json");
    let lm: [DVec2; 68] =
        std::array::from_fn(|k| mesh.positions()[vertices[k] as usize].truncate().as_dvec2());
    let silhouette =
        filled_silhouette(mesh.positions(), &mesh.triangles(), mesh.unit()).expect("outline");
    let upright = place_anchors(&lm, &silhouette, None).expect("upright anchors");
    let width = (upright["face.00"] - upright["face.02"]).length();
    for roll_deg in [-6.0f64, 6.0] {
        let (pivot, turn) = (lm[30], DVec2::from_angle(roll_deg.to_radians()));
        let roll = |p: DVec2| pivot + turn.rotate(p - pivot);
        let unroll = |p: DVec2| pivot + DVec2::new(turn.x, -turn.y).rotate(p - pivot);
        let rolled_lm = lm.map(roll);
        let rolled_outline = |p: DVec2| silhouette(unroll(p));
        let rolled = place_anchors(&rolled_lm, &rolled_outline, None).expect("rolled");
        assert_eq!(rolled.len(), upright.len());
        let (worst, name) = upright
            .iter()
            .map(|(name, p)| ((rolled[name] - roll(*p)).length() / width, name))
            .fold((0.0, ""), |a, (d, n)| if d > a.0 { (d, n) } else { a });
        assert!(
            worst < 0.002,
            "rolled {roll_deg}°: {name} moved {:.2} % of the face's width",
            100.0 * worst
        );
    }
}
