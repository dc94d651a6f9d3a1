//! A face found on a mesh: rendered from the front, found on the render,
//! rendered again around the face, and its landmarks carried back into
//! model space.

use std::time::Instant;

use glam::{DVec2, Vec2, Vec3};
use movemap_core::align::ibug68;
use movemap_core::render::{render_frontal, RgbImage};
use movemap_core::{MapFrame, Mesh};

use crate::{DetectError, FaceFinder, FaceLandmarks};

/// The face box's share of the second render's side: the detector and the
/// face-landmark model see the face large, whatever the mesh around it (a
/// bust, a body).
const FACE_SHARE: f64 = 0.45;

/// A face found on a mesh.
#[derive(Clone, Debug)]
pub struct MeshFace {
    /// The frame of the render the landmarks were found on (model x, y to
    /// pixels).
    pub frame: MapFrame,
    /// That render (smooth grey shading, looking along −z).
    pub render: RgbImage,
    /// The landmarks, in the render's pixels.
    pub landmarks: FaceLandmarks,
    /// The 68 iBUG landmarks in model space (x, y): the mean of those found
    /// on the render and on its mirror image (each mirrored back).
    pub ibug68_model: [DVec2; ibug68::COUNT],
    /// Where the time went.
    pub timings: Timings,
}

/// Time spent finding a face on a mesh, milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    /// Rendering (every window searched, and the render around the face).
    pub render_ms: f64,
    /// The detector and the face-landmark model.
    pub models_ms: f64,
    /// Renders made.
    pub renders: usize,
}

/// Why no face was found on a mesh.
#[derive(Debug, thiserror::Error)]
pub enum MeshFaceError {
    /// The mesh has no triangle with a frontal extent.
    #[error("the mesh has no faces that can be seen from the front (+z)")]
    Empty,
    /// Nothing on the render looks like a face.
    #[error(
        "no face on the frontal render (best detector score {best_score:.2}, {min:.2} needed)"
    )]
    NotFound {
        /// The best score of anything on the render (0 if nothing at all).
        best_score: f32,
        /// The score needed.
        min: f32,
        /// The render looked at.
        render: RgbImage,
    },
    /// The models failed.
    #[error(transparent)]
    Detect(#[from] DetectError),
}

/// The render the detector and the face mesh look at: the mesh's own
/// frontal shading (`movemap_core::render::render_frontal`).
///
/// Tried and dropped: the pixels seen through an opening (an eye socket with
/// no eyeball, whose view falls on the inside of the head, lit like a face)
/// shaded dark like a photo's eye, at the ambient shade alone. On the
/// evaluation people, skins without eyeballs, it found the eyes of the
/// deep-set extreme faces where the plain render had put them on the fold
/// above (p07, a test person: no-click rig 28.7 → 18.4 %, now found facing
/// the camera); the dev half's mean went 10.35 → 9.78 % but its median
/// stayed 7.6 %. The reference has eyeballs, and its found anchors then keep
/// another convention than a skin's: the first subject's no-click rig went
/// 3.3 → 5.0 %. Found on the reference's skin alone (openings dark on both
/// faces), the people's dev median went 7.6 → 7.7 % (mean 9.45 %), the first
/// subject's 3.3 → 3.4 % and its turned rig 4.6 → 5.3 % (its frame 3.4° off,
/// where the eyes-over-mouth lean was measured on plain renders); and a
/// target with eyeballs, like most characters, would meet the skin's
/// convention in its stead. Black openings (dev median 7.95 %) and a grey of
/// 60 (7.55 %) were no better.
fn render(mesh: &Mesh, positions: &[Vec3], triangles: &[[u32; 3]], frame: &MapFrame) -> RgbImage {
    render_frontal(mesh, Some(positions), frame, triangles, None)
}

/// Finds the face of `mesh` (facing +z, y up): a `size_px`² frontal render
/// of the whole mesh for the detector, then a second render of the square
/// around the face it found, on which the landmarks are taken.
pub fn find_on_mesh(
    finder: &FaceFinder,
    mesh: &Mesh,
    size_px: u32,
) -> Result<MeshFace, MeshFaceError> {
    find_on_mesh_at(finder, mesh, mesh.positions(), size_px)
}

/// [`find_on_mesh`] with the mesh's vertices at `positions` (one per
/// vertex; e.g. the mesh turned into its head's frame).
pub fn find_on_mesh_at(
    finder: &FaceFinder,
    mesh: &Mesh,
    positions: &[Vec3],
    size_px: u32,
) -> Result<MeshFace, MeshFaceError> {
    if positions.len() != mesh.positions().len() {
        return Err(MeshFaceError::Empty);
    }
    let triangles = mesh.triangulate().corners;
    let corners = mesh.corner_positions();
    let vertex_triangles: Vec<[u32; 3]> = triangles
        .iter()
        .map(|t| t.map(|c| corners[c as usize]))
        .collect();
    let first_frame =
        MapFrame::fit_to_triangles(positions, &vertex_triangles, size_px, 0.05, mesh.unit())
            .ok_or(MeshFaceError::Empty)?;
    // The whole mesh first; then, for a body, squares at the top of its
    // bounds, each half the last (a face of 12 % of a body's height is 60 px
    // of a 512 px render: too small for the detector's 128 px input).
    let (lo, hi) = vertex_triangles
        .iter()
        .flatten()
        .map(|&v| positions[v as usize].truncate())
        .fold((Vec2::INFINITY, Vec2::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p), hi.max(p))
        });
    let height = hi.y - lo.y;
    let mut windows = vec![first_frame];
    if height > 0.0 {
        let mut side = (hi - lo).max_element() / 2.0;
        while side >= height / 10.0 {
            let top = Vec2::new((lo.x + hi.x) * 0.5, hi.y);
            windows.push(MapFrame::fit_frontal(
                top - Vec2::new(side * 0.5, side),
                top + Vec2::new(side * 0.5, 0.0),
                size_px,
                0.05,
                mesh.unit(),
            ));
            side /= 2.0;
        }
    }
    let mut timings = Timings::default();
    let mut found = None;
    let mut best_score = 0.0f32;
    let mut first = None;
    for window in windows {
        let started = Instant::now();
        let image = render(mesh, positions, &triangles, &window);
        timings.render_ms += started.elapsed().as_secs_f64() * 1e3;
        timings.renders += 1;
        let started = Instant::now();
        let (score, detections) =
            finder.detect_with_best_score(&image, crate::MIN_DETECTION_SCORE)?;
        timings.models_ms += started.elapsed().as_secs_f64() * 1e3;
        let best = detections.first().copied();
        best_score = best_score.max(score);
        if first.is_none() {
            first = Some(image);
        }
        if let Some(d) = best.filter(|d| d.score >= crate::MIN_DETECTION_SCORE) {
            found = Some((d, window));
            break;
        }
    }
    let Some((detection, first_frame)) = found else {
        return Err(MeshFaceError::NotFound {
            best_score,
            min: crate::MIN_DETECTION_SCORE,
            render: first.unwrap_or(RgbImage {
                size_px: [0, 0],
                pixels: Vec::new(),
            }),
        });
    };
    // The square around the face, in model units.
    let centre_px = (detection.box_px[0] + detection.box_px[1]) * 0.5;
    let side_px = (detection.box_px[1] - detection.box_px[0]).max_element();
    let to_model = |p: DVec2| {
        first_frame
            .model_from_pixel_point(p.as_vec2())
            .unwrap_or(Vec2::ZERO)
    };
    let centre = to_model(centre_px);
    let half = (side_px / FACE_SHARE * 0.5 / first_frame.px_per_unit()) as f32;
    let frame = MapFrame::fit_frontal(
        centre - Vec2::splat(half),
        centre + Vec2::splat(half),
        size_px,
        0.0,
        mesh.unit(),
    );
    let started = Instant::now();
    let image = render(mesh, positions, &triangles, &frame);
    timings.render_ms += started.elapsed().as_secs_f64() * 1e3;
    timings.renders += 1;
    let started = Instant::now();
    let landmarks = finder.find(&image)?;
    timings.models_ms += started.elapsed().as_secs_f64() * 1e3;
    let Some(landmarks) = landmarks else {
        let best_score = finder.detect_with_best_score(&image, 1.0)?.0;
        return Err(MeshFaceError::NotFound {
            best_score,
            min: crate::MIN_DETECTION_SCORE,
            render: image,
        });
    };
    // The landmarks of the face and of its mirror image, averaged: the
    // face mesh leans to one side by a pixel or two (measured on the people
    // evaluation's dev half and the first subject: the rig with found
    // anchors gains 0.5 point, a turned head 0.9; docs/rig-accuracy*.md).
    // A mirror image whose landmarks disagree by more than a tenth of the
    // eye distance on average found something else: the render's own alone.
    // Tried and dropped: averaging more renders of the face (at 0.92× and
    // 1.08× its size, and shifted by 3 %, each with its mirror image): the
    // people's dev medians moved by 0.1–0.2 point for two to three times the
    // models' time (what is left is the face mesh's bias, not its noise).
    // Also dropped: the lower jaw's landmarks (4–12) moved down their
    // vertical lines onto the contour the render shows (the face's edge
    // against the background, or a fall in depth of a tenth of the eyes'
    // distance, in front of the neck). Against the templates the jaw's error
    // fell (MediaPipe's canonical face 8.5 → 4.1 %, MakeHuman 7.0 → 5.9 %,
    // ICT 8.8 → 8.6 %; moved along the line from the mouth instead: worse),
    // but the rig with found anchors lost (people's dev half 17.5 → 19.0 %,
    // registered 11.2 → 12.1 %): the placement rule bounds the face contour
    // by the jaw line, and the detector's own line serves it better.
    let mut ibug68_px = landmarks.ibug68();
    let started = Instant::now();
    if let Some(mirrored) = mirrored_ibug68(finder, &image)? {
        let eyes = (ibug68_px[36] - ibug68_px[45]).length();
        let apart = ibug68_px
            .iter()
            .zip(&mirrored)
            .map(|(p, q)| (*p - *q).length())
            .sum::<f64>()
            / ibug68::COUNT as f64;
        if apart <= MIRROR_AGREEMENT * eyes {
            for (p, q) in ibug68_px.iter_mut().zip(mirrored) {
                *p = (*p + q) * 0.5;
            }
        }
    }
    timings.models_ms += started.elapsed().as_secs_f64() * 1e3;
    let ibug68_model = ibug68_px.map(|p| {
        frame
            .model_from_pixel_point(p.as_vec2())
            .unwrap_or(Vec2::ZERO)
            .as_dvec2()
    });
    Ok(MeshFace {
        frame,
        render: image,
        landmarks,
        ibug68_model,
        timings,
    })
}

/// Largest mean distance, as a share of the outer eyes' distance, between
/// the landmarks of a render and those of its mirror image for the two to
/// be averaged.
const MIRROR_AGREEMENT: f64 = 0.1;

/// The 68 landmarks found on `image` mirrored left to right, taken back
/// into `image`'s pixels and to their own names (each point is its mirror
/// partner's on the mirrored face); `None` where no face is found there.
fn mirrored_ibug68(
    finder: &FaceFinder,
    image: &RgbImage,
) -> Result<Option<[DVec2; ibug68::COUNT]>, DetectError> {
    let [w, h] = image.size_px.map(|n| n as usize);
    let mut pixels = image.pixels.clone();
    for row in pixels.chunks_exact_mut(w.max(1)).take(h) {
        row.reverse();
    }
    let mirrored = RgbImage {
        size_px: image.size_px,
        pixels,
    };
    let Some(found) = finder.find(&mirrored)? else {
        return Ok(None);
    };
    let points = found.ibug68();
    Ok(Some(std::array::from_fn(|k| {
        let p = points[ibug68::MIRROR[k]];
        DVec2::new(w as f64 - p.x, p.y)
    })))
}
