//! Every kind of GLB movemap writes passes the Khronos glTF validator with
//! zero errors. Needs Node.js and `npm ci --prefix tools/gltf-validator`;
//! without them the test is skipped with a message, except under CI
//! (`CI=true`), where it fails.

use std::path::{Path, PathBuf};
use std::process::Command;

use movemap_core::glam::{Vec2, Vec3};
use movemap_core::{CornerAttribute, Mesh, MeshParts, MorphTarget};
use movemap_io::{gltf, read_mesh};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A grid of `n × n` vertices in quads, with per-corner normals and UVs
/// that have a seam down the middle, and two morph targets (one sparse, one dense).
fn grid(n: u32) -> Mesh {
    let mut positions = Vec::new();
    for y in 0..n {
        for x in 0..n {
            positions.push(Vec3::new(x as f32, y as f32, ((x * y) % 7) as f32 * 0.1));
        }
    }
    let mut corner_positions = Vec::new();
    let mut face_offsets = vec![0];
    let mut uv_values = Vec::new();
    for y in 0..n - 1 {
        for x in 0..n - 1 {
            let v = y * n + x;
            for (k, c) in [v, v + 1, v + n + 1, v + n].into_iter().enumerate() {
                corner_positions.push(c);
                let seam = if x < n / 2 { 0.0 } else { 0.5 };
                uv_values.push(Vec2::new(
                    seam + (k % 2) as f32 * 0.01,
                    (k / 2) as f32 * 0.01,
                ));
            }
            face_offsets.push(corner_positions.len() as u32);
        }
    }
    let corners = corner_positions.len() as u32;
    let count = positions.len();
    Mesh::new(MeshParts {
        positions,
        face_offsets,
        uvs: Some(CornerAttribute {
            values: uv_values,
            indices: (0..corners).collect(),
        }),
        normals: Some(CornerAttribute {
            values: vec![Vec3::Z],
            indices: vec![0; corners as usize],
        }),
        corner_positions,
        morph_targets: vec![
            MorphTarget {
                name: "sparse".into(),
                position_deltas: (0..count)
                    .map(|i| if i % 10 == 0 { Vec3::Y } else { Vec3::ZERO })
                    .collect(),
            },
            MorphTarget {
                name: "stored_sparse".into(),
                position_deltas: movemap_core::VertexDeltas::keeping_longer_than(
                    &(0..count)
                        .map(|i| if i % 3 == 1 { Vec3::X } else { Vec3::ZERO })
                        .collect::<Vec<_>>(),
                    0.0,
                ),
            },
            MorphTarget {
                name: "dense".into(),
                position_deltas: vec![Vec3::new(0.0, 0.0, 0.5); count].into(),
            },
            MorphTarget {
                name: "still".into(),
                position_deltas: vec![Vec3::ZERO; count].into(),
            },
        ],
        ..Default::default()
    })
    .expect("valid grid")
}

#[test]
fn written_gltf_passes_the_khronos_validator() {
    let tool = repo_root().join("tools/gltf-validator");
    let installed = tool.join("node_modules/gltf-validator").exists();
    let node = Command::new("node").arg("--version").output().is_ok();
    if !(installed && node) {
        let hint = "install Node.js and run `npm ci --prefix tools/gltf-validator`";
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("glTF validator missing under CI: {hint}");
        }
        eprintln!("skipped: glTF validator not installed ({hint})");
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let mut files = vec![repo_root().join("assets/ict/reference.glb")];
    let mut meshes: Vec<(String, Mesh)> = vec![
        ("grid_u16".into(), grid(40)),
        ("grid_u32".into(), grid(260)),
        ("grid_u32_no_seams".into(), {
            // No texture coordinates, so no seam copies: the stored-sparse
            // target is written from where it lies.
            let mut parts = grid(260).into_parts();
            parts.uvs = None;
            Mesh::new(parts).expect("valid grid")
        }),
        (
            "reference_rewritten".into(),
            read_mesh(&files[0]).expect("bundled reference"),
        ),
    ];
    let data = repo_root().join("../shared/data");
    for (name, path) in [
        ("ict", "ict/FaceXModel/generic_neutral_mesh.obj"),
        ("mediapipe", "mediapipe/canonical_face_model.obj"),
        ("makehuman", "makehuman/base.obj"),
    ] {
        match read_mesh(&data.join(path)) {
            Ok(mesh) => meshes.push((name.into(), mesh)),
            // Under CI the real data is beside the clone: a missing mesh fails.
            Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
                panic!("CI=true but a real mesh is missing: {e}")
            }
            Err(e) => eprintln!("skipped {name}: {e}"),
        }
    }
    for (name, mesh) in &meshes {
        let path = dir.path().join(format!("{name}.glb"));
        movemap_io::write_mesh(&path, mesh, &Default::default()).expect("write glb");
        files.push(path);
        let path = dir.path().join(format!("{name}.gltf"));
        let mut out = Vec::new();
        gltf::write_gltf_embedded(mesh, name, &Default::default(), &mut out, &path)
            .expect("write gltf");
        std::fs::write(&path, out).expect("save gltf");
        files.push(path);
    }
    let output = Command::new("node")
        .arg(tool.join("validate.mjs"))
        .args(&files)
        .output()
        .expect("run node");
    let report = String::from_utf8_lossy(&output.stdout);
    eprintln!("{report}{}", String::from_utf8_lossy(&output.stderr));
    assert!(output.status.success(), "validator found errors:\n{report}");
    assert_eq!(report.lines().count(), files.len(), "one report per file");
    for line in report.lines() {
        let value: serde_json::Value = serde_json::from_str(line).expect("json report");
        assert_eq!(value["numErrors"], 0, "{line}");
    }
    // Negative control: the same check must catch a broken file (wrong POSITION bounds).
    let good = std::fs::read(dir.path().join("grid_u16.gltf")).expect("read");
    let mut doc: serde_json::Value = serde_json::from_slice(&good).expect("json");
    doc["accessors"][0]["max"] = serde_json::json!([1.0, 1.0, 1.0]);
    let broken = dir.path().join("broken.gltf");
    std::fs::write(&broken, serde_json::to_vec(&doc).expect("json")).expect("write");
    let output = Command::new("node")
        .arg(tool.join("validate.mjs"))
        .arg(&broken)
        .output()
        .expect("run node");
    assert!(!output.status.success(), "validator missed a broken file");
}
