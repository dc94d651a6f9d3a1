//! A named morph target: one displacement per vertex.

use glam::Vec3;

/// A named morph target (blend shape): one displacement per vertex, in model
/// units, added to the base positions at weight 1.
#[derive(Clone, Debug, PartialEq)]
pub struct MorphTarget {
    /// The channel name, e.g. `jawOpen` or `mouthSmile_L`.
    pub name: String,
    /// Displacement of every vertex (a vector, not a position).
    pub position_deltas: Vec<Vec3>,
}

impl MorphTarget {
    /// Indices of the vertices this target moves (delta not exactly zero).
    pub fn moved_vertices(&self) -> Vec<u32> {
        self.position_deltas
            .iter()
            .enumerate()
            .filter(|(_, d)| **d != Vec3::ZERO)
            .map(|(i, _)| i as u32)
            .collect()
    }
}
