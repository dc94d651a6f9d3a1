//! The `movemap` binary end to end: exit codes, messages, outputs.

use movemap_core::glam::Vec3;
use movemap_core::LengthUnit;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

#[path = "support/run.rs"]
mod run;
use run::{movemap, repo_root, small_maps, text};
#[path = "../../movemap-io/tests/support/glb.rs"]
mod glb;
use glb::edit_glb_json;

#[test]
fn info_on_the_bundled_reference() {
    let out = movemap(&["info", "assets/ict/reference.glb"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    for needle in [
        "vertices:    14388",
        "unit:        cm",
        "morph targets: 57",
        "jawOpen",
    ] {
        assert!(stdout.contains(needle), "{needle} missing in\n{stdout}");
    }
    let out = movemap(&["info", "--json", "assets/ict/reference.glb"]);
    let value: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(value["vertices"], 14388);
    assert_eq!(value["morph_targets"].as_array().map(Vec::len), Some(57));
}

#[test]
fn bad_input_exits_non_zero_with_the_file_and_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").expect("write");
    let out = movemap(&["info", bad.to_str().expect("utf8")]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("bad.obj:4: vertex index 9 is out of range"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// A GLB movemap wrote, read back: in metres (glTF's unit), then converted
/// into `unit` to be compared with the input it was made from.
fn read_glb_in(path: &Path, unit: movemap_core::LengthUnit) -> movemap_core::Mesh {
    let mut mesh = movemap_io::read_mesh(path).expect("a GLB movemap wrote");
    assert_eq!(
        mesh.unit(),
        movemap_core::LengthUnit::Metre,
        "{} is not in metres",
        path.display()
    );
    assert!(mesh.convert_unit(unit));
    mesh
}

/// Whether `a` and `b` agree to within f32 rounding of a unit change.
fn same_positions(a: &[Vec3], b: &[Vec3]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| (*p - *q).length() <= 1e-6 * q.length().max(1.0))
}

#[test]
fn convert_round_trip_and_nothing_written_on_failure() {
    let dir = tempfile::tempdir().expect("tempdir");
    let glb = dir.path().join("ref.glb");
    let obj = dir.path().join("ref.obj");
    let glb_s = glb.to_str().expect("utf8");
    let out = movemap(&["convert", "assets/ict/reference.glb", glb_s]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = movemap(&["convert", glb_s, obj.to_str().expect("utf8")]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let head = std::fs::read_to_string(&obj).expect("obj written");
    // Through a GLB, the mesh is in metres: life size, as glTF says.
    assert!(head.contains("# movemap: unit=m\n"), "{}", &head[..200]);
    let reference =
        movemap_io::read_mesh(&repo_root().join("assets/ict/reference.glb")).expect("reference");
    let mut back = movemap_io::read_mesh(&obj).expect("obj");
    assert!(back.convert_unit(reference.unit()));
    assert!(same_positions(back.positions(), reference.positions()));
    // An empty mesh cannot become a GLB: error, and no file left behind.
    let empty = dir.path().join("empty.obj");
    std::fs::write(&empty, "# nothing\n").expect("write");
    let target = dir.path().join("empty.glb");
    let out = movemap(&[
        "convert",
        empty.to_str().expect("utf8"),
        target.to_str().expect("utf8"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("no faces"),
        "{}",
        text(&out.stderr)
    );
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .expect("list")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("empty.glb") || n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn unknown_extension_is_an_error() {
    let out = movemap(&["info", "Cargo.toml"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("unknown mesh format"));
}

/// A flat 5×5 grid in the xy plane as OBJ text, with positions moved by `f`.
fn grid_obj(f: impl Fn(f32, f32) -> [f32; 3]) -> String {
    let mut text = String::from("# movemap: unit=cm\n");
    for j in 0..5 {
        for i in 0..5 {
            let (x, y) = (i as f32 - 2.0, j as f32 - 2.0);
            let [dx, dy, dz] = f(x, y);
            text.push_str(&format!("v {} {} {}\n", x + dx, y + dy, dz));
        }
    }
    for j in 0..4 {
        for i in 0..4 {
            let v = j * 5 + i + 1;
            text.push_str(&format!("f {} {} {} {}\n", v, v + 1, v + 6, v + 5));
        }
    }
    text
}

#[test]
fn build_maps_from_a_folder_of_expressions() {
    let dir = tempfile::tempdir().expect("tempdir");
    let shapes = dir.path().join("shapes");
    std::fs::create_dir(&shapes).expect("mkdir");
    let neutral = dir.path().join("neutral.obj");
    std::fs::write(&neutral, grid_obj(|_, _| [0.0; 3])).expect("write");
    std::fs::write(
        shapes.join("lift.obj"),
        grid_obj(|x, _| [0.0, 0.0, 0.1 * x]),
    )
    .expect("write");
    std::fs::write(
        shapes.join("shift.obj"),
        grid_obj(|_, y| [0.05 * y, 0.0, 0.0]),
    )
    .expect("write");
    let out = dir.path().join("maps.exr");
    let previews = dir.path().join("previews");
    let result = movemap(&[
        "build-maps",
        "--neutral",
        neutral.to_str().expect("utf8"),
        shapes.to_str().expect("utf8"),
        "--channels",
        "shapes",
        "--size",
        "64",
        "-o",
        out.to_str().expect("utf8"),
        "--preview",
        previews.to_str().expect("utf8"),
    ]);
    assert!(result.status.success(), "{}", text(&result.stderr));
    let (maps, header) = movemap_io::maps_exr::read_maps_exr(&out).expect("maps");
    assert_eq!(header.channels, ["lift", "shift"]);
    assert_eq!(header.unit, "cm");
    // The centre of the map is model (0, 0): no lift there; at model x = 1, a lift of 0.1.
    let at = |model_x: f32, model_y: f32| {
        maps.frame
            .pixel_from_model_point(movemap_core::glam::Vec2::new(model_x, model_y))
    };
    // Within half precision's 2⁻¹¹ of the value (the file's displacements).
    let lift = maps.sample(0, at(1.0, 0.5)).expect("covered");
    assert!((lift.z - 0.1).abs() < 0.1 * 2f32.powi(-11) + 1e-6, "{lift}");
    let shift = maps.sample(1, at(-1.0, 1.5)).expect("covered");
    assert!(
        (shift.x - 0.075).abs() < 0.075 * 2f32.powi(-11) + 1e-6,
        "{shift}"
    );
    for file in [
        "lift.png",
        "lift.bmp",
        "shift.png",
        "previews.json",
        "contact_sheet.png",
    ] {
        assert!(previews.join(file).exists(), "{file}");
    }
}

#[test]
fn build_maps_refuses_bad_input_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let neutral = dir.path().join("neutral.obj");
    std::fs::write(&neutral, grid_obj(|_, _| [0.0; 3])).expect("write");
    let odd = dir.path().join("odd.obj");
    std::fs::write(&odd, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").expect("write");
    let out = dir.path().join("maps.exr");
    let out_s = out.to_str().expect("utf8");
    let neutral_s = neutral.to_str().expect("utf8");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "build-maps",
                "--neutral",
                neutral_s,
                odd.to_str().expect("utf8"),
                "-o",
                out_s,
            ],
            "odd.obj: vertices: 3 vertices, but the neutral",
        ),
        (
            vec!["build-maps", "--neutral", neutral_s, "-o", out_s],
            "no expression meshes",
        ),
        (
            vec![
                "build-maps",
                "assets/ict/reference.glb",
                "--groups",
                "face,ears",
                "-o",
                out_s,
            ],
            "group \"ears\" is not in the neutral mesh",
        ),
        (
            vec!["build-maps", "--scan", "jawOpen=x.obj", "-o", out_s],
            "--scan needs --neutral-scan",
        ),
        (
            vec![
                "build-maps",
                "--normalise",
                "features",
                "--neutral",
                neutral_s,
                neutral_s,
                "-o",
                out_s,
            ],
            "no expression meshes",
        ),
        (
            vec!["build-maps", "--size", "4", "-o", out_s],
            "out of range",
        ),
    ];
    for (args, needle) in cases {
        let result = movemap(&args);
        let stderr = text(&result.stderr);
        // A flag's value out of range is refused by the argument parser (2).
        let code = if needle == "out of range" { 2 } else { 1 };
        assert_eq!(result.status.code(), Some(code), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!out.exists(), "{args:?} wrote {out_s}");
    }
}

#[test]
fn build_maps_on_the_bundled_reference() {
    let dir = tempfile::tempdir().expect("tempdir");
    // As in the README: output folders that do not exist yet are made.
    let out = dir.path().join("out/maps.exr");
    let previews = dir.path().join("out/previews");
    let result = movemap(&[
        "build-maps",
        "--size",
        "128",
        "-o",
        out.to_str().expect("utf8"),
        "--preview",
        previews.to_str().expect("utf8"),
    ]);
    assert!(result.status.success(), "{}", text(&result.stderr));
    assert!(text(&result.stderr).contains("wrote"));
    let (maps, header) = movemap_io::maps_exr::read_maps_exr(&out).expect("maps");
    assert_eq!(maps.channels.len(), 57 + 29);
    assert!(header.channels.contains(&"AU12".to_string()));
    assert_eq!(header.source["normalisation"]["mode"], "none");
    assert!(previews.join("contact_sheet.png").exists());
}

#[test]
fn render_templates_and_align_onto_mediapipe() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    let steps: Vec<Vec<String>> = vec![
        vec![
            "build-maps".into(),
            "--channels".into(),
            "shapes".into(),
            "--size".into(),
            "256".into(),
            "-o".into(),
            p("maps.exr"),
        ],
        vec![
            "render".into(),
            "--mesh".into(),
            "assets/ict/reference.glb".into(),
            "--frame".into(),
            p("maps.exr"),
            "-o".into(),
            p("ref.png"),
        ],
        vec![
            "render".into(),
            "--mesh".into(),
            "assets/mediapipe/canonical_face_model.obj".into(),
            "--unit".into(),
            "cm".into(),
            "--size".into(),
            "256".into(),
            "-o".into(),
            p("mp.png"),
        ],
        vec![
            "anchors".into(),
            "from-template".into(),
            "--mesh".into(),
            "assets/ict/reference.glb".into(),
            "--template".into(),
            "assets/ict/landmarks68.template.json".into(),
            "-o".into(),
            p("ict.json"),
        ],
        vec![
            "anchors".into(),
            "from-template".into(),
            "--mesh".into(),
            "assets/mediapipe/canonical_face_model.obj".into(),
            "--unit".into(),
            "cm".into(),
            "--template".into(),
            "assets/mediapipe/landmarks68.template.json".into(),
            "-o".into(),
            p("mp.json"),
        ],
        vec![
            "align".into(),
            "--maps".into(),
            p("maps.exr"),
            "--reference-anchors".into(),
            p("ict.json"),
            "--target-anchors".into(),
            p("mp.json"),
            "--target-frame".into(),
            p("mp.png.json"),
            "-o".into(),
            p("warped.exr"),
            "--reference-image".into(),
            p("ref.png"),
            "--target-image".into(),
            p("mp.png"),
            "--blend-check".into(),
            p("blend.png"),
        ],
    ];
    for step in &steps {
        let args: Vec<&str> = step.iter().map(String::as_str).collect();
        let out = movemap(&args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
    }
    let (warped, header) =
        movemap_io::maps_exr::read_maps_exr(Path::new(&p("warped.exr"))).expect("warped");
    let target_frame =
        movemap_io::frame_json::read_frame(Path::new(&p("mp.png.json"))).expect("frame");
    assert_eq!(warped.frame, target_frame);
    assert_eq!(
        header.source["anchors_used"].as_array().map(Vec::len),
        Some(68)
    );
    assert!(
        header.source["max_anchor_residual_px"]
            .as_f64()
            .expect("residual")
            < 1e-6
    );
    let blend = image::open(p("blend.png")).expect("blend").to_rgb8();
    assert_eq!(blend.dimensions(), (256, 256));
    // jawOpen at the chin: the reference moves its chin down ~3 cm; the target's
    // chin (landmark 8) must move down by a similar amount (faces of similar size, both cm).
    let (reference, _) =
        movemap_io::maps_exr::read_maps_exr(Path::new(&p("maps.exr"))).expect("maps");
    let anchors =
        |f: &str| movemap_io::anchors_json::read_anchors(Path::new(&p(f))).expect("anchors");
    let chin_ref = reference
        .frame
        .pixel_from_model_point(anchors("ict.json").points["lm.08"].as_vec2());
    let chin_mp = target_frame.pixel_from_model_point(anchors("mp.json").points["lm.08"].as_vec2());
    let jaw = reference
        .channels
        .iter()
        .position(|c| c.name == "jawOpen")
        .expect("jawOpen");
    let d_ref = reference.sample(jaw, chin_ref).expect("chin covered");
    let d_mp = warped.sample(jaw, chin_mp).expect("chin covered");
    assert!(d_ref.y < -1.0, "{d_ref}");
    // (Measured 1.39× since MediaPipe's landmark 8 is its chin, vertex 152:
    // the canonical face is 12 % longer from the bridge to the chin, and
    // align's vectors follow the warp's local stretch there.)
    assert!(
        d_mp.y < 0.0 && (d_mp.y / d_ref.y - 1.0).abs() < 0.45,
        "reference {d_ref}, target {d_mp}"
    );
    // Too few shared anchors: a clear error.
    std::fs::write(
        p("few.json"),
        r#"{"format":"movemap-anchors","version":1,"space":"model","unit":"cm","points":{"lm.00":[1,2],"lm.01":[3,1]}}"#,
    )
    .expect("write");
    let out = movemap(&[
        "align",
        "--maps",
        &p("maps.exr"),
        "--reference-anchors",
        &p("ict.json"),
        "--target-anchors",
        &p("few.json"),
        "--target-frame",
        &p("mp.png.json"),
        "-o",
        &p("never.exr"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("only 2 anchor names are shared"),
        "{}",
        text(&out.stderr)
    );
    assert!(!Path::new(&p("never.exr")).exists());
}

#[test]
fn placed_anchors_follow_the_standard_names_and_match_the_committed_files() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases = [
        (
            vec![
                "--mesh",
                "assets/ict/reference.glb",
                "--landmarks",
                "assets/ict/landmarks68.template.json",
                "--face-groups",
                "face",
                "--neck-groups",
                "head_neck",
            ],
            "assets/ict/anchors.json",
            110,
        ),
        (
            vec![
                "--mesh",
                "assets/mediapipe/canonical_face_model.obj",
                "--unit",
                "cm",
                "--landmarks",
                "assets/mediapipe/landmarks68.template.json",
            ],
            "assets/mediapipe/anchors.json",
            100,
        ),
        (
            vec![
                "--mesh",
                "assets/makehuman/head.obj",
                "--landmarks",
                "assets/makehuman/landmarks68.template.json",
                "--face-groups",
                "face",
                "--neck-groups",
                "head_neck",
            ],
            "assets/makehuman/anchors.json",
            110,
        ),
    ];
    let standard = movemap_core::align::anchors::standard_anchor_names();
    for (args, committed, count) in cases {
        let out = dir.path().join("a.json");
        let mut full = vec!["anchors", "place"];
        full.extend(args);
        full.extend(["-o", out.to_str().expect("utf8")]);
        let result = movemap(&full);
        assert!(result.status.success(), "{}", text(&result.stderr));
        let placed = movemap_io::anchors_json::read_anchors(&out).expect("placed");
        assert_eq!(placed.points.len(), count);
        assert!(
            placed.points.keys().all(|n| standard.contains(n)),
            "only standard names"
        );
        let shipped = movemap_io::anchors_json::read_anchors(&repo_root().join(committed))
            .expect("committed");
        for (name, p) in &placed.points {
            let q = shipped.points[name];
            assert!(
                (*p - q).length() < 1e-9,
                "{committed}: {name} moved ({p} vs {q}); regenerate with `movemap anchors place`"
            );
        }
    }
}

#[test]
fn align_onto_makehuman_with_placed_anchors_carries_units() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    let steps: Vec<Vec<String>> = vec![
        vec![
            "build-maps".into(),
            "--channels".into(),
            "shapes".into(),
            "--size".into(),
            "256".into(),
            "-o".into(),
            p("maps.exr"),
        ],
        vec![
            "render".into(),
            "--mesh".into(),
            "assets/makehuman/head.obj".into(),
            "--size".into(),
            "256".into(),
            "-o".into(),
            p("mh.png"),
        ],
        vec![
            "align".into(),
            "--maps".into(),
            p("maps.exr"),
            "--reference-anchors".into(),
            "assets/ict/anchors.json".into(),
            "--target-anchors".into(),
            "assets/makehuman/anchors.json".into(),
            "--target-frame".into(),
            p("mh.png.json"),
            "-o".into(),
            p("warped.exr"),
        ],
    ];
    for step in &steps {
        let args: Vec<&str> = step.iter().map(String::as_str).collect();
        let out = movemap(&args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
    }
    let (reference, _) =
        movemap_io::maps_exr::read_maps_exr(Path::new(&p("maps.exr"))).expect("maps");
    let (warped, header) =
        movemap_io::maps_exr::read_maps_exr(Path::new(&p("warped.exr"))).expect("warped");
    assert_eq!(warped.frame.unit, movemap_core::LengthUnit::Decimetre);
    assert_eq!(
        header.source["anchors_used"].as_array().map(Vec::len),
        Some(110)
    );
    let read =
        |f: &str| movemap_io::anchors_json::read_anchors(&repo_root().join(f)).expect("anchors");
    let chin_ref = reference
        .frame
        .pixel_from_model_point(read("assets/ict/anchors.json").points["face.01"].as_vec2());
    let chin_mh = warped
        .frame
        .pixel_from_model_point(read("assets/makehuman/anchors.json").points["face.01"].as_vec2());
    let jaw = reference
        .channels
        .iter()
        .position(|c| c.name == "jawOpen")
        .expect("jawOpen");
    // Sample just above the chin point (inside both faces).
    let up = movemap_core::glam::Vec2::new(0.0, -3.0);
    let d_ref = reference.sample(jaw, chin_ref + up).expect("chin covered");
    let d_mh = warped.sample(jaw, chin_mh + up).expect("chin covered");
    // cm → dm: about a tenth, scaled by the ratio of the two faces (both adult).
    let ratio = d_mh.y / (d_ref.y / 10.0);
    assert!(
        d_ref.y < -1.0 && (0.6..1.4).contains(&ratio),
        "reference {d_ref} cm, target {d_mh} dm"
    );
}

/// `movemap rig` of `target` (anchors `target_anchors`) from `maps`, with the
/// bundled reference's anchors; more arguments follow.
fn rig_args<'a>(maps: &'a str, target: &'a str, target_anchors: &'a str) -> Vec<&'a str> {
    vec![
        "rig",
        "--maps",
        maps,
        "--reference-anchors",
        "assets/ict/anchors.json",
        "--target",
        target,
        "--target-anchors",
        target_anchors,
    ]
}

/// MediaPipe's canonical face has its lips a few millimetres apart, the lower
/// set back 4 mm behind the upper, with a sheet of triangles between them:
/// on jawOpen, with the demo's anchors and the default lookup, its whole
/// inner lower lip drops with the jaw and its inner upper lip stays (the
/// mouth line was found below the lower lip's middle vertices, 14 and 87,
/// which stayed with the upper lip: two spikes in the demo's open mouths).
#[test]
fn both_inner_lips_of_the_mediapipe_face_part_on_jaw_open() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    let maps = small_maps(dir.path());
    let mut args = rig_args(
        &maps,
        "assets/mediapipe/canonical_face_model.obj",
        "assets/mediapipe/anchors.json",
    );
    let rig = p("rig.glb");
    args.extend_from_slice(&[
        "--unit",
        "cm",
        "--channels",
        "jawOpen,eyeBlink_L",
        "-o",
        &rig,
    ]);
    let out = movemap(&args);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // Its eyes are narrower than the reference's: the blink is held where
    // the lids meet (it passed through them by up to 2.3 mm), and says so.
    assert!(
        text(&out.stderr).contains("lids held where they meet: eyeBlink_L ×"),
        "{}",
        text(&out.stderr)
    );
    let mut face =
        movemap_io::read_mesh(&repo_root().join("assets/mediapipe/canonical_face_model.obj"))
            .expect("face");
    face.set_unit(movemap_core::LengthUnit::Centimetre);
    let mesh = read_glb_in(Path::new(&rig), face.unit());
    assert!(same_positions(mesh.positions(), face.positions()));
    let jaw = &mesh.morph_targets()[0].position_deltas;
    // MediaPipe's inner lip vertices, centre and four either side.
    let upper = [13, 82, 312, 81, 311, 80, 310];
    let lower = [14, 87, 317, 178, 402, 88, 318];
    let drop = lower
        .iter()
        .map(|&v| -jaw[v].y)
        .fold(f32::INFINITY, f32::min);
    let lift = upper.iter().map(|&v| -jaw[v].y).fold(0.0f32, f32::max);
    assert!(
        drop > 2.0,
        "the inner lower lip drops by {drop} cm at least"
    );
    assert!(lift < 0.25 * drop, "the inner upper lip drops by {lift} cm");
    // MediaPipe's left eye: upper and lower lid vertices facing each other.
    let blink = &mesh.morph_targets()[1].position_deltas;
    let at = |v: usize| face.positions()[v];
    for (upper, lower) in [(386, 374), (385, 380), (387, 373)] {
        let gap = at(upper).y - at(lower).y;
        let closure = blink[lower].y - blink[upper].y;
        assert!(
            closure > 0.8 * gap,
            "{upper}/{lower}: closes {closure} of {gap} cm"
        );
        assert!(
            closure < gap + 0.01,
            "{upper}/{lower}: closes {closure} of {gap} cm"
        );
    }
}

/// The bundled MakeHuman head and its anchors scaled by `factor` about the
/// origin, written into `dir`; the paths of the two files.
fn scaled_makehuman(dir: &Path, factor: f64) -> (String, String) {
    let obj = std::fs::read_to_string(repo_root().join("assets/makehuman/head.obj")).expect("obj");
    let scaled: String = obj
        .lines()
        .map(|line| match line.strip_prefix("v ") {
            Some(rest) => {
                let v: Vec<String> = rest
                    .split_whitespace()
                    .map(|x| format!("{}", x.parse::<f64>().expect("coordinate") * factor))
                    .collect();
                format!("v {}\n", v.join(" "))
            }
            None => format!("{line}\n"),
        })
        .collect();
    let mut anchors: serde_json::Value = serde_json::from_slice(
        &std::fs::read(repo_root().join("assets/makehuman/anchors.json")).expect("anchors"),
    )
    .expect("json");
    for point in anchors["points"]
        .as_object_mut()
        .expect("points")
        .values_mut()
    {
        for x in point.as_array_mut().expect("point") {
            *x = serde_json::json!(x.as_f64().expect("number") * factor);
        }
    }
    let (head, anchors_path) = (dir.join("head.obj"), dir.join("anchors.json"));
    std::fs::write(&head, scaled).expect("write head");
    std::fs::write(&anchors_path, anchors.to_string()).expect("write anchors");
    let path = |p: PathBuf| p.to_str().expect("utf8").to_string();
    (path(head), path(anchors_path))
}

#[test]
fn default_movements_scale_with_the_face_and_a_far_physical_size_is_warned() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    let maps = small_maps(dir.path());
    let rig = |head: &str, anchors: &str, name: &str, extra: &[&str]| {
        let (glb, report) = (p(&format!("{name}.glb")), p(&format!("{name}.json")));
        let mut args = rig_args(&maps, head, anchors);
        args.extend_from_slice(&[
            "--channels",
            "jawOpen,eyeBlink_L",
            // Exactly, with the map lookup: the surface lookups' thresholds
            // (a match's reach, the target's border) let rounding flip a
            // vertex at their edge between matched and filled (one of 4,286
            // here), and the registered lookup's fit carries that over the
            // mouth (3 % of jawOpen's RMS at 256² maps). The vectors' scale
            // is the same for every lookup.
            "--lookup",
            "map",
            "-o",
            &glb,
            "--report",
            &report,
        ]);
        args.extend_from_slice(extra);
        let out = movemap(&args);
        assert!(out.status.success(), "{}", text(&out.stderr));
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&report).expect("report")).expect("json");
        (text(&out.stderr), report, glb)
    };
    // A rigged copy of the head (in decimetres) as it was written.
    let read = |glb: &str| read_glb_in(Path::new(glb), LengthUnit::Decimetre);
    let warning = "in physical size";
    let (plain_stderr, plain_report, plain) = rig(
        "assets/makehuman/head.obj",
        "assets/makehuman/anchors.json",
        "plain",
        &[],
    );
    let plain = read(&plain);
    // The head is life size: its features' spread is the reference's within
    // a few per cent, so no warning.
    let physical = plain_report["physical_face_scale"]
        .as_f64()
        .expect("physical scale");
    assert!((0.85..1.15).contains(&physical), "{physical}");
    assert!(!plain_stderr.contains(warning), "{plain_stderr}");
    // Half as large again: every movement 1.5^share as large (the same
    // anchors in the frame fitted to the head; the faces' scale drawn
    // toward life size), and a warning. Exactly but in the mouth cavity
    // (within 5 % of the longest there): its floor turns with the jaw by the
    // angle its movement makes with its size, and the movements grow less
    // than the head.
    let big = tempfile::tempdir().expect("tempdir");
    let (head, anchors) = scaled_makehuman(big.path(), 1.5);
    let (stderr, report, scaled) = rig(&head, &anchors, "big", &[]);
    let scaled = read(&scaled);
    let big_physical = report["physical_face_scale"]
        .as_f64()
        .expect("physical scale");
    assert!(
        (big_physical / physical - 1.5).abs() < 1e-6,
        "{big_physical}"
    );
    assert!(stderr.contains(warning), "{stderr}");
    let grown = 1.5f64.powf(movemap_core::align::warp::FACE_SCALE_SHARE);
    let moved = |report: &serde_json::Value| {
        report["physical_movement_scale"]
            .as_f64()
            .expect("movement scale")
    };
    assert!(
        (moved(&report) / moved(&plain_report) - grown).abs() < 1e-6,
        "{report}"
    );
    // The cavity's size, as the rig says it.
    let cavity: usize = stderr
        .split("the mouth cavity: ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no mouth cavity: {stderr}"));
    let grown = grown as f32;
    for (a, b) in plain.morph_targets().iter().zip(scaled.morph_targets()) {
        let longest = a
            .position_deltas
            .iter()
            .map(|d| d.length())
            .fold(0.0, f32::max);
        assert!(longest > 0.01, "{} moves", a.name);
        let mut inexact = 0;
        for (x, y) in a.position_deltas.iter().zip(b.position_deltas.iter()) {
            let off = (x * grown - y).length();
            inexact += usize::from(off > 1e-4 * longest);
            assert!(off <= 5e-2 * longest, "{}: {x} vs {y}", a.name);
        }
        assert!(inexact <= cavity, "{}: {inexact} of {cavity}", a.name);
    }
    // Unit vectors keep the movements' physical length: no warning.
    let (stderr, _, _) = rig(&head, &anchors, "units", &["--vectors", "units"]);
    assert!(!stderr.contains(warning), "{stderr}");
    // A head whose unit is unknown: the faces' scale alone, and said so.
    let unknown = big.path().join("unknown.obj");
    let obj = std::fs::read_to_string(repo_root().join("assets/makehuman/head.obj")).expect("obj");
    assert!(obj.contains("# movemap: unit=dm"));
    std::fs::write(&unknown, obj.replace("# movemap: unit=dm", "#")).expect("write");
    let (stderr, report, _) = rig(
        unknown.to_str().expect("utf8"),
        "assets/makehuman/anchors.json",
        "unknown",
        &[],
    );
    assert!(
        stderr
            .contains("its unit is unknown, so its movements are scaled by its face's size alone"),
        "{stderr}"
    );
    assert!(report["physical_movement_scale"].is_null(), "{report}");
    assert_eq!(report["movement_scale"], report["face_scale"], "{report}");
    assert!(!plain_stderr.contains("unit is unknown"), "{plain_stderr}");
}

#[test]
fn rig_and_pose_a_target_of_other_topology() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    let maps = small_maps(dir.path());
    let rig = |extra: &[&str]| {
        let mut args = rig_args(
            &maps,
            "assets/makehuman/head.obj",
            "assets/makehuman/anchors.json",
        );
        args.extend_from_slice(extra);
        movemap(&args)
    };
    let out = rig(&[
        "--channels",
        "jawOpen,AU12,eyeBlink_L",
        "-o",
        p("rig.glb").leak(),
        "--report",
        p("report.json").leak(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let head = movemap_io::read_mesh(&repo_root().join("assets/makehuman/head.obj")).expect("head");
    let mesh = read_glb_in(Path::new(&p("rig.glb")), head.unit());
    // The first N vertices are the input's, in order; one morph target per channel.
    assert_eq!(mesh.vertex_count(), head.vertex_count());
    assert!(same_positions(mesh.positions(), head.positions()));
    let names: Vec<&str> = mesh
        .morph_targets()
        .iter()
        .map(|t| t.name.as_str())
        .collect();
    assert_eq!(names, ["jawOpen", "AU12", "eyeBlink_L"]);
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(p("report.json")).expect("report")).expect("json");
    // The default lookup (registered) matches most of the head on the
    // reference's fitted surface; the rest is hidden (filled) or sampled.
    assert_eq!(report["lookup"], "Registered");
    let share = |what: &str| {
        report[what].as_u64().unwrap_or_else(|| panic!("{what}")) as f64
            / head.vertex_count() as f64
    };
    assert!(
        (0.4..0.95).contains(&share("matched_on_surface")),
        "matched share {}",
        share("matched_on_surface")
    );
    assert!(share("hidden") < 0.3, "hidden share {}", share("hidden"));
    // jawOpen lowers the chin (landmark 8) by centimetres: in dm, ≈ -0.2…-0.4.
    let template = movemap_io::template_json::anchors_from_template(
        &head,
        &std::fs::read(repo_root().join("assets/makehuman/landmarks68.template.json")).expect("t"),
        Path::new("t"),
    )
    .expect("landmarks");
    let chin = template.points["lm.08"].as_vec2();
    let nearest = (0..head.vertex_count())
        .min_by(|&a, &b| {
            let d = |v: usize| {
                (head.positions()[v].truncate() - chin).length() - head.positions()[v].z * 0.01
            };
            d(a).total_cmp(&d(b))
        })
        .expect("vertex");
    let jaw = mesh.morph_targets()[0].position_deltas[nearest];
    assert!((-0.5..-0.15).contains(&jaw.y), "chin moves {jaw}");
    // Posing with a FACS letter writes a mesh moved by exactly weight × delta.
    let out = movemap(&[
        "pose",
        "--rig",
        &p("rig.glb"),
        "--weights",
        "jawOpen=C",
        "-o",
        &p("posed.obj"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // The rig is in metres, so is what is posed from it.
    let mut posed = movemap_io::read_mesh(Path::new(&p("posed.obj"))).expect("posed");
    assert!(posed.convert_unit(head.unit()));
    let moved = posed.positions()[nearest] - head.positions()[nearest];
    assert!((moved - jaw * 0.6).length() < 1e-5, "{moved} vs {jaw}");
    let out = movemap(&[
        "pose",
        "--rig",
        &p("rig.glb"),
        "--weights",
        "AU12=0.8",
        "-o",
        &p("smile.png"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(Path::new(&p("smile.png")).exists());
    // An emotion needs channels this three-channel rig lacks: named in the error.
    let out = movemap(&[
        "pose",
        "--rig",
        &p("rig.glb"),
        "--emotion",
        "happiness",
        "-o",
        &p("never.obj"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("\"AU6\""),
        "{}",
        text(&out.stderr)
    );
    // Bad inputs: a clear error and nothing written.
    let out = rig(&[
        "--channels",
        "jawOpen,noSuchShape",
        "-o",
        p("never.glb").leak(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("no channel \"noSuchShape\""),
        "{}",
        text(&out.stderr)
    );
    let out = movemap(&[
        "pose",
        "--rig",
        &p("rig.glb"),
        "--weights",
        "AU99=1",
        "-o",
        &p("never.obj"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("AU99"), "{}", text(&out.stderr));
    let out = movemap(&[
        "pose",
        "--rig",
        &p("rig.glb"),
        "--emotion",
        "boredom",
        "-o",
        &p("never.obj"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    std::fs::write(p("empty.obj"), "# nothing\n").expect("write");
    let out = movemap(&[
        "rig",
        "--maps",
        &p("maps.exr"),
        "--reference-anchors",
        "assets/ict/anchors.json",
        "--target",
        &p("empty.obj"),
        "--unit",
        "cm",
        "--target-anchors",
        "assets/makehuman/anchors.json",
        "-o",
        &p("never.glb"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("empty"), "{}", text(&out.stderr));
    for f in ["never.glb", "never.obj"] {
        assert!(!Path::new(&p(f)).exists(), "{f} written");
    }
}

/// Runs `tool args…`; `None` when the tool is missing (an error under CI).
fn optional_tool(tool: &str, args: &[&str], what: &str) -> Option<Output> {
    match Command::new(tool)
        .args(args)
        .current_dir(repo_root())
        .output()
    {
        Ok(out) if out.status.success() => Some(out),
        Ok(out)
            if std::env::var("CI").is_ok_and(|v| v == "true") || out.status.code() != Some(1) =>
        {
            panic!("{what}: {}{}", text(&out.stdout), text(&out.stderr))
        }
        result => {
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("{what} is required under CI: {result:?}");
            }
            eprintln!("skipping {what}: {result:?}");
            None
        }
    }
}

/// Maps of the bundled reference at 256² (`channels`: shapes, au or both)
/// and the MediaPipe face rigged with them, in `dir`: the rig's path.
fn rig_the_mediapipe_face(dir: &Path, channels: &str) -> String {
    let p = |name: &str| dir.join(name).to_str().expect("utf8").to_string();
    for args in [
        vec![
            "build-maps",
            "--channels",
            channels,
            "--size",
            "256",
            "-o",
            &p("maps.exr"),
        ],
        vec![
            "rig",
            "--maps",
            &p("maps.exr"),
            "--reference-anchors",
            "assets/ict/anchors.json",
            "--target",
            "assets/mediapipe/canonical_face_model.obj",
            "--unit",
            "cm",
            "--target-anchors",
            "assets/mediapipe/anchors.json",
            "-o",
            &p("rig.glb"),
        ],
    ] {
        let out = movemap(&args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
    }
    p("rig.glb")
}

#[test]
fn animate_a_rig_from_openface_and_pyfeat() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    rig_the_mediapipe_face(dir.path(), "shapes");
    for args in [
        vec![
            "animate",
            "--rig",
            p("rig.glb").leak(),
            "--openface",
            "assets/openface/OpenFace_Test.csv",
            "-o",
            p("anim.glb").leak(),
        ],
        vec![
            "animate",
            "--rig",
            p("rig.glb").leak(),
            "--csv",
            "assets/openface/Feat_Test.csv",
            "-o",
            p("feat.glb").leak(),
        ],
    ] {
        let out = movemap(&args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
    }
    // An OpenFace 2.x file (714 columns, `,` separators) with a lost frame in the middle.
    let columns: Vec<&'static str> =
        std::fs::read_to_string(repo_root().join("assets/openface/openface2_csv_columns.txt"))
            .expect("columns")
            .leak()
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .collect();
    assert_eq!(columns.len(), 714);
    let mut csv = columns.join(",") + "\n";
    for (frame, (success, au12)) in [(1, 1.0), (1, 2.5), (0, 5.0), (1, 4.0)]
        .into_iter()
        .enumerate()
    {
        let row: Vec<String> = columns
            .iter()
            .map(|c| match *c {
                "frame" => (frame + 1).to_string(),
                "timestamp" => format!("{}", frame as f64 * 0.04),
                "confidence" => "0.98".into(),
                "success" => success.to_string(),
                "AU12_r" => au12.to_string(),
                _ => "0".into(),
            })
            .collect();
        csv += &(row.join(",") + "\n");
    }
    std::fs::write(p("of2.csv"), csv).expect("write");
    let out = movemap(&[
        "animate",
        "--rig",
        &p("rig.glb"),
        "--openface",
        &p("of2.csv"),
        "-o",
        &p("of2.glb"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("1 frames held"),
        "{}",
        text(&out.stderr)
    );
    // Bad inputs: clear errors, nothing written.
    std::fs::write(p("noau.csv"), "frame, timestamp, confidence\n1, 0, 0.9\n").expect("write");
    let out = movemap(&[
        "animate",
        "--rig",
        &p("rig.glb"),
        "--openface",
        &p("noau.csv"),
        "-o",
        &p("never.glb"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("no AU intensity columns"),
        "{}",
        text(&out.stderr)
    );
    assert!(!Path::new(&p("never.glb")).exists());

    // Khronos validator: zero errors on the rig and both animations.
    let validator = repo_root().join("tools/gltf-validator/validate.mjs");
    if let Some(out) = optional_tool(
        "node",
        &[
            validator.to_str().expect("utf8"),
            &p("rig.glb"),
            &p("anim.glb"),
            &p("feat.glb"),
            &p("of2.glb"),
        ],
        "the Khronos glTF validator",
    ) {
        let report = text(&out.stdout);
        assert_eq!(report.matches("\"numErrors\":0,").count(), 4, "{report}");
    }
    // An independent reader (pygltflib) gets the targets and the animation back.
    let Some(out) = optional_tool(
        "python3",
        &["scripts/read_gltf.py", &p("of2.glb")],
        "pygltflib",
    ) else {
        return;
    };
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(doc["targets"], 57);
    assert_eq!(doc["target_names"].as_array().map(Vec::len), Some(57));
    let animation = &doc["animations"][0];
    assert_eq!(animation["path"], "weights");
    let times: Vec<f64> = animation["times"]
        .as_array()
        .expect("times")
        .iter()
        .filter_map(|t| t.as_f64())
        .collect();
    assert_eq!(times.len(), 4);
    for (k, t) in times.iter().enumerate() {
        assert!((t - k as f64 * 0.04).abs() < 1e-6, "{times:?}");
    }
    let names: Vec<&str> = doc["target_names"]
        .as_array()
        .expect("names")
        .iter()
        .filter_map(|n| n.as_str())
        .collect();
    let smile = names
        .iter()
        .position(|n| *n == "mouthSmile_L")
        .expect("mouthSmile_L");
    let weights: Vec<f64> = (0..4)
        .map(|k| animation["weights"][k][smile].as_f64().expect("w"))
        .collect();
    // AU12_r / 5, the lost frame (5.0) held at the previous one (2.5).
    let expected = [0.2, 0.5, 0.5, 0.8];
    for (w, e) in weights.iter().zip(expected) {
        assert!((w - e).abs() < 1e-6, "{weights:?}");
    }
    let out = optional_tool(
        "python3",
        &["scripts/read_gltf.py", &p("anim.glb")],
        "pygltflib",
    )
    .expect("ran once");
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(
        doc["animations"][0]["times"].as_array().map(Vec::len),
        Some(100)
    );
}

#[test]
fn photo_target_is_rigged_as_a_textured_grid_and_posed_over_the_photo() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    for args in [
        vec![
            "build-maps",
            "--channels",
            "shapes",
            "--size",
            "256",
            "-o",
            p("maps.exr").leak(),
        ],
        vec![
            "anchors",
            "from-template",
            "--mesh",
            "assets/ict/reference.glb",
            "--template",
            "assets/ict/landmarks68.template.json",
            "-o",
            p("ict68.json").leak(),
        ],
        vec![
            "rig",
            "--maps",
            p("maps.exr").leak(),
            "--reference-anchors",
            p("ict68.json").leak(),
            "--image",
            "assets/photos/astronaut.png",
            "--target-anchors",
            "assets/photos/astronaut.anchors.json",
            "-o",
            p("photo.glb").leak(),
        ],
        vec![
            "pose",
            "--rig",
            p("photo.glb").leak(),
            "--weights",
            "jawOpen=0.8",
            "--frame",
            p("photo.glb.json").leak(),
            "--photo",
            "assets/photos/astronaut.png",
            "-o",
            p("open.png").leak(),
        ],
    ] {
        let out = movemap(&args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
        // A photo is flat: its warp takes the anchors alone, no mouth line
        // (nor a word of one).
        if args[0] == "rig" {
            assert!(
                !text(&out.stderr).contains("mouth"),
                "{}",
                text(&out.stderr)
            );
        }
    }
    // About 4,600 squares over the face, UVs into the photo.
    let mesh = movemap_io::read_mesh(Path::new(&p("photo.glb"))).expect("rig");
    assert!(
        (4000..5500).contains(&mesh.face_count()),
        "{} squares",
        mesh.face_count()
    );
    assert!(mesh.uvs().is_some());
    // jawOpen moves the chin (landmark 8, y down in the image) downwards.
    let anchors = movemap_io::anchors_json::read_anchors(
        &repo_root().join("assets/photos/astronaut.anchors.json"),
    )
    .expect("anchors");
    let chin = anchors.points["lm.08"];
    let jaw = &mesh.morph_targets()[mesh
        .morph_targets()
        .iter()
        .position(|t| t.name == "jawOpen")
        .expect("jawOpen")];
    let (nearest, _) = mesh
        .positions()
        .iter()
        .enumerate()
        .map(|(v, q)| (v, (q.x as f64 - chin.x).hypot(512.0 - q.y as f64 - chin.y)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("vertex");
    let d = jaw.position_deltas[nearest];
    assert!(d.y < -3.0, "chin moves {d} px (model y up)");
    // The posed picture is the photo away from the face and differs on it.
    let photo = image::open(repo_root().join("assets/photos/astronaut.png"))
        .expect("photo")
        .to_rgb8();
    let open = image::open(p("open.png")).expect("posed").to_rgb8();
    assert_eq!(open.dimensions(), photo.dimensions());
    assert_eq!(open.get_pixel(5, 5), photo.get_pixel(5, 5));
    assert_eq!(open.get_pixel(500, 300), photo.get_pixel(500, 300));
    let changed = (140..200u32)
        .flat_map(|y| (200..290u32).map(move |x| (x, y)))
        .filter(|&(x, y)| open.get_pixel(x, y) != photo.get_pixel(x, y))
        .count();
    assert!(changed > 1000, "{changed} pixels changed around the mouth");
    // Model-space anchors cannot place a photo grid.
    let out = movemap(&[
        "rig",
        "--maps",
        &p("maps.exr"),
        "--reference-anchors",
        &p("ict68.json"),
        "--image",
        "assets/photos/astronaut.png",
        "--target-anchors",
        &p("ict68.json"),
        "-o",
        &p("never.glb"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("image-space anchors"),
        "{}",
        text(&out.stderr)
    );
    assert!(!Path::new(&p("never.glb")).exists());
}

#[test]
fn rig_names_arkit_ict_and_au_channels() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    small_maps(dir.path());
    let rig = |names: &str| {
        let out_name = format!("{names}.glb");
        let out = movemap(&[
            "rig",
            "--maps",
            &p("maps.exr"),
            "--reference-anchors",
            "assets/ict/anchors.json",
            "--target",
            "assets/makehuman/head.obj",
            "--target-anchors",
            "assets/makehuman/anchors.json",
            "--names",
            names,
            "-o",
            &p(&out_name),
        ]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        (
            read_glb_in(
                Path::new(&p(&out_name)),
                movemap_core::LengthUnit::Decimetre,
            ),
            text(&out.stderr),
        )
    };
    let (maps, _) = rig("maps");
    let (arkit, said) = rig("arkit");
    let (au, _) = rig("au");
    let names = |m: &movemap_core::Mesh| -> Vec<String> {
        m.morph_targets().iter().map(|t| t.name.clone()).collect()
    };
    // ARKit's order and spelling, all 52 but tongueOut, which is said.
    let expected: Vec<String> = movemap_core::arkit::ARKIT_SHAPES
        .iter()
        .map(|k| k.arkit_name())
        .filter(|n| n != "tongueOut")
        .collect();
    assert_eq!(names(&arkit), expected);
    assert!(said.contains("tongueOut"), "{said}");
    assert!(names(&au).iter().all(|n| n.starts_with("AU")) && names(&au).len() == 29);
    let target = |m: &movemap_core::Mesh, name: &str| {
        m.morph_target(name)
            .unwrap_or_else(|| panic!("{name}"))
            .position_deltas
            .to_dense()
    };
    // A renamed channel is the same channel; a shape ARKit does not split
    // by side is the sum of ICT's two sides (up to what each keeps as moving).
    // A renamed channel is the same channel, and a channel's rig does not
    // depend on its companions (the lines the lips and lids are guarded
    // by are the maps', found over all their channels).
    for (rig, name, ict_name) in [
        (&arkit, "eyeBlinkLeft", "eyeBlink_L"),
        (&arkit, "jawOpen", "jawOpen"),
        (&au, "AU12", "AU12"),
    ] {
        assert!(
            target(rig, name) == target(&maps, ict_name),
            "{name} differs from {ict_name}"
        );
    }
    // A shape ARKit does not split by side is the sum of ICT's two sides
    // (up to what each keeps as moving: 0.1 % of its longest).
    let (left, right) = (
        target(&maps, "browInnerUp_L"),
        target(&maps, "browInnerUp_R"),
    );
    let both = target(&arkit, "browInnerUp");
    let longest = both.iter().map(|d| d.length()).fold(0.0, f32::max);
    assert!(longest > 0.02, "browInnerUp moves {longest} dm");
    for v in 0..both.len() {
        let sum = left[v] + right[v];
        let off = (both[v] - sum).length();
        assert!(
            off <= 2e-3 * longest,
            "vertex {v}: {off} dm off the sum of the sides"
        );
    }
}

/// A GLB's JSON chunk edited by `edit`, the BIN chunk kept.

#[test]
fn a_glb_split_at_its_seams_rigs_as_the_mesh_it_came_from() {
    // What another exporter writes (Blender without extras): the head's UV
    // seams as separate vertices at the same positions, nothing to join them.
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    let out = movemap(&[
        "build-maps",
        "--channels",
        "shapes",
        "--size",
        "256",
        "-o",
        &p("maps.exr"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = movemap(&["convert", "assets/makehuman/head.obj", &p("head.glb")]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let glb = std::fs::read(p("head.glb")).expect("glb");
    let mut copy_source: Vec<usize> = Vec::new();
    let split = edit_glb_json(&glb, |d| {
        let extras = &mut d["meshes"][0]["extras"];
        copy_source = serde_json::from_value(extras["movemap"]["seamCopySource"].clone())
            .expect("seam copies");
        extras.as_object_mut().expect("extras").remove("movemap");
    });
    std::fs::write(p("split.glb"), split).expect("write");
    let head = movemap_io::read_mesh(&repo_root().join("assets/makehuman/head.obj")).expect("head");
    let n = head.vertex_count();
    assert!(copy_source.len() > 100, "{} seam copies", copy_source.len());
    let rig = |target: &str, out_name: &str| {
        let out = movemap(&[
            "rig",
            "--maps",
            &p("maps.exr"),
            "--reference-anchors",
            "assets/ict/anchors.json",
            "--target",
            target,
            "--target-anchors",
            "assets/makehuman/anchors.json",
            "--channels",
            "jawOpen,eyeBlink_L,mouthFunnel",
            // The map lookup, a continuous function of the positions: the
            // default's closest-point fit of the reference turns the change
            // of units' rounding into a few tenths of a millimetre at a lip
            // vertex (measured 0.14 mm of jawOpen). The seams are welded
            // before any lookup.
            "--lookup",
            "map",
            "-o",
            &p(out_name),
        ]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        read_glb_in(Path::new(&p(out_name)), movemap_core::LengthUnit::Decimetre)
    };
    let whole = rig("assets/makehuman/head.obj", "whole.glb");
    let parted = rig(&p("split.glb"), "parted.glb");
    assert_eq!(parted.vertex_count(), n + copy_source.len());
    for (a, b) in whole.morph_targets().iter().zip(parted.morph_targets()) {
        let longest = a
            .position_deltas
            .iter()
            .map(|d| d.length())
            .fold(0.0, f32::max);
        // Every seam copy moves with its source: the surface does not open.
        for (k, &source) in copy_source.iter().enumerate() {
            assert_eq!(
                b.position_deltas[n + k],
                b.position_deltas[source],
                "{}: seam copy {} of vertex {source}",
                a.name,
                n + k
            );
        }
        // And the rig is the one of the mesh it came from (in metres there,
        // decimetres here: equal up to rounding, and to what is kept as
        // moving, more than 0.1 % of the longest).
        for v in 0..n {
            let (da, db) = (a.position_deltas[v], b.position_deltas[v]);
            assert!(
                (da - db).length() <= 1.5e-3 * longest,
                "{}: vertex {v}: {da} vs {db}",
                a.name
            );
        }
    }
}

#[test]
fn jaw_open_separates_the_makehuman_lips_in_both_lookups() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    let out = movemap(&[
        "build-maps",
        "--channels",
        "shapes",
        "--size",
        "256",
        "-o",
        &p("maps.exr"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let rig = |lookup: &str, out_name: &str| {
        let out = movemap(&[
            "rig",
            "--maps",
            &p("maps.exr"),
            "--reference-anchors",
            "assets/ict/anchors.json",
            "--target",
            "assets/makehuman/head.obj",
            "--target-anchors",
            "assets/makehuman/anchors.json",
            "--channels",
            "jawOpen",
            "--lookup",
            lookup,
            "-o",
            &p(out_name),
        ]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        // Every lookup finds the mouth line on both faces.
        assert!(
            text(&out.stderr).contains("and 5 mouth-line points"),
            "{}",
            text(&out.stderr)
        );
        read_glb_in(Path::new(&p(out_name)), movemap_core::LengthUnit::Decimetre)
    };
    let head = movemap_io::read_mesh(&repo_root().join("assets/makehuman/head.obj")).expect("head");
    let landmarks = movemap_io::template_json::anchors_from_template(
        &head,
        &std::fs::read(repo_root().join("assets/makehuman/landmarks68.template.json")).expect("t"),
        Path::new("t"),
    )
    .expect("landmarks");
    // The lips' front surfaces: between the mouth corners (middle 60 %), from
    // the lip slit (landmarks 60–64 row) up to the upper lip's outer edge
    // (lm.51) and down to the lower lip's (lm.57), facing the viewer.
    let lm = |name: &str| landmarks.points[name].as_vec2();
    let (left, right) = (lm("lm.48").x, lm("lm.54").x);
    let (centre, half) = ((left + right) / 2.0, (right - left) / 2.0 * 0.6);
    let slit = (lm("lm.62").y + lm("lm.66").y) / 2.0;
    let normals = movemap_core::vertex_normals(head.positions(), &head.triangles());
    let lip = |lo: f32, hi: f32| -> Vec<usize> {
        let boxed: Vec<usize> = (0..head.vertex_count())
            .filter(|&v| {
                let q = head.positions()[v];
                (q.x - centre).abs() < half && q.y > lo && q.y < hi && normals[v].z > 0.3
            })
            .collect();
        // Only the front surface (within 1 cm of the front-most), not the mouth's back wall.
        let front = boxed
            .iter()
            .map(|&v| head.positions()[v].z)
            .fold(f32::MIN, f32::max);
        boxed
            .into_iter()
            .filter(|&v| head.positions()[v].z > front - 0.1)
            .collect()
    };
    let (upper, lower) = (lip(slit, lm("lm.51").y), lip(lm("lm.57").y, slit));
    assert!(
        upper.len() >= 10 && lower.len() >= 10,
        "{} upper, {} lower",
        upper.len(),
        upper.len()
    );
    for lookup in ["surface", "registered", "map"] {
        let rigged = rig(lookup, &format!("{lookup}.glb"));
        let jaw = &rigged.morph_targets()[0].position_deltas;
        let mut drops: Vec<f32> = lower.iter().map(|&v| jaw[v].y).collect();
        drops.sort_by(f32::total_cmp);
        let lower_drop = drops[drops.len() / 2];
        // With jawOpen at 1 the lower lip drops by centimetres (dm here) and no
        // vertex of the upper lip follows it, nor one of the lower lip stays.
        assert!(lower_drop < -0.1, "lower lip median drop {lower_drop}");
        for &v in &upper {
            assert!(
                jaw[v].y > 0.5 * lower_drop,
                "upper-lip vertex {v} follows the lower lip: {}",
                jaw[v]
            );
        }
        for &v in &lower {
            assert!(
                jaw[v].y < 0.5 * lower_drop,
                "lower-lip vertex {v} stays: {}",
                jaw[v]
            );
        }
    }
    // Maps without the reference mesh give a clear error for --lookup surface.
    let bare = movemap_io::maps_exr::read_maps_exr(Path::new(&p("maps.exr"))).expect("maps");
    movemap_io::maps_exr::write_maps_exr(Path::new(&p("bare.exr")), &bare.0, serde_json::json!({}))
        .expect("write");
    let bare_maps = p("bare.exr");
    let bare_rig = |extra: &[&str]| {
        let mut args = rig_args(
            &bare_maps,
            "assets/makehuman/head.obj",
            "assets/makehuman/anchors.json",
        );
        args.extend_from_slice(extra);
        movemap(&args)
    };
    let out = bare_rig(&["--lookup", "surface", "-o", &p("never.glb")]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("holds no reference mesh"),
        "{}",
        text(&out.stderr)
    );
    assert!(!Path::new(&p("never.glb")).exists());
    // Given no --lookup, the same maps rig with the map lookup, and say so.
    let out = bare_rig(&[
        "--channels",
        "jawOpen",
        "--report",
        &p("bare.json"),
        "-o",
        &p("bare.glb"),
    ]);
    let stderr = text(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("holds no reference mesh") && stderr.contains("--lookup map"),
        "{stderr}"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(p("bare.json")).expect("report")).expect("json");
    assert_eq!(report["lookup"], "Map");
}

/// The MakeHuman head turned about the vertical axis by `yaw_deg` (about
/// its centre), its 110 anchors placed by the rule on it.
fn turned_head(dir: &Path, yaw_deg: f32) -> (PathBuf, PathBuf) {
    let head = movemap_io::read_mesh(&repo_root().join("assets/makehuman/head.obj")).expect("head");
    let n = head.vertex_count() as f32;
    let centre = head
        .positions()
        .iter()
        .copied()
        .sum::<movemap_core::glam::Vec3>()
        / n;
    let turn = movemap_core::glam::Mat3::from_rotation_y(yaw_deg.to_radians());
    let mut turned = head.clone();
    for p in turned.positions_mut() {
        *p = turn * (*p - centre) + centre;
    }
    let mesh = dir.join(format!("head{yaw_deg}.obj"));
    movemap_io::write_mesh(&mesh, &turned, &Default::default()).expect("write");
    let anchors = dir.join(format!("head{yaw_deg}.anchors.json"));
    let out = movemap(&[
        "anchors",
        "place",
        "--mesh",
        mesh.to_str().expect("utf8"),
        "--landmarks",
        "assets/makehuman/landmarks68.template.json",
        "--face-groups",
        "face",
        "--neck-groups",
        "head_neck",
        "-o",
        anchors.to_str().expect("utf8"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    (mesh, anchors)
}

#[test]
fn a_turned_head_is_measured_and_refused_past_the_fold() {
    let dir = tempfile::tempdir().expect("tempdir");
    let maps = dir.path().join("maps.exr");
    let out = movemap(&[
        "build-maps",
        "--size",
        "256",
        "-o",
        maps.to_str().expect("utf8"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let rig = |mesh: &Path, anchors: &Path, report: &Path| {
        movemap(&[
            "rig",
            "--maps",
            maps.to_str().expect("utf8"),
            "--reference-anchors",
            "assets/ict/anchors.json",
            "--target",
            mesh.to_str().expect("utf8"),
            "--target-anchors",
            anchors.to_str().expect("utf8"),
            "-o",
            dir.path().join("rig.glb").to_str().expect("utf8"),
            "--report",
            report.to_str().expect("utf8"),
        ])
    };
    // Facing front and turned 5° and 10°: rigged, the yaw measured within
    // 1.5°; no warning facing front nor at 5° (under the 10° of yaw).
    for (yaw, warned) in [(0.0f32, Some(false)), (5.0, Some(false)), (10.0, None)] {
        let (mesh, anchors) = turned_head(dir.path(), yaw);
        let report = dir.path().join(format!("report{yaw}.json"));
        let out = rig(&mesh, &anchors, &report);
        let stderr = text(&out.stderr);
        assert!(out.status.success(), "{stderr}");
        if let Some(warned) = warned {
            assert_eq!(
                stderr.contains("the head is turned"),
                warned,
                "{yaw}°: {stderr}"
            );
        }
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&report).expect("report")).expect("json");
        let measured = report["head_rotation_deg"]["yaw"].as_f64().expect("yaw");
        assert!(
            (measured - yaw as f64).abs() < 1.5,
            "{yaw}° measured {measured}°"
        );
    }
    // Turned 20°: the warp folds; refused, and the message says why.
    let (mesh, anchors) = turned_head(dir.path(), 20.0);
    let out = rig(&mesh, &anchors, &dir.path().join("report20.json"));
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("folds") && stderr.contains("the head is turned"),
        "{stderr}"
    );
    assert!(!dir.path().join("report20.json").exists());
}

/// The `Timecode` of a Live Link CSV row in seconds at `fps`.
fn live_link_seconds(code: &str, fps: f64) -> f64 {
    let parts: Vec<f64> = code
        .split(':')
        .map(|p| p.parse().expect("timecode part"))
        .collect();
    parts[0] * 3600.0 + parts[1] * 60.0 + parts[2] + parts[3] / fps
}

#[test]
fn animate_a_rig_from_arkit_files_played_back_in_three_js() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    rig_the_mediapipe_face(dir.path(), "both");
    let takes = [
        (
            "livelink_take.csv",
            "Live Link Face CSV at 60 fps (from its frame numbers)",
        ),
        (
            "mediapipe_blendshapes.csv",
            "2 values held; rows sorted by time",
        ),
        ("mediapipe_blendshapes.json", "JSON; 51 of 51 shapes"),
        ("percent_ict_names.csv", "weights on 0–100"),
    ];
    for (take, says) in takes {
        let out = movemap(&[
            "animate",
            "--rig",
            &p("rig.glb"),
            "--arkit",
            &format!("assets/arkit/{take}"),
            "-o",
            &p(&format!("{take}.glb")),
        ]);
        let stderr = text(&out.stderr);
        assert!(out.status.success(), "{take}: {stderr}");
        assert!(stderr.contains(says), "{take}: {stderr}");
    }
    assert!(
        text(
            &movemap(&[
                "animate",
                "--rig",
                &p("rig.glb"),
                "--arkit",
                "assets/arkit/livelink_take.csv",
                "-o",
                &p("x.glb"),
            ])
            .stderr
        )
        .contains("no channel for TongueOut"),
        "the shape the rig lacks is named"
    );
    // Eye angles without eyeLook* columns: 9° to the subject's left turns the
    // left eye out and the right eye in by 9/30 each.
    std::fs::write(
        p("eyes.csv"),
        "Timecode,BlendShapeCount,JawOpen,HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,RightEyePitch,RightEyeRoll\n\
         00:00:00:00,61,0.5,0,0,0,0.05,0,0,0.05,-0.05,0\n\
         00:00:00:01,61,0.5,0,0,0,0.05,0,0,0.05,-0.05,0\n",
    )
    .expect("write");
    let out = movemap(&[
        "animate",
        "--rig",
        &p("rig.glb"),
        "--arkit",
        &p("eyes.csv"),
        "--fps",
        "60",
        "-o",
        &p("eyes.glb"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("eyeLook* from the eye angles"),
        "{}",
        text(&out.stderr)
    );
    if let Some(out) = optional_tool(
        "python3",
        &["scripts/read_gltf.py", &p("eyes.glb")],
        "pygltflib",
    ) {
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        let names: Vec<&str> = doc["target_names"]
            .as_array()
            .expect("names")
            .iter()
            .filter_map(|n| n.as_str())
            .collect();
        let w = |name: &str| {
            let k = names.iter().position(|n| *n == name).expect(name);
            doc["animations"][0]["weights"][0][k]
                .as_f64()
                .expect("weight")
        };
        for (name, want) in [
            ("eyeLookOut_L", 0.3),
            ("eyeLookIn_R", 0.3),
            ("eyeLookIn_L", 0.0),
            ("eyeLookDown_R", 0.3),
            ("eyeLookUp_R", 0.0),
        ] {
            assert!((w(name) - want).abs() < 1e-5, "{name}: {}", w(name));
        }
    }
    // The take as the file has it: per row, its time and its columns.
    let csv =
        std::fs::read_to_string(repo_root().join("assets/arkit/livelink_take.csv")).expect("take");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let column = |name: &str| header.iter().position(|h| *h == name).expect(name);
    // --mirror: the file's left is the subject's right, jawLeft is jawRight.
    let out = movemap(&[
        "animate",
        "--rig",
        &p("rig.glb"),
        "--arkit",
        "assets/arkit/livelink_take.csv",
        "--mirror",
        "-o",
        &p("mirrored.glb"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    if let Some(out) = optional_tool(
        "python3",
        &["scripts/read_gltf.py", &p("mirrored.glb")],
        "pygltflib",
    ) {
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        let names: Vec<&str> = doc["target_names"]
            .as_array()
            .expect("names")
            .iter()
            .filter_map(|n| n.as_str())
            .collect();
        let weights = &doc["animations"][0]["weights"][30];
        for (file, rig) in [
            ("EyeBlinkLeft", "eyeBlink_R"),
            ("EyeBlinkRight", "eyeBlink_L"),
            ("JawLeft", "jawRight"),
            ("MouthRight", "mouthLeft"),
            ("JawOpen", "jawOpen"),
        ] {
            let k = names.iter().position(|n| *n == rig).expect(rig);
            let want: f64 = rows[30][column(file)].parse().expect("number");
            let got = weights[k].as_f64().expect("weight");
            assert!(
                (got - want).abs() < 1e-6,
                "{rig} {got} against {file} {want}"
            );
        }
    }
    let t0 = live_link_seconds(rows[0][0], 60.0);
    let picked = [0usize, 17, 45, 89];
    let times: Vec<String> = picked
        .iter()
        .map(|&i| format!("{}", (live_link_seconds(rows[i][0], 60.0) - t0) as f32))
        .collect();
    let validator = repo_root().join("tools/gltf-validator/validate.mjs");
    let glbs: Vec<String> = takes.iter().map(|(t, _)| p(&format!("{t}.glb"))).collect();
    let mut args = vec![validator.to_str().expect("utf8")];
    args.extend(glbs.iter().map(String::as_str));
    if let Some(out) = optional_tool("node", &args, "the Khronos glTF validator") {
        let report = text(&out.stdout);
        assert_eq!(report.matches("\"numErrors\":0,").count(), 4, "{report}");
    }
    // three.js plays it: at each key time, the file's weights and head turn.
    let player = repo_root().join("tools/gltf-validator/three_sample.mjs");
    let glb = p("livelink_take.csv.glb");
    let mut args = vec![player.to_str().expect("utf8"), glb.as_str()];
    args.extend(times.iter().map(String::as_str));
    let Some(out) = optional_tool("node", &args, "three.js") else {
        return;
    };
    let played: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    // Life size in three.js (metres) and shaded with normals.
    let width = played["size_m"][0].as_f64().expect("size");
    assert!(
        (0.1..0.4).contains(&width),
        "the head is {width} m wide in three.js"
    );
    assert_eq!(played["normals"], serde_json::json!(true));
    let names: Vec<&str> = played["names"]
        .as_array()
        .expect("names")
        .iter()
        .filter_map(|n| n.as_str())
        .collect();
    let channel = |n: &str| names.iter().position(|c| *c == n).expect(n);
    let value = |row: &[&str], name: &str| -> f64 { row[column(name)].parse().expect("number") };
    for (sample, &i) in played["samples"]
        .as_array()
        .expect("samples")
        .iter()
        .zip(&picked)
    {
        let w = |n: &str| sample["weights"][channel(n)].as_f64().expect("weight");
        let row = &rows[i];
        for (file, rig) in [
            ("EyeBlinkLeft", "eyeBlink_L"),
            ("JawOpen", "jawOpen"),
            ("MouthSmileRight", "mouthSmile_R"),
            ("BrowInnerUp", "browInnerUp_L"),
            ("BrowInnerUp", "browInnerUp_R"),
        ] {
            assert!(
                (w(rig) - value(row, file)).abs() < 1e-5,
                "row {i}: {rig} {} against {file} {}",
                w(rig),
                value(row, file)
            );
        }
        // The head's turn: yaw about +y, pitch about -x, roll about -z, in degrees × 180.
        use movemap_core::glam::Quat;
        let deg = |n: &str| (value(row, n) * 180.0) as f32;
        let want = Quat::from_rotation_y(deg("HeadYaw").to_radians())
            * Quat::from_rotation_x(-deg("HeadPitch").to_radians())
            * Quat::from_rotation_z(-deg("HeadRoll").to_radians());
        let q = &sample["rotation"];
        let got = Quat::from_xyzw(
            q[0].as_f64().expect("x") as f32,
            q[1].as_f64().expect("y") as f32,
            q[2].as_f64().expect("z") as f32,
            q[3].as_f64().expect("w") as f32,
        );
        assert!(
            got.dot(want).abs() > 1.0 - 1e-5,
            "row {i}: {got:?} against {want:?}"
        );
    }
}

#[test]
fn animate_arkit_refuses_what_it_cannot_read() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    std::fs::write(p("noshapes.csv"), "time,smile\n0,1\n").expect("write");
    std::fs::write(p("bad.csv"), "time,jawOpen\n0,0.5\n0.1,lots\n").expect("write");
    for (input, extra, says) in [
        (
            p("noshapes.csv"),
            vec![],
            "noshapes.csv:1: no blendshape columns",
        ),
        (
            p("bad.csv"),
            vec![],
            "bad.csv:3: column \"jawOpen\": \"lots\" is not a number",
        ),
        (
            "assets/arkit/livelink_take.csv".to_string(),
            vec!["--format", "json"],
            "livelink_take.csv:1: not JSON",
        ),
        (
            "assets/arkit/livelink_take.csv".to_string(),
            vec!["--scale", "1", "--fps", "0"],
            "--fps",
        ),
    ] {
        let mut args = vec![
            "animate",
            "--rig",
            "assets/ict/reference.glb",
            "--arkit",
            input.as_str(),
            "-o",
            p("never.glb").leak(),
        ];
        args.extend(extra);
        let out = movemap(&args);
        assert_ne!(out.status.code(), Some(0), "{args:?}");
        assert!(
            text(&out.stderr).contains(says),
            "{args:?}: {}",
            text(&out.stderr)
        );
        assert!(!Path::new(&p("never.glb")).exists());
    }
    let out = movemap(&[
        "animate",
        "--rig",
        "assets/ict/reference.glb",
        "--arkit",
        "assets/arkit/livelink_take.csv",
        "--openface",
        "assets/openface/OpenFace_Test.csv",
        "-o",
        &p("never.glb"),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
}

#[test]
fn a_head_is_rigged_with_no_clicks_and_a_plate_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    // Anchors found on MakeHuman's head: the features' anchors lie close to
    // the committed ones placed from its 68-landmark template.
    let out = movemap(&[
        "anchors",
        "detect",
        "--mesh",
        "assets/makehuman/head.obj",
        "-o",
        &p("found.json"),
        "--draw",
        &p("found.png"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("found a face on"),
        "{}",
        text(&out.stderr)
    );
    let found = movemap_io::anchors_json::read_anchors(Path::new(&p("found.json"))).expect("found");
    let committed =
        movemap_io::anchors_json::read_anchors(&repo_root().join("assets/makehuman/anchors.json"))
            .expect("committed");
    assert_eq!(found.unit, LengthUnit::Decimetre);
    assert_eq!(found.points.len(), 100, "no neck anchors");
    assert!(found
        .points
        .keys()
        .all(|k| committed.points.contains_key(k)));
    let eyes = (committed.points["eye_l.00"] - committed.points["eye_r.02"]).length();
    for group in ["eye_l", "eye_r", "lips", "nose"] {
        let errors: Vec<f64> = found
            .points
            .iter()
            .filter(|(k, _)| k.starts_with(group))
            .map(|(k, p)| (*p - committed.points[k]).length() / eyes * 100.0)
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        // Measured: eyes 3–4 %, lips 2.7 %, nose 6.4 % (the templates'
        // conventions differ from MediaPipe's; see docs/landmark-accuracy.md).
        assert!(mean < 8.0, "{group}: {mean:.1} % of the eye distance");
    }
    assert!(Path::new(&p("found.png")).exists());
    // `rig` without anchors finds the target's itself, takes the reference's
    // found when the maps were built, and writes both beside the rig.
    for args in [
        vec![
            "build-maps",
            "--channels",
            "shapes",
            "--size",
            "256",
            "-o",
            p("maps.exr").leak(),
        ],
        vec![
            "rig",
            "--maps",
            p("maps.exr").leak(),
            "--target",
            "assets/makehuman/head.obj",
            "-o",
            p("head.glb").leak(),
        ],
        vec![
            "anchors",
            "detect",
            "--mesh",
            "assets/ict/reference.glb",
            "-o",
            p("reference.json").leak(),
        ],
    ] {
        let out = movemap(&args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
        if args[0] == "rig" {
            assert!(text(&out.stderr).contains("no --target-anchors: wrote the 100 anchors"));
        }
    }
    let again = movemap_io::anchors_json::read_anchors(Path::new(&p("head.glb.anchors.json")))
        .expect("anchors beside the rig");
    assert_eq!(again, found, "the same anchors as `anchors detect`");
    let stored =
        movemap_io::anchors_json::read_anchors(Path::new(&p("head.glb.reference-anchors.json")))
            .expect("the reference's anchors beside the rig");
    let on_reference =
        movemap_io::anchors_json::read_anchors(Path::new(&p("reference.json"))).expect("found");
    assert_eq!(stored.points.len(), on_reference.points.len());
    for (k, p) in &stored.points {
        assert!((*p - on_reference.points[k]).length() < 1e-9, "{k}");
    }
    // The channels move as far as the reference's, scaled by the faces'
    // sizes (MakeHuman's face is about ICT's): the largest movement of each
    // within 20 % of the maps' largest times the ratio of the eye distances.
    let (maps, _) =
        movemap_io::maps_exr::read_reference_maps_exr(Path::new(&p("maps.exr"))).expect("maps");
    let reference = stored;
    let eye_distance = |a: &movemap_core::align::anchors::AnchorSet| {
        (a.points["eye_l.00"] - a.points["eye_r.02"]).length() as f32
            * a.unit.metres_per_unit().expect("unit") as f32
    };
    let ratio = eye_distance(&found) / eye_distance(&reference);
    let rig = movemap_io::read_mesh(Path::new(&p("head.glb"))).expect("rig");
    assert_eq!(rig.positions().len(), 4286);
    for name in ["jawOpen", "mouthSmile_L", "browInnerUp_L"] {
        let channel = maps
            .channels
            .iter()
            .position(|c| c.name == name)
            .expect("channel");
        let expected = maps.max_length(channel)
            * maps.frame.unit.metres_per_unit().expect("unit") as f32
            * ratio;
        let found = rig
            .morph_targets()
            .iter()
            .find(|t| t.name == name)
            .expect("channel")
            .position_deltas
            .iter()
            .map(|d| d.length())
            .fold(0.0f32, f32::max)
            * rig.unit().metres_per_unit().expect("unit") as f32;
        assert!(
            (found - expected).abs() <= 0.2 * expected,
            "{name}: {found} m, expected about {expected} m"
        );
    }
    // A plate has no face: refused, no anchors written, the render looked at
    // drawn where --draw asked.
    std::fs::write(p("plate.obj"), {
        let mut obj = String::from("# movemap: unit=cm\n");
        for j in 0..=8 {
            for i in 0..=8 {
                obj += &format!("v {} {} 0\n", i - 4, j - 4);
            }
        }
        for j in 0..8 {
            for i in 0..8 {
                let a = j * 9 + i + 1;
                obj += &format!("f {a} {} {} {}\n", a + 1, a + 10, a + 9);
            }
        }
        obj
    })
    .expect("plate");
    let out = movemap(&[
        "anchors",
        "detect",
        "--mesh",
        &p("plate.obj"),
        "-o",
        &p("plate.json"),
        "--draw",
        &p("plate.png"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("no face found on its renders"),
        "{}",
        text(&out.stderr)
    );
    assert!(!Path::new(&p("plate.json")).exists());
    assert!(
        text(&out.stderr).contains("plate.png"),
        "{}",
        text(&out.stderr)
    );
    assert!(Path::new(&p("plate.png")).exists());
}

#[test]
fn a_turned_head_is_rigged_in_its_frame_and_written_back_in_its_own() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    // MakeHuman's head turned 30° to its left, tilted 10° down and stored
    // z up (the face looks along −y), in metres and moved.
    let head = movemap_io::read_mesh(&repo_root().join("assets/makehuman/head.obj")).expect("head");
    let turn = movemap_core::glam::DMat3::from_rotation_x(std::f64::consts::FRAC_PI_2)
        * movemap_core::glam::DMat3::from_euler(
            movemap_core::glam::EulerRot::YXZ,
            30f64.to_radians(),
            -10f64.to_radians(),
            0.0,
        );
    let positions: Vec<Vec3> = head
        .positions()
        .iter()
        .map(|p| {
            (turn * p.as_dvec3() * 0.1 + movemap_core::glam::DVec3::new(0.5, 1.0, -2.0)).as_vec3()
        })
        .collect();
    let mut turned =
        movemap_core::Mesh::from_triangles(positions, &head.triangles()).expect("mesh");
    turned.set_unit(LengthUnit::Metre);
    movemap_io::write_mesh(Path::new(&p("turned.obj")), &turned, &Default::default()).expect("obj");
    for args in [
        vec![
            "build-maps",
            "--channels",
            "shapes",
            "--size",
            "256",
            "-o",
            p("maps.exr").leak(),
        ],
        vec![
            "rig",
            "--maps",
            p("maps.exr").leak(),
            "--target",
            "assets/makehuman/head.obj",
            "-o",
            p("front.glb").leak(),
        ],
        vec![
            "rig",
            "--maps",
            p("maps.exr").leak(),
            "--target",
            p("turned.obj").leak(),
            "-o",
            p("turned.glb").leak(),
        ],
    ] {
        let out = movemap(&args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
        if args[4] == p("turned.obj") {
            let said = text(&out.stderr);
            assert!(said.contains("the head turned"), "{said}");
        }
    }
    // The anchors file says which frame it is in.
    let anchors = std::fs::read_to_string(p("turned.glb.anchors.json")).expect("anchors");
    assert!(anchors.contains("head_from_model"));
    // Each vertex moves as the front rig's, turned with the head (and in
    // metres): within 25 % of the movement, RMS over the vertices (measured
    // 8–21 %: the head's frame is found within a few degrees, its pitch
    // least surely, and its anchors on another render).
    let front = movemap_io::read_mesh(Path::new(&p("front.glb"))).expect("front");
    let back = movemap_io::read_mesh(Path::new(&p("turned.glb"))).expect("turned");
    for name in ["jawOpen", "mouthSmile_L", "browInnerUp_L", "eyeBlink_R"] {
        let deltas = |m: &movemap_core::Mesh| {
            m.morph_targets()
                .iter()
                .find(|t| t.name == name)
                .expect("channel")
                .position_deltas
                .to_dense()
        };
        let (a, b) = (deltas(&front), deltas(&back));
        let (mut err, mut total) = (0.0f64, 0.0f64);
        for (da, db) in a.iter().zip(&b) {
            // Both rigs are written in metres.
            let expected = (turn * da.as_dvec3()).as_vec3();
            err += (*db - expected).length_squared() as f64;
            total += expected.length_squared() as f64;
        }
        let relative = (err / total).sqrt();
        eprintln!("{name}: {:.1} % RMS", relative * 100.0);
        assert!(
            relative < 0.25,
            "{name}: {:.1} % RMS off the front rig turned",
            relative * 100.0
        );
    }
}
