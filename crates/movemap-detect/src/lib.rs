//! # movemap-detect
//!
//! Faces found on images, in-process and offline: MediaPipe's BlazeFace
//! short-range detector, then its 468-point face-landmark model on a crop
//! aligned by the detector's keypoints and once more by its own first
//! landmarks. The two models (Apache-2.0, ONNX ports, 3 MB) are compiled
//! into the binary and run on the CPU by `rten`; nothing is read from disk
//! or the network. Images are [`RgbImage`]s in movemap's pixel space
//! (origin top-left, y down, pixel centres at +0.5).
//!
//! The 68 iBUG landmarks follow from the 468 points by
//! [`movemap_core::align::ibug68::from_mediapipe468`]: the table
//! [`movemap_core::align::ibug68::FROM_MEDIAPIPE468`], the jaw, the nose's
//! bridge and base and the lips evenly along MediaPipe's contours in the
//! image.
#![warn(missing_docs)]

pub mod anchors;
mod blazeface;
mod face_mesh;
mod mesh;
pub mod orient;
mod resample;
mod similarity2d;

use std::sync::OnceLock;

use glam::{DVec2, DVec3};
use movemap_core::align::ibug68;
use movemap_core::render::RgbImage;
use rten::Model;
use rten_tensor::prelude::*;
use rten_tensor::{NdTensor, Tensor};

pub use blazeface::Detection;
pub use mesh::{find_on_mesh, find_on_mesh_at, MeshFace, MeshFaceError, Timings};
pub use orient::{find_oriented, HeadFrame, OrientedFace};

/// The face-detector model (BlazeFace short range, ONNX).
const DETECTOR_ONNX: &[u8] =
    include_bytes!("../../../assets/mediapipe/models/face_detection_short_range.onnx");
/// The face-landmark model (Face Mesh, 468 points, ONNX).
const FACE_MESH_ONNX: &[u8] = include_bytes!("../../../assets/mediapipe/models/face_landmark.onnx");

/// Lowest detector score a face is kept at.
pub const MIN_DETECTION_SCORE: f32 = 0.5;

/// Lowest face-landmark score (the model's own belief that the crop shows a
/// face) landmarks are kept at.
pub const MIN_LANDMARK_SCORE: f32 = 0.5;

/// Errors of [`FaceFinder`].
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// A model would not load (a broken build: they are compiled in).
    #[error("the {model} model does not load: {message}")]
    Load {
        /// Which model.
        model: &'static str,
        /// The runtime's message.
        message: String,
    },
    /// A model failed to run.
    #[error("the {model} model failed: {message}")]
    Run {
        /// Which model.
        model: &'static str,
        /// The runtime's message.
        message: String,
    },
    /// The image has no pixels.
    #[error("the image is empty ({0}×{1} px)")]
    EmptyImage(u32, u32),
}

/// A face's landmarks on an image.
#[derive(Clone, Debug, PartialEq)]
pub struct FaceLandmarks {
    /// The detection the landmarks started from.
    pub detection: Detection,
    /// The face-landmark model's score, 0–1.
    pub landmark_score: f32,
    /// MediaPipe's 468 points: x, y in image pixels; z toward the viewer, in
    /// the same pixels, relative to the face's centre.
    pub points_px: Vec<DVec3>,
}

impl FaceLandmarks {
    /// The 68 iBUG landmarks, image pixels ([`ibug68::from_mediapipe468`]:
    /// the jaw, nose and lips evenly along MediaPipe's contours).
    pub fn ibug68(&self) -> [DVec2; ibug68::COUNT] {
        let points: Vec<DVec2> = self.points_px.iter().map(|p| p.truncate()).collect();
        ibug68::from_mediapipe468(&points).unwrap_or_else(|| self.table68())
    }

    /// The 68 iBUG landmarks by [`ibug68::FROM_MEDIAPIPE468`] alone, image
    /// pixels: MediaPipe's own vertices, which a head's turn is found from
    /// ([`orient`]: its mirror pairs and lean were measured on them; the
    /// nostrils spaced evenly moved the turns found by up to 0.8°, the
    /// turned first subject's rig 5.4 → 5.7 %).
    pub fn table68(&self) -> [DVec2; ibug68::COUNT] {
        ibug68::FROM_MEDIAPIPE468.map(|v| {
            self.points_px
                .get(v as usize)
                .map_or(DVec2::ZERO, |p| p.truncate())
        })
    }
}

/// The two models, loaded once.
pub struct FaceFinder {
    detector: Model,
    face_mesh: Model,
}

/// Runs a model with one input of `shape` and returns its first two outputs.
fn run_two(
    model: &Model,
    name: &'static str,
    input: Vec<f32>,
    shape: [usize; 4],
) -> Result<[Tensor<f32>; 2], DetectError> {
    let fail = |message: String| DetectError::Run {
        model: name,
        message,
    };
    let tensor = NdTensor::from_data(shape, input);
    let input_id = *model
        .input_ids()
        .first()
        .ok_or_else(|| fail("no input".into()))?;
    let outputs = model.output_ids();
    if outputs.len() < 2 {
        return Err(fail(format!("{} outputs, expected 2", outputs.len())));
    }
    let mut values = model
        .run(vec![(input_id, tensor.into())], &outputs[..2], None)
        .map_err(|e| fail(e.to_string()))?
        .into_iter();
    let mut next = || -> Result<Tensor<f32>, DetectError> {
        values
            .next()
            .ok_or_else(|| fail("missing output".into()))?
            .try_into()
            .map_err(|e: rten::TryFromValueError| fail(e.to_string()))
    };
    Ok([next()?, next()?])
}

impl FaceFinder {
    /// Loads the compiled-in models.
    pub fn new() -> Result<Self, DetectError> {
        let load = |model: &'static str, bytes: &'static [u8]| {
            Model::load_static_slice(bytes).map_err(|e| DetectError::Load {
                model,
                message: e.to_string(),
            })
        };
        Ok(FaceFinder {
            detector: load("face detector", DETECTOR_ONNX)?,
            face_mesh: load("face landmark", FACE_MESH_ONNX)?,
        })
    }

    /// A process-wide instance (the models load in ~50 ms; keep one).
    pub fn shared() -> Result<&'static FaceFinder, &'static DetectError> {
        static SHARED: OnceLock<Result<FaceFinder, DetectError>> = OnceLock::new();
        SHARED.get_or_init(FaceFinder::new).as_ref()
    }

    /// The faces on `image` scoring at least `min_score`, best first.
    pub fn detect(&self, image: &RgbImage, min_score: f32) -> Result<Vec<Detection>, DetectError> {
        Ok(self.detect_with_best_score(image, min_score)?.1)
    }

    /// [`FaceFinder::detect`], with the best score of any anchor (what a
    /// refusal reports when nothing reaches `min_score`).
    pub fn detect_with_best_score(
        &self,
        image: &RgbImage,
        min_score: f32,
    ) -> Result<(f32, Vec<Detection>), DetectError> {
        let [w, h] = image.size_px;
        if w == 0 || h == 0 || image.pixels.len() != (w as usize) * (h as usize) {
            return Err(DetectError::EmptyImage(w, h));
        }
        let side = blazeface::SIDE;
        let (input, scale) = resample::fit_square(image, side);
        let [scores, regression] =
            run_two(&self.detector, "face detector", input, [1, 3, side, side])?;
        let scores = scores.to_vec();
        let best = scores
            .iter()
            .copied()
            .filter(|s| s.is_finite())
            .fold(0.0f32, f32::max);
        Ok((
            best,
            blazeface::decode(&scores, &regression.to_vec(), min_score, scale),
        ))
    }

    /// The 468 landmarks of the face whose right eye, left eye, nose tip and
    /// mouth centre are `alignment` (image pixels), and the model's score.
    fn landmarks_at(
        &self,
        image: &RgbImage,
        alignment: &[DVec2; 4],
    ) -> Result<Option<(f32, Vec<DVec3>)>, DetectError> {
        let Some(crop_from_image) = face_mesh::crop_from_image(alignment) else {
            return Ok(None);
        };
        let Some(image_from_crop) = crop_from_image.inverse() else {
            return Ok(None);
        };
        let side = face_mesh::SIDE;
        let input = resample::crop(image, &crop_from_image, side);
        let [score, points] = run_two(&self.face_mesh, "face landmark", input, [1, 3, side, side])?;
        let score = score.to_vec().first().copied().unwrap_or(0.0);
        let points = points.to_vec();
        if points.len() != 468 * 3 {
            return Err(DetectError::Run {
                model: "face landmark",
                message: format!("{} point values, expected 468×3", points.len()),
            });
        }
        let scale = crop_from_image.scale();
        let points: Vec<DVec3> = points
            .chunks_exact(3)
            .map(|p| {
                let xy = image_from_crop.apply(DVec2::new(p[0] as f64, p[1] as f64));
                // MediaPipe's z grows away from the viewer.
                DVec3::new(xy.x, xy.y, -(p[2] as f64) / scale)
            })
            .collect();
        if !points.iter().all(|p| p.is_finite()) {
            return Ok(None);
        }
        Ok(Some((score, points)))
    }

    /// The best face on `image` and its landmarks: `None` when no face
    /// scores [`MIN_DETECTION_SCORE`] or its landmarks score below
    /// [`MIN_LANDMARK_SCORE`]. The landmarks are found twice: on the crop the
    /// detector's keypoints give, then on the crop their own eyes, nose and
    /// mouth give (as MediaPipe tracks a face from frame to frame).
    pub fn find(&self, image: &RgbImage) -> Result<Option<FaceLandmarks>, DetectError> {
        let Some(detection) = self.detect(image, MIN_DETECTION_SCORE)?.first().copied() else {
            return Ok(None);
        };
        let first = [0, 1, 2, 3].map(|k| detection.keypoints_px[k]);
        let Some((_, points)) = self.landmarks_at(image, &first)? else {
            return Ok(None);
        };
        let xy: Vec<DVec2> = points.iter().map(|p| p.truncate()).collect();
        let again = face_mesh::alignment_points(&xy);
        let Some((landmark_score, points_px)) = self.landmarks_at(image, &again)? else {
            return Ok(None);
        };
        if landmark_score.is_nan() || landmark_score < MIN_LANDMARK_SCORE {
            return Ok(None);
        }
        Ok(Some(FaceLandmarks {
            detection,
            landmark_score,
            points_px,
        }))
    }
}
