//! The 110 anchors from a found face: the placement rule on its 68
//! landmarks, with the mesh's silhouette for the face and neck contours, or
//! the face mesh's own outline on a photo.

use std::collections::BTreeMap;

use glam::DVec2;
use movemap_core::align::ibug68;
use movemap_core::align::placement::{
    filled_silhouette, inside_polygon, place_anchors, PlacementError,
};
use movemap_core::Mesh;

use crate::FaceLandmarks;

/// MediaPipe's face oval (its `FACEMESH_FACE_OVAL`), clockwise from the
/// top of the forehead: the outline of a face on a photo.
pub const FACE_OVAL: [usize; 36] = [
    10, 338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379, 378, 400, 377, 152,
    148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127, 162, 21, 54, 103, 67, 109,
];

/// Below the chin, the neck is where the silhouette is narrow: the band ends
/// where it widens past this many times its narrowest width (the
/// shoulders), or where the silhouette ends.
const NECK_WIDENING: f64 = 1.5;

/// The neck band's most depth below the chin, in face widths.
const NECK_MAX_DEPTH: f64 = 1.0;

/// A neck shorter than this (face widths) is no neck (a face mask).
const NECK_MIN_DEPTH: f64 = 0.12;

/// Width of `inside` along the horizontal line at `y` through `x`: the
/// extent of the run of inside points containing `x` (0 if `x` is outside).
fn run_width(inside: &dyn Fn(DVec2) -> bool, x: f64, y: f64, step: f64, reach: f64) -> f64 {
    let p = DVec2::new(x, y);
    if !inside(p) {
        return 0.0;
    }
    let mut extent = 0.0;
    for dir in [1.0, -1.0] {
        let mut t = 0.0;
        while t < reach && inside(p + DVec2::X * dir * (t + step)) {
            t += step;
        }
        extent += t;
    }
    extent
}

/// The standard anchors (model x, y) of `mesh` (facing +z, y up) from its
/// 68 landmarks `lm` (model x, y): face contour on the mesh's hole-filled
/// silhouette above the jaw line, neck anchors on the silhouette's narrow
/// band under the chin when there is one (100 anchors without).
pub fn place_on_mesh(
    mesh: &Mesh,
    lm: &[DVec2; ibug68::COUNT],
) -> Result<BTreeMap<String, DVec2>, PlacementError> {
    let corners = mesh.corner_positions();
    let triangles: Vec<[u32; 3]> = mesh
        .triangulate()
        .corners
        .iter()
        .map(|t| t.map(|c| corners[c as usize]))
        .collect();
    let silhouette = filled_silhouette(mesh.positions(), &triangles, mesh.unit())
        .ok_or_else(|| PlacementError::Silhouette("the mesh has no faces".into()))?;
    let width = (lm[16] - lm[0]).length();
    let (x, chin_y) = (lm[8].x, lm[8].y);
    let step = width / 200.0;
    let reach = width * 4.0;
    // Walk down from just under the chin while the silhouette stays a neck.
    let mut narrowest = f64::INFINITY;
    let mut bottom = None;
    let mut depth = 0.1;
    while depth <= NECK_MAX_DEPTH {
        let y = chin_y - depth * width;
        let w = run_width(&silhouette, x, y, step, reach);
        if w <= 0.0 || (depth > NECK_MIN_DEPTH && w > NECK_WIDENING * narrowest) {
            break;
        }
        narrowest = narrowest.min(w);
        bottom = Some(y);
        depth += 0.01;
    }
    let neck_bottom = bottom.filter(|y| chin_y - y >= NECK_MIN_DEPTH * width);
    let silhouette = &silhouette;
    let neck = neck_bottom.map(|bottom| move |p: DVec2| p.y >= bottom && silhouette(p));
    let neck_ref: Option<&dyn Fn(DVec2) -> bool> =
        neck.as_ref().map(|f| f as &dyn Fn(DVec2) -> bool);
    place_anchors(lm, silhouette, neck_ref)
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
