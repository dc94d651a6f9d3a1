//! # movemap-core
//!
//! Domain types and algorithms of movemap, laid out by the method's three
//! processes: [`maps`] (process 1: movement maps of a reference subject),
//! [`align`] (process 2: anchors and the radial-basis-function warp onto a
//! target) and [`rig`] (process 3: every target vertex's movement, and the
//! rig that poses it); beside them the mesh model ([`Mesh`], [`LengthUnit`]),
//! FACS data ([`facs`], [`expressions`]), ICT-FaceKit facts ([`ict`]) and a
//! frontal renderer ([`render`]). No file formats and no I/O live here; see
//! `movemap-io` for those.
//!
//! Coordinate conventions (written once in ARCHITECTURE.md):
//! - **model space**: x right (the subject's left), y up, z toward the viewer;
//!   the frontal view looks along −z.
//! - **pixel space**: origin at the top-left corner, x right, y down, pixel
//!   centres at +0.5.
//! - **left/right** are the subject's own sides, as in ARKit `_L`/`_R`.
#![warn(missing_docs)]

mod aabb;
pub mod align;
pub mod arkit;
pub mod expressions;
pub mod facs;
pub mod ict;
pub mod maps;
mod mesh;
mod morph;
pub mod render;
pub mod rig;
mod rows;
mod similarity;
mod unit;

pub use aabb::Aabb;
pub use maps::frame::{check_size_px, MapFrame, MAX_SIZE_PX, MIN_SIZE_PX};
pub use maps::{build_movement_maps, MapChannel, MovementMaps};
pub use mesh::{
    unit_vertex_normals, vertex_normals, CornerAttribute, FaceLabels, Mesh, MeshError, MeshParts,
    MorphNormals, MorphTarget, SparseDeltasError, Triangulation, VertexDeltas,
};
pub use morph::exact_deltas;
pub use similarity::Similarity;
pub use unit::{rescaled, LengthUnit, ParseLengthUnitError};

pub use glam;
