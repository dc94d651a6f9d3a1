//! Vertices without a map sample filled over the mesh (multi-source Dijkstra,
//! then Gauss–Seidel sweeps of the uniform Laplacian; on clusters first for
//! a large band), fading to zero.

use std::sync::Mutex;

use glam::Vec3;
use rayon::prelude::*;

use super::clusters::{morton_code, Clusters, CLUSTER_TARGET};
use super::mesh_graph::{adjacency, nearest_sources};
use super::options::{HiddenFill, RigOptions};

/// Band sizes above which the sweeps go in space order rather than
/// distance order (the rows of 8 channels then outgrow a core's cache), and
/// smooth on clusters of the band ([`Clusters`]) before a few sweeps on its
/// vertices.
const LARGE_BAND_ROWS: usize = 1 << 16;

/// The sweeps on the vertices of a large band after its clusters are
/// smoothed: they smooth the steps between clusters.
const SEAM_SWEEPS: usize = 2;

/// Morton codes (10 bits an axis) of the vertices `band` in their box.
fn morton_codes(positions: &[Vec3], band: &[u32]) -> Vec<u64> {
    let (lo, hi) = band
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(positions[v as usize]), hi.max(positions[v as usize]))
        });
    let scale = 1023.0 / (hi - lo).max_element().max(f32::MIN_POSITIVE);
    band.par_iter()
        .map(|&v| {
            let q = ((positions[v as usize] - lo) * scale).as_uvec3();
            morton_code(q.min(glam::UVec3::splat(1023)))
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
    /// A large band's clusters, smoothed before its vertices are.
    clusters: Option<Clusters>,
    /// Packed rows of earlier sweeps, kept for the next batch (a fresh
    /// buffer of a large band's rows costs its page faults every batch).
    packed_pool: Mutex<Vec<Vec<f32>>>,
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
        Self::with_large_band_above(positions, triangles, known, fade, options, LARGE_BAND_ROWS)
    }

    /// [`FillPlan::new`], sweeping in space order and on clusters first
    /// where the band has more than `large_band_rows` vertices.
    fn with_large_band_above(
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        known: &[bool],
        fade: f32,
        options: &RigOptions,
        large_band_rows: usize,
    ) -> Option<FillPlan> {
        if options.hidden == HiddenFill::Zero || fade <= 0.0 {
            return None;
        }
        // Only edges with an unknown end are ever walked or read (between two
        // known vertices the distance stays 0 and no row is swept): the
        // triangles without an unknown corner are left out of the adjacency
        // (2.2 M vertices, a third hidden: 335 → 178 ms).
        let touching: Vec<[u32; 3]> = triangles
            .par_iter()
            .filter(|t| t.iter().any(|&v| !known[v as usize]))
            .copied()
            .collect();
        let adj = adjacency(positions, &touching);
        drop(touching);
        let (distance, source) = nearest_sources(&adj, known, fade);
        let mut band: Vec<u32> = (0..known.len() as u32)
            .filter(|&v| !known[v as usize] && source[v as usize] != u32::MAX)
            .collect();
        if band.len() > large_band_rows {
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
        let clusters = (sweeps > 0 && band.len() > large_band_rows).then(|| {
            Clusters::new(
                positions,
                &rows,
                band.len(),
                &neighbour_offsets,
                &neighbour_rows,
                CLUSTER_TARGET,
            )
        });
        Some(FillPlan {
            band,
            nearest,
            keep,
            sweeps,
            rows,
            neighbour_offsets,
            neighbour_rows,
            clusters,
            packed_pool: Mutex::new(Vec::new()),
        })
    }

    /// Fills the band of every channel in `deltas` (one value per vertex
    /// each; only band vertices are written).
    pub(super) fn apply(&self, deltas: &mut [Vec<Vec3>]) {
        if self.sweeps == 0 {
            // The initial guess alone: the nearest known value, faded with
            // distance.
            deltas.par_iter_mut().for_each(|values| {
                for ((&v, &s), &keep) in self.band.iter().zip(&self.nearest).zip(&self.keep) {
                    values[v as usize] = values[s as usize] * keep;
                }
            });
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
    fn sweep<const C: usize>(&self, chunk: &mut [Vec<Vec3>])
    where
        [[f32; 3]; C]: bytemuck::Pod,
    {
        debug_assert!(chunk.len() <= C);
        let floats = self.rows.len() * 3 * C;
        let mut buffer = self
            .packed_pool
            .lock()
            .ok()
            .and_then(|mut pool| pool.pop())
            .unwrap_or_default();
        if buffer.len() < floats {
            buffer.resize(floats, 0.0);
        }
        let packed: &mut [[[f32; 3]; C]] = bytemuck::cast_slice_mut(&mut buffer[..floats]);
        let (band_rows, other_rows) = packed.split_at_mut(self.band.len());
        // The band's rows start at the initial guess: the nearest known
        // value, faded with distance (known vertices are never in the band);
        // columns past the chunk's channels are zero.
        for ((row, &s), &keep) in band_rows.iter_mut().zip(&self.nearest).zip(&self.keep) {
            *row = [[0.0; 3]; C];
            for (c, values) in chunk.iter().enumerate() {
                row[c] = (values[s as usize] * keep).to_array();
            }
        }
        for (row, &v) in other_rows.iter_mut().zip(&self.rows[self.band.len()..]) {
            *row = [[0.0; 3]; C];
            for (c, values) in chunk.iter().enumerate() {
                row[c] = values[v as usize].to_array();
            }
        }
        let sweeps = match &self.clusters {
            Some(clusters) => {
                self.smooth_clusters(clusters, packed);
                SEAM_SWEEPS.min(self.sweeps)
            }
            None => self.sweeps,
        };
        let is_zero = |row: &[[f32; 3]; C]| row.iter().flatten().all(|x| *x == 0.0);
        // Rows that are not all zero: a zero row among zero neighbours stays
        // zero, and is skipped (most rows of a channel that moves one part
        // of the face).
        let mut nonzero: Vec<bool> = packed.iter().map(|row| !is_zero(row)).collect();
        for _ in 0..sweeps {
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
        if let Ok(mut pool) = self.packed_pool.lock() {
            pool.push(buffer);
        }
    }

    /// The sweeps on the clusters of a large band: each cluster starts at
    /// the mean of its rows, is swept as a vertex is (neighbours weighted
    /// by the fine edges between them, the fixed rows kept), and adds what
    /// it gained to each of its rows.
    fn smooth_clusters<const C: usize>(&self, clusters: &Clusters, packed: &mut [[[f32; 3]; C]]) {
        let band_len = self.band.len();
        let count = clusters.count();
        let mut coarse = vec![[[0.0f32; 3]; C]; count + packed.len() - band_len];
        for (row, &c) in packed[..band_len].iter().zip(&clusters.of_band) {
            for (s, x) in coarse[c as usize].iter_mut().zip(row) {
                for (s, x) in s.iter_mut().zip(x) {
                    *s += x;
                }
            }
        }
        for (row, scale) in coarse.iter_mut().zip(&clusters.inverse_size) {
            for x in row.iter_mut() {
                for x in x.iter_mut() {
                    *x *= scale;
                }
            }
        }
        coarse[count..].copy_from_slice(&packed[band_len..]);
        let before = coarse[..count].to_vec();
        for _ in 0..self.sweeps {
            for c in 0..count {
                let (lo, hi) = (
                    clusters.offsets[c] as usize,
                    clusters.offsets[c + 1] as usize,
                );
                if hi == lo {
                    continue;
                }
                let mut sum = [[0.0f32; 3]; C];
                for (&u, &w) in clusters.neighbours[lo..hi]
                    .iter()
                    .zip(&clusters.weights[lo..hi])
                {
                    for (s, x) in sum.iter_mut().zip(&coarse[u as usize]) {
                        for (s, x) in s.iter_mut().zip(x) {
                            *s += w * x;
                        }
                    }
                }
                let scale = clusters.inverse_weight[c];
                for (out, s) in coarse[c].iter_mut().zip(&sum) {
                    for (out, s) in out.iter_mut().zip(s) {
                        *out = s * scale;
                    }
                }
            }
        }
        for (row, &c) in packed[..band_len].iter_mut().zip(&clusters.of_band) {
            let (after, before) = (&coarse[c as usize], &before[c as usize]);
            for ((x, a), b) in row.iter_mut().zip(after).zip(before) {
                for ((x, a), b) in x.iter_mut().zip(a).zip(b) {
                    *x += a - b;
                }
            }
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
        (positions, crate::rig::test_sheet::grid_triangles(side))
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
    fn large_band_fill_is_close_to_the_distance_order_one() {
        // A 60×60 grid, known inside a disc of radius 12 around its centre,
        // moving as a smooth field: the large-band path (space order, the
        // clusters first) fills nearly as the distance-order sweeps do, and
        // neither moves beyond the fade.
        let (positions, triangles, known, field) = disc(60, 1.0, |p| {
            Vec3::new((p.x * 0.2).sin() + 2.0, p.y * 0.05, 1.0)
        });
        let centre = Vec3::new(30.0, 30.0, 0.0);
        let fade = 8.0;
        let fill = |rows: usize| {
            let plan = FillPlan::with_large_band_above(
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

    /// A `side`² grid of spacing `spacing` whose vertices within 12 of
    /// (30, 30) are known, moving by `field`: positions, triangles, what is
    /// known and the field (zero where not known).
    fn disc(
        side: u32,
        spacing: f32,
        field: impl Fn(Vec3) -> Vec3,
    ) -> (Vec<Vec3>, Vec<[u32; 3]>, Vec<bool>, Vec<Vec3>) {
        let (mut positions, triangles) = grid(side);
        positions.iter_mut().for_each(|p| *p *= spacing);
        let centre = Vec3::new(30.0, 30.0, 0.0);
        let known: Vec<bool> = positions
            .iter()
            .map(|p| p.distance(centre) < 12.0)
            .collect();
        let values = positions
            .iter()
            .zip(&known)
            .map(|(p, &k)| if k { field(*p) } else { Vec3::ZERO })
            .collect();
        (positions, triangles, known, values)
    }

    /// A smooth field on [`disc`], filled with the large-band path above
    /// `rows`: the grid's positions, the field and its fill.
    fn disc_fill(side: u32, spacing: f32, rows: usize) -> [Vec<Vec3>; 3] {
        let (positions, triangles, known, field) = disc(side, spacing, |p| {
            Vec3::new((p.x * 0.4).sin() + 2.0, (p.y * 0.3).cos(), 1.0)
        });
        let mut values = vec![field.clone()];
        let plan = FillPlan::with_large_band_above(
            &positions,
            &triangles,
            &known,
            8.0,
            &RigOptions::default(),
            rows,
        )
        .expect("plan");
        plan.apply(&mut values);
        [positions, field, values.pop().expect("one")]
    }

    #[test]
    fn clustered_fill_of_a_finer_mesh_stays_close_to_the_coarser_meshs_fill() {
        // The same field on a grid of spacing 1 and on one of spacing 0.5:
        // twelve sweeps on the finer grid's vertices smooth half as far; on
        // its clusters (two of its edges a side, the coarser grid's spacing)
        // they smooth as far, so the fill at the shared points is closer.
        let [_, field, coarse] = disc_fill(60, 1.0, usize::MAX);
        let [fine_positions, fine_field, by_vertices] = disc_fill(119, 0.5, usize::MAX);
        let [_, _, by_clusters] = disc_fill(119, 0.5, 0);
        let shared = |v: usize| (v % 60) * 2 + (v / 60) * 2 * 119;
        let (mut vertices_error, mut clusters_error, mut total) = (0.0f32, 0.0f32, 0.0f32);
        for v in (0..60 * 60).filter(|&v| field[v] == Vec3::ZERO) {
            let f = shared(v);
            assert_eq!(
                fine_positions[f],
                Vec3::new((v % 60) as f32, (v / 60) as f32, 0.0)
            );
            assert_eq!(fine_field[f], Vec3::ZERO);
            vertices_error += (by_vertices[f] - coarse[v]).length_squared();
            clusters_error += (by_clusters[f] - coarse[v]).length_squared();
            total += coarse[v].length_squared();
        }
        let (vertices_error, clusters_error) = (
            (vertices_error / total).sqrt(),
            (clusters_error / total).sqrt(),
        );
        assert!(
            clusters_error < 0.8 * vertices_error,
            "clusters {clusters_error}, vertices {vertices_error}"
        );
        eprintln!("relative RMS from the coarser grid's fill: clusters {clusters_error}, vertices {vertices_error}");
        // Known values kept on the finer grid, and the band filled.
        for (f, d) in fine_field.iter().enumerate() {
            if *d != Vec3::ZERO {
                assert_eq!(by_clusters[f], *d, "known vertex {f}");
            }
        }
        assert!(by_clusters
            .iter()
            .zip(&fine_field)
            .any(|(d, k)| *k == Vec3::ZERO && *d != Vec3::ZERO));
    }
}
