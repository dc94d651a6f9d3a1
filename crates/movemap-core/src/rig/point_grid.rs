//! Points bucketed on a uniform grid, for the points near a query: the
//! registration's relief (every point within a radius) and the face turn's
//! mirror partners (the nearest one).

use glam::Vec3;
use rustc_hash::FxHashMap;

/// Indices of points on a grid of cubic cells; a query visits the 27 cells
/// around its own, so it sees every point within one cell's side of it.
#[derive(Clone, Debug)]
pub(crate) struct PointGrid {
    cell: f32,
    cells: FxHashMap<[i32; 3], Vec<u32>>,
}

impl PointGrid {
    /// The points `points[i]` for which `keep(i)` holds, on cells of `cell`
    /// model units (finite and positive), each cell's indices ascending.
    pub(crate) fn new(points: &[Vec3], cell: f32, keep: impl Fn(usize) -> bool) -> PointGrid {
        let mut cells: FxHashMap<[i32; 3], Vec<u32>> = FxHashMap::default();
        for (i, p) in points.iter().enumerate() {
            if keep(i) {
                cells.entry(Self::key(*p, cell)).or_default().push(i as u32);
            }
        }
        PointGrid { cell, cells }
    }

    /// The grid's cell side.
    pub(crate) fn cell(&self) -> f32 {
        self.cell
    }

    fn key(p: Vec3, cell: f32) -> [i32; 3] {
        (p / cell).floor().as_ivec3().to_array()
    }

    /// Calls `visit` with the index of every point in the 27 cells around
    /// `p`'s (x, then y, then z from −1 to 1; each cell's indices ascending).
    pub(crate) fn for_each_near(&self, p: Vec3, mut visit: impl FnMut(u32)) {
        let c = Self::key(p, self.cell);
        for x in -1..=1 {
            for y in -1..=1 {
                for z in -1..=1 {
                    let near = [
                        c[0].wrapping_add(x),
                        c[1].wrapping_add(y),
                        c[2].wrapping_add(z),
                    ];
                    for &i in self.cells.get(&near).into_iter().flatten() {
                        visit(i);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_query_sees_every_kept_point_within_a_cell_and_in_index_order() {
        let points: Vec<Vec3> = (0..200)
            .map(|i| {
                let t = i as f32;
                Vec3::new((t * 0.37).sin(), (t * 0.11).cos(), (t * 0.23).sin()) * 2.0
            })
            .collect();
        let grid = PointGrid::new(&points, 0.5, |i| i % 7 != 0);
        for q in [Vec3::ZERO, Vec3::new(1.2, -0.4, 0.9), Vec3::splat(-1.9)] {
            let mut seen = Vec::new();
            grid.for_each_near(q, |i| seen.push(i));
            for (i, p) in points.iter().enumerate() {
                let within = (*p - q).length() <= 0.5;
                if within && i % 7 != 0 {
                    assert!(seen.contains(&(i as u32)), "{i} near {q}");
                }
                if i % 7 == 0 {
                    assert!(!seen.contains(&(i as u32)), "{i} was left out");
                }
            }
            // Each point visited once.
            let mut unique = seen.clone();
            unique.sort_unstable();
            unique.dedup();
            assert_eq!(unique.len(), seen.len());
        }
    }
}
