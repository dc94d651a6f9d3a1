//! MediaPipe's BlazeFace short-range face detector: 128×128 input, 896
//! anchors, each with a score, a box and 6 keypoints.

use glam::DVec2;

/// Input side of the detector, pixels.
pub(crate) const SIDE: usize = 128;

/// A face found by the detector, in the pixels of the image it ran on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Detection {
    /// The detector's confidence, 0–1.
    pub score: f32,
    /// The face box's corners (top-left, bottom-right), pixels.
    pub box_px: [DVec2; 2],
    /// The subject's right eye, left eye, nose tip, mouth centre, right ear
    /// tragion and left ear tragion, pixels.
    pub keypoints_px: [DVec2; 6],
}

impl Detection {
    fn iou(&self, other: &Detection) -> f64 {
        let lo = self.box_px[0].max(other.box_px[0]);
        let hi = self.box_px[1].min(other.box_px[1]);
        let inter = (hi - lo).max(DVec2::ZERO);
        let area = |b: &[DVec2; 2]| ((b[1] - b[0]).max(DVec2::ZERO)).element_product();
        let inter = inter.element_product();
        let union = area(&self.box_px) + area(&other.box_px) - inter;
        if union > 0.0 {
            inter / union
        } else {
            0.0
        }
    }
}

/// Anchor centres in 0–1 input coordinates, in the model's output order:
/// stride 8 (16×16 cells, 2 anchors each), then stride 16 (8×8 cells, 6
/// anchors each); rows from the top, cells left to right.
fn anchors() -> Vec<DVec2> {
    let mut out = Vec::with_capacity(896);
    for (stride, per_cell) in [(8usize, 2usize), (16, 6)] {
        let n = SIDE / stride;
        for y in 0..n {
            for x in 0..n {
                let c = DVec2::new((x as f64 + 0.5) / n as f64, (y as f64 + 0.5) / n as f64);
                out.extend(std::iter::repeat_n(c, per_cell));
            }
        }
    }
    out
}

/// Decodes the detector's outputs (`scores`: 896, `regression`: 896×16,
/// input pixels) into the faces scoring at least `threshold`, merged by
/// MediaPipe's weighted non-maximum suppression (boxes overlapping by more
/// than 0.3 are averaged by score), best first, in image pixels (`scale`:
/// input pixels per image pixel).
pub(crate) fn decode(
    scores: &[f32],
    regression: &[f32],
    threshold: f32,
    scale: f64,
) -> Vec<Detection> {
    let side = SIDE as f64;
    let mut candidates: Vec<Detection> = anchors()
        .iter()
        .enumerate()
        .filter(|&(i, _)| scores.get(i).is_some_and(|s| *s >= threshold))
        .filter_map(|(i, anchor)| {
            let r = regression.get(i * 16..i * 16 + 16)?;
            let at = |k: usize| DVec2::new(r[2 * k] as f64, r[2 * k + 1] as f64) / side;
            let centre = at(0) + *anchor;
            let size = at(1);
            let mut keypoints = [DVec2::ZERO; 6];
            for (k, p) in keypoints.iter_mut().enumerate() {
                *p = (at(k + 2) + *anchor) * side / scale;
            }
            let d = Detection {
                score: scores[i],
                box_px: [
                    (centre - size * 0.5) * side / scale,
                    (centre + size * 0.5) * side / scale,
                ],
                keypoints_px: keypoints,
            };
            (d.box_px
                .iter()
                .chain(&d.keypoints_px)
                .all(|p| p.is_finite()))
            .then_some(d)
        })
        .collect();
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out = Vec::new();
    while let Some(best) = candidates.first().copied() {
        let (group, rest): (Vec<Detection>, Vec<Detection>) =
            candidates.into_iter().partition(|d| best.iou(d) > 0.3);
        candidates = rest;
        let total: f64 = group.iter().map(|d| d.score as f64).sum();
        let mut merged = best;
        merged.box_px = [DVec2::ZERO; 2];
        merged.keypoints_px = [DVec2::ZERO; 6];
        for d in &group {
            let w = d.score as f64 / total;
            for k in 0..2 {
                merged.box_px[k] += d.box_px[k] * w;
            }
            for k in 0..6 {
                merged.keypoints_px[k] += d.keypoints_px[k] * w;
            }
        }
        out.push(merged);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchors_follow_the_model_layout() {
        let a = anchors();
        assert_eq!(a.len(), 896);
        assert_eq!(a[0], DVec2::new(1.0 / 32.0, 1.0 / 32.0));
        assert_eq!(a[2], DVec2::new(3.0 / 32.0, 1.0 / 32.0));
        assert_eq!(a[32], DVec2::new(1.0 / 32.0, 3.0 / 32.0));
        assert_eq!(a[512], DVec2::new(1.0 / 16.0, 1.0 / 16.0));
        assert_eq!(a[895], DVec2::new(15.0 / 16.0, 15.0 / 16.0));
    }

    #[test]
    fn decode_places_offsets_at_their_anchor_and_merges_overlaps() {
        let mut scores = vec![0.0f32; 896];
        let mut regression = vec![0.0f32; 896 * 16];
        // Two overlapping boxes on neighbouring anchors of cell (4, 4),
        // stride 16: anchor centre (4.5/8, 4.5/8) = (72, 72) input pixels.
        for (i, score, dx) in [
            (512 + (4 * 8 + 4) * 6, 0.9f32, 0.0f32),
            (512 + (4 * 8 + 4) * 6 + 1, 0.6, 6.0),
        ] {
            scores[i] = score;
            regression[i * 16] = dx;
            regression[i * 16 + 2] = 40.0;
            regression[i * 16 + 3] = 40.0;
            regression[i * 16 + 4] = -10.0; // right eye
        }
        let faces = decode(&scores, &regression, 0.5, 0.25);
        assert_eq!(faces.len(), 1);
        let f = faces[0];
        assert_eq!(f.score, 0.9);
        // Centre x: 72 + (0.9·0 + 0.6·6)/1.5 = 74.4 input px, ×4 image px.
        let centre = (f.box_px[0] + f.box_px[1]) * 0.5;
        assert!(
            (centre - DVec2::new(297.6, 288.0)).length() < 1e-5,
            "{centre}"
        );
        assert!((f.box_px[1] - f.box_px[0] - DVec2::splat(160.0)).length() < 1e-9);
        assert!((f.keypoints_px[0] - DVec2::new(248.0, 288.0)).length() < 1e-9);
        assert!(decode(&scores, &regression, 0.95, 1.0).is_empty());
    }
}
