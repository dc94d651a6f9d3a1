//! ARKit's 52 blendshapes: their names as the tools that record them spell
//! them, and how weights on them drive a rig's channels.
//!
//! Names are read in every spelling met in practice: ARKit's lowerCamel
//! (`eyeBlinkLeft`), Unity's and Live Link's UpperCamel (`EyeBlinkLeft`),
//! ICT-FaceKit's (`eyeBlink_L`), any letter case, with MediaPipe's
//! `_neutral` recognised and dropped. Left and right are the subject's (as
//! in ARKit and ICT-FaceKit).

use crate::facs::ICT_AU_CHANNELS;

/// A side of the face (the subject's).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Side {
    /// The subject's left.
    Left,
    /// The subject's right.
    Right,
}

/// One blendshape, spelling aside: its ARKit base name without the side
/// (`eyeBlink`, `jawLeft`, `browInnerUp`) and its side, if any.
/// ICT-FaceKit splits two of ARKit's one-sided shapes (`browInnerUp`,
/// `cheekPuff`) into `_L`/`_R`, so a key may carry a side ARKit does not.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ShapeKey {
    /// The base name, lowerCamel.
    pub base: &'static str,
    /// The side, where the shape has one.
    pub side: Option<Side>,
}

impl ShapeKey {
    /// ICT-FaceKit's spelling, which movemap's rigs use: `eyeBlink_L`, `jawOpen`.
    pub fn ict_name(&self) -> String {
        match self.side {
            None => self.base.to_string(),
            Some(Side::Left) => format!("{}_L", self.base),
            Some(Side::Right) => format!("{}_R", self.base),
        }
    }

    /// ARKit's spelling: `eyeBlinkLeft`, `jawOpen`.
    pub fn arkit_name(&self) -> String {
        match self.side {
            None => self.base.to_string(),
            Some(Side::Left) => format!("{}Left", self.base),
            Some(Side::Right) => format!("{}Right", self.base),
        }
    }
}

const fn key(base: &'static str, side: Option<Side>) -> ShapeKey {
    ShapeKey { base, side }
}

const L: Option<Side> = Some(Side::Left);
const R: Option<Side> = Some(Side::Right);

/// ARKit's 52 blendshapes in the order of Apple's `ARFaceAnchor` list as
/// Live Link Face sends and records them (`EyeBlinkLeft` first, `TongueOut`
/// last).
pub const ARKIT_SHAPES: [ShapeKey; 52] = [
    key("eyeBlink", L),
    key("eyeLookDown", L),
    key("eyeLookIn", L),
    key("eyeLookOut", L),
    key("eyeLookUp", L),
    key("eyeSquint", L),
    key("eyeWide", L),
    key("eyeBlink", R),
    key("eyeLookDown", R),
    key("eyeLookIn", R),
    key("eyeLookOut", R),
    key("eyeLookUp", R),
    key("eyeSquint", R),
    key("eyeWide", R),
    key("jawForward", None),
    key("jawLeft", None),
    key("jawRight", None),
    key("jawOpen", None),
    key("mouthClose", None),
    key("mouthFunnel", None),
    key("mouthPucker", None),
    key("mouthLeft", None),
    key("mouthRight", None),
    key("mouthSmile", L),
    key("mouthSmile", R),
    key("mouthFrown", L),
    key("mouthFrown", R),
    key("mouthDimple", L),
    key("mouthDimple", R),
    key("mouthStretch", L),
    key("mouthStretch", R),
    key("mouthRollLower", None),
    key("mouthRollUpper", None),
    key("mouthShrugLower", None),
    key("mouthShrugUpper", None),
    key("mouthPress", L),
    key("mouthPress", R),
    key("mouthLowerDown", L),
    key("mouthLowerDown", R),
    key("mouthUpperUp", L),
    key("mouthUpperUp", R),
    key("browDown", L),
    key("browDown", R),
    key("browInnerUp", None),
    key("browOuterUp", L),
    key("browOuterUp", R),
    key("cheekPuff", None),
    key("cheekSquint", L),
    key("cheekSquint", R),
    key("noseSneer", L),
    key("noseSneer", R),
    key("tongueOut", None),
];

impl ShapeKey {
    /// The same movement on the face's other side, as a tracker that names
    /// sides as seen in the image (mirrored) means it: sides swap, and so do
    /// the one-sided shapes named for a direction (`jawLeft` ↔ `jawRight`,
    /// `mouthLeft` ↔ `mouthRight`).
    pub fn mirrored(self) -> ShapeKey {
        let base = match self.base {
            "jawLeft" => "jawRight",
            "jawRight" => "jawLeft",
            "mouthLeft" => "mouthRight",
            "mouthRight" => "mouthLeft",
            other => other,
        };
        let side = self.side.map(|s| match s {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        });
        ShapeKey { base, side }
    }
}

/// What a column or message name stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeName {
    /// One of the blendshapes.
    Shape(ShapeKey),
    /// MediaPipe's `_neutral` category (no shape; dropped).
    Neutral,
}

/// Reads a blendshape name in any of the spellings of the module
/// documentation; `None` where it names no ARKit shape.
pub fn parse_shape_name(name: &str) -> Option<ShapeName> {
    let name = name.trim();
    if name.eq_ignore_ascii_case("_neutral") || name.eq_ignore_ascii_case("neutral") {
        return Some(ShapeName::Neutral);
    }
    // Whole ARKit names first: `jawLeft` is a shape, not `jaw` on the left.
    static NAMES: std::sync::OnceLock<Vec<(String, ShapeKey)>> = std::sync::OnceLock::new();
    let names = NAMES.get_or_init(|| ARKIT_SHAPES.iter().map(|k| (k.arkit_name(), *k)).collect());
    if let Some((_, k)) = names.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)) {
        return Some(ShapeName::Shape(*k));
    }
    // A base with a side suffix: `eyeBlink_L`, `browInnerUp_R`, `mouthSmile.L`.
    const SUFFIXES: [(&str, Side); 8] = [
        ("_L", Side::Left),
        ("_R", Side::Right),
        (".L", Side::Left),
        (".R", Side::Right),
        ("_Left", Side::Left),
        ("_Right", Side::Right),
        ("Left", Side::Left),
        ("Right", Side::Right),
    ];
    for (suffix, side) in SUFFIXES {
        let Some(cut) = name.len().checked_sub(suffix.len()) else {
            continue;
        };
        if !name.is_char_boundary(cut) || !name[cut..].eq_ignore_ascii_case(suffix) {
            continue;
        }
        let base = &name[..cut];
        if let Some(k) = ARKIT_SHAPES
            .iter()
            .find(|k| k.base.eq_ignore_ascii_case(base))
        {
            return Some(ShapeName::Shape(key(k.base, Some(side))));
        }
    }
    None
}

/// The sum of the channels `sources` (at least one) names, each read by
/// `of`: an ARKit shape made of several channels ([`arkit_from_channels`]).
pub fn sum_of_channels<'a>(
    sources: &[usize],
    of: impl Fn(usize) -> &'a [glam::Vec3],
) -> Vec<glam::Vec3> {
    let mut total = of(sources[0]).to_vec();
    for &k in &sources[1..] {
        for (t, d) in total.iter_mut().zip(of(k)) {
            *t += *d;
        }
    }
    total
}

/// ARKit's shapes as sums of `channels` (named in any spelling of
/// [`parse_shape_name`]), in ARKit's order: each shape is the channel named
/// for it, or, where ARKit has one shape and the channels are split by side
/// (ICT-FaceKit's `browInnerUp_L`/`_R`, `cheekPuff_L`/`_R`), both sides
/// added. The second list holds the shapes no channel makes (`tongueOut`
/// for ICT-FaceKit's maps).
pub fn arkit_from_channels(channels: &[String]) -> (Vec<(ShapeKey, Vec<usize>)>, Vec<ShapeKey>) {
    let parsed: Vec<Option<ShapeKey>> = channels
        .iter()
        .map(|c| match parse_shape_name(c) {
            Some(ShapeName::Shape(k)) => Some(k),
            _ => None,
        })
        .collect();
    let find = |wanted: ShapeKey| parsed.iter().position(|k| *k == Some(wanted));
    let mut made = Vec::new();
    let mut missing = Vec::new();
    for shape in ARKIT_SHAPES {
        let sources: Vec<usize> = match (find(shape), shape.side) {
            (Some(c), _) => vec![c],
            (None, None) => [Side::Left, Side::Right]
                .iter()
                .filter_map(|&side| find(key(shape.base, Some(side))))
                .collect(),
            (None, Some(_)) => Vec::new(),
        };
        if sources.is_empty() {
            missing.push(shape);
        } else {
            made.push((shape, sources));
        }
    }
    (made, missing)
}

/// How each input shape drives a rig's channels: per input, a weight on
/// each channel (a row as long as the rig's channel list).
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeMapping {
    /// Per input name: one factor per rig channel (`None`: the name is not
    /// a shape, or `_neutral`, or the rig has nothing it could drive).
    pub rows: Vec<Option<Vec<f32>>>,
    /// Input names that are no ARKit shape at all.
    pub unknown: Vec<String>,
    /// Input shapes the rig has no channel for (by name or through an AU).
    pub not_in_rig: Vec<String>,
}

impl ShapeMapping {
    /// Maps input names onto `channels` (the rig's morph target names):
    /// - a channel of the same shape, whatever its spelling, takes the
    ///   weight as it is;
    /// - a one-sided input (`browInnerUp`) drives both sides where the rig
    ///   has them (`browInnerUp_L`, `browInnerUp_R`), and a sided input half
    ///   of a one-sided channel;
    /// - where the rig has no channel for the shape but an AU channel built
    ///   from it ([`ICT_AU_CHANNELS`]: `AU12` = `mouthSmile_L` +
    ///   `mouthSmile_R`), the shape drives the AU by its share (the AU's
    ///   weight is the mean of its shapes' weights).
    pub fn new(names: &[String], channels: &[String]) -> ShapeMapping {
        let channel_keys: Vec<Option<ShapeKey>> = channels
            .iter()
            .map(|c| match parse_shape_name(c) {
                Some(ShapeName::Shape(k)) => Some(k),
                _ => None,
            })
            .collect();
        let find = |k: ShapeKey| channel_keys.iter().position(|c| *c == Some(k));
        let mut mapping = ShapeMapping {
            rows: Vec::with_capacity(names.len()),
            unknown: Vec::new(),
            not_in_rig: Vec::new(),
        };
        for name in names {
            let key = match parse_shape_name(name) {
                None => {
                    mapping.unknown.push(name.clone());
                    mapping.rows.push(None);
                    continue;
                }
                Some(ShapeName::Neutral) => {
                    mapping.rows.push(None);
                    continue;
                }
                Some(ShapeName::Shape(k)) => k,
            };
            let mut row = vec![0.0f32; channels.len()];
            let add = |c: usize, w: f32, row: &mut Vec<f32>| row[c] += w;
            if let Some(c) = find(key) {
                add(c, 1.0, &mut row);
            } else if key.side.is_none() {
                // One-sided input, sided rig.
                for side in [Side::Left, Side::Right] {
                    if let Some(c) = find(ShapeKey {
                        side: Some(side),
                        ..key
                    }) {
                        add(c, 1.0, &mut row);
                    }
                }
            } else if let Some(c) = find(ShapeKey { side: None, ..key }) {
                // Sided input, one-sided rig: each side half of it.
                add(c, 0.5, &mut row);
            }
            if row.iter().all(|w| *w == 0.0) {
                // Through the AU channels the rig has: the input's ICT
                // shapes (one, or both sides of a one-sided input).
                let shapes: Vec<String> = match key.side {
                    Some(_) => vec![key.ict_name()],
                    None => [key.ict_name()]
                        .into_iter()
                        .chain(
                            [Side::Left, Side::Right]
                                .map(|side| ShapeKey {
                                    side: Some(side),
                                    ..key
                                })
                                .map(|k| k.ict_name()),
                        )
                        .collect(),
                };
                for au in &ICT_AU_CHANNELS {
                    let Some(c) = channels.iter().position(|c| c == au.name) else {
                        continue;
                    };
                    let share = au
                        .shapes
                        .iter()
                        .filter(|s| shapes.iter().any(|x| x == *s))
                        .count();
                    if share > 0 {
                        add(c, share as f32 / au.shapes.len() as f32, &mut row);
                    }
                }
            }
            if row.iter().any(|w| *w != 0.0) {
                mapping.rows.push(Some(row));
            } else {
                mapping.not_in_rig.push(name.clone());
                mapping.rows.push(None);
            }
        }
        mapping
    }

    /// Whether any input drives a channel.
    pub fn drives_anything(&self) -> bool {
        self.rows.iter().any(Option::is_some)
    }

    /// The channel weights of one frame of input weights (one per input
    /// name; NaN inputs count as 0).
    pub fn channel_weights(&self, inputs: &[f32], out: &mut [f32]) {
        out.iter_mut().for_each(|w| *w = 0.0);
        for (value, row) in inputs.iter().zip(&self.rows) {
            let (Some(row), true) = (row, value.is_finite()) else {
                continue;
            };
            if *value == 0.0 {
                continue;
            }
            for (o, m) in out.iter_mut().zip(row) {
                *o += m * value;
            }
        }
    }
}

/// The head's rotation from yaw (about +y, positive: the face turns to the
/// subject's left), pitch (positive: the face looks up) and roll (positive:
/// the head tilts to the subject's right shoulder), in degrees, in a frame
/// with y up and the face towards +z; applied roll, then pitch, then yaw.
pub fn head_rotation([yaw, pitch, roll]: [f32; 3]) -> glam::Quat {
    (glam::Quat::from_rotation_y(yaw.to_radians())
        * glam::Quat::from_rotation_x(-pitch.to_radians())
        * glam::Quat::from_rotation_z(-roll.to_radians()))
    .normalize()
}

/// Eye rotation, in degrees, that a full (1.0) `eyeLook*` weight stands for
/// when a file gives eye angles but no weights. ARKit documents no angle;
/// this is about the largest comfortable gaze turn (about 30° in each
/// direction), and the weight is clamped to 0–1 beyond it.
pub const EYE_LOOK_FULL_DEG: f32 = 30.0;

/// The `eyeLook*` weights of one eye turned `yaw_deg` (positive: towards
/// the subject's left) and `pitch_deg` (positive: up), for `side`'s eye:
/// (`eyeLookIn`, `eyeLookOut`, `eyeLookUp`, `eyeLookDown`), each 0–1.
pub fn eye_look_weights(side: Side, yaw_deg: f32, pitch_deg: f32) -> [(ShapeKey, f32); 4] {
    let w = |deg: f32| (deg / EYE_LOOK_FULL_DEG).clamp(0.0, 1.0);
    let w = |deg: f32| if deg.is_finite() { w(deg) } else { 0.0 };
    // Looking to the subject's left turns the left eye out and the right in.
    let (towards_out, towards_in) = match side {
        Side::Left => (w(yaw_deg), w(-yaw_deg)),
        Side::Right => (w(-yaw_deg), w(yaw_deg)),
    };
    let s = Some(side);
    [
        (key("eyeLookIn", s), towards_in),
        (key("eyeLookOut", s), towards_out),
        (key("eyeLookUp", s), w(pitch_deg)),
        (key("eyeLookDown", s), w(-pitch_deg)),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arkit_shapes_come_from_ict_channels_with_split_sides_added() {
        let channels: Vec<String> = [
            "AU12",
            "browInnerUp_L",
            "eyeBlink_L",
            "browInnerUp_R",
            "jawOpen",
            "PupilDilate_L",
        ]
        .map(String::from)
        .to_vec();
        let (made, missing) = arkit_from_channels(&channels);
        let named: Vec<(String, Vec<usize>)> = made
            .iter()
            .map(|(k, s)| (k.arkit_name(), s.clone()))
            .collect();
        assert_eq!(
            named,
            [
                ("eyeBlinkLeft".to_string(), vec![2]),
                ("jawOpen".into(), vec![4]),
                ("browInnerUp".into(), vec![1, 3])
            ]
        );
        assert_eq!(missing.len(), 49);
        assert!(missing.contains(&key("tongueOut", None)));
        // ARKit's own sided names are read too, and a one-sided channel is
        // not split into sides.
        let (made, _) =
            arkit_from_channels(&["EyeBlinkRight".to_string(), "mouthSmile".to_string()]);
        assert_eq!(made, vec![(key("eyeBlink", R), vec![0])]);
    }

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn every_spelling_names_the_same_shape() {
        let blink = Some(ShapeName::Shape(key("eyeBlink", L)));
        for spelling in [
            "eyeBlinkLeft",
            "EyeBlinkLeft",
            "eyeblinkleft",
            "eyeBlink_L",
            "eyeBlink.L",
            "EyeBlink_Left",
            " eyeBlinkLeft ",
        ] {
            assert_eq!(parse_shape_name(spelling), blink, "{spelling}");
        }
        // A direction is not a side.
        assert_eq!(
            parse_shape_name("jawLeft"),
            Some(ShapeName::Shape(key("jawLeft", None)))
        );
        assert_eq!(
            parse_shape_name("MouthRight"),
            Some(ShapeName::Shape(key("mouthRight", None)))
        );
        assert_eq!(
            parse_shape_name("browInnerUp_R"),
            Some(ShapeName::Shape(key("browInnerUp", R)))
        );
        assert_eq!(parse_shape_name("_neutral"), Some(ShapeName::Neutral));
        for other in ["HeadYaw", "jaw_L", "Timecode", "", "eyeBlink", "AU12"] {
            assert_eq!(parse_shape_name(other), None, "{other}");
        }
        // The 52 are distinct, and each reads back from both spellings.
        for (k, shape) in ARKIT_SHAPES.iter().enumerate() {
            assert!(!ARKIT_SHAPES[..k].contains(shape));
            for name in [shape.arkit_name(), shape.ict_name()] {
                assert_eq!(parse_shape_name(&name), Some(ShapeName::Shape(*shape)));
            }
        }
    }

    #[test]
    fn inputs_drive_channels_by_name_side_and_au() {
        let channels = names(&[
            "eyeBlink_L",
            "browInnerUp_L",
            "browInnerUp_R",
            "cheekPuff",
            "AU12",
            "AU61",
        ]);
        let inputs = names(&[
            "EyeBlinkLeft",
            "browInnerUp",
            "cheekPuff_L",
            "mouthSmileLeft",
            "mouthSmileRight",
            "eyeLookInRight",
            "tongueOut",
            "_neutral",
            "HeadYaw",
        ]);
        let m = ShapeMapping::new(&inputs, &channels);
        let row = |k: usize| m.rows[k].clone();
        assert_eq!(row(0), Some(vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert_eq!(row(1), Some(vec![0.0, 1.0, 1.0, 0.0, 0.0, 0.0]));
        assert_eq!(row(2), Some(vec![0.0, 0.0, 0.0, 0.5, 0.0, 0.0]));
        assert_eq!(row(3), Some(vec![0.0, 0.0, 0.0, 0.0, 0.5, 0.0]));
        assert_eq!(row(4), Some(vec![0.0, 0.0, 0.0, 0.0, 0.5, 0.0]));
        // AU61 = eyeLookOut_L + eyeLookIn_R.
        assert_eq!(row(5), Some(vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.5]));
        assert_eq!(row(6), None);
        assert_eq!(row(7), None);
        assert_eq!(m.not_in_rig, ["tongueOut"]);
        assert_eq!(m.unknown, ["HeadYaw"]);
        // Both smile sides at 0.8 make AU12 0.8; a NaN counts as nothing.
        let mut out = vec![0.0; channels.len()];
        m.channel_weights(
            &[f32::NAN, 0.0, 0.0, 0.8, 0.8, 0.0, 1.0, 1.0, 1.0],
            &mut out,
        );
        assert_eq!(out, [0.0, 0.0, 0.0, 0.0, 0.8, 0.0]);
    }

    #[test]
    fn mirroring_swaps_sides_and_directions_and_twice_is_nothing() {
        assert_eq!(key("eyeBlink", L).mirrored(), key("eyeBlink", R));
        assert_eq!(key("jawLeft", None).mirrored(), key("jawRight", None));
        assert_eq!(key("mouthRight", None).mirrored(), key("mouthLeft", None));
        assert_eq!(key("jawOpen", None).mirrored(), key("jawOpen", None));
        for k in ARKIT_SHAPES {
            assert_eq!(k.mirrored().mirrored(), k);
            assert!(ARKIT_SHAPES.contains(&k.mirrored()), "{k:?}");
        }
    }

    #[test]
    fn eye_angles_become_look_weights() {
        let get = |w: [(ShapeKey, f32); 4], base: &str| {
            w.iter().find(|(k, _)| k.base == base).map(|(_, v)| *v)
        };
        // 15° to the subject's left: the left eye half out, the right half in.
        let left = eye_look_weights(Side::Left, 15.0, -60.0);
        let right = eye_look_weights(Side::Right, 15.0, f32::NAN);
        assert_eq!(get(left, "eyeLookOut"), Some(0.5));
        assert_eq!(get(left, "eyeLookIn"), Some(0.0));
        assert_eq!(get(right, "eyeLookIn"), Some(0.5));
        assert_eq!(get(left, "eyeLookDown"), Some(1.0));
        assert_eq!(get(right, "eyeLookUp"), Some(0.0));
    }
}
