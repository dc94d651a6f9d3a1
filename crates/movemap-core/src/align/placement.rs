//! The placement rule applied automatically (paper §3.2): 110 anchors from
//! the 68 iBUG landmarks of a face and the silhouettes of its face and neck.
//!
//! - eyes and lips: the extremes are landmarks (corners, lid or lip
//!   midpoints); the contour is a closed Catmull–Rom curve through the
//!   landmark ring (eye: 36–41 / 42–47; outer lips: 48–59);
//! - brows: the 5 landmarks give the upper edge; the lower edge lies below it
//!   by 15 % of the brow's length (the landmarks do not mark it); the
//!   extremes are where the horizontal and vertical lines through the brow's
//!   centre leave it (an arched brow's end-to-end line passes under the arch);
//! - nose: bridge top (27), left ala (35), below the tip (33), right ala (31);
//! - face: left temple and right temple where the face silhouette ends at eye
//!   height, under the chin and the top of the forehead where it ends above and
//!   below the face's centre line; contour = that silhouette, bounded below by
//!   the jaw line through landmarks 0–16 (a fold over the neck in a frontal view);
//! - neck: the neck silhouette's sides just under the chin and at its bottom;
//!   the 6 guide rays that cross its sides.
//!
//! Names: `group.00`…`group.03` are the extremes P1…P4 in the order of the
//! paper's face rule (subject's left, bottom, subject's right, top); the
//! following numbers are the crossings in ray order (from P1 toward P2, then
//! P2–P3, P3–P4, P4–P1). Left and right are the subject's (+x is left).

use std::collections::BTreeMap;

use glam::DVec2;

use crate::align::guides::Guides;

/// Points of a closed Catmull–Rom curve through `points`, `per_segment` per span.
pub fn closed_curve(points: &[DVec2], per_segment: usize) -> Vec<DVec2> {
    let n = points.len();
    let mut out = Vec::with_capacity(n * per_segment);
    for i in 0..n {
        let (p0, p1, p2, p3) = (
            points[(i + n - 1) % n],
            points[i],
            points[(i + 1) % n],
            points[(i + 2) % n],
        );
        for k in 0..per_segment {
            let t = k as f64 / per_segment as f64;
            let (t2, t3) = (t * t, t * t * t);
            out.push(
                (p1 * 2.0
                    + (p2 - p0) * t
                    + (p0 * 2.0 - p1 * 5.0 + p2 * 4.0 - p3) * t2
                    + (p1 * 3.0 - p0 - p2 * 3.0 + p3) * t3)
                    * 0.5,
            );
        }
    }
    out
}

/// Even–odd point-in-polygon test.
pub fn inside_polygon(polygon: &[DVec2], p: DVec2) -> bool {
    let mut inside = false;
    let n = polygon.len();
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
            inside = !inside;
        }
    }
    inside
}

/// Why anchors cannot be placed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlacementError {
    /// A group's extremes do not give two crossing segments.
    #[error("group {0}: the extreme points do not make two crossing segments")]
    NoCrossing(String),
    /// A guide ray does not leave the contour.
    #[error("group {group}: guide ray {ray} never leaves the contour")]
    OpenContour {
        /// The group.
        group: String,
        /// The ray (0–11).
        ray: usize,
    },
    /// The silhouette does not behave as expected.
    #[error("{0}")]
    Silhouette(String),
}

/// Places one group's 16 anchors: its `extremes`, then where the guide
/// `rays` leave the region `inside`. The rays start where l and m cross, or
/// at `centre` where they do not cross and a centre is given.
fn place_group(
    group: &str,
    extremes: [DVec2; 4],
    inside: &dyn Fn(DVec2) -> bool,
    rays: &[usize],
    reach: f64,
    centre: Option<DVec2>,
    out: &mut BTreeMap<String, DVec2>,
) -> Result<(), PlacementError> {
    let guides = Guides::new(extremes)
        .or_else(|| centre.and_then(|o| Guides::about(extremes, o)))
        .ok_or_else(|| PlacementError::NoCrossing(group.into()))?;
    let step = reach / 400.0;
    let crossings = guides.contour_crossings(inside, step, reach, step * 1e-3);
    for (k, p) in extremes.iter().enumerate() {
        out.insert(format!("{group}.{k:02}"), *p);
    }
    for (slot, &ray) in rays.iter().enumerate() {
        let p = crossings[ray].ok_or(PlacementError::OpenContour {
            group: group.into(),
            ray,
        })?;
        out.insert(format!("{group}.{:02}", slot + 4), p);
    }
    Ok(())
}

/// Marches from `from` along `dir` while `inside` holds; the last inside point.
fn march(inside: &dyn Fn(DVec2) -> bool, from: DVec2, dir: DVec2, reach: f64) -> Option<DVec2> {
    if !inside(from) {
        return None;
    }
    let step = reach / 2000.0;
    let mut t = 0.0;
    while t < reach {
        if !inside(from + dir * (t + step)) {
            return Some(from + dir * t);
        }
        t += step;
    }
    None
}

/// The 110 anchors (fewer without a neck) in model space (x, y) from the
/// 68 landmarks `lm` (model x, y, iBUG order), a face silhouette test and
/// optionally a neck silhouette test (both in model x, y; silhouettes are
/// outlines, so holes such as eye and mouth openings must count as inside).
///
/// The rule runs in the face's own axes: its x along the line from the
/// right eye's centre to the left's (landmarks 36–41, 42–47), so that a
/// face drawn a few degrees rolled gets the anchors of the same face
/// upright, rolled with it (the brows', face's and neck's extremes are
/// found along horizontal and vertical lines, which a roll would otherwise
/// slide along their contours).
pub fn place_anchors(
    lm: &[DVec2; 68],
    face: &dyn Fn(DVec2) -> bool,
    neck: Option<&dyn Fn(DVec2) -> bool>,
) -> Result<BTreeMap<String, DVec2>, PlacementError> {
    let centre_of = |range: std::ops::Range<usize>| {
        let n = range.len() as f64;
        range.map(|i| lm[i]).sum::<DVec2>() / n
    };
    let (right_eye, left_eye) = (centre_of(36..42), centre_of(42..48));
    let eye_line = left_eye - right_eye;
    // Upright: turned by −roll about the eyes' midpoint; back: by +roll.
    let pivot = (left_eye + right_eye) * 0.5;
    let roll = if eye_line.length() > 0.0 && eye_line.is_finite() {
        eye_line.normalize()
    } else {
        DVec2::X
    };
    let unroll = DVec2::new(roll.x, -roll.y);
    let upright = |p: DVec2| pivot + unroll.rotate(p - pivot);
    let back = |p: DVec2| pivot + roll.rotate(p - pivot);
    let lm_upright: [DVec2; 68] = std::array::from_fn(|i| upright(lm[i]));
    let face_upright = |p: DVec2| face(back(p));
    let neck_upright = neck.map(|neck| move |p: DVec2| neck(back(p)));
    let placed = place_anchors_upright(
        &lm_upright,
        &face_upright,
        neck_upright.as_ref().map(|n| n as &dyn Fn(DVec2) -> bool),
    )?;
    Ok(placed.into_iter().map(|(k, p)| (k, back(p))).collect())
}

/// [`place_anchors`] on a face whose eye line is horizontal.
fn place_anchors_upright(
    lm: &[DVec2; 68],
    face: &dyn Fn(DVec2) -> bool,
    neck: Option<&dyn Fn(DVec2) -> bool>,
) -> Result<BTreeMap<String, DVec2>, PlacementError> {
    let mut out = BTreeMap::new();
    let all: Vec<usize> = (0..12).collect();
    let size = (lm[16] - lm[0]).length().max((lm[8] - lm[27]).length());
    let reach = size * 2.0;
    let mid = |a: usize, b: usize| (lm[a] + lm[b]) * 0.5;
    // Eyes: subject's left eye is 42–47 (+x), right 36–41.
    for (group, ring, corners, upper, lower) in [
        ("eye_l", 42..48, (45, 42), (43, 44), (47, 46)),
        ("eye_r", 36..42, (36, 39), (37, 38), (41, 40)),
    ] {
        let ring: Vec<DVec2> = ring.map(|i| lm[i]).collect();
        let curve = closed_curve(&ring, 24);
        // P1 subject's left (larger x), P2 bottom, P3 subject's right, P4 top.
        let (a, b) = (lm[corners.0], lm[corners.1]);
        let (left, right) = if a.x > b.x { (a, b) } else { (b, a) };
        let bottom = mid(lower.0, lower.1);
        let top = mid(upper.0, upper.1);
        place_group(
            group,
            [left, bottom, right, top],
            &|p| inside_polygon(&curve, p),
            &all,
            reach,
            None,
            &mut out,
        )?;
    }
    // Brows: upper edge from the landmarks, lower edge 15 % of the length below.
    for (group, range) in [("brow_l", 22..27), ("brow_r", 17..22)] {
        let upper: Vec<DVec2> = range.map(|i| lm[i]).collect();
        let length = (upper[4] - upper[0]).length();
        let down = DVec2::new(0.0, -0.15 * length);
        let mut ring: Vec<DVec2> = upper.clone();
        ring.extend(upper.iter().rev().map(|p| *p + down));
        let curve = closed_curve(&ring, 16);
        let inside = |p: DVec2| inside_polygon(&curve, p);
        // An arched brow's end-to-end segment passes under the arch, so the
        // extremes are where the horizontal and vertical lines through the
        // brow's centre leave it (the same construction on every face).
        let centre = upper[2] + down * 0.5;
        let fail =
            || PlacementError::Silhouette(format!("group {group}: the brow contour is degenerate"));
        let left = march(&inside, centre, DVec2::X, reach).ok_or_else(fail)?;
        let right = march(&inside, centre, -DVec2::X, reach).ok_or_else(fail)?;
        let bottom = march(&inside, centre, -DVec2::Y, reach).ok_or_else(fail)?;
        let top = march(&inside, centre, DVec2::Y, reach).ok_or_else(fail)?;
        place_group(
            group,
            [left, bottom, right, top],
            &inside,
            &all,
            reach,
            None,
            &mut out,
        )?;
    }
    // Nose: 4 points.
    for (k, i) in [27, 35, 33, 31].into_iter().enumerate() {
        out.insert(format!("nose.{k:02}"), lm[i]);
    }
    // Lips: the outer ring 48–59; corners 54 (left) and 48 (right), 57 bottom, 51 top.
    let ring: Vec<DVec2> = (48..60).map(|i| lm[i]).collect();
    let curve = closed_curve(&ring, 24);
    place_group(
        "lips",
        [lm[54], lm[57], lm[48], lm[51]],
        &|p| inside_polygon(&curve, p),
        &all,
        reach,
        // Corners that droop below the lower lip's middle (or rise above the
        // upper lip's) leave l outside m: the rays are then drawn from the
        // lips' centre.
        Some(ring.iter().copied().sum::<DVec2>() / ring.len() as f64),
        &mut out,
    )?;
    // Face: the silhouette above the jaw line (landmarks 0–16): in a frontal
    // view the jaw is a fold over the neck, not an edge of the silhouette.
    let far = size * 10.0;
    let mut jaw_region: Vec<DVec2> = (0..17).map(|i| lm[i]).collect();
    let (first, last) = (lm[0], lm[16]);
    let (outer_first, outer_last) = if first.x < last.x {
        (-far, far)
    } else {
        (far, -far)
    };
    jaw_region.push(DVec2::new(last.x + outer_last, last.y));
    jaw_region.push(DVec2::new(last.x + outer_last, last.y + far));
    jaw_region.push(DVec2::new(first.x + outer_first, first.y + far));
    jaw_region.push(DVec2::new(first.x + outer_first, first.y));
    let face_above_jaw = |p: DVec2| face(p) && inside_polygon(&jaw_region, p);
    let face: &dyn Fn(DVec2) -> bool = &face_above_jaw;
    let eyes_y = (lm[36].y + lm[45].y) * 0.5;
    let centre = DVec2::new(lm[27].x, eyes_y);
    let fail =
        |what: &str| PlacementError::Silhouette(format!("the face silhouette has no {what}"));
    let left = march(face, centre, DVec2::X, reach).ok_or_else(|| fail("left temple"))?;
    let right = march(face, centre, -DVec2::X, reach).ok_or_else(|| fail("right temple"))?;
    // Down the centre line (the nose bridge's x): some landmark tables put
    // the chin landmark off-centre.
    let chin = march(face, DVec2::new(lm[27].x, lm[33].y), -DVec2::Y, reach)
        .ok_or_else(|| fail("chin"))?;
    let top = march(face, DVec2::new(lm[27].x, mid(21, 22).y), DVec2::Y, reach)
        .ok_or_else(|| fail("forehead top"))?;
    place_group(
        "face",
        [left, chin, right, top],
        face,
        &all,
        reach,
        None,
        &mut out,
    )?;
    // Neck: the sides of its silhouette just under the chin and at its bottom.
    if let Some(neck) = neck {
        let width = (left - right).length();
        let below_chin = chin - DVec2::Y * 0.08 * width;
        let centre_top = march(neck, below_chin, -DVec2::Y, reach)
            .map(|bottom| (below_chin, bottom))
            .ok_or_else(|| {
                PlacementError::Silhouette("the neck silhouette is not under the chin".into())
            })?;
        let (upper, lowest) = centre_top;
        let lower = lowest + DVec2::Y * 0.04 * width;
        let side = |y: DVec2, dir: DVec2| march(neck, y, dir, reach);
        let (Some(top_left), Some(top_right), Some(bottom_left), Some(bottom_right)) = (
            side(upper, DVec2::X),
            side(upper, -DVec2::X),
            side(lower, DVec2::X),
            side(lower, -DVec2::X),
        ) else {
            return Err(PlacementError::Silhouette(
                "the neck silhouette has no sides".into(),
            ));
        };
        // P1 top-left, P2 bottom-left, P3 bottom-right, P4 top-right: the rays
        // between P1 and P2 cross the left side, those between P3 and P4 the right.
        place_group(
            "neck",
            [top_left, bottom_left, bottom_right, top_right],
            neck,
            &[0, 1, 2, 6, 7, 8],
            reach,
            None,
            &mut out,
        )?;
    }
    Ok(out)
}

/// The hole-filled frontal silhouette of `triangles` as a test on model
/// points (x, y): true inside the outline, eye and mouth openings included.
/// Rasterised at 1024² over the triangles' bounds; `None` without triangles.
pub fn filled_silhouette(
    positions: &[glam::Vec3],
    triangles: &[[u32; 3]],
    unit: crate::LengthUnit,
) -> Option<impl Fn(DVec2) -> bool> {
    const N: usize = 1024;
    let frame = crate::MapFrame::fit_to_triangles(positions, triangles, N as u32, 0.05, unit)?;
    let raster = crate::maps::raster::rasterize(
        &crate::maps::project(&frame, positions),
        triangles,
        frame.size_px,
    );
    // The outline: everything the background cannot reach from the border.
    let mut outside = vec![false; N * N];
    let mut stack: Vec<usize> = (0..N)
        .flat_map(|k| [k, (N - 1) * N + k, k * N, k * N + N - 1])
        .collect();
    while let Some(at) = stack.pop() {
        if outside[at] || raster.is_covered(at) {
            continue;
        }
        outside[at] = true;
        let (i, j) = (at % N, at / N);
        if i > 0 {
            stack.push(at - 1);
        }
        if i + 1 < N {
            stack.push(at + 1);
        }
        if j > 0 {
            stack.push(at - N);
        }
        if j + 1 < N {
            stack.push(at + N);
        }
    }
    Some(move |p: DVec2| {
        let q = frame.pixel_from_model_point(p.as_vec2());
        let (i, j) = (q.x.floor(), q.y.floor());
        i >= 0.0
            && j >= 0.0
            && i < N as f32
            && j < N as f32
            && !outside[(j as usize) * N + i as usize]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_passes_its_points_and_polygon_test_works() {
        let square = [
            DVec2::new(0.0, 0.0),
            DVec2::new(1.0, 0.0),
            DVec2::new(1.0, 1.0),
            DVec2::new(0.0, 1.0),
        ];
        let curve = closed_curve(&square, 8);
        assert!((curve[0] - square[0]).length() < 1e-12 && (curve[8] - square[1]).length() < 1e-12);
        assert!(inside_polygon(&curve, DVec2::splat(0.5)));
        assert!(!inside_polygon(&curve, DVec2::splat(2.0)));
    }
}
