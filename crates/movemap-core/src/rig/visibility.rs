//! Which vertices of a mesh its frontal view shows.

use glam::{DVec2, Vec3};
use rayon::prelude::*;

use crate::maps::project;
use crate::maps::raster::{rasterize, Raster, NO_TRIANGLE};
use crate::MapFrame;

fn front_depth(
    raster: &Raster,
    points: &[Vec3],
    triangles: &[[u32; 3]],
    pixel: usize,
    at: DVec2,
) -> Option<(u32, f64)> {
    let t = raster.triangle[pixel];
    if t == NO_TRIANGLE {
        return None;
    }
    let [a, b, c] = triangles[t as usize].map(|i| points[i as usize].as_dvec3());
    let det = (b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y);
    if det.abs() < 1e-18 {
        return Some((t, raster.depth[pixel] as f64));
    }
    let l1 = ((at.x - a.x) * (c.y - a.y) - (c.x - a.x) * (at.y - a.y)) / det;
    let l2 = ((b.x - a.x) * (at.y - a.y) - (at.x - a.x) * (b.y - a.y)) / det;
    Some((t, a.z + l1 * (b.z - a.z) + l2 * (c.z - a.z)))
}

/// Which vertices of a mesh its frontal view shows: a vertex is visible
/// unless the front surface over it (the plane of the front triangle at its
/// pixel or a neighbouring one, evaluated at the vertex's own x, y) lies
/// more than `tolerance_px` pixels (in the frame's scale) in front of it.
pub fn visible_vertices(
    frame: &MapFrame,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    tolerance_px: f64,
) -> Vec<bool> {
    let points = project(frame, positions);
    let raster = rasterize(&points, triangles, frame.size_px);
    visible_in(&raster, &points, frame, triangles, tolerance_px)
}

/// [`visible_vertices`] from the frontal `raster` of the mesh already made
/// (the same whatever the triangles' winding).
pub(crate) fn visible_vertices_in(
    raster: &Raster,
    frame: &MapFrame,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    tolerance_px: f64,
) -> Vec<bool> {
    let points = project(frame, positions);
    visible_in(raster, &points, frame, triangles, tolerance_px)
}

fn visible_in(
    raster: &Raster,
    points: &[Vec3],
    frame: &MapFrame,
    triangles: &[[u32; 3]],
    tolerance_px: f64,
) -> Vec<bool> {
    (0..points.len())
        .into_par_iter()
        .map(|v| is_visible(raster, points, frame, triangles, v, tolerance_px))
        .collect()
}

/// Whether the frontal view shows vertex `v` (`points`: every vertex
/// projected, [`project`]), as [`visible_vertices`] judges it.
pub(crate) fn is_visible(
    raster: &Raster,
    points: &[Vec3],
    frame: &MapFrame,
    triangles: &[[u32; 3]],
    v: usize,
    tolerance_px: f64,
) -> bool {
    let tolerance = tolerance_px / frame.px_per_unit();
    let [w, h] = frame.size_px.map(i64::from);
    let p = points[v];
    let at = DVec2::new(p.x as f64, p.y as f64);
    let (i, j) = ((at.x - 0.5).round() as i64, (at.y - 0.5).round() as i64);
    // The nearest pixel centre first, then its neighbours.
    let mut front: Option<f64> = None;
    for (di, dj) in [
        (0, 0),
        (-1, 0),
        (1, 0),
        (0, -1),
        (0, 1),
        (-1, -1),
        (1, -1),
        (-1, 1),
        (1, 1),
    ] {
        let (x, y) = (i + di, j + dj);
        if x < 0 || y < 0 || x >= w || y >= h {
            continue;
        }
        if let Some((t, z)) = front_depth(raster, points, triangles, (y * w + x) as usize, at) {
            if triangles[t as usize].contains(&(v as u32)) {
                return true;
            }
            front = Some(z);
            break;
        }
    }
    front.is_none_or(|z| (p.z as f64) >= z - tolerance)
}

/// Whether the surface a mesh's frontal view shows is wound to face the
/// viewer (+z, counter-clockwise seen from the front), by the pixels of its
/// frontal raster: `Some(false)` when most visible pixels show triangles
/// wound the other way (a mesh whose winding is flipped, closed or open),
/// `None` when nothing is visible.
pub fn faces_the_viewer(
    frame: &MapFrame,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
) -> Option<bool> {
    let raster = rasterize(&project(frame, positions), triangles, frame.size_px);
    faces_the_viewer_in(&raster, positions, triangles)
}

/// [`faces_the_viewer`] from the frontal `raster` of `triangles` already made.
pub fn faces_the_viewer_in(
    raster: &Raster,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
) -> Option<bool> {
    let (mut toward, mut away) = (0usize, 0usize);
    for &t in &raster.triangle {
        if t == NO_TRIANGLE {
            continue;
        }
        let [a, b, c] = triangles[t as usize].map(|i| positions[i as usize]);
        if (b - a).cross(c - a).z >= 0.0 {
            toward += 1;
        } else {
            away += 1;
        }
    }
    (toward + away > 0).then_some(toward >= away)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flipped_winding_is_seen_from_the_front() {
        // A square facing +z, counter-clockwise seen from the front.
        let positions = vec![
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ];
        let triangles = vec![[0, 1, 2], [0, 2, 3]];
        let frame = MapFrame::fit_to_triangles(
            &positions,
            &triangles,
            64,
            0.05,
            crate::LengthUnit::Centimetre,
        )
        .expect("frame");
        assert_eq!(faces_the_viewer(&frame, &positions, &triangles), Some(true));
        let flipped: Vec<[u32; 3]> = triangles.iter().map(|&[a, b, c]| [a, c, b]).collect();
        assert_eq!(faces_the_viewer(&frame, &positions, &flipped), Some(false));
    }
}
