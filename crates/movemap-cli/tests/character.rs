//! A whole character (issue 16): the bundled MakeHuman test character
//! (`assets/character/`, a skinned, textured, animated GLB and VRM 1.0)
//! rigged with `movemap rig` comes back whole, with every head part moving.

use std::path::Path;
use std::process::Command;

use movemap_core::glam::Vec3;
use movemap_io::gltf::read_gltf_asset;
use serde_json::Value;

#[path = "support/run.rs"]
mod run;
use run::{movemap, repo_root, small_maps, text};
#[path = "../../movemap-io/tests/support/glb.rs"]
mod glb;

fn under_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// The JSON and BIN chunks of a GLB file.
fn glb_chunks(path: &Path) -> (Value, Vec<u8>) {
    glb::glb_chunks(&std::fs::read(path).expect("read glb"))
}

/// The bytes of a buffer view of a one-buffer GLB.
fn view_bytes<'a>(doc: &Value, bin: &'a [u8], view: usize) -> &'a [u8] {
    let v = &doc["bufferViews"][view];
    let offset = v["byteOffset"].as_u64().unwrap_or(0) as usize;
    let len = v["byteLength"].as_u64().expect("length") as usize;
    &bin[offset..offset + len]
}

/// Node tools (the Khronos validator, three.js): required under CI.
fn node_tool(script: &str, args: &[&str]) -> Option<String> {
    let tools = repo_root().join("tools/gltf-validator");
    if !tools.join("node_modules/@pixiv/three-vrm").is_dir() && !under_ci() {
        eprintln!("skipping {script}: run scripts/setup.sh");
        return None;
    }
    let out = Command::new("node")
        .arg(tools.join(script))
        .args(args)
        .output()
        .expect("run node");
    assert!(
        out.status.success(),
        "{script}: {}{}",
        text(&out.stdout),
        text(&out.stderr)
    );
    Some(text(&out.stdout))
}

#[test]
fn a_character_comes_back_whole_with_every_head_part_moving() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).display().to_string();
    small_maps(dir.path());
    let input = repo_root().join("assets/character/character.glb");
    let rig = |extra: &[&str], input: &str, output: &str| {
        let mut args = vec![
            "rig",
            "--maps",
            &p("maps.exr"),
            "--reference-anchors",
            "assets/ict/anchors.json",
            "--target",
            input,
            "--target-anchors",
            "assets/character/anchors.json",
            // No --names: a character's default is ARKit's.
            "-o",
            output,
        ]
        .into_iter()
        .map(str::to_owned)
        .collect::<Vec<_>>();
        args.extend(extra.iter().map(|s| s.to_string()));
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        movemap(&refs)
    };
    let out = rig(&[], "assets/character/character.glb", &p("rig.glb"));
    let stderr = text(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    eprintln!("{stderr}");
    // The parts were told apart without flags.
    for (part, role) in [
        ("material \"Skin\"): skin", "skin"),
        ("material \"Eye\"): eye", "eye"),
        ("material \"Lashes\"): follow", "follow"),
        ("material \"Tongue\"): jaw", "jaw"),
    ] {
        assert!(stderr.contains(part), "{role}: {stderr}");
    }
    assert!(!stderr.contains("warning"), "{stderr}");

    // Every item of the input is in the output, unchanged but for the targets.
    let (before, before_bin) = glb_chunks(&input);
    let (after, after_bin) = glb_chunks(&dir.path().join("rig.glb"));
    for list in [
        "nodes",
        "scenes",
        "materials",
        "textures",
        "samplers",
        "images",
        "skins",
        "animations",
        "cameras",
    ] {
        assert_eq!(before[list], after[list], "{list}");
    }
    assert_eq!(before["asset"], after["asset"]);
    assert_eq!(before["scene"], after["scene"]);
    let accessors_before = before["accessors"].as_array().expect("accessors");
    assert_eq!(
        &after["accessors"].as_array().expect("accessors")[..accessors_before.len()],
        &accessors_before[..]
    );
    let views_before = before["bufferViews"].as_array().expect("views").len();
    for v in 0..views_before {
        assert_eq!(
            view_bytes(&before, &before_bin, v),
            view_bytes(&after, &after_bin, v),
            "bufferViews[{v}] by content"
        );
    }
    let names: Vec<String> =
        serde_json::from_value(after["meshes"][0]["extras"]["targetNames"].clone())
            .expect("target names");
    assert_eq!(names.len(), 51, "ARKit's 52 but tongueOut");
    assert_eq!(names[0], "eyeBlinkLeft");
    for (m, mesh) in after["meshes"]
        .as_array()
        .expect("meshes")
        .iter()
        .enumerate()
    {
        let mut plain = mesh.clone();
        let object = plain.as_object_mut().expect("mesh");
        for key in ["weights", "extras"] {
            object.remove(key);
        }
        for primitive in object["primitives"].as_array_mut().expect("primitives") {
            assert_eq!(
                primitive["targets"].as_array().map(Vec::len),
                Some(51),
                "meshes[{m}]"
            );
            primitive
                .as_object_mut()
                .expect("primitive")
                .remove("targets");
        }
        assert_eq!(plain, before["meshes"][m], "meshes[{m}] but its targets");
        assert_eq!(mesh["weights"].as_array().map(Vec::len), Some(51));
    }

    // What each part does, read back through the asset reader (scene space, metres).
    let asset = read_gltf_asset(&dir.path().join("rig.glb")).expect("read the rig");
    let rigged = movemap_io::read_mesh(&dir.path().join("rig.glb")).expect("read as a mesh");
    assert_eq!(rigged.morph_targets().len(), 51);
    let target = |name: &str| names.iter().position(|n| n == name).expect("target");
    let part_deltas = |part: usize, channel: usize| -> Vec<Vec3> {
        // Offsets of the parts in the joined mesh follow the scene order.
        let start: usize = asset.parts[..part].iter().map(|p| p.positions.len()).sum();
        let n = asset.parts[part].positions.len();
        (start..start + n)
            .map(|v| rigged.morph_targets()[channel].position_deltas.get(v))
            .collect()
    };
    let find = |material: &str, nth: usize| {
        asset
            .parts
            .iter()
            .enumerate()
            .filter(|(_, p)| p.material_name.as_deref() == Some(material))
            .nth(nth)
            .map(|(k, _)| k)
            .expect("part")
    };
    let (skin, upper, lower, lashes) = (
        find("Skin", 0),
        find("Teeth", 0),
        find("Teeth", 1),
        find("Lashes", 0),
    );
    let longest = |d: &[Vec3]| d.iter().map(|v| v.length()).fold(0.0f32, f32::max);
    // The body below the neck does not move; the face does.
    let jaw = target("jawOpen");
    let body = &asset.parts[skin];
    let skin_jaw = part_deltas(skin, jaw);
    let below_neck = body
        .positions
        .iter()
        .zip(&skin_jaw)
        .filter(|(p, _)| p.y < 1.3)
        .map(|(_, d)| d.length())
        .fold(0.0f32, f32::max);
    assert!(
        below_neck == 0.0,
        "the body below the neck moved {below_neck} m"
    );
    assert!(longest(&skin_jaw) > 0.01, "jawOpen opens the mouth");
    // Lower teeth follow the chin; upper teeth stay with the skull.
    let teeth = part_deltas(lower, jaw);
    let chin_drop = {
        let lowest = body
            .positions
            .iter()
            .zip(&skin_jaw)
            .filter(|(p, _)| p.x.abs() < 0.01 && (1.44..1.47).contains(&p.y) && p.z > 0.13)
            .map(|(_, d)| d.y)
            .collect::<Vec<_>>();
        assert!(!lowest.is_empty());
        lowest.iter().sum::<f32>() / lowest.len() as f32
    };
    let front = asset.parts[lower]
        .positions
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.z.total_cmp(&b.1.z))
        .map(|(v, _)| v)
        .expect("teeth");
    let incisor_drop = teeth[front].y;
    eprintln!(
        "jawOpen: chin {:.1} mm, lower incisors {:.1} mm down",
        chin_drop * 1e3,
        incisor_drop * 1e3
    );
    assert!(chin_drop < -0.005, "the chin drops: {chin_drop}");
    assert!(
        (incisor_drop - chin_drop).abs() < 0.005,
        "the incisors drop with the chin: {incisor_drop} vs {chin_drop}"
    );
    assert_eq!(longest(&part_deltas(upper, jaw)), 0.0, "upper teeth stay");
    assert_eq!(
        longest(&part_deltas(lower, target("mouthSmileLeft"))),
        0.0,
        "a smile leaves the jaw"
    );
    // The eyes turn about their centres for eyeLook*, the left for Left alone.
    let (left_eye, right_eye) = {
        let (a, b) = (find("Eye", 0), find("Eye", 1));
        if asset.parts[a].positions[0].x > asset.parts[b].positions[0].x {
            (a, b)
        } else {
            (b, a)
        }
    };
    let look = target("eyeLookOutLeft");
    let eye = &asset.parts[left_eye].positions;
    let turned = part_deltas(left_eye, look);
    let centre = movemap_core::rig::parts::eye_centre(eye);
    assert!(longest(&turned) > 0.003, "the left eye turns");
    for (p, d) in eye.iter().zip(&turned) {
        let change = ((*p + *d - centre).length() - (*p - centre).length()).abs();
        assert!(
            change < 2e-4,
            "a turn keeps each vertex's distance from the centre: {change}"
        );
    }
    assert_eq!(longest(&part_deltas(right_eye, look)), 0.0);
    assert_eq!(
        longest(&part_deltas(left_eye, target("eyeBlinkLeft"))),
        0.0,
        "a blink leaves the eyeball"
    );
    // The lashes ride the lids they sit on.
    let blink = target("eyeBlinkLeft");
    let lash = part_deltas(lashes, blink);
    let skin_blink = part_deltas(skin, blink);
    let lid = longest(&skin_blink);
    let lash_max = longest(&lash);
    assert!(
        lash_max > 0.5 * lid && lash_max < 1.2 * lid,
        "lashes {lash_max} vs lid {lid}"
    );

    // The Khronos validator and three.js take it as it is.
    if let Some(report) = node_tool("validate.mjs", &[&p("rig.glb")]) {
        let report: Value = serde_json::from_str(report.trim()).expect("report");
        assert_eq!(
            (report["numErrors"].as_u64(), report["numWarnings"].as_u64()),
            (Some(0), Some(0)),
            "{report}"
        );
    }
    if let Some(seen) = node_tool("three_character.mjs", &[&p("rig.glb"), "jawOpen"]) {
        let seen: Value = serde_json::from_str(seen.trim()).expect("three.js");
        let meshes = seen["meshes"].as_array().expect("meshes");
        assert_eq!(meshes.len(), 7, "{seen}");
        assert!(
            meshes
                .iter()
                .all(|m| m["skinned"] == true && m["targets"] == 51),
            "{seen}"
        );
        assert!(
            meshes.iter().any(|m| m["textured"] == true),
            "the skin keeps its texture: {seen}"
        );
        let height = seen["size_m"][1].as_f64().expect("size");
        assert!((1.5..1.9).contains(&height), "life size: {height} m");
        let moved = seen["moved_m"].as_f64().expect("moved");
        assert!(
            (moved - f64::from(longest(&skin_jaw).max(longest(&teeth)))).abs() < 2e-3,
            "{moved}"
        );
        assert_eq!(seen["animations"], serde_json::json!(["Nod"]));
    }

    // Rigged again, the rig's targets are replaced where they are, not doubled.
    let out = rig(&[], &p("rig.glb"), &p("again.glb"));
    assert!(out.status.success(), "{}", text(&out.stderr));
    let (again, _) = glb_chunks(&dir.path().join("again.glb"));
    assert_eq!(
        again["meshes"][0]["extras"]["targetNames"],
        after["meshes"][0]["extras"]["targetNames"]
    );
    assert_eq!(
        again["meshes"][0]["primitives"][0]["targets"]
            .as_array()
            .map(Vec::len),
        Some(51)
    );
    assert!(
        dir.path().join("again.glb.json").exists(),
        "the head's frame beside the rig"
    );

    // A VRM comes back a VRM; a GLB cannot become one.
    let out = rig(&[], "assets/character/character.vrm", &p("rig.vrm"));
    assert!(out.status.success(), "{}", text(&out.stderr));
    let (vrm_before, _) = glb_chunks(&repo_root().join("assets/character/character.vrm"));
    let (vrm_after, _) = glb_chunks(&dir.path().join("rig.vrm"));
    assert_eq!(vrm_before["extensionsUsed"], vrm_after["extensionsUsed"]);
    let (meta_before, meta_after) = (
        &vrm_before["extensions"]["VRMC_vrm"],
        &vrm_after["extensions"]["VRMC_vrm"],
    );
    for key in ["specVersion", "meta", "humanoid"] {
        assert_eq!(meta_before[key], meta_after[key], "VRMC_vrm.{key}");
    }
    let expressions = &meta_after["expressions"];
    assert_eq!(expressions["preset"].as_object().map(|o| o.len()), Some(18));
    assert_eq!(
        expressions["custom"].as_object().map(|o| o.len()),
        Some(51),
        "perfect sync but TongueOut"
    );
    if let Some(seen) = node_tool(
        "three_vrm.mjs",
        &[&p("rig.vrm"), "happy", "JawOpen", "lookLeft"],
    ) {
        let seen: Value = serde_json::from_str(seen.trim()).expect("three-vrm");
        assert_eq!(
            seen["expressions"].as_array().map(Vec::len),
            Some(18 + 51),
            "{seen}"
        );
        assert_eq!(seen["humanoid"], 25);
        for expression in ["happy", "JawOpen", "lookLeft"] {
            let body = seen["reached"][expression]["Body"].as_f64().unwrap_or(0.0);
            assert!(
                body > 0.99,
                "{expression} reaches the body's targets: {seen}"
            );
            let eyes = seen["reached"][expression]["Eyes_1"]
                .as_f64()
                .unwrap_or(0.0);
            assert!(
                eyes > 0.99,
                "{expression} reaches the eyes' targets too: {seen}"
            );
        }
    }
    let out = rig(&[], "assets/character/character.glb", &p("nope.vrm"));
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("is not a VRM"),
        "{}",
        text(&out.stderr)
    );
    assert!(!dir.path().join("nope.vrm").exists());
    // NORMAL targets on every primitive with normals, valid glTF.
    let out = rig(
        &["--normal-targets"],
        "assets/character/character.glb",
        &p("normals.glb"),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let (normals, _) = glb_chunks(&dir.path().join("normals.glb"));
    for mesh in normals["meshes"].as_array().expect("meshes") {
        for primitive in mesh["primitives"].as_array().expect("primitives") {
            let targets = primitive["targets"].as_array().expect("targets");
            assert!(
                targets.iter().all(|t| t.get("NORMAL").is_some()),
                "{}",
                mesh["name"]
            );
        }
    }
    if let Some(report) = node_tool("validate.mjs", &[&p("normals.glb")]) {
        let report: Value = serde_json::from_str(report.trim()).expect("report");
        assert_eq!(report["numErrors"].as_u64(), Some(0), "{report}");
        assert_eq!(report["numWarnings"].as_u64(), Some(0), "{report}");
    }
    // Parts named on the command line win; a name the file lacks is refused.
    let out = rig(
        &["--part", "Eyelashes=still"],
        "assets/character/character.glb",
        &p("still.glb"),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("material \"Lashes\"): still"),
        "{}",
        text(&out.stderr)
    );
    // Two skin parts are rigged as one surface and split back.
    let out = rig(
        &["--part", "Eyelashes=skin"],
        "assets/character/character.glb",
        &p("two.glb"),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("on 14767 vertices"),
        "{}",
        text(&out.stderr)
    );
    let two = movemap_io::read_mesh(&dir.path().join("two.glb")).expect("two skins");
    assert_eq!(two.vertex_count(), rigged.vertex_count());
    let out = rig(
        &["--part", "Hat=follow"],
        "assets/character/character.glb",
        &p("hat.glb"),
    );
    assert!(!out.status.success());
    let message = text(&out.stderr);
    assert!(
        message.contains("--part Hat") && message.contains("Eyelashes"),
        "{message}"
    );
}

/// The largest per-pixel difference share of two RGB PNGs: the mean
/// absolute difference over all channels, 0–1.
fn mean_png_difference(a: &Path, b: &Path) -> f64 {
    let a = image::open(a).expect("png").to_rgb8();
    let b = image::open(b).expect("png").to_rgb8();
    assert_eq!(a.dimensions(), b.dimensions());
    let sum: u64 = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| u64::from(x.abs_diff(*y)))
        .sum();
    sum as f64 / (255.0 * a.as_raw().len() as f64)
}

#[test]
fn a_vrm0_avatar_facing_away_is_rigged_in_its_head_frame_with_no_clicks() {
    // VRM 0.x avatars face −z. The bundled one is the test character turned
    // 180° about y: its face and turn are found, it is rigged in its head's
    // frame, and its movements come back turned, the same as the frontal
    // VRM 1.0's (both with found anchors, so like is compared with like).
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).display().to_string();
    small_maps(dir.path());
    let rig = |input: &str, output: &str| {
        let out = movemap(&[
            "rig",
            "--maps",
            &p("maps.exr"),
            "--target",
            input,
            "-o",
            output,
        ]);
        let stderr = text(&out.stderr);
        assert!(out.status.success(), "{input}: {stderr}");
        eprintln!("{stderr}");
        stderr
    };
    let turned_log = rig("assets/character/character-vrm0.vrm", &p("turned.vrm"));
    rig("assets/character/character.vrm", &p("front.vrm"));
    assert!(
        turned_log.contains("turned"),
        "the turn found is reported: {turned_log}"
    );
    assert!(!turned_log.contains("warning"), "{turned_log}");
    // Its look-at turns the eye bones: the double turn is said, with the remedy.
    assert!(
        turned_log.contains("look-at also turns its eye bones")
            && turned_log.contains("--part Eyes=still"),
        "{turned_log}"
    );
    let anchors = std::fs::read(dir.path().join("turned.vrm.anchors.json")).expect("anchors");
    let head = movemap_io::anchors_json::parse_head_from_model(&anchors, Path::new("a.json"))
        .expect("parse")
        .expect("a turned head's frame");
    // 180° about y, exactly: the export's quarter turns are kept as they are.
    assert_eq!(
        head.rotation,
        [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]],
        "{head:?}"
    );

    // The same movements, turned: the body's vertices come in the same order.
    let turned = movemap_io::read_mesh(&dir.path().join("turned.vrm")).expect("read");
    let front = movemap_io::read_mesh(&dir.path().join("front.vrm")).expect("read");
    assert_eq!(turned.vertex_count(), front.vertex_count());
    assert_eq!(turned.morph_targets().len(), 51);
    let mut worst = vec![0.0f32; turned.vertex_count()];
    let mut longest = 0.0f32;
    for (a, b) in turned.morph_targets().iter().zip(front.morph_targets()) {
        assert_eq!(a.name, b.name);
        for (v, worst) in worst.iter_mut().enumerate() {
            let (d, e) = (a.position_deltas.get(v), b.position_deltas.get(v));
            *worst = worst.max((d - Vec3::new(-e.x, e.y, -e.z)).length());
            longest = longest.max(e.length());
        }
    }
    // The two VRMs' vertices agree to float rounding, and so do their rigs:
    // the default lookup's fit of the reference to the skin (closest points,
    // each slid along the skin by its relief, 10 solves) carries that into
    // micrometres (1.3 µm of 43 mm measured; the map lookup's rigs agree to
    // 1 µm). A slide by a gradient constant over each triangle tipped 209
    // vertices by 0.1–4 mm with the rounding, and before the relief a vertex
    // under the nose, where two parts of the reference meet, tipped so too.
    // With the second fit's pins at 3 times a match's weight (not 100), one
    // vertex of the 55k (13278) tips by 0.15 mm with the rounding. Held:
    // none by half a millimetre, at most 3 by 0.1 mm.
    let apart: Vec<usize> = (0..worst.len()).filter(|&v| worst[v] >= 1e-4).collect();
    let largest = worst.iter().copied().fold(0.0f32, f32::max);
    eprintln!(
        "turned vs frontal rig: worst {:.4} mm apart (largest move {:.1} mm)",
        largest * 1e3,
        longest * 1e3
    );
    assert!(longest > 0.01, "the frontal rig moves: {longest}");
    assert!(
        apart.len() <= 3 && largest < 5e-4,
        "{} vertices apart by ≥ 0.1 mm (worst {largest} m): {apart:?}",
        apart.len()
    );

    // Posed in the frame written beside it, the turned rig shows its face
    // as the frontal one does.
    for (rig, png) in [("turned.vrm", "turned.png"), ("front.vrm", "front.png")] {
        let frame = format!("{}.json", p(rig));
        let out = movemap(&[
            "pose",
            "--rig",
            &p(rig),
            "--emotion",
            "happiness",
            "--frame",
            &frame,
            "-o",
            &p(png),
        ]);
        assert!(out.status.success(), "{}", text(&out.stderr));
    }
    let difference = mean_png_difference(
        &dir.path().join("turned.png"),
        &dir.path().join("front.png"),
    );
    assert!(difference < 0.01, "posed renders differ by {difference}");

    // Still a VRM 0.x, its expressions in blendShapeMaster; what it bound kept.
    let (before, _) = glb_chunks(&repo_root().join("assets/character/character-vrm0.vrm"));
    let (after, _) = glb_chunks(&dir.path().join("turned.vrm"));
    for key in ["specVersion", "meta", "humanoid", "firstPerson"] {
        assert_eq!(
            before["extensions"]["VRM"][key], after["extensions"]["VRM"][key],
            "VRM.{key}"
        );
    }
    let groups = after["extensions"]["VRM"]["blendShapeMaster"]["blendShapeGroups"]
        .as_array()
        .expect("groups");
    let neutral: Vec<&Value> = groups
        .iter()
        .filter(|g| g["presetName"] == "neutral")
        .collect();
    assert_eq!(
        neutral.len(),
        1,
        "the avatar's own neutral kept, not doubled"
    );
    assert!(
        groups.iter().any(|g| g["presetName"] == "joy"),
        "{groups:?}"
    );
    if let Some(report) = node_tool("validate.mjs", &[&p("turned.vrm")]) {
        let report: Value = serde_json::from_str(report.trim()).expect("report");
        // The one warning every VRM 0.x has: `VRM` has no vendor prefix.
        assert_eq!(
            (report["numErrors"].as_u64(), report["numWarnings"].as_u64()),
            (Some(0), Some(1)),
            "{report}"
        );
    }
    if let Some(seen) = node_tool("three_vrm.mjs", &[&p("turned.vrm"), "happy", "aa", "blink"]) {
        let seen: Value = serde_json::from_str(seen.trim()).expect("three-vrm");
        assert_eq!(seen["version"], "0", "{seen}");
        assert_eq!(seen["humanoid"], 25);
        for expression in ["happy", "aa", "blink"] {
            let body = seen["reached"][expression]["Body"].as_f64().unwrap_or(0.0);
            assert!(body > 0.5, "{expression} reaches the body: {seen}");
        }
    }
}

#[test]
fn a_draco_compressed_character_is_rigged_and_written_plain() {
    // The test character as `gltf-transform draco` writes it (139 KB from
    // 971 KB): decoded in process, rigged with no clicks, written back
    // uncompressed, and its rig the plain character's within Draco's
    // quantization.
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).display().to_string();
    small_maps(dir.path());
    for (input, output) in [
        ("assets/character/character-draco.glb", "draco.glb"),
        ("assets/character/character.glb", "plain.glb"),
    ] {
        let out = movemap(&[
            "rig",
            "--maps",
            &p("maps.exr"),
            "--target",
            input,
            "-o",
            &p(output),
        ]);
        assert!(out.status.success(), "{input}: {}", text(&out.stderr));
    }
    let (doc, _) = glb_chunks(&dir.path().join("draco.glb"));
    assert!(!doc.to_string().contains("KHR_draco_mesh_compression"));
    let draco = read_gltf_asset(&dir.path().join("draco.glb")).expect("read");
    let plain = read_gltf_asset(&dir.path().join("plain.glb")).expect("read");
    // The skin's jawOpen, vertex by vertex (Draco reordered the vertices:
    // each is matched to the plain body's nearest).
    let jaw = |path: &str| {
        let mesh = movemap_io::read_mesh(&dir.path().join(path)).expect("mesh");
        let k = mesh
            .morph_targets()
            .iter()
            .position(|t| t.name == "jawOpen")
            .expect("jawOpen");
        let body = read_gltf_asset(&dir.path().join(path))
            .expect("asset")
            .parts[0]
            .positions
            .len();
        let moves: Vec<Vec3> = (0..body)
            .map(|v| mesh.morph_targets()[k].position_deltas.get(v))
            .collect();
        (mesh.positions()[..body].to_vec(), moves)
    };
    assert_eq!(draco.parts.len(), plain.parts.len());
    let (draco_at, draco_moves) = jaw("draco.glb");
    let (plain_at, plain_moves) = jaw("plain.glb");
    let longest = plain_moves
        .iter()
        .map(|d| d.length())
        .fold(0.0f32, f32::max);
    let mut total = 0.0f32;
    for (p, d) in draco_at.iter().zip(&draco_moves) {
        let nearest = (0..plain_at.len())
            .min_by(|a, b| {
                (plain_at[*a] - *p)
                    .length_squared()
                    .total_cmp(&(plain_at[*b] - *p).length_squared())
            })
            .expect("vertices");
        total += (*d - plain_moves[nearest]).length();
    }
    let mean = total / draco_at.len() as f32;
    eprintln!(
        "Draco vs plain jawOpen: mean {:.3} mm apart (largest move {:.1} mm)",
        mean * 1e3,
        longest * 1e3
    );
    assert!(longest > 0.005, "jawOpen moves: {longest} m");
    assert!(mean < 0.02 * longest, "{mean} m apart on average");
    if let Some(report) = node_tool("validate.mjs", &[&p("draco.glb")]) {
        let report: Value = serde_json::from_str(report.trim()).expect("report");
        assert_eq!(
            (report["numErrors"].as_u64(), report["numWarnings"].as_u64()),
            (Some(0), Some(0)),
            "{report}"
        );
    }
}

#[test]
fn a_part_named_as_a_mouth_socket_moves_its_floor_with_the_jaw() {
    // The test character's tongue renamed "Mouth socket": found as a mouth
    // cavity (not as a tongue, which moves wholly with the jaw), each vertex
    // taking the jaw's motion times its height's share against the mouth line.
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).display().to_string();
    small_maps(dir.path());
    let bytes = std::fs::read(repo_root().join("assets/character/character.glb")).expect("read");
    let renamed = glb::edit_glb_json(&bytes, |doc| {
        for m in doc["materials"].as_array_mut().expect("materials") {
            if m["name"] == "Tongue" {
                m["name"] = serde_json::json!("Mouth socket");
            }
        }
    });
    std::fs::write(dir.path().join("socket.glb"), renamed).expect("write");
    let rig = |input: &str, output: &str| {
        let out = movemap(&[
            "rig",
            "--maps",
            &p("maps.exr"),
            "--reference-anchors",
            "assets/ict/anchors.json",
            "--target",
            input,
            "--target-anchors",
            "assets/character/anchors.json",
            "-o",
            output,
        ]);
        let stderr = text(&out.stderr);
        assert!(out.status.success(), "{stderr}");
        stderr
    };
    let log = rig(&p("socket.glb"), &p("socket-rig.glb"));
    assert!(
        log.contains("material \"Mouth socket\"): mouth"),
        "found as a cavity: {log}"
    );
    rig("assets/character/character.glb", &p("tongue-rig.glb"));
    let part_deltas = |path: &str| {
        let asset = read_gltf_asset(&dir.path().join(path)).expect("asset");
        let mesh = movemap_io::read_mesh(&dir.path().join(path)).expect("mesh");
        let k = mesh
            .morph_targets()
            .iter()
            .position(|t| t.name == "jawOpen")
            .expect("jawOpen");
        // The tongue is the sixth primitive of the scene (Body, two eyes,
        // two rows of teeth, tongue).
        let start: usize = asset.parts[..5].iter().map(|p| p.positions.len()).sum();
        let n = asset.parts[5].positions.len();
        let moves: Vec<Vec3> = (start..start + n)
            .map(|v| mesh.morph_targets()[k].position_deltas.get(v))
            .collect();
        (asset.parts[5].positions.clone(), moves)
    };
    let (at, cavity) = part_deltas("socket-rig.glb");
    let (_, jaw) = part_deltas("tongue-rig.glb");
    let anchors =
        movemap_io::anchors_json::read_anchors(&repo_root().join("assets/character/anchors.json"))
            .expect("anchors");
    let (l, r) = (anchors.points["lips.00"], anchors.points["lips.02"]);
    let mouth = movemap_core::rig::parts::MouthLine {
        y: ((l.y + r.y) / 2.0) as f32,
        width: (l - r).length() as f32,
    };
    let mut worst = 0.0f32;
    for ((p, c), j) in at.iter().zip(&cavity).zip(&jaw) {
        let expected = *j * movemap_core::rig::parts::cavity_weight(p.y, mouth);
        worst = worst.max((*c - expected).length());
    }
    let longest = jaw.iter().map(|d| d.length()).fold(0.0f32, f32::max);
    assert!(
        longest > 0.003,
        "the tongue moves with the jaw: {longest} m"
    );
    assert!(
        worst < 1e-5,
        "{worst} m from the jaw's motion times the share"
    );
}
