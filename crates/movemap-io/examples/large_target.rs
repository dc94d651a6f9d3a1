//! Writes a large rig target for the large-target benchmark
//! (`scripts/bench-large.sh`): the evaluation subject
//! (`assets/eval/identity_skin.obj`, ICT topology, 11k vertices) with every
//! triangle split into k² triangles on its own plane, in mm, as a binary PLY,
//! and its anchors (the reference's, scaled to mm) beside it.
//!
//! `cargo run --release -p movemap-io --example large_target -- OUT.ply [k]`
//! (k = 14 by default: 2.1 M vertices, 4.4 M triangles).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use movemap_core::glam::Vec3;
use movemap_core::{LengthUnit, Mesh, MeshParts};
use std::error::Error;

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let Some(out) = args.next().map(PathBuf::from) else {
        return Err("usage: large_target OUT.ply [k]".into());
    };
    let k: u32 = match args.next() {
        Some(k) => k.parse().unwrap_or(0),
        None => 14,
    };
    if !(1..=64).contains(&k) {
        return Err("k: a whole number from 1 to 64".into());
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let subject = movemap_io::read_mesh(&root.join("assets/eval/identity_skin.obj"))?;
    let scale = subject
        .unit()
        .scale_to(LengthUnit::Millimetre)
        .ok_or("the subject has no unit")? as f32;
    let positions: Vec<Vec3> = subject.positions().iter().map(|p| *p * scale).collect();
    let (positions, triangles) = split_triangles(&positions, &subject.triangles(), k);
    let mut face_offsets = Vec::with_capacity(triangles.len() + 1);
    face_offsets.push(0u32);
    let mut corner_positions = Vec::with_capacity(triangles.len() * 3);
    for t in &triangles {
        corner_positions.extend_from_slice(t);
        face_offsets.push(corner_positions.len() as u32);
    }
    let vertex_count = positions.len();
    let mesh = Mesh::new(MeshParts {
        positions,
        face_offsets,
        corner_positions,
        unit: LengthUnit::Millimetre,
        ..Default::default()
    })?;
    movemap_io::write_mesh(&out, &mesh, &movemap_io::WriteOptions::default())?;
    let mut anchors =
        movemap_io::anchors_json::read_anchors(&root.join("assets/ict/anchors.json"))?;
    let anchor_scale = anchors
        .unit
        .scale_to(LengthUnit::Millimetre)
        .ok_or("the anchors have no unit")?;
    for p in anchors.points.values_mut() {
        *p *= anchor_scale;
    }
    anchors.unit = LengthUnit::Millimetre;
    movemap_io::anchors_json::write_anchors(&out.with_extension("anchors.json"), &anchors)?;
    println!(
        "{}: {} vertices, {} triangles (k = {k})",
        out.display(),
        vertex_count,
        triangles.len()
    );
    Ok(())
}

/// Splits every triangle into k² triangles on its own plane; vertices on a
/// shared edge are shared.
fn split_triangles(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    k: u32,
) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut out_positions = positions.to_vec();
    let mut out_triangles = Vec::with_capacity(triangles.len() * (k * k) as usize);
    // Per undirected edge (a < b): its k − 1 inner vertices, from a to b.
    let mut edges: HashMap<[u32; 2], u32> = HashMap::new();
    let mut edge_point = |out: &mut Vec<Vec3>, a: u32, b: u32, i: u32| -> u32 {
        // Point i of k along a → b.
        if i == 0 {
            return a;
        }
        if i == k {
            return b;
        }
        let (lo, hi, j) = if a < b { (a, b, i) } else { (b, a, k - i) };
        let first = *edges.entry([lo, hi]).or_insert_with(|| {
            let first = out.len() as u32;
            let (p, q) = (positions[lo as usize], positions[hi as usize]);
            out.extend((1..k).map(|s| p.lerp(q, s as f32 / k as f32)));
            first
        });
        first + j - 1
    };
    for &[a, b, c] in triangles {
        let (pa, pb, pc) = (
            positions[a as usize],
            positions[b as usize],
            positions[c as usize],
        );
        // grid[i][j]: the point a + (b − a)·j/k + (c − a)·i/k, j + i ≤ k.
        let mut grid: Vec<Vec<u32>> = Vec::with_capacity(k as usize + 1);
        for i in 0..=k {
            let mut row = Vec::with_capacity((k - i + 1) as usize);
            for j in 0..=k - i {
                let index = if i == 0 {
                    edge_point(&mut out_positions, a, b, j)
                } else if j == 0 {
                    edge_point(&mut out_positions, a, c, i)
                } else if i + j == k {
                    edge_point(&mut out_positions, b, c, i)
                } else {
                    out_positions.push(
                        pa + (pb - pa) * (j as f32 / k as f32) + (pc - pa) * (i as f32 / k as f32),
                    );
                    out_positions.len() as u32 - 1
                };
                row.push(index);
            }
            grid.push(row);
        }
        for i in 0..k as usize {
            for j in 0..(k as usize - i) {
                out_triangles.push([grid[i][j], grid[i][j + 1], grid[i + 1][j]]);
                if j + 1 < k as usize - i {
                    out_triangles.push([grid[i][j + 1], grid[i + 1][j + 1], grid[i + 1][j]]);
                }
            }
        }
    }
    (out_positions, out_triangles)
}
