//! Anchors without clicks: the face found on a mesh's frontal render or on
//! a photo (`movemap-detect`), then the placement rule. Used by
//! `movemap anchors detect` and by `rig` when no target anchors are given.

use std::path::Path;

use anyhow::{anyhow, Result};
use glam::DVec2;
use movemap_core::align::anchors::{AnchorSet, AnchorSpace};
use movemap_core::align::ibug68;
use movemap_core::render::RgbImage;
use movemap_core::Mesh;
use movemap_detect::{FaceFinder, FaceLandmarks, MeshFaceError};

/// Above this asymmetry of the landmarks (RMS distance between each and its
/// mirrored partner about the face's centre line, % of the outer-eye
/// distance), the face is probably turned from the camera.
pub const ASYMMETRY_WARNING_PERCENT: f64 = 8.0;

/// What was found.
pub struct Detected {
    /// The standard anchors (model space for a mesh, image space for a photo).
    pub set: AnchorSet,
    /// The head's frame the model-space anchors are in, when the head was
    /// turned from facing +z.
    pub head: Option<movemap_io::anchors_json::HeadFromModel>,
    /// The picture the landmarks were found on, for `--draw`, and the frame
    /// it was rendered in (none for a photo).
    pub picture: RgbImage,
    /// Model → pixels of `picture` (None: the anchors are in its pixels).
    pub frame: Option<movemap_core::MapFrame>,
    /// The 68 landmarks in the anchors' space.
    pub landmarks: [DVec2; ibug68::COUNT],
    /// One line for the user: scores, counts, asymmetry.
    pub summary: String,
    /// Asymmetry, % of the outer-eye distance.
    pub asymmetry_percent: f64,
}

/// RMS distance between each landmark and its partner mirrored about the
/// vertical line through the pairs' mean midpoint, % of the outer-eye distance.
pub fn asymmetry_percent(lm: &[DVec2; ibug68::COUNT]) -> f64 {
    let axis = (0..ibug68::COUNT)
        .map(|k| (lm[k].x + lm[ibug68::MIRROR[k]].x) * 0.5)
        .sum::<f64>()
        / ibug68::COUNT as f64;
    let sum: f64 = (0..ibug68::COUNT)
        .map(|k| {
            let m = lm[ibug68::MIRROR[k]];
            (lm[k] - DVec2::new(2.0 * axis - m.x, m.y)).length_squared()
        })
        .sum();
    100.0 * (sum / ibug68::COUNT as f64).sqrt()
        / ibug68::outer_eye_distance(lm).max(f64::MIN_POSITIVE)
}

fn finder() -> Result<&'static FaceFinder> {
    FaceFinder::shared().map_err(|e| anyhow!("{e}"))
}

const BY_HAND: &str = "place anchors by hand (the GUI's Align view, or `movemap anchors place` with a 68-landmark template of the mesh's topology) and pass --target-anchors";

/// The anchors of `mesh` (read from `path`), facing +z with y up. When no
/// face is found, the render looked at is written to `draw` if given (else
/// the error says how to see it).
pub fn on_mesh(mesh: &Mesh, path: &Path, draw: Option<&Path>) -> Result<Detected> {
    use movemap_detect::anchors::OrientedPlacementError;
    let (oriented, points) = match movemap_detect::anchors::place_on_mesh_oriented(
        finder()?,
        mesh,
        512,
    ) {
        Ok(found) => found,
        Err(OrientedPlacementError::Find(MeshFaceError::NotFound {
            best_score,
            min,
            render,
        })) => {
            let kept = match draw {
                Some(draw) if !render.pixels.is_empty() => {
                    super::save_rgb(draw, &render)?;
                    format!(" (the front: {})", draw.display())
                }
                _ => format!(
                    " (to see the front: movemap anchors detect --mesh {} -o anchors.json --draw render.png)",
                    path.display()
                ),
            };
            return Err(anyhow!(
                "{}: no face found on its renders, from the front nor from the 24 axis-aligned views{kept}: best detector score {best_score:.2}, {min:.2} needed. The mesh must be a face or a head; or {BY_HAND}",
                path.display()
            ));
        }
        Err(OrientedPlacementError::Find(e)) => return Err(anyhow!("{}: {e}", path.display())),
        Err(OrientedPlacementError::Place(e)) => {
            return Err(anyhow!(
                "{}: the face found on its render does not make anchors: {e}; {BY_HAND}",
                path.display()
            ))
        }
    };
    let face = oriented.face;
    let head = oriented.frame;
    let lm = face.ibug68_model;
    let asymmetry = asymmetry_percent(&lm);
    let t = face.timings;
    let turn = if head == movemap_detect::HeadFrame::IDENTITY {
        String::from("facing +z")
    } else {
        let [yaw, pitch, roll] = head.yaw_pitch_roll_deg();
        format!(
            "the head turned yaw {yaw:.1}°, pitch {pitch:.1}°, roll {roll:.1}° from facing +z (found after {} other views), anchors in its frame",
            oriented.views_searched
        )
    };
    let summary = format!(
        "found a face on {}'s render, {turn} (detector {:.2}, landmarks {:.2}, asymmetry {:.1} % of the eye distance): {} anchors; last search {} renders {:.0} ms, models {:.0} ms",
        path.display(),
        face.landmarks.detection.score,
        face.landmarks.landmark_score,
        asymmetry,
        points.len(),
        t.renders,
        t.render_ms,
        t.models_ms
    );
    let head = (head != movemap_detect::HeadFrame::IDENTITY)
        .then(|| movemap_io::anchors_json::HeadFromModel::new(head.rotation, head.centre));
    Ok(Detected {
        set: AnchorSet {
            space: AnchorSpace::Model,
            unit: mesh.unit(),
            points,
        },
        head,
        picture: face.render,
        frame: Some(face.frame),
        landmarks: lm,
        summary,
        asymmetry_percent: asymmetry,
    })
}

/// The anchors of a frontal photo (image space).
pub fn on_photo(image: &RgbImage, path: &Path) -> Result<Detected> {
    let finder = finder()?;
    let Some(face): Option<FaceLandmarks> = finder.find(image)? else {
        let best = finder.detect_with_best_score(image, 1.0)?.0;
        return Err(anyhow!(
            "{}: no face found (best detector score {best:.2}, {:.2} needed): the photo must show a face from the front; or {BY_HAND}",
            path.display(),
            movemap_detect::MIN_DETECTION_SCORE
        ));
    };
    let points = movemap_detect::anchors::place_on_photo(&face).map_err(|e| {
        anyhow!(
            "{}: the face found does not make anchors: {e}; {BY_HAND}",
            path.display()
        )
    })?;
    let lm = face.ibug68();
    let asymmetry = asymmetry_percent(&lm);
    let summary = format!(
        "found a face on {} (detector {:.2}, landmarks {:.2}, asymmetry {:.1} % of the eye distance): {} anchors",
        path.display(),
        face.detection.score,
        face.landmark_score,
        asymmetry,
        points.len()
    );
    Ok(Detected {
        set: AnchorSet {
            space: AnchorSpace::Image {
                size_px: image.size_px,
            },
            unit: movemap_core::LengthUnit::Unknown,
            points,
        },
        head: None,
        picture: image.clone(),
        frame: None,
        landmarks: lm,
        summary,
        asymmetry_percent: asymmetry,
    })
}

impl Detected {
    /// Writes the anchors (with their head frame) atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        movemap_io::anchors_json::write_anchors_in_head(path, &self.set, self.head.as_ref())?;
        Ok(())
    }

    /// Prints the summary, and a warning when the face looks turned.
    pub fn report(&self) {
        eprintln!("{}", self.summary);
        if self.asymmetry_percent > ASYMMETRY_WARNING_PERCENT {
            eprintln!(
                "warning: the landmarks are {:.1} % asymmetric (above {ASYMMETRY_WARNING_PERCENT} %): the head may not face the camera (+z), and the rig may be poor; check the drawing (--draw)",
                self.asymmetry_percent
            );
        }
    }

    /// The picture with the anchors (red: extremes, green: contour points)
    /// and the 68 landmarks (blue) drawn on it.
    pub fn drawing(&self) -> RgbImage {
        let mut image = self.picture.clone();
        let to_px = |p: DVec2| match &self.frame {
            Some(frame) => frame.pixel_from_model_point(p.as_vec2()).as_dvec2(),
            None => p,
        };
        for p in &self.landmarks {
            super::anchors::draw_dot(&mut image, to_px(*p), [60, 140, 255]);
        }
        for (name, p) in &self.set.points {
            let extreme = [".00", ".01", ".02", ".03"]
                .iter()
                .any(|s| name.ends_with(s));
            let colour = if extreme {
                [255, 60, 60]
            } else {
                [40, 220, 40]
            };
            super::anchors::draw_dot(&mut image, to_px(*p), colour);
        }
        image
    }
}
