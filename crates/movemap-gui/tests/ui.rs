//! Headless UI tests (egui_kittest on a software Vulkan driver): the bundled
//! demo project is loaded, driven through its widgets, and compared with
//! what the library and `movemap pose` compute. Snapshot references live in
//! `tests/snapshots/` (`UPDATE_SNAPSHOTS=1` rewrites them; never in CI).

use std::path::{Path, PathBuf};

use egui_kittest::kittest::Queryable;
use egui_kittest::{Harness, SnapshotOptions};
use movemap_core::glam::{DVec2, Vec3};
use movemap_gui::{MovemapApp, StartOptions, View};

fn demo_project() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/demo.movemap.json")
}

fn harness(open: &Path, config: &Path) -> Harness<'static, MovemapApp> {
    let start = StartOptions {
        open: Some(open.to_path_buf()),
        config_dir: Some(config.to_path_buf()),
        autosave_s: Some(3600.0),
        ..StartOptions::default()
    };
    let mut harness = Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .wgpu()
        .build_eframe(move |cc| MovemapApp::new(cc, start));
    harness.state_mut().wait_for_jobs();
    harness.run();
    assert!(
        harness.state().errors().is_empty(),
        "errors: {:?}",
        harness.state().errors()
    );
    assert!(harness.state().session().is_some(), "the project loaded");
    harness
}

fn channel(app: &MovemapApp, name: &str) -> usize {
    let session = app.session().expect("session");
    session
        .channel_names
        .iter()
        .position(|n| n == name)
        .unwrap_or_else(|| panic!("no channel {name}"))
}

#[test]
fn an_au_slider_moves_the_mesh_as_movemap_pose_says() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    assert_eq!(harness.state().view(), View::Synthesis);
    let neutral: Vec<Vec3> = harness.state().session().expect("session").posed.clone();

    harness
        .get_by_role_and_label(egui::Role::Slider, "AU12")
        .set_value_accesskit(0.8);
    harness.run();

    let app = harness.state();
    let au12 = channel(app, "AU12");
    let session = app.session().expect("session");
    assert!((session.weights[au12] - 0.8).abs() < 1e-6);
    assert!(session
        .weights
        .iter()
        .enumerate()
        .all(|(k, w)| k == au12 || *w == 0.0));

    // What `movemap pose --weights AU12=0.8` computes on the exported rig:
    // base + 0.8 × the AU12 morph target, read back from the GLB.
    let dir = tempfile::tempdir().expect("tempdir");
    let glb = dir.path().join("rig.glb");
    let rig = session.rigged_mesh().expect("rigged");
    movemap_io::write_mesh(&glb, &rig, &movemap_io::WriteOptions::default()).expect("write");
    // The GLB is in metres; back in the session's unit to compare.
    let mut back = movemap_io::read_mesh(&glb).expect("read");
    assert!(back.convert_unit(rig.unit()));
    let target = back.morph_target("AU12").expect("AU12 target");
    let mut moved = 0;
    for (k, ((p, base), d)) in session
        .posed
        .iter()
        .zip(back.positions())
        .zip(target.position_deltas.iter())
        .enumerate()
    {
        let expected = *base + d * 0.8;
        assert!(
            (*p - expected).length() < 1e-4,
            "vertex {k}: shown {p}, pose says {expected}"
        );
        if (*p - neutral[k]).length() > 1e-3 {
            moved += 1;
        }
    }
    // The smile moves the mouth corners and cheeks (MakeHuman, dm: > 0.1 mm).
    assert!(moved > 100, "{moved} vertices moved");
}

#[test]
fn dragging_an_anchor_refits_the_warp_and_the_blend_and_undo_restores_it() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    harness.get_by_label("Align").click();
    harness.run();
    assert_eq!(harness.state().view(), View::Align);

    let alignment = |h: &Harness<MovemapApp>| {
        let a = &h.state().session().expect("session").alignment;
        (
            a.target_px["lips.00"],
            a.warp
                .as_ref()
                .expect("warp")
                .apply(DVec2::new(256.0, 300.0)),
            a.blend.as_ref().expect("blend").pixels.clone(),
        )
    };
    let (before_px, before_warp, before_blend) = alignment(&harness);
    let centre = harness
        .get_by_label("target anchor lips.00")
        .rect()
        .center();
    harness.drag_at(centre);
    harness.step();
    harness.hover_at(centre + egui::vec2(12.0, 6.0));
    harness.step();
    harness.drop_at(centre + egui::vec2(12.0, 6.0));
    // One frame takes the action in; a job it starts is waited for, not
    // raced by `run` (which would count its repaints as unsettled frames).
    harness.step();
    harness.state_mut().wait_for_jobs();
    harness.run();

    let (after_px, after_warp, after_blend) = alignment(&harness);
    let moved = after_px - before_px;
    assert!(moved.x > 5.0 && moved.y > 2.0, "anchor moved by {moved}");
    assert!(
        (after_warp - before_warp).length() > 0.01,
        "the warp changed"
    );
    let changed = before_blend
        .iter()
        .zip(&after_blend)
        .filter(|(a, b)| a != b)
        .count();
    assert!(changed > 500, "{changed} blend pixels changed");
    assert!(harness.state().is_dirty());

    harness.state_mut().undo();
    harness.state_mut().wait_for_jobs();
    harness.run();
    let (undone_px, undone_warp, undone_blend) = alignment(&harness);
    assert_eq!(undone_px, before_px);
    assert!((undone_warp - before_warp).length() < 1e-9);
    assert!(undone_blend == before_blend);
}

#[test]
fn save_and_reopen_give_the_same_state() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    {
        let app = harness.state_mut();
        let au1 = channel(app, "AU1");
        app.set_weight(au1, 0.35);
        let mut anchors = app.anchor_state();
        if let Some(p) = anchors.target_px.get_mut("brow_l.03") {
            *p += DVec2::new(1.5, -2.0);
        }
        app.edit_anchors(anchors);
        app.wait_for_jobs();
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("saved.movemap.json");
    harness.state_mut().save_as(&path);
    assert!(!harness.state().is_dirty() && harness.state().errors().is_empty());

    let reopened = self::harness(&path, config.path());
    let (a, b) = (harness.state(), reopened.state());
    let (sa, sb) = (a.session().expect("a"), b.session().expect("b"));
    assert_eq!(sa.weights, sb.weights);
    assert_eq!(sa.alignment.target_px.len(), sb.alignment.target_px.len());
    for (name, p) in &sa.alignment.target_px {
        let q = sb.alignment.target_px[name];
        assert!((*p - q).length() < 1e-6, "{name}: {p} vs {q}");
    }
    for (name, p) in &sa.alignment.reference_px {
        assert!(
            (*p - sb.alignment.reference_px[name]).length() < 1e-6,
            "{name}"
        );
    }
    assert_eq!(sa.posed.len(), sb.posed.len());
    for (p, q) in sa.posed.iter().zip(&sb.posed) {
        assert!((*p - *q).length() < 1e-5);
    }
    assert_eq!(
        sa.current_project().to_json(&path),
        sb.current_project().to_json(&path)
    );
    // The reopened project is in the recent files.
    assert_eq!(
        b.recent_files().first(),
        Some(&std::path::absolute(&path).expect("abs"))
    );
}

#[test]
fn a_crash_leaves_an_autosave_that_is_offered_for_recovery() {
    let config = tempfile::tempdir().expect("tempdir");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("p.movemap.json");
    // The demo's relative paths point into assets/: write it absolute.
    let project = movemap_gui::project::Project::read(&demo_project()).expect("demo");
    project.save(&path).expect("save");
    let mut harness = harness(&path, config.path());
    {
        let app = harness.state_mut();
        let au4 = channel(app, "AU4");
        app.set_weight(au4, 0.5);
        assert!(app.is_dirty());
        app.autosave();
    }
    drop(harness); // the "crash": no save
    let mut reopened = self::harness(&path, config.path());
    assert!(reopened.state().recovery().is_some(), "recovery offered");
    reopened.get_by_label("Recover").click();
    reopened.step();
    reopened.state_mut().wait_for_jobs();
    reopened.run();
    let app = reopened.state();
    let au4 = channel(app, "AU4");
    assert_eq!(app.session().expect("session").weights[au4], 0.5);
    assert!(app.is_dirty());
}

#[test]
fn bad_files_show_an_error_in_the_window() {
    let config = tempfile::tempdir().expect("tempdir");
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("bad.movemap.json");
    std::fs::write(&bad, "{\"format\": \"movemap-project\", \"version\": 1,").expect("write");
    let start = StartOptions {
        open: Some(bad.clone()),
        config_dir: Some(config.path().to_path_buf()),
        autosave_s: None,
        ..StartOptions::default()
    };
    let mut harness = Harness::builder()
        .with_size(egui::vec2(900.0, 400.0))
        .wgpu()
        .build_eframe(move |cc| MovemapApp::new(cc, start));
    harness.run();
    let errors = &harness.state().errors();
    assert_eq!(errors.len(), 1);
    assert!(
        errors[0].contains("bad.movemap.json") && errors[0].contains("line 1"),
        "{errors:?}"
    );
    harness.get_by_label_contains("bad.movemap.json");

    // A mesh that does not exist: the load job fails, the window says why.
    harness.state_mut().open(&dir.path().join("missing.obj"));
    harness.state_mut().wait_for_jobs();
    harness.run();
    let errors = &harness.state().errors();
    assert!(
        errors.iter().any(|e| e.contains("missing.obj")),
        "{errors:?}"
    );
}

fn snapshot_options() -> SnapshotOptions {
    // Same software driver run to run; a few pixels of slack for antialiasing.
    SnapshotOptions::default().max_failed_pixels(8)
}

#[test]
fn snapshots_of_each_view() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    harness
        .get_by_role_and_label(egui::Role::Slider, "AU27")
        .set_value_accesskit(0.7);
    harness.run();
    harness.snapshot_options("synthesis", &snapshot_options());
    harness.get_by_label("Align").click();
    harness.run();
    harness.snapshot_options("align", &snapshot_options());
    harness.get_by_label("Maps").click();
    harness.run();
    harness
        .get_by_label_contains("mouthSmile_L")
        .click_accesskit();
    harness.run();
    let app = harness.state();
    assert_eq!(app.maps_channel(), channel(app, "mouthSmile_L"));
    harness.snapshot_options("maps", &snapshot_options());
}

#[test]
fn an_openface_csv_plays_on_the_timeline() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    let csv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/openface/OpenFace_Test.csv");
    harness.state_mut().load_track(&csv).expect("track");
    harness.run();
    let track = harness.state().synthesis().track.clone().expect("track");
    let last = track.times_s.len() - 1;
    let t = track.times_s[last];
    harness
        .get_by_role_and_label(egui::Role::Slider, "time (s)")
        .set_value_accesskit(t);
    harness.run();
    let app = harness.state();
    let session = app.session().expect("session");
    let expected =
        movemap_gui::views::synthesis::track_weights(&track, last, &session.channel_names);
    assert_eq!(session.weights, expected);
    // AU12 of the last frame reached the mouth corners' channel.
    let k = track
        .names
        .iter()
        .position(|a| a == "AU12")
        .expect("AU12 column");
    assert!((session.weights[channel(app, "AU12")] - track.intensities[last][k]).abs() < 1e-6);
}

#[test]
fn a_template_fills_all_target_anchors_of_a_known_topology() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    let committed = harness
        .state()
        .session()
        .expect("session")
        .alignment
        .target_px
        .clone();
    harness.get_by_label("Align").click();
    harness.run();
    {
        let app = harness.state_mut();
        let mut anchors = app.anchor_state();
        anchors.target_px.clear();
        app.edit_anchors(anchors);
    }
    harness.run();
    assert!(harness
        .state()
        .session()
        .expect("session")
        .alignment
        .warp
        .is_none());
    harness
        .get_by_label("Fill target anchors from a template")
        .click();
    // One frame takes the action in; a job it starts is waited for, not
    // raced by `run` (which would count its repaints as unsettled frames).
    harness.step();
    harness.state_mut().wait_for_jobs();
    let app = harness.state();
    assert!(app.errors().is_empty(), "{:?}", app.errors());
    let placed = &app.session().expect("session").alignment.target_px;
    assert_eq!(placed.len(), 110);
    for (name, p) in &committed {
        let q = placed[name];
        assert!(
            (*p - q).length() < 1e-3,
            "{name}: committed {p}, template {q}"
        );
    }
    assert!(app.session().expect("session").alignment.warp.is_some());
}

#[test]
fn detect_finds_the_anchors_of_both_faces_in_one_undo_step() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    let before = harness.state().anchor_state();
    harness.get_by_label("Align").click();
    harness.run();
    harness.get_by_label("Detect anchors on both faces").click();
    harness.step();
    harness.state_mut().wait_for_jobs();
    let app = harness.state();
    assert!(app.errors().is_empty(), "{:?}", app.errors());
    let alignment = &app.session().expect("session").alignment;
    // 100 on each side (no neck), the eyes close to the committed ones
    // (placed from the templates): within 2 % of the target frame.
    assert_eq!(alignment.reference_px.len(), 100);
    assert_eq!(alignment.target_px.len(), 100);
    assert!(alignment.warp.is_some(), "{:?}", alignment.warp_error);
    let size = app
        .session()
        .expect("session")
        .target
        .as_ref()
        .expect("target")
        .frame
        .size_px[0] as f64;
    for (name, p) in &alignment.target_px {
        if name.starts_with("eye_") {
            let q = before.target_px[name];
            assert!(
                (*p - q).length() < 0.02 * size,
                "{name}: found {p}, committed {q}"
            );
        }
    }
    // One undo brings both sides back.
    harness.state_mut().undo();
    harness.run();
    let after = harness.state().anchor_state();
    assert_eq!(after.reference_px, before.reference_px);
    assert_eq!(after.target_px, before.target_px);
}

/// The demo project's rig, then `option` chosen in the align view's combo
/// box `combo` and the re-rig waited for.
fn rig_then_choose(
    harness: &mut Harness<'static, MovemapApp>,
    combo: &str,
    option: &str,
) -> movemap_core::rig::Rig {
    let rig = harness
        .state()
        .session()
        .expect("session")
        .rig
        .clone()
        .expect("rig");
    harness.get_by_label("Align").click();
    harness.run();
    harness.get_by_label(combo).click();
    harness.run();
    harness.get_by_label(option).click();
    // One frame takes the action in; a job it starts is waited for, not
    // raced by `run` (which would count its repaints as unsettled frames).
    harness.step();
    harness.state_mut().wait_for_jobs();
    harness.run();
    rig
}

#[test]
fn choosing_the_surface_lookup_rerigs_the_target() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    let registered_rig = rig_then_choose(&mut harness, "lookup", "surface (3D)");
    let app = harness.state();
    let session = app.session().expect("session");
    assert_eq!(
        session.project.settings.lookup,
        movemap_gui::project::Lookup::Surface
    );
    let surface_rig = session.rig.as_ref().expect("rig");
    assert_ne!(&registered_rig, surface_rig, "a new rig");
    // It is the rig the library makes with the surface lookup.
    let expected = session.build_rig().expect("rig").expect("some");
    assert_eq!(&expected, surface_rig);
    assert!(app.is_dirty());
}

#[test]
fn choosing_the_map_lookup_rerigs_the_target_as_the_cli_does() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    // The demo project, as `movemap rig`, uses the registered lookup.
    assert_eq!(
        harness
            .state()
            .session()
            .expect("session")
            .project
            .settings
            .lookup,
        movemap_gui::project::Lookup::Registered
    );
    let registered_rig = rig_then_choose(&mut harness, "lookup", "map (paper)");
    let app = harness.state();
    assert!(app.errors().is_empty(), "{:?}", app.errors());
    let session = app.session().expect("session");
    assert_eq!(
        session.project.settings.lookup,
        movemap_gui::project::Lookup::Map
    );
    let map_rig = session.rig.as_ref().expect("rig");
    assert_ne!(&registered_rig, map_rig, "a new rig");
    // The library's map rig of the same target on the same anchors.
    let expected = session.build_rig().expect("rig").expect("some");
    assert_eq!(&expected, map_rig);
}

#[test]
fn unit_vectors_rescale_every_movement_by_the_units_over_the_face_scale() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    // Channels whose lids were held where they meet (in either rig) scale
    // about the eyes by the hold, not by the vectors alone.
    let held = |harness: &Harness<'static, MovemapApp>| -> Vec<String> {
        let session = harness.state().session().expect("session");
        let report = session.rig_report.as_ref().expect("report");
        report.lids_held.iter().map(|(n, _)| n.clone()).collect()
    };
    let mut lids_held = held(&harness);
    let face_scale_rig = rig_then_choose(&mut harness, "vectors", "units (physical length)");
    lids_held.extend(held(&harness));
    let app = harness.state();
    let session = app.session().expect("session");
    assert_eq!(
        session.project.settings.vectors,
        movemap_gui::project::Vectors::Units
    );
    let units_rig = session.rig.as_ref().expect("rig");
    // The MakeHuman head is in dm, the reference in cm: units alone give
    // 0.1; the face scale is the faces' size ratio by their feature anchors,
    // and the default vectors draw it toward 0.1 (`movement_scale`), so
    // every vector changes by 0.1 / that.
    let target = session.target.as_ref().expect("target");
    let pairs = session.alignment.pairs.as_ref().expect("pairs");
    let face_scale = movemap_core::align::warp::warp_scale(
        &session.reference.maps.frame,
        &target.frame,
        session.alignment.warp.as_ref().expect("warp"),
        pairs.face_scale_px(),
    );
    let unit_ratio =
        movemap_core::align::warp::unit_ratio(&session.reference.maps.frame, &target.frame);
    assert!(
        unit_ratio.is_some_and(|r| (r - 0.1).abs() < 1e-12),
        "{unit_ratio:?}"
    );
    let moved = movemap_core::align::warp::movement_scale(
        movemap_core::align::warp::VectorMode::Similarity,
        face_scale,
        unit_ratio,
        movemap_core::align::warp::FACE_SCALE_SHARE,
    );
    let expected = (0.1 / moved) as f32;
    assert!(
        (expected - 1.0).abs() > 0.02,
        "the two scales differ: {expected}"
    );
    let n = units_rig.vertex_count;
    let mut compared = 0;
    for (a, b) in face_scale_rig.channels.iter().zip(&units_rig.channels) {
        // A jaw channel's mouth cavity takes the jaw's rigid motion fitted
        // to the chin, whose turn does not scale with it exactly.
        if movemap_core::rig::parts::channel_motion(&a.name)
            == movemap_core::rig::parts::ChannelMotion::Jaw
            || lids_held.contains(&a.name)
        {
            continue;
        }
        let (a, b) = (a.to_dense(n), b.to_dense(n));
        for (x, y) in a.iter().zip(&b) {
            if x.length() > 1e-3 {
                assert!(
                    (*y - *x * expected).length() <= 1e-3 * x.length() + 1e-5,
                    "{x} → {y}, expected × {expected}"
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 10_000, "{compared} moving vertices compared");
}

#[test]
fn the_placement_rule_assistant_places_a_group_from_four_clicks() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    harness.get_by_label("Align").click();
    harness.run();
    let before = harness
        .state()
        .session()
        .expect("session")
        .alignment
        .target_px
        .clone();
    // Screen position of a target pixel, from two anchors' widgets.
    let (a, b) = ("face.00", "face.02");
    let (sa, sb) = (
        harness
            .get_by_label(&format!("target anchor {a}"))
            .rect()
            .center(),
        harness
            .get_by_label(&format!("target anchor {b}"))
            .rect()
            .center(),
    );
    let (pa, pb) = (before[a], before[b]);
    let scale = (sb.x - sa.x) as f64 / (pb.x - pa.x);
    let screen = |p: DVec2| {
        egui::pos2(
            sa.x + ((p.x - pa.x) * scale) as f32,
            sa.y + ((p.y - pa.y) * scale) as f32,
        )
    };
    // Hide the group's own anchors so the clicks land on the image.
    harness.get_by_label("eye_l (16)").click();
    harness.run();
    harness.get_by_label("Place by the rule…").click();
    harness.run();
    for k in 0..4 {
        let at = screen(before[&format!("eye_l.{k:02}")]);
        harness.hover_at(at);
        harness.step();
        harness.drag_at(at);
        harness.step();
        harness.drop_at(at);
        // The fourth click places the group and starts a re-rig: step, then wait.
        harness.step();
        harness.state_mut().wait_for_jobs();
    }
    harness.run();
    let app = harness.state();
    assert!(app.errors().is_empty(), "{:?}", app.errors());
    let after = &app.session().expect("session").alignment.target_px;
    let px = 1.0 / scale; // one screen point, in image pixels
    for k in 0..4 {
        let name = format!("eye_l.{k:02}");
        assert!(
            (after[&name] - before[&name]).length() <= px,
            "{name}: clicked extreme"
        );
    }
    // The 12 crossings lie on the curve through the clicked extremes, near
    // the template's own (which follow the landmark ring).
    let extremes: Vec<DVec2> = (0..4).map(|k| after[&format!("eye_l.{k:02}")]).collect();
    let curve = movemap_core::align::placement::closed_curve(&extremes, 400);
    for k in 4..16 {
        let name = format!("eye_l.{k:02}");
        let p = after[&name];
        let off = curve
            .iter()
            .map(|q| (*q - p).length())
            .fold(f64::INFINITY, f64::min);
        assert!(off < 0.5, "{name} is {off:.2} px off the curve");
        assert!(
            (p - before[&name]).length() < 4.0,
            "{name} moved {:.2} px",
            (p - before[&name]).length()
        );
    }
    assert!(app.can_undo());
}

#[test]
fn opening_a_mesh_starts_a_project_that_a_template_rigs() {
    let config = tempfile::tempdir().expect("tempdir");
    let mesh = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/mediapipe/canonical_face_model.obj");
    let start = StartOptions {
        config_dir: Some(config.path().to_path_buf()),
        ..StartOptions::default()
    };
    let mut harness = Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .wgpu()
        .build_eframe(move |cc| MovemapApp::new(cc, start));
    // The canonical face's OBJ records no unit: it is in centimetres.
    harness
        .state_mut()
        .open_with_unit(&mesh, Some(movemap_core::LengthUnit::Centimetre));
    harness.state_mut().wait_for_jobs();
    harness.run();
    let app = harness.state();
    assert!(app.errors().is_empty(), "{:?}", app.errors());
    assert!(
        app.project_path().is_none() && app.is_dirty(),
        "an unsaved new project"
    );
    assert_eq!(app.view(), View::Align, "no anchors yet: the align view");
    let session = app.session().expect("session");
    assert_eq!(
        session.target.as_ref().expect("target").mesh.vertex_count(),
        468
    );
    assert!(session.alignment.warp.is_none() && session.rig.is_none());
    harness
        .get_by_label("Fill target anchors from a template")
        .click();
    // One frame takes the action in; a job it starts is waited for, not
    // raced by `run` (which would count its repaints as unsettled frames).
    harness.step();
    harness.state_mut().wait_for_jobs();
    harness.run();
    let app = harness.state();
    assert!(app.errors().is_empty(), "{:?}", app.errors());
    let session = app.session().expect("session");
    assert_eq!(
        session.alignment.target_px.len(),
        100,
        "MediaPipe has no neck anchors"
    );
    assert!(session.rig.is_some(), "rigged after the template");
}

#[test]
fn a_vrm_avatar_opens_as_a_new_project_for_its_meshes() {
    let config = tempfile::tempdir().expect("tempdir");
    let avatar =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/character/character-vrm0.vrm");
    let start = StartOptions {
        config_dir: Some(config.path().to_path_buf()),
        ..StartOptions::default()
    };
    let mut harness = Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .wgpu()
        .build_eframe(move |cc| MovemapApp::new(cc, start));
    harness.state_mut().open(&avatar);
    harness.state_mut().wait_for_jobs();
    harness.run();
    let app = harness.state();
    assert!(app.errors().is_empty(), "{:?}", app.errors());
    assert!(app.project_path().is_none() && app.is_dirty());
    let target = app
        .session()
        .expect("session")
        .target
        .as_ref()
        .expect("target");
    let asset = movemap_io::read_mesh(&avatar).expect("the avatar as a mesh");
    assert_eq!(target.mesh.vertex_count(), asset.vertex_count());
    // Every part in its material's colours: the eyes' white, the tongue's red.
    assert!(target.is_character_asset());
    assert!(
        target.character.is_none(),
        "no anchors: parts not told apart yet"
    );
    let colours = target.colours.as_ref().expect("colours");
    assert_eq!(colours.len(), target.mesh.vertex_count());
    assert!(
        colours.contains(&[246, 246, 243]),
        "Eye's base colour 0.92, 0.92, 0.90 in sRGB"
    );
    assert!(
        colours.contains(&[225, 160, 166]),
        "Tongue's 0.75, 0.35, 0.38"
    );
}

#[test]
fn detect_tells_a_characters_parts_apart_and_exports_it_whole() {
    // The VRM 0.x test character faces −z: Detect finds its face and turn,
    // loads it again standing in its head frame with its parts told apart,
    // rigs the skin and moves the eyes, teeth, tongue and lashes with it;
    // the export is the whole avatar with its expressions.
    use movemap_core::rig::parts::PartRole;
    let dir = tempfile::tempdir().expect("tempdir");
    let avatar =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/character/character-vrm0.vrm");
    let mut harness = detected(&avatar, dir.path());
    let app = harness.state();
    let session = app.session().expect("session");
    let target = session.target.clone().expect("target");
    let character = target.character.as_ref().expect("parts told apart");
    let roles = &character.character.roles;
    let asset = &character.character.asset;
    let role_of = |name: &str| {
        let k = asset
            .parts
            .iter()
            .position(|p| p.label().contains(name))
            .unwrap_or_else(|| panic!("no part {name}"));
        (k, roles[k])
    };
    assert_eq!(role_of("\"Skin\"").1, PartRole::Skin);
    assert_eq!(role_of("\"Tongue\"").1, PartRole::Jaw);
    assert_eq!(role_of("\"Lashes\"").1, PartRole::Follow);
    assert_eq!(roles.iter().filter(|r| **r == PartRole::Eye).count(), 2);
    assert!(target.turn.is_some(), "found facing −z");
    // The frame is fitted to the head, not the whole body.
    let frame_width_m = target.frame.size_px[0] as f64 / target.frame.pixel_from_model[0][0];
    assert!(frame_width_m < 0.5, "frame {frame_width_m} m wide");

    // Posed: jawOpen carries the tongue down with the chin, the upper
    // teeth stay; eyeLookOut_L turns the left eye and not the right.
    let neutral = target.mesh.positions().to_vec();
    let range = |k: usize| {
        let start = character.part_starts[k] as usize;
        start..start + asset.parts[k].positions.len()
    };
    let of_role = |role: PartRole| -> Vec<std::ops::Range<usize>> {
        (0..roles.len())
            .filter(|k| roles[*k] == role)
            .map(range)
            .collect()
    };
    let tongue = range(role_of("\"Tongue\"").0);
    let skull = of_role(PartRole::Skull);
    assert!(!skull.is_empty(), "the upper teeth");
    let mut eyes = of_role(PartRole::Eye);
    let eye_x =
        |r: &std::ops::Range<usize>| r.clone().map(|v| neutral[v].x).sum::<f32>() / r.len() as f32;
    // The subject's left is +x in the head frame.
    eyes.sort_by(|a, b| eye_x(b).total_cmp(&eye_x(a)));
    let (left_eye, right_eye) = (eyes[0].clone(), eyes[1].clone());
    let skin_part = role_of("\"Skin\"").0;
    let jaw_open = channel(app, "jawOpen");
    let look_out = channel(app, "eyeLookOut_L");
    let moved = |app: &MovemapApp, r: &std::ops::Range<usize>| {
        let posed = &app.session().expect("session").posed;
        r.clone()
            .map(|v| (posed[v] - neutral[v]).length())
            .fold(0.0f32, f32::max)
    };
    harness.state_mut().set_weight(jaw_open, 1.0);
    let tongue_moved = moved(harness.state(), &tongue);
    assert!(tongue_moved > 0.005, "tongue {tongue_moved} m");
    for r in &skull {
        assert_eq!(moved(harness.state(), r), 0.0, "upper teeth stay");
    }
    harness.state_mut().set_weight(jaw_open, 0.0);
    harness.state_mut().set_weight(look_out, 1.0);
    assert!(
        moved(harness.state(), &left_eye) > 0.001,
        "the left eye turns"
    );
    assert_eq!(
        moved(harness.state(), &right_eye),
        0.0,
        "the right eye stays"
    );
    harness.state_mut().set_weight(look_out, 0.0);
    // Seen in the viewport: the avatar's parts in their colours, mouth open.
    harness.state_mut().set_weight(jaw_open, 0.6);
    harness.get_by_label("Synthesis").click();
    harness.run();
    harness.snapshot_options("character", &snapshot_options());
    harness.state_mut().set_weight(jaw_open, 0.0);

    // Exported whole: the same parts, materials, skin and animation, and
    // ARKit's names on the moving parts, in the VRM's expressions.
    let session = harness.state().session().expect("session");
    let out = dir.path().join("rig.vrm");
    let notice = session.write_rigged_character(&out).expect("export");
    assert!(notice.contains("VRM 0.x"), "{notice}");
    assert!(notice.contains("also turns its eye bones"), "{notice}");
    let written = movemap_io::gltf::read_gltf_asset(&out).expect("read back");
    let original = movemap_io::gltf::read_gltf_asset(&avatar).expect("read");
    assert_eq!(written.parts.len(), original.parts.len());
    for key in ["materials", "skins", "samplers", "textures", "animations"] {
        assert_eq!(
            written.document()[key],
            original.document()[key],
            "{key} kept"
        );
    }
    let body = &written.document()["meshes"][written.parts[skin_part].mesh];
    let names: Vec<&str> = body["extras"]["targetNames"]
        .as_array()
        .expect("target names")
        .iter()
        .filter_map(|n| n.as_str())
        .collect();
    assert!(
        names.contains(&"jawOpen") && names.contains(&"eyeBlinkLeft"),
        "{names:?}"
    );
    assert!(
        !names.iter().any(|n| n.ends_with("_L")),
        "ARKit's names: {names:?}"
    );
    assert!(
        written.document()["extensions"]["VRM"]["blendShapeMaster"]["blendShapeGroups"]
            .as_array()
            .is_some_and(|g| g.len() > 1),
        "VRM 0.x blend shape groups"
    );
    // The Khronos validator takes it (under CI it must run): no errors, and
    // the one warning every VRM 0.x has (its `VRM` extension lacks a vendor
    // prefix).
    let tools = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/gltf-validator");
    if tools.join("node_modules/gltf-validator").is_dir() || std::env::var("CI").is_ok() {
        let run = std::process::Command::new("node")
            .arg(tools.join("validate.mjs"))
            .arg(&out)
            .output()
            .expect("node");
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let report: serde_json::Value =
            serde_json::from_slice(&run.stdout).expect("validator report");
        assert_eq!(
            (report["numErrors"].as_u64(), report["numWarnings"].as_u64()),
            (Some(0), Some(1)),
            "{report}"
        );
    }
    // Refused: a format that is not the asset's, or the avatar itself.
    assert!(session
        .write_rigged_character(&dir.path().join("rig.obj"))
        .is_err());
    assert!(session.write_rigged_character(&avatar).is_err());
    assert!(!dir.path().join("rig.obj").exists());
}

/// Runs the harness until `done` holds (at most 3 s).
fn run_until(harness: &mut Harness<'static, MovemapApp>, done: impl Fn(&MovemapApp) -> bool) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(3);
    while !done(harness.state()) && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(5));
        harness.step();
    }
}

#[test]
fn live_link_and_vmc_streams_pose_the_face_and_a_take_is_written() {
    use movemap_io::live::{live_link_datagram, osc_bundle, osc_message, LiveSource, OscArg};
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    harness.state_mut().live_mut().open = true;
    harness.state_mut().live_mut().port = 0;
    let to = harness.state_mut().live_mut().start().expect("listen");
    assert!(to.ip().is_loopback(), "{to}");
    let sender = std::net::UdpSocket::bind("127.0.0.1:0").expect("sender");
    let (jaw, brow_l, brow_r) = {
        let app = harness.state();
        (
            channel(app, "jawOpen"),
            channel(app, "browInnerUp_L"),
            channel(app, "browInnerUp_R"),
        )
    };
    // Live Link order: JawOpen is value 17, BrowInnerUp 43.
    let packet = |jaw_open: f32| {
        let mut v = vec![0.0f32; 61];
        v[17] = jaw_open;
        v[43] = 0.25;
        live_link_datagram("test", 0, &v)
    };
    sender.send_to(&packet(0.7), to).expect("send");
    sender.send_to(b"not a packet", to).expect("send junk");
    run_until(&mut harness, |app| {
        app.session().expect("session").weights[jaw] == 0.7
            && app.live().stats().is_some_and(|(s, _)| s.dropped == 1)
    });
    {
        let session = harness.state().session().expect("session");
        assert_eq!(session.weights[jaw], 0.7);
        // One-sided browInnerUp drives both of the rig's sides.
        assert_eq!(
            (session.weights[brow_l], session.weights[brow_r]),
            (0.25, 0.25)
        );
    }
    // Listening repaints every frame: step, do not wait to settle.
    harness.run_steps(2);
    harness.get_by_label_contains("2 datagrams · 1 dropped");
    // The status bar counts them too.
    harness.get_by_label_contains("live Live Link Face: 1 frames, 1 dropped");
    // A take of five frames, written as GLB and CSV.
    harness.state_mut().live_mut().start_recording();
    let sent = [0.1f32, 0.2, 0.3, 0.4, 0.5];
    for v in sent {
        sender.send_to(&packet(v), to).expect("send");
        run_until(&mut harness, |app| {
            app.session().expect("session").weights[jaw] == v
        });
    }
    harness.state_mut().live_mut().stop_recording();
    assert_eq!(harness.state().live().take_frames(), 5);
    let out = config.path().join("take.glb");
    harness
        .state_mut()
        .write_live_take(&out)
        .expect("write take");
    let glb = movemap_io::read_mesh(&out).expect("the take's rig reads back");
    assert!(!glb.morph_targets().is_empty());
    let csv = std::fs::read_to_string(out.with_extension("glb.csv")).expect("csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let column = header
        .iter()
        .position(|h| *h == "jawOpen")
        .expect("jawOpen");
    let values: Vec<f32> = lines
        .map(|l| {
            l.split(',')
                .nth(column)
                .expect("cell")
                .parse()
                .expect("number")
        })
        .collect();
    assert_eq!(values, sent);
    // VMC: weights by name, applied at /VMC/Ext/Blend/Apply.
    {
        let live = harness.state_mut().live_mut();
        live.stop();
        live.source = LiveSource::Vmc;
        live.port = 0;
    }
    let to = harness.state_mut().live_mut().start().expect("listen VMC");
    let bundle = osc_bundle(&[
        osc_message(
            "/VMC/Ext/Blend/Val",
            &[OscArg::Str("JawOpen".into()), OscArg::Float(0.9)],
        ),
        osc_message("/VMC/Ext/Blend/Apply", &[]),
    ]);
    sender.send_to(&bundle, to).expect("send");
    run_until(&mut harness, |app| {
        app.session().expect("session").weights[jaw] == 0.9
    });
    assert_eq!(
        harness.state().session().expect("session").weights[jaw],
        0.9
    );
}

#[test]
fn an_arkit_take_plays_on_the_timeline() {
    let config = tempfile::tempdir().expect("tempdir");
    let mut harness = harness(&demo_project(), config.path());
    let take = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/arkit/livelink_take.csv");
    harness.state_mut().load_track(&take).expect("take");
    harness.run();
    let track = harness.state().synthesis().track.clone().expect("track");
    assert_eq!(track.kind, movemap_gui::views::synthesis::TrackKind::Arkit);
    let last = track.times_s.len() - 1;
    harness
        .get_by_role_and_label(egui::Role::Slider, "time (s)")
        .set_value_accesskit(track.times_s[last]);
    harness.run();
    let app = harness.state();
    let session = app.session().expect("session");
    let k = track
        .names
        .iter()
        .position(|n| n == "JawOpen")
        .expect("JawOpen column");
    assert_eq!(
        session.weights[channel(app, "jawOpen")],
        track.intensities[last][k]
    );
    assert_eq!(
        session.weights,
        movemap_gui::views::synthesis::track_weights(&track, last, &session.channel_names)
    );
}

/// A harness with `mesh` opened as a new project, Detect clicked in the
/// align view and every job (the reload of a turned head, the rig) waited for.
fn detected(mesh: &Path, config: &Path) -> Harness<'static, MovemapApp> {
    let start = StartOptions {
        config_dir: Some(config.to_path_buf()),
        ..StartOptions::default()
    };
    let mut harness = Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .wgpu()
        .build_eframe(move |cc| MovemapApp::new(cc, start));
    harness.state_mut().open(mesh);
    harness.state_mut().wait_for_jobs();
    harness.run();
    harness.get_by_label("Detect anchors on both faces").click();
    harness.step();
    // The detection's reload, then the rig it starts.
    for _ in 0..3 {
        harness.state_mut().wait_for_jobs();
        harness.step();
    }
    harness.state_mut().wait_for_jobs();
    harness.run();
    assert!(
        harness.state().errors().is_empty(),
        "{:?}",
        harness.state().errors()
    );
    harness
}

#[test]
fn detect_stands_a_turned_head_in_its_frame_and_exports_it_turned_back() {
    // MakeHuman's head as a VRM 0.x or Unity export has it: facing −z,
    // moved. Detect finds it turned, loads it standing facing the camera,
    // rigs it there, and the export is in the file's own frame: the same
    // rig as the frontal head's, turned.
    let dir = tempfile::tempdir().expect("tempdir");
    let head = movemap_io::read_mesh(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/makehuman/head.obj"),
    )
    .expect("head");
    let turn = |p: Vec3| Vec3::new(-p.x + 0.4, p.y - 0.2, -p.z + 1.0);
    let mut turned = head.clone();
    for p in turned.positions_mut() {
        *p = turn(*p);
    }
    let (front_path, turned_path) = (dir.path().join("front.obj"), dir.path().join("turned.obj"));
    movemap_io::write_mesh(&front_path, &head, &Default::default()).expect("write");
    movemap_io::write_mesh(&turned_path, &turned, &Default::default()).expect("write");

    let front = detected(&front_path, dir.path());
    let front_session = front.state().session().expect("session");
    assert!(front_session
        .target
        .as_ref()
        .expect("target")
        .turn
        .is_none());
    let front_rig = front_session.rigged_mesh().expect("rigged");

    let turned_harness = detected(&turned_path, dir.path());
    let app = turned_harness.state();
    assert!(app.is_dirty(), "the turn is an unsaved change");
    let session = app.session().expect("session");
    let target = session.target.as_ref().expect("target");
    let turn_found = target.turn.as_ref().expect("found turned");
    assert_eq!(
        turn_found.head_from_model.rotation,
        [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]
    );
    assert_eq!(session.alignment.target_px.len(), 100);
    assert!(session.rig.is_some(), "rigged standing");
    // Standing in its frame, the head faces the camera: its nose tip is
    // its frontmost point, as the frontal head's is.
    let frontmost = |positions: &[Vec3]| {
        (0..positions.len())
            .max_by(|a, b| positions[*a].z.total_cmp(&positions[*b].z))
            .expect("vertices")
    };
    assert_eq!(
        frontmost(target.mesh.positions()),
        frontmost(head.positions())
    );
    let rig = session.rigged_mesh().expect("rigged");
    assert_eq!(
        rig.positions(),
        turned.positions(),
        "the file's own positions"
    );
    let mut worst = 0.0f32;
    let mut longest = 0.0f32;
    let (mut off, mut count) = (0.0f64, 0usize);
    for (a, b) in rig.morph_targets().iter().zip(front_rig.morph_targets()) {
        assert_eq!(a.name, b.name);
        for v in 0..rig.vertex_count() {
            let (d, e) = (a.position_deltas.get(v), b.position_deltas.get(v));
            let apart = (d - Vec3::new(-e.x, e.y, -e.z)).length();
            worst = worst.max(apart);
            longest = longest.max(e.length());
            off += (apart as f64).powi(2);
            count += 1;
        }
    }
    assert!(longest > 0.1, "the frontal rig moves ({longest} dm)");
    // Not exactly: the file's positions were rounded when moved, so the
    // renders and the anchors found on them differ by a little, and the
    // default lookup's fit of the reference to each takes a vertex or two
    // at the nose's side a few millimetres apart (measured: 0.016 mm RMS
    // over every vertex and channel, the worst 4.6 of 43 mm; the map
    // lookup's worst was 0.4 mm here, but 6.3 mm with 30 vertices over 1 mm
    // when `movemap rig` finds the anchors on the same two files).
    let rms = (off / count as f64).sqrt() as f32;
    eprintln!("turned vs frontal rig: {rms} dm RMS apart, the worst {worst} dm, of {longest} dm");
    assert!(rms < 0.002 * longest, "{rms} dm RMS apart of {longest}");
    assert!(worst < 0.15 * longest, "{worst} dm apart of {longest}");
    // Saved, the project keeps the turn; reopened, it stands again.
    let saved = dir.path().join("turned.movemap.json");
    let project = session.current_project();
    project.save(&saved).expect("save");
    let again = movemap_io::project_json::Project::read(&saved).expect("read");
    assert_eq!(
        again.target_head_from_model,
        Some(turn_found.head_from_model)
    );
}

#[test]
fn a_character_whose_anchors_miss_it_opens_as_one_mesh_with_the_reason() {
    // A project whose target anchors lie beside the character (no part in
    // front under them): it still opens, rigged as one mesh, and says why.
    let avatar = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/character/character.glb");
    let mut anchors = movemap_io::anchors_json::read_anchors(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/character/anchors.json"),
    )
    .expect("anchors");
    for p in anchors.points.values_mut() {
        p.x += 5.0;
    }
    let project = movemap_gui::project::Project {
        target_mesh: Some(avatar),
        target_anchors: Some(anchors),
        ..Default::default()
    };
    let session = movemap_gui::session::Session::load(project, &Default::default()).expect("opens");
    let target = session.target.as_ref().expect("target");
    assert!(target.character.is_none());
    let why = target.character_error.as_deref().expect("the reason");
    assert!(
        why.contains("skin was not found") && why.contains("one mesh"),
        "{why}"
    );
}
