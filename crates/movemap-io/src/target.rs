//! A target mesh read for rigging, with its frontal frame: the checks the
//! command line and the GUI share (not empty, a frame in the mesh's unit;
//! a unit is asked for only where it matters: `--vectors units`).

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
    /// The mesh (its unit may be unknown: only `--vectors units` needs it).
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
/// The reader's error; [`FormatError::Unusable`] when the mesh is empty, the
/// frame cannot be fitted, or a frame file is of unknown unit for a mesh of
/// a known one (a frame in another known unit is converted).
pub fn load_target(
    path: &Path,
    unit: Option<LengthUnit>,
    frame: TargetFrame,
) -> FormatResult<LoadedTarget> {
    target_from_mesh(crate::read_mesh_with_unit(path, unit)?, path, frame)
}

/// [`load_target`] of a mesh already read from `path`.
///
/// # Errors
/// As [`load_target`]'s, less the reader's.
pub fn target_from_mesh(mesh: Mesh, path: &Path, frame: TargetFrame) -> FormatResult<LoadedTarget> {
    if mesh.vertex_count() == 0 || mesh.face_count() == 0 {
        return Err(FormatError::unusable(path, "the mesh is empty"));
    }
    let triangles = mesh.triangles();
    let frame = match frame {
        TargetFrame::Fit { size_px } => fitted_frame(&mesh, &triangles, size_px)
            .ok_or_else(|| FormatError::unusable(path, "the target has no faces with extent"))?,
        TargetFrame::File(frame_path) => {
            let mut frame = crate::frame_json::read_frame(frame_path)?;
            if mesh.unit() == LengthUnit::Unknown {
                // The frame's unit does not make the mesh's known.
                frame.unit = LengthUnit::Unknown;
            } else if frame.unit != mesh.unit() {
                // A frame made for the same head in another unit (its OBJ
                // in cm, the GLB movemap wrote in metres): converted.
                frame = frame.in_unit(mesh.unit()).ok_or_else(|| {
                    FormatError::unusable(
                        frame_path,
                        format!(
                            "the frame is in {} but the target {} in {}",
                            frame.unit,
                            path.display(),
                            mesh.unit()
                        ),
                    )
                })?;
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

/// The width of a target's face, from the x extent of its anchors (model
/// units), when it is far from life size in the mesh's unit: outside 3 cm
/// to 40 cm (a life-size face is 12–20 cm wide). `None` when plausible or
/// the unit is unknown. Returns the width in metres.
pub fn implausible_face_width(
    unit: LengthUnit,
    anchors_x: impl Iterator<Item = f64>,
) -> Option<f64> {
    let metres = unit.metres_per_unit()?;
    let (lo, hi) = anchors_x.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    let width = (hi - lo) * metres;
    (width.is_finite() && !(0.03..=0.4).contains(&width)).then_some(width)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_file_in_another_unit_is_converted_to_the_targets() {
        // The same quad in centimetres (OBJ) and in metres (as movemap's GLB
        // holds it); a frame fitted to the first, used with the second.
        let dir = tempfile::tempdir().expect("tempdir");
        let quad = |scale: f32, unit: LengthUnit| {
            let mut mesh = Mesh::from_triangles(
                [
                    [-5.0, -6.0, 0.0],
                    [5.0, -6.0, 0.0],
                    [5.0, 7.0, 1.0],
                    [-5.0, 7.0, 0.0],
                ]
                .map(|p| Vec3::from_array(p) * scale)
                .to_vec(),
                &[[0, 1, 2], [0, 2, 3]],
            )
            .expect("mesh");
            mesh.set_unit(unit);
            mesh
        };
        let cm = quad(1.0, LengthUnit::Centimetre);
        let frame_cm = fitted_frame(&cm, &cm.triangles(), 256).expect("frame");
        let frame_path = dir.path().join("front.png.json");
        crate::frame_json::write_frame_json(&frame_path, &frame_cm, serde_json::json!({}))
            .expect("frame");
        let glb = dir.path().join("quad.glb");
        crate::write_mesh(&glb, &cm, &Default::default()).expect("glb");
        let loaded = load_target(&glb, None, TargetFrame::File(&frame_path)).expect("converted");
        assert_eq!(loaded.mesh.unit(), LengthUnit::Metre);
        assert_eq!(loaded.frame.unit, LengthUnit::Metre);
        let m = quad(0.01, LengthUnit::Metre);
        for (p_cm, p_m) in cm.positions().iter().zip(m.positions()) {
            let (a, b) = (
                frame_cm.pixel_from_model_point(p_cm.truncate()),
                loaded.frame.pixel_from_model_point(p_m.truncate()),
            );
            assert!((a - b).length() < 1e-3, "{a} vs {b}");
        }
    }
}
