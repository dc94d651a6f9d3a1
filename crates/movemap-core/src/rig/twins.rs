//! Vertices that share a position: the copies a glTF (or any exporter)
//! makes where texture coordinates or normals differ between the faces
//! around one point. They are one point of the surface, so the rig treats
//! them as one: it runs on the mesh with each group of twins welded into
//! its first vertex, and every twin gets the displacement of its group.
//! Without this a UV seam cuts the mesh for the hidden fill, and the two
//! sides of the seam, filled apart, open a crack when the face moves.

use glam::Vec3;
use rayon::prelude::*;

use crate::VertexDeltas;

/// A mesh with its twins welded, and the way back to its own vertices.
#[derive(Clone, Debug)]
pub(crate) struct Twins {
    /// Welded vertex of every vertex of the mesh.
    welded_of: Vec<u32>,
    /// Vertices of welded vertex `w`: `members[start[w]..start[w + 1]]`,
    /// ascending (the first is the one it was welded into).
    start: Vec<u32>,
    members: Vec<u32>,
    /// The welded mesh: one position per welded vertex, in the order of
    /// their first vertices, and the triangles (same count and order).
    pub(crate) positions: Vec<Vec3>,
    pub(crate) triangles: Vec<[u32; 3]>,
}

impl Twins {
    /// The welded mesh where some vertices share a position (bit for bit),
    /// `None` where none do.
    pub(crate) fn of(positions: &[Vec3], triangles: &[[u32; 3]]) -> Option<Twins> {
        let n = positions.len();
        let key = |v: usize| {
            let p = positions[v];
            ((p.x.to_bits() as u128) << 96)
                | ((p.y.to_bits() as u128) << 64)
                | ((p.z.to_bits() as u128) << 32)
                | v as u128
        };
        let mut order: Vec<u128> = (0..n).into_par_iter().map(key).collect();
        order.par_sort_unstable();
        let same = |a: u128, b: u128| a >> 32 == b >> 32;
        if !order.windows(2).any(|w| same(w[0], w[1])) {
            return None;
        }
        // The first vertex of each group of equal positions.
        let mut first_of = vec![0u32; n];
        let mut group_start = 0;
        for k in 0..order.len() {
            if k > 0 && !same(order[k - 1], order[k]) {
                group_start = k;
            }
            first_of[order[k] as u32 as usize] = order[group_start] as u32;
        }
        // Welded vertices numbered in the order of their first vertices.
        let mut welded_of = vec![0u32; n];
        let mut welded_positions = Vec::new();
        for v in 0..n {
            let first = first_of[v] as usize;
            if first == v {
                welded_of[v] = welded_positions.len() as u32;
                welded_positions.push(positions[v]);
            } else {
                welded_of[v] = welded_of[first];
            }
        }
        let (start, members) = crate::rows::grouped(
            welded_positions.len(),
            welded_of.iter().enumerate().map(|(v, &w)| (w, v as u32)),
        );
        let welded_triangles = triangles
            .iter()
            .map(|t| t.map(|v| welded_of[v as usize]))
            .collect();
        Some(Twins {
            welded_of,
            start,
            members,
            positions: welded_positions,
            triangles: welded_triangles,
        })
    }

    /// Per vertex of the mesh, the value of its welded vertex.
    pub(crate) fn expand<T: Copy>(&self, welded: &[T]) -> Vec<T> {
        self.welded_of.iter().map(|&w| welded[w as usize]).collect()
    }

    /// The displacements of the welded vertices given to every vertex of
    /// their group, stored as the input is (dense or sparse).
    pub(crate) fn expand_deltas(&self, welded: &VertexDeltas) -> VertexDeltas {
        let n = self.welded_of.len();
        if !welded.is_sparse() {
            return VertexDeltas::dense(self.expand(&welded.to_dense()));
        }
        let mut entries: Vec<(u32, Vec3)> = welded
            .moving()
            .flat_map(|(w, d)| {
                let w = w as usize;
                self.members[self.start[w] as usize..self.start[w + 1] as usize]
                    .iter()
                    .map(move |&v| (v, d))
            })
            .collect();
        entries.sort_unstable_by_key(|&(v, _)| v);
        let (indices, values) = entries.into_iter().unzip();
        VertexDeltas::sparse(n, indices, values).expect("each vertex once, below the count")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twins_weld_into_their_first_vertex_and_expand_back() {
        // A quad split along its diagonal with vertices 0 and 2 copied (4,
        // 5), as an exporter does at a UV seam.
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
        ];
        let triangles = [[0, 1, 2], [4, 5, 3]];
        let twins = Twins::of(&positions, &triangles).expect("twins");
        assert_eq!(twins.positions, positions[..4]);
        assert_eq!(twins.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(
            twins.expand(&[10, 11, 12, 13]),
            vec![10, 11, 12, 13, 10, 12]
        );
        let welded = VertexDeltas::sparse(4, vec![2], vec![Vec3::Z]).expect("sparse");
        let full = twins.expand_deltas(&welded);
        assert!(full.is_sparse());
        assert_eq!(
            full.to_dense(),
            vec![
                Vec3::ZERO,
                Vec3::ZERO,
                Vec3::Z,
                Vec3::ZERO,
                Vec3::ZERO,
                Vec3::Z
            ]
        );
        let dense = VertexDeltas::dense(vec![Vec3::X, Vec3::Y, Vec3::Z, Vec3::ONE]);
        assert_eq!(
            twins.expand_deltas(&dense).to_dense(),
            vec![Vec3::X, Vec3::Y, Vec3::Z, Vec3::ONE, Vec3::X, Vec3::Z]
        );
    }

    #[test]
    fn a_mesh_without_twins_is_left_alone() {
        let positions = vec![Vec3::ZERO, Vec3::X, Vec3::Y, -Vec3::ZERO];
        assert!(Twins::of(&positions, &[[0, 1, 2], [3, 1, 2]]).is_none());
    }
}
