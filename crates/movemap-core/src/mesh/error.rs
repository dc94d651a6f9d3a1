//! Why a set of mesh parts is not a valid mesh.

/// Why a set of [`MeshParts`](crate::MeshParts) does not make a valid [`Mesh`](crate::Mesh).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// More vertices or corners than 32-bit indices can address.
    #[error("{what} count {count} exceeds the limit of {limit}")]
    TooLarge {
        /// What there are too many of.
        what: &'static str,
        /// How many there are.
        count: usize,
        /// The most allowed.
        limit: usize,
    },
    /// `face_offsets` does not start at 0, decreases, or does not end at the corner count.
    #[error("face offsets are inconsistent: {detail}")]
    FaceOffsets {
        /// What is wrong.
        detail: String,
    },
    /// A face with fewer than three corners.
    #[error("face {face} has {corners} corners; a face needs at least 3")]
    FaceTooSmall {
        /// The face index.
        face: usize,
        /// Its corner count.
        corners: usize,
    },
    /// A corner refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {index}, but the mesh has {vertex_count} vertices")]
    PositionIndex {
        /// The face index.
        face: usize,
        /// The vertex index found.
        index: u32,
        /// The number of vertices.
        vertex_count: usize,
    },
    /// A corner attribute's index array does not have one entry per corner.
    #[error("{attribute} has {found} corner indices, expected {expected} (one per corner)")]
    AttributeLength {
        /// `uvs` or `normals`.
        attribute: &'static str,
        /// The corner count.
        expected: usize,
        /// The length found.
        found: usize,
    },
    /// A corner attribute index is out of range.
    #[error("{attribute} index {index} at corner {corner} is out of range ({len} values)")]
    AttributeIndex {
        /// `uvs` or `normals`.
        attribute: &'static str,
        /// The corner index.
        corner: usize,
        /// The index found.
        index: u32,
        /// The number of values.
        len: usize,
    },
    /// A face label table does not match the faces.
    #[error("{what}: {detail}")]
    Labels {
        /// `groups` or `materials`.
        what: &'static str,
        /// What is wrong.
        detail: String,
    },
    /// A morph target does not have one delta per vertex.
    #[error("morph target {name:?} has {found} deltas, expected {expected} (one per vertex)")]
    MorphTargetLength {
        /// The target's name.
        name: String,
        /// The vertex count.
        expected: usize,
        /// The delta count found.
        found: usize,
    },
    /// Two morph targets share a name.
    #[error("morph target name {name:?} is used twice")]
    DuplicateMorphTarget {
        /// The repeated name.
        name: String,
    },
    /// A vertex selection names a vertex that does not exist.
    #[error("selected vertex {index} does not exist ({vertex_count} vertices)")]
    SelectionIndex {
        /// The vertex index found.
        index: u32,
        /// The number of vertices.
        vertex_count: usize,
    },
    /// A vertex selection names a vertex twice.
    #[error("vertex {index} is selected twice")]
    DuplicateSelection {
        /// The repeated vertex.
        index: u32,
    },
    /// A coordinate is NaN or infinite.
    #[error("{what} {index} is not finite")]
    NonFinite {
        /// What holds the value (`position`, `uv`, `normal`, or a morph target).
        what: String,
        /// The index of the value.
        index: usize,
    },
}
