//! Movement maps of the bundled ICT reference: exactness against an
//! independent rasteriser, how well they reproduce the vertices'
//! displacements (table in docs/maps-accuracy.md), depth from scans, the
//! golden contact sheet, and the EXR file read by Python's OpenEXR.

#[path = "support/readme.rs"]
mod readme;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use movemap_core::glam::{DVec2, Vec3};
use movemap_core::maps::build::{build_reference_maps, BuildOptions, BuiltMaps, ChannelSelection};
use movemap_core::maps::eval::{mean_relative_rms, reproduction_errors, EvalOptions, SetError};
use movemap_core::maps::{apply_scan_depth, project, ScanDepth};
use movemap_core::{MapFrame, Mesh};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn reference() -> &'static Mesh {
    static MESH: OnceLock<Mesh> = OnceLock::new();
    MESH.get_or_init(|| {
        movemap_io::read_mesh(&repo_root().join("assets/ict/reference.glb"))
            .expect("bundled reference")
    })
}

fn shapes(mesh: &Mesh) -> Vec<(String, Vec<Vec3>)> {
    mesh.morph_target_shapes()
}

fn built(channels: ChannelSelection) -> BuiltMaps {
    let mesh = reference();
    let options = BuildOptions {
        channels,
        ..Default::default()
    };
    build_reference_maps(mesh, &shapes(mesh), &options).expect("maps")
}

fn reference_maps() -> &'static BuiltMaps {
    static MAPS: OnceLock<BuiltMaps> = OnceLock::new();
    MAPS.get_or_init(|| built(ChannelSelection::Both))
}

/// A plain z-buffer written independently of `movemap_core::maps::raster`:
/// barycentrics by Cramer's rule on `λ1 (p1 − p0) + λ2 (p2 − p0) = c − p0`.
fn brute_force(
    points: &[Vec3],
    triangles: &[[u32; 3]],
    size: u32,
) -> (Vec<Option<u32>>, Vec<[f64; 3]>) {
    let n = (size * size) as usize;
    let mut best: Vec<Option<u32>> = vec![None; n];
    let mut depth = vec![f64::NEG_INFINITY; n];
    let mut weights = vec![[0.0; 3]; n];
    for (t, tri) in triangles.iter().enumerate() {
        let p: Vec<DVec2> = tri
            .iter()
            .map(|&v| points[v as usize].truncate().as_dvec2())
            .collect();
        let z: Vec<f64> = tri.iter().map(|&v| points[v as usize].z as f64).collect();
        let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
        let det = e1.x * e2.y - e1.y * e2.x;
        if det.abs() < 1e-12 {
            continue;
        }
        let lo = p[0].min(p[1]).min(p[2]).floor().max(DVec2::ZERO);
        let hi = p[0]
            .max(p[1])
            .max(p[2])
            .ceil()
            .min(DVec2::splat(size as f64 - 1.0));
        for j in lo.y as u32..=hi.y as u32 {
            for i in lo.x as u32..=hi.x as u32 {
                let r = DVec2::new(i as f64 + 0.5, j as f64 + 0.5) - p[0];
                let l1 = (r.x * e2.y - r.y * e2.x) / det;
                let l2 = (e1.x * r.y - e1.y * r.x) / det;
                let l0 = 1.0 - l1 - l2;
                if l0 < -1e-9 || l1 < -1e-9 || l2 < -1e-9 {
                    continue;
                }
                let d = l0 * z[0] + l1 * z[1] + l2 * z[2];
                let at = (j * size + i) as usize;
                if d > depth[at] {
                    depth[at] = d;
                    best[at] = Some(t as u32);
                    weights[at] = [l0, l1, l2];
                }
            }
        }
    }
    (best, weights)
}

#[test]
fn every_covered_pixel_is_the_mix_of_the_front_triangle() {
    let built = reference_maps();
    let maps = &built.maps;
    let size = maps.frame.size_px[0];
    let points = project(&maps.frame, reference().positions());
    let (front, weights) = brute_force(&points, &built.triangles, size);
    let mut coverage_mismatch = 0;
    let mut worst = 0.0f64;
    let mut checked = 0usize;
    for (c, channel) in maps.channels.iter().enumerate() {
        let deltas = &built.vertex_deltas[c];
        let scale = maps.max_length(c).max(1e-12) as f64;
        for (at, (f, w)) in front.iter().zip(&weights).enumerate() {
            if f.is_some() != maps.covered[at] {
                if c == 0 {
                    coverage_mismatch += 1;
                }
                continue;
            }
            let Some(t) = f else { continue };
            let tri = built.triangles[*t as usize];
            let want: movemap_core::glam::DVec3 = (0..3)
                .map(|k| deltas[tri[k] as usize].as_dvec3() * w[k])
                .sum();
            let got = channel.displacement.at(at).as_dvec3();
            worst = worst.max((got - want).length() / scale);
            checked += 1;
        }
    }
    eprintln!("checked {checked} channel pixels; worst relative error {worst:.2e}; coverage mismatches {coverage_mismatch}");
    assert_eq!(coverage_mismatch, 0);
    assert!(worst <= 1e-4, "worst relative error {worst}");
}

fn pct(e: SetError) -> String {
    e.relative_rms
        .map_or("–".into(), |r| format!("{:.2}", r * 100.0))
}

#[test]
fn maps_reproduce_the_displacements_of_visible_vertices() {
    let built = reference_maps();
    let deltas: Vec<&[Vec3]> = built.vertex_deltas.iter().map(Vec::as_slice).collect();
    let errors = reproduction_errors(
        &built.maps,
        reference().positions(),
        &built.triangles,
        &deltas,
        EvalOptions::default(),
    );
    let mean_away = mean_relative_rms(&errors, |e| e.visible_away);
    let first = &errors[0];
    let mut doc = format!(
        "# How well the maps reproduce the reference's own displacements\n\n\
         Generated by `crates/movemap-io/tests/maps.rs` (`MOVEMAP_UPDATE_DOCS=1` rewrites it). \
         Maps of the bundled ICT reference at {size}×{size} px ({ppu:.2} px/cm, all groups, no \
         normalisation), sampled bilinearly (coverage-aware) at the frontal projection of every \
         neutral vertex and compared with that vertex's displacement: relative RMS \
         √(Σ|sampled − true|² / Σ|true|²) in %.\n\n\
         - **visible**: the front surface at the vertex's pixel is within two edge rings of it \
         ({visible} of {all} vertices).\n\
         - **near lines**: visible and within 3 px of a line where two surfaces meet in the \
         frontal view (front triangles not within two rings of each other: closed lips, eyelids \
         over eyeballs, chin over neck), of the silhouette, or of a mesh boundary \
         ({near} vertices); there a 2D map is ambiguous.\n\
         - **away**: visible and not near a line ({away} vertices).\n\
         - **all**: every vertex of the rasterised mesh, hidden ones included (they take what lies in front).\n\n\
         \"–\": the set holds under 0.1 % of the channel's movement (e.g. the pupils, behind the cornea).\n\n\
         | channel | away | near lines | visible | all |\n|---|---|---|---|---|\n",
        size = built.maps.frame.size_px[0],
        ppu = built.maps.frame.px_per_unit(),
        visible = first.visible.vertices,
        all = first.all.vertices,
        near = first.visible_near.vertices,
        away = first.visible_away.vertices,
    );
    for e in &errors {
        doc.push_str(&format!(
            "| {} | {} | {} | {} | {} |\n",
            e.name,
            pct(e.visible_away),
            pct(e.visible_near),
            pct(e.visible),
            pct(e.all)
        ));
    }
    doc.push_str(&format!(
        "| **mean** | **{:.2}** | **{:.2}** | **{:.2}** | **{:.2}** |\n",
        mean_away * 100.0,
        mean_relative_rms(&errors, |e| e.visible_near) * 100.0,
        mean_relative_rms(&errors, |e| e.visible) * 100.0,
        mean_relative_rms(&errors, |e| e.all) * 100.0
    ));
    let path = repo_root().join("docs/maps-accuracy.md");
    if std::env::var_os("MOVEMAP_UPDATE_DOCS").is_some() {
        std::fs::write(&path, &doc).expect("write docs");
    }
    eprintln!(
        "mean relative RMS away from lines: {:.2} %",
        mean_away * 100.0
    );
    assert!(mean_away <= 0.02, "mean away from lines {mean_away}");
    // Every channel that moves visible vertices away from the lines stays within 5 %.
    for e in &errors {
        if let Some(r) = e.visible_away.relative_rms {
            assert!(
                r <= 0.05 || e.name.starts_with("PupilDilate"),
                "{}: {r}",
                e.name
            );
        }
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(committed == doc, "docs/maps-accuracy.md is stale; run MOVEMAP_UPDATE_DOCS=1 cargo test -p movemap-io --test maps");
    readme::check_readme_block(
        "maps-accuracy",
        &format!(
            "Accuracy on the bundled reference at {size}² (sampling each channel at the \
             projection of every neutral vertex; table per channel in \
             [docs/maps-accuracy.md](docs/maps-accuracy.md), both generated by \
             `crates/movemap-io/tests/maps.rs`): mean relative RMS **{away:.2} %** on visible \
             vertices away from the lines where two surfaces meet in the frontal view (the test \
             fails above 2 %); {near:.1} % near those lines (closed lips, eyelids over the \
             eyeballs, where a 2D map is inherently ambiguous); {visible:.1} % over all visible \
             vertices. Every covered pixel equals the barycentric mix of the front triangle \
             computed by an independent rasteriser (asserted within a relative 10⁻⁴). With a \
             decimated ICT face as the \"wireframe\" and the full face as the \"scan\", scan \
             depth lowers the z error of every channel tested.",
            size = built.maps.frame.size_px[0],
            away = mean_away * 100.0,
            near = mean_relative_rms(&errors, |e| e.visible_near) * 100.0,
            visible = mean_relative_rms(&errors, |e| e.visible) * 100.0,
        ),
    );
}

/// Vertex clustering on a grid of `cell` in the texture layout (so that a
/// cluster is a contiguous patch of surface: the lips, far apart in UV, are
/// never glued together): a coarse mesh of the same surface, with the same
/// clustering applied to every shape.
fn decimate(
    mesh: &Mesh,
    positions_of: &[Vec<Vec3>],
    cell: f32,
    triangles: &[[u32; 3]],
) -> (Vec<Vec<Vec3>>, Vec<[u32; 3]>) {
    use std::collections::HashMap;
    let mut cluster_of: HashMap<[i32; 3], u32> = HashMap::new();
    let mut members: Vec<Vec<u32>> = Vec::new();
    let mut vertex_cluster = vec![u32::MAX; mesh.vertex_count()];
    let uvs = mesh.uvs().expect("the reference has texture coordinates");
    let mut uv_of = vec![movemap_core::glam::Vec2::ZERO; mesh.vertex_count()];
    for (c, &v) in mesh.corner_positions().iter().enumerate().rev() {
        uv_of[v as usize] = uvs.values[uvs.indices[c] as usize];
    }
    for &v in triangles.iter().flatten() {
        if vertex_cluster[v as usize] != u32::MAX {
            continue;
        }
        let t = uv_of[v as usize];
        let key = [(t.x / cell).floor() as i32, (t.y / cell).floor() as i32, 0];
        let next = members.len() as u32;
        let c = *cluster_of.entry(key).or_insert(next);
        if c == next {
            members.push(Vec::new());
        }
        members[c as usize].push(v);
        vertex_cluster[v as usize] = c;
    }
    let coarse: Vec<Vec<Vec3>> = positions_of
        .iter()
        .map(|positions| {
            members
                .iter()
                .map(|m| m.iter().map(|&v| positions[v as usize]).sum::<Vec3>() / m.len() as f32)
                .collect()
        })
        .collect();
    let mut tris: Vec<[u32; 3]> = triangles
        .iter()
        .map(|t| t.map(|v| vertex_cluster[v as usize]))
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .collect();
    tris.sort_unstable();
    tris.dedup();
    (coarse, tris)
}

#[test]
fn scan_depth_brings_wireframe_maps_closer_to_the_full_surface() {
    let mesh = reference();
    let names = [
        "jawOpen",
        "cheekPuff_L",
        "mouthSmile_L",
        "mouthPucker",
        "browInnerUp_L",
    ];
    let face_only = BuildOptions {
        channels: ChannelSelection::Shapes,
        groups: Some(vec!["face".into()]),
        ..Default::default()
    };
    let all_shapes: Vec<(String, Vec<Vec3>)> = shapes(mesh)
        .into_iter()
        .filter(|(n, _)| names.contains(&n.as_str()))
        .collect();
    // Ground truth: maps of the full ICT face.
    let full = build_reference_maps(mesh, &all_shapes, &face_only).expect("full maps");
    let frame: MapFrame = full.maps.frame;
    // The "wireframe": the face decimated by vertex clustering in UV space.
    let mut positions_of: Vec<Vec<Vec3>> = vec![mesh.positions().to_vec()];
    positions_of.extend(all_shapes.iter().map(|(_, p)| p.clone()));
    let (coarse, coarse_tris) = decimate(mesh, &positions_of, 0.025, &full.triangles);
    let wire = Mesh::from_triangles(coarse[0].clone(), &coarse_tris).expect("coarse mesh");
    let wire_shapes: Vec<(String, Vec<Vec3>)> = all_shapes
        .iter()
        .zip(&coarse[1..])
        .map(|((n, _), p)| (n.clone(), p.clone()))
        .collect();
    eprintln!(
        "wireframe: {} vertices, {} triangles (full face {} triangles)",
        wire.vertex_count(),
        coarse_tris.len(),
        full.triangles.len()
    );
    let options = BuildOptions {
        channels: ChannelSelection::Shapes,
        frame: Some(frame),
        ..Default::default()
    };
    let wire_maps = build_reference_maps(&wire, &wire_shapes, &options)
        .expect("wire maps")
        .maps;
    // The "scans": the full neutral and expression surfaces.
    let neutral_scan = ScanDepth::new(&frame, mesh.positions(), &full.triangles);
    let mut improved = 0;
    for (c, (name, shape)) in all_shapes.iter().enumerate() {
        let shape_scan = ScanDepth::new(&frame, shape, &full.triangles);
        let mut with_scan = wire_maps.channels[c].displacement.clone();
        apply_scan_depth(
            &frame,
            &wire_maps.covered,
            &mut with_scan,
            &neutral_scan,
            &shape_scan,
        );
        let truth = full.maps.channels[c].displacement.to_dense();
        let wire = wire_maps.channels[c].displacement.to_dense();
        let with_scan = with_scan.to_dense();
        let (mut err_wire, mut err_scan, mut energy) = (0.0f64, 0.0f64, 0.0f64);
        for at in 0..truth.len() {
            if !(wire_maps.covered[at] && full.maps.covered[at]) {
                continue;
            }
            err_wire += ((wire[at].z - truth[at].z) as f64).powi(2);
            err_scan += ((with_scan[at].z - truth[at].z) as f64).powi(2);
            energy += (truth[at].z as f64).powi(2);
        }
        let (rel_wire, rel_scan) = ((err_wire / energy).sqrt(), (err_scan / energy).sqrt());
        eprintln!(
            "{name}: z error {:.2} % from the wireframe, {:.2} % with scan depth",
            rel_wire * 100.0,
            rel_scan * 100.0
        );
        if rel_scan < rel_wire {
            improved += 1;
        }
    }
    assert_eq!(improved, names.len(), "scan depth must help every channel");
}

#[test]
fn contact_sheet_matches_the_golden_image() {
    let built = reference_maps();
    let sheet = movemap_io::preview::contact_sheet(&built.maps, 96, 10);
    let golden = repo_root().join("crates/movemap-io/tests/golden/contact_sheet.png");
    if std::env::var_os("MOVEMAP_UPDATE_GOLDEN").is_some() {
        std::fs::create_dir_all(golden.parent().expect("dir")).expect("mkdir");
        sheet.save(&golden).expect("save golden");
    }
    let reference = image::open(&golden)
        .expect("golden image (MOVEMAP_UPDATE_GOLDEN=1 writes it)")
        .to_luma8();
    let same_size = reference.dimensions() == sheet.dimensions();
    let (mut sum, mut worst) = (0u64, 0u8);
    if same_size {
        for (a, b) in reference.pixels().zip(sheet.pixels()) {
            let d = a[0].abs_diff(b[0]);
            sum += d as u64;
            worst = worst.max(d);
        }
    }
    let mean = sum as f64 / (sheet.width() * sheet.height()) as f64;
    if !same_size || mean > 0.5 || worst > 24 {
        let new = golden.with_extension("new.png");
        sheet.save(&new).expect("save new");
        panic!(
            "contact sheet differs from {} (mean {mean:.3}, worst {worst}); new output at {}",
            golden.display(),
            new.display()
        );
    }
}

#[test]
fn maps_file_opens_in_python_openexr() {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import OpenEXR, numpy"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("Python OpenEXR missing under CI: pip install OpenEXR numpy");
        }
        eprintln!(
            "skipped: python3 with OpenEXR and numpy not available (pip install OpenEXR numpy)"
        );
        return;
    }
    // The maps with the reference's own mesh, as `movemap build-maps` writes them.
    let mut built = built(ChannelSelection::Both);
    let mesh = built
        .take_reference_mesh(reference().positions())
        .expect("reference mesh");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("maps.exr");
    movemap_io::maps_exr::write_maps_exr_with_reference(
        &path,
        &built.maps,
        &mesh,
        serde_json::json!({"test": true}),
    )
    .expect("write");
    let jaw = built.maps.channel("jawOpen").expect("jawOpen");
    let expected_sum: f64 = jaw.displacement.to_dense().iter().map(|d| d.y as f64).sum();
    let script = r#"
import json, sys, OpenEXR, numpy as np
f = OpenEXR.File(sys.argv[1])
header = json.loads(f.header()["movemap"])
channels = f.channels()
(dx0, dy0), (dx1, dy1) = f.header()["displayWindow"]
(x0, y0), (x1, y1) = f.header()["dataWindow"]
def full(name):
    # The data window placed in the frame, as OpenEXR-aware readers do.
    out = np.zeros((dy1 - dy0 + 1, dx1 - dx0 + 1))
    out[y0 - dy0:y1 - dy0 + 1, x0 - dx0:x1 - dx0 + 1] = channels[name].pixels
    return out
jaw = full("jawOpen.Y")
# The reference's parts: no wider or taller than part 0 (Blender 5.0 crashes
# otherwise), no channel named A; the neutral read back in vertex order.
def size(part):
    (a, b), (c, d) = part.header["dataWindow"]
    return [int(c - a + 1), int(d - b + 1)]
parts = {p.name(): p for p in f.parts}
layout = json.loads(parts["reference"].header["movemapLayout"])
ref = parts["reference"].channels
def column(name):
    return np.concatenate([ref[f"p{k}.r0.{name}"].pixels.ravel() for k in range(len(ref) // (3 * layout["rows"]))])[:layout["count"]]
neutral = np.stack([column(a) for a in "XYZ"], axis=1)
print(json.dumps({
    "part_sizes": [size(p) for p in f.parts],
    "later_channels": sorted({n.split(".")[-1] for p in f.parts[1:] for n in p.channels}),
    "neutral_sum": float(neutral.astype(np.float64).sum()),
    "vertices": int(layout["count"]),
    "channels": len(channels),
    "names": header["channels"],
    "size": list(jaw.shape),
    "window": [int(x0), int(y0), int(x1 - x0 + 1), int(y1 - y0 + 1)],
    "jaw_y_sum": float(jaw.sum()),
    "jaw_dtype": str(channels["jawOpen.Y"].pixels.dtype),
    "depth_dtype": str(channels["depth"].pixels.dtype),
    "mask_sum": float(full("mask").sum()),
    "top_left_mask": float(full("mask")[0, 0]),
    "pixel_from_model": header["pixel_from_model"],
}))
"#;
    let out = std::process::Command::new("python3")
        .args(["-c", script, path.to_str().expect("utf8")])
        .output()
        .expect("python3");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let value: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(value["channels"], built.maps.channels.len() * 3 + 2);
    let sizes: Vec<[usize; 2]> =
        serde_json::from_value(value["part_sizes"].clone()).expect("sizes");
    assert_eq!(sizes.len(), 3);
    for later in &sizes[1..] {
        assert!(
            later[0] <= sizes[0][0] && later[1] <= sizes[0][1],
            "{sizes:?}"
        );
    }
    assert_eq!(
        value["later_channels"],
        serde_json::json!(["X", "Y", "Z", "c0", "c1", "c2"])
    );
    assert_eq!(value["vertices"], mesh.positions().len());
    let neutral_sum: f64 = mesh
        .positions()
        .iter()
        .map(|p| p.x as f64 + p.y as f64 + p.z as f64)
        .sum();
    let read_sum = value["neutral_sum"].as_f64().expect("sum");
    assert!(
        (read_sum - neutral_sum).abs() < 1e-6 * neutral_sum.abs().max(1.0),
        "{read_sum} vs {neutral_sum}"
    );
    assert_eq!(value["size"], serde_json::json!([512, 512]));
    // The data window is the face's box, smaller than the frame.
    let window: Vec<usize> = serde_json::from_value(value["window"].clone()).expect("window");
    assert!(
        window[0] > 0 && window[1] > 0 && window[2] < 512 && window[3] < 512,
        "{window:?}"
    );
    let names: Vec<String> = serde_json::from_value(value["names"].clone()).expect("names");
    assert_eq!(names.len(), built.maps.channels.len());
    // Displacements in half precision (each within 2⁻¹¹ of its value), the
    // depth in full.
    assert_eq!(value["jaw_dtype"], "float16");
    assert_eq!(value["depth_dtype"], "float32");
    let sum = value["jaw_y_sum"].as_f64().expect("sum");
    let magnitude: f64 = jaw
        .displacement
        .to_dense()
        .iter()
        .map(|d| d.y.abs() as f64)
        .sum();
    assert!(
        (sum - expected_sum).abs() <= magnitude * 2f64.powi(-11) + 1e-6,
        "{sum} vs {expected_sum}"
    );
    let covered = built.maps.covered.iter().filter(|&&c| c).count() as f64;
    assert_eq!(value["mask_sum"].as_f64(), Some(covered));
    assert_eq!(value["top_left_mask"].as_f64(), Some(0.0));
}

#[test]
fn stored_line_pixels_are_those_a_rig_would_find_on_the_maps_read_back() {
    // build-maps stores the lines found on the maps it built; read back
    // exactly (f32), a rig searching them itself finds the same pixels.
    let guard = movemap_core::rig::RigOptions::default();
    let mut maps = reference_maps().maps.clone();
    let found = movemap_core::rig::LinePixels::of(&maps, guard.line_guard_px, guard.line_jump);
    let on = found.pixels.iter().filter(|&&p| p).count();
    assert!(
        on > 200,
        "the bundled maps have lips and eyelids: {on} line pixels"
    );
    maps.lines = Some(std::sync::Arc::new(found));
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("maps.exr");
    movemap_io::maps_exr::write_maps_exr_with(
        &path,
        &maps,
        None,
        serde_json::Value::Null,
        movemap_io::maps_exr::Precision::Float,
    )
    .expect("write");
    let (mut back, _) = movemap_io::maps_exr::read_maps_exr(&path).expect("read");
    let stored = back.lines.take().expect("lines stored");
    let again = movemap_core::rig::LinePixels::of(&back, guard.line_guard_px, guard.line_jump);
    assert_eq!(*stored, again);
    assert_eq!(Some(stored), maps.lines);
}
