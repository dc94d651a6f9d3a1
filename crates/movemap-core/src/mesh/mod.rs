//! The polygon mesh: positions, faces, optional corner attributes, labels,
//! the unit of length and morph targets.

use glam::{Vec2, Vec3};

use crate::{Aabb, LengthUnit};

mod attributes;
mod error;
mod morph_target;
mod normals;
mod validate;
mod vertex_deltas;

pub use attributes::{CornerAttribute, FaceLabels};
pub use error::MeshError;
pub use morph_target::MorphTarget;
pub use normals::{unit_vertex_normals, vertex_normals, MorphNormals};
use validate::{check_attribute, check_finite, check_labels, check_morph_target};
pub use vertex_deltas::{SparseDeltasError, VertexDeltas};

/// What a [`Mesh`] is made of, with public fields, for building and taking apart.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshParts {
    /// Vertex positions in model space (x right, y up, z toward the viewer).
    pub positions: Vec<Vec3>,
    /// Face `f` owns corners `face_offsets[f]..face_offsets[f + 1]`; starts with 0,
    /// has one entry more than there are faces. Empty means no faces.
    pub face_offsets: Vec<u32>,
    /// The vertex of each corner.
    pub corner_positions: Vec<u32>,
    /// Texture coordinates per corner (u right, v up, as in OBJ and unlike glTF).
    pub uvs: Option<CornerAttribute<Vec2>>,
    /// Normals per corner.
    pub normals: Option<CornerAttribute<Vec3>>,
    /// Group names per face (OBJ `g`/`o`).
    pub groups: FaceLabels,
    /// Material names per face (OBJ `usemtl`).
    pub materials: FaceLabels,
    /// The unit of the coordinates.
    pub unit: LengthUnit,
    /// Morph targets, each with one delta per vertex.
    pub morph_targets: Vec<MorphTarget>,
}

/// A polygon mesh in model space.
///
/// Model space: x to the subject's left as seen by a viewer facing them
/// (i.e. the viewer's right), y up, z toward the viewer; the frontal view
/// looks along −z. Faces are polygons (triangles, quads and n-gons are kept
/// as they are in the file); [`Mesh::triangulate`] splits them on demand.
///
/// # Invariants
/// Checked by [`Mesh::new`]: every index is in range, every face has at least
/// three corners, attributes have one index per corner, labels one entry per
/// face, morph targets one delta per vertex with distinct names, all values
/// finite, and counts fit in `u32`.
///
/// Vertex order is the order of the source file and is never changed by
/// readers, writers or any operation except [`Mesh::select_vertices`].
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    parts: MeshParts,
}

/// A triangulation of a mesh's polygons by fans from each polygon's first corner.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Triangulation {
    /// The three corner indices of each triangle (index into the mesh's corners).
    pub corners: Vec<[u32; 3]>,
    /// The polygon each triangle came from.
    pub face_of_triangle: Vec<u32>,
}

impl Mesh {
    /// Builds a mesh, checking every invariant listed on [`Mesh`].
    ///
    /// ```
    /// use glam::Vec3;
    /// use movemap_core::{Mesh, MeshParts};
    /// let mesh = Mesh::new(MeshParts {
    ///     positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::ONE],
    ///     face_offsets: vec![0, 4],
    ///     corner_positions: vec![0, 1, 3, 2],
    ///     ..Default::default()
    /// })
    /// .unwrap();
    /// assert_eq!(mesh.face_count(), 1);
    /// assert_eq!(mesh.triangulate().corners.len(), 2);
    /// ```
    pub fn new(mut parts: MeshParts) -> Result<Mesh, MeshError> {
        let limit = u32::MAX as usize;
        let vertex_count = parts.positions.len();
        let corner_count = parts.corner_positions.len();
        for (what, count) in [("vertex", vertex_count), ("corner", corner_count)] {
            if count > limit {
                return Err(MeshError::TooLarge { what, count, limit });
            }
        }
        if parts.face_offsets.is_empty() {
            if corner_count != 0 {
                return Err(MeshError::FaceOffsets {
                    detail: format!("no offsets for {corner_count} corners"),
                });
            }
            parts.face_offsets.push(0);
        }
        if parts.face_offsets[0] != 0 {
            return Err(MeshError::FaceOffsets {
                detail: format!("first offset is {}, not 0", parts.face_offsets[0]),
            });
        }
        for (face, w) in parts.face_offsets.windows(2).enumerate() {
            if w[1] < w[0] {
                return Err(MeshError::FaceOffsets {
                    detail: format!("offset of face {} is below that of face {face}", face + 1),
                });
            }
            let corners = (w[1] - w[0]) as usize;
            if corners < 3 {
                return Err(MeshError::FaceTooSmall { face, corners });
            }
        }
        let last = *parts.face_offsets.last().unwrap_or(&0) as usize;
        if last != corner_count {
            return Err(MeshError::FaceOffsets {
                detail: format!("last offset is {last} but there are {corner_count} corners"),
            });
        }
        let face_count = parts.face_offsets.len() - 1;
        for (face, w) in parts.face_offsets.windows(2).enumerate() {
            let corners = &parts.corner_positions[w[0] as usize..w[1] as usize];
            if let Some(&index) = corners.iter().find(|&&i| i as usize >= vertex_count) {
                return Err(MeshError::PositionIndex {
                    face,
                    index,
                    vertex_count,
                });
            }
        }
        check_finite(
            || "position".into(),
            parts.positions.iter().map(|p| p.as_ref().as_slice()),
        )?;
        if let Some(uvs) = &parts.uvs {
            check_attribute("uvs", uvs, corner_count)?;
            check_finite(
                || "uv".into(),
                uvs.values.iter().map(|p| p.as_ref().as_slice()),
            )?;
        }
        if let Some(normals) = &parts.normals {
            check_attribute("normals", normals, corner_count)?;
            check_finite(
                || "normal".into(),
                normals.values.iter().map(|p| p.as_ref().as_slice()),
            )?;
        }
        check_labels("groups", &parts.groups, face_count)?;
        check_labels("materials", &parts.materials, face_count)?;
        let mut names = std::collections::BTreeSet::new();
        for target in &parts.morph_targets {
            check_morph_target(target, vertex_count)?;
            if !names.insert(target.name.as_str()) {
                return Err(MeshError::DuplicateMorphTarget {
                    name: target.name.clone(),
                });
            }
        }
        Ok(Mesh { parts })
    }

    /// A triangle mesh from positions and vertex-index triples.
    pub fn from_triangles(positions: Vec<Vec3>, triangles: &[[u32; 3]]) -> Result<Mesh, MeshError> {
        Mesh::new(MeshParts {
            positions,
            face_offsets: (0..=triangles.len() as u32).map(|f| f * 3).collect(),
            corner_positions: triangles.iter().flatten().copied().collect(),
            ..Default::default()
        })
    }

    /// Gives back the parts, e.g. to edit them and build a new mesh.
    pub fn into_parts(self) -> MeshParts {
        self.parts
    }

    /// The parts, read-only.
    pub fn parts(&self) -> &MeshParts {
        &self.parts
    }

    /// Vertex positions in model space, in file order.
    pub fn positions(&self) -> &[Vec3] {
        &self.parts.positions
    }

    /// Mutable positions (the topology stays valid whatever they are set to,
    /// but keep them finite).
    pub fn positions_mut(&mut self) -> &mut [Vec3] {
        &mut self.parts.positions
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.parts.positions.len()
    }

    /// True when `other` has the same vertex count and the same polygons
    /// (corner for corner), as the shapes of one blendshape set do.
    pub fn has_same_topology(&self, other: &Mesh) -> bool {
        self.vertex_count() == other.vertex_count()
            && self.parts.face_offsets == other.parts.face_offsets
            && self.parts.corner_positions == other.parts.corner_positions
    }

    /// Number of polygon faces.
    pub fn face_count(&self) -> usize {
        self.parts.face_offsets.len() - 1
    }

    /// Number of face corners (sum of the faces' sizes).
    pub fn corner_count(&self) -> usize {
        self.parts.corner_positions.len()
    }

    /// Corner offsets: face `f` owns corners `face_offsets()[f]..face_offsets()[f + 1]`.
    pub fn face_offsets(&self) -> &[u32] {
        &self.parts.face_offsets
    }

    /// The vertex of every corner.
    pub fn corner_positions(&self) -> &[u32] {
        &self.parts.corner_positions
    }

    /// The vertex indices of face `face`, or `None` past the last face.
    pub fn face(&self, face: usize) -> Option<&[u32]> {
        let start = *self.parts.face_offsets.get(face)? as usize;
        let end = *self.parts.face_offsets.get(face + 1)? as usize;
        self.parts.corner_positions.get(start..end)
    }

    /// Iterates over the faces' vertex-index slices.
    pub fn faces(&self) -> impl ExactSizeIterator<Item = &[u32]> + '_ {
        self.parts
            .face_offsets
            .windows(2)
            .map(|w| &self.parts.corner_positions[w[0] as usize..w[1] as usize])
    }

    /// How many faces have 3, 4 and more corners.
    pub fn face_size_histogram(&self) -> (usize, usize, usize) {
        self.faces().fold((0, 0, 0), |(t, q, n), f| match f.len() {
            3 => (t + 1, q, n),
            4 => (t, q + 1, n),
            _ => (t, q, n + 1),
        })
    }

    /// Texture coordinates per corner, if any.
    pub fn uvs(&self) -> Option<&CornerAttribute<Vec2>> {
        self.parts.uvs.as_ref()
    }

    /// Normals per corner, if any.
    pub fn normals(&self) -> Option<&CornerAttribute<Vec3>> {
        self.parts.normals.as_ref()
    }

    /// Group names per face.
    pub fn groups(&self) -> &FaceLabels {
        &self.parts.groups
    }

    /// Material names per face.
    pub fn materials(&self) -> &FaceLabels {
        &self.parts.materials
    }

    /// The unit of length of the coordinates.
    pub fn unit(&self) -> LengthUnit {
        self.parts.unit
    }

    /// Sets the unit of length without changing any coordinate.
    pub fn set_unit(&mut self, unit: LengthUnit) {
        self.parts.unit = unit;
    }

    /// Converts the mesh into `unit`: positions and morph-target deltas
    /// scaled by the factor between the units (in double precision,
    /// rounded once). Returns `false`, changing nothing, when either unit
    /// is unknown.
    pub fn convert_unit(&mut self, unit: LengthUnit) -> bool {
        let Some(factor) = self.parts.unit.scale_to(unit) else {
            return false;
        };
        if factor != 1.0 {
            let scaled = |v: Vec3| crate::rescaled(v, factor);
            self.parts
                .positions
                .iter_mut()
                .for_each(|p| *p = scaled(*p));
            for target in &mut self.parts.morph_targets {
                target.position_deltas.map_stored(scaled);
            }
        }
        self.parts.unit = unit;
        true
    }

    /// The morph targets, in order.
    pub fn morph_targets(&self) -> &[MorphTarget] {
        &self.parts.morph_targets
    }

    /// The morph target called `name`.
    pub fn morph_target(&self, name: &str) -> Option<&MorphTarget> {
        self.parts.morph_targets.iter().find(|t| t.name == name)
    }

    /// Adds a morph target, checking its length, name and values.
    pub fn push_morph_target(&mut self, target: MorphTarget) -> Result<(), MeshError> {
        check_morph_target(&target, self.vertex_count())?;
        if self.morph_target(&target.name).is_some() {
            return Err(MeshError::DuplicateMorphTarget { name: target.name });
        }
        self.parts.morph_targets.push(target);
        Ok(())
    }

    /// The positions of morph target `index` at weight 1 (base + delta).
    pub fn morph_target_positions(&self, index: usize) -> Option<Vec<Vec3>> {
        let target = self.parts.morph_targets.get(index)?;
        Some(
            self.parts
                .positions
                .iter()
                .zip(target.position_deltas.iter())
                .map(|(p, d)| *p + d)
                .collect(),
        )
    }

    /// Every morph target as a whole shape: (name, base + delta per vertex).
    pub fn morph_target_shapes(&self) -> Vec<(String, Vec<Vec3>)> {
        self.parts
            .morph_targets
            .iter()
            .map(|t| {
                let positions = self
                    .parts
                    .positions
                    .iter()
                    .zip(t.position_deltas.iter())
                    .map(|(p, d)| *p + d)
                    .collect();
                (t.name.clone(), positions)
            })
            .collect()
    }

    /// The bounding box of the positions, or `None` for a mesh without vertices.
    pub fn bounding_box(&self) -> Option<Aabb> {
        Aabb::from_points(&self.parts.positions)
    }

    /// Splits every polygon into a fan of triangles from its first corner.
    ///
    /// # Limitations
    /// Fans are exact for convex polygons; a concave n-gon may give folded triangles.
    pub fn triangulate(&self) -> Triangulation {
        let mut out = Triangulation::default();
        let triangle_count = self.corner_count().saturating_sub(2 * self.face_count());
        out.corners.reserve(triangle_count);
        out.face_of_triangle.reserve(triangle_count);
        for (face, w) in self.parts.face_offsets.windows(2).enumerate() {
            let (start, end) = (w[0], w[1]);
            for c in start + 1..end - 1 {
                out.corners.push([start, c, c + 1]);
                out.face_of_triangle.push(face as u32);
            }
        }
        out
    }

    /// Vertex-index triples of [`Mesh::triangulate`].
    pub fn triangles(&self) -> Vec<[u32; 3]> {
        let corners = &self.parts.corner_positions;
        self.triangulate()
            .corners
            .iter()
            .map(|t| t.map(|c| corners[c as usize]))
            .collect()
    }

    /// A new mesh with only the vertices `keep`, in that order (vertex `keep[i]`
    /// becomes vertex `i`), and only the faces all of whose corners are kept.
    /// Attribute values no kept corner uses are dropped, labels no kept face uses too.
    ///
    /// Returns an error when `keep` names a vertex twice or one that does not exist.
    pub fn select_vertices(&self, keep: &[u32]) -> Result<Mesh, MeshError> {
        const UNUSED: u32 = u32::MAX;
        let vertex_count = self.vertex_count();
        let mut new_index = vec![UNUSED; vertex_count];
        for (i, &old) in keep.iter().enumerate() {
            let Some(slot) = new_index.get_mut(old as usize) else {
                return Err(MeshError::SelectionIndex {
                    index: old,
                    vertex_count,
                });
            };
            if *slot != UNUSED {
                return Err(MeshError::DuplicateSelection { index: old });
            }
            *slot = i as u32;
        }
        let p = &self.parts;
        let mut kept_corners: Vec<u32> = Vec::new();
        let mut kept_faces: Vec<usize> = Vec::new();
        let mut face_offsets = vec![0u32];
        for (face, w) in p.face_offsets.windows(2).enumerate() {
            let range = w[0]..w[1];
            if range
                .clone()
                .all(|c| new_index[p.corner_positions[c as usize] as usize] != UNUSED)
            {
                kept_corners.extend(range);
                kept_faces.push(face);
                face_offsets.push(kept_corners.len() as u32);
            }
        }
        let corner_positions = kept_corners
            .iter()
            .map(|&c| new_index[p.corner_positions[c as usize] as usize])
            .collect();
        fn compact<T: Clone>(attr: &CornerAttribute<T>, corners: &[u32]) -> CornerAttribute<T> {
            let mut remap = vec![u32::MAX; attr.values.len()];
            for &c in corners {
                remap[attr.indices[c as usize] as usize] = 0;
            }
            let mut values = Vec::new();
            for (old, slot) in remap.iter_mut().enumerate() {
                if *slot == 0 {
                    *slot = values.len() as u32;
                    values.push(attr.values[old].clone());
                }
            }
            let indices = corners
                .iter()
                .map(|&c| remap[attr.indices[c as usize] as usize])
                .collect();
            CornerAttribute { values, indices }
        }
        fn compact_labels(labels: &FaceLabels, faces: &[usize]) -> FaceLabels {
            if labels.is_empty() {
                return FaceLabels::default();
            }
            let mut remap = vec![u32::MAX; labels.names.len()];
            let mut names = Vec::new();
            let mut of_face = Vec::with_capacity(faces.len());
            for &f in faces {
                let old = labels.of_face[f] as usize;
                if remap[old] == u32::MAX {
                    remap[old] = names.len() as u32;
                    names.push(labels.names[old].clone());
                }
                of_face.push(remap[old]);
            }
            FaceLabels { names, of_face }
        }
        Mesh::new(MeshParts {
            positions: keep.iter().map(|&v| p.positions[v as usize]).collect(),
            face_offsets,
            corner_positions,
            uvs: p.uvs.as_ref().map(|a| compact(a, &kept_corners)),
            normals: p.normals.as_ref().map(|a| compact(a, &kept_corners)),
            groups: compact_labels(&p.groups, &kept_faces),
            materials: compact_labels(&p.materials, &kept_faces),
            unit: p.unit,
            morph_targets: p
                .morph_targets
                .iter()
                .map(|t| MorphTarget {
                    name: t.name.clone(),
                    position_deltas: t.position_deltas.select(keep),
                })
                .collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad_and_triangle() -> MeshParts {
        MeshParts {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
                Vec3::new(2.0, 0.0, 0.0),
            ],
            face_offsets: vec![0, 4, 7],
            corner_positions: vec![0, 1, 2, 3, 1, 4, 2],
            ..Default::default()
        }
    }

    #[test]
    fn valid_mesh_counts() {
        let mesh = Mesh::new(quad_and_triangle()).expect("valid");
        assert_eq!(mesh.vertex_count(), 5);
        assert_eq!(mesh.face_count(), 2);
        assert_eq!(mesh.corner_count(), 7);
        assert_eq!(mesh.face_size_histogram(), (1, 1, 0));
        assert_eq!(mesh.triangles(), vec![[0, 1, 2], [0, 2, 3], [1, 4, 2]]);
        assert_eq!(mesh.triangulate().face_of_triangle, vec![0, 0, 1]);
    }

    #[test]
    fn bad_index_is_rejected() {
        let mut parts = quad_and_triangle();
        parts.corner_positions[5] = 9;
        assert_eq!(
            Mesh::new(parts),
            Err(MeshError::PositionIndex {
                face: 1,
                index: 9,
                vertex_count: 5
            })
        );
    }

    #[test]
    fn small_face_and_nan_are_rejected() {
        let mut parts = quad_and_triangle();
        parts.face_offsets = vec![0, 2, 7];
        assert!(matches!(
            Mesh::new(parts),
            Err(MeshError::FaceTooSmall { face: 0, .. })
        ));
        let mut parts = quad_and_triangle();
        parts.positions[3].y = f32::NAN;
        assert!(matches!(
            Mesh::new(parts),
            Err(MeshError::NonFinite { index: 3, .. })
        ));
    }

    #[test]
    fn morph_targets_are_checked() {
        let mut mesh = Mesh::new(quad_and_triangle()).expect("valid");
        let target = MorphTarget {
            name: "a".into(),
            position_deltas: vec![Vec3::Z; 5].into(),
        };
        mesh.push_morph_target(target.clone()).expect("fits");
        assert!(matches!(
            mesh.push_morph_target(target),
            Err(MeshError::DuplicateMorphTarget { .. })
        ));
        assert!(matches!(
            mesh.push_morph_target(MorphTarget {
                name: "b".into(),
                position_deltas: vec![Vec3::Z; 4].into(),
            }),
            Err(MeshError::MorphTargetLength { .. })
        ));
        assert_eq!(mesh.morph_targets().len(), 1);
        let moved = mesh.morph_target_positions(0).expect("exists");
        assert_eq!(moved[2], Vec3::new(1.0, 1.0, 1.0));
    }

    #[test]
    fn select_vertices_keeps_whole_faces_only() {
        let mut parts = quad_and_triangle();
        parts.uvs = Some(CornerAttribute {
            values: (0..7).map(|i| Vec2::splat(i as f32)).collect(),
            indices: (0..7).collect(),
        });
        parts.groups = FaceLabels {
            names: vec!["quad".into(), "tri".into()],
            of_face: vec![0, 1],
        };
        let mesh = Mesh::new(parts).expect("valid");
        let sub = mesh.select_vertices(&[4, 1, 2]).expect("valid");
        assert_eq!(sub.face_count(), 1);
        assert_eq!(sub.face(0), Some(&[1, 0, 2][..]));
        assert_eq!(sub.positions()[0], Vec3::new(2.0, 0.0, 0.0));
        assert_eq!(sub.groups().names, vec!["tri".to_string()]);
        let uvs = sub.uvs().expect("kept");
        assert_eq!(uvs.values.len(), 3);
        assert_eq!(
            mesh.select_vertices(&[1, 1]),
            Err(MeshError::DuplicateSelection { index: 1 })
        );
        assert!(matches!(
            mesh.select_vertices(&[7]),
            Err(MeshError::SelectionIndex { index: 7, .. })
        ));
    }
}
