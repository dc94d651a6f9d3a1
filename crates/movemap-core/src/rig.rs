//! Deformation rules (paper §4): every vertex of a target mesh, whatever its
//! count or topology, takes its displacement per channel from the reference
//! movement maps through the anchor warp.
//!
//! A target vertex at model point `q` lies at target pixel `p = F_t(q)`; the
//! backward warp `W` (fitted from target-pixel anchors to reference-pixel
//! anchors) sends it to reference pixel `W(p)`, where the maps are sampled
//! (bilinear over covered pixels). The reference vector is carried into the
//! target's model space by `L_t⁻¹ J_W(p)⁻¹ L_r` for x, y (L: the frames'
//! linear parts, so units convert too) and that map's scale for z, as in
//! [`crate::warp`].
//!
//! Vertices the frontal map cannot speak for are filled over the mesh
//! ([`HiddenFill`]): those behind other surfaces of the target in its frontal
//! view, and those whose warped position falls outside the reference's
//! coverage.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use glam::{DMat2, DVec2, Vec3};
use rayon::prelude::*;

use crate::maps::project;
use crate::raster::{rasterize, Raster, NO_TRIANGLE};
use crate::rbf::RbfTransform;
use crate::warp::{linear, taps, Taps, VectorMode};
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

/// One channel of a rig: displacements of the vertices that move (sorted
/// by vertex), in the target's model space and units.
#[derive(Clone, Debug, PartialEq)]
pub struct RigChannel {
    /// Channel name (as in the maps).
    pub name: String,
    /// Moving vertices, ascending.
    pub vertices: Vec<u32>,
    /// Their displacements.
    pub deltas: Vec<Vec3>,
}

impl RigChannel {
    /// A channel from one displacement per vertex, keeping those longer than `epsilon`.
    pub fn from_dense(name: String, dense: &[Vec3], epsilon: f32) -> RigChannel {
        let (vertices, deltas) = dense
            .iter()
            .enumerate()
            .filter(|(_, d)| d.length_squared() > epsilon * epsilon)
            .map(|(v, d)| (v as u32, *d))
            .unzip();
        RigChannel {
            name,
            vertices,
            deltas,
        }
    }

    /// One displacement per vertex.
    pub fn to_dense(&self, vertex_count: usize) -> Vec<Vec3> {
        let mut out = vec![Vec3::ZERO; vertex_count];
        for (v, d) in self.vertices.iter().zip(&self.deltas) {
            out[*v as usize] = *d;
        }
        out
    }
}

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
                let (lo, hi) = ((k * CHUNK) as u32, (k * CHUNK + chunk.len()) as u32);
                for (channel, w) in &active {
                    let start = channel.vertices.partition_point(|&v| v < lo);
                    let end = channel.vertices.partition_point(|&v| v < hi);
                    for (v, d) in channel.vertices[start..end]
                        .iter()
                        .zip(&channel.deltas[start..end])
                    {
                        chunk[(*v - lo) as usize] += *d * *w;
                    }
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
    /// Counts of sampled, hidden, uncovered and on-line vertices.
    pub fn source_counts(&self) -> [usize; 4] {
        let mut counts = [0; 4];
        for s in &self.source {
            counts[*s as usize] += 1;
        }
        counts
    }

    /// The sparse rig, dropping displacements no longer than `epsilon`.
    pub fn into_rig(self, names: &[String], epsilon: f32) -> Rig {
        let vertex_count = self.source.len();
        Rig {
            vertex_count,
            channels: names
                .iter()
                .zip(&self.deltas)
                .map(|(n, d)| RigChannel::from_dense(n.clone(), d, epsilon))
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
    let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(triangles.len() * 6);
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if a != b {
                pairs.push((a, b));
                pairs.push((b, a));
            }
        }
    }
    pairs.par_sort_unstable();
    pairs.dedup();
    let mut offsets = vec![0u32; positions.len() + 1];
    for (a, _) in &pairs {
        offsets[*a as usize + 1] += 1;
    }
    for v in 0..positions.len() {
        offsets[v + 1] += offsets[v];
    }
    let neighbours: Vec<u32> = pairs.iter().map(|p| p.1).collect();
    let lengths = pairs
        .iter()
        .map(|(a, b)| (positions[*a as usize] - positions[*b as usize]).length())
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
        if !diffuse {
            return;
        }
        for _ in 0..options.diffuse_sweeps {
            for &v in &band {
                let (lo, hi) = (
                    adj.offsets[v as usize] as usize,
                    adj.offsets[v as usize + 1] as usize,
                );
                if hi == lo {
                    continue;
                }
                let sum: Vec3 = adj.neighbours[lo..hi]
                    .iter()
                    .map(|&u| values[u as usize])
                    .sum();
                values[v as usize] = sum / (hi - lo) as f32;
            }
        }
    });
}

/// Reference pixels on or within `guard_px` of a line where some channel
/// jumps between neighbouring covered pixels by more than `jump` of its
/// largest displacement.
pub fn line_pixels(maps: &MovementMaps, guard_px: u32, jump: f32) -> Vec<bool> {
    let [w, h] = maps.frame.size_px.map(|v| v as usize);
    let global = (0..maps.channels.len())
        .map(|c| maps.max_length(c))
        .fold(0.0, f32::max);
    let scales: Vec<f32> = (0..maps.channels.len())
        .map(|c| maps.max_length(c).max(global * 0.05).max(f32::MIN_POSITIVE))
        .collect();
    let mut line: Vec<bool> =
        (0..w * h)
            .into_par_iter()
            .map(|p| {
                if !maps.covered[p] {
                    return false;
                }
                let (i, j) = (p % w, p / w);
                let neighbours = [
                    (i + 1 < w).then(|| p + 1),
                    (j + 1 < h).then(|| p + w),
                    (i > 0).then(|| p - 1),
                    (j > 0).then(|| p - w),
                ];
                neighbours.into_iter().flatten().any(|q| {
                    maps.covered[q]
                        && maps.channels.iter().zip(&scales).any(|(c, s)| {
                            (c.displacement[p] - c.displacement[q]).length() > jump * s
                        })
                })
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
    let [tw, th] = target_frame.size_px;
    let (cols, rows) = (
        (tw as f64 / DEPTH_CELL_PX).ceil() as usize,
        (th as f64 / DEPTH_CELL_PX).ceil() as usize,
    );
    let cell_of = |q: &Vec3| -> Option<usize> {
        let p = target_frame.pixel_from_model_point(q.truncate()).as_dvec2();
        let (i, j) = ((p.x / DEPTH_CELL_PX).floor(), (p.y / DEPTH_CELL_PX).floor());
        (i >= 0.0 && j >= 0.0 && (i as usize) < cols && (j as usize) < rows)
            .then(|| j as usize * cols + i as usize)
    };
    // Per sampled vertex: reference depth minus its own depth in reference units.
    let offsets: Vec<Option<(usize, f32)>> = per_vertex
        .par_iter()
        .zip(positions)
        .map(|(r, q)| {
            let (taps, map) = r.as_ref().ok()?;
            let depth: f32 = (0..4)
                .map(|k| maps.depth[taps.index[k] as usize] * taps.weight[k])
                .sum();
            let scale = map.determinant().abs().sqrt();
            if scale <= 0.0 {
                return None;
            }
            Some((cell_of(q)?, depth - (q.z as f64 / scale) as f32))
        })
        .collect();
    let mut cells: Vec<Vec<f32>> = vec![Vec::new(); cols * rows];
    for (cell, offset) in offsets.iter().flatten() {
        cells[*cell].push(*offset);
    }
    let median = |values: &mut Vec<f32>| -> Option<f32> {
        if values.is_empty() {
            return None;
        }
        let mid = values.len() / 2;
        values.select_nth_unstable_by(mid, f32::total_cmp);
        Some(values[mid])
    };
    let local: Vec<Option<f32>> = (0..cols * rows)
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
    let tolerance = (tolerance_px / maps.frame.px_per_unit()) as f32;
    per_vertex
        .par_iter_mut()
        .zip(positions)
        .zip(&offsets)
        .for_each(|((r, q), o)| {
            let (Some((cell, _)), Ok((taps, map))) = (o, r.as_mut()) else {
                return;
            };
            let Some(m) = local[*cell] else {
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
    let affine_map = {
        let (m, _) = reference_from_target.affine_part();
        let t = lt_inv * m.inverse() * lr;
        DMat2::from_diagonal(DVec2::splat(t.determinant().abs().sqrt()))
    };
    let size = maps.frame.size_px;
    let [w, h] = size.map(i64::from);
    // Per vertex: its taps into the reference map and its vector map.
    let per_vertex: Vec<Result<(Taps, DMat2), VertexSource>> = positions
        .par_iter()
        .zip(&visible)
        .map(|(q, visible)| {
            if !visible {
                return Err(VertexSource::Hidden);
            }
            let p = target_frame.pixel_from_model_point(q.truncate()).as_dvec2();
            let r = reference_from_target.apply(p);
            let (i, j) = (r.x.floor() as i64, r.y.floor() as i64);
            let on = i >= 0 && j >= 0 && i < w && j < h && maps.covered[(j * w + i) as usize];
            let Some(taps) = on.then(|| taps(size, &maps.covered, r)).flatten() else {
                return Err(VertexSource::Uncovered);
            };
            let map = match options.vectors {
                VectorMode::None => DMat2::IDENTITY,
                VectorMode::Similarity => affine_map,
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
    let mut deltas: Vec<Vec<Vec3>> = maps
        .channels
        .par_iter()
        .map(|channel| {
            per_vertex
                .iter()
                .map(|r| {
                    let Ok((taps, map)) = r else {
                        return Vec3::ZERO;
                    };
                    let d: Vec3 = (0..4)
                        .map(|k| channel.displacement[taps.index[k] as usize] * taps.weight[k])
                        .sum();
                    let xy = *map * DVec2::new(d.x as f64, d.y as f64);
                    let z_scale = map.determinant().abs().sqrt();
                    Vec3::new(xy.x as f32, xy.y as f32, (d.z as f64 * z_scale) as f32)
                })
                .collect()
        })
        .collect();
    let sampled: Vec<bool> = source.iter().map(|s| *s == VertexSource::Sampled).collect();
    let fade = (options.fade_px / target_frame.px_per_unit()) as f32;
    fill(&mut deltas, positions, triangles, &sampled, fade, options);
    RigResult { deltas, source }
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
        assert_eq!(rig.channels[0].vertices, vec![0, 2]);
        let base = vec![Vec3::ZERO; 3];
        let mut out = Vec::new();
        rig.pose(&base, &[0.5, 2.0], &mut out).expect("pose");
        assert_eq!(
            out,
            vec![
                Vec3::X * 0.5,
                Vec3::Z * 2.0,
                Vec3::Y * 0.5 + Vec3::ONE * 2.0
            ]
        );
        assert!(matches!(
            rig.pose(&base, &[1.0], &mut out),
            Err(PoseError::WeightCount { .. })
        ));
        assert_eq!(rig.channels[1].to_dense(3), dense[1]);
    }
}
