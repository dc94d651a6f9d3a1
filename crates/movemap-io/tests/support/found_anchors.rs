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
    Ok(model
        .iter()
        .map(|(n, p)| {
            (
                n.clone(),
                frame.pixel_from_model_point(p.as_vec2()).as_dvec2(),
            )
        })
        .collect())
}
