//! The reference's own mesh for the surface lookup: its neutral surface, the
//! mapped triangles and per channel one displacement per vertex, checked on
//! construction (a maps file is user data).

use glam::Vec3;

use super::surface_lookup::SurfaceOptions;

/// Largest |coordinate| of a reference vertex or displacement, in model
/// units: a face is well under a metre in any unit movemap knows (10⁶ mm is
/// a kilometre), and the surface grid's size follows the extent.
pub const MAX_REFERENCE_COORDINATE: f32 = 1.0e6;

/// Why a reference mesh was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReferenceMeshError {
    /// Not one displacement row per channel.
    #[error("{rows} displacement rows for {channels} channels")]
    ChannelCount {
        /// Rows of displacements given.
        rows: usize,
        /// Channel names given.
        channels: usize,
    },
    /// A channel's row is not one displacement per vertex.
    #[error("channel {channel:?} has {len} displacements for {vertices} vertices")]
    RowLength {
        /// The channel.
        channel: String,
        /// Its length.
        len: usize,
        /// The vertex count.
        vertices: usize,
    },
    /// A triangle names a vertex that does not exist.
    #[error("triangle {triangle} has corner {corner}, beyond the {vertices} vertices")]
    Corner {
        /// The triangle's index.
        triangle: usize,
        /// The corner's vertex id.
        corner: u32,
        /// The vertex count.
        vertices: usize,
    },
    /// A position or displacement is NaN, infinite or beyond
    /// [`MAX_REFERENCE_COORDINATE`].
    #[error(
        "{what} of vertex {vertex} is {value}: not finite or beyond ±{MAX_REFERENCE_COORDINATE}"
    )]
    Coordinate {
        /// `position`, or the channel's displacement.
        what: String,
        /// The vertex.
        vertex: usize,
        /// The value.
        value: Vec3,
    },
    /// The mesh has no triangles.
    #[error("the reference mesh has no triangles")]
    Empty,
    /// A channel the maps hold is not in the reference mesh.
    #[error("no displacements for channel {0:?} in the reference mesh")]
    MissingChannel(String),
}

/// The reference's own mesh, stored with its maps so that the surface
/// lookup needs nothing else.
///
/// # Invariants
/// One displacement row per channel, each one entry per vertex; every
/// triangle corner is a vertex; positions and displacements are finite and
/// within ±[`MAX_REFERENCE_COORDINATE`]; at least one triangle.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceMesh {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    channels: Vec<String>,
    deltas: Vec<Vec<Vec3>>,
}

impl ReferenceMesh {
    /// A reference mesh from neutral `positions`, mapped `triangles`, and per
    /// channel (named by `channels`, same order) one displacement per vertex.
    ///
    /// # Errors
    /// When an invariant does not hold; the error names the row, vertex or
    /// triangle at fault.
    pub fn new(
        positions: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
        channels: Vec<String>,
        deltas: Vec<Vec<Vec3>>,
    ) -> Result<ReferenceMesh, ReferenceMeshError> {
        let vertices = positions.len();
        if deltas.len() != channels.len() {
            return Err(ReferenceMeshError::ChannelCount {
                rows: deltas.len(),
                channels: channels.len(),
            });
        }
        if triangles.is_empty() {
            return Err(ReferenceMeshError::Empty);
        }
        let bad = |v: Vec3| !v.is_finite() || v.abs().max_element() > MAX_REFERENCE_COORDINATE;
        if let Some(vertex) = positions.iter().position(|p| bad(*p)) {
            return Err(ReferenceMeshError::Coordinate {
                what: "position".into(),
                vertex,
                value: positions[vertex],
            });
        }
        for (name, row) in channels.iter().zip(&deltas) {
            if row.len() != vertices {
                return Err(ReferenceMeshError::RowLength {
                    channel: name.clone(),
                    len: row.len(),
                    vertices,
                });
            }
            if let Some(vertex) = row.iter().position(|d| bad(*d)) {
                return Err(ReferenceMeshError::Coordinate {
                    what: format!("the displacement of {name:?}"),
                    vertex,
                    value: row[vertex],
                });
            }
        }
        for (triangle, t) in triangles.iter().enumerate() {
            if let Some(&corner) = t.iter().find(|&&v| v as usize >= vertices) {
                return Err(ReferenceMeshError::Corner {
                    triangle,
                    corner,
                    vertices,
                });
            }
        }
        Ok(ReferenceMesh {
            positions,
            triangles,
            channels,
            deltas,
        })
    }

    /// Neutral positions (reference model units).
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Triangles of the mapped parts.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Channel names, in the order of [`ReferenceMesh::deltas`].
    pub fn channels(&self) -> &[String] {
        &self.channels
    }

    /// Per channel, per vertex displacement.
    pub fn deltas(&self) -> &[Vec<Vec3>] {
        &self.deltas
    }

    /// Borrowed as a [`ReferenceSurface`] for maps whose channels are
    /// `channels` (any subset, any order), with `options`.
    ///
    /// # Errors
    /// [`ReferenceMeshError::MissingChannel`] for a channel this mesh does not hold.
    pub fn surface_for<S: AsRef<str>>(
        &self,
        channels: &[S],
        options: SurfaceOptions,
    ) -> Result<ReferenceSurface<'_>, ReferenceMeshError> {
        let deltas = channels
            .iter()
            .map(|name| {
                let name = name.as_ref();
                self.channels
                    .iter()
                    .position(|c| c == name)
                    .map(|k| self.deltas[k].as_slice())
                    .ok_or_else(|| ReferenceMeshError::MissingChannel(name.to_string()))
            })
            .collect::<Result<_, _>>()?;
        Ok(ReferenceSurface {
            positions: &self.positions,
            triangles: &self.triangles,
            deltas,
            options,
        })
    }
}

/// The reference itself for [`super::rig_vertices_surface`]: its neutral
/// surface and, per channel of the maps (same order), one displacement per
/// vertex. Made by [`ReferenceMesh::surface_for`], which checks it.
pub struct ReferenceSurface<'a> {
    /// Neutral positions (reference model units).
    pub positions: &'a [Vec3],
    /// Triangles of the mapped parts.
    pub triangles: &'a [[u32; 3]],
    /// Per channel of the maps, per vertex displacement.
    pub deltas: Vec<&'a [Vec3]>,
    /// How matches are found.
    pub options: SurfaceOptions,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        (vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]])
    }

    #[test]
    fn checks_counts_corners_and_coordinates() {
        let (p, t) = tri();
        let names = vec!["a".to_string(), "b".to_string()];
        let ok = ReferenceMesh::new(p.clone(), t.clone(), names.clone(), vec![p.clone(); 2])
            .expect("valid");
        let picked = ok
            .surface_for(&["b"], SurfaceOptions::default())
            .expect("b");
        assert_eq!(picked.deltas.len(), 1);
        assert_eq!(
            ok.surface_for(&["c"], SurfaceOptions::default()).err(),
            Some(ReferenceMeshError::MissingChannel("c".into()))
        );
        let new = |p: Vec<Vec3>, t: Vec<[u32; 3]>, d: Vec<Vec<Vec3>>| {
            ReferenceMesh::new(p, t, names.clone(), d).expect_err("refused")
        };
        assert!(matches!(
            new(p.clone(), t.clone(), vec![p.clone()]),
            ReferenceMeshError::ChannelCount {
                rows: 1,
                channels: 2
            }
        ));
        assert!(matches!(
            new(p.clone(), t.clone(), vec![p.clone(), p[..2].to_vec()]),
            ReferenceMeshError::RowLength { len: 2, .. }
        ));
        assert!(matches!(
            new(p.clone(), vec![[0, 1, 3]], vec![p.clone(); 2]),
            ReferenceMeshError::Corner { corner: 3, .. }
        ));
        let mut far = p.clone();
        far[1].x = 1e30;
        assert!(matches!(
            new(far, t.clone(), vec![p.clone(); 2]),
            ReferenceMeshError::Coordinate { vertex: 1, .. }
        ));
        let mut nan = p.clone();
        nan[2].z = f32::NAN;
        assert!(matches!(
            new(p.clone(), t, vec![p.clone(), nan]),
            ReferenceMeshError::Coordinate { vertex: 2, .. }
        ));
        assert_eq!(
            new(p.clone(), vec![], vec![p.clone(); 2]),
            ReferenceMeshError::Empty
        );
    }
}
