//! Slider drag to updated picture (issue goal ≤ 16 ms for a 50k-vertex
//! target), and a live datagram to updated picture (issue 19: ≤ one frame at
//! 60 Hz): one channel weight changes, the rig poses the mesh, the CPU
//! viewport draws it at 960×720 and the RGBA image the UI uploads is made.
//! The target is the bundled ICT neutral with every face split into quads at
//! its edge midpoints and centre (57k vertices, 114k triangles), rigged
//! through the demo's pipeline (its anchors are ICT's, the geometry being the same).

use std::collections::HashMap;
use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use movemap_core::glam::Vec3;
use movemap_core::{Mesh, MeshParts};
use movemap_gui::jobs::Progress;
use movemap_gui::project::Project;
use movemap_gui::session::Session;
use movemap_gui::viewport::{Camera, Framing, Rasteriser, Scene, Style};

/// Every face split into quads: corner, edge midpoint, centre, edge midpoint.
fn split_into_quads(mesh: &Mesh) -> Mesh {
    let mut positions = mesh.positions().to_vec();
    let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
    let mut corner_positions = Vec::new();
    let mut face_offsets = vec![0u32];
    for face in mesh.faces() {
        let centre = face.iter().map(|&v| positions[v as usize]).sum::<Vec3>() / face.len() as f32;
        let c = positions.len() as u32;
        positions.push(centre);
        let n = face.len();
        let mut mid = |a: u32, b: u32, positions: &mut Vec<Vec3>| {
            *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push((positions[a as usize] + positions[b as usize]) * 0.5);
                positions.len() as u32 - 1
            })
        };
        for k in 0..n {
            let (prev, here, next) = (face[(k + n - 1) % n], face[k], face[(k + 1) % n]);
            let m_in = mid(prev, here, &mut positions);
            let m_out = mid(here, next, &mut positions);
            corner_positions.extend([here, m_out, c, m_in]);
            face_offsets.push(corner_positions.len() as u32);
        }
    }
    let mut out = Mesh::new(MeshParts {
        positions,
        face_offsets,
        corner_positions,
        ..Default::default()
    })
    .expect("subdivided mesh");
    out.set_unit(mesh.unit());
    out
}

fn slider(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let reference =
        movemap_io::read_mesh(&root.join("assets/ict/reference.glb")).expect("reference");
    let target = split_into_quads(&reference);
    let dir = tempfile::tempdir().expect("tempdir");
    let target_path = dir.path().join("ict-split.obj");
    movemap_io::write_mesh(&target_path, &target, &movemap_io::WriteOptions::default())
        .expect("write");
    let mut project = Project::for_target(&target_path);
    project.target_unit = Some(reference.unit());
    project.target_anchors = Some(
        movemap_io::anchors_json::read_anchors(&root.join("assets/ict/anchors.json"))
            .expect("anchors"),
    );
    let mut session = Session::load(project, &Progress::default()).expect("session");
    let vertices = session.posed.len();
    let triangles = session.target.as_ref().expect("target").triangles.clone();
    assert!(vertices >= 50_000, "{vertices} vertices");
    assert!(session.rig.is_some(), "rigged");
    let au12 = session
        .channel_names
        .iter()
        .position(|n| n == "AU12")
        .expect("AU12");
    let framing = Framing::of(&session.posed);
    let style = Style {
        cull: movemap_gui::viewport::outward_winding(&session.posed, &triangles),
        ..Style::default()
    };
    assert_eq!(style.cull, 1, "ICT winds counter-clockwise from outside");
    let (camera, size_px) = (Camera::default(), [960, 720]);
    let mut raster = Rasteriser::default();
    let mut rgba = Vec::new();
    let mut weight = 0.0f32;
    let mut group = c.benchmark_group(format!(
        "slider {vertices} vertices, {} triangles",
        triangles.len()
    ));
    group.sample_size(30);
    group.bench_function("drag AU12 to picture (pose + draw 960x720 + image)", |b| {
        b.iter(|| {
            weight = if weight > 0.5 { 0.1 } else { 0.9 };
            session.set_weight(au12, weight);
            raster.draw(
                Scene {
                    positions: &session.posed,
                    triangles: &triangles,
                    colours: None,
                },
                &camera,
                &framing,
                &style,
                size_px,
                &mut rgba,
            );
            let image = movemap_gui::viewport::colour_image(&rgba, size_px);
            black_box(image);
        })
    });
    // Live input (issue 19, goal ≤ one frame at 60 Hz, 16.7 ms): a Live Link
    // Face datagram sent on loopback, received on the receiver's thread,
    // mapped onto the rig's channels, posed, drawn and made into the image.
    let mut live = movemap_gui::live::LivePanel::default();
    live.port = 0;
    let to = live.start().expect("listen");
    let sender = std::net::UdpSocket::bind("127.0.0.1:0").expect("sender");
    let mut values = vec![0.0f32; 61];
    let mut step = 0u32;
    group.bench_function(
        "live datagram to picture (receive + map + pose + draw 960x720 + image)",
        |b| {
            b.iter(|| {
                step += 1;
                values[17] = (step % 100) as f32 / 100.0; // JawOpen
                values[23] = 1.0 - values[17]; // MouthSmileLeft
                let datagram = movemap_io::live::live_link_datagram("bench", step as i32, &values);
                sender.send_to(&datagram, to).expect("send");
                while !live.update(&mut session) {
                    std::hint::spin_loop();
                }
                raster.draw(
                    Scene {
                        positions: &session.posed,
                        triangles: &triangles,
                        colours: None,
                    },
                    &camera,
                    &framing,
                    &style,
                    size_px,
                    &mut rgba,
                );
                let image = movemap_gui::viewport::colour_image(&rgba, size_px);
                black_box(image);
            })
        },
    );
    live.stop();
    group.bench_function("pose only", |b| {
        b.iter(|| {
            weight = if weight > 0.5 { 0.1 } else { 0.9 };
            session.set_weight(au12, weight);
            black_box(&session.posed);
        })
    });
    group.bench_function("draw only", |b| {
        b.iter(|| {
            raster.draw(
                Scene {
                    positions: &session.posed,
                    triangles: &triangles,
                    colours: None,
                },
                &camera,
                &framing,
                &style,
                size_px,
                &mut rgba,
            );
            black_box(&rgba);
        })
    });
    group.finish();
}

criterion_group!(benches, slider);
criterion_main!(benches);
