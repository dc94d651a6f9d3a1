//! Round trips and the bundled reference, on the real meshes in
//! `../shared/data` (beside the repository). Tests that need that folder
//! print a message and pass when it is absent, so a fresh clone without it
//! still runs the suite; the bundled reference is always checked.

use std::path::{Path, PathBuf};

use movemap_core::{LengthUnit, Mesh};
use movemap_io::{gltf, obj, ply, read_mesh, PlyEncoding};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn shared_data() -> Option<PathBuf> {
    let dir = repo_root().join("../shared/data");
    if dir.join("ict/FaceXModel/generic_neutral_mesh.obj").exists() {
        Some(dir)
    } else {
        // Under CI the data is laid beside the clone: its absence is a failure.
        assert!(
            !std::env::var("CI").is_ok_and(|v| v == "true"),
            "CI=true but ../shared/data is not present beside the repository"
        );
        eprintln!("skipped: ../shared/data is not present beside the repository");
        None
    }
}

fn targets(data: &Path) -> Vec<PathBuf> {
    vec![
        data.join("ict/FaceXModel/generic_neutral_mesh.obj"),
        data.join("mediapipe/canonical_face_model.obj"),
        data.join("mediapipe/face_model_with_iris.obj"),
        data.join("makehuman/base.obj"),
    ]
}

fn assert_same_positions_bits(a: &Mesh, b: &Mesh, what: &str) {
    assert_eq!(a.vertex_count(), b.vertex_count(), "{what}: vertex count");
    for (i, (p, q)) in a.positions().iter().zip(b.positions()).enumerate() {
        let (p, q) = (
            p.to_array().map(f32::to_bits),
            q.to_array().map(f32::to_bits),
        );
        assert_eq!(p, q, "{what}: vertex {i} differs");
    }
}

fn assert_same_topology(a: &Mesh, b: &Mesh, what: &str) {
    assert_eq!(a.face_offsets(), b.face_offsets(), "{what}: polygons");
    assert_eq!(
        a.corner_positions(),
        b.corner_positions(),
        "{what}: corners"
    );
}

#[test]
fn obj_glb_obj_is_bit_exact_on_real_meshes() {
    let Some(data) = shared_data() else { return };
    for path in targets(&data) {
        let what = path.display().to_string();
        let mesh = read_mesh(&path).expect("read");
        let mut glb = Vec::new();
        gltf::write_glb(&mesh, "m", &mut glb, Path::new("m.glb")).expect("write glb");
        let from_glb = gltf::read_gltf(&glb, Path::new("m.glb"), None).expect("read glb");
        assert_same_positions_bits(&mesh, &from_glb, &what);
        assert_same_topology(&mesh, &from_glb, &what);
        assert_eq!(mesh.groups(), from_glb.groups(), "{what}: groups");
        assert_eq!(mesh.materials(), from_glb.materials(), "{what}: materials");
        let mut text = Vec::new();
        obj::write_obj(&from_glb, &mut text, Path::new("m.obj")).expect("write obj");
        let back = obj::read_obj(&text, Path::new("m.obj")).expect("read obj");
        assert_same_positions_bits(&mesh, &back, &what);
        assert_same_topology(&mesh, &back, &what);
        // UVs survive too (v is flipped for glTF, so allow the last bit).
        if let (Some(a), Some(b)) = (mesh.uvs(), back.uvs()) {
            for c in 0..mesh.corner_count() {
                let (ta, tb) = (
                    a.values[a.indices[c] as usize],
                    b.values[b.indices[c] as usize],
                );
                assert!(
                    (ta - tb).abs().max_element() <= 1e-7,
                    "{what}: uv of corner {c}"
                );
            }
        }
    }
}

#[test]
fn obj_ply_obj_is_bit_exact_in_every_encoding() {
    let Some(data) = shared_data() else { return };
    for path in targets(&data) {
        let mesh = read_mesh(&path).expect("read");
        for encoding in [
            PlyEncoding::Ascii,
            PlyEncoding::BinaryLittleEndian,
            PlyEncoding::BinaryBigEndian,
        ] {
            let what = format!("{} as {encoding:?}", path.display());
            let mut bytes = Vec::new();
            ply::write_ply(&mesh, encoding, &mut bytes, Path::new("m.ply")).expect("write ply");
            let from_ply = ply::read_ply(&bytes, Path::new("m.ply")).expect("read ply");
            assert_same_positions_bits(&mesh, &from_ply, &what);
            assert_same_topology(&mesh, &from_ply, &what);
            let mut text = Vec::new();
            obj::write_obj(&from_ply, &mut text, Path::new("m.obj")).expect("write obj");
            let back = obj::read_obj(&text, Path::new("m.obj")).expect("read obj");
            assert_same_positions_bits(&mesh, &back, &what);
            assert_same_topology(&mesh, &back, &what);
        }
    }
}

#[test]
fn obj_reader_keeps_file_vertex_order() {
    let Some(data) = shared_data() else { return };
    // The ICT OBJ is split by `usemtl`; vertex i must be the i-th `v` line.
    let path = data.join("ict/FaceXModel/generic_neutral_mesh.obj");
    let text = std::fs::read_to_string(&path).expect("read");
    let mesh = read_mesh(&path).expect("parse");
    let mut count = 0;
    for line in text.lines().filter(|l| l.starts_with("v ")) {
        let xyz: Vec<f32> = line[2..]
            .split_whitespace()
            .map(|t| t.parse().expect("float"))
            .collect();
        assert_eq!(mesh.positions()[count].to_array(), [xyz[0], xyz[1], xyz[2]]);
        count += 1;
    }
    assert_eq!(count, 26719);
    assert_eq!(mesh.face_count(), 26384);
    assert_eq!(mesh.uvs().map(|a| a.values.len()), Some(28911));
    assert_eq!(mesh.materials().names.len(), 12);
    // MakeHuman: groups, quads, decimetres on request.
    let mh = movemap_io::read_mesh_with_unit(
        &data.join("makehuman/base.obj"),
        Some(LengthUnit::Decimetre),
    )
    .expect("makehuman");
    assert_eq!(mh.vertex_count(), 19158);
    assert_eq!(mh.unit(), LengthUnit::Decimetre);
    let body = mh
        .groups()
        .names
        .iter()
        .position(|n| n == "body")
        .expect("body group");
    assert_eq!(mh.groups().face_counts()[body], 13378);
}

fn bundled() -> (Mesh, serde_json::Value) {
    let dir = repo_root().join("assets/ict");
    let mesh = read_mesh(&dir.join("reference.glb")).expect("bundled reference loads");
    let text = std::fs::read_to_string(dir.join("reference.json")).expect("metadata");
    (mesh, serde_json::from_str(&text).expect("metadata is JSON"))
}

#[test]
fn bundled_reference_is_complete() {
    let (mesh, meta) = bundled();
    assert_eq!(mesh.vertex_count(), 14388);
    assert_eq!(mesh.unit(), LengthUnit::Centimetre);
    assert_eq!(mesh.morph_targets().len(), 57);
    assert_eq!(meta["vertex_count"], 14388);
    let channels: Vec<String> = serde_json::from_value(meta["channels"].clone()).expect("channels");
    let names: Vec<&str> = mesh
        .morph_targets()
        .iter()
        .map(|t| t.name.as_str())
        .collect();
    assert_eq!(channels, names);
    for name in [
        "jawOpen",
        "mouthSmile_L",
        "eyeBlink_R",
        "cheekRaiser_L",
        "PupilDilate_R",
    ] {
        assert!(names.contains(&name), "{name}");
    }
    assert_eq!(
        mesh.groups().names,
        ["face", "head_neck", "eyeball_left", "eyeball_right"]
    );
    // Polygon counts of those regions in ICT-FaceKit's own table.
    assert_eq!(mesh.groups().face_counts(), [9230, 1914, 1598, 1598]);
    let landmarks: Vec<u32> = serde_json::from_value(meta["landmarks68"].clone()).expect("ids");
    assert_eq!(landmarks.len(), 68);
    assert!(repo_root().join("assets/ict/LICENSE").exists());
}

#[test]
fn bundled_reference_reproduces_the_original_objs() {
    let Some(data) = shared_data() else { return };
    let (reference, _) = bundled();
    let face_dir = data.join("ict/FaceXModel");
    let neutral = read_mesh(&face_dir.join("generic_neutral_mesh.obj")).expect("neutral");
    let keep = movemap_core::ict::bundled_vertex_ids();
    let base = neutral.select_vertices(&keep).expect("select");
    assert_same_positions_bits(&base, &reference, "neutral");
    assert_same_topology(&base, &reference, "neutral");
    let (mut components, mut inexact, mut signed_zero, mut max_error) =
        (0usize, 0usize, 0usize, 0.0f32);
    for (t, target) in reference.morph_targets().iter().enumerate() {
        let original = read_mesh(&face_dir.join(format!("{}.obj", target.name))).expect("shape");
        let posed = reference.morph_target_positions(t).expect("target");
        for (i, &v) in keep.iter().enumerate() {
            let want = original.positions()[v as usize];
            for k in 0..3 {
                components += 1;
                if posed[i][k] != want[k] {
                    inexact += 1;
                    max_error = max_error.max((posed[i][k] - want[k]).abs());
                } else if posed[i][k].to_bits() != want[k].to_bits() {
                    // `-0` in the OBJ, +0 after adding a delta: the same value.
                    signed_zero += 1;
                }
            }
        }
    }
    eprintln!(
        "bundled reference: {components} components, {inexact} not exact (max error {max_error:e} cm), {signed_zero} -0 read as +0"
    );
    // glTF stores morph targets as deltas added in f32. Where a vertex
    // crosses zero (|delta| much larger than the coordinate) no f32 delta
    // gives the coordinate back exactly; there the error is below one unit in
    // the last place of the delta, far below the OBJ files' 6 printed digits.
    assert!(
        inexact * 500 < components,
        "{inexact} of {components} inexact"
    );
    assert!(max_error < 1e-6, "max error {max_error}");
}
