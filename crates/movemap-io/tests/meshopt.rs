//! A Meshopt-compressed GLB (what gltfpack writes) reads as the mesh it was
//! made from, and a character rig of it comes back uncompressed.

use std::path::{Path, PathBuf};

use movemap_core::glam::Vec3;

#[path = "support/glb.rs"]
mod glb;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn a_meshopt_compressed_glb_reads_as_its_source() {
    let compressed = repo_root().join("crates/movemap-io/tests/data/canonical_face.meshopt.glb");
    let source = movemap_io::read_mesh_with_unit(
        &repo_root().join("assets/mediapipe/canonical_face_model.obj"),
        Some(movemap_core::LengthUnit::Centimetre),
    )
    .expect("source");
    let mesh = movemap_io::read_mesh(&compressed).expect("meshopt GLB");
    assert_eq!(mesh.vertex_count(), source.vertex_count());
    assert_eq!(mesh.triangles().len(), source.triangles().len());
    // gltfpack reorders vertices and quantizes positions: each decoded
    // vertex lies on a source vertex (in metres) within the quantization step.
    let source_m: Vec<Vec3> = source.positions().iter().map(|p| *p * 0.01).collect();
    let worst = mesh
        .positions()
        .iter()
        .map(|p| {
            source_m
                .iter()
                .map(|q| (*p - *q).length())
                .fold(f32::INFINITY, f32::min)
        })
        .fold(0.0f32, f32::max);
    assert!(
        worst < 2e-5,
        "decoded vertices within 20 µm of the source: {worst} m"
    );
    // The same file with its compressed stream cut short is refused, naming the view.
    let bytes = std::fs::read(&compressed).expect("read");
    let dir = tempfile::tempdir().expect("tempdir");
    let glb = glb::edit_glb_json(&bytes, |doc| {
        doc["bufferViews"][0]["extensions"]["EXT_meshopt_compression"]["byteLength"] =
            serde_json::json!(8);
    });
    let cut = dir.path().join("cut.glb");
    std::fs::write(&cut, glb).expect("write");
    let message = movemap_io::read_mesh(&cut)
        .expect_err("cut short")
        .to_string();
    assert!(
        message.contains("bufferViews[0].extensions.EXT_meshopt_compression"),
        "{message}"
    );
}

#[test]
fn a_meshopt_asset_is_written_back_plain() {
    let compressed = repo_root().join("crates/movemap-io/tests/data/canonical_face.meshopt.glb");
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
    let text = document.to_string();
    assert!(
        !text.contains("EXT_meshopt_compression"),
        "written without Meshopt"
    );
    let back = movemap_io::read_mesh(&out).expect("read back");
    let before = movemap_io::read_mesh(&compressed).expect("before");
    assert_eq!(back.positions(), before.positions());
    assert_eq!(back.morph_targets()[0].name, "up");
    // Quantization stays (the data is as gltfpack left it, decoded).
    assert!(text.contains("KHR_mesh_quantization"));
}
