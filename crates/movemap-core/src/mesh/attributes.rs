//! Per-corner attributes (texture coordinates, normals) and per-face labels
//! (groups, materials).

/// A per-corner attribute (texture coordinates or normals) with its own index
/// space, as in OBJ's `v/vt/vn` faces: corner `c` uses `values[indices[c]]`.
///
/// # Invariants
/// `indices.len()` is the mesh's corner count and every index is below
/// `values.len()` (checked by [`Mesh::new`](crate::Mesh::new)).
#[derive(Clone, Debug, PartialEq)]
pub struct CornerAttribute<T> {
    /// The distinct values.
    pub values: Vec<T>,
    /// One index into `values` per face corner, in corner order.
    pub indices: Vec<u32>,
}

impl<T> CornerAttribute<T> {
    /// An attribute stored per vertex: corner `c` uses the value of its vertex.
    pub fn per_vertex(values: Vec<T>, corner_positions: &[u32]) -> Self {
        CornerAttribute {
            values,
            indices: corner_positions.to_vec(),
        }
    }
}

/// A name per face, stored as a table of names and one label index per face
/// (OBJ `g` groups, `usemtl` materials, ICT-FaceKit's regions).
///
/// An empty `names` means the mesh has no such labels; then `of_face` is empty too.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FaceLabels {
    /// Distinct names, in order of first use.
    pub names: Vec<String>,
    /// One index into `names` per face (empty when `names` is empty).
    pub of_face: Vec<u32>,
}

impl FaceLabels {
    /// True when no face carries a label.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The name of face `face`, if labelled.
    pub fn name_of_face(&self, face: usize) -> Option<&str> {
        let label = *self.of_face.get(face)?;
        self.names.get(label as usize).map(String::as_str)
    }

    /// Face count per name, in the order of `names`.
    pub fn face_counts(&self) -> Vec<usize> {
        let mut counts = vec![0; self.names.len()];
        for &label in &self.of_face {
            if let Some(count) = counts.get_mut(label as usize) {
                *count += 1;
            }
        }
        counts
    }
}
