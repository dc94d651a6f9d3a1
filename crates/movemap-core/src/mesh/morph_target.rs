//! A named morph target: one displacement per vertex.

use super::VertexDeltas;

/// A named morph target (blend shape): one displacement per vertex, in model
/// units, added to the base positions at weight 1 (stored sparse where most
/// vertices are still: [`VertexDeltas`]).
#[derive(Clone, Debug, PartialEq)]
pub struct MorphTarget {
    /// The channel name, e.g. `jawOpen` or `mouthSmile_L`.
    pub name: String,
    /// Displacement of every vertex (a vector, not a position).
    pub position_deltas: VertexDeltas,
}

impl MorphTarget {
    /// Indices of the vertices this target moves (delta not exactly zero).
    pub fn moved_vertices(&self) -> Vec<u32> {
        self.position_deltas.moving().map(|(v, _)| v).collect()
    }
}
