//! Every malformed input we know of, the error it gives, and the table in
//! `docs/bad-inputs.md` that lists them. The test fails when a case stops
//! failing, when its message loses the expected words, or when the committed
//! table no longer matches; `MOVEMAP_UPDATE_DOCS=1 cargo test` rewrites it.

use std::path::Path;

use movemap_core::glam::Vec3;
use movemap_core::Mesh;
use movemap_io::{gltf, read_mesh_bytes, MeshFormat};
use serde_json::{json, Value};

struct Case {
    format: MeshFormat,
    what: &'static str,
    bytes: Vec<u8>,
    /// Words the error message must contain.
    expect: &'static str,
}

fn small_mesh() -> Mesh {
    let mut mesh = Mesh::from_triangles(
        vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::ONE],
        &[[0, 1, 2], [1, 3, 2]],
    )
    .expect("valid");
    mesh.push_morph_target(movemap_core::MorphTarget {
        name: "lift".into(),
        position_deltas: vec![Vec3::ZERO, Vec3::Z, Vec3::ZERO, Vec3::ZERO].into(),
    })
    .expect("target");
    mesh
}

fn gltf_json() -> Value {
    let mut out = Vec::new();
    gltf::write_gltf_embedded(
        &small_mesh(),
        "m",
        &Default::default(),
        &mut out,
        Path::new("m.gltf"),
    )
    .expect("write");
    serde_json::from_slice(&out).expect("json")
}

fn mutated(edit: impl FnOnce(&mut Value)) -> Vec<u8> {
    let mut doc = gltf_json();
    edit(&mut doc);
    serde_json::to_vec(&doc).expect("json")
}

fn glb() -> Vec<u8> {
    let mut out = Vec::new();
    gltf::write_glb(&small_mesh(), "m", &mut out, Path::new("m.glb")).expect("write");
    out
}

const PLY_HEAD: &str = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
    property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";

fn ply_binary(vertices: &[[f32; 3]], face: &[i32]) -> Vec<u8> {
    let mut bytes = PLY_HEAD.as_bytes().to_vec();
    for v in vertices {
        bytes.extend(v.iter().flat_map(|c| c.to_le_bytes()));
    }
    bytes.push(face.len() as u8);
    bytes.extend(face.iter().flat_map(|i| i.to_le_bytes()));
    bytes
}

fn cases() -> Vec<Case> {
    use MeshFormat::*;
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    let obj = |what, text: String, expect| Case {
        format: Obj,
        what,
        bytes: text.into_bytes(),
        expect,
    };
    let ply = |what, bytes: Vec<u8>, expect| Case {
        format: Ply,
        what,
        bytes,
        expect,
    };
    let gltf = |what, bytes: Vec<u8>, expect| Case {
        format: Gltf,
        what,
        bytes,
        expect,
    };
    let good_ply = ply_binary(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[0, 1, 2]);
    let ascii_ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
        property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
        0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    let full_glb = glb();
    vec![
        obj(
            "vertex with two coordinates",
            "v 1 2\n".into(),
            "needs 3 numbers",
        ),
        obj(
            "coordinate that is not a number",
            "v 0 0x1 0\n".into(),
            "is not a number",
        ),
        obj("NaN coordinate", "v 0 nan 0\n".into(), "not finite"),
        obj("infinite coordinate", "v 0 0 1e39\n".into(), "not finite"),
        obj("face index 0", format!("{tri}f 0 1 2\n"), "start at 1"),
        obj(
            "face index past the last vertex",
            format!("{tri}f 1 2 4\n"),
            "out of range",
        ),
        obj(
            "negative index before the first vertex",
            format!("{tri}f -1 -2 -4\n"),
            "out of range",
        ),
        obj(
            "index too large for any integer",
            format!("{tri}f 1 2 99999999999999999999\n"),
            "not an integer",
        ),
        obj(
            "texture index past the last vt",
            format!("{tri}vt 0 0\nf 1/1 2/2 3/1\n"),
            "texture index 2",
        ),
        obj(
            "face with two corners",
            format!("{tri}f 1 2\n"),
            "at least 3",
        ),
        obj(
            "corner with four fields",
            format!("{tri}f 1/1/1/1 2 3\n"),
            "more than three fields",
        ),
        obj(
            "file cut inside a face line",
            format!("{tri}f 1 2"),
            "at least 3",
        ),
        Case {
            format: Obj,
            what: "group name that is not UTF-8",
            bytes: b"g \xff\xfe\n".to_vec(),
            expect: "not UTF-8",
        },
        ply(
            "not a PLY file",
            b"plx\nformat ascii 1.0\n".to_vec(),
            "first line must be `ply`",
        ),
        ply(
            "header without end_header",
            PLY_HEAD.as_bytes()[..60].to_vec(),
            "without end_header",
        ),
        ply(
            "unknown format",
            PLY_HEAD
                .replace("binary_little_endian", "binary_middle_endian")
                .into_bytes(),
            "unsupported PLY format",
        ),
        ply(
            "unknown property type",
            PLY_HEAD
                .replace("property float y", "property quad y")
                .into_bytes(),
            "unknown PLY property type",
        ),
        ply(
            "element count larger than the file",
            PLY_HEAD
                .replace("vertex 3", "vertex 4000000000")
                .into_bytes(),
            "can hold at most",
        ),
        ply(
            "list length larger than the file",
            {
                let mut b = good_ply.clone();
                let at = PLY_HEAD.len() + 36;
                b[at] = 250;
                b
            },
            "cannot hold them",
        ),
        ply(
            "binary body cut inside the vertices",
            good_ply[..PLY_HEAD.len() + 20].to_vec(),
            "can hold at most 1",
        ),
        ply(
            "binary body cut inside a face",
            good_ply[..good_ply.len() - 5].to_vec(),
            "cannot hold them",
        ),
        ply(
            "ASCII body cut short",
            ascii_ply.as_bytes()[..ascii_ply.len() - 4].to_vec(),
            "cannot hold them",
        ),
        ply(
            "ASCII vertex line missing a value",
            ascii_ply.replace("0 1 0\n", "0 1\n").into_bytes(),
            "line ends before all properties",
        ),
        ply(
            "ASCII line with too many values",
            ascii_ply.replace("1 0 0\n", "1 0 0 7\n").into_bytes(),
            "more values on the line",
        ),
        ply(
            "ASCII value that is not a number",
            ascii_ply.replace("1 0 0\n", "1 zero 0\n").into_bytes(),
            "is not a number",
        ),
        ply(
            "face index past the last vertex",
            ply_binary(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[0, 1, 3]),
            "vertex index 3 is out of range",
        ),
        ply(
            "negative face index",
            ply_binary(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[0, -1, 2]),
            "vertex index -1 is out of range",
        ),
        ply(
            "NaN coordinate",
            ply_binary(
                &[[0.0; 3], [f32::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]],
                &[0, 1, 2],
            ),
            "vertex 1 is not finite",
        ),
        ply(
            "face with two corners",
            ply_binary(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[0, 1]),
            "at least 3",
        ),
        ply(
            "vertex without z",
            ascii_ply.replace("property float z\n", "").into_bytes(),
            "no x, y and z",
        ),
        gltf("not JSON", b"{ this is not json".to_vec(), "document"),
        Case {
            format: Glb,
            what: "GLB with a bad magic",
            bytes: {
                let mut b = full_glb.clone();
                b[0] = b'X';
                b
            },
            expect: "not glTF",
        },
        Case {
            format: Glb,
            what: "GLB header with a length below its own size",
            bytes: {
                let mut b = full_glb.clone();
                b[8..12].copy_from_slice(&0u32.to_le_bytes());
                b
            },
            expect: "less than a GLB header",
        },
        Case {
            format: Glb,
            what: "GLB cut in the middle",
            bytes: full_glb[..full_glb.len() / 2].to_vec(),
            expect: "truncated",
        },
        gltf(
            "buffer URI leaving the folder",
            mutated(|d| d["buffers"][0]["uri"] = json!("../../secret.bin")),
            "leaves the folder",
        ),
        gltf(
            "buffer URI with percent-encoded ..",
            mutated(|d| d["buffers"][0]["uri"] = json!("%2e%2e/secret.bin")),
            "leaves the folder",
        ),
        gltf(
            "absolute buffer path",
            mutated(|d| d["buffers"][0]["uri"] = json!("/etc/passwd")),
            "absolute or a URL",
        ),
        gltf(
            "buffer URL",
            mutated(|d| d["buffers"][0]["uri"] = json!("https://example.com/a.bin")),
            "absolute or a URL",
        ),
        gltf(
            "missing external buffer",
            mutated(|d| d["buffers"][0]["uri"] = json!("missing.bin")),
            "cannot be found",
        ),
        gltf(
            "data URI that is not base64",
            mutated(|d| {
                d["buffers"][0]["uri"] = json!("data:application/octet-stream;base64,@@@@")
            }),
            "not base64",
        ),
        gltf(
            "buffer shorter than its byteLength",
            mutated(|d| d["buffers"][0]["byteLength"] = json!(100000)),
            "declares 100000 bytes",
        ),
        gltf(
            "buffer view outside its buffer",
            mutated(|d| d["bufferViews"][0]["byteLength"] = json!(100000)),
            "outside its buffer",
        ),
        gltf(
            "accessor count larger than its view",
            mutated(|d| d["accessors"][0]["count"] = json!(4000000000u64)),
            "do not fit",
        ),
        gltf(
            "triangle index past the last vertex",
            mutated(|d| {
                // POSITION and NORMAL (accessors 0 and 1) one vertex short.
                d["accessors"][0]["count"] = json!(3);
                d["accessors"][1]["count"] = json!(3);
            }),
            "vertex index 3 is out of range",
        ),
        gltf(
            "primitive without POSITION",
            mutated(|d| {
                d["meshes"][0]["primitives"][0]["attributes"] = json!({"NORMAL": 0});
            }),
            "attributes[\"POSITION\"]: Missing data",
        ),
        gltf(
            "line primitive",
            mutated(|d| d["meshes"][0]["primitives"][0]["mode"] = json!(1)),
            "only triangles",
        ),
        gltf(
            "sparse index past the end",
            mutated(|d| {
                // the morph target accessor is sparse with one entry; point it at a huge count of 2
                let t = d["meshes"][0]["primitives"][0]["targets"][0]["POSITION"]
                    .as_u64()
                    .unwrap_or(0) as usize;
                d["accessors"][t]["count"] = json!(1);
            }),
            "out of range",
        ),
        gltf(
            "file with no mesh",
            serde_json::to_vec(&json!({"asset": {"version": "2.0"}})).unwrap_or_default(),
            "no mesh primitive",
        ),
        gltf(
            "POSITION naming an accessor that does not exist",
            mutated(|d| d["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99)),
            "attributes.POSITION: 99 is not an accessor index",
        ),
        gltf(
            "a Meshopt-compressed view whose stream is not Meshopt's",
            mutated(|d| {
                d["extensionsUsed"] = json!(["EXT_meshopt_compression"]);
                d["extensionsRequired"] = json!(["EXT_meshopt_compression"]);
                d["bufferViews"][0]["extensions"] = json!({"EXT_meshopt_compression": {
                    "buffer": 0, "byteOffset": 0, "byteLength": 24, "byteStride": 12,
                    "count": 2, "mode": "ATTRIBUTES",
                }});
            }),
            "is not a valid meshopt vertex stream",
        ),
        gltf(
            "a Meshopt-compressed view with a stride the extension does not allow",
            mutated(|d| {
                d["extensionsUsed"] = json!(["EXT_meshopt_compression"]);
                d["extensionsRequired"] = json!(["EXT_meshopt_compression"]);
                d["bufferViews"][0]["extensions"] = json!({"EXT_meshopt_compression": {
                    "buffer": 0, "byteLength": 24, "byteStride": 6, "count": 2, "mode": "ATTRIBUTES",
                }});
            }),
            "byteStride must be a multiple of 4",
        ),
        gltf(
            "Draco-compressed geometry whose stream is not Draco",
            mutated(|d| {
                d["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
                d["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
                let position = d["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
                    .as_u64()
                    .expect("POSITION") as usize;
                let view = d["accessors"][position]["bufferView"].clone();
                d["meshes"][0]["primitives"][0]["extensions"] = json!({"KHR_draco_mesh_compression": {
                    "bufferView": view, "attributes": {"POSITION": 0},
                }});
                if let Some(a) = d["accessors"][position].as_object_mut() {
                    a.remove("bufferView");
                }
            }),
            "the Draco stream does not decode",
        ),
        gltf(
            "a required extension movemap does not know",
            mutated(|d| {
                d["extensionsUsed"] = json!(["EXT_unheard_of"]);
                d["extensionsRequired"] = json!(["EXT_unheard_of"]);
            }),
            "requires the glTF extension EXT_unheard_of, which movemap does not support",
        ),
    ]
}

fn render(rows: &[(String, String, String)]) -> String {
    let mut out = String::from(
        "# Bad inputs and the errors they give\n\n\
         Generated by `crates/movemap-io/tests/bad_inputs.rs`, which runs every case below and \
         fails if one stops failing, loses the expected words, or if this file is stale \
         (`MOVEMAP_UPDATE_DOCS=1 cargo test -p movemap-io --test bad_inputs` rewrites it). \
         The file is called `bad.EXT` in each case. No case panics, and none allocates more \
         than the input's size can justify: declared counts are checked against the bytes \
         that are left before anything is reserved. Writers never leave a half-written file \
         (temporary file, then rename).\n\n\
         | format | input | error |\n|---|---|---|\n",
    );
    for (format, what, message) in rows {
        out.push_str(&format!(
            "| {format} | {what} | `{}` |\n",
            message.replace('|', "\\|").replace('`', "'")
        ));
    }
    out
}

#[test]
fn every_bad_input_gives_its_error() {
    let mut rows = Vec::new();
    for case in cases() {
        let ext = match case.format {
            MeshFormat::Obj => "obj",
            MeshFormat::Ply => "ply",
            MeshFormat::Gltf => "gltf",
            MeshFormat::Glb => "glb",
        };
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join(format!("bad.{ext}"));
        let result = read_mesh_bytes(&case.bytes, case.format, &path);
        let Err(error) = result else {
            panic!("{ext}: {}: read without error", case.what);
        };
        let message = error
            .to_string()
            .replace(&dir.path().display().to_string(), "");
        let message = message.trim_start_matches('/').to_string();
        assert!(
            message.contains(case.expect),
            "{ext}: {}: {message:?} lacks {:?}",
            case.what,
            case.expect
        );
        assert!(message.starts_with(&format!("bad.{ext}")), "{message}");
        rows.push((ext.to_uppercase(), case.what.to_string(), message));
    }
    // Anchor files and templates.
    let anchors = r#"{"format":"movemap-anchors","version":1,"space":"image","size_px":[512,512],"points":{"eye_l.00":[10,20],"nose.01":[256,300]}}"#;
    let anchor_cases = [
        (
            "name given twice",
            anchors.replace("\"nose.01\"", "\"eye_l.00\""),
            "is given twice",
        ),
        (
            "point outside the image",
            anchors.replace("[256,300]", "[256,900]"),
            "outside the 512×512 image",
        ),
        (
            "point with one coordinate",
            anchors.replace("[256,300]", "[256]"),
            "expected [x, y]",
        ),
        (
            "NaN written as a string",
            anchors.replace("[256,300]", "[\"NaN\",300]"),
            "invalid type",
        ),
        (
            "coordinate of 1e300 (finite, but infinite in any frame)",
            anchors
                .replace(
                    "\"space\":\"image\",\"size_px\":[512,512]",
                    "\"space\":\"model\"",
                )
                .replace("[256,300]", "[1e300,300]"),
            "points.nose.01: [1e300, 3e2] is not finite or beyond ±10⁶",
        ),
        (
            "image space without size_px",
            anchors.replace(",\"size_px\":[512,512]", ""),
            "need \"size_px\"",
        ),
        (
            "unknown space",
            anchors.replace("\"image\"", "\"world\""),
            "expected \"model\" or \"image\"",
        ),
        (
            "wrong format name",
            anchors.replace("movemap-anchors", "landmarks"),
            "expected \"movemap-anchors\"",
        ),
        (
            "file cut short",
            anchors[..40].to_string(),
            "EOF while parsing",
        ),
    ];
    for (what, text, expect) in anchor_cases {
        let error = movemap_io::anchors_json::parse_anchors(text.as_bytes(), Path::new("bad.json"))
            .expect_err(what);
        let message = error.to_string();
        assert!(
            message.contains(expect),
            "anchors: {what}: {message:?} lacks {expect:?}"
        );
        rows.push(("anchors".into(), what.to_string(), message));
    }
    let mesh = small_mesh();
    let template = |points: &str| {
        format!(
            r#"{{"format":"movemap-anchor-template","version":1,"topology":{{"vertex_count":4}},"points":{{{points}}}}}"#
        )
    };
    let template_cases = [
        (
            "template for another topology",
            template("").replace("\"vertex_count\":4", "\"vertex_count\":468"),
            "is for meshes of 468 vertices",
        ),
        (
            "template vertex that does not exist",
            template(r#""a":{"vertex":9}"#),
            "vertex 9 does not exist",
        ),
        (
            "template point of neither form",
            template(r#""lm.03":{"vertx":2}"#),
            "points.lm.03: {\"vertx\":2} is not {\"vertex\": N} nor",
        ),
        (
            "template weights not summing to 1",
            template(r#""a":{"triangle":[0,1,2],"weights":[0.5,0.5,0.5]}"#),
            "weights must sum to 1",
        ),
    ];
    for (what, text, expect) in template_cases {
        let error = movemap_io::template_json::anchors_from_template(
            &mesh,
            text.as_bytes(),
            Path::new("bad.json"),
        )
        .expect_err(what);
        let message = error.to_string();
        assert!(
            message.contains(expect),
            "template: {what}: {message:?} lacks {expect:?}"
        );
        rows.push(("template".into(), what.to_string(), message));
    }
    // Face-analysis CSV (OpenFace, Py-Feat).
    let csv_cases = [
        (
            "CSV without AU columns",
            "frame, timestamp, confidence\n1, 0, 0.9\n",
            "no AU intensity columns",
        ),
        (
            "OpenFace CSV without timestamps",
            "frame, AU12_r\n1, 2\n",
            "without a timestamp column",
        ),
        (
            "AU value that is not a number",
            "timestamp,AU12_r\n0,1\n0.04,high\n",
            "bad.csv:3: column \"AU12_r\"",
        ),
        (
            "row with too few fields",
            "timestamp,confidence,AU12_r\n0,0.9\n",
            "but column \"AU12_r\" is number 3",
        ),
        (
            "time that does not increase",
            "timestamp,AU12_r\n0.04,1\n0.04,2\n",
            "does not increase",
        ),
        (
            "header but no frames",
            "timestamp,AU12_r\n",
            "a header but no frames",
        ),
        ("empty file", "", "empty; expected a CSV header"),
    ];
    for (what, text, expect) in csv_cases {
        let error = movemap_io::au_csv::read_au_csv(text.as_bytes(), Path::new("bad.csv"), 30.0)
            .expect_err(what);
        let message = error.to_string();
        assert!(
            message.contains(expect),
            "csv: {what}: {message:?} lacks {expect:?}"
        );
        rows.push(("AU CSV".into(), what.to_string(), message));
    }
    // ARKit weights (Live Link Face CSV, CSV, JSON) and live datagrams.
    let arkit_cases: [(&str, &str, &str, &str); 9] = [
        (
            "csv",
            "no column named as an ARKit shape",
            "timestamp_ms,smile\n0,1\n",
            "bad.csv:1: no blendshape columns",
        ),
        (
            "csv",
            "one shape in two spellings",
            "time,jawOpen,JawOpen\n0,0,0\n",
            "are the same shape",
        ),
        (
            "csv",
            "weight that is not a number",
            "time,jawOpen\n0,0.5\n0.1,wide\n",
            "bad.csv:3: column \"jawOpen\": \"wide\" is not a number",
        ),
        (
            "csv",
            "time that is not a number",
            "time,jawOpen\n0,0.5\nlater,0.5\n",
            "bad.csv:3: column \"time\": \"later\" is not a time",
        ),
        (
            "csv",
            "weight far outside 0–1 and 0–100",
            "time,jawOpen\n0,0.5\n0.1,250\n",
            "bad.csv:3: \"jawOpen\" is 250, outside 0–100",
        ),
        (
            "csv",
            "Live Link timecode of three parts",
            "Timecode,BlendShapeCount,JawOpen\n00:00:01,61,0.5\n",
            "bad.csv:2: Timecode \"00:00:01\" is not HH:MM:SS:FF",
        ),
        (
            "csv",
            "Live Link frame number beyond 120 fps",
            "Timecode,BlendShapeCount,JawOpen\n00:00:00:500,61,0.5\n",
            "frame number 500 is beyond 120 fps",
        ),
        (
            "json",
            "record without blendshapes",
            "[{\"timestamp_ms\": 0}]",
            "bad.json: frames[0]: no blendshapes",
        ),
        (
            "json",
            "truncated JSON",
            "[{\"timestamp_ms\": 0, \"blendshapes\": {\"jawOpen\": 0.5}",
            "bad.json:1: not JSON",
        ),
    ];
    for (ext, what, text, expect) in arkit_cases {
        let path = format!("bad.{ext}");
        let error = movemap_io::arkit_weights::read_weights(
            text.as_bytes(),
            Path::new(&path),
            None,
            None,
            movemap_io::arkit_weights::WeightScale::Auto,
        )
        .expect_err(what);
        let message = error.to_string();
        assert!(
            message.contains(expect),
            "arkit: {what}: {message:?} lacks {expect:?}"
        );
        rows.push(("ARKit weights".into(), what.to_string(), message));
    }
    let good = movemap_io::live::live_link_datagram("iPhone", 1, &[0.5; 61]);
    let mut huge_name = good.clone();
    huge_name[1..5].copy_from_slice(&100_000i32.to_be_bytes());
    let live_cases: [(&str, Vec<u8>, &str); 4] = [
        (
            "Live Link datagram cut short",
            good[..good.len() - 3].to_vec(),
            "truncated: values",
        ),
        (
            "Live Link datagram of version 5",
            [&[5u8][..], &good[1..]].concat(),
            "packet version 5, not 6",
        ),
        (
            "Live Link device id of 100,000 bytes",
            huge_name,
            "device id length 100000",
        ),
        (
            "Live Link datagram with 62 values",
            movemap_io::live::live_link_datagram("x", 0, &[0.0; 62]),
            "62 values (at most 61)",
        ),
    ];
    for (what, datagram, expect) in live_cases {
        let error = movemap_io::live::parse_live_link(&datagram).expect_err(what);
        let message = error.to_string();
        assert!(
            message.contains(expect),
            "live: {what}: {message:?} lacks {expect:?}"
        );
        rows.push((
            "live datagram (dropped, counted)".into(),
            what.to_string(),
            message,
        ));
    }
    let osc_cases: [(&str, Vec<u8>, &str); 2] = [
        (
            "OSC message without type tags",
            b"/VMC/Ext/Blend/Apply\0\0\0\0".to_vec(),
            "truncated: type tags",
        ),
        (
            "OSC bundle element longer than the bundle",
            [&b"#bundle\0"[..], &[0; 8], &64i32.to_be_bytes()].concat(),
            "truncated: bundle element",
        ),
    ];
    for (what, datagram, expect) in osc_cases {
        let error = movemap_io::live::parse_osc(&datagram, &mut |_, _| {}).expect_err(what);
        let message = error.to_string();
        assert!(
            message.contains(expect),
            "osc: {what}: {message:?} lacks {expect:?}"
        );
        rows.push((
            "live datagram (dropped, counted)".into(),
            what.to_string(),
            message,
        ));
    }
    // Writers refuse what their format cannot hold.
    let empty = Mesh::new(Default::default()).expect("empty mesh is valid");
    let dir = tempfile::tempdir().expect("tempdir");
    let target = dir.path().join("bad.glb");
    let error = movemap_io::write_mesh(&target, &empty, &Default::default()).expect_err("no faces");
    assert!(error.to_string().contains("no faces"), "{error}");
    assert_eq!(
        std::fs::read_dir(dir.path()).expect("list").count(),
        0,
        "nothing written"
    );
    rows.push((
        "GLB (write)".into(),
        "mesh without faces".into(),
        error
            .to_string()
            .replace(&format!("{}/", dir.path().display()), ""),
    ));
    let table = render(&rows);
    let doc = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/bad-inputs.md");
    if std::env::var_os("MOVEMAP_UPDATE_DOCS").is_some() {
        std::fs::write(&doc, &table).expect("write docs");
    }
    let committed = std::fs::read_to_string(&doc).unwrap_or_default();
    assert!(
        committed == table,
        "docs/bad-inputs.md is stale; run MOVEMAP_UPDATE_DOCS=1 cargo test -p movemap-io --test bad_inputs"
    );
}
