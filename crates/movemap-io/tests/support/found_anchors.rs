//! The anchors `movemap anchors detect` finds on a mesh (face detector,
//! face mesh, placement rule), shared by the rig evaluations.

use std::collections::BTreeMap;

use movemap_core::glam::DVec2;
use movemap_core::{MapFrame, Mesh};

/// The anchors found on `mesh`, in `frame`'s pixels; why not, where no face
/// is found or the anchors cannot be placed.
pub fn found_on(mesh: &Mesh, frame: &MapFrame) -> Result<BTreeMap<String, DVec2>, String> {
    let finder = movemap_detect::FaceFinder::shared().map_err(|e| e.to_string())?;
    let face = movemap_detect::find_on_mesh(finder, mesh, 512).map_err(|e| e.to_string())?;
    let model = movemap_detect::anchors::place_on_mesh(mesh, &face).map_err(|e| e.to_string())?;
    Ok(in_pixels(&model, frame))
}

/// What `movemap rig` given no anchors finds on a mesh: the head's frame
/// ([`movemap_detect::find_oriented`]), the mesh turned into it, a 512² frame
/// fitted to the turned mesh and the anchors found in it, that frame's
/// pixels.
pub struct FoundOriented {
    /// The head's frame found.
    pub frame: movemap_detect::HeadFrame,
    /// The mesh's positions in the head's frame.
    pub head: Vec<movemap_core::glam::Vec3>,
    /// The frame fitted to `head` (the mesh's unit).
    pub map_frame: MapFrame,
    /// The anchors found, `map_frame`'s pixels.
    pub anchors_px: BTreeMap<String, DVec2>,
}

/// [`FoundOriented`] on `mesh`; why not, where no face is found or the
/// anchors cannot be placed.
pub fn found_oriented(mesh: &Mesh) -> Result<FoundOriented, String> {
    let finder = movemap_detect::FaceFinder::shared().map_err(|e| e.to_string())?;
    let (oriented, points) = movemap_detect::anchors::place_on_mesh_oriented(finder, mesh, 512)
        .map_err(|e| e.to_string())?;
    let head: Vec<movemap_core::glam::Vec3> = mesh
        .positions()
        .iter()
        .map(|p| oriented.frame.head_from_model(*p))
        .collect();
    let map_frame = MapFrame::fit_to_triangles(&head, &mesh.triangles(), 512, 0.05, mesh.unit())
        .ok_or("no frame fits the turned mesh")?;
    let anchors_px = in_pixels(&points, &map_frame);
    Ok(FoundOriented {
        frame: oriented.frame,
        head,
        map_frame,
        anchors_px,
    })
}

/// Anchors in model x, y (`model`) as `frame`'s pixels.
pub fn in_pixels(model: &BTreeMap<String, DVec2>, frame: &MapFrame) -> BTreeMap<String, DVec2> {
    model
        .iter()
        .map(|(n, p)| {
            (
                n.clone(),
                frame.pixel_from_model_point(p.as_vec2()).as_dvec2(),
            )
        })
        .collect()
}
