//! How well maps reproduce the displacements they were built from: sample
//! each channel at the projection of every neutral vertex and compare with
//! the vertex's own displacement.

use std::collections::HashMap;

use glam::Vec3;

use crate::maps::project;
use crate::MovementMaps;

/// Which vertices a relative RMS is taken over.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SetError {
    /// Relative RMS: √(Σ|sampled − true|² / Σ|true|²); `None` when the set
    /// holds less than 0.1 % of the channel's movement energy (Σ|true|²) over
    /// all vertices, where a relative error means nothing.
    pub relative_rms: Option<f64>,
    /// Number of vertices in the set.
    pub vertices: usize,
}

/// Reproduction errors of one channel.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelError {
    /// Channel name.
    pub name: String,
    /// Visible vertices away from the lines where surfaces meet or end.
    pub visible_away: SetError,
    /// Visible vertices near those lines (closed lips, eyelids, mesh edges).
    pub visible_near: SetError,
    /// All visible vertices.
    pub visible: SetError,
    /// All vertices of the rasterised mesh (hidden ones sample whatever lies in front).
    pub all: SetError,
}

/// How vertices are classified.
///
/// A vertex is **visible** when the front triangle at the pixel holding its
/// projection lies within two rings of it on the mesh (so the surface seen
/// there is the vertex's own). A pixel is on a **line where surfaces meet**
/// when a neighbouring pixel's front triangle is not within two rings of its
/// own (closed lips, an eyelid over the eyeball, the chin over the neck), when
/// its neighbour is uncovered (the silhouette), or when a boundary edge of
/// the mesh passes by; a vertex is **near** a line when its pixel is within
/// `near_line_px` of such a pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalOptions {
    /// Radius around line pixels, in pixels.
    pub near_line_px: f64,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions { near_line_px: 3.0 }
    }
}

/// For each vertex, the sorted vertices within two edge rings (itself included).
fn two_rings(vertex_count: usize, triangles: &[[u32; 3]]) -> Vec<Vec<u32>> {
    let mut one: Vec<Vec<u32>> = vec![Vec::new(); vertex_count];
    for t in triangles {
        for &a in t {
            one[a as usize].extend_from_slice(t);
        }
    }
    for ring in &mut one {
        ring.sort_unstable();
        ring.dedup();
    }
    one.iter()
        .map(|ring| {
            let mut two: Vec<u32> = ring
                .iter()
                .flat_map(|&b| one[b as usize].iter().copied())
                .collect();
            two.sort_unstable();
            two.dedup();
            two
        })
        .collect()
}

fn near_each_other(rings: &[Vec<u32>], t: [u32; 3], u: [u32; 3]) -> bool {
    t.iter()
        .any(|&a| u.iter().any(|b| rings[a as usize].binary_search(b).is_ok()))
}

/// Pixels on lines where surfaces meet or end (see [`EvalOptions`]), dilated by `radius_px`.
fn line_mask(
    raster: &crate::maps::raster::Raster,
    triangles: &[[u32; 3]],
    rings: &[Vec<u32>],
    boundary: &[bool],
    radius_px: f64,
) -> Vec<bool> {
    use crate::maps::raster::NO_TRIANGLE;
    let [w, h] = raster.size_px;
    let (w, h) = (w as usize, h as usize);
    let mut line = boundary.to_vec();
    for j in 0..h {
        for i in 0..w {
            let at = j * w + i;
            let t = raster.triangle[at];
            for (ni, nj) in [(i + 1, j), (i, j + 1)] {
                if ni >= w || nj >= h {
                    continue;
                }
                let n = nj * w + ni;
                let u = raster.triangle[n];
                let meets = match (t == NO_TRIANGLE, u == NO_TRIANGLE) {
                    (true, true) => false,
                    (true, false) | (false, true) => true,
                    (false, false) => {
                        t != u
                            && !near_each_other(rings, triangles[t as usize], triangles[u as usize])
                    }
                };
                if meets {
                    line[at] = true;
                    line[n] = true;
                }
            }
        }
    }
    let r = radius_px.max(0.0);
    let reach = r.ceil() as i64;
    let mut near = vec![false; w * h];
    for j in 0..h as i64 {
        for i in 0..w as i64 {
            if !line[(j as usize) * w + i as usize] {
                continue;
            }
            for dj in -reach..=reach {
                for di in -reach..=reach {
                    let (x, y) = (i + di, j + dj);
                    if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                        continue;
                    }
                    if ((di * di + dj * dj) as f64).sqrt() <= r {
                        near[y as usize * w + x as usize] = true;
                    }
                }
            }
        }
    }
    near
}

/// The boundary edges (used by one triangle only) of a triangle mesh.
pub fn boundary_edges(triangles: &[[u32; 3]]) -> Vec<[u32; 2]> {
    let mut count: HashMap<[u32; 2], u32> = HashMap::new();
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *count.entry([a.min(b), a.max(b)]).or_default() += 1;
        }
    }
    let mut edges: Vec<[u32; 2]> = count
        .into_iter()
        .filter(|(_, c)| *c == 1)
        .map(|(e, _)| e)
        .collect();
    edges.sort_unstable();
    edges
}

/// Per pixel: true within `radius_px` of a projected segment.
fn near_mask(size_px: [u32; 2], points: &[Vec3], edges: &[[u32; 2]], radius_px: f64) -> Vec<bool> {
    let [w, h] = size_px;
    let mut mask = vec![false; w as usize * h as usize];
    let r = radius_px as f32;
    for &[a, b] in edges {
        let (p, q) = (points[a as usize].truncate(), points[b as usize].truncate());
        let lo = p.min(q) - glam::Vec2::splat(r + 1.0);
        let hi = p.max(q) + glam::Vec2::splat(r + 1.0);
        let (i0, j0) = (lo.x.max(0.0) as u32, lo.y.max(0.0) as u32);
        let (i1, j1) = (hi.x.min(w as f32 - 1.0), hi.y.min(h as f32 - 1.0));
        if i1 < 0.0 || j1 < 0.0 {
            continue;
        }
        let d = q - p;
        let len2 = d.length_squared().max(1e-12);
        for j in j0..=j1 as u32 {
            for i in i0..=i1 as u32 {
                let c = glam::Vec2::new(i as f32 + 0.5, j as f32 + 0.5);
                let t = ((c - p).dot(d) / len2).clamp(0.0, 1.0);
                if (p + d * t - c).length() <= r {
                    mask[(j * w + i) as usize] = true;
                }
            }
        }
    }
    mask
}

#[derive(Default)]
struct Accumulator {
    error: f64,
    truth: f64,
    vertices: usize,
}

impl Accumulator {
    fn add(&mut self, sampled: Vec3, truth: Vec3) {
        self.error += (sampled - truth).as_dvec3().length_squared();
        self.truth += truth.as_dvec3().length_squared();
        self.vertices += 1;
    }

    fn finish(&self, channel_energy: f64) -> SetError {
        let enough = self.truth > 1e-18 && self.truth >= 1e-3 * channel_energy;
        SetError {
            relative_rms: enough.then(|| (self.error / self.truth).sqrt()),
            vertices: self.vertices,
        }
    }
}

/// Samples every channel of `maps` at the projection of each vertex used by
/// `triangles` and compares with `deltas[c][vertex]` (channel order as in the maps).
pub fn reproduction_errors(
    maps: &MovementMaps,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    deltas: &[&[Vec3]],
    options: EvalOptions,
) -> Vec<ChannelError> {
    let points = project(&maps.frame, positions);
    let raster = crate::maps::raster::rasterize(&points, triangles, maps.frame.size_px);
    let rings = two_rings(positions.len(), triangles);
    let boundary = near_mask(
        maps.frame.size_px,
        &points,
        &boundary_edges(triangles),
        0.75,
    );
    let near = line_mask(&raster, triangles, &rings, &boundary, options.near_line_px);
    let mut used = vec![false; positions.len()];
    for t in triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    let [w, h] = maps.frame.size_px;
    // Per vertex: visible?, near a line?
    let classes: Vec<Option<(bool, bool)>> = points
        .iter()
        .enumerate()
        .map(|(v, p)| {
            if !used[v] {
                return None;
            }
            let (i, j) = (p.x.floor(), p.y.floor());
            if !(i >= 0.0 && j >= 0.0 && i < w as f32 && j < h as f32) {
                return Some((false, false));
            }
            let at = (j as u32 * w + i as u32) as usize;
            let front = raster.triangle[at];
            let visible = front != crate::maps::raster::NO_TRIANGLE
                && triangles[front as usize]
                    .iter()
                    .any(|b| rings[v].binary_search(b).is_ok());
            Some((visible, near[at]))
        })
        .collect();
    maps.channels
        .iter()
        .zip(deltas)
        .enumerate()
        .map(|(c, (channel, truth))| {
            let (mut away, mut near_acc, mut visible, mut all) = Default::default();
            for (v, class) in classes.iter().enumerate() {
                let Some((is_visible, is_near)) = *class else {
                    continue;
                };
                let sampled = maps.sample(c, points[v].truncate()).unwrap_or(Vec3::ZERO);
                let t = truth[v];
                Accumulator::add(&mut all, sampled, t);
                if is_visible {
                    Accumulator::add(&mut visible, sampled, t);
                    if is_near {
                        Accumulator::add(&mut near_acc, sampled, t);
                    } else {
                        Accumulator::add(&mut away, sampled, t);
                    }
                }
            }
            let energy = all.truth;
            let finish = |a: &Accumulator| a.finish(energy);
            ChannelError {
                name: channel.name.clone(),
                visible_away: finish(&away),
                visible_near: finish(&near_acc),
                visible: finish(&visible),
                all: finish(&all),
            }
        })
        .collect()
}

/// Mean of the defined relative RMS values of one set over channels.
pub fn mean_relative_rms(errors: &[ChannelError], set: impl Fn(&ChannelError) -> SetError) -> f64 {
    let values: Vec<f64> = errors.iter().filter_map(|e| set(e).relative_rms).collect();
    if values.is_empty() {
        0.0
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boundary_of_a_quad_is_its_four_sides() {
        let edges = boundary_edges(&[[0, 1, 2], [0, 2, 3]]);
        assert_eq!(edges, vec![[0, 1], [0, 3], [1, 2], [2, 3]]);
    }
}
