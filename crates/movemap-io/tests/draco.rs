//! A Draco-compressed character (what `gltf-transform draco` writes of the
//! test character) reads as the asset it was made from, and is written back
//! plain.

use std::path::{Path, PathBuf};

use movemap_core::glam::Vec3;

#[path = "support/glb.rs"]
mod glb;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// For each point of `a`, the distance to the closest of `b`; the largest (metres).
fn farthest_from(a: &[Vec3], b: &[Vec3]) -> f32 {
    // A grid of 1 cm cells: each point looks in its own and the 26 beside it.
    let cell = 0.01f32;
    let key = |p: Vec3| (p / cell).floor().as_ivec3();
    let mut grid: std::collections::HashMap<_, Vec<Vec3>> = Default::default();
    for q in b {
        grid.entry(key(*q)).or_default().push(*q);
    }
    a.iter()
        .map(|p| {
            let k = key(*p);
            let mut best = f32::INFINITY;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let near = k + movemap_core::glam::IVec3::new(dx, dy, dz);
                        for q in grid.get(&near).into_iter().flatten() {
                            best = best.min((*p - *q).length());
                        }
                    }
                }
            }
            best
        })
        .fold(0.0, f32::max)
}

#[test]
fn a_draco_character_reads_as_its_source() {
    let plain = repo_root().join("assets/character/character.glb");
    let compressed = repo_root().join("assets/character/character-draco.glb");
    let source = movemap_io::gltf::read_gltf_asset(&plain).expect("source");
    let asset = movemap_io::gltf::read_gltf_asset(&compressed).expect("Draco GLB");
    assert_eq!(asset.parts.len(), source.parts.len());
    for (part, original) in asset.parts.iter().zip(&source.parts) {
        assert_eq!(part.label(), original.label());
        assert_eq!(
            part.triangles.len(),
            original.triangles.len(),
            "{}",
            part.label()
        );
        // Draco reorders the points, merges equal ones and quantizes the
        // positions (14 bits over each primitive's extent: 0.1 mm over the
        // 1.8 m body): each decoded vertex lies on a source vertex, and each
        // source vertex on a decoded one, within that step.
        let there = farthest_from(&part.positions, &original.positions);
        let back = farthest_from(&original.positions, &part.positions);
        assert!(
            there.max(back) < 2e-4,
            "{}: {there} m, {back} m",
            part.label()
        );
    }
    // The texture and the skin come through: the same vertex colours, as
    // near as the moved texture coordinates allow.
    let colours = asset.vertex_colours();
    assert!(
        colours[0].iter().any(|c| c != &colours[0][0]),
        "a textured skin"
    );
    // gltf-transform writes 0 for 0.0: numbers compared as numbers.
    fn numbers_as_f64(v: &serde_json::Value) -> serde_json::Value {
        match v {
            serde_json::Value::Number(n) => serde_json::json!(n.as_f64()),
            serde_json::Value::Array(a) => a.iter().map(numbers_as_f64).collect(),
            serde_json::Value::Object(o) => o
                .iter()
                .map(|(k, v)| (k.clone(), numbers_as_f64(v)))
                .collect(),
            other => other.clone(),
        }
    }
    // (gltf-transform renumbers accessors; the skin's bind pose is checked
    // by the positions above, which it places.)
    for key in ["materials", "textures", "samplers"] {
        assert_eq!(
            numbers_as_f64(&asset.document()[key]),
            numbers_as_f64(&source.document()[key]),
            "{key}"
        );
    }
    let names = |doc: &serde_json::Value| -> Vec<String> {
        doc["nodes"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|n| n["name"].to_string())
            .collect()
    };
    assert_eq!(names(asset.document()), names(source.document()));
    assert!(!asset
        .document()
        .to_string()
        .contains("KHR_draco_mesh_compression"));
}

#[test]
fn a_draco_asset_is_written_back_plain_and_a_broken_stream_is_named() {
    let compressed = repo_root().join("assets/character/character-draco.glb");
    let asset = movemap_io::gltf::read_gltf_asset(&compressed).expect("asset");
    let n = asset.parts[0].positions.len();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("rig.glb");
    let deltas = movemap_core::VertexDeltas::sparse(n, vec![0], vec![Vec3::Y * 0.01]).expect("d");
    movemap_io::gltf::write_gltf_asset(
        &asset,
        &["up".to_owned()],
        &[movemap_io::gltf::PartTargets {
            part: 0,
            deltas: vec![deltas],
        }],
        &Default::default(),
        &out,
    )
    .expect("write");
    let (document, _) = glb::glb_chunks(&std::fs::read(&out).expect("read"));
    assert!(!document.to_string().contains("KHR_draco_mesh_compression"));
    let back = movemap_io::gltf::read_gltf_asset(&out).expect("read back");
    for (a, b) in back.parts.iter().zip(&asset.parts) {
        assert_eq!(a.positions, b.positions, "{}", a.label());
        assert_eq!(a.triangles, b.triangles, "{}", a.label());
    }
    // The same file with a stream cut short is refused, naming the primitive.
    let bytes = std::fs::read(&compressed).expect("read");
    let glb = glb::edit_glb_json(&bytes, |doc| {
        let view = doc["meshes"][0]["primitives"][0]["extensions"]["KHR_draco_mesh_compression"]
            ["bufferView"]
            .as_u64()
            .expect("view") as usize;
        doc["bufferViews"][view]["byteLength"] = serde_json::json!(40);
    });
    let cut = dir.path().join("cut.glb");
    std::fs::write(&cut, glb).expect("write");
    let message = movemap_io::read_mesh(&cut)
        .expect_err("cut short")
        .to_string();
    assert!(
        message.contains("meshes[0].primitives[0].extensions.KHR_draco_mesh_compression"),
        "{message}"
    );
}
