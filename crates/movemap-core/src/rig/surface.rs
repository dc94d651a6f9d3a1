//! Correspondence in 3D (issue 7, beyond the paper): a target vertex carried
//! into the reference's space by the anchor warp (x, y) and a registered
//! depth (z) is matched to the closest point of the reference surface whose
//! normal agrees with its own, so lips and eyelids stay on their own side,
//! and takes the reference's displacement there exactly (barycentric on the
//! reference triangle, no resampling).

use rustc_hash::FxHashMap;

use glam::Vec3;
use rayon::prelude::*;

/// Most (cell, triangle) entries of a [`SurfaceLookup`]'s grid, or
/// [`GRID_ENTRIES_PER_TRIANGLE`] per triangle where that is more.
pub const MAX_GRID_ENTRIES: usize = 1 << 21;

/// Grid entries a [`SurfaceLookup`] may hold per triangle: every triangle
/// lies in at least one cell, so a bound below the triangle count could
/// never be met (a 4.4 M-triangle target hung its registration doubling the
/// cell for ever).
pub const GRID_ENTRIES_PER_TRIANGLE: usize = 8;

/// A reference surface with a uniform grid over its triangles for
/// closest-point queries.
pub struct SurfaceLookup {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    normals: Vec<Vec3>,
    /// Per triangle: centre and radius of a sphere around it.
    spheres: Vec<(Vec3, f32)>,
    cell: f32,
    grid: FxHashMap<[i32; 3], Vec<u32>>,
    /// Cells of [`COARSE_CELLS`] × `cell` that some triangle's box touches:
    /// a query with none of them within its reach has no match, found
    /// without visiting each of its (2 reach / cell + 1)³ cells (the
    /// registration's reference vertices beyond a face-only target:
    /// MediaPipe's rig 635–764 → 449–466 ms, the same matches).
    coarse: rustc_hash::FxHashSet<[i32; 3]>,
}

/// Side of a [`SurfaceLookup`]'s coarse cells, in its cells.
const COARSE_CELLS: i32 = 4;

/// A point found on the reference surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// The reference triangle.
    pub triangle: u32,
    /// Barycentric weights of its corners.
    pub weights: [f32; 3],
    /// Distance from the query point.
    pub distance: f32,
}

fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> [f32; 3] {
    // Ericson, Real-Time Collision Detection, 5.1.5.
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return [1.0, 0.0, 0.0];
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return [0.0, 1.0, 0.0];
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return [1.0 - v, v, 0.0];
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return [0.0, 0.0, 1.0];
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return [1.0 - w, 0.0, w];
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return [0.0, 1.0 - w, w];
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    [1.0 - v - w, v, w]
}

impl SurfaceLookup {
    /// The grid over `triangles` with cells of `cell` model units, or
    /// coarser: at least the median triangle's largest box side, then doubled until the triangles' boxes cover at most
    /// [`MAX_GRID_ENTRIES`] cells in all, or [`GRID_ENTRIES_PER_TRIANGLE`]
    /// per triangle where that is more (a crafted file's huge triangle
    /// cannot make it loop over (extent / cell)³ cells), and no further than
    /// one cell over the whole surface. Matches do not depend on the cell
    /// size; only the search's speed does.
    ///
    /// `positions` must be finite (as [`super::ReferenceMesh`] checks).
    pub fn new(positions: &[Vec3], triangles: &[[u32; 3]], cell: f32) -> SurfaceLookup {
        Self::with_entry_limit(positions, triangles, cell, MAX_GRID_ENTRIES)
    }

    /// [`SurfaceLookup::new`] with `max_entries` in place of [`MAX_GRID_ENTRIES`].
    fn with_entry_limit(
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        cell: f32,
        max_entries: usize,
    ) -> SurfaceLookup {
        let entries = |cell: f32| -> f64 {
            let key = |p: Vec3| (p / cell).floor();
            triangles
                .iter()
                .map(|tri| {
                    let [a, b, c] = tri.map(|v| positions[v as usize]);
                    let span = key(a.max(b).max(c)) - key(a.min(b).min(c)) + Vec3::ONE;
                    span.x as f64 * span.y as f64 * span.z as f64
                })
                .sum()
        };
        let mut cell = if cell.is_finite() && cell > 0.0 {
            cell
        } else {
            1.0
        };
        // At least the median triangle's box side: a coarse target's
        // triangle would otherwise be listed in, and tested from, a hundred
        // cells (MakeHuman's head carried into the reference's pixels: rig
        // 630 → 290 ms).
        let mut sides: Vec<f32> = triangles
            .iter()
            .map(|tri| {
                let [a, b, c] = tri.map(|v| positions[v as usize]);
                (a.max(b).max(c) - a.min(b).min(c)).max_element()
            })
            .collect();
        if !sides.is_empty() {
            let middle = sides.len() / 2;
            let (_, median, _) = sides.select_nth_unstable_by(middle, f32::total_cmp);
            if median.is_finite() {
                cell = cell.max(*median);
            }
        }
        let limit = max_entries.max(GRID_ENTRIES_PER_TRIANGLE * triangles.len()) as f64;
        let extent = triangles
            .iter()
            .flatten()
            .map(|&v| positions[v as usize])
            .fold(None, |b: Option<(Vec3, Vec3)>, p| {
                Some(b.map_or((p, p), |(lo, hi)| (lo.min(p), hi.max(p))))
            })
            .map_or(0.0, |(lo, hi)| (hi - lo).max_element());
        while cell < extent && entries(cell) > limit {
            cell *= 2.0;
        }
        let key = |p: Vec3| (p / cell).floor().as_ivec3().to_array();
        let mut grid: FxHashMap<[i32; 3], Vec<u32>> = FxHashMap::default();
        let mut normals = Vec::with_capacity(triangles.len());
        let spheres = triangles
            .iter()
            .map(|tri| {
                let [a, b, c] = tri.map(|v| positions[v as usize]);
                let centre = (a + b + c) / 3.0;
                let radius = (a - centre)
                    .length()
                    .max((b - centre).length())
                    .max((c - centre).length());
                (centre, radius)
            })
            .collect();
        for (t, tri) in triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|v| positions[v as usize]);
            normals.push((b - a).cross(c - a).normalize_or_zero());
            let (lo, hi) = (key(a.min(b).min(c)), key(a.max(b).max(c)));
            for x in lo[0]..=hi[0] {
                for y in lo[1]..=hi[1] {
                    for z in lo[2]..=hi[2] {
                        grid.entry([x, y, z]).or_default().push(t as u32);
                    }
                }
            }
        }
        // A coarse cell is COARSE_CELLS³ whole cells (both floored from the
        // same origin): occupied where one of its cells is.
        let coarse = grid
            .keys()
            .map(|k| k.map(|c| c.div_euclid(COARSE_CELLS)))
            .collect();
        SurfaceLookup {
            positions: positions.to_vec(),
            triangles: triangles.to_vec(),
            normals,
            spheres,
            cell,
            grid,
            coarse,
        }
    }

    /// Whether a coarse cell within `reach` of `p` (by boxes) holds a
    /// triangle: where none does, no triangle is within `reach`.
    fn anything_within(&self, p: Vec3, reach: f32) -> bool {
        // Through the cells' own keys, as the coarse cells were made: a
        // triangle's cell within the box is in a coarse cell within it.
        let coarse = |q: Vec3| {
            (q / self.cell)
                .floor()
                .as_ivec3()
                .div_euclid(glam::IVec3::splat(COARSE_CELLS))
        };
        let (lo, hi) = (coarse(p - reach), coarse(p + reach));
        // A reach of many coarse cells: not worth the test.
        if (hi - lo).max_element() > 8 {
            return true;
        }
        for x in lo.x..=hi.x {
            for y in lo.y..=hi.y {
                for z in lo.z..=hi.z {
                    if self.coarse.contains(&[x, y, z]) {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// The closest point within `max_distance` of `p` on a triangle whose
    /// normal (by its winding) has a dot product of at least `min_dot` with
    /// `normal`; of points equally close, the one on the triangle listed
    /// first, so the match does not depend on the grid or on the order of
    /// the search.
    pub fn closest(
        &self,
        p: Vec3,
        normal: Vec3,
        max_distance: f32,
        min_dot: f32,
    ) -> Option<SurfacePoint> {
        self.closest_near(p, normal, max_distance, min_dot, None)
    }

    /// [`SurfaceLookup::closest`], tried first on triangle `hint` (the match
    /// of a nearby or earlier query): a close hint bounds the search from
    /// the start. The match is the same with any hint.
    pub fn closest_near(
        &self,
        p: Vec3,
        normal: Vec3,
        max_distance: f32,
        min_dot: f32,
        hint: Option<u32>,
    ) -> Option<SurfacePoint> {
        if !self.anything_within(p, max_distance) {
            return None;
        }
        let reach = (max_distance / self.cell).ceil() as i32;
        let centre = (p / self.cell).floor().as_ivec3();
        let mut best: Option<SurfacePoint> = None;
        let consider = |best: &mut Option<SurfacePoint>, t: u32| {
            let [a, b, c] = self.triangles[t as usize].map(|v| self.positions[v as usize]);
            let w = closest_on_triangle(p, a, b, c);
            let d = (a * w[0] + b * w[1] + c * w[2] - p).length();
            let better = best.is_none_or(|b| d < b.distance || (d == b.distance && t < b.triangle));
            if d <= max_distance && better {
                *best = Some(SurfacePoint {
                    triangle: t,
                    weights: w,
                    distance: d,
                });
            }
        };
        if let Some(t) = hint.filter(|&t| (t as usize) < self.triangles.len()) {
            if self.normals[t as usize].dot(normal) >= min_dot {
                consider(&mut best, t);
            }
        }
        // Shells of cells nearest first: every point outside shells 0..=r
        // lies beyond a face of their box, so once the best match is nearer
        // than the nearest face, no farther shell can hold a closer one
        // (most of the registration's later passes end at shell 0).
        for r in 0..=reach {
            for x in -r..=r {
                for y in -r..=r {
                    for z in -r..=r {
                        if x.abs().max(y.abs()).max(z.abs()) != r {
                            continue;
                        }
                        let key = centre + glam::IVec3::new(x, y, z);
                        // A cell wholly beyond the best so far holds no
                        // closer point (its triangles that reach nearer are
                        // listed in the nearer cells too).
                        let bound = best.map_or(max_distance, |b| b.distance);
                        let lo = key.as_vec3() * self.cell;
                        let gap = (lo - p).max(p - (lo + self.cell)).max(Vec3::ZERO);
                        if gap.length_squared() > bound * bound {
                            continue;
                        }
                        let Some(cell) = self.grid.get(&key.to_array()) else {
                            continue;
                        };
                        for &t in cell {
                            if self.normals[t as usize].dot(normal) < min_dot {
                                continue;
                            }
                            // No point of the triangle can beat the best so far.
                            let (centre, radius) = self.spheres[t as usize];
                            let bound = best.map_or(max_distance, |b| b.distance);
                            if (centre - p).length() - radius > bound {
                                continue;
                            }
                            consider(&mut best, t);
                        }
                    }
                }
            }
            let lo = (centre - r).as_vec3() * self.cell;
            let hi = (centre + r + 1).as_vec3() * self.cell;
            let margin = (p - lo).min(hi - p).min_element();
            if best.is_some_and(|b| b.distance < margin) {
                break;
            }
        }
        best
    }

    /// Per query point, its match ([`SurfaceLookup::closest`]), in parallel.
    pub fn closest_all(
        &self,
        points: &[Vec3],
        normals: &[Vec3],
        max_distance: f32,
        min_dot: f32,
    ) -> Vec<Option<SurfacePoint>> {
        points
            .par_iter()
            .zip(normals)
            .map(|(p, n)| self.closest(*p, *n, max_distance, min_dot))
            .collect()
    }

    /// The value of per-vertex `values` at a surface point.
    pub fn interpolate(&self, point: &SurfacePoint, values: &[Vec3]) -> Vec3 {
        let [a, b, c] = self.triangles[point.triangle as usize];
        values[a as usize] * point.weights[0]
            + values[b as usize] * point.weights[1]
            + values[c as usize] * point.weights[2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_facing_sheets_keep_each_point_on_its_own_side() {
        // A lower sheet at z = 0 facing +z and an upper one at z = 0.2 facing −z
        // (like two lips pressed together): a point between them, nearer the
        // upper one, still finds the lower sheet when its normal faces +z.
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 0.2),
            Vec3::new(0.0, 1.0, 0.2),
            Vec3::new(1.0, 0.0, 0.2),
        ];
        let triangles = vec![[0, 1, 2], [3, 4, 5]];
        let lookup = SurfaceLookup::new(&positions, &triangles, 0.25);
        let p = Vec3::new(0.25, 0.25, 0.15);
        let up = lookup.closest(p, Vec3::Z, 1.0, 0.3).expect("lower sheet");
        assert_eq!(up.triangle, 0);
        assert!((up.distance - 0.15).abs() < 1e-6);
        let down = lookup.closest(p, -Vec3::Z, 1.0, 0.3).expect("upper sheet");
        assert_eq!(down.triangle, 1);
        // Barycentric interpolation is exact for a linear field.
        let values: Vec<Vec3> = positions.iter().map(|q| *q * 2.0 + Vec3::ONE).collect();
        let q = lookup.interpolate(&up, &values);
        assert!((q - (Vec3::new(0.25, 0.25, 0.0) * 2.0 + Vec3::ONE)).length() < 1e-5);
        assert!(lookup.closest(p, Vec3::X, 1.0, 0.3).is_none());
        assert!(lookup
            .closest(Vec3::splat(5.0), Vec3::Z, 1.0, 0.3)
            .is_none());
    }

    #[test]
    fn a_match_a_coarse_cell_away_is_found_and_one_beyond_reach_is_not() {
        // A small triangle at the origin, cells of 0.1 (coarse cells 0.4):
        // a point 0.39 above it lies in another coarse cell and still finds
        // it within a reach of 0.4; at 0.41 it is out of reach.
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.1, 0.0, 0.0),
            Vec3::new(0.0, 0.1, 0.0),
        ];
        let lookup = SurfaceLookup::new(&positions, &[[0, 1, 2]], 0.1);
        for (z, found) in [(0.39f32, true), (-0.39, true), (0.41, false), (0.2, true)] {
            let p = Vec3::new(0.02, 0.02, z);
            let m = lookup.closest(p, Vec3::Z, 0.4, -2.0);
            assert_eq!(m.is_some(), found, "z = {z}");
            if let Some(m) = m {
                assert!((m.distance - z.abs()).abs() < 1e-6);
            }
        }
        // Sideways too, across several coarse cells.
        let far = Vec3::new(0.45, 0.02, 0.0);
        let m = lookup
            .closest(far, Vec3::Z, 0.4, -2.0)
            .expect("within reach");
        assert!(
            (m.distance - 0.35f32.hypot(0.02)).abs() < 1e-5,
            "{}",
            m.distance
        );
    }

    #[test]
    fn more_triangles_than_the_entry_limit_still_make_a_grid() {
        // 200 small triangles along x, against a limit of 16 entries: every
        // triangle needs a cell, so the grid settles at 8 entries per
        // triangle (or one cell over the whole strip) instead of doubling
        // its cell for ever; each triangle is still found.
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        for i in 0..200u32 {
            let x = i as f32 * 0.01;
            positions.extend([
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x + 0.005, 0.0, 0.0),
                Vec3::new(x, 0.005, 0.0),
            ]);
            triangles.push([3 * i, 3 * i + 1, 3 * i + 2]);
        }
        let lookup = SurfaceLookup::with_entry_limit(&positions, &triangles, 1e-4, 16);
        let entries: usize = lookup.grid.values().map(Vec::len).sum();
        assert!(entries <= 8 * triangles.len(), "{entries} entries");
        for i in [0u32, 57, 199] {
            let p = Vec3::new(i as f32 * 0.01 + 0.001, 0.001, 0.0005);
            let found = lookup.closest(p, Vec3::Z, 0.002, 0.3).expect("match");
            assert_eq!(found.triangle, i);
        }
    }

    #[test]
    fn a_huge_triangle_coarsens_the_grid_and_finds_the_same_match() {
        // One triangle 2000 units across with cells of 0.001: 4·10¹² cells
        // if taken as asked; the grid coarsens and the match is unchanged.
        let positions = vec![
            Vec3::new(-1e3, -1e3, 0.0),
            Vec3::new(1e3, -1e3, 0.0),
            Vec3::new(0.0, 1e3, 0.0),
        ];
        let triangles = vec![[0, 1, 2]];
        let fine = SurfaceLookup::new(&positions, &triangles, 0.001);
        assert!(fine.grid.values().map(Vec::len).sum::<usize>() <= MAX_GRID_ENTRIES);
        let p = Vec3::new(3.0, 4.0, 0.05);
        let found = fine.closest(p, Vec3::Z, 0.1, 0.3).expect("match");
        assert_eq!(found.triangle, 0);
        assert!((found.distance - 0.05).abs() < 1e-4, "{}", found.distance);
    }

    #[test]
    fn the_match_depends_on_neither_the_grid_nor_the_hint() {
        // A wavy sheet of 24 × 24 squares 0.1 across, each split in two, and
        // queries above it, some straight above its vertices and edges
        // (equally close to several triangles): grids of three cell sizes,
        // with and without hints, give bit for bit the same matches.
        let k = 24;
        let positions: Vec<Vec3> = (0..=k)
            .flat_map(|j| (0..=k).map(move |i| (i, j)))
            .map(|(i, j)| {
                let (x, y) = (i as f32 * 0.1, j as f32 * 0.1);
                Vec3::new(x, y, 0.15 * (2.0 * x).sin() * (1.5 * y).cos())
            })
            .collect();
        let at = |i: u32, j: u32| j * (k + 1) + i;
        let triangles: Vec<[u32; 3]> = (0..k)
            .flat_map(|j| (0..k).map(move |i| (i, j)))
            .flat_map(|(i, j)| {
                [
                    [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                    [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                ]
            })
            .collect();
        let mut state = 12345u64;
        let mut random = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let queries: Vec<(Vec3, Vec3)> = (0..400)
            .map(|q| {
                let (x, y) = if q % 4 == 0 {
                    // Straight above a vertex or an edge's midpoint.
                    ((q % 23) as f32 * 0.1, (q % 19) as f32 * 0.05)
                } else {
                    (random() * 2.4, random() * 2.4)
                };
                let p = Vec3::new(x, y, random() * 0.4 - 0.2);
                let normal = Vec3::new(random() - 0.5, random() - 0.5, 1.0).normalize();
                (p, normal)
            })
            .collect();
        let lookups: Vec<SurfaceLookup> = [0.1, 0.25, 0.7]
            .iter()
            .map(|&cell| SurfaceLookup::new(&positions, &triangles, cell))
            .collect();
        assert!(lookups[0].cell < lookups[1].cell && lookups[1].cell < lookups[2].cell);
        let mut found = 0;
        for (q, &(p, normal)) in queries.iter().enumerate() {
            let first = lookups[0].closest(p, normal, 0.3, 0.5);
            found += first.is_some() as usize;
            for lookup in &lookups {
                // Hints: none, far, and the match's neighbours (which
                // share its edges, and its distance where it lies on one).
                let near = first.map_or(0, |m| m.triangle);
                let hints =
                    [0, 1, 2, 47, 48, 49].map(|d| Some((near + d).saturating_sub(1).min(1151)));
                for hint in [None, Some(q as u32 % 1152)].into_iter().chain(hints) {
                    let other = lookup.closest_near(p, normal, 0.3, 0.5, hint);
                    assert_eq!(other, first, "query {q} at {p}, cell {}", lookup.cell);
                }
            }
        }
        assert!(found > 300, "{found} of 400 queries found a match");
    }
}
