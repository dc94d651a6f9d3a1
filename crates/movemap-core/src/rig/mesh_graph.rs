//! The target mesh as a graph: vertex neighbours with edge lengths, and the
//! nearest of a set of vertices over it (multi-source Dijkstra).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use glam::Vec3;
use rayon::prelude::*;

/// Vertex neighbours in compressed rows, with edge lengths.
pub(super) struct Adjacency {
    pub(super) offsets: Vec<u32>,
    pub(super) neighbours: Vec<u32>,
    pub(super) lengths: Vec<f32>,
}

pub(super) fn adjacency(positions: &[Vec3], triangles: &[[u32; 3]]) -> Adjacency {
    // Each triangle lists, at each corner, its two other corners; repeats
    // (an interior edge is in two triangles) are dropped per vertex, in
    // place.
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
    drop(next);
    // Sort and dedup each vertex's list in place; `kept` per vertex.
    let mut lists: Vec<&mut [u32]> = Vec::with_capacity(n);
    let mut rest = neighbours.as_mut_slice();
    for v in 0..n {
        let (list, tail) = rest.split_at_mut((offsets[v + 1] - offsets[v]) as usize);
        lists.push(list);
        rest = tail;
    }
    let kept: Vec<u32> = lists
        .into_par_iter()
        .map(|list| {
            list.sort_unstable();
            let mut k = 0;
            for i in 0..list.len() {
                if i == 0 || list[i] != list[k - 1] {
                    list[k] = list[i];
                    k += 1;
                }
            }
            k as u32
        })
        .collect();
    let mut write = 0usize;
    let mut packed_offsets = vec![0u32; n + 1];
    for v in 0..n {
        let lo = offsets[v] as usize;
        let k = kept[v] as usize;
        neighbours.copy_within(lo..lo + k, write);
        write += k;
        packed_offsets[v + 1] = write as u32;
    }
    neighbours.truncate(write);
    neighbours.shrink_to_fit();
    let offsets = packed_offsets;
    let lengths = (0..n)
        .into_par_iter()
        .flat_map_iter(|v| {
            let (lo, hi) = (offsets[v] as usize, offsets[v + 1] as usize);
            let p = positions[v];
            neighbours[lo..hi]
                .iter()
                .map(move |&u| (positions[u as usize] - p).length())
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
pub(super) fn nearest_sources(
    adj: &Adjacency,
    sampled: &[bool],
    limit: f32,
) -> (Vec<f32>, Vec<u32>) {
    let n = sampled.len();
    let mut distance = vec![f32::INFINITY; n];
    let mut source = vec![u32::MAX; n];
    let mut heap = BinaryHeap::new();
    for v in 0..n {
        if sampled[v] {
            distance[v] = 0.0;
            source[v] = v as u32;
            // Only a sampled vertex beside an unsampled one can reach
            // further: the others are not queued.
            let (lo, hi) = (adj.offsets[v] as usize, adj.offsets[v + 1] as usize);
            if adj.neighbours[lo..hi].iter().any(|&u| !sampled[u as usize]) {
                heap.push(Queued(0.0, v as u32));
            }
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
