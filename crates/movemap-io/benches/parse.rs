//! Parsing speed on the 58 ICT-FaceKit OBJ files (neutral + 57 expressions, ≈148 MB): movemap's OBJ
//! reader against the `tobj` crate, each reading and parsing every file,
//! sequentially and with one file per rayon task. Goal: all 58 in < 1.5 s on
//! the project's 2-core machine. Run with `scripts/bench-parse.sh`, which
//! also times Python's trimesh on the same files.
//!
//! The files are looked up in `$MOVEMAP_ICT_DIR`, else in
//! `../shared/data/ict/FaceXModel` beside the repository; without them the
//! bench prints a message and measures nothing.

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion};
use rayon::prelude::*;

fn ict_files() -> Vec<PathBuf> {
    let dir = std::env::var_os("MOVEMAP_ICT_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict/FaceXModel")
        });
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "obj"))
                // the neutral and the 57 expressions; not the identity modes
                .filter(|p| {
                    !p.file_stem()
                        .and_then(|s| s.to_str())
                        .is_some_and(|s| s.starts_with("identity"))
                })
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    files
}

fn movemap_parse(path: &Path) -> usize {
    movemap_io::read_mesh(path).map_or(0, |m| m.vertex_count())
}

fn tobj_parse(path: &Path) -> usize {
    let options = tobj::LoadOptions {
        triangulate: false,
        single_index: false,
        ..Default::default()
    };
    // The material library is not wanted; tobj's loader callback returns an empty one.
    let file = std::fs::File::open(path).map(std::io::BufReader::new);
    let Ok(mut reader) = file else { return 0 };
    tobj::load_obj_buf(&mut reader, &options, |_| Ok(Default::default()))
        .map_or(0, |(models, _)| {
            models.iter().map(|m| m.mesh.positions.len() / 3).sum()
        })
}

fn parse(c: &mut Criterion) {
    let files = ict_files();
    if files.is_empty() {
        eprintln!("parse bench: no ICT OBJ files found; set MOVEMAP_ICT_DIR");
        return;
    }
    let bytes: u64 = files
        .iter()
        .filter_map(|f| std::fs::metadata(f).ok())
        .map(|m| m.len())
        .sum();
    eprintln!(
        "parse bench: {} files, {:.1} MB",
        files.len(),
        bytes as f64 / 1e6
    );
    let vertices: usize = files.iter().map(|f| movemap_parse(f)).sum();
    assert_eq!(vertices, files.len() * 26719, "every file parses");
    let mut group = c.benchmark_group("ict_58_obj");
    group.sample_size(10);
    group.bench_function("movemap_parallel", |b| {
        b.iter(|| black_box(files.par_iter().map(|f| movemap_parse(f)).sum::<usize>()))
    });
    group.bench_function("tobj_parallel", |b| {
        b.iter(|| black_box(files.par_iter().map(|f| tobj_parse(f)).sum::<usize>()))
    });
    group.bench_function("movemap_sequential", |b| {
        b.iter(|| black_box(files.iter().map(|f| movemap_parse(f)).sum::<usize>()))
    });
    group.bench_function("tobj_sequential", |b| {
        b.iter(|| black_box(files.iter().map(|f| tobj_parse(f)).sum::<usize>()))
    });
    group.finish();
}

criterion_group!(benches, parse);
criterion_main!(benches);
