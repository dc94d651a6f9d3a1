//! Vertices without a map sample filled over the mesh (multi-source Dijkstra,
//! then Gauss–Seidel sweeps of the uniform Laplacian), fading to zero; and
//! the channels of a rig computed in batches and kept as what moves.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use glam::Vec3;
use rayon::prelude::*;

use crate::VertexDeltas;

use super::options::{HiddenFill, RigOptions};

/// Vertex neighbours in compressed rows, with edge lengths.
struct Adjacency {
    offsets: Vec<u32>,
    neighbours: Vec<u32>,
    lengths: Vec<f32>,
}

fn adjacency(positions: &[Vec3], triangles: &[[u32; 3]]) -> Adjacency {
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
fn nearest_sources(adj: &Adjacency, sampled: &[bool], limit: f32) -> (Vec<f32>, Vec<u32>) {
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

/// Band sizes above which the sweeps go in space order rather than
/// distance order (the rows of 8 channels then outgrow a core's cache).
const SPATIAL_ORDER_ROWS: usize = 1 << 16;

/// Morton codes (10 bits an axis) of the vertices `band` in their box.
fn morton_codes(positions: &[Vec3], band: &[u32]) -> Vec<u64> {
    let (lo, hi) = band
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(positions[v as usize]), hi.max(positions[v as usize]))
        });
    let scale = 1023.0 / (hi - lo).max_element().max(f32::MIN_POSITIVE);
    let spread = |x: u32| -> u64 {
        let mut x = u64::from(x.min(1023));
        x = (x | (x << 16)) & 0x0300_00ff;
        x = (x | (x << 8)) & 0x0300_f00f;
        x = (x | (x << 4)) & 0x030c_30c3;
        (x | (x << 2)) & 0x0924_9249
    };
    band.par_iter()
        .map(|&v| {
            let q = ((positions[v as usize] - lo) * scale).as_uvec3();
            spread(q.x) | (spread(q.y) << 1) | (spread(q.z) << 2)
        })
        .collect()
}

/// How the vertices without a value are filled ([`HiddenFill`]), planned
/// once per target and applied to every batch of channels: the band of
/// vertices within the fade distance of a known one, each with its nearest
/// known vertex and fade factor, and (diffuse) the band's neighbour rows.
pub(super) struct FillPlan {
    /// Band vertices in order of distance.
    band: Vec<u32>,
    /// Per band vertex: its nearest known vertex.
    nearest: Vec<u32>,
    /// Per band vertex: the factor on the nearest known value.
    keep: Vec<f32>,
    /// Diffuse sweeps (0: the initial guess alone).
    sweeps: usize,
    /// Packed rows: the band (in its order), then their other neighbours.
    rows: Vec<u32>,
    /// Per band vertex k: its neighbours' rows,
    /// `neighbour_rows[neighbour_offsets[k]..neighbour_offsets[k + 1]]`.
    neighbour_offsets: Vec<u32>,
    neighbour_rows: Vec<u32>,
}

impl FillPlan {
    /// The plan for filling the vertices not `known` over `fade` model
    /// units; `None` where nothing is filled ([`HiddenFill::Zero`], or no
    /// fade distance).
    pub(super) fn new(
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        known: &[bool],
        fade: f32,
        options: &RigOptions,
    ) -> Option<FillPlan> {
        Self::with_spatial_order_above(
            positions,
            triangles,
            known,
            fade,
            options,
            SPATIAL_ORDER_ROWS,
        )
    }

    /// [`FillPlan::new`], sweeping in space order where the band has more
    /// than `spatial_order_rows` vertices.
    fn with_spatial_order_above(
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        known: &[bool],
        fade: f32,
        options: &RigOptions,
        spatial_order_rows: usize,
    ) -> Option<FillPlan> {
        if options.hidden == HiddenFill::Zero || fade <= 0.0 {
            return None;
        }
        let adj = adjacency(positions, triangles);
        let (distance, source) = nearest_sources(&adj, known, fade);
        let mut band: Vec<u32> = (0..known.len() as u32)
            .filter(|&v| !known[v as usize] && source[v as usize] != u32::MAX)
            .collect();
        if band.len() > spatial_order_rows {
            // A large band's rows outgrow the caches: swept in space order
            // (Morton), each row's neighbours are rows just read (2.2 M
            // vertices: fill 3.4 s in distance order, 2.0 s in this one).
            let code = morton_codes(positions, &band);
            let mut keyed: Vec<(u64, u32)> = code.into_iter().zip(band).collect();
            keyed.par_sort_unstable();
            band = keyed.into_iter().map(|(_, v)| v).collect();
        } else {
            // Distance order: a sweep carries the known values outward.
            band.sort_by(|a, b| {
                distance[*a as usize]
                    .total_cmp(&distance[*b as usize])
                    .then(a.cmp(b))
            });
        }
        let diffuse = options.hidden == HiddenFill::Diffuse;
        let nearest = band.iter().map(|&v| source[v as usize]).collect();
        let keep = band
            .iter()
            .map(|&v| {
                if diffuse {
                    1.0 - distance[v as usize] / fade
                } else {
                    1.0
                }
            })
            .collect();
        let sweeps = if diffuse { options.diffuse_sweeps } else { 0 };
        let mut rows: Vec<u32> = Vec::new();
        let mut neighbour_offsets = vec![0u32];
        let mut neighbour_rows: Vec<u32> = Vec::new();
        if sweeps > 0 {
            let neighbours_of = |v: u32| {
                let (lo, hi) = (
                    adj.offsets[v as usize] as usize,
                    adj.offsets[v as usize + 1] as usize,
                );
                &adj.neighbours[lo..hi]
            };
            // The band in its order, then the other neighbours as they come:
            // measured faster than vertex order (2.2 M vertices: fill 3.0 s
            // against 4.6 s), as consecutive band vertices read rows written
            // just before.
            let mut slot = vec![u32::MAX; known.len()];
            for &v in &band {
                slot[v as usize] = rows.len() as u32;
                rows.push(v);
            }
            for &v in &band {
                for &u in neighbours_of(v) {
                    if slot[u as usize] == u32::MAX {
                        slot[u as usize] = rows.len() as u32;
                        rows.push(u);
                    }
                    neighbour_rows.push(slot[u as usize]);
                }
                neighbour_offsets.push(neighbour_rows.len() as u32);
            }
        }
        Some(FillPlan {
            band,
            nearest,
            keep,
            sweeps,
            rows,
            neighbour_offsets,
            neighbour_rows,
        })
    }

    /// Fills the band of every channel in `deltas` (one value per vertex
    /// each; only band vertices are written).
    pub(super) fn apply(&self, deltas: &mut [Vec<Vec3>]) {
        // Initial guess: the nearest known value, faded with distance.
        deltas.par_iter_mut().for_each(|values| {
            for ((&v, &s), &keep) in self.band.iter().zip(&self.nearest).zip(&self.keep) {
                values[v as usize] = values[s as usize] * keep;
            }
        });
        if self.sweeps == 0 {
            return;
        }
        // Gauss–Seidel sweeps in distance order over packed rows: the band
        // and its neighbours, channels side by side so each neighbour adds
        // one contiguous row. As many channels per chunk as keep every
        // thread busy (a last batch of 6 channels is two chunks of 3, not
        // one of 6), each chunk as wide as it needs.
        let per_chunk = deltas
            .len()
            .div_ceil(rayon::current_num_threads())
            .clamp(1, 8);
        deltas
            .par_chunks_mut(per_chunk)
            .for_each(|chunk| match chunk.len() {
                1 => self.sweep::<1>(chunk),
                2 => self.sweep::<2>(chunk),
                3 | 4 => self.sweep::<4>(chunk),
                _ => self.sweep::<8>(chunk),
            });
    }

    /// The diffuse sweeps of up to `C` channels side by side.
    fn sweep<const C: usize>(&self, chunk: &mut [Vec<Vec3>]) {
        debug_assert!(chunk.len() <= C);
        let mut packed = vec![[[0.0f32; 3]; C]; self.rows.len()];
        for (row, &v) in packed.iter_mut().zip(&self.rows) {
            for (c, values) in chunk.iter().enumerate() {
                row[c] = values[v as usize].to_array();
            }
        }
        let is_zero = |row: &[[f32; 3]; C]| row.iter().flatten().all(|x| *x == 0.0);
        // Rows that are not all zero: a zero row among zero neighbours stays
        // zero, and is skipped (most rows of a channel that moves one part
        // of the face).
        let mut nonzero: Vec<bool> = packed.iter().map(|row| !is_zero(row)).collect();
        for _ in 0..self.sweeps {
            for k in 0..self.band.len() {
                let (lo, hi) = (
                    self.neighbour_offsets[k] as usize,
                    self.neighbour_offsets[k + 1] as usize,
                );
                if hi == lo {
                    continue;
                }
                let neighbours = &self.neighbour_rows[lo..hi];
                // Band vertex k has row k.
                if !nonzero[k] && !neighbours.iter().any(|&u| nonzero[u as usize]) {
                    continue;
                }
                let mut sum = [[0.0f32; 3]; C];
                for &u in neighbours {
                    for (s, x) in sum.iter_mut().zip(&packed[u as usize]) {
                        for (s, x) in s.iter_mut().zip(x) {
                            *s += x;
                        }
                    }
                }
                let scale = 1.0 / (hi - lo) as f32;
                for (out, s) in packed[k].iter_mut().zip(&sum) {
                    for (out, s) in out.iter_mut().zip(s) {
                        *out = s * scale;
                    }
                }
                nonzero[k] = !is_zero(&packed[k]);
            }
        }
        for (row, &v) in packed.iter().zip(&self.band) {
            for (c, values) in chunk.iter_mut().enumerate() {
                values[v as usize] = Vec3::from_array(row[c]);
            }
        }
    }
}

/// How many channels are computed at once (one dense buffer each): the
/// memory of a rig stays what moves plus this many vertex-long buffers.
pub(super) const CHANNEL_BATCH: usize = 16;

/// The channels of a rig, `count` of them over `vertex_count` vertices:
/// `sample(start, batch)` writes the values of channels `start..` at every
/// vertex (one buffer each), the plan fills the band, and each channel is
/// kept as what moves longer than
/// `still_fraction` of its longest movement ([`VertexDeltas`]), computed
/// [`CHANNEL_BATCH`] at a time and handed to `sink` in channel order as
/// each batch is done.
pub(super) fn channels_in_batches(
    count: usize,
    vertex_count: usize,
    still_fraction: f32,
    plan: Option<&FillPlan>,
    sample: impl Fn(usize, &mut [Vec<Vec3>]) + Sync,
    sink: &mut dyn FnMut(usize, VertexDeltas),
) {
    let mut buffers = vec![vec![Vec3::ZERO; vertex_count]; CHANNEL_BATCH.min(count)];
    for start in (0..count).step_by(CHANNEL_BATCH) {
        let batch = &mut buffers[..(count - start).min(CHANNEL_BATCH)];
        sample(start, batch);
        if let Some(plan) = plan {
            plan.apply(batch);
        }
        let kept: Vec<VertexDeltas> = batch
            .par_iter()
            .map(|values| {
                let longest = values
                    .iter()
                    .map(|d| d.length_squared())
                    .fold(0.0f32, f32::max)
                    .sqrt();
                VertexDeltas::keeping_longer_than(values, still_fraction * longest)
            })
            .collect();
        for (k, deltas) in kept.into_iter().enumerate() {
            sink(start + k, deltas);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat `side`×`side` grid of unit squares, two triangles each.
    fn grid(side: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let positions = (0..side * side)
            .map(|v| Vec3::new((v % side) as f32, (v / side) as f32, 0.0))
            .collect();
        let mut triangles = Vec::new();
        for j in 0..side - 1 {
            for i in 0..side - 1 {
                let v = j * side + i;
                triangles.push([v, v + 1, v + side]);
                triangles.push([v + 1, v + side + 1, v + side]);
            }
        }
        (positions, triangles)
    }

    #[test]
    fn diffuse_fill_gives_each_channel_the_same_whatever_it_is_batched_with() {
        // A 20×20 grid whose left half is known: the right half is filled.
        let side = 20u32;
        let (positions, triangles) = grid(side);
        let known: Vec<bool> = (0..side * side).map(|v| v % side < side / 2).collect();
        let plan = FillPlan::new(&positions, &triangles, &known, 6.0, &RigOptions::default())
            .expect("a diffuse plan");
        assert!(plan.sweeps > 0 && !plan.band.is_empty());
        let channel = |c: usize| -> Vec<Vec3> {
            positions
                .iter()
                .zip(&known)
                .map(|(p, &k)| {
                    if !k || (c.is_multiple_of(3) && p.y < 10.0) {
                        Vec3::ZERO
                    } else {
                        Vec3::new(p.y.sin() * (c + 1) as f32, p.x, -(c as f32))
                    }
                })
                .collect()
        };
        let alone: Vec<Vec<Vec3>> = (0..9)
            .map(|c| {
                let mut one = vec![channel(c)];
                plan.apply(&mut one);
                one.pop().expect("one channel")
            })
            .collect();
        // Filled: band vertices moved, the known ones kept.
        let band = plan.band[0] as usize;
        assert_ne!(alone[1][band], Vec3::ZERO);
        assert_eq!(alone[1][3], channel(1)[3]);
        for count in [2, 3, 5, 9] {
            let mut batch: Vec<Vec<Vec3>> = (0..count).map(channel).collect();
            plan.apply(&mut batch);
            for (c, values) in batch.iter().enumerate() {
                assert_eq!(values, &alone[c], "channel {c} of {count}");
            }
        }
    }

    #[test]
    fn batches_keep_each_channel_what_moves_across_batch_boundaries() {
        let (count, n) = (CHANNEL_BATCH * 2 + 5, 1000);
        // Channel c moves vertices v ≡ c (mod 7) by c + 1, and every other
        // vertex by a trace 1e-4 of that (under the 0.1 % kept).
        let value = |c: usize, v: usize| {
            let big = (c + 1) as f32;
            if v % 7 == c % 7 {
                Vec3::new(big, 0.0, -big)
            } else {
                Vec3::splat(big * 1e-4)
            }
        };
        let mut order = Vec::new();
        let kept = crate::rig::RigResult::collect(|sink| {
            channels_in_batches(
                count,
                n,
                1e-3,
                None,
                |start, batch| {
                    for (k, out) in batch.iter_mut().enumerate() {
                        for (v, out) in out.iter_mut().enumerate() {
                            *out = value(start + k, v);
                        }
                    }
                },
                &mut |c, d| {
                    order.push(c);
                    sink(c, d)
                },
            );
            Vec::new()
        })
        .deltas;
        assert_eq!(order, (0..count).collect::<Vec<_>>());
        assert_eq!(kept.len(), count);
        for (c, deltas) in kept.iter().enumerate() {
            assert!(deltas.is_sparse(), "channel {c}");
            for v in 0..n {
                let want = if v % 7 == c % 7 {
                    value(c, v)
                } else {
                    Vec3::ZERO
                };
                assert_eq!(deltas[v], want, "channel {c}, vertex {v}");
            }
        }
        // With 0, every movement is kept (dense: all vertices move).
        let all = crate::rig::RigResult::collect(|sink| {
            channels_in_batches(
                3,
                n,
                0.0,
                None,
                |start, batch| {
                    for (k, out) in batch.iter_mut().enumerate() {
                        for (v, out) in out.iter_mut().enumerate() {
                            *out = value(start + k, v);
                        }
                    }
                },
                sink,
            );
            Vec::new()
        })
        .deltas;
        assert!((0..n).all(|v| all[2][v] == value(2, v)));
    }

    #[test]
    fn space_order_sweeps_fill_close_to_distance_order_ones() {
        // A 60×60 grid, known inside a disc of radius 12 around its centre,
        // moving as a smooth field: both orders sweep the same equations, so
        // they fill nearly the same, and neither moves beyond the fade.
        let side = 60u32;
        let (positions, triangles) = grid(side);
        let centre = Vec3::new(30.0, 30.0, 0.0);
        let known: Vec<bool> = positions
            .iter()
            .map(|p| p.distance(centre) < 12.0)
            .collect();
        let field: Vec<Vec3> = positions
            .iter()
            .zip(&known)
            .map(|(p, &k)| {
                if k {
                    Vec3::new((p.x * 0.2).sin() + 2.0, p.y * 0.05, 1.0)
                } else {
                    Vec3::ZERO
                }
            })
            .collect();
        let fade = 8.0;
        let fill = |rows: usize| {
            let plan = FillPlan::with_spatial_order_above(
                &positions,
                &triangles,
                &known,
                fade,
                &RigOptions::default(),
                rows,
            )
            .expect("plan");
            let mut values = vec![field.clone()];
            plan.apply(&mut values);
            (plan.band, values.pop().expect("one"))
        };
        let (distance_band, by_distance) = fill(usize::MAX);
        let (space_band, by_space) = fill(0);
        assert_ne!(distance_band, space_band, "the orders differ");
        let longest = field.iter().map(|d| d.length()).fold(0.0, f32::max);
        let mut worst = 0.0f32;
        for v in 0..positions.len() {
            worst = worst.max((by_distance[v] - by_space[v]).length());
            if known[v] {
                assert_eq!(by_space[v], field[v], "known vertex {v} kept");
            }
            // Nothing moves once the fade has run out (plus an edge of the
            // grid's diagonal metric).
            let outside = positions[v].distance(centre) > 12.0 + fade * 1.5;
            if outside {
                assert_eq!(by_space[v], Vec3::ZERO, "vertex {v} beyond the fade");
            }
        }
        assert!(
            worst < 0.1 * longest,
            "orders differ by {worst} of {longest}"
        );
        assert!(by_space
            .iter()
            .zip(&known)
            .any(|(d, &k)| !k && *d != Vec3::ZERO));
    }
}
