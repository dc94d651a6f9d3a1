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

/// A contour of the 68-point markup whose landmarks lie evenly along it
/// between its ends, and MediaPipe's vertices that trace it.
#[derive(Clone, Copy, Debug)]
pub struct EvenContour {
    /// The landmarks, from one end to the other.
    pub landmarks: &'static [usize],
    /// MediaPipe's 468-point vertices along the contour, in the same order,
    /// the landmarks' ends its ends.
    pub mediapipe: &'static [u32],
}

/// The contours the 68-point markup spaces its landmarks evenly along, by
/// halves where they cross the face (the jaw from the ears' level down to
/// the chin, the base of the nose from each wing to the subnasale, each lip
/// outer and inner from each corner to its middle; the bridge of the nose from
/// between the eyes to the tip), each traced by MediaPipe's vertices; each
/// half of the subject's left is the mirror image of one of its right (a
/// test checks it).
///
/// The brows are not among them, though the markup spaces theirs evenly
/// too: MediaPipe's brow vertices bunch towards the outer ends, and evenly
/// spaced they came 0.9–2.6 points of the outer-eye distance nearer the
/// templates' landmarks (docs/landmark-accuracy.md), but the no-click rig's
/// brow anchors moved with them and the people's dev half lost by it, 9.6
/// → 11.2 % (p08, turned 3°, 9.6 → 12.8 %; the others within 0.2 point).
pub const EVEN_CONTOURS: [EvenContour; 13] = [
    EvenContour {
        landmarks: &[0, 1, 2, 3, 4, 5, 6, 7, 8],
        mediapipe: &[127, 234, 93, 132, 58, 172, 136, 150, 149, 176, 148, 152],
    },
    EvenContour {
        landmarks: &[16, 15, 14, 13, 12, 11, 10, 9, 8],
        mediapipe: &[356, 454, 323, 361, 288, 397, 365, 379, 378, 400, 377, 152],
    },
    EvenContour {
        landmarks: &[27, 28, 29, 30],
        mediapipe: &[168, 6, 197, 195, 5, 4],
    },
    EvenContour {
        landmarks: &[31, 32, 33],
        mediapipe: &[240, 97, 2],
    },
    EvenContour {
        landmarks: &[35, 34, 33],
        mediapipe: &[460, 326, 2],
    },
    EvenContour {
        landmarks: &[60, 61, 62],
        mediapipe: &[78, 191, 80, 81, 82, 13],
    },
    EvenContour {
        landmarks: &[64, 63, 62],
        mediapipe: &[308, 415, 310, 311, 312, 13],
    },
    EvenContour {
        landmarks: &[60, 67, 66],
        mediapipe: &[78, 95, 88, 178, 87, 14],
    },
    EvenContour {
        landmarks: &[64, 65, 66],
        mediapipe: &[308, 324, 318, 402, 317, 14],
    },
    EvenContour {
        landmarks: &[48, 49, 50, 51],
        mediapipe: &[61, 185, 40, 39, 37, 0],
    },
    EvenContour {
        landmarks: &[54, 53, 52, 51],
        mediapipe: &[291, 409, 270, 269, 267, 0],
    },
    EvenContour {
        landmarks: &[48, 59, 58, 57],
        mediapipe: &[61, 146, 91, 181, 84, 17],
    },
    EvenContour {
        landmarks: &[54, 55, 56, 57],
        mediapipe: &[291, 375, 321, 405, 314, 17],
    },
];

/// The 68 landmarks of MediaPipe's 468 points on an image (`points`, image
/// pixels): [`FROM_MEDIAPIPE468`], but the landmarks of each of
/// [`EVEN_CONTOURS`] placed as the 68-point markup places them, at equal
/// steps of the contour's length in the image between its ends. The
/// table's vertices do not lie so: its jaw is at equal steps along the
/// canonical face in 3D, which a frontal view foreshortens towards the
/// ears, its bridge's middle points bunch towards the tip, its nostrils'
/// towards the wings and its lips' towards their middles, where
/// ICT's, MakeHuman's and a photo's hand-placed landmarks lie at nearly
/// equal steps in the image (docs/landmark-accuracy.md). A contour across
/// the face is placed by halves, its middle landmark on MediaPipe's vertex
/// of the centre line (the chin, the subnasale, the lips' middles), so
/// that a turned face's foreshortening does not pull it off the centre.
pub fn from_mediapipe468(points: &[DVec2]) -> Option<[DVec2; COUNT]> {
    if points.len() < 468 {
        return None;
    }
    let mut out = FROM_MEDIAPIPE468.map(|v| points[v as usize]);
    for contour in EVEN_CONTOURS {
        let line: Vec<DVec2> = contour
            .mediapipe
            .iter()
            .map(|&v| points[v as usize])
            .collect();
        for (&k, p) in contour
            .landmarks
            .iter()
            .zip(along_evenly(&line, contour.landmarks.len()))
        {
            out[k] = p;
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
        // The last exactly its end (a contour's middle on the centre line).
        if k + 1 == count && k > 0 {
            out.push(line.last().copied().unwrap_or_default());
            break;
        }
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
    fn contours_lie_evenly_and_mirror_each_other() {
        // Each contour's ends are the table's; each has its mirror image
        // among them (the bridge, on the centre line, is its own).
        let partner = |c: usize| -> usize {
            let mirrored: Vec<usize> = EVEN_CONTOURS[c]
                .landmarks
                .iter()
                .map(|&k| MIRROR[k])
                .collect();
            EVEN_CONTOURS
                .iter()
                .position(|o| o.landmarks == mirrored.as_slice())
                .unwrap_or_else(|| panic!("no mirror image of {:?}", EVEN_CONTOURS[c].landmarks))
        };
        for (c, contour) in EVEN_CONTOURS.iter().enumerate() {
            let ends = [
                contour.landmarks[0],
                contour.landmarks[contour.landmarks.len() - 1],
            ];
            assert_eq!(contour.mediapipe[0], FROM_MEDIAPIPE468[ends[0]]);
            assert_eq!(
                contour.mediapipe[contour.mediapipe.len() - 1],
                FROM_MEDIAPIPE468[ends[1]]
            );
            assert_eq!(partner(partner(c)), c);
        }
        // Every contour's vertices along a curve, bunched towards one end,
        // ending on the centre line; its mirror image's mirrored.
        let mut points = vec![DVec2::ZERO; 468];
        for (c, contour) in EVEN_CONTOURS.iter().enumerate() {
            let m = partner(c);
            if m < c {
                continue;
            }
            let n = contour.mediapipe.len() as f64 - 1.0;
            for (i, &v) in contour.mediapipe.iter().enumerate() {
                let t = (i as f64 / n).sqrt();
                let (x, y) = match c {
                    0 => (-100.0 * (1.0 - t), 200.0 - (1.0 - t).powi(2) * 100.0),
                    2 => (0.0, -40.0 + 60.0 * t),
                    3 => (-20.0 * (1.0 - t), 40.0 + 5.0 * (1.0 - t).powi(2)),
                    // The inner lips' corners shared by the upper and the
                    // lower lip.
                    5 => (-30.0 * (1.0 - t), 60.0 - 8.0 * (1.0 - (1.0 - t).powi(2))),
                    _ => (-30.0 * (1.0 - t), 60.0 + 8.0 * (1.0 - (1.0 - t).powi(2))),
                };
                points[v as usize] = DVec2::new(x, y);
                points[EVEN_CONTOURS[m].mediapipe[i] as usize] = DVec2::new(-x, y);
            }
        }
        let lm = from_mediapipe468(&points).expect("468 points");
        for contour in EVEN_CONTOURS {
            let steps: Vec<f64> = contour
                .landmarks
                .windows(2)
                .map(|w| (lm[w[1]] - lm[w[0]]).length())
                .collect();
            // Equal steps along the polyline; its chords a little shorter.
            for s in &steps {
                assert!(
                    (s / steps[0] - 1.0).abs() < 0.05,
                    "{:?}: {steps:?}",
                    contour.landmarks
                );
            }
            for &k in contour.landmarks {
                let m = lm[MIRROR[k]];
                assert!(
                    (lm[k].x + m.x).abs() < 1e-9 && (lm[k].y - m.y).abs() < 1e-9,
                    "{k}"
                );
            }
        }
        // The middles on MediaPipe's centre-line vertices.
        for (k, v) in [(8, 152), (33, 2), (62, 13), (66, 14)] {
            assert_eq!(lm[k], points[v]);
        }
        assert!(from_mediapipe468(&points[..467]).is_none());
        assert_eq!(
            along_evenly(&[DVec2::ONE, DVec2::ONE], 3),
            vec![DVec2::ONE; 3]
        );
    }
}
