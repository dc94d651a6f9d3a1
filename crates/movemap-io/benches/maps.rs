//! Building movement maps of the bundled ICT reference: all 57 shape channels
//! at 512², after parsing (goal ≤ 100 ms on the project's 2-core machine),
//! the z-buffer pass alone, and the OpenEXR encoding and decoding with the
//! displacements in half and in full precision. `scripts/bench-maps.sh`
//! runs this beside the numpy implementation in `scripts/maps_numpy.py` and
//! times the whole `build-maps` command.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use movemap_core::maps::build::{build_reference_maps, BuildOptions, ChannelSelection};
use movemap_core::maps::project;
use movemap_core::maps::raster::rasterize;

fn maps(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/ict/reference.glb");
    let mesh = movemap_io::read_mesh(&path).expect("bundled reference");
    let shapes = mesh.morph_target_shapes();
    let options = BuildOptions {
        channels: ChannelSelection::Shapes,
        ..Default::default()
    };
    let built = build_reference_maps(&mesh, &shapes, &options).expect("maps");
    let mut group = c.benchmark_group("maps_512");
    group.sample_size(20);
    group.bench_function("build_57_channels", |b| {
        b.iter(|| black_box(build_reference_maps(&mesh, &shapes, &options).expect("maps")))
    });
    let points = project(&built.maps.frame, mesh.positions());
    group.bench_function("rasterize", |b| {
        b.iter(|| black_box(rasterize(&points, &built.triangles, [512, 512])))
    });
    group.sample_size(10);
    use movemap_io::maps_exr::{decode_maps_exr, encode_maps_exr_with, Precision};
    for (name, precision) in [("half", Precision::Half), ("float", Precision::Float)] {
        let encode = || {
            encode_maps_exr_with(
                &built.maps,
                None,
                serde_json::Value::Null,
                precision,
                Path::new("m.exr"),
            )
            .expect("encode")
        };
        group.bench_function(format!("encode_exr_57_channels_{name}"), |b| {
            b.iter(|| black_box(encode()))
        });
        let bytes = encode();
        group.bench_function(format!("decode_exr_57_channels_{name}"), |b| {
            b.iter(|| black_box(decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode")))
        });
    }
    group.finish();
}

criterion_group!(benches, maps);
criterion_main!(benches);
