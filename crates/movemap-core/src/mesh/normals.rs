//! Smooth vertex normals, and how a morph target changes them.

use glam::Vec3;
use rayon::prelude::*;

use super::VertexDeltas;

/// Area-weighted vertex normals of `triangles` (vertex-index triples):
/// the sum of the cross products of the triangles around each vertex,
/// normalised; zero where a vertex has no triangle of non-zero area.
pub fn vertex_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|v| positions[v as usize]);
        let n = (b - a).cross(c - a);
        for &v in t {
            normals[v as usize] += n;
        }
    }
    normals.iter().map(|n| n.normalize_or_zero()).collect()
}

/// [`vertex_normals`] as unit vectors everywhere: +z (the frontal
/// direction) where a vertex has no triangle of non-zero area. What a file
/// format that needs unit normals (glTF) is given.
pub fn unit_vertex_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut sums = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|v| positions[v as usize]);
        let n = (b - a).cross(c - a);
        for &v in t {
            sums[v as usize] += n;
        }
    }
    sums.into_par_iter().map(unit_or_frontal).collect()
}

/// A unit normal from an area-weighted sum: the sum normalised, or +z (the
/// frontal direction) where it is zero, so that every normal written is a
/// unit vector as glTF requires.
fn unit_or_frontal(sum: Vec3) -> Vec3 {
    let n = sum.normalize_or_zero();
    if n == Vec3::ZERO {
        Vec3::Z
    } else {
        n
    }
}

/// Smooth unit normals of a mesh and, for any morph target, how its
/// shape at weight 1 changes them (glTF's NORMAL morph target: the normal
/// of the shape minus the base normal). The work per target is
/// proportional to what it moves: only the triangles around moving vertices
/// are looked at.
#[derive(Clone, Debug)]
pub struct MorphNormals {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    /// Unit normal of every vertex of the base shape (+z where it has no
    /// triangle of non-zero area).
    base: Vec<Vec3>,
    /// Triangles around vertex `v`: `around[start[v]..start[v + 1]]`.
    start: Vec<u32>,
    around: Vec<u32>,
}

impl MorphNormals {
    /// The base normals of `positions` with `triangles` (vertex-index
    /// triples, each index below `positions.len()`).
    pub fn new(positions: &[Vec3], triangles: &[[u32; 3]]) -> MorphNormals {
        let corners = triangles
            .iter()
            .enumerate()
            .flat_map(|(k, t)| t.iter().map(move |&v| (v, k as u32)));
        let (start, around) = crate::rows::grouped(positions.len(), corners);
        MorphNormals {
            positions: positions.to_vec(),
            triangles: triangles.to_vec(),
            base: unit_vertex_normals(positions, triangles),
            start,
            around,
        }
    }

    /// The base shape's unit normals, one per vertex.
    pub fn base(&self) -> &[Vec3] {
        &self.base
    }

    /// The change of every vertex normal when `position_deltas` (one per
    /// vertex of the base) are added at weight 1: sparse, non-zero only
    /// around what moves. Changes shorter than `keep_above` are dropped.
    ///
    /// # Panics
    /// When `position_deltas` does not have one delta per vertex.
    pub fn deltas(&self, position_deltas: &VertexDeltas, keep_above: f32) -> VertexDeltas {
        let n = self.positions.len();
        assert_eq!(position_deltas.len(), n, "one position delta per vertex");
        // The vertices whose normal can change: those of every triangle
        // around a moving vertex.
        let mut touched = vec![false; n];
        for (v, _) in position_deltas.moving() {
            let v = v as usize;
            for &t in &self.around[self.start[v] as usize..self.start[v + 1] as usize] {
                for &u in &self.triangles[t as usize] {
                    touched[u as usize] = true;
                }
            }
        }
        let changed: Vec<(u32, Vec3)> = touched
            .par_iter()
            .enumerate()
            .filter(|(_, &t)| t)
            .filter_map(|(v, _)| {
                let mut sum = Vec3::ZERO;
                for &t in &self.around[self.start[v] as usize..self.start[v + 1] as usize] {
                    let [a, b, c] = self.triangles[t as usize]
                        .map(|u| self.positions[u as usize] + position_deltas.get(u as usize));
                    sum += (b - a).cross(c - a);
                }
                let delta = unit_or_frontal(sum) - self.base[v];
                (delta.length() > keep_above && delta != Vec3::ZERO).then_some((v as u32, delta))
            })
            .collect();
        let (indices, values) = changed.into_iter().unzip();
        VertexDeltas::sparse(n, indices, values).expect("ascending indices below the count")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 5×5 grid of unit squares in the xy plane, two triangles each.
    fn grid() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let side = 5u32;
        let positions = (0..side * side)
            .map(|k| Vec3::new((k % side) as f32, (k / side) as f32, 0.0))
            .collect();
        let mut triangles = Vec::new();
        for j in 0..side - 1 {
            for i in 0..side - 1 {
                let v = j * side + i;
                triangles.push([v, v + 1, v + side + 1]);
                triangles.push([v, v + side + 1, v + side]);
            }
        }
        (positions, triangles)
    }

    #[test]
    fn a_flat_grid_faces_plus_z_and_an_isolated_vertex_gets_plus_z() {
        let (mut positions, triangles) = grid();
        positions.push(Vec3::new(9.0, 9.0, 9.0));
        let normals = MorphNormals::new(&positions, &triangles);
        assert!(normals
            .base()
            .iter()
            .all(|n| (*n - Vec3::Z).length() < 1e-6));
        assert_eq!(vertex_normals(&positions, &triangles)[25], Vec3::ZERO);
    }

    #[test]
    fn raising_a_vertex_tilts_only_the_normals_around_it_and_matches_a_full_recompute() {
        let (positions, triangles) = grid();
        let normals = MorphNormals::new(&positions, &triangles);
        let centre = 12usize;
        let mut dense = vec![Vec3::ZERO; positions.len()];
        dense[centre] = Vec3::new(0.0, 0.0, 0.5);
        let deltas = normals.deltas(&VertexDeltas::keeping_longer_than(&dense, 0.0), 0.0);
        // The normals of the shape computed from scratch.
        let moved: Vec<Vec3> = positions.iter().zip(&dense).map(|(p, d)| *p + *d).collect();
        let truth = vertex_normals(&moved, &triangles);
        for (v, truth) in truth.iter().enumerate() {
            let expected = *truth - Vec3::Z;
            assert!((deltas.get(v) - expected).length() < 1e-6, "vertex {v}");
        }
        // The raised vertex's own normal stays +z by symmetry only where
        // its ring is symmetric; its neighbours tilt away from it.
        let neighbour = centre + 1;
        assert!(
            deltas.get(neighbour).x > 0.05,
            "{:?}",
            deltas.get(neighbour)
        );
        // Vertices two rings away are untouched and not stored.
        assert_eq!(deltas.get(0), Vec3::ZERO);
        assert!(deltas.moving_count() <= 9, "{}", deltas.moving_count());
    }
}
