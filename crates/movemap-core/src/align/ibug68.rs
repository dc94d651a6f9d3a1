//! The 68 iBUG (dlib) face landmarks: their regions, their mirror partners
//! and where they sit on MediaPipe's 468-point face mesh.
//!
//! Indices are 0-based in the usual order: jaw 0–16 (from the subject's right
//! ear to the left), brows 17–26, nose 27–35, eyes 36–47 (the subject's right
//! eye first), outer lips 48–59, inner lips 60–67.

use std::ops::Range;

use glam::DVec2;

/// Number of iBUG landmarks.
pub const COUNT: usize = 68;

/// The landmarks of a region of the face.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Region {
    /// The jaw line and face contour, 0–16.
    Jaw,
    /// Both brows, 17–26.
    Brows,
    /// Bridge, tip and nostrils, 27–35.
    Nose,
    /// Both eyes' rings, 36–47.
    Eyes,
    /// Outer and inner lips, 48–67.
    Mouth,
}

impl Region {
    /// Every region, in index order.
    pub const ALL: [Region; 5] = [
        Region::Jaw,
        Region::Brows,
        Region::Nose,
        Region::Eyes,
        Region::Mouth,
    ];

    /// The landmark indices of the region.
    pub fn indices(self) -> Range<usize> {
        match self {
            Region::Jaw => 0..17,
            Region::Brows => 17..27,
            Region::Nose => 27..36,
            Region::Eyes => 36..48,
            Region::Mouth => 48..68,
        }
    }

    /// Lower-case name (`jaw`, `brows`, `nose`, `eyes`, `mouth`).
    pub fn name(self) -> &'static str {
        match self {
            Region::Jaw => "jaw",
            Region::Brows => "brows",
            Region::Nose => "nose",
            Region::Eyes => "eyes",
            Region::Mouth => "mouth",
        }
    }
}

/// The mirror partner of each landmark (the same point on the other side
/// of the face; points on the centre line are their own partners).
pub const MIRROR: [usize; COUNT] = [
    16, 15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0, // jaw
    26, 25, 24, 23, 22, 21, 20, 19, 18, 17, // brows
    27, 28, 29, 30, 35, 34, 33, 32, 31, // nose
    45, 44, 43, 42, 47, 46, 39, 38, 37, 36, 41, 40, // eyes
    54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55, // outer lips
    64, 63, 62, 61, 60, 67, 66, 65, // inner lips
];

/// The MediaPipe face-mesh vertex (0-based, 468-vertex topology, as in its
/// canonical face model) of each iBUG landmark.
///
/// From py-feat 2.1.5's `DLIB68_FROM_MP478` (MIT), corrected: its jaw put 19
/// MediaPipe contour vertices into 17 slots (the chin, vertex 152, at entry
/// 10), so here the right jaw is resampled by arc length along MediaPipe's
/// contour 127–234–93–132–58–172–136–150–149–176–148–152 and the left jaw is
/// its mirror image; landmark 33 (subnasale) is vertex 2, not 1 (between the
/// tip and the base). Every landmark and its mirror partner coincide under
/// x → −x on the canonical face (a test checks it).
pub const FROM_MEDIAPIPE468: [u32; COUNT] = [
    127, 234, 132, 58, 172, 136, 150, 176, 152, 400, 379, 365, 397, 288, 361, 454, 356, // jaw
    70, 63, 105, 66, 107, 336, 296, 334, 293, 300, // brows
    168, 6, 195, 4, 240, 75, 2, 305, 460, // nose
    33, 160, 158, 133, 153, 144, 362, 385, 387, 263, 373, 380, // eyes
    61, 39, 37, 0, 267, 269, 291, 405, 314, 17, 84, 181, // outer lips
    78, 82, 13, 312, 308, 317, 14, 87, // inner lips
];

/// MediaPipe's face-oval vertices along the subject's right jaw, from the
/// ear's level (landmark 0) down to the chin (landmark 8).
pub const JAW_RIGHT_MEDIAPIPE468: [u32; 12] =
    [127, 234, 93, 132, 58, 172, 136, 150, 149, 176, 148, 152];

/// The mirror image of [`JAW_RIGHT_MEDIAPIPE468`]: the left jaw, from the
/// ear's level (landmark 16) down to the chin (landmark 8).
pub const JAW_LEFT_MEDIAPIPE468: [u32; 12] =
    [356, 454, 323, 361, 288, 397, 365, 379, 378, 400, 377, 152];

/// The 68 landmarks of MediaPipe's 468 points on an image (`points`, image
/// pixels): [`FROM_MEDIAPIPE468`], but the jaw placed as the 68-point
/// markup places it, evenly along the jaw's contour in the image: each half
/// of MediaPipe's contour ([`JAW_RIGHT_MEDIAPIPE468`],
/// [`JAW_LEFT_MEDIAPIPE468`]) from its end to the chin, landmarks 0–8 and
/// 16–8 at equal steps of its length there. The table's vertices are equal
/// steps along the canonical face in 3D, which its frontal view
/// foreshortens towards the ears: the jaw landmarks 5–7 and 9–11 came out
/// a tenth to a fifth of the outer-eye distance further from the chin than
/// ICT's, MakeHuman's and a photo's hand-placed landmarks, which lie at
/// nearly equal steps in the image (docs/landmark-accuracy.md).
pub fn from_mediapipe468(points: &[DVec2]) -> Option<[DVec2; COUNT]> {
    if points.len() < 468 {
        return None;
    }
    let mut out = FROM_MEDIAPIPE468.map(|v| points[v as usize]);
    for (half, chin_first) in [
        (JAW_RIGHT_MEDIAPIPE468, false),
        (JAW_LEFT_MEDIAPIPE468, true),
    ] {
        let line: Vec<DVec2> = half.iter().map(|&v| points[v as usize]).collect();
        for (k, p) in along_evenly(&line, 9).into_iter().enumerate() {
            out[if chin_first { 16 - k } else { k }] = p;
        }
    }
    Some(out)
}

/// `count` points along the polyline `line` at equal steps of its length,
/// its ends included (its first point `count` times where it has no length).
fn along_evenly(line: &[DVec2], count: usize) -> Vec<DVec2> {
    let lengths: Vec<f64> = line.windows(2).map(|w| (w[1] - w[0]).length()).collect();
    let total: f64 = lengths.iter().sum();
    let mut out = Vec::with_capacity(count);
    let (mut segment, mut before) = (0, 0.0);
    for k in 0..count {
        let at = total * k as f64 / (count - 1).max(1) as f64;
        while segment + 1 < lengths.len() && before + lengths[segment] < at {
            before += lengths[segment];
            segment += 1;
        }
        let point = match lengths.get(segment) {
            Some(&l) if l > 0.0 => {
                let t = ((at - before) / l).clamp(0.0, 1.0);
                line[segment].lerp(line[segment + 1], t)
            }
            _ => line.get(segment).copied().unwrap_or_default(),
        };
        out.push(point);
    }
    out
}

/// The distance between the outer eye corners (36 and 45), the usual unit
/// of landmark errors.
pub fn outer_eye_distance(landmarks: &[DVec2; COUNT]) -> f64 {
    (landmarks[45] - landmarks[36]).length()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirror_is_an_involution_that_keeps_regions() {
        for (k, &m) in MIRROR.iter().enumerate() {
            assert_eq!(MIRROR[m], k, "landmark {k}");
            let region = |i: usize| Region::ALL.iter().position(|r| r.indices().contains(&i));
            assert_eq!(region(k), region(m), "landmark {k} and its partner {m}");
        }
        // The centre line: bridge and tip, the subnasale, the lips' middles.
        let own: Vec<usize> = (0..COUNT).filter(|&k| MIRROR[k] == k).collect();
        assert_eq!(own, vec![8, 27, 28, 29, 30, 33, 51, 57, 62, 66]);
    }

    #[test]
    fn regions_cover_every_landmark_once() {
        let mut seen = [0; COUNT];
        for r in Region::ALL {
            for k in r.indices() {
                seen[k] += 1;
            }
        }
        assert!(seen.iter().all(|&n| n == 1));
        assert!(FROM_MEDIAPIPE468.iter().all(|&v| v < 468));
    }

    #[test]
    fn the_jaw_lies_evenly_along_the_contour() {
        // Every point on a parabola, the jaw's halves its two sides, their
        // vertices bunched towards the ears.
        let mut points = vec![DVec2::ZERO; 468];
        for (half, side) in [(JAW_RIGHT_MEDIAPIPE468, -1.0), (JAW_LEFT_MEDIAPIPE468, 1.0)] {
            for (i, &v) in half.iter().enumerate() {
                let x = side * 100.0 * (1.0 - (i as f64 / 11.0).sqrt());
                points[v as usize] = DVec2::new(x, 200.0 - x * x / 100.0);
            }
        }
        let lm = from_mediapipe468(&points).expect("468 points");
        assert_eq!(lm[0], points[127]);
        assert_eq!(lm[8], points[152]);
        assert_eq!(lm[16], points[356]);
        let steps: Vec<f64> = (0..16).map(|k| (lm[k + 1] - lm[k]).length()).collect();
        for k in 0..16 {
            // Equal steps along the polyline; its chords a little shorter.
            assert!((steps[k] / steps[0] - 1.0).abs() < 0.05, "{k}: {steps:?}");
            // Mirror partners mirrored.
            let m = MIRROR[k];
            assert!((lm[k].x + lm[m].x).abs() < 1e-9 && (lm[k].y - lm[m].y).abs() < 1e-9);
        }
        assert!(from_mediapipe468(&points[..467]).is_none());
        assert_eq!(
            along_evenly(&[DVec2::ONE, DVec2::ONE], 3),
            vec![DVec2::ONE; 3]
        );
    }
}
