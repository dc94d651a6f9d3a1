//! Flags and files around the readers that must be refused before any work,
//! with the message each gives, written to docs/bad-inputs-cli.md
//! (`MOVEMAP_UPDATE_DOCS=1` rewrites it; the test fails when it is stale or a
//! case stops failing or loses its words). Each case runs in a fresh folder
//! with relative names, so the messages are the same on every machine.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use movemap_core::glam::Vec3;
use movemap_core::{LengthUnit, MapFrame, MovementMaps};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Flat maps of one channel over a 2×2 cm square, 64² px.
fn flat_maps() -> MovementMaps {
    let frame = MapFrame {
        size_px: [64, 64],
        pixel_from_model: [[16.0, 0.0, 32.0], [0.0, -16.0, 32.0]],
        unit: LengthUnit::Centimetre,
    };
    MovementMaps::uniform(frame, "up", Vec3::new(0.0, 0.1, 0.0))
}

fn grid_obj() -> String {
    let mut obj = String::from("# movemap: unit=cm\n");
    let n = 9;
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (-1.0 + 0.25 * i as f32, -1.0 + 0.25 * j as f32);
            writeln!(obj, "v {x} {y} 0").ok();
        }
    }
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = j * n + i + 1;
            writeln!(obj, "f {a} {} {} {}", a + 1, a + n + 1, a + n).ok();
        }
    }
    obj
}

fn anchors_json(mirror: bool) -> String {
    let points = [
        ("eye_l.00", [0.5, 0.4]),
        ("eye_r.00", [-0.5, 0.4]),
        ("nose.00", [0.0, 0.0]),
        ("lips.00", [0.4, -0.5]),
        ("lips.02", [-0.4, -0.5]),
        ("face.00", [0.0, -0.9]),
        ("face.04", [0.9, 0.0]),
        ("face.08", [-0.9, 0.1]),
    ];
    let body: Vec<String> = points
        .iter()
        .map(|(n, [x, y])| {
            let x = if mirror { -x } else { *x };
            format!("\"{n}\":[{x},{y}]")
        })
        .collect();
    format!(
        "{{\"format\":\"movemap-anchors\",\"version\":1,\"space\":\"model\",\"unit\":\"cm\",\"points\":{{{}}}}}",
        body.join(",")
    )
}

struct Case {
    what: &'static str,
    args: Vec<&'static str>,
    expect: &'static str,
}

#[test]
fn bad_flags_and_files_are_refused_before_any_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let write = |name: &str, text: &str| std::fs::write(d.join(name), text).expect("write");
    movemap_io::maps_exr::write_maps_exr(&d.join("maps.exr"), &flat_maps(), serde_json::json!({}))
        .expect("maps");
    movemap_io::maps_exr::write_maps_exr(
        &d.join("warped.exr"),
        &flat_maps(),
        serde_json::json!({"kind": "warped"}),
    )
    .expect("warped");
    write("grid.obj", &grid_obj());
    let grid = movemap_io::read_mesh(&d.join("grid.obj")).expect("grid");
    movemap_io::write_mesh(&d.join("grid.glb"), &grid, &Default::default()).expect("grid.glb");
    write(
        "nounit.obj",
        grid_obj().trim_start_matches("# movemap: unit=cm\n"),
    );
    write("anchors.json", &anchors_json(false));
    write("mirrored.json", &anchors_json(true));
    write(
        "huge.json",
        "{\"version\":1,\"pixel_from_model\":[[1,0,0],[0,-1,100]],\"unit\":\"cm\",\"size_px\":[100000,100000]}",
    );
    write("mapping.json", "{\"AU12\": {\"up\": 1e300}}");
    // A mesh of the MediaPipe face's 468 vertices, all on one line.
    let mut line = String::from("# movemap: unit=cm\n");
    for i in 0..468 {
        writeln!(line, "v {} 0 0", i as f32 * 0.01).ok();
    }
    for i in 1..=466 {
        writeln!(line, "f {i} {} {}", i + 1, i + 2).ok();
    }
    write("line468.obj", &line);
    std::fs::copy(
        repo_root().join("assets/mediapipe/canonical_face_model.obj"),
        d.join("face468.obj"),
    )
    .expect("face");
    std::fs::copy(
        repo_root().join("assets/mediapipe/landmarks68.template.json"),
        d.join("mediapipe.template.json"),
    )
    .expect("template");
    write(
        "au.csv",
        "frame, timestamp, confidence, success, AU12_r\n1, 0.0, 0.98, 1, 1.0\n2, 0.033, 0.98, 1, 2.0\n",
    );
    write("noshapes.csv", "timestamp_ms,smile\n0,1\n");
    write(
        "timecode.csv",
        "Timecode,BlendShapeCount,JawOpen\n00:00:00:01,61,0.5\n00:00:01,61,0.5\n",
    );
    write("scale.csv", "time,jawOpen\n0,0.5\n0.1,250\n");
    let rig = [
        "rig",
        "--maps",
        "maps.exr",
        "--reference-anchors",
        "anchors.json",
        "--target",
        "grid.obj",
    ];
    let with = |base: &[&'static str], more: &[&'static str]| -> Vec<&'static str> {
        base.iter().chain(more).copied().collect()
    };
    let cases = vec![
        Case {
            what: "`build-maps --size 100000`",
            args: vec!["build-maps", "-o", "m.exr", "--size", "100000"],
            expect: "out of range (16 to 8192 px a side)",
        },
        Case {
            what: "`build-maps --size 8192` (86 channels: more than the machine's memory)",
            args: vec!["build-maps", "-o", "m.exr", "--size", "8192"],
            expect: "at most --size",
        },
        Case {
            what: "`build-maps --margin NaN`",
            args: vec!["build-maps", "-o", "m.exr", "--margin", "NaN"],
            expect: "is not finite",
        },
        Case {
            what: "`render` in a frame of 100000² px",
            args: vec![
                "render",
                "--mesh",
                "grid.obj",
                "--frame",
                "huge.json",
                "-o",
                "f.png",
            ],
            expect: "size_px: size 100000 px is out of range",
        },
        Case {
            what: "`pose --size 0`",
            args: vec![
                "pose",
                "--rig",
                "r.glb",
                "--emotion",
                "anger",
                "--size",
                "0",
                "-o",
                "p.png",
            ],
            expect: "out of range",
        },
        Case {
            what: "`pose --intensity NaN`",
            args: vec![
                "pose",
                "--rig",
                "r.glb",
                "--emotion",
                "anger",
                "--intensity",
                "NaN",
                "-o",
                "p.obj",
            ],
            expect: "is not finite",
        },
        Case {
            what: "`pose --intensity 1e30`",
            args: vec![
                "pose",
                "--rig",
                "r.glb",
                "--emotion",
                "anger",
                "--intensity",
                "1e30",
                "-o",
                "p.obj",
            ],
            expect: "out of range (-10 to 10)",
        },
        Case {
            what: "`pose --weights AU12=inf`",
            args: vec![
                "pose",
                "--rig",
                "r.glb",
                "--weights",
                "AU12=inf",
                "-o",
                "p.obj",
            ],
            expect: "is not finite",
        },
        Case {
            what: "`align --smoothing NaN`",
            args: vec![
                "align",
                "--maps",
                "maps.exr",
                "--reference-anchors",
                "anchors.json",
                "--target-anchors",
                "anchors.json",
                "--target-frame",
                "huge.json",
                "-o",
                "w.exr",
                "--smoothing",
                "NaN",
            ],
            expect: "is not finite",
        },
        Case {
            what: "`anchors detect` on a mesh that is not a face",
            args: vec![
                "anchors",
                "detect",
                "--mesh",
                "grid.obj",
                "-o",
                "found.json",
            ],
            expect: "no face found on its renders",
        },
        Case {
            what: "`rig` without `--target-anchors` on a mesh that is not a face",
            args: with(&rig, &["-o", "plate.glb"]),
            expect: "no face found on its renders",
        },
        Case {
            what: "`rig --target-anchors` without `--reference-anchors`",
            args: vec![
                "rig",
                "--maps",
                "maps.exr",
                "--target",
                "grid.obj",
                "--target-anchors",
                "anchors.json",
                "-o",
                "r.glb",
            ],
            expect: "--target-anchors needs --reference-anchors",
        },
        Case {
            what: "`anchors detect` given both a mesh and a photo",
            args: vec![
                "anchors",
                "detect",
                "--mesh",
                "grid.obj",
                "--image",
                "grid.obj",
                "-o",
                "found.json",
            ],
            expect: "cannot be used with",
        },
        Case {
            what: "`rig -o head.vrm` (a head is not a humanoid)",
            args: with(
                &rig,
                &["--target-anchors", "anchors.json", "-o", "head.vrm"],
            ),
            expect: "a VRM needs a humanoid skeleton",
        },
        Case {
            what: "`rig -o x.vrm` from a GLB that is not a VRM",
            args: vec![
                "rig",
                "--maps",
                "maps.exr",
                "--reference-anchors",
                "anchors.json",
                "--target",
                "grid.glb",
                "--target-anchors",
                "anchors.json",
                "-o",
                "x.vrm",
            ],
            expect: "is not a VRM",
        },
        Case {
            what: "`rig --part` on a mesh that is not a glTF character",
            args: with(
                &rig,
                &[
                    "--target-anchors",
                    "anchors.json",
                    "-o",
                    "r.glb",
                    "--part",
                    "Eyes=eye",
                ],
            ),
            expect: "--part names parts of a glTF/VRM character",
        },
        Case {
            what: "`rig --part` with a role that does not exist",
            args: with(
                &rig,
                &[
                    "--target-anchors",
                    "anchors.json",
                    "-o",
                    "r.glb",
                    "--part",
                    "Eyes=wink",
                ],
            ),
            expect: "is not a role",
        },
        Case {
            what: "`rig --names arkit` on maps with no ARKit shape",
            args: with(
                &rig,
                &[
                    "--target-anchors",
                    "anchors.json",
                    "-o",
                    "r.glb",
                    "--names",
                    "arkit",
                ],
            ),
            expect: "makes what --names arkit asks for",
        },
        Case {
            what: "`rig --fade-px inf`",
            args: with(
                &rig,
                &[
                    "--target-anchors",
                    "anchors.json",
                    "-o",
                    "r.glb",
                    "--fade-px",
                    "inf",
                ],
            ),
            expect: "is not finite",
        },
        Case {
            what: "`animate --smooth 100001`",
            args: vec![
                "animate",
                "--rig",
                "r.glb",
                "--openface",
                "au.csv",
                "-o",
                "a.glb",
                "--smooth",
                "100001",
            ],
            expect: "100001 is not in 1..=1001",
        },
        Case {
            what: "`animate --fps 0`",
            args: vec![
                "animate",
                "--rig",
                "r.glb",
                "--openface",
                "au.csv",
                "-o",
                "a.glb",
                "--fps",
                "0",
            ],
            expect: "must be above 0",
        },
        Case {
            what: "`rig --maps` given maps warped by `align`",
            args: vec![
                "rig",
                "--maps",
                "warped.exr",
                "--reference-anchors",
                "anchors.json",
                "--target",
                "grid.obj",
                "--target-anchors",
                "anchors.json",
                "-o",
                "r.glb",
            ],
            expect: "warped onto a target",
        },
        Case {
            what: "`rig` with the target's anchors mirrored (left and right swapped)",
            args: with(&rig, &["--target-anchors", "mirrored.json", "-o", "r.glb"]),
            expect: "folds or mirrors",
        },
    ];
    // `animate --mapping` with a weight beyond f32 needs a rig: the good one of this folder.
    let out = Command::new(env!("CARGO_BIN_EXE_movemap"))
        .args(with(
            &rig,
            &["--target-anchors", "anchors.json", "-o", "r.glb"],
        ))
        .current_dir(d)
        .output()
        .expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cases: Vec<Case> = cases
        .into_iter()
        .chain([
            Case {
                what: "`animate --mapping` with a weight of 1e300",
                args: vec![
                    "animate",
                    "--rig",
                    "r.glb",
                    "--openface",
                    "au.csv",
                    "-o",
                    "a.glb",
                    "--mapping",
                    "mapping.json",
                ],
                expect: "mapping.json: AU12.up: weight inf is not finite or beyond ±10",
            },
            Case {
                what: "`animate --arkit` with no column named as an ARKit shape",
                args: vec![
                    "animate", "--rig", "r.glb", "--arkit", "noshapes.csv", "-o", "a.glb",
                ],
                expect: "noshapes.csv:1: no blendshape columns",
            },
            Case {
                what: "`animate --arkit` a Live Link CSV with a timecode of three parts",
                args: vec![
                    "animate", "--rig", "r.glb", "--arkit", "timecode.csv", "-o", "a.glb",
                ],
                expect: "timecode.csv:3: Timecode \"00:00:01\" is not HH:MM:SS:FF",
            },
            Case {
                what: "`animate --arkit` with a weight of 250",
                args: vec![
                    "animate", "--rig", "r.glb", "--arkit", "scale.csv", "-o", "a.glb",
                ],
                expect: "scale.csv:3: \"jawOpen\" is 250, outside 0–100",
            },
            Case {
                what: "`animate --arkit --format json` of a CSV",
                args: vec![
                    "animate", "--rig", "r.glb", "--arkit", "scale.csv", "--format", "json", "-o",
                    "a.glb",
                ],
                expect: "scale.csv:1: not JSON",
            },
            Case {
                what: "`pose -o` the rig it reads",
                args: vec![
                    "pose",
                    "--rig",
                    "r.glb",
                    "--emotion",
                    "anger",
                    "-o",
                    "./r.glb",
                ],
                expect: "is also an input",
            },
            Case {
                what: "`rig --vectors units` on a target whose file records no unit",
                args: vec![
                    "rig",
                    "--maps",
                    "maps.exr",
                    "--reference-anchors",
                    "anchors.json",
                    "--target",
                    "nounit.obj",
                    "--target-anchors",
                    "anchors.json",
                    "-o",
                    "r3.glb",
                    "--vectors",
                    "units",
                ],
                expect: "needs the target's unit",
            },
            Case {
                what: "`build-maps -o maps.png` (OpenEXR data under another name)",
                args: vec!["build-maps", "-o", "maps.png"],
                expect: "is written as .exr",
            },
            Case {
                what: "`convert` a file onto itself",
                args: vec!["convert", "grid.obj", "grid.obj"],
                expect: "is also an input",
            },
            Case {
                what: "`rig --report /dev/null` (a device)",
                args: with(
                    &rig,
                    &[
                        "--target-anchors",
                        "anchors.json",
                        "-o",
                        "r2.glb",
                        "--report",
                        "/dev/null",
                    ],
                ),
                expect: "is not a regular file",
            },
            Case {
                what: "`anchors place` on a mesh of the template's topology with no frontal area (all on one line)",
                args: vec![
                    "anchors",
                    "place",
                    "--mesh",
                    "line468.obj",
                    "--landmarks",
                    "mediapipe.template.json",
                    "-o",
                    "placed.json",
                ],
                expect: "line468.obj: faces: 466 triangles with no area in the frontal view",
            },
            Case {
                what: "`anchors place --face-groups face` on a mesh without groups (a PLY, say)",
                args: vec![
                    "anchors",
                    "place",
                    "--mesh",
                    "face468.obj",
                    "--landmarks",
                    "mediapipe.template.json",
                    "--face-groups",
                    "face",
                    "-o",
                    "placed.json",
                ],
                expect: "face468.obj: groups: group \"face\" is not in the neutral mesh (it has: none",
            },
        ])
        .collect();
    let mut doc = String::from(
        "# Bad flags and files around the readers\n\n\
         Generated by `crates/movemap-cli/tests/bad_flags.rs`, which runs every case in a fresh \
         folder and fails if one stops failing, loses the expected words, or if this file is stale \
         (`MOVEMAP_UPDATE_DOCS=1 cargo test -p movemap --test bad_flags` rewrites it). Every case \
         exits with status 1 or 2 (2: refused by the argument parser) and writes nothing. The \
         readers' own errors are in [bad-inputs.md](bad-inputs.md).\n\n\
         | input | error (first line) |\n|---|---|\n",
    );
    for case in &cases {
        let before: Vec<PathBuf> = std::fs::read_dir(d)
            .expect("list")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        let out = Command::new(env!("CARGO_BIN_EXE_movemap"))
            .args(&case.args)
            .current_dir(d)
            .output()
            .expect("run");
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(
            matches!(out.status.code(), Some(1 | 2)),
            "{}: exit {:?}\n{stderr}",
            case.what,
            out.status.code()
        );
        assert!(stderr.contains(case.expect), "{}: {stderr}", case.what);
        let after: Vec<PathBuf> = std::fs::read_dir(d)
            .expect("list")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        assert_eq!(before.len(), after.len(), "{}: wrote a file", case.what);
        let mut line = stderr
            .lines()
            .find(|l| l.contains(case.expect))
            .unwrap_or_default()
            .trim()
            .replace('|', "\\|");
        // What this machine has varies: the table shows the message's form.
        if let Some(at) = line.find("this machine has") {
            line.truncate(at);
            line.push_str("this machine has … GB available: at most --size … fits");
        }
        if line.contains('`') {
            writeln!(doc, "| {} | `` {line} `` |", case.what).ok();
        } else {
            writeln!(doc, "| {} | `{line}` |", case.what).ok();
        }
    }
    let path = repo_root().join("docs/bad-inputs-cli.md");
    if std::env::var("MOVEMAP_UPDATE_DOCS").is_ok_and(|v| v == "1") {
        std::fs::write(&path, &doc).expect("write doc");
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert_eq!(
        committed, doc,
        "docs/bad-inputs-cli.md is stale: run with MOVEMAP_UPDATE_DOCS=1"
    );
}
