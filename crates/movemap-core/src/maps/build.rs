//! Building the movement maps of a reference subject: normalise the shapes,
//! frame the neutral face, rasterise once, mix every channel.

use glam::Vec3;
use rayon::prelude::*;

use crate::facs::compose_au_channels;
use crate::maps::normalise::{normalise_shape, Normalisation, NormaliseError};
use crate::{build_movement_maps, MapFrame, Mesh, MovementMaps};

/// Which channels the maps hold.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ChannelSelection {
    /// The shapes as given (`jawOpen`, `mouthSmile_L`, …).
    Shapes,
    /// AU composites only (`AU12` = `mouthSmile_L` + `mouthSmile_R`, …).
    ActionUnits,
    /// Shapes, then AU composites.
    #[default]
    Both,
}

/// Settings of [`build_reference_maps`].
#[derive(Clone, Debug, PartialEq)]
pub struct BuildOptions {
    /// Width and height of the square map, in pixels (default 512).
    pub size_px: u32,
    /// Free border on every side, as a fraction of the size (default 0.05).
    pub margin: f64,
    /// How shapes are registered to the neutral.
    pub normalisation: Normalisation,
    /// Which channels to keep.
    pub channels: ChannelSelection,
    /// Rasterise only faces of these groups (all faces when `None`).
    pub groups: Option<Vec<String>>,
    /// Use this frame instead of fitting one to the neutral (then `size_px`
    /// and `margin` are ignored), e.g. to compare maps of two meshes pixel by pixel.
    pub frame: Option<MapFrame>,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            size_px: 512,
            margin: 0.05,
            normalisation: Normalisation::None,
            channels: ChannelSelection::Both,
            groups: None,
            frame: None,
        }
    }
}

/// What [`build_reference_maps`] made.
#[derive(Clone, Debug)]
pub struct BuiltMaps {
    /// The maps.
    pub maps: MovementMaps,
    /// The triangles that were rasterised (vertex ids of the neutral).
    pub triangles: Vec<[u32; 3]>,
    /// Per map channel, the per-vertex displacements it was built from.
    pub vertex_deltas: Vec<Vec<Vec3>>,
    /// Per shape, the normalisation residual (model units).
    pub residuals: Vec<(String, f64)>,
    /// AU channels that could not be composed for lack of shapes.
    pub missing_action_units: Vec<&'static str>,
}

impl BuiltMaps {
    /// Splits off the reference's own mesh for the surface lookup: the
    /// neutral `positions` the maps were built on, the rasterised triangles
    /// and the per-vertex displacements of each channel (taken out of `self`).
    ///
    /// # Errors
    /// When `positions` is not the neutral the maps were built from (see
    /// [`crate::rig::ReferenceMesh::new`]).
    pub fn take_reference_mesh(
        &mut self,
        positions: &[Vec3],
    ) -> Result<crate::rig::ReferenceMesh, crate::rig::ReferenceMeshError> {
        crate::rig::ReferenceMesh::new(
            positions.to_vec(),
            std::mem::take(&mut self.triangles),
            self.maps.channels.iter().map(|c| c.name.clone()).collect(),
            std::mem::take(&mut self.vertex_deltas),
        )
    }
}

/// Why maps cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// A shape could not be normalised.
    #[error("shape {name:?}: {error}")]
    Normalise {
        /// The shape.
        name: String,
        /// Why.
        error: NormaliseError,
    },
    /// A requested group does not exist in the neutral mesh.
    #[error("group {name:?} is not in the neutral mesh (it has: {available})")]
    UnknownGroup {
        /// The group asked for.
        name: String,
        /// The groups there are.
        available: String,
    },
    /// Nothing to rasterise or no channel to build.
    #[error("{0}")]
    Empty(String),
    /// A size that makes no map.
    #[error("map size {0} px is out of range (16 to 8192)")]
    Size(u32),
}

/// Triangles of the faces in `groups` (all faces when `None`).
pub fn triangles_of_groups(
    mesh: &Mesh,
    groups: Option<&[String]>,
) -> Result<Vec<[u32; 3]>, BuildError> {
    let triangulation = mesh.triangulate();
    let corners = mesh.corner_positions();
    let keep: Option<Vec<bool>> = match groups {
        None => None,
        Some(names) => {
            let labels = mesh.groups();
            let mut keep = vec![false; labels.names.len()];
            for name in names {
                let Some(index) = labels.names.iter().position(|n| n == name) else {
                    return Err(BuildError::UnknownGroup {
                        name: name.clone(),
                        available: if labels.names.is_empty() {
                            "none: no groups were read (OBJ `g`/`o` lines; PLY and glTF keep none)"
                                .into()
                        } else {
                            labels.names.join(", ")
                        },
                    });
                };
                keep[index] = true;
            }
            Some(keep)
        }
    };
    Ok(triangulation
        .corners
        .iter()
        .zip(&triangulation.face_of_triangle)
        .filter(|(_, &f)| {
            keep.as_ref()
                .is_none_or(|k| k[mesh.groups().of_face[f as usize] as usize])
        })
        .map(|(t, _)| t.map(|c| corners[c as usize]))
        .collect())
}

/// Builds the maps of `shapes` (name, positions in the neutral's vertex order).
pub fn build_reference_maps(
    neutral: &Mesh,
    shapes: &[(String, Vec<Vec3>)],
    options: &BuildOptions,
) -> Result<BuiltMaps, BuildError> {
    if !(16..=8192).contains(&options.size_px) {
        return Err(BuildError::Size(options.size_px));
    }
    let normalised: Vec<_> = shapes
        .par_iter()
        .map(|(name, positions)| {
            normalise_shape(neutral.positions(), positions, &options.normalisation)
                .map(|n| (name.clone(), n))
                .map_err(|error| BuildError::Normalise {
                    name: name.clone(),
                    error,
                })
        })
        .collect::<Result<_, _>>()?;
    let residuals = normalised
        .iter()
        .map(|(n, r)| (n.clone(), r.residual))
        .collect();
    let shape_deltas: Vec<(String, Vec<Vec3>)> =
        normalised.into_iter().map(|(n, r)| (n, r.deltas)).collect();
    let triangles = triangles_of_groups(neutral, options.groups.as_deref())?;
    if triangles.is_empty() {
        return Err(BuildError::Empty(
            "the neutral mesh has no faces to rasterise".into(),
        ));
    }
    let frame = match options.frame {
        Some(frame) => frame,
        None => MapFrame::fit_to_triangles(
            neutral.positions(),
            &triangles,
            options.size_px,
            options.margin,
            neutral.unit(),
        )
        .ok_or_else(|| BuildError::Empty("the neutral mesh has no faces to rasterise".into()))?,
    };
    let (composed, missing_action_units) = match options.channels {
        ChannelSelection::Shapes => (Vec::new(), Vec::new()),
        _ => compose_au_channels(&shape_deltas),
    };
    let channels: Vec<(String, Vec<Vec3>)> = match options.channels {
        ChannelSelection::Shapes => shape_deltas,
        ChannelSelection::ActionUnits => composed,
        ChannelSelection::Both => shape_deltas.into_iter().chain(composed).collect(),
    };
    if channels.is_empty() {
        return Err(BuildError::Empty(
            "no channel to build (no shapes, or no AU could be composed)".into(),
        ));
    }
    let maps = build_movement_maps(frame, neutral.positions(), &triangles, &channels);
    if !maps.covered.iter().any(|&c| c) {
        return Err(BuildError::Empty(
            "the neutral mesh covers no pixel of its frontal view (zero area, collinear, or edge-on: the face must look along +z, y up)".into(),
        ));
    }
    Ok(BuiltMaps {
        maps,
        triangles,
        vertex_deltas: channels.into_iter().map(|(_, d)| d).collect(),
        residuals,
        missing_action_units,
    })
}
