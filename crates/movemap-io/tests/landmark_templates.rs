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
