//! The 110 anchors from a found face: the placement rule on its 68
//! landmarks, with the mesh's silhouette for the face contour, or
//! the face mesh's own outline on a photo.

use std::collections::BTreeMap;

use glam::DVec2;
use movemap_core::align::placement::{
    filled_silhouette, inside_polygon, place_anchors, PlacementError,
};
use movemap_core::Mesh;

use crate::{FaceLandmarks, MeshFace};

/// MediaPipe's face oval (its `FACEMESH_FACE_OVAL`), clockwise from the
/// top of the forehead: the outline of a face on a photo.
pub const FACE_OVAL: [usize; 36] = [
    10, 338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379, 378, 400, 377, 152,
    148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127, 162, 21, 54, 103, 67, 109,
];

/// The face contour stays within the face oval's width widened by this
/// share on each side: the silhouette at eye height runs out along the ears.
const EAR_MARGIN: f64 = 0.02;

/// The standard anchors (model x, y) of `mesh` (facing +z, y up) from the
/// face found on it: the rule on its 68 landmarks; the face contour on the
/// mesh's hole-filled silhouette above the jaw line and between the ears
/// (the face oval's sides). No neck anchors (100 anchors): the reference's
/// neck anchors run down its bust (ICT's: 0.8 face widths under the chin),
/// a target's neck ends anywhere (a head cut under the chin, a body's
/// shoulders), and paired across such conventions they fold the warp
/// (measured: 1–2 % of the face on ICT itself and on MakeHuman's head).
pub fn place_on_mesh(
    mesh: &Mesh,
    face: &MeshFace,
) -> Result<BTreeMap<String, DVec2>, PlacementError> {
    place_on_mesh_at(mesh, mesh.positions(), face)
}

/// Why [`place_on_mesh_oriented`] found no anchors.
#[derive(Debug, thiserror::Error)]
pub enum OrientedPlacementError {
    /// No face on the mesh's renders, in any orientation.
    #[error(transparent)]
    Find(#[from] crate::MeshFaceError),
    /// The face found does not make anchors.
    #[error(transparent)]
    Place(#[from] PlacementError),
}

/// The face of `mesh` found in any orientation ([`crate::find_oriented`],
/// renders of `size_px`) and the anchors placed on it by the rule
/// ([`place_on_mesh_at`]) in the head's frame (model x, y of the mesh
/// turned into it, the mesh's unit): what `movemap anchors detect`, `rig`
/// with no anchors and the GUI's Detect place.
///
/// # Errors
/// No face found; a face whose landmarks do not make anchors.
pub fn place_on_mesh_oriented(
    finder: &crate::FaceFinder,
    mesh: &Mesh,
    size_px: u32,
) -> Result<(crate::OrientedFace, BTreeMap<String, DVec2>), OrientedPlacementError> {
    let found = crate::find_oriented(finder, mesh, size_px)?;
    let turned: Vec<glam::Vec3> = mesh
        .positions()
        .iter()
        .map(|p| found.frame.head_from_model(*p))
        .collect();
    let points = place_on_mesh_at(mesh, &turned, &found.face)?;
    Ok((found, points))
}

/// [`place_on_mesh`] with the mesh's vertices at `positions` (the positions
/// the face was found at, e.g. the mesh turned into its head's frame).
///
/// The eye anchors are the rig's largest lever among the found ones: on the
/// evaluation people's dev half, the exact landmarks' eye anchors in place
/// of the found ones (on both faces) lower the median from 17.5 to 15.1 %
/// (the brows', nose's, lips', face's or neck's: at most 0.4 points).
/// Tried and dropped: the eye landmarks moved onto the mesh's eye openings
/// (the boundary ringing each eye; ICT's lies 1–2 mm inside the lid
/// margins): dev 17.5 → 17.2 % with the map lookup but 11.2 → 11.9 % with
/// the registered one, and one more rig crossing its lids.
pub fn place_on_mesh_at(
    mesh: &Mesh,
    positions: &[glam::Vec3],
    face: &MeshFace,
) -> Result<BTreeMap<String, DVec2>, PlacementError> {
    let lm = &face.ibug68_model;
    let oval_x: Vec<f64> = FACE_OVAL
        .iter()
        .filter_map(|&i| {
            let p = face.landmarks.points_px[i].truncate().as_vec2();
            face.frame.model_from_pixel_point(p).map(|m| f64::from(m.x))
        })
        .collect();
    let (lo, hi) = oval_x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
    let margin = (hi - lo) * EAR_MARGIN;
    let (left_x, right_x) = (lo - margin, hi + margin);
    let triangles = mesh.triangles();
    let silhouette = filled_silhouette(positions, &triangles, mesh.unit())
        .ok_or_else(|| PlacementError::Silhouette("the mesh has no faces".into()))?;
    let between_ears =
        |p: DVec2| (oval_x.is_empty() || (left_x..=right_x).contains(&p.x)) && silhouette(p);
    place_anchors(lm, &between_ears, None)
}

/// The standard anchors of a face on a photo (image pixels, y down) from
/// its landmarks: the face contour on the face mesh's outline, no neck.
pub fn place_on_photo(face: &FaceLandmarks) -> Result<BTreeMap<String, DVec2>, PlacementError> {
    // The placement rule works y up: flip, place, flip back.
    let flip = |p: DVec2| DVec2::new(p.x, -p.y);
    let lm = face.ibug68().map(flip);
    let oval: Vec<DVec2> = FACE_OVAL
        .iter()
        .map(|&i| flip(face.points_px[i].truncate()))
        .collect();
    let curve = movemap_core::align::placement::closed_curve(&oval, 8);
    let inside = move |p: DVec2| inside_polygon(&curve, p);
    let placed = place_anchors(&lm, &inside, None)?;
    Ok(placed.into_iter().map(|(k, p)| (k, flip(p))).collect())
}
