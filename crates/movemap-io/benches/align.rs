//! Alignment (paper §3) on the bundled reference's maps: fitting the RBF to
//! 110 anchors (goal ≤ 1 ms), evaluating W on 512² points (≤ 20 ms; exact
//! and on a 4-px grid with bilinear in between), and warping 57 channels at
//! 512² (≤ 150 ms). `scripts/bench-align.py` times SciPy and OpenCV on the
//! same anchors.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use movemap_core::align::rbf::{Kernel, RbfTransform};
use movemap_core::align::warp::{warp_field, warp_maps, VectorMode};
use movemap_core::glam::DVec2;
use movemap_core::maps::build::{build_reference_maps, BuildOptions, ChannelSelection};

/// 110 anchor pairs on the 512² frame: a jittered 11×10 grid over the face
/// area and a smooth deformation of it (written to `target/align-anchors.json`
/// for the Python peers).
pub fn anchor_pairs() -> (Vec<DVec2>, Vec<DVec2>) {
    let mut from = Vec::new();
    for j in 0..10 {
        for i in 0..11 {
            let jitter = DVec2::new(
                ((i * 7 + j * 3) % 5) as f64 * 3.0,
                ((i * 3 + j * 5) % 7) as f64 * 2.0,
            );
            from.push(DVec2::new(96.0 + i as f64 * 32.0, 64.0 + j as f64 * 40.0) + jitter);
        }
    }
    let to = from
        .iter()
        .map(|p| {
            *p * 0.92
                + DVec2::new(
                    (p.y * 0.013).sin() * 9.0 + 20.0,
                    (p.x * 0.011).cos() * 7.0 + 10.0,
                )
        })
        .collect();
    (from, to)
}

fn align(c: &mut Criterion) {
    let (target, reference) = anchor_pairs();
    let json: Vec<[f64; 4]> = target
        .iter()
        .zip(&reference)
        .map(|(t, r)| [t.x, t.y, r.x, r.y])
        .collect();
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/align-anchors.json");
    let _ = std::fs::write(&out, serde_json::to_string(&json).unwrap_or_default());
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/ict/reference.glb");
    let mesh = movemap_io::read_mesh(&path).expect("bundled reference");
    let shapes = mesh.morph_target_shapes();
    let options = BuildOptions {
        channels: ChannelSelection::Shapes,
        ..Default::default()
    };
    let maps = build_reference_maps(&mesh, &shapes, &options)
        .expect("maps")
        .maps;
    let w = RbfTransform::fit(&target, &reference, Kernel::ThinPlate, 0.0).expect("fit");
    eprintln!("grid (4 px) error: {:.4} px", w.grid_error([512, 512], 4));
    let mut group = c.benchmark_group("align_512");
    group.bench_function("fit_110_anchors", |b| {
        b.iter(|| {
            black_box(RbfTransform::fit(&target, &reference, Kernel::ThinPlate, 0.0).expect("fit"))
        })
    });
    group.sample_size(20);
    group.bench_function("evaluate_exact_512x512", |b| {
        b.iter(|| black_box(w.apply_to_pixel_centres([512, 512])))
    });
    group.bench_function("evaluate_grid4_512x512", |b| {
        b.iter(|| black_box(w.apply_to_pixel_centres_fast([512, 512], 4)))
    });
    group.bench_function("warp_57_channels", |b| {
        b.iter(|| {
            let field = warp_field(&maps.frame, maps.frame, &w, VectorMode::Jacobian, None);
            black_box(warp_maps(&maps, &field))
        })
    });
    group.finish();
}

criterion_group!(benches, align);
criterion_main!(benches);
