//! # movemap-core
//!
//! Domain types and algorithms of movemap: meshes, units, and (in later
//! modules) geometry movement maps, the anchor warp and the rig. No file
//! formats and no I/O live here; see `movemap-io` for those.
//!
//! Coordinate conventions (written once in ARCHITECTURE.md):
//! - **model space**: x right (the subject's left), y up, z toward the viewer;
//!   the frontal view looks along −z.
//! - **pixel space**: origin at the top-left corner, x right, y down, pixel
//!   centres at +0.5.
//! - **left/right** are the subject's own sides, as in ARKit `_L`/`_R`.
#![warn(missing_docs)]

mod aabb;
pub mod anchors;
pub mod build;
pub mod expressions;
pub mod facs;
mod frame;
pub mod guides;
pub mod ict;
pub mod maps;
pub mod maps_eval;
mod mesh;
mod morph;
pub mod mouth;
pub mod normalise;
pub mod placement;
pub mod raster;
pub mod rbf;
pub mod render;
pub mod rig;
mod similarity;
pub mod surface;
mod unit;
pub mod warp;

pub use aabb::Aabb;
pub use frame::MapFrame;
pub use maps::{build_movement_maps, MapChannel, MovementMaps};
pub use mesh::{
    CornerAttribute, FaceLabels, Mesh, MeshError, MeshParts, MorphTarget, Triangulation,
};
pub use morph::exact_deltas;
pub use similarity::Similarity;
pub use unit::{LengthUnit, ParseLengthUnitError};

pub use glam;
