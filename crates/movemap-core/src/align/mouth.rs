//! The mouth line: where the upper and lower lips meet, found in a frontal
//! depth image between the lip anchors (issue 7). The 110 anchors of the
//! paper follow the outer lip contour only; between the lips, where the
//! movement of the upper and the lower lip part, a warp fitted on them alone
//! slides by a millimetre or more. Points on the mouth line of both faces,
//! at the same fractions of the way from one corner to the other, pin it.
//!
//! Along each cross-section of the lips (perpendicular to the line between
//! the corners), the mouth line is the deepest point of the frontal surface
//! between the middle of the upper and of the lower lip (the crease where
//! the lips touch), or the middle of the gap where the mouth is open (no
//! surface, or the inside of the mouth far behind the lips).

use std::collections::BTreeMap;

use glam::DVec2;

use crate::align::anchors::AnchorPairs;
use crate::maps::{sample_bilinear, ScanDepth};
use crate::{MapFrame, MovementMaps};

/// How many mouth-line points [`mouth_line`] gives by default.
pub const MOUTH_LINE_POINTS: usize = 5;

/// Names of the mouth-line points added to an anchor set.
pub fn mouth_line_name(k: usize) -> String {
    format!("mouth_line.{k:02}")
}

/// The lips' outer contour from anchors named `lips.NN` (pixel space): the
/// corners (`lips.00` the subject's left, `lips.02` the right) and every
/// lips anchor in order around the centre. `None` without both corners and
/// at least 6 points.
pub fn lip_contour(anchors: &BTreeMap<String, DVec2>) -> Option<([DVec2; 2], Vec<DVec2>)> {
    let corners = [*anchors.get("lips.00")?, *anchors.get("lips.02")?];
    let mut contour: Vec<DVec2> = anchors
        .iter()
        .filter(|(n, _)| n.starts_with("lips."))
        .map(|(_, p)| *p)
        .collect();
    if contour.len() < 6 {
        return None;
    }
    let centre = contour.iter().copied().sum::<DVec2>() / contour.len() as f64;
    contour.sort_by(|a, b| {
        let (ta, tb) = ((*a - centre).to_angle(), (*b - centre).to_angle());
        ta.total_cmp(&tb)
    });
    Some((corners, contour))
}

/// Where the line `origin + s·direction` crosses the closed polygon: the
/// largest negative and the smallest positive `s` (the crossings nearest
/// `origin` on either side), or, where `origin` lies outside the polygon
/// (every crossing on one side: a lower lip whose contour the landmarks
/// put above the line between the corners), the first and the last
/// crossing.
fn ray_span(polygon: &[DVec2], origin: DVec2, direction: DVec2) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut first, mut last) = (f64::INFINITY, f64::NEG_INFINITY);
    let n = polygon.len();
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        let e = b - a;
        let denom = direction.perp_dot(e);
        if denom.abs() < 1e-12 {
            continue;
        }
        let w = a - origin;
        let s = w.perp_dot(e) / denom;
        let u = w.perp_dot(direction) / denom;
        if (0.0..=1.0).contains(&u) {
            (first, last) = (first.min(s), last.max(s));
            if s >= 0.0 {
                hi = hi.min(s);
            } else {
                lo = lo.max(s);
            }
        }
    }
    if lo.is_finite() && hi.is_finite() {
        Some((lo, hi))
    } else {
        (last - first > 1e-9).then_some((first, last))
    }
}

/// `count` points of the mouth line in a frontal depth image, at fractions
/// (k + 1) / (count + 1) of the way from the left lip corner to the right.
/// `depth(p)` is the frontal surface's depth (model z, larger toward the
/// viewer) at pixel point `p`, `None` where there is no surface;
/// `gap_depth` is how far (model units) behind the lips' front a surface
/// counts as the inside of an open mouth. `None` when the contour is
/// degenerate or a cross-section finds no surface at all.
pub fn mouth_line(
    corners: [DVec2; 2],
    contour: &[DVec2],
    count: usize,
    gap_depth: f32,
    depth: impl Fn(DVec2) -> Option<f32>,
) -> Option<Vec<DVec2>> {
    let across = corners[1] - corners[0];
    if across.length() < 1e-9 {
        return None;
    }
    // Image y grows downward; `down` points from the upper lip to the lower.
    let mut down = across.perp().normalize();
    if down.y < 0.0 {
        down = -down;
    }
    (0..count)
        .map(|k| {
            let t = (k + 1) as f64 / (count + 1) as f64;
            let base = corners[0] + across * t;
            let (up, low) = ray_span(contour, base, down)?;
            let steps = (((low - up) * 4.0).ceil() as usize).max(4);
            let samples: Vec<(f64, Option<f32>)> = (0..=steps)
                .map(|i| {
                    let s = up + (low - up) * i as f64 / steps as f64;
                    (s, depth(base + down * s))
                })
                .collect();
            // Each lip's front: the nearest surface above the corners' line
            // and below it. The inside of an open mouth lies well behind
            // both; a lip set back behind the other (MediaPipe's canonical
            // face: the lower lip 4 mm behind the upper, with a sheet of
            // triangles between them) is still a lip.
            let front_of = |upper: bool| {
                samples
                    .iter()
                    .filter(|(s, _)| (*s < 0.0) == upper)
                    .filter_map(|(_, d)| *d)
                    .fold(f32::NEG_INFINITY, f32::max)
            };
            let fronts = [front_of(true), front_of(false)];
            let front = fronts
                .into_iter()
                .filter(|f| f.is_finite())
                .fold(f32::INFINITY, f32::min);
            if !front.is_finite() {
                return None;
            }
            // An open mouth: the middle of the longest run of samples with no
            // lip in front, lips on both sides of it.
            let is_gap = |d: Option<f32>| d.is_none_or(|d| d < front - gap_depth);
            let mut gap: &[(f64, Option<f32>)] = &[];
            let mut start = 0;
            for i in 0..samples.len() {
                if !is_gap(samples[i].1) {
                    if start > 0 && i - start > gap.len() {
                        gap = &samples[start..i];
                    }
                    start = i + 1;
                }
            }
            let gap: Vec<f64> = gap.iter().map(|(s, _)| *s).collect();
            // Closed lips: the deepest point between the middles of the two
            // lips (away from the contour, where the lips fall back toward
            // the skin around them).
            let s = if gap.len() >= 2 {
                (gap[0] + gap[gap.len() - 1]) * 0.5
            } else {
                samples
                    .iter()
                    .filter(|(s, _)| (up * 0.5..=low * 0.5).contains(s))
                    .filter_map(|(s, d)| d.map(|d| (*s, d)))
                    .min_by(|a, b| a.1.total_cmp(&b.1))?
                    .0
            };
            Some(base + down * s)
        })
        .collect()
}

/// Depth behind the lips' front, in pixels' worth of a frame's scale, from
/// which a surface counts as the inside of an open mouth.
const GAP_DEPTH_PX: f64 = 8.0;

/// `pairs` (reference and target pixels) with [`MOUTH_LINE_POINTS`] points
/// of the mouth line added to each side, named [`mouth_line_name`]: on the
/// reference from its maps' depth, on the target from its own frontal depth
/// image `target_depth` (in `target_frame`). The pairs come back
/// unchanged when either side has no `lips.00`/`lips.02` corners or no mouth
/// line is found.
pub fn with_mouth_line(
    pairs: &AnchorPairs,
    maps: &MovementMaps,
    target_frame: &MapFrame,
    target_depth: &ScanDepth,
) -> AnchorPairs {
    let side = |points: &[DVec2]| -> BTreeMap<String, DVec2> {
        pairs
            .names
            .iter()
            .cloned()
            .zip(points.iter().copied())
            .collect()
    };
    let reference_line = lip_contour(&side(&pairs.reference)).and_then(|(corners, contour)| {
        let gap = (GAP_DEPTH_PX / maps.frame.px_per_unit()) as f32;
        mouth_line(corners, &contour, MOUTH_LINE_POINTS, gap, |p| {
            sample_bilinear(maps.frame.size_px, &maps.covered, &maps.depth, p.as_vec2())
        })
    });
    let target_line = lip_contour(&side(&pairs.target)).and_then(|(corners, contour)| {
        let gap = (GAP_DEPTH_PX / target_frame.px_per_unit()) as f32;
        mouth_line(corners, &contour, MOUTH_LINE_POINTS, gap, |p| {
            target_depth.sample(p.as_vec2())
        })
    });
    let mut out = pairs.clone();
    if let (Some(r), Some(t)) = (reference_line, target_line) {
        for (k, (r, t)) in r.into_iter().zip(t).enumerate() {
            let name = mouth_line_name(k);
            if out.names.contains(&name) {
                continue;
            }
            out.names.push(name);
            out.reference.push(r);
            out.target.push(t);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lip anchors as the rule names them: extremes P1–P4 (left corner,
    /// bottom, right corner, top), then 12 more on the contour, on an
    /// ellipse about (100, 100) with its corners at x = 60 and 140.
    fn lips(top: f64, bottom: f64) -> BTreeMap<String, DVec2> {
        let at = |a: f64| {
            let y = if a.sin() < 0.0 { top } else { bottom };
            DVec2::new(100.0 - 40.0 * a.cos(), 100.0 + y * a.sin())
        };
        let quarter = std::f64::consts::FRAC_PI_2;
        let extremes = [0.0, quarter, 2.0 * quarter, 3.0 * quarter];
        let mut out: BTreeMap<String, DVec2> = extremes
            .iter()
            .enumerate()
            .map(|(k, a)| (format!("lips.{k:02}"), at(*a)))
            .collect();
        for k in 0..12 {
            let a = (k / 3) as f64 * quarter + (k % 3 + 1) as f64 * quarter / 4.0;
            out.insert(format!("lips.{:02}", k + 4), at(a));
        }
        out
    }

    #[test]
    fn finds_the_crease_of_closed_lips_and_the_middle_of_an_open_mouth() {
        let anchors = lips(12.0, 16.0);
        let (corners, contour) = lip_contour(&anchors).expect("contour");
        assert_eq!(corners, [DVec2::new(60.0, 100.0), DVec2::new(140.0, 100.0)]);
        // Closed: the lips meet in a crease at y = 102, 0.3 deep.
        let closed = |p: DVec2| Some(-0.3 * (-((p.y - 102.0) as f32).powi(2) / 2.0).exp());
        let line = mouth_line(corners, &contour, 5, 0.5, closed).expect("line");
        assert_eq!(line.len(), 5);
        for (k, p) in line.iter().enumerate() {
            assert!((p.x - (60.0 + 80.0 * (k + 1) as f64 / 6.0)).abs() < 1e-9);
            assert!((p.y - 102.0).abs() < 0.3, "{p}");
        }
        // Open between y = 97 and 107: nothing there.
        let open = |p: DVec2| (!(97.0..107.0).contains(&p.y)).then_some(0.0f32);
        let line = mouth_line(corners, &contour, 5, 0.5, open).expect("line");
        for p in &line {
            assert!((p.y - 102.0).abs() < 0.3, "{p}");
        }
        // A lower lip set back 0.55 behind the upper, a sheet from the
        // crease at y = 97 down to it (MediaPipe's canonical face): the
        // crease, not the middle of everything behind the upper lip.
        let set_back = |p: DVec2| {
            let y = p.y as f32;
            Some(if y <= 97.0 {
                1.0 - 0.8 * (y - 88.0).max(0.0) / 9.0
            } else if y <= 104.0 {
                0.2 + 0.2 * (y - 97.0) / 7.0
            } else {
                0.4 + 0.05 * (y.min(108.0) - 104.0) / 4.0
            })
        };
        let line = mouth_line(corners, &contour, 5, 0.5, set_back).expect("line");
        for p in &line {
            assert!((p.y - 97.0).abs() < 0.3, "{p}");
        }
        // Open, and the lower lip set back as far: the middle of the gap.
        let open_set_back = |p: DVec2| {
            let y = p.y as f32;
            (!(97.0..107.0).contains(&y)).then_some(if y < 100.0 { 1.0 } else { 0.45 })
        };
        let line = mouth_line(corners, &contour, 5, 0.5, open_set_back).expect("line");
        for p in &line {
            assert!((p.y - 102.0).abs() < 0.3, "{p}");
        }
        // A thin lower lip whose contour the landmarks put just above the
        // line between the corners (an extreme person of the evaluation:
        // every cross-section starts outside the contour): the crease still.
        let thin = lips(12.0, -1.0);
        let (corners, contour) = lip_contour(&thin).expect("contour");
        let crease = |p: DVec2| Some(-0.3 * (-((p.y - 98.5) as f32).powi(2) / 2.0).exp());
        let line = mouth_line(corners, &contour, 5, 0.5, crease).expect("line");
        for p in &line {
            assert!((p.y - 98.5).abs() < 0.3, "{p}");
        }
        // Too few lip anchors, or no surface at all.
        let few: BTreeMap<String, DVec2> = anchors.into_iter().take(4).collect();
        assert!(lip_contour(&few).is_none());
        assert!(mouth_line(corners, &contour, 5, 0.5, |_| None).is_none());
    }
}
