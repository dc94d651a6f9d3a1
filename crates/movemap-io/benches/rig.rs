//! Rigging (paper §4): a 100k-vertex target with 57 channels (goal ≤ 300 ms)
//! and posing all 57 channels on it (goal ≤ 2 ms). The target is the
//! evaluation subject (`assets/eval/identity_skin.obj`) re-tessellated twice
//! at edge midpoints, in mm; its anchors are the reference's scaled to mm.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use movemap_core::glam::{DVec2, Vec3};
use movemap_core::maps::build::{build_reference_maps, BuildOptions, ChannelSelection};
use movemap_core::rig::{rig_target, Lookup, RigSettings, RigTarget};
use movemap_core::{LengthUnit, MapFrame};

#[path = "../tests/support/midpoint.rs"]
mod midpoint;

fn rig(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let reference =
        movemap_io::read_mesh(&root.join("assets/ict/reference.glb")).expect("reference");
    let shapes = reference.morph_target_shapes();
    let options = BuildOptions {
        channels: ChannelSelection::Shapes,
        groups: Some(vec!["face".into(), "head_neck".into()]),
        ..Default::default()
    };
    let mut built = build_reference_maps(&reference, &shapes, &options).expect("maps");
    let mesh = built
        .take_reference_mesh(reference.positions())
        .expect("reference mesh");
    let maps = built.maps;
    let subject =
        movemap_io::read_mesh(&root.join("assets/eval/identity_skin.obj")).expect("subject");
    let once = midpoint::midpoint_mesh(subject.vertex_count(), &subject.triangles());
    let p1: Vec<Vec3> = once
        .edges
        .iter()
        .map(|[a, b]| (subject.positions()[*a as usize] + subject.positions()[*b as usize]) * 5.0)
        .collect();
    let twice = midpoint::midpoint_mesh(p1.len(), &once.triangles);
    let positions: Vec<Vec3> = twice
        .edges
        .iter()
        .map(|[a, b]| (p1[*a as usize] + p1[*b as usize]) * 0.5)
        .collect();
    let triangles = twice.triangles;
    let frame =
        MapFrame::fit_to_triangles(&positions, &triangles, 512, 0.05, LengthUnit::Millimetre)
            .expect("frame");
    let anchors = movemap_io::anchors_json::read_anchors(&root.join("assets/ict/anchors.json"))
        .expect("anchors");
    let (reference_px, target_px): (Vec<DVec2>, Vec<DVec2>) = anchors
        .points
        .values()
        .map(|p| {
            (
                maps.frame.pixel_from_model_point(p.as_vec2()).as_dvec2(),
                frame
                    .pixel_from_model_point((*p * 10.0).as_vec2())
                    .as_dvec2(),
            )
        })
        .unzip();
    let pairs = movemap_core::align::anchors::AnchorPairs {
        names: anchors.points.keys().cloned().collect(),
        reference: reference_px,
        target: target_px,
    };
    eprintln!(
        "target: {} vertices, {} triangles, {} channels",
        positions.len(),
        triangles.len(),
        maps.channels.len()
    );
    let mut group = c.benchmark_group("rig");
    group.sample_size(10);
    let target = RigTarget {
        positions: &positions,
        triangles: &triangles,
        frame: &frame,
    };
    // The one rig path, as `movemap rig` runs it (the warp fitted, with the
    // mouth line, then the lookup and the fill).
    let rig_settings = |settings: &RigSettings| {
        rig_target(black_box(&maps), Some(&mesh), &target, &pairs, settings).expect("rig")
    };
    let rig_with = |lookup: Lookup| {
        rig_settings(&RigSettings {
            lookup,
            ..RigSettings::default()
        })
    };
    group.bench_function("line_pixels", |b| {
        b.iter(|| movemap_core::rig::line_pixels(black_box(&maps), 1, 0.6))
    });
    group.bench_function("normals", |b| {
        b.iter(|| movemap_core::vertex_normals(black_box(&positions), &triangles))
    });
    group.bench_function("rig_100k_vertices_57_channels", |b| {
        b.iter(|| rig_with(Lookup::Map))
    });
    // The map lookup's warp without the mouth line, as it was fitted before
    // it took the line: what the line costs it.
    group.bench_function("rig_100k_vertices_57_channels_no_mouth_line", |b| {
        b.iter(|| {
            rig_settings(&RigSettings {
                lookup: Lookup::Map,
                mouth_line: false,
                ..RigSettings::default()
            })
        })
    });
    group.bench_function("rig_100k_vertices_57_channels_surface_lookup", |b| {
        b.iter(|| rig_with(Lookup::Surface))
    });
    let result = rig_with(Lookup::Map).result;
    let names: Vec<String> = maps.channels.iter().map(|c| c.name.clone()).collect();
    let rig = result.into_rig(&names, movemap_core::rig::RELATIVE_EPSILON);
    let moving: usize = rig.channels.iter().map(|c| c.moving_count()).sum();
    eprintln!(
        "rig: {moving} moving (vertex, channel) pairs of {}",
        positions.len() * names.len()
    );
    let weights = vec![0.5f32; names.len()];
    let mut out = Vec::new();
    group.sample_size(50);
    group.bench_function("pose_100k_vertices_57_channels", |b| {
        b.iter(|| {
            rig.pose(black_box(&positions), &weights, &mut out)
                .expect("pose")
        })
    });
    group.finish();
}

criterion_group!(benches, rig);
criterion_main!(benches);
