//! One displacement per vertex, stored sparse where most vertices are still.

use glam::Vec3;

/// The displacement of every vertex of a mesh (a vector, in model units),
/// stored densely or, where most vertices are still, as the moving vertices
/// alone (ascending indices and their displacements; every other vertex
/// still). Both forms read the same: [`VertexDeltas::get`], indexing and
/// [`VertexDeltas::iter`] give one value per vertex.
///
/// A rig of a 2 M-vertex head keeps only what moves: 16 bytes per moving
/// vertex instead of 12 bytes per vertex.
#[derive(Clone, Debug, Default)]
pub struct VertexDeltas {
    len: usize,
    /// `None`: dense, `values` has `len` entries.
    indices: Option<Vec<u32>>,
    values: Vec<Vec3>,
}

static STILL: Vec3 = Vec3::ZERO;

/// What is wrong with the parts of a sparse [`VertexDeltas`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SparseDeltasError {
    /// Indices and values differ in number.
    #[error("{indices} indices for {values} values")]
    Counts {
        /// Number of indices.
        indices: usize,
        /// Number of values.
        values: usize,
    },
    /// An index is out of range or not above the one before it.
    #[error("index {index} at position {position} is not in ascending order below {len}")]
    Index {
        /// Where in the list.
        position: usize,
        /// The index.
        index: u32,
        /// The vertex count.
        len: usize,
    },
}

impl VertexDeltas {
    /// Dense: one displacement per vertex.
    pub fn dense(values: Vec<Vec3>) -> VertexDeltas {
        VertexDeltas {
            len: values.len(),
            indices: None,
            values,
        }
    }

    /// Every vertex of `len` still.
    pub fn still(len: usize) -> VertexDeltas {
        VertexDeltas {
            len,
            indices: Some(Vec::new()),
            values: Vec::new(),
        }
    }

    /// Sparse: `values[k]` is the displacement of vertex `indices[k]`;
    /// indices ascending and below `len`, every other vertex still.
    pub fn sparse(
        len: usize,
        indices: Vec<u32>,
        values: Vec<Vec3>,
    ) -> Result<VertexDeltas, SparseDeltasError> {
        if indices.len() != values.len() {
            return Err(SparseDeltasError::Counts {
                indices: indices.len(),
                values: values.len(),
            });
        }
        let mut previous: Option<u32> = None;
        for (position, &index) in indices.iter().enumerate() {
            if index as usize >= len || previous.is_some_and(|p| p >= index) {
                return Err(SparseDeltasError::Index {
                    position,
                    index,
                    len,
                });
            }
            previous = Some(index);
        }
        Ok(VertexDeltas {
            len,
            indices: Some(indices),
            values,
        })
    }

    /// The displacements of `dense` whose length is above `keep_above`
    /// (the rest still; with 0, every displacement that is not exactly zero
    /// is kept, so nothing is lost), sparse where fewer than 3/4 of the
    /// vertices move (the size at which a sparse form, 16 bytes per entry,
    /// is smaller).
    pub fn keeping_longer_than(dense: &[Vec3], keep_above: f32) -> VertexDeltas {
        let keep_squared = keep_above * keep_above;
        let moves =
            |d: &Vec3| *d != Vec3::ZERO && (keep_above <= 0.0 || d.length_squared() > keep_squared);
        // One pass: what moves is gathered, and kept dense where that is
        // most of the vertices.
        let mut indices = Vec::with_capacity(dense.len() / 4);
        let mut values = Vec::with_capacity(dense.len() / 4);
        for (v, d) in dense.iter().enumerate() {
            if moves(d) {
                indices.push(v as u32);
                values.push(*d);
            }
        }
        if indices.len() * 16 >= dense.len() * 12 {
            return VertexDeltas::dense(
                dense
                    .iter()
                    .map(|d| if moves(d) { *d } else { Vec3::ZERO })
                    .collect(),
            );
        }
        indices.shrink_to_fit();
        values.shrink_to_fit();
        VertexDeltas {
            len: dense.len(),
            indices: Some(indices),
            values,
        }
    }

    /// The number of vertices.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are no vertices.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether only the moving vertices are stored.
    pub fn is_sparse(&self) -> bool {
        self.indices.is_some()
    }

    /// The displacement of vertex `v` (still past the end).
    pub fn get(&self, v: usize) -> Vec3 {
        *self.get_ref(v)
    }

    fn get_ref(&self, v: usize) -> &Vec3 {
        match &self.indices {
            None => self.values.get(v).unwrap_or(&STILL),
            Some(indices) => match u32::try_from(v).map(|v| indices.binary_search(&v)) {
                Ok(Ok(k)) => &self.values[k],
                _ => &STILL,
            },
        }
    }

    /// One displacement per vertex, in vertex order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = Vec3> + '_ {
        let mut next = 0usize;
        (0..self.len).map(move |v| match &self.indices {
            None => self.values[v],
            Some(indices) => {
                if indices.get(next).is_some_and(|&i| i as usize == v) {
                    next += 1;
                    self.values[next - 1]
                } else {
                    Vec3::ZERO
                }
            }
        })
    }

    /// The stored entries: `(Some(indices), values)` when sparse,
    /// `(None, one value per vertex)` when dense.
    pub fn stored(&self) -> (Option<&[u32]>, &[Vec3]) {
        (self.indices.as_deref(), &self.values)
    }

    /// The vertices that move (displacement not exactly zero), ascending,
    /// with their displacements.
    pub fn moving(&self) -> impl Iterator<Item = (u32, Vec3)> + Clone + '_ {
        let indices = self.indices.as_deref();
        self.values
            .iter()
            .enumerate()
            .map(move |(k, d)| (indices.map_or(k as u32, |i| i[k]), *d))
            .filter(|(_, d)| *d != Vec3::ZERO)
    }

    /// How many vertices move (displacement not exactly zero).
    pub fn moving_count(&self) -> usize {
        self.values.iter().filter(|d| **d != Vec3::ZERO).count()
    }

    /// One displacement per vertex.
    pub fn to_dense(&self) -> Vec<Vec3> {
        match &self.indices {
            None => self.values.clone(),
            Some(_) => self.iter().collect(),
        }
    }

    /// The displacements of the vertices `keep` (in that order), sparse
    /// again where the original was.
    pub fn select(&self, keep: &[u32]) -> VertexDeltas {
        if self.indices.is_none() {
            return VertexDeltas::dense(keep.iter().map(|&v| self.get(v as usize)).collect());
        }
        let (mut indices, mut values) = (Vec::new(), Vec::new());
        for (k, &v) in keep.iter().enumerate() {
            let d = self.get(v as usize);
            if d != Vec3::ZERO {
                indices.push(k as u32);
                values.push(d);
            }
        }
        VertexDeltas {
            len: keep.len(),
            indices: Some(indices),
            values,
        }
    }

    /// Every stored displacement multiplied by `factor`.
    pub fn scale(&mut self, factor: f32) {
        self.values.iter_mut().for_each(|d| *d *= factor);
    }

    /// The displacements of the vertices in `factors` (vertex, factor;
    /// ascending by vertex, each once) multiplied by their factors; the rest
    /// as they are.
    pub fn scale_vertices(&mut self, factors: &[(u32, f32)]) {
        match &self.indices {
            None => {
                for &(v, f) in factors {
                    if let Some(d) = self.values.get_mut(v as usize) {
                        *d *= f;
                    }
                }
            }
            Some(indices) => {
                let mut k = 0;
                for &(v, f) in factors {
                    while k < indices.len() && indices[k] < v {
                        k += 1;
                    }
                    if k < indices.len() && indices[k] == v {
                        self.values[k] *= f;
                    }
                }
            }
        }
    }

    /// Every stored displacement replaced by `f` of it (`f` must keep zero
    /// at zero, as a change of unit does).
    pub fn map_stored(&mut self, f: impl Fn(Vec3) -> Vec3) {
        self.values.iter_mut().for_each(|d| *d = f(*d));
    }
}

impl std::ops::Index<usize> for VertexDeltas {
    type Output = Vec3;

    /// The displacement of vertex `v` (still past the end).
    fn index(&self, v: usize) -> &Vec3 {
        self.get_ref(v)
    }
}

impl From<Vec<Vec3>> for VertexDeltas {
    fn from(values: Vec<Vec3>) -> VertexDeltas {
        VertexDeltas::dense(values)
    }
}

impl FromIterator<Vec3> for VertexDeltas {
    fn from_iter<I: IntoIterator<Item = Vec3>>(iter: I) -> VertexDeltas {
        VertexDeltas::dense(iter.into_iter().collect())
    }
}

/// Equal when every vertex has the same displacement, whichever the form.
impl PartialEq for VertexDeltas {
    fn eq(&self, other: &VertexDeltas) -> bool {
        self.len == other.len && self.iter().zip(other.iter()).all(|(a, b)| a == b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sparse_and_dense_read_the_same() {
        let dense = vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::ZERO,
            Vec3::ZERO,
            Vec3::new(0.0, 0.001, 0.0),
        ];
        let kept = VertexDeltas::keeping_longer_than(&dense, 0.01);
        assert!(kept.is_sparse());
        assert_eq!(kept.stored(), (Some(&[1u32][..]), &[Vec3::X][..]));
        assert_eq!(kept[1], Vec3::X);
        assert_eq!(kept[4], Vec3::ZERO);
        assert_eq!(kept[99], Vec3::ZERO);
        assert_eq!(kept.len(), 5);
        assert_eq!(
            kept.to_dense(),
            vec![Vec3::ZERO, Vec3::X, Vec3::ZERO, Vec3::ZERO, Vec3::ZERO]
        );
        let all = VertexDeltas::keeping_longer_than(&dense, 0.0);
        assert_eq!(
            all.moving().collect::<Vec<_>>(),
            vec![(1, Vec3::X), (4, dense[4])]
        );
        assert_eq!(all, VertexDeltas::dense(dense.clone()));
        assert_ne!(kept, VertexDeltas::dense(dense.clone()));
        assert_eq!(kept.select(&[4, 1]).to_dense(), vec![Vec3::ZERO, Vec3::X]);
        // Scaling some vertices: the same on either storage.
        let factors = [(0, 5.0), (1, 2.0), (4, 0.5), (7, 3.0)];
        let mut scaled = [all.clone(), VertexDeltas::dense(dense.clone())];
        for d in &mut scaled {
            d.scale_vertices(&factors);
            assert_eq!(
                d.to_dense(),
                vec![
                    Vec3::ZERO,
                    2.0 * Vec3::X,
                    Vec3::ZERO,
                    Vec3::ZERO,
                    0.5 * dense[4]
                ]
            );
        }
        // Mostly moving: dense.
        let busy = vec![Vec3::X; 4];
        assert!(!VertexDeltas::keeping_longer_than(&busy, 0.0).is_sparse());
    }

    #[test]
    fn sparse_parts_are_checked() {
        assert!(VertexDeltas::sparse(3, vec![0, 2], vec![Vec3::X, Vec3::Y]).is_ok());
        assert!(matches!(
            VertexDeltas::sparse(3, vec![2, 1], vec![Vec3::X, Vec3::Y]),
            Err(SparseDeltasError::Index { position: 1, .. })
        ));
        assert!(VertexDeltas::sparse(3, vec![3], vec![Vec3::X]).is_err());
        assert!(VertexDeltas::sparse(3, vec![1, 1], vec![Vec3::X, Vec3::Y]).is_err());
        assert!(matches!(
            VertexDeltas::sparse(3, vec![1], vec![]),
            Err(SparseDeltasError::Counts { .. })
        ));
        assert_eq!(VertexDeltas::still(3).to_dense(), vec![Vec3::ZERO; 3]);
    }
}
