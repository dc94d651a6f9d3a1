//! Deformation rules (paper §4): every vertex of a target mesh, whatever its
//! count or topology, takes its displacement per channel from the reference
//! movement maps through the anchor warp.
//!
//! A target vertex at model point `q` lies at target pixel `p = F_t(q)`; the
//! backward warp `W` (fitted from target-pixel anchors to reference-pixel
//! anchors) sends it to reference pixel `W(p)`, where the maps are sampled
//! (bilinear over covered pixels). The reference vector is carried into the
//! target's model space by the warp's overall scale (default,
//! [`VectorMode::Similarity`]) or by `L_t⁻¹ J_W(p)⁻¹ L_r` for x, y (L: the
//! frames' linear parts, so units convert too) and that map's scale for z,
//! as in [`crate::warp`].
//!
//! Two guards keep a sample on the vertex's own surface (see [`RigOptions`]):
//! taps whose depth disagrees with the vertex's are dropped, and a vertex on
//! a line where the maps jump steps off it to the side its normal faces.
//! Vertices the frontal map cannot speak for are filled over the mesh
//! ([`HiddenFill`]): those behind other surfaces of the target in its frontal
//! view, those whose warped position falls outside the reference's coverage,
//! and those left on a line. docs/rig-accuracy.md measures each choice.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use glam::{DMat2, DVec2, Vec3};
use rayon::prelude::*;

use crate::maps::project;
use crate::raster::{rasterize, Raster, NO_TRIANGLE};
use crate::rbf::RbfTransform;
use crate::warp::{linear, taps, unit_ratio, Taps, VectorMode, WARP_GRID_STEP_PX};
use crate::{MapFrame, MovementMaps};

/// How vertices without a map sample get their displacement.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum HiddenFill {
    /// They do not move.
    Zero,
    /// They copy the nearest sampled vertex (along the mesh's edges), up to
    /// the fade distance; beyond it they do not move.
    Nearest,
    /// A smooth fill over the mesh from the sampled vertices that fades to
    /// zero at the fade distance (harmonic: each filled vertex is the mean
    /// of its neighbours).
    #[default]
    Diffuse,
}

/// Where a target vertex's displacement came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum VertexSource {
    /// Sampled from the maps.
    Sampled = 0,
    /// Behind another surface of the target in its frontal view; filled.
    Hidden,
    /// Visible, but warped outside the reference's coverage; filled.
    Uncovered,
    /// Visible, but warped onto a line where two surfaces of the reference
    /// meet in its frontal view (closed lips, eyelids), where the map cannot
    /// tell which side the vertex belongs to; filled from its own side over
    /// the mesh.
    OnLine,
    /// Matched on the reference surface in 3D ([`rig_vertices_surface`]).
    Surface,
}

/// Settings of [`rig_vertices`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigOptions {
    /// How vectors are carried into the target. Default: by the warp's
    /// overall scale (and the change of units), which measured closer to
    /// the truth than the local Jacobian on another person
    /// (docs/rig-accuracy.md): a face's movements do not stretch with every
    /// local difference of shape.
    pub vectors: VectorMode,
    /// How vertices without a sample are filled.
    pub hidden: HiddenFill,
    /// Distance over the mesh, in target pixels, over which filled values
    /// fade to zero away from the sampled vertices.
    pub fade_px: f64,
    /// A vertex is hidden when the target's front surface lies more than
    /// this many pixels (as a depth, in the frame's scale) in front of it.
    pub depth_tolerance_px: f64,
    /// Smoothing sweeps of the diffuse fill after its initial guess.
    pub diffuse_sweeps: usize,
    /// Map pixels whose depth differs from the vertex's (registered) depth
    /// by more than this many reference pixels are not sampled (0: off):
    /// they show another surface, e.g. the inside of the head through an
    /// eye opening.
    pub occlusion_px: f64,
    /// Lines where the maps jump between neighbouring pixels (two surfaces
    /// meeting in the frontal view: closed lips, eyelids) are widened by
    /// this many reference pixels; a vertex whose taps touch one steps off
    /// it to its own side (0: off).
    pub line_guard_px: u32,
    /// A jump between neighbouring pixels larger than this fraction of a
    /// channel's largest displacement marks a line.
    pub line_jump: f32,
    /// A vertex on a line whose normal, seen from the front, has at least
    /// this length steps off the line to its own side, up to
    /// `line_escape_px` target pixels; other vertices on lines are filled.
    pub line_side_min: f64,
    /// See `line_side_min`.
    pub line_escape_px: u32,
}

impl Default for RigOptions {
    fn default() -> Self {
        RigOptions {
            vectors: VectorMode::Similarity,
            hidden: HiddenFill::Diffuse,
            fade_px: 24.0,
            depth_tolerance_px: 2.0,
            diffuse_sweeps: 12,
            occlusion_px: 8.0,
            line_guard_px: 1,
            line_jump: 0.6,
            line_side_min: 0.2,
            line_escape_px: 6,
        }
    }
}

/// One channel of a rig, stored for fast posing: runs of consecutive moving
/// vertices and their displacements quantised to 16 bits per component on
/// the channel's own scale (step = largest component / 32767, so a value is
/// within half a step of the original: about 0.5 µm for a 3 cm jaw opening).
#[derive(Clone, Debug, PartialEq)]
pub struct RigChannel {
    /// Channel name (as in the maps).
    pub name: String,
    /// `[first vertex, count, offset into values]` per run, ascending.
    runs: Vec<[u32; 3]>,
    values: Vec<[i16; 3]>,
    /// Model units per quantisation step.
    scale: f32,
}

impl RigChannel {
    /// A channel from one displacement per vertex, keeping the vertices
    /// whose displacement is longer than `relative_epsilon` times the
    /// channel's longest.
    pub fn from_dense(name: String, dense: &[Vec3], relative_epsilon: f32) -> RigChannel {
        let largest = dense
            .iter()
            .map(|d| d.abs().max_element())
            .fold(0.0f32, f32::max);
        let longest = dense.iter().map(|d| d.length()).fold(0.0f32, f32::max);
        let scale = if largest > 0.0 {
            largest / 32767.0
        } else {
            1.0
        };
        let keep = relative_epsilon * longest;
        let mut runs: Vec<[u32; 3]> = Vec::new();
        let mut values = Vec::new();
        for (v, d) in dense.iter().enumerate() {
            if d.length() <= keep || *d == Vec3::ZERO {
                continue;
            }
            let v = v as u32;
            match runs.last_mut() {
                Some(run) if run[0] + run[1] == v => run[1] += 1,
                _ => runs.push([v, 1, values.len() as u32]),
            }
            values.push(
                d.to_array()
                    .map(|x| (x / scale).round().clamp(-32767.0, 32767.0) as i16),
            );
        }
        RigChannel {
            name,
            runs,
            values,
            scale,
        }
    }

    /// One displacement per vertex.
    pub fn to_dense(&self, vertex_count: usize) -> Vec<Vec3> {
        let mut out = vec![Vec3::ZERO; vertex_count];
        for &[first, count, offset] in &self.runs {
            for k in 0..count as usize {
                let q = self.values[offset as usize + k];
                out[first as usize + k] =
                    Vec3::new(q[0] as f32, q[1] as f32, q[2] as f32) * self.scale;
            }
        }
        out
    }

    /// How many vertices move.
    pub fn moving_count(&self) -> usize {
        self.values.len()
    }

    /// The largest difference between a stored and an original component.
    pub fn quantisation_error(&self) -> f32 {
        self.scale * 0.5
    }

    /// Adds `weight` times this channel to `out`, which holds vertices
    /// `first..first + out.len()`.
    fn add_to(&self, first: u32, weight: f32, out: &mut [Vec3]) {
        let end = first + out.len() as u32;
        let w = weight * self.scale;
        let start = self.runs.partition_point(|r| r[0] + r[1] <= first);
        for &[run_first, count, offset] in &self.runs[start..] {
            if run_first >= end {
                break;
            }
            let lo = run_first.max(first);
            let hi = (run_first + count).min(end);
            let values: &[i16] = bytemuck::cast_slice(
                &self.values
                    [(offset + lo - run_first) as usize..(offset + hi - run_first) as usize],
            );
            let out: &mut [f32] =
                bytemuck::cast_slice_mut(&mut out[(lo - first) as usize..(hi - first) as usize]);
            // Flat components: the conversion and the multiply-add vectorise.
            for (o, q) in out.iter_mut().zip(values) {
                *o += *q as f32 * w;
            }
        }
    }
}

/// The displacements [`Rig`]s built by movemap keep: longer than this
/// fraction of the channel's longest (0.1 %: 30 µm of a 3 cm jaw opening).
pub const RELATIVE_EPSILON: f32 = 1e-3;

/// A blendshape rig: per channel, sparse displacements of a base mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    /// Vertex count of the base mesh.
    pub vertex_count: usize,
    /// Channels in order.
    pub channels: Vec<RigChannel>,
}

/// An error of [`Rig::pose`].
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PoseError {
    /// The weights and the channels differ in count.
    #[error("{weights} weights for {channels} channels")]
    WeightCount {
        /// Weights given.
        weights: usize,
        /// Channels of the rig.
        channels: usize,
    },
    /// The base has another vertex count than the rig.
    #[error("base mesh has {base} vertices, the rig {rig}")]
    VertexCount {
        /// Base vertices.
        base: usize,
        /// Rig vertices.
        rig: usize,
    },
}

impl Rig {
    /// Index of the channel called `name`.
    pub fn channel_index(&self, name: &str) -> Option<usize> {
        self.channels.iter().position(|c| c.name == name)
    }

    /// `out = base + Σ weights[c] · channel c`. Zero weights cost nothing.
    ///
    /// # Performance
    /// Linear in the moving vertices of the channels with non-zero weight;
    /// vertex ranges are filled in parallel.
    pub fn pose(
        &self,
        base: &[Vec3],
        weights: &[f32],
        out: &mut Vec<Vec3>,
    ) -> Result<(), PoseError> {
        if weights.len() != self.channels.len() {
            return Err(PoseError::WeightCount {
                weights: weights.len(),
                channels: self.channels.len(),
            });
        }
        if base.len() != self.vertex_count {
            return Err(PoseError::VertexCount {
                base: base.len(),
                rig: self.vertex_count,
            });
        }
        out.clear();
        out.extend_from_slice(base);
        let active: Vec<(&RigChannel, f32)> = self
            .channels
            .iter()
            .zip(weights)
            .filter(|(_, w)| **w != 0.0)
            .map(|(c, w)| (c, *w))
            .collect();
        const CHUNK: usize = 8192;
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(k, chunk)| {
                for (channel, w) in &active {
                    channel.add_to((k * CHUNK) as u32, *w, chunk);
                }
            });
        Ok(())
    }
}

/// What [`rig_vertices`] found.
#[derive(Clone, Debug)]
pub struct RigResult {
    /// Per channel, one displacement per target vertex (target model units).
    pub deltas: Vec<Vec<Vec3>>,
    /// Per vertex, where its displacement came from.
    pub source: Vec<VertexSource>,
}

impl RigResult {
    /// Counts of sampled, hidden, uncovered, on-line and surface-matched vertices.
    pub fn source_counts(&self) -> [usize; 5] {
        let mut counts = [0; 5];
        for s in &self.source {
            counts[*s as usize] += 1;
        }
        counts
    }

    /// The compact rig ([`RigChannel::from_dense`] with `relative_epsilon`).
    pub fn into_rig(self, names: &[String], relative_epsilon: f32) -> Rig {
        let vertex_count = self.source.len();
        Rig {
            vertex_count,
            channels: names
                .iter()
                .zip(&self.deltas)
                .map(|(n, d)| RigChannel::from_dense(n.clone(), d, relative_epsilon))
                .collect(),
        }
    }
}

fn front_depth(
    raster: &Raster,
    points: &[Vec3],
    triangles: &[[u32; 3]],
    pixel: usize,
    at: DVec2,
) -> Option<(u32, f64)> {
    let t = raster.triangle[pixel];
    if t == NO_TRIANGLE {
        return None;
    }
    let [a, b, c] = triangles[t as usize].map(|i| points[i as usize].as_dvec3());
    let det = (b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y);
    if det.abs() < 1e-18 {
        return Some((t, raster.depth[pixel] as f64));
    }
    let l1 = ((at.x - a.x) * (c.y - a.y) - (c.x - a.x) * (at.y - a.y)) / det;
    let l2 = ((b.x - a.x) * (at.y - a.y) - (at.x - a.x) * (b.y - a.y)) / det;
    Some((t, a.z + l1 * (b.z - a.z) + l2 * (c.z - a.z)))
}

/// Which vertices of a mesh its frontal view shows: a vertex is visible
/// unless the front surface over it (the plane of the front triangle at its
/// pixel or a neighbouring one, evaluated at the vertex's own x, y) lies
/// more than `tolerance_px` pixels (in the frame's scale) in front of it.
pub fn visible_vertices(
    frame: &MapFrame,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    tolerance_px: f64,
) -> Vec<bool> {
    let points = project(frame, positions);
    let raster = rasterize(&points, triangles, frame.size_px);
    let tolerance = tolerance_px / frame.px_per_unit();
    let [w, h] = frame.size_px.map(i64::from);
    points
        .par_iter()
        .enumerate()
        .map(|(v, p)| {
            let at = DVec2::new(p.x as f64, p.y as f64);
            let (i, j) = ((at.x - 0.5).round() as i64, (at.y - 0.5).round() as i64);
            // The nearest pixel centre first, then its neighbours.
            let mut front: Option<f64> = None;
            'search: for (di, dj) in [
                (0, 0),
                (-1, 0),
                (1, 0),
                (0, -1),
                (0, 1),
                (-1, -1),
                (1, -1),
                (-1, 1),
                (1, 1),
            ] {
                let (x, y) = (i + di, j + dj);
                if x < 0 || y < 0 || x >= w || y >= h {
                    continue;
                }
                if let Some((t, z)) =
                    front_depth(&raster, &points, triangles, (y * w + x) as usize, at)
                {
                    if triangles[t as usize].contains(&(v as u32)) {
                        return true;
                    }
                    front = Some(z);
                    break 'search;
                }
            }
            front.is_none_or(|z| (p.z as f64) >= z - tolerance)
        })
        .collect()
}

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

fn fill(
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

/// Reference pixels on or within `guard_px` of a line where some channel
/// jumps between neighbouring covered pixels by more than `jump` of its
/// largest displacement.
pub fn line_pixels(maps: &MovementMaps, guard_px: u32, jump: f32) -> Vec<bool> {
    let [w, h] = maps.frame.size_px.map(|v| v as usize);
    let longest: Vec<f32> = (0..maps.channels.len())
        .into_par_iter()
        .map(|c| maps.max_length(c))
        .collect();
    let global = longest.iter().copied().fold(0.0, f32::max);
    let limits: Vec<f32> = longest
        .iter()
        .map(|l| {
            let s = l.max(global * 0.05).max(f32::MIN_POSITIVE);
            (jump * s) * (jump * s)
        })
        .collect();
    // Per pixel: bit 0, it jumps to its right neighbour; bit 1, to the one below.
    // Rows in parallel, channels inside (each channel's rows are contiguous).
    let mut edges = vec![0u8; w * h];
    edges.par_chunks_mut(w).enumerate().for_each(|(j, row)| {
        for (channel, limit) in maps.channels.iter().zip(&limits) {
            let d = &channel.displacement;
            for (i, e) in row.iter_mut().enumerate() {
                let p = j * w + i;
                if *e == 3 || !maps.covered[p] {
                    continue;
                }
                if i + 1 < w && maps.covered[p + 1] && (d[p] - d[p + 1]).length_squared() > *limit {
                    *e |= 1;
                }
                if j + 1 < h && maps.covered[p + w] && (d[p] - d[p + w]).length_squared() > *limit {
                    *e |= 2;
                }
            }
        }
    });
    let mut line: Vec<bool> = (0..w * h)
        .into_par_iter()
        .map(|p| {
            let (i, j) = (p % w, p / w);
            edges[p] != 0 || (i > 0 && edges[p - 1] & 1 != 0) || (j > 0 && edges[p - w] & 2 != 0)
        })
        .collect();
    for _ in 0..guard_px {
        let grown: Vec<bool> = (0..w * h)
            .into_par_iter()
            .map(|p| {
                let (i, j) = (p % w, p / w);
                line[p]
                    || (i > 0 && line[p - 1])
                    || (i + 1 < w && line[p + 1])
                    || (j > 0 && line[p - w])
                    || (j + 1 < h && line[p + w])
            })
            .collect();
        line = grown;
    }
    line
}

/// Cell size, in target pixels, of the depth registration in [`keep_consistent_taps`].
const DEPTH_CELL_PX: f64 = 16.0;

/// Cell of the surface lookup's depth registration (target pixels). Its
/// offsets are interpolated between cells, so finer cells follow the lips'
/// own depth: with 16-px cells a lower-lip vertex of the MakeHuman head took
/// the upper lip's depth and movement (the CLI's lips-open test).
const SURFACE_DEPTH_CELL_PX: f64 = 8.0;

/// Largest spread of the reference's four neighbouring depths, in pixels'
/// worth, for a sample of the surface lookup's depth registration: on
/// steeper slopes and at depth cliffs (nostrils, the lips' crease, eyelid
/// folds) a small error in x, y gives a large one in z.
const SURFACE_DEPTH_SPREAD_PX: f64 = 2.0;

/// Offsets between the reference's depth and a target's (registered by the
/// warp's scale) on a grid of target cells (16 px for the map pass's taps,
/// 8 px for the surface lookup): per cell, the median over
/// the samples in its 3×3 block; the global median where a block has none.
struct DepthOffsets {
    frame: MapFrame,
    cell_px: f64,
    cols: usize,
    rows: usize,
    local: Vec<Option<f32>>,
    global: Option<f32>,
}

fn median(values: &mut [f32]) -> Option<f32> {
    if values.is_empty() {
        return None;
    }
    let mid = values.len() / 2;
    values.select_nth_unstable_by(mid, f32::total_cmp);
    Some(values[mid])
}

impl DepthOffsets {
    fn grid(frame: &MapFrame, cell_px: f64) -> (usize, usize) {
        let [w, h] = frame.size_px;
        (
            (w as f64 / cell_px).ceil() as usize,
            (h as f64 / cell_px).ceil() as usize,
        )
    }

    fn cell_of(&self, q: Vec3) -> Option<usize> {
        let p = self.frame.pixel_from_model_point(q.truncate()).as_dvec2();
        let (i, j) = ((p.x / self.cell_px).floor(), (p.y / self.cell_px).floor());
        let (cols, rows) = (self.cols, self.rows);
        (i >= 0.0 && j >= 0.0 && (i as usize) < cols && (j as usize) < rows)
            .then(|| j as usize * cols + i as usize)
    }

    /// From `(target vertex, reference depth − its depth)` samples, on cells
    /// of `cell_px` target pixels.
    fn new(
        frame: &MapFrame,
        cell_px: f64,
        samples: impl Iterator<Item = (Vec3, f32)>,
    ) -> DepthOffsets {
        let (cols, rows) = Self::grid(frame, cell_px);
        let mut offsets = DepthOffsets {
            frame: *frame,
            cell_px,
            cols,
            rows,
            local: Vec::new(),
            global: None,
        };
        let mut cells: Vec<Vec<f32>> = vec![Vec::new(); cols * rows];
        let mut all = Vec::new();
        for (q, offset) in samples {
            if let Some(cell) = offsets.cell_of(q) {
                cells[cell].push(offset);
                all.push(offset);
            }
        }
        offsets.local = (0..cols * rows)
            .into_par_iter()
            .map(|c| {
                let (i, j) = ((c % cols) as i64, (c / cols) as i64);
                let mut block = Vec::new();
                for dj in -1..=1 {
                    for di in -1..=1 {
                        let (x, y) = (i + di, j + dj);
                        if x >= 0 && y >= 0 && (x as usize) < cols && (y as usize) < rows {
                            block.extend_from_slice(&cells[y as usize * cols + x as usize]);
                        }
                    }
                }
                median(&mut block)
            })
            .collect();
        offsets.global = median(&mut all);
        offsets
    }

    /// The median of the 3×3 block around `q`'s cell (`None`: no samples there).
    fn local(&self, q: Vec3) -> Option<f32> {
        self.cell_of(q).and_then(|c| self.local[c])
    }

    /// [`DepthOffsets::local`], else the global median, else 0.
    fn at(&self, q: Vec3) -> f32 {
        self.local(q).or(self.global).unwrap_or(0.0)
    }

    /// The cells' medians interpolated bilinearly between cell centres (over
    /// the neighbouring cells that have one), else [`DepthOffsets::at`]:
    /// no steps at cell borders.
    fn smooth_at(&self, q: Vec3) -> f32 {
        let p = self.frame.pixel_from_model_point(q.truncate()).as_dvec2() / self.cell_px
            - glam::DVec2::splat(0.5);
        let (i0, j0) = (p.x.floor(), p.y.floor());
        let (fx, fy) = ((p.x - i0) as f32, (p.y - j0) as f32);
        let (mut sum, mut total) = (0.0f32, 0.0f32);
        for (di, dj, w) in [
            (0, 0, (1.0 - fx) * (1.0 - fy)),
            (1, 0, fx * (1.0 - fy)),
            (0, 1, (1.0 - fx) * fy),
            (1, 1, fx * fy),
        ] {
            let (i, j) = (i0 as i64 + di, j0 as i64 + dj);
            if i < 0 || j < 0 || i as usize >= self.cols || j as usize >= self.rows {
                continue;
            }
            if let Some(v) = self.local[j as usize * self.cols + i as usize] {
                sum += v * w;
                total += w;
            }
        }
        if total > 1e-6 {
            sum / total
        } else {
            self.at(q)
        }
    }
}

/// Keeps, of each vertex's four bilinear taps, those whose reference depth
/// agrees with the vertex's own: where the map's pixels hold another surface
/// (the inside of the head seen through an eye opening, a fold), that
/// surface's movement is not mixed in. Target depths are put into the
/// reference's depth by the vector map's scale and a local offset, the
/// median of (reference depth − target depth) over the sampled vertices of
/// the surrounding 3×3 cells of 16 px; taps more than `tolerance_px`
/// reference pixels (as a depth) away are dropped, and a vertex left without
/// taps is hidden.
fn keep_consistent_taps(
    per_vertex: &mut [Result<(Taps, DMat2), VertexSource>],
    maps: &MovementMaps,
    target_frame: &MapFrame,
    positions: &[Vec3],
    tolerance_px: f64,
) {
    // Per sampled vertex: reference depth minus its own depth in reference units.
    let offsets: Vec<Option<f32>> = per_vertex
        .par_iter()
        .zip(positions)
        .map(|(r, q)| {
            let (taps, map) = r.as_ref().ok()?;
            let depth: f32 = (0..4)
                .map(|k| maps.depth[taps.index[k] as usize] * taps.weight[k])
                .sum();
            let scale = map.determinant().abs().sqrt();
            (scale > 0.0).then(|| depth - (q.z as f64 / scale) as f32)
        })
        .collect();
    let registration = DepthOffsets::new(
        target_frame,
        DEPTH_CELL_PX,
        positions
            .iter()
            .zip(&offsets)
            .filter_map(|(q, o)| o.map(|o| (*q, o))),
    );
    let tolerance = (tolerance_px / maps.frame.px_per_unit()) as f32;
    per_vertex
        .par_iter_mut()
        .zip(positions)
        .zip(&offsets)
        .for_each(|((r, q), o)| {
            let (Some(_), Ok((taps, map))) = (o, r.as_mut()) else {
                return;
            };
            let Some(m) = registration.local(*q) else {
                return;
            };
            let expected = (q.z as f64 / map.determinant().abs().sqrt()) as f32 + m;
            let mut total = 0.0;
            for k in 0..4 {
                if taps.weight[k] > 0.0
                    && (maps.depth[taps.index[k] as usize] - expected).abs() > tolerance
                {
                    taps.weight[k] = 0.0;
                }
                total += taps.weight[k];
            }
            if total <= 0.0 {
                *r = Err(VertexSource::Hidden);
            } else {
                taps.weight.iter_mut().for_each(|w| *w /= total);
            }
        });
}

/// Rigs a target: per channel of `maps`, one displacement per vertex of the
/// target mesh (`positions`, `triangles`), in the target's model space and
/// units. `target_frame` is the target's frontal frame (the one its anchors
/// were given in) and `reference_from_target` the backward anchor warp from
/// target pixels to the maps' pixels.
pub fn rig_vertices(
    maps: &MovementMaps,
    target_frame: &MapFrame,
    reference_from_target: &RbfTransform,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    options: &RigOptions,
) -> RigResult {
    let visible = visible_vertices(
        target_frame,
        positions,
        triangles,
        options.depth_tolerance_px,
    );
    let (lr, lt_inv) = (linear(&maps.frame), linear(target_frame).inverse());
    // The warp's overall scale: the vector map of `Similarity`, and what
    // registers target depths with the reference's for every mode.
    let (affine_map, units_factor) = {
        let (m, _) = reference_from_target.affine_part();
        let s = (lt_inv * m.inverse() * lr).determinant().abs().sqrt();
        let factor = match (options.vectors, unit_ratio(&maps.frame, target_frame)) {
            (VectorMode::Units, Some(ratio)) => (ratio / s) as f32,
            _ => 1.0,
        };
        (DMat2::from_diagonal(DVec2::splat(s)), factor)
    };
    let size = maps.frame.size_px;
    let [w, h] = size.map(i64::from);
    // W on the target's pixel grid (exact every 4 px, bilinear between, as
    // `align` does), read bilinearly at each vertex; exact off the grid.
    let grid =
        reference_from_target.apply_to_pixel_centres_fast(target_frame.size_px, WARP_GRID_STEP_PX);
    let [gw, gh] = target_frame.size_px.map(i64::from);
    let warp_at = |p: DVec2| -> DVec2 {
        let (u, v) = (p.x - 0.5, p.y - 0.5);
        let (i, j) = (u.floor() as i64, v.floor() as i64);
        if i < 0 || j < 0 || i + 1 >= gw || j + 1 >= gh {
            return reference_from_target.apply(p);
        }
        let (fx, fy) = (u - i as f64, v - j as f64);
        let at = |di: i64, dj: i64| grid[((j + dj) * gw + i + di) as usize];
        (at(0, 0) * (1.0 - fx) + at(1, 0) * fx) * (1.0 - fy)
            + (at(0, 1) * (1.0 - fx) + at(1, 1) * fx) * fy
    };
    // Per vertex: its taps into the reference map and its vector map.
    let per_vertex: Vec<Result<(Taps, DMat2), VertexSource>> = positions
        .par_iter()
        .zip(&visible)
        .map(|(q, visible)| {
            if !visible {
                return Err(VertexSource::Hidden);
            }
            let p = target_frame.pixel_from_model_point(q.truncate()).as_dvec2();
            let r = warp_at(p);
            let (i, j) = (r.x.floor() as i64, r.y.floor() as i64);
            let on = i >= 0 && j >= 0 && i < w && j < h && maps.covered[(j * w + i) as usize];
            let Some(taps) = on.then(|| taps(size, &maps.covered, r)).flatten() else {
                return Err(VertexSource::Uncovered);
            };
            let map = match options.vectors {
                VectorMode::None => DMat2::IDENTITY,
                VectorMode::Similarity | VectorMode::Units => affine_map,
                VectorMode::Jacobian => lt_inv * reference_from_target.jacobian(p).inverse() * lr,
            };
            Ok((taps, map))
        })
        .collect();
    let mut per_vertex = per_vertex;
    if options.occlusion_px > 0.0 {
        keep_consistent_taps(
            &mut per_vertex,
            maps,
            target_frame,
            positions,
            options.occlusion_px,
        );
    }
    if options.line_guard_px > 0 {
        let line = line_pixels(maps, options.line_guard_px, options.line_jump);
        let normals = crate::render::vertex_normals(positions, triangles);
        let on_line = |t: &Taps| (0..4).any(|k| t.weight[k] > 0.0 && line[t.index[k] as usize]);
        per_vertex
            .par_iter_mut()
            .zip(positions)
            .zip(&normals)
            .for_each(|((r, q), n)| {
                let Ok((taps, _)) = r else {
                    return;
                };
                if !on_line(taps) {
                    return;
                }
                // Step off the line toward the vertex's own side: against its
                // normal as seen in the frontal view (the upper lip's edge faces
                // down, so its side of the line is up).
                let p = target_frame.pixel_from_model_point(q.truncate()).as_dvec2();
                let facing = DVec2::new(n.x as f64, -(n.y as f64));
                let escaped = (facing.length() > options.line_side_min).then(|| {
                    let step = -facing.normalize() * 0.5;
                    (1..=options.line_escape_px * 2).find_map(|k| {
                        let r = reference_from_target.apply(p + step * k as f64);
                        let (i, j) = (r.x.floor() as i64, r.y.floor() as i64);
                        let on = i >= 0
                            && j >= 0
                            && i < w
                            && j < h
                            && maps.covered[(j * w + i) as usize];
                        on.then(|| crate::warp::taps(size, &maps.covered, r))
                            .flatten()
                            .filter(|t| !on_line(t))
                    })
                });
                match escaped.flatten() {
                    Some(t) => *taps = t,
                    None => *r = Err(VertexSource::OnLine),
                }
            });
    }
    let source: Vec<VertexSource> = per_vertex
        .iter()
        .map(|r| r.as_ref().map_or_else(|s| *s, |_| VertexSource::Sampled))
        .collect();
    // Per vertex, once: its taps and the vector map as f32 (x, y rows and z scale).
    let carried: Vec<Option<(Taps, glam::Mat2, f32)>> = per_vertex
        .par_iter()
        .map(|r| {
            r.as_ref().ok().map(|(taps, map)| {
                let z = map.determinant().abs().sqrt() as f32;
                (*taps, map.as_mat2(), z)
            })
        })
        .collect();
    let mut deltas: Vec<Vec<Vec3>> = maps
        .channels
        .par_iter()
        .map(|channel| {
            carried
                .iter()
                .map(|r| {
                    let Some((taps, map, z_scale)) = r else {
                        return Vec3::ZERO;
                    };
                    let d: Vec3 = (0..4)
                        .map(|k| channel.displacement[taps.index[k] as usize] * taps.weight[k])
                        .sum();
                    (*map * d.truncate()).extend(d.z * z_scale) * units_factor
                })
                .collect()
        })
        .collect();
    let sampled: Vec<bool> = source.iter().map(|s| *s == VertexSource::Sampled).collect();
    let fade = (options.fade_px / target_frame.px_per_unit()) as f32;
    fill(&mut deltas, positions, triangles, &sampled, fade, options);
    RigResult { deltas, source }
}

/// The reference's own mesh, stored with its maps so that the surface
/// lookup needs nothing else: the neutral positions, the mapped triangles,
/// and per channel (in the maps' order) one displacement per vertex.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceMesh {
    /// Neutral positions (reference model units).
    pub positions: Vec<Vec3>,
    /// Triangles of the mapped parts.
    pub triangles: Vec<[u32; 3]>,
    /// Per channel, per vertex displacement.
    pub deltas: Vec<Vec<Vec3>>,
}

impl ReferenceMesh {
    /// Borrowed as a [`ReferenceSurface`] with `options`.
    pub fn surface(&self, options: SurfaceOptions) -> ReferenceSurface<'_> {
        ReferenceSurface {
            positions: &self.positions,
            triangles: &self.triangles,
            deltas: &self.deltas,
            options,
        }
    }
}

/// The reference itself for [`rig_vertices_surface`]: its neutral surface
/// and, per channel of the maps (same order), one displacement per vertex.
pub struct ReferenceSurface<'a> {
    /// Neutral positions (reference model units).
    pub positions: &'a [Vec3],
    /// Triangles of the mapped parts.
    pub triangles: &'a [[u32; 3]],
    /// Per channel, per vertex displacement.
    pub deltas: &'a [Vec<Vec3>],
    /// How matches are found.
    pub options: SurfaceOptions,
}

/// Settings of the surface lookup.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceOptions {
    /// Farthest match, in reference pixels (as a length).
    pub max_distance_px: f64,
    /// Least dot product between the target vertex's normal and the
    /// reference triangle's.
    pub min_normal_dot: f32,
}

impl Default for SurfaceOptions {
    fn default() -> Self {
        SurfaceOptions {
            max_distance_px: 6.0,
            min_normal_dot: 0.3,
        }
    }
}

/// Carries each target vertex into the reference's model space for the
/// surface lookup: x, y by the anchor warp, z by the warp's overall scale
/// (returned: target units per reference unit) and the local depth offset
/// between target and reference (the median over 8-px cells of the
/// vertices the map pass `source` marks sampled, where the reference's depth
/// is smooth, interpolated bilinearly between cell centres). NaN where a vertex leaves the maps' frame; `None` when the warp
/// is degenerate.
fn carry_into_reference(
    maps: &MovementMaps,
    target_frame: &MapFrame,
    reference_from_target: &RbfTransform,
    positions: &[Vec3],
    source: &[VertexSource],
) -> Option<(f64, Vec<Vec3>)> {
    let (lr, lt_inv) = (linear(&maps.frame), linear(target_frame).inverse());
    let scale = {
        let (m, _) = reference_from_target.affine_part();
        (lt_inv * m.inverse() * lr).determinant().abs().sqrt()
    };
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    // x, y in the reference's model space; z by the warp's scale.
    let carried: Vec<Option<(DVec2, glam::Vec2)>> = positions
        .par_iter()
        .map(|q| {
            let p = target_frame.pixel_from_model_point(q.truncate()).as_dvec2();
            let r = reference_from_target.apply(p);
            let model = maps.frame.model_from_pixel_point(r.as_vec2())?;
            Some((r, model))
        })
        .collect();
    // Depth offset per 8-px target cell: median of (map depth − z / scale)
    // over sampled vertices where the reference's depth is smooth,
    // interpolated between cell centres.
    let max_spread = (SURFACE_DEPTH_SPREAD_PX / maps.frame.px_per_unit()) as f32;
    let samples = positions
        .iter()
        .zip(&carried)
        .zip(source)
        .filter(|(_, s)| **s == VertexSource::Sampled)
        .filter_map(|((q, c), _)| {
            let (r, _) = c.as_ref()?;
            let depth = crate::maps::sample_bilinear_smooth(
                maps.frame.size_px,
                &maps.covered,
                &maps.depth,
                r.as_vec2(),
                max_spread,
            )?;
            Some((*q, depth - (q.z as f64 / scale) as f32))
        });
    let registration = DepthOffsets::new(target_frame, SURFACE_DEPTH_CELL_PX, samples);
    let points: Vec<Vec3> = positions
        .iter()
        .zip(&carried)
        .map(|(q, c)| match c {
            Some((_, model)) => {
                model.extend((q.z as f64 / scale) as f32 + registration.smooth_at(*q))
            }
            None => Vec3::splat(f32::NAN),
        })
        .collect();
    Some((scale, points))
}

/// Rigs a target by 3D correspondence (issue 7): each vertex is carried into
/// the reference's space (x, y by the anchor warp; z by the warp's scale and
/// the local depth offset between target and reference, the median over
/// 8-px cells of the vertices the maps see where the reference's depth is
/// smooth, interpolated between cell centres), matched to the closest point of the reference surface whose
/// normal agrees with its own ([`crate::surface::SurfaceLookup`]), and takes
/// the reference's displacement there exactly, scaled by the warp's overall
/// scale (or by the change of units alone with [`VectorMode::Units`]).
/// Vertices without a match keep [`rig_vertices`]'s result. `movemap rig
/// --lookup surface` fits `reference_from_target` on the anchors and the
/// mouth line ([`crate::mouth::fit_with_mouth_line`]).
pub fn rig_vertices_surface(
    maps: &MovementMaps,
    target_frame: &MapFrame,
    reference_from_target: &RbfTransform,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    reference: &ReferenceSurface,
    options: &RigOptions,
) -> RigResult {
    let surface = &reference.options;
    // The map pass for what the surface cannot match, without its line guard
    // and fill (done below for the unmatched vertices only).
    let mut result = rig_vertices(
        maps,
        target_frame,
        reference_from_target,
        positions,
        triangles,
        &RigOptions {
            line_guard_px: 0,
            hidden: HiddenFill::Zero,
            ..*options
        },
    );
    let Some((scale, points)) = carry_into_reference(
        maps,
        target_frame,
        reference_from_target,
        positions,
        &result.source,
    ) else {
        return result;
    };
    let normals = crate::render::vertex_normals(positions, triangles);
    let lookup_cell = (surface.max_distance_px / maps.frame.px_per_unit()) as f32;
    let lookup =
        crate::surface::SurfaceLookup::new(reference.positions, reference.triangles, lookup_cell);
    let max_distance = (surface.max_distance_px / maps.frame.px_per_unit()) as f32;
    let matches = lookup.closest_all(&points, &normals, max_distance, surface.min_normal_dot);
    // Vectors by the warp's scale, or by the change of units alone.
    let vector_scale = match (options.vectors, unit_ratio(&maps.frame, target_frame)) {
        (VectorMode::Units, Some(ratio)) => ratio as f32,
        _ => scale as f32,
    };
    result
        .deltas
        .par_iter_mut()
        .zip(reference.deltas)
        .for_each(|(out, deltas)| {
            for (v, m) in matches.iter().enumerate() {
                if let Some(m) = m {
                    out[v] = lookup.interpolate(m, deltas) * vector_scale;
                }
            }
        });
    for (s, m) in result.source.iter_mut().zip(&matches) {
        if m.is_some() {
            *s = VertexSource::Surface;
        }
    }
    let known: Vec<bool> = result
        .source
        .iter()
        .map(|s| matches!(s, VertexSource::Surface | VertexSource::Sampled))
        .collect();
    let fade = (options.fade_px / target_frame.px_per_unit()) as f32;
    fill(
        &mut result.deltas,
        positions,
        triangles,
        &known,
        fade,
        options,
    );
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rbf::Kernel;
    use crate::MapChannel;

    /// A flat square of 2×2 cm in a 64 px frame, moving uniformly by (1, 2, 3).
    fn flat_maps() -> MovementMaps {
        let frame = MapFrame {
            size_px: [64, 64],
            pixel_from_model: [[16.0, 0.0, 32.0], [0.0, -16.0, 32.0]],
            unit: crate::LengthUnit::Centimetre,
        };
        let n = frame.pixel_count();
        MovementMaps {
            frame,
            covered: vec![true; n],
            depth: vec![0.0; n],
            channels: vec![MapChannel {
                name: "up".into(),
                displacement: vec![Vec3::new(1.0, 2.0, 3.0); n],
            }],
        }
    }

    fn grid(n: usize, z: impl Fn(f32, f32) -> f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (
                    -1.0 + 2.0 * i as f32 / (n - 1) as f32,
                    -1.0 + 2.0 * j as f32 / (n - 1) as f32,
                );
                p.push(Vec3::new(x, y, z(x, y)));
            }
        }
        let mut t = Vec::new();
        for j in 0..n - 1 {
            for i in 0..n - 1 {
                let a = (j * n + i) as u32;
                t.push([a, a + 1, a + n as u32 + 1]);
                t.push([a, a + n as u32 + 1, a + n as u32]);
            }
        }
        (p, t)
    }

    fn identity_warp(frame: &MapFrame) -> RbfTransform {
        let pts: Vec<DVec2> = [
            (-1.0, -1.0),
            (1.0, -1.0),
            (1.0, 1.0),
            (-1.0, 1.0),
            (0.0, 0.3),
            (0.4, -0.2),
        ]
        .iter()
        .map(|(x, y)| {
            frame
                .pixel_from_model_point(glam::Vec2::new(*x, *y))
                .as_dvec2()
        })
        .collect();
        RbfTransform::fit(&pts, &pts, Kernel::ThinPlate, 0.0).expect("fit")
    }

    #[test]
    fn identity_rig_copies_the_map_and_converts_units() {
        let maps = flat_maps();
        let (positions, triangles) = grid(9, |_, _| 0.0);
        let warp = identity_warp(&maps.frame);
        let result = rig_vertices(
            &maps,
            &maps.frame,
            &warp,
            &positions,
            &triangles,
            &RigOptions::default(),
        );
        assert!(result.source.iter().all(|s| *s == VertexSource::Sampled));
        for d in &result.deltas[0] {
            assert!((*d - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-4, "{d}");
        }
        // The same target in millimetres: the vectors come out ten times longer.
        let mm: Vec<Vec3> = positions.iter().map(|p| *p * 10.0).collect();
        let mut frame_mm = maps.frame;
        frame_mm.pixel_from_model[0][0] /= 10.0;
        frame_mm.pixel_from_model[1][1] /= 10.0;
        frame_mm.unit = crate::LengthUnit::Millimetre;
        let result = rig_vertices(
            &maps,
            &frame_mm,
            &warp,
            &mm,
            &triangles,
            &RigOptions::default(),
        );
        for d in &result.deltas[0] {
            assert!((*d - Vec3::new(10.0, 20.0, 30.0)).length() < 1e-3, "{d}");
        }
    }

    #[test]
    fn unit_vectors_keep_the_physical_length_on_a_smaller_face() {
        // A face 0.8 times the reference's size, in millimetres: the warp's
        // scale shrinks vectors to 8 mm per reference cm, units alone keep 10.
        let maps = flat_maps();
        let (positions, triangles) = grid(9, |_, _| 0.0);
        let small: Vec<Vec3> = positions.iter().map(|p| *p * 8.0).collect();
        let mut frame = maps.frame;
        frame.pixel_from_model[0][0] /= 8.0;
        frame.pixel_from_model[1][1] /= 8.0;
        frame.unit = crate::LengthUnit::Millimetre;
        let warp = identity_warp(&maps.frame);
        let rig = |frame: &MapFrame, vectors| {
            let options = RigOptions {
                vectors,
                ..RigOptions::default()
            };
            rig_vertices(&maps, frame, &warp, &small, &triangles, &options)
        };
        for (mode, factor) in [(VectorMode::Similarity, 8.0), (VectorMode::Units, 10.0)] {
            let result = rig(&frame, mode);
            assert!(result.source.iter().all(|s| *s == VertexSource::Sampled));
            for d in &result.deltas[0] {
                let want = Vec3::new(1.0, 2.0, 3.0) * factor;
                assert!((*d - want).length() < 1e-3, "{mode:?}: {d}");
            }
        }
        // Without a known unit, units fall back to the warp's scale.
        frame.unit = crate::LengthUnit::Unknown;
        let result = rig(&frame, VectorMode::Units);
        assert!((result.deltas[0][0] - Vec3::new(8.0, 16.0, 24.0)).length() < 1e-3);
    }

    #[test]
    fn vertices_behind_a_surface_are_hidden_and_filled_smoothly() {
        let maps = flat_maps();
        // A sheet at z = 0 and, in front of its left half, a cover at z = 0.5.
        let (mut positions, triangles) = grid(21, |_, _| 0.0);
        let cover_offset = positions.len() as u32;
        let (cover, cover_t) = grid(21, |_, _| 0.5);
        for p in &cover {
            positions.push(Vec3::new(p.x * 0.5 - 0.5, p.y, 0.5));
        }
        let mut all_t = triangles.clone();
        all_t.extend(cover_t.iter().map(|t| t.map(|i| i + cover_offset)));
        let warp = identity_warp(&maps.frame);
        let result = rig_vertices(
            &maps,
            &maps.frame,
            &warp,
            &positions,
            &all_t,
            &RigOptions::default(),
        );
        let hidden: Vec<usize> = (0..cover_offset as usize)
            .filter(|&v| result.source[v] == VertexSource::Hidden)
            .collect();
        // Vertices of the sheet under the cover (x < 0) are hidden, the others not.
        assert!(
            hidden.iter().all(|&v| positions[v].x < 0.01),
            "hidden at x > 0"
        );
        assert!(result.source[cover_offset as usize..]
            .iter()
            .all(|s| *s == VertexSource::Sampled));
        assert!(hidden.len() >= 21 * 9, "{} hidden", hidden.len());
        // Filled values never exceed the sampled ones and fade with distance.
        for &v in &hidden {
            let d = result.deltas[0][v];
            assert!(d.length() <= Vec3::new(1.0, 2.0, 3.0).length() + 1e-4);
        }
        let zero = rig_vertices(
            &maps,
            &maps.frame,
            &warp,
            &positions,
            &all_t,
            &RigOptions {
                hidden: HiddenFill::Zero,
                ..RigOptions::default()
            },
        );
        assert!(hidden.iter().all(|&v| zero.deltas[0][v] == Vec3::ZERO));
    }

    #[test]
    fn sparse_pose_equals_the_dense_sum() {
        let dense = [
            vec![Vec3::X, Vec3::ZERO, Vec3::Y],
            vec![Vec3::ZERO, Vec3::Z, Vec3::ONE],
        ];
        let rig = Rig {
            vertex_count: 3,
            channels: dense
                .iter()
                .enumerate()
                .map(|(k, d)| RigChannel::from_dense(format!("c{k}"), d, 0.0))
                .collect(),
        };
        assert_eq!(rig.channels[0].moving_count(), 2);
        let base = vec![Vec3::ZERO; 3];
        let mut out = Vec::new();
        rig.pose(&base, &[0.5, 2.0], &mut out).expect("pose");
        let expected = [
            Vec3::X * 0.5,
            Vec3::Z * 2.0,
            Vec3::Y * 0.5 + Vec3::ONE * 2.0,
        ];
        for (o, e) in out.iter().zip(expected) {
            assert!((*o - e).length() < 1e-4, "{o} vs {e}");
        }
        assert!(matches!(
            rig.pose(&base, &[1.0], &mut out),
            Err(PoseError::WeightCount { .. })
        ));
        assert_eq!(rig.channels[1].to_dense(3), dense[1]);
    }

    #[test]
    fn quantised_runs_pose_like_the_dense_sum_across_chunks() {
        // 20k vertices (three pose chunks), runs broken by zeros, a wide range of values.
        let n = 20_000;
        let dense: Vec<Vec<Vec3>> = (0..3)
            .map(|c| {
                (0..n)
                    .map(|v| {
                        if (v * (c + 3)) % 7 == 0 {
                            Vec3::ZERO
                        } else {
                            let t = v as f32 * 0.001 + c as f32;
                            Vec3::new(t.sin() * 3.0, t.cos() * 0.01, (t * 3.0).sin())
                                * (1.0 + c as f32)
                        }
                    })
                    .collect()
            })
            .collect();
        let rig = Rig {
            vertex_count: n,
            channels: dense
                .iter()
                .enumerate()
                .map(|(k, d)| RigChannel::from_dense(format!("c{k}"), d, 0.0))
                .collect(),
        };
        let weights = [0.3, -1.0, 0.7];
        let base: Vec<Vec3> = (0..n).map(|v| Vec3::splat(v as f32 * 1e-3)).collect();
        let mut out = Vec::new();
        rig.pose(&base, &weights, &mut out).expect("pose");
        let bound: f32 = rig
            .channels
            .iter()
            .zip(weights)
            .map(|(c, w)| c.quantisation_error() * w.abs() * 3f32.sqrt())
            .sum::<f32>()
            + 1e-5;
        for v in 0..n {
            let exact: Vec3 = base[v] + (0..3).map(|c| dense[c][v] * weights[c]).sum::<Vec3>();
            assert!(
                (out[v] - exact).length() <= bound,
                "vertex {v}: {} vs {exact}",
                out[v]
            );
        }
    }
}
