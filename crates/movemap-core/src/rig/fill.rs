//! Vertices without a map sample filled over the mesh (multi-source Dijkstra,
//! then Gauss–Seidel sweeps of the uniform Laplacian), fading to zero.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use glam::Vec3;
use rayon::prelude::*;

use super::options::{HiddenFill, RigOptions};

/// Vertex neighbours in compressed rows, with edge lengths.
struct Adjacency {
    offsets: Vec<u32>,
    neighbours: Vec<u32>,
    lengths: Vec<f32>,
}

fn adjacency(positions: &[Vec3], triangles: &[[u32; 3]]) -> Adjacency {
    // Each triangle lists, at each corner, its two other corners; repeats
    // (an interior edge is in two triangles) are dropped per vertex.
    let n = positions.len();
    let mut offsets = vec![0u32; n + 1];
    for t in triangles {
        for &v in t {
            offsets[v as usize + 1] += 2;
        }
    }
    for v in 0..n {
        offsets[v + 1] += offsets[v];
    }
    let mut next = offsets.clone();
    let mut neighbours = vec![0u32; offsets[n] as usize];
    for &[a, b, c] in triangles {
        for (v, x, y) in [(a, b, c), (b, c, a), (c, a, b)] {
            let at = next[v as usize] as usize;
            neighbours[at] = x;
            neighbours[at + 1] = y;
            next[v as usize] += 2;
        }
    }
    // Drop the repeats within each vertex's list.
    let lists: Vec<Vec<u32>> = (0..n)
        .into_par_iter()
        .map(|v| {
            let mut list = neighbours[offsets[v] as usize..offsets[v + 1] as usize].to_vec();
            list.sort_unstable();
            list.dedup();
            list
        })
        .collect();
    let mut offsets = vec![0u32; n + 1];
    for (v, list) in lists.iter().enumerate() {
        offsets[v + 1] = offsets[v] + list.len() as u32;
    }
    let neighbours: Vec<u32> = lists.into_iter().flatten().collect();
    let lengths = (0..n)
        .into_par_iter()
        .flat_map_iter(|v| {
            let (lo, hi) = (offsets[v] as usize, offsets[v + 1] as usize);
            let p = positions[v];
            neighbours[lo..hi]
                .iter()
                .map(move |&u| (positions[u as usize] - p).length())
                .collect::<Vec<_>>()
        })
        .collect();
    Adjacency {
        offsets,
        neighbours,
        lengths,
    }
}

#[derive(PartialEq)]
struct Queued(f32, u32);
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Queued {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

/// Multi-source Dijkstra from the sampled vertices, up to `limit`: per
/// vertex its distance and nearest source (`u32::MAX`: beyond the limit).
fn nearest_sources(adj: &Adjacency, sampled: &[bool], limit: f32) -> (Vec<f32>, Vec<u32>) {
    let n = sampled.len();
    let mut distance = vec![f32::INFINITY; n];
    let mut source = vec![u32::MAX; n];
    let mut heap = BinaryHeap::new();
    for v in 0..n {
        if sampled[v] {
            distance[v] = 0.0;
            source[v] = v as u32;
            heap.push(Queued(0.0, v as u32));
        }
    }
    while let Some(Queued(d, v)) = heap.pop() {
        if d > distance[v as usize] {
            continue;
        }
        let (lo, hi) = (
            adj.offsets[v as usize] as usize,
            adj.offsets[v as usize + 1] as usize,
        );
        for k in lo..hi {
            let u = adj.neighbours[k] as usize;
            let du = d + adj.lengths[k];
            if du < distance[u] && du < limit {
                distance[u] = du;
                source[u] = source[v as usize];
                heap.push(Queued(du, u as u32));
            }
        }
    }
    (distance, source)
}

pub(super) fn fill(
    deltas: &mut [Vec<Vec3>],
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    sampled: &[bool],
    fade: f32,
    options: &RigOptions,
) {
    if options.hidden == HiddenFill::Zero || fade <= 0.0 {
        return;
    }
    let adj = adjacency(positions, triangles);
    let (distance, source) = nearest_sources(&adj, sampled, fade);
    let mut band: Vec<u32> = (0..sampled.len() as u32)
        .filter(|&v| !sampled[v as usize] && source[v as usize] != u32::MAX)
        .collect();
    band.sort_by(|a, b| {
        distance[*a as usize]
            .total_cmp(&distance[*b as usize])
            .then(a.cmp(b))
    });
    let diffuse = options.hidden == HiddenFill::Diffuse;
    // Initial guess: the nearest sampled value, faded with distance.
    deltas.par_iter_mut().for_each(|values| {
        for &v in &band {
            let (v, s) = (v as usize, source[v as usize] as usize);
            let keep = if diffuse {
                1.0 - distance[v] / fade
            } else {
                1.0
            };
            values[v] = values[s] * keep;
        }
    });
    if !diffuse || options.diffuse_sweeps == 0 {
        return;
    }
    // Gauss–Seidel sweeps in distance order over packed rows: the band and
    // its neighbours, channels side by side so each neighbour adds one
    // contiguous row.
    let mut slot = vec![u32::MAX; sampled.len()];
    let mut rows: Vec<u32> = Vec::new();
    let mut add = |v: u32, rows: &mut Vec<u32>| {
        if slot[v as usize] == u32::MAX {
            slot[v as usize] = rows.len() as u32;
            rows.push(v);
        }
    };
    for &v in &band {
        add(v, &mut rows);
    }
    for &v in &band {
        let (lo, hi) = (
            adj.offsets[v as usize] as usize,
            adj.offsets[v as usize + 1] as usize,
        );
        for &u in &adj.neighbours[lo..hi] {
            add(u, &mut rows);
        }
    }
    let neighbour_slots: Vec<u32> = adj.neighbours.iter().map(|&u| slot[u as usize]).collect();
    const CHANNELS: usize = 8;
    const WIDTH: usize = CHANNELS * 3;
    deltas.par_chunks_mut(CHANNELS).for_each(|chunk| {
        let mut packed = vec![[0.0f32; WIDTH]; rows.len()];
        for (row, &v) in packed.iter_mut().zip(&rows) {
            for (c, values) in chunk.iter().enumerate() {
                row[c * 3..c * 3 + 3].copy_from_slice(&values[v as usize].to_array());
            }
        }
        for _ in 0..options.diffuse_sweeps {
            for (k, &v) in band.iter().enumerate() {
                let (lo, hi) = (
                    adj.offsets[v as usize] as usize,
                    adj.offsets[v as usize + 1] as usize,
                );
                if hi == lo {
                    continue;
                }
                let mut sum = [0.0f32; WIDTH];
                for &u in &neighbour_slots[lo..hi] {
                    let row = &packed[u as usize];
                    for (s, x) in sum.iter_mut().zip(row) {
                        *s += x;
                    }
                }
                let scale = 1.0 / (hi - lo) as f32;
                for (out, s) in packed[k].iter_mut().zip(&sum) {
                    *out = s * scale;
                }
            }
        }
        for (k, &v) in band.iter().enumerate() {
            for (c, values) in chunk.iter_mut().enumerate() {
                let r = &packed[k][c * 3..c * 3 + 3];
                values[v as usize] = Vec3::new(r[0], r[1], r[2]);
            }
        }
    });
}
