//! A target mesh read for rigging, with its frontal frame: the checks the
//! command line and the GUI share (not empty, a known unit, a frame in the
//! mesh's unit).

use std::path::Path;

use movemap_core::glam::Vec3;
use movemap_core::{LengthUnit, MapFrame, Mesh};

use crate::{FormatError, FormatResult};

/// Margin of the frame fitted to a target, as a fraction of its size (what
/// `movemap render` fits).
pub const TARGET_FRAME_MARGIN: f64 = 0.05;

/// Where a target's frontal frame comes from.
#[derive(Clone, Copy, Debug)]
pub enum TargetFrame<'a> {
    /// Fitted to the mesh's frontal extent at this many pixels a side.
    Fit {
        /// Side of the square frame, in pixels.
        size_px: u32,
    },
    /// Read from a frame file (`movemap render`'s `.json`).
    File(&'a Path),
}

/// A target ready to rig.
#[derive(Clone, Debug)]
pub struct LoadedTarget {
    /// The mesh, with its unit known.
    pub mesh: Mesh,
    /// Its triangles (vertex ids), fan triangulation of each polygon.
    pub triangles: Vec<[u32; 3]>,
    /// Its frontal frame, in the mesh's unit.
    pub frame: MapFrame,
}

impl LoadedTarget {
    /// The mesh's positions (model space).
    pub fn positions(&self) -> &[Vec3] {
        self.mesh.positions()
    }
}

/// The frame `movemap render` fits to `mesh` at `size_px`; `None` when the
/// mesh has no faces with extent.
pub fn fitted_frame(mesh: &Mesh, triangles: &[[u32; 3]], size_px: u32) -> Option<MapFrame> {
    MapFrame::fit_to_triangles(
        mesh.positions(),
        triangles,
        size_px,
        TARGET_FRAME_MARGIN,
        mesh.unit(),
    )
}

/// Reads a target mesh (`unit` where the file records none) and its frame.
///
/// # Errors
/// The reader's error; [`FormatError::Unusable`] when the mesh is empty, its
/// unit is unknown, the frame cannot be fitted, or a frame file is in another
/// unit than the mesh.
pub fn load_target(
    path: &Path,
    unit: Option<LengthUnit>,
    frame: TargetFrame,
) -> FormatResult<LoadedTarget> {
    let mesh = crate::read_mesh_with_unit(path, unit)?;
    if mesh.vertex_count() == 0 || mesh.face_count() == 0 {
        return Err(FormatError::unusable(path, "the mesh is empty"));
    }
    if mesh.unit() == LengthUnit::Unknown {
        return Err(FormatError::unusable(
            path,
            "the unit is not recorded in the file; give it (mm, cm, dm, m): --unit on the command line, the target's unit in the GUI",
        ));
    }
    let triangles = mesh.triangles();
    let frame = match frame {
        TargetFrame::Fit { size_px } => fitted_frame(&mesh, &triangles, size_px)
            .ok_or_else(|| FormatError::unusable(path, "the target has no faces with extent"))?,
        TargetFrame::File(frame_path) => {
            let frame = crate::frame_json::read_frame(frame_path)?;
            if frame.unit != mesh.unit() {
                return Err(FormatError::unusable(
                    frame_path,
                    format!(
                        "the frame is in {} but the target {} in {}",
                        frame.unit,
                        path.display(),
                        mesh.unit()
                    ),
                ));
            }
            frame
        }
    };
    Ok(LoadedTarget {
        mesh,
        triangles,
        frame,
    })
}
