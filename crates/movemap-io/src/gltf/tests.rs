//! Tests of the glTF reader and writer.

use std::path::Path;

use super::read::read_gltf;
use super::write::{split_seams, write_glb, write_glb_with, write_gltf_embedded, GlbOptions};
use movemap_core::glam::{Vec2, Vec3};
use movemap_core::{CornerAttribute, FaceLabels, LengthUnit, Mesh, MeshParts, MorphTarget};
use serde_json::{json, Value};

fn sample() -> Mesh {
    let parts = MeshParts {
        positions: vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.25),
            Vec3::new(2.0, 0.5, 0.0),
        ],
        face_offsets: vec![0, 4, 7],
        corner_positions: vec![0, 1, 2, 3, 1, 4, 2],
        uvs: Some(CornerAttribute {
            values: vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(0.5, 0.0),
                Vec2::new(0.5, 0.5),
                Vec2::new(0.0, 0.5),
                Vec2::new(0.75, 0.0),
                Vec2::new(1.0, 0.25),
            ],
            // vertex 1 and 2 get other uvs in the second face: seams
            indices: vec![0, 1, 2, 3, 4, 5, 2],
        }),
        groups: FaceLabels {
            names: vec!["a".into(), "b".into()],
            of_face: vec![0, 1],
        },
        unit: LengthUnit::Metre,
        morph_targets: vec![
            MorphTarget {
                name: "up".into(),
                position_deltas: vec![Vec3::ZERO, Vec3::ZERO, Vec3::Y, Vec3::ZERO, Vec3::ZERO]
                    .into(),
            },
            MorphTarget {
                name: "all".into(),
                position_deltas: vec![Vec3::splat(0.1); 5].into(),
            },
        ],
        ..Default::default()
    };
    Mesh::new(parts).expect("valid")
}

fn glb(mesh: &Mesh) -> Vec<u8> {
    let mut out = Vec::new();
    write_glb(mesh, "sample", &mut out, Path::new("t.glb")).expect("write");
    out
}

#[test]
fn glb_round_trip_keeps_polygons_order_and_targets() {
    let mesh = sample();
    let bytes = glb(&mesh);
    let back = read_gltf(&bytes, Path::new("t.glb"), None).expect("read");
    assert_eq!(back.positions(), mesh.positions());
    assert_eq!(back.corner_positions(), mesh.corner_positions());
    assert_eq!(back.face_offsets(), mesh.face_offsets());
    assert_eq!(back.groups(), mesh.groups());
    assert_eq!(back.unit(), LengthUnit::Metre);
    assert_eq!(back.morph_targets(), mesh.morph_targets());
    let (a, b) = (mesh.uvs().expect("uvs"), back.uvs().expect("uvs"));
    for c in 0..mesh.corner_count() {
        let (ta, tb) = (
            a.values[a.indices[c] as usize],
            b.values[b.indices[c] as usize],
        );
        assert!((ta - tb).abs().max_element() < 1e-7, "corner {c}");
    }
}

/// `v` in centimetres as the writer puts it in metres.
fn cm_in_metres(v: Vec3) -> Vec3 {
    movemap_core::rescaled(v, 0.01)
}

#[test]
fn a_centimetre_mesh_is_written_in_metres_with_unit_normals() {
    let mut parts = sample().into_parts();
    parts.unit = LengthUnit::Centimetre;
    parts.uvs = None;
    let mesh = Mesh::new(parts).expect("valid");
    let bytes = glb(&mesh);
    let document = glb_json(&bytes);
    assert_eq!(
        document["meshes"][0]["extras"]["movemap"]["unit"],
        json!("m")
    );
    let back = read_gltf(&bytes, Path::new("t.glb"), None).expect("read");
    assert_eq!(back.unit(), LengthUnit::Metre);
    let expected: Vec<Vec3> = mesh.positions().iter().map(|&p| cm_in_metres(p)).collect();
    assert_eq!(back.positions(), expected.as_slice());
    for (a, b) in mesh.morph_targets().iter().zip(back.morph_targets()) {
        let expected: Vec<Vec3> = a.position_deltas.iter().map(cm_in_metres).collect();
        assert_eq!(b.position_deltas.to_dense(), expected, "{}", a.name);
    }
    // The POSITION bounds are those of the metres written.
    let position = &document["accessors"][0];
    assert_eq!(position["max"], json!([0.02f32, 0.01f32, 0.0025f32]));
    // Normals: smooth, unit, and those of the faces around each vertex
    // (the quad is flat in z except its raised corner 3; the triangle is flat).
    let normals = back.normals().expect("normals written");
    for c in 0..back.corner_count() {
        let n = normals.values[normals.indices[c] as usize];
        assert!((n.length() - 1.0).abs() < 1e-6, "corner {c}: {n}");
        assert!(n.z > 0.9, "corner {c}: {n}");
    }
    let at = |v: u32| {
        let c = back
            .corner_positions()
            .iter()
            .position(|&p| p == v)
            .expect("used");
        normals.values[normals.indices[c] as usize]
    };
    assert!((at(4) - Vec3::Z).length() < 1e-6, "{}", at(4));
    assert!(
        at(3).y < -0.05,
        "the raised corner tilts the normal: {}",
        at(3)
    );
}

#[test]
fn normal_targets_are_the_change_of_the_smooth_normals() {
    let mesh = sample();
    let mut out = Vec::new();
    let options = GlbOptions {
        normal_targets: true,
    };
    write_glb_with(&mesh, "s", None, &options, &mut out, Path::new("t.glb")).expect("write");
    let document = glb_json(&out);
    let targets = document["meshes"][0]["primitives"][0]["targets"]
        .as_array()
        .expect("targets");
    assert!(
        targets.iter().all(|t| t.get("NORMAL").is_some()),
        "{targets:?}"
    );
    // Reading back the NORMAL deltas by hand: the "all" target moves every
    // vertex the same way, so the normals do not change and its NORMAL
    // accessor holds one zero entry.
    let all = &document["accessors"][targets[1]["NORMAL"].as_u64().expect("index") as usize];
    assert_eq!(all["sparse"]["count"], json!(1), "{all}");
    // The "up" target raises vertex 2, which tilts the normals around it.
    let up = &document["accessors"][targets[0]["NORMAL"].as_u64().expect("index") as usize];
    assert!(up["sparse"]["count"].as_u64().expect("count") >= 3, "{up}");
    let positions: Vec<Vec3> = mesh.positions().to_vec();
    let triangles = mesh.triangles();
    let base = movemap_core::unit_vertex_normals(&positions, &triangles);
    let moved: Vec<Vec3> = positions
        .iter()
        .zip(mesh.morph_targets()[0].position_deltas.iter())
        .map(|(p, d)| *p + d)
        .collect();
    let shape = movemap_core::unit_vertex_normals(&moved, &triangles);
    let changes = movemap_core::MorphNormals::new(&positions, &triangles)
        .deltas(&mesh.morph_targets()[0].position_deltas, 0.0);
    for v in 0..positions.len() {
        assert!(
            (changes.get(v) - (shape[v] - base[v])).length() < 1e-6,
            "vertex {v}"
        );
    }
}

#[test]
fn extras_that_no_longer_fit_the_data_are_read_past() {
    // Another tool changed the mesh and kept movemap's extras: the data is
    // read as any glTF (its vertices, seam copies included, and triangles).
    let mesh = sample();
    let bytes = glb(&mesh);
    let split = split_seams(&mesh);
    let glb_vertices = mesh.vertex_count() + split.copy_source.len();
    let edits: [(&str, Value); 3] = [
        ("vertexCount", json!(3)),
        ("faceSizes", json!([[3, 4000000000u64]])),
        ("seamCopySource", json!([0])),
    ];
    for (key, value) in edits {
        let mut document = glb_json(&bytes);
        document["meshes"][0]["extras"]["movemap"][key] = value;
        let edited = with_json(&bytes, &document);
        let back = read_gltf(&edited, Path::new("t.glb"), None).expect(key);
        assert_eq!(back.vertex_count(), glb_vertices, "{key}");
        assert_eq!(back.face_count(), 3, "{key}: the glTF's triangles");
        assert_eq!(back.unit(), LengthUnit::Metre, "{key}");
        assert_eq!(
            &back.positions()[..mesh.vertex_count()],
            mesh.positions(),
            "{key}"
        );
    }
}

/// A GLB of `document` and the BIN chunk `bin` (a multiple of 4 bytes), its
/// head written by the writer's own function.
fn glb_of(document: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(document).expect("json");
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut out = Vec::new();
    super::write::write_glb_head(&json, bin.len(), &mut out, Path::new("t.glb")).expect("head");
    out.extend(bin);
    out
}

/// A GLB with its JSON chunk replaced by `document`.
fn with_json(bytes: &[u8], document: &Value) -> Vec<u8> {
    let length = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
    glb_of(document, &bytes[20 + length + 8..])
}

#[test]
fn seam_copies_follow_the_vertices() {
    let mesh = sample();
    let split = split_seams(&mesh);
    assert_eq!(split.copy_source, vec![1]);
    assert_eq!(split.vertex_of_corner, vec![0, 1, 2, 3, 5, 4, 2]);
}

#[test]
fn embedded_gltf_reads_back() {
    let mesh = sample();
    let mut out = Vec::new();
    write_gltf_embedded(
        &mesh,
        "sample",
        &Default::default(),
        &mut out,
        Path::new("t.gltf"),
    )
    .expect("write");
    let back = read_gltf(&out, Path::new("t.gltf"), None).expect("read");
    assert_eq!(back.positions(), mesh.positions());
    assert_eq!(back.morph_targets(), mesh.morph_targets());
}

#[test]
fn plain_gltf_without_movemap_extras() {
    // two triangles, non-indexed, one sparse morph target, named
    use base64::Engine as _;
    let mut bin: Vec<u8> = Vec::new();
    for v in [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
    ] {
        bin.extend(v.iter().flat_map(|c| c.to_le_bytes()));
    }
    bin.extend(2u16.to_le_bytes());
    bin.extend([0, 0]);
    bin.extend([0.0f32, 0.0, 3.0].iter().flat_map(|c| c.to_le_bytes()));
    let uri = format!(
        "data:application/gltf-buffer;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    );
    let doc = json!({
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": bin.len(), "uri": uri}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 72},
            {"buffer": 0, "byteOffset": 72, "byteLength": 4},
            {"buffer": 0, "byteOffset": 76, "byteLength": 12}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 6, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]},
            {"componentType": 5126, "count": 6, "type": "VEC3",
             "sparse": {"count": 1, "indices": {"bufferView": 1, "componentType": 5123}, "values": {"bufferView": 2}}}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "targets": [{"POSITION": 1}]}],
                    "extras": {"targetNames": ["lift"]}}],
        "nodes": [{"mesh": 0, "translation": [0, 0, 1]}],
        "scenes": [{"nodes": [0]}]
    });
    let text = serde_json::to_vec(&doc).expect("json");
    let mesh = read_gltf(&text, Path::new("t.gltf"), None).expect("read");
    assert_eq!(mesh.vertex_count(), 6);
    assert_eq!(mesh.face_count(), 2);
    assert_eq!(mesh.positions()[1], Vec3::new(1.0, 0.0, 1.0));
    assert_eq!(mesh.unit(), LengthUnit::Metre);
    let lift = mesh.morph_target("lift").expect("named");
    assert_eq!(lift.position_deltas[2], Vec3::new(0.0, 0.0, 3.0));
    assert_eq!(lift.moved_vertices(), vec![2]);
}

#[test]
fn quantized_geometry_reads_through_its_node_transform() {
    // KHR_mesh_quantization as gltfpack and gltf-transform write it:
    // positions as normalised int16 with the dequantisation on the node, a
    // morph target as normalised int8, normals as normalised int8 (padded
    // to 4 bytes a vertex), in a GLB.
    let positions: [[i16; 3]; 3] = [[0, 0, 0], [32767, 0, 0], [0, 32767, -32767]];
    let mut bin: Vec<u8> = Vec::new();
    for p in positions {
        bin.extend(p.iter().flat_map(|c| c.to_le_bytes()));
        bin.extend([0, 0]); // int16 VEC3 padded to 8 bytes (stride 8)
    }
    for n in [[0i8, 0, 127, 0]; 3] {
        bin.extend(n.map(|c| c as u8));
    }
    for d in [[0i8, 0, 0, 0], [0, 127, 0, 0], [-127, 0, 0, 0]] {
        bin.extend(d.map(|c| c as u8));
    }
    let doc = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_mesh_quantization"],
        "extensionsRequired": ["KHR_mesh_quantization"],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 24, "byteStride": 8},
            {"buffer": 0, "byteOffset": 24, "byteLength": 12, "byteStride": 4},
            {"buffer": 0, "byteOffset": 36, "byteLength": 12, "byteStride": 4}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5122, "normalized": true, "count": 3, "type": "VEC3",
             "min": [0, 0, -32767], "max": [32767, 32767, 0]},
            {"bufferView": 1, "componentType": 5120, "normalized": true, "count": 3, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5120, "normalized": true, "count": 3, "type": "VEC3"}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "targets": [{"POSITION": 2}]}],
                    "extras": {"targetNames": ["lift"]}}],
        "nodes": [{"mesh": 0, "scale": [0.2, 0.2, 0.2], "translation": [0.5, 1.0, 0.0]}],
        "scenes": [{"nodes": [0]}],
        "scene": 0
    });
    let glb_bytes = glb_of(&doc, &bin);
    let mesh = read_gltf(&glb_bytes, Path::new("q.glb"), None).expect("quantized GLB");
    let expected = [
        Vec3::new(0.5, 1.0, 0.0),
        Vec3::new(0.7, 1.0, 0.0),
        Vec3::new(0.5, 1.2, -0.2),
    ];
    for (p, e) in mesh.positions().iter().zip(expected) {
        assert!((*p - e).length() < 1e-6, "{p} vs {e}");
    }
    let lift = &mesh.morph_target("lift").expect("named").position_deltas;
    assert!(
        (lift[1] - Vec3::new(0.0, 0.2, 0.0)).length() < 1e-6,
        "{}",
        lift[1]
    );
    assert!(
        (lift[2] - Vec3::new(-0.2, 0.0, 0.0)).length() < 1e-6,
        "{}",
        lift[2]
    );
    let normals = mesh.normals().expect("normals");
    assert!(normals
        .values
        .iter()
        .all(|n| (*n - Vec3::Z).length() < 1e-6));
    // Draco required beside it reads too (decoded in process); an unknown
    // required extension is refused, naming it and not those read.
    let mut draco = doc.clone();
    draco["extensionsRequired"] = json!(["KHR_mesh_quantization", "KHR_draco_mesh_compression"]);
    let again = read_gltf(&glb_of(&draco, &bin), Path::new("q.glb"), None).expect("Draco is read");
    assert_eq!(again.positions(), mesh.positions());
    let mut unknown = doc.clone();
    unknown["extensionsRequired"] = json!(["KHR_mesh_quantization", "EXT_unknown_compression"]);
    let error = read_gltf(
        &serde_json::to_vec(&unknown).expect("json"),
        Path::new("m.gltf"),
        None,
    )
    .expect_err("unknown");
    let message = error.to_string();
    assert!(
        message.contains("EXT_unknown_compression") && !message.contains("KHR_mesh_quantization"),
        "{message}"
    );
}

#[test]
fn external_uris_are_confined() {
    let doc = |uri: &str| {
        serde_json::to_vec(&json!({
            "asset": {"version": "2.0"},
            "buffers": [{"byteLength": 4, "uri": uri}],
        }))
        .expect("json")
    };
    let dir = tempfile::tempdir().expect("tempdir");
    for uri in [
        "../secret.bin",
        "/etc/passwd",
        "file:///etc/passwd",
        "a/../../b.bin",
        "%2e%2e/x.bin",
        "C:\\x.bin",
    ] {
        let err = read_gltf(&doc(uri), Path::new("t.gltf"), Some(dir.path())).expect_err(uri);
        assert!(err.to_string().contains("buffers[0]"), "{uri}: {err}");
    }
    let err = read_gltf(&doc("x.bin"), Path::new("t.gltf"), None).expect_err("no base");
    assert!(err.to_string().contains("not allowed"), "{err}");
}

#[test]
fn external_buffer_beside_the_file_is_read_and_links_out_are_not() {
    use base64::Engine as _;
    let mut out = Vec::new();
    write_gltf_embedded(
        &sample(),
        "s",
        &Default::default(),
        &mut out,
        Path::new("t.gltf"),
    )
    .expect("write");
    let mut doc: Value = serde_json::from_slice(&out).expect("json");
    let uri = doc["buffers"][0]["uri"].as_str().expect("uri").to_string();
    let (_, data) = uri.split_once(',').expect("data uri");
    let bin = base64::engine::general_purpose::STANDARD
        .decode(data)
        .expect("base64");
    let root = tempfile::tempdir().expect("tempdir");
    let dir = root.path().join("model");
    std::fs::create_dir(&dir).expect("mkdir");
    std::fs::write(dir.join("my mesh.bin"), &bin).expect("bin");
    doc["buffers"][0]["uri"] = json!("my%20mesh.bin");
    let text = serde_json::to_vec(&doc).expect("json");
    let mesh = read_gltf(&text, &dir.join("m.gltf"), Some(&dir)).expect("external buffer");
    assert_eq!(mesh.positions(), sample().positions());
    #[cfg(unix)]
    {
        std::fs::write(root.path().join("outside.bin"), &bin).expect("bin");
        std::os::unix::fs::symlink(root.path().join("outside.bin"), dir.join("link.bin"))
            .expect("symlink");
        doc["buffers"][0]["uri"] = json!("link.bin");
        let text = serde_json::to_vec(&doc).expect("json");
        let err = read_gltf(&text, &dir.join("m.gltf"), Some(&dir)).expect_err("escapes");
        assert!(err.to_string().contains("through a link"), "{err}");
    }
}

#[test]
fn accessor_bounds_are_checked() {
    let mut doc: Value = serde_json::from_slice(&{
        let mut out = Vec::new();
        write_gltf_embedded(
            &sample(),
            "s",
            &Default::default(),
            &mut out,
            Path::new("t.gltf"),
        )
        .expect("write");
        out
    })
    .expect("json");
    doc["accessors"][0]["count"] = json!(1_000_000);
    let err = read_gltf(
        &serde_json::to_vec(&doc).expect("json"),
        Path::new("t.gltf"),
        None,
    )
    .expect_err("too many");
    assert!(err.to_string().contains("accessors[0]"), "{err}");
}

/// A strip of `n` quads (2n + 2 vertices); with `seam`, the second half's
/// corners take other texture coordinates, so the GLB gets seam copies.
fn strip(n: u32, seam: bool) -> MeshParts {
    let positions: Vec<Vec3> = (0..=n)
        .flat_map(|i| [Vec3::new(i as f32, 0.0, 0.0), Vec3::new(i as f32, 1.0, 0.0)])
        .collect();
    let mut corner_positions = Vec::new();
    let mut face_offsets = vec![0];
    let mut uv_indices = Vec::new();
    for i in 0..n {
        let v = 2 * i;
        corner_positions.extend([v, v + 2, v + 3, v + 1]);
        face_offsets.push(corner_positions.len() as u32);
        let other = u32::from(seam && i >= n / 2);
        uv_indices.extend([other; 4]);
    }
    MeshParts {
        positions,
        face_offsets,
        corner_positions,
        uvs: Some(CornerAttribute {
            values: vec![Vec2::ZERO, Vec2::new(0.5, 0.5)],
            indices: uv_indices,
        }),
        ..Default::default()
    }
}

#[test]
fn targets_stored_sparse_round_trip_with_and_without_seams_and_wide_indices() {
    for (quads, seam) in [(10, false), (10, true), (40_000, false), (40_000, true)] {
        let mut parts = strip(quads, seam);
        let n = parts.positions.len();
        let dense: Vec<Vec3> = (0..n)
            .map(|v| {
                if v % 7 == 3 {
                    Vec3::new(0.0, v as f32 * 1e-3, 1.0)
                } else {
                    Vec3::ZERO
                }
            })
            .collect();
        let sparse = movemap_core::VertexDeltas::keeping_longer_than(&dense, 0.0);
        assert!(sparse.is_sparse());
        parts.morph_targets = vec![
            MorphTarget {
                name: "stored_sparse".into(),
                position_deltas: sparse,
            },
            MorphTarget {
                name: "still".into(),
                position_deltas: movemap_core::VertexDeltas::still(n),
            },
            MorphTarget {
                name: "dense".into(),
                position_deltas: (0..n).map(|v| Vec3::new(v as f32, 1.0, 0.0)).collect(),
            },
        ];
        let mesh = Mesh::new(parts).expect("valid");
        let bytes = glb(&mesh);
        let back = read_gltf(&bytes, Path::new("t.glb"), None).expect("read");
        assert_eq!(
            back.morph_targets(),
            mesh.morph_targets(),
            "{quads} quads, seam {seam}"
        );
        assert_eq!(back.morph_targets()[0].position_deltas.to_dense(), dense);
        // Reading keeps what moves alone.
        assert!(back.morph_targets()[0].position_deltas.is_sparse());
        let document = glb_json(&bytes);
        let accessor = &document["accessors"][document["meshes"][0]["primitives"][0]["targets"][0]
            ["POSITION"]
            .as_u64()
            .expect("accessor") as usize];
        let copies_moving = split_seams(&mesh)
            .copy_source
            .iter()
            .filter(|&&s| s % 7 == 3)
            .count();
        assert_eq!(seam, copies_moving > 0);
        let moving = dense.iter().filter(|d| **d != Vec3::ZERO).count();
        assert_eq!(accessor["sparse"]["count"], json!(moving + copies_moving));
    }
}

/// The JSON chunk of a GLB.
fn glb_json(bytes: &[u8]) -> Value {
    let length = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
    serde_json::from_slice(&bytes[20..20 + length]).expect("JSON chunk")
}

#[test]
fn a_glb_written_target_by_target_is_the_one_written_whole() {
    let plain = GlbOptions::default();
    let normals = GlbOptions {
        normal_targets: true,
    };
    for (quads, seam, unit, options) in [
        (10, true, LengthUnit::Unknown, plain),
        (10, true, LengthUnit::Centimetre, normals),
        (40_000, false, LengthUnit::Millimetre, plain),
        (40_000, true, LengthUnit::Unknown, plain),
        (40_000, true, LengthUnit::Centimetre, normals),
    ] {
        let mut parts = strip(quads, seam);
        parts.unit = unit;
        let n = parts.positions.len();
        let targets = [
            (0..n)
                .map(|v| if v % 5 == 0 { Vec3::Y } else { Vec3::ZERO })
                .collect::<Vec<_>>(),
            (0..n).map(|v| Vec3::new(v as f32, 0.5, 0.0)).collect(),
        ]
        .map(|d| movemap_core::VertexDeltas::keeping_longer_than(&d, 0.0));
        let mut whole = parts.clone();
        whole.morph_targets = ["sparse", "dense"]
            .iter()
            .zip(&targets)
            .map(|(name, d)| MorphTarget {
                name: name.to_string(),
                position_deltas: d.clone(),
            })
            .collect();
        let whole = Mesh::new(whole).expect("valid");
        let base = Mesh::new(parts).expect("valid");
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("streamed.glb");
        let names = ["sparse".to_string(), "dense".to_string()];
        assert!(
            super::write::GlbTargetWriter::new(&whole, "sample", &names, &options, &path).is_err()
        );
        let mut writer =
            super::write::GlbTargetWriter::new(&base, "sample", &names, &options, &path)
                .expect("start");
        let short = movemap_core::VertexDeltas::still(n - 1);
        assert!(writer.push(&short).is_err());
        writer.push(&targets[0]).expect("push");
        writer.push(&targets[1]).expect("push");
        let err = writer.push(&targets[1]).expect_err("one more than named");
        assert!(err.to_string().contains("more than the 2 named"), "{err}");
        writer.finish().expect("finish");
        let mut written = Vec::new();
        write_glb_with(&whole, "sample", None, &options, &mut written, &path).expect("write");
        let streamed = std::fs::read(&path).expect("read");
        // The same document and the same BIN chunk; the JSON chunk is padded
        // to the room left for it.
        assert_eq!(
            glb_json(&streamed),
            glb_json(&written),
            "{quads} quads, seam {seam}, {unit}, {options:?}"
        );
        let bin = |b: &[u8]| {
            let json = u32::from_le_bytes(b[12..16].try_into().expect("4 bytes")) as usize;
            b[20 + json..].to_vec()
        };
        assert_eq!(bin(&streamed), bin(&written));
        assert_eq!(
            u32::from_le_bytes(streamed[8..12].try_into().expect("4 bytes")) as usize,
            streamed.len()
        );
        let back = read_gltf(&streamed, Path::new("t.glb"), None).expect("read back");
        let scale = unit.metres_per_unit().unwrap_or(1.0);
        for (a, b) in whole.morph_targets().iter().zip(back.morph_targets()) {
            for (da, db) in a.position_deltas.iter().zip(b.position_deltas.iter()) {
                let expected = movemap_core::rescaled(da, scale);
                assert_eq!(db, expected, "{}", a.name);
            }
        }
        // Nothing but the GLB is left in the folder.
        assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 1);
    }
}
