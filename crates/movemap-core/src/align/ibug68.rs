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
}
