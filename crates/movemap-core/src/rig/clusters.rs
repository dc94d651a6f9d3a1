//! The coarse level of a large diffuse fill: the band's vertices gathered
//! into clusters (grid cells of a few edge lengths, split where a cell holds
//! parts of the surface that do not meet inside it), and the graph between
//! clusters and the fixed vertices around the band. Smoothing on it spreads
//! over the same distance on the surface whatever the mesh's density, where
//! a fixed number of sweeps on the vertices themselves reaches less far the
//! finer the mesh, and costs as much as the vertices are many.

use rayon::prelude::*;

/// Clusters of about this many band vertices or more make the coarse level
/// (the band of a fill on a mesh of ordinary density, which the fine sweeps
/// were tuned on, has fewer rows than a large band has clusters).
pub(super) const CLUSTER_TARGET: usize = 1 << 15;

/// The coarse graph of a band (see the module docs). Rows are numbered as
/// in the fill's packed rows: the band first (`0..band_len`), then the fixed
/// vertices around it; here a coarse row is a cluster (`0..count`) or a
/// fixed row (`count + (r - band_len)`).
pub(super) struct Clusters {
    /// Per band row: its cluster.
    pub(super) of_band: Vec<u32>,
    /// Per cluster: 1 / its number of band rows.
    pub(super) inverse_size: Vec<f32>,
    /// Per cluster c: its neighbours (coarse rows)
    /// `neighbours[offsets[c]..offsets[c + 1]]`, with as many fine edges as
    /// `weights` says, and 1 / the sum of those weights.
    pub(super) offsets: Vec<u32>,
    pub(super) neighbours: Vec<u32>,
    pub(super) weights: Vec<f32>,
    pub(super) inverse_weight: Vec<f32>,
}

/// Interleaves the low 21 bits of `x` with two zero bits between each.
fn spread_21(x: u32) -> u64 {
    let mut x = u64::from(x & 0x1f_ffff);
    x = (x | (x << 32)) & 0x001f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x001f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    (x | (x << 2)) & 0x1249_2492_4924_9249
}

/// The Morton code of a cell (21 bits an axis: x in bit 0, y in bit 1,
/// z in bit 2 of each triple), so that cells sorted by it lie side by side.
pub(super) fn morton_code(q: glam::UVec3) -> u64 {
    spread_21(q.x) | (spread_21(q.y) << 1) | (spread_21(q.z) << 2)
}

/// The root of `v` in the disjoint-set forest `parent` (each entry its
/// parent, a root its own), halving the path on the way.
pub(super) fn find(parent: &mut [u32], mut v: u32) -> u32 {
    while parent[v as usize] != v {
        let up = parent[parent[v as usize] as usize];
        parent[v as usize] = up;
        v = up;
    }
    v
}

impl Clusters {
    /// The clusters of the band rows `0..band_len` of `rows` (vertex per
    /// packed row, positions `positions`), whose neighbour rows are
    /// `neighbour_rows[neighbour_offsets[k]..neighbour_offsets[k + 1]]`;
    /// about `target` clusters (cells of `sqrt(band_len / target)` mean edge
    /// lengths, at least 2).
    pub(super) fn new(
        positions: &[glam::Vec3],
        rows: &[u32],
        band_len: usize,
        neighbour_offsets: &[u32],
        neighbour_rows: &[u32],
        target: usize,
    ) -> Clusters {
        let position = |r: u32| positions[rows[r as usize] as usize];
        let neighbours_of = |k: usize| {
            &neighbour_rows[neighbour_offsets[k] as usize..neighbour_offsets[k + 1] as usize]
        };
        let (sum, edges) = (0..band_len)
            .into_par_iter()
            .map(|k| {
                let p = position(k as u32);
                neighbours_of(k)
                    .iter()
                    .fold((0.0f64, 0usize), |(s, n), &u| {
                        (s + f64::from(p.distance(position(u))), n + 1)
                    })
            })
            .reduce(|| (0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        let mean_edge = (sum / edges.max(1) as f64) as f32;
        let factor = ((band_len as f64 / target.max(1) as f64).sqrt() as f32).max(2.0);
        let cell = (mean_edge * factor).max(f32::MIN_POSITIVE);
        let lo = (0..band_len).fold(glam::Vec3::INFINITY, |lo, k| lo.min(position(k as u32)));
        // Cells in Morton order, so consecutive clusters lie side by side.
        let key: Vec<u64> = (0..band_len)
            .into_par_iter()
            .map(|k| morton_code(((position(k as u32) - lo) / cell).as_uvec3()))
            .collect();
        // A cell's rows joined where an edge inside the cell joins them.
        let mut parent: Vec<u32> = (0..band_len as u32).collect();
        for k in 0..band_len {
            for &u in neighbours_of(k) {
                let u = u as usize;
                if u < band_len && key[u] == key[k] {
                    let (a, b) = (find(&mut parent, k as u32), find(&mut parent, u as u32));
                    if a != b {
                        parent[a.max(b) as usize] = a.min(b);
                    }
                }
            }
        }
        let root: Vec<u32> = (0..band_len as u32).map(|k| find(&mut parent, k)).collect();
        let mut roots: Vec<(u64, u32)> = (0..band_len)
            .filter(|&k| root[k] == k as u32)
            .map(|k| (key[k], k as u32))
            .collect();
        roots.par_sort_unstable();
        let count = roots.len();
        let mut cluster_of_root = vec![u32::MAX; band_len];
        for (c, &(_, r)) in roots.iter().enumerate() {
            cluster_of_root[r as usize] = c as u32;
        }
        let of_band: Vec<u32> = root.iter().map(|&r| cluster_of_root[r as usize]).collect();
        let mut size = vec![0u32; count];
        for &c in &of_band {
            size[c as usize] += 1;
        }
        let inverse_size = size.iter().map(|&s| 1.0 / s as f32).collect();
        // Edges between clusters, and from clusters to fixed rows, counted.
        let coarse_row = |u: u32| -> u32 {
            if (u as usize) < band_len {
                of_band[u as usize]
            } else {
                count as u32 + (u - band_len as u32)
            }
        };
        let mut pairs: Vec<u64> = (0..band_len)
            .into_par_iter()
            .flat_map_iter(|k| {
                let c = of_band[k];
                neighbours_of(k)
                    .iter()
                    .map(move |&u| coarse_row(u))
                    .filter(move |&t| t != c)
                    .map(move |t| (u64::from(c) << 32) | u64::from(t))
            })
            .collect();
        pairs.par_sort_unstable();
        let mut offsets = vec![0u32; count + 1];
        let mut neighbours = Vec::new();
        let mut weights: Vec<f32> = Vec::new();
        let mut previous = u64::MAX;
        for &pair in &pairs {
            if pair == previous {
                *weights.last_mut().expect("a previous pair") += 1.0;
                continue;
            }
            previous = pair;
            offsets[(pair >> 32) as usize + 1] += 1;
            neighbours.push(pair as u32);
            weights.push(1.0);
        }
        for c in 0..count {
            offsets[c + 1] += offsets[c];
        }
        let inverse_weight = (0..count)
            .map(|c| {
                let total: f32 = weights[offsets[c] as usize..offsets[c + 1] as usize]
                    .iter()
                    .sum();
                if total > 0.0 {
                    1.0 / total
                } else {
                    0.0
                }
            })
            .collect();
        Clusters {
            of_band,
            inverse_size,
            offsets,
            neighbours,
            weights,
            inverse_weight,
        }
    }

    /// The number of clusters.
    pub(super) fn count(&self) -> usize {
        self.inverse_size.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_interleaves_every_bit() {
        for x in [0u32, 1, 2, 0x15_5555, 0x1f_ffff] {
            let s = spread_21(x);
            for bit in 0..21 {
                assert_eq!((s >> (3 * bit)) & 1, u64::from((x >> bit) & 1));
            }
            assert_eq!(s & !0x1249_2492_4924_9249, 0);
        }
    }
}
