//! Expressions from channel intensities (paper §4): per-channel weights,
//! FACS intensity letters, and the six basic emotions (plus contempt) as AU
//! prototypes.
//!
//! Prototypes are EMFACS as commonly tabulated (Friesen & Ekman, EMFACS-7,
//! 1983; close variants in Ekman & Friesen's FACS manual, 1978, Table 11-1,
//! e.g. joy 6+12+25, anger 4+5+7+24): happiness 6+12; sadness 1+4+15; surprise 1+2+5B+26;
//! fear 1+2+4+5+7+20+26; anger 4+5+7+23; disgust 9+15+16; contempt R12A+R14A.
//! The ICT reference has no AU23, AU25 or AU26 shape; [`AU_SUBSTITUTES`] says
//! what stands in for them.

use crate::facs::ICT_AU_CHANNELS;

/// An emotion as AU channels with intensities (0–1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmotionPreset {
    /// Lower-case name.
    pub name: &'static str,
    /// Channel (AU or shape) and intensity.
    pub weights: &'static [(&'static str, f32)],
    /// The FACS formula.
    pub formula: &'static str,
}

/// FACS intensity letters A (trace) to E (maximum) as fractions of the full
/// movement, on the 0–5 scale OpenFace uses: A = 1/5 … E = 5/5.
pub fn intensity_of_letter(letter: char) -> Option<f32> {
    match letter.to_ascii_uppercase() {
        'A' => Some(0.2),
        'B' => Some(0.4),
        'C' => Some(0.6),
        'D' => Some(0.8),
        'E' => Some(1.0),
        _ => None,
    }
}

/// AUs without an ICT shape and what stands in for them: (missing AU, stand-in
/// channel, weight). AU26 (jaw drop) is a relaxed AU27 (mouth stretch, ICT's
/// `jawOpen`); AU25 (lips part) a slight jaw opening; AU23 (lip tightener) is
/// closest to AU24 (lip presser).
pub const AU_SUBSTITUTES: [(&str, &str, f32); 3] = [
    ("AU26", "AU27", 0.5),
    ("AU25", "AU27", 0.15),
    ("AU23", "AU24", 0.7),
];

/// The presets (default intensity 1, letters as [`intensity_of_letter`]).
pub const EMOTIONS: [EmotionPreset; 7] = [
    EmotionPreset {
        name: "happiness",
        weights: &[("AU6", 1.0), ("AU12", 1.0)],
        formula: "6+12",
    },
    EmotionPreset {
        name: "sadness",
        weights: &[("AU1", 1.0), ("AU4", 1.0), ("AU15", 1.0)],
        formula: "1+4+15",
    },
    EmotionPreset {
        name: "surprise",
        weights: &[("AU1", 1.0), ("AU2", 1.0), ("AU5", 0.4), ("AU26", 1.0)],
        formula: "1+2+5B+26",
    },
    EmotionPreset {
        name: "fear",
        weights: &[
            ("AU1", 1.0),
            ("AU2", 1.0),
            ("AU4", 1.0),
            ("AU5", 1.0),
            ("AU7", 1.0),
            ("AU20", 1.0),
            ("AU26", 1.0),
        ],
        formula: "1+2+4+5+7+20+26",
    },
    EmotionPreset {
        name: "anger",
        weights: &[("AU4", 1.0), ("AU5", 1.0), ("AU7", 1.0), ("AU23", 1.0)],
        formula: "4+5+7+23",
    },
    EmotionPreset {
        name: "disgust",
        weights: &[("AU9", 1.0), ("AU15", 1.0), ("AU16", 1.0)],
        formula: "9+15+16",
    },
    EmotionPreset {
        name: "contempt",
        weights: &[("mouthSmile_R", 0.2), ("mouthDimple_R", 0.2)],
        formula: "R12A+R14A",
    },
];

/// The names VRM gives the same emotions (its presets happy, angry, sad,
/// surprised; VRM 0.x's joy and sorrow), and the preset each is.
pub const EMOTION_ALIASES: [(&str, &str); 6] = [
    ("happy", "happiness"),
    ("joy", "happiness"),
    ("angry", "anger"),
    ("sad", "sadness"),
    ("sorrow", "sadness"),
    ("surprised", "surprise"),
];

/// The preset called `name` (case-insensitive), or named so by VRM
/// ([`EMOTION_ALIASES`]: `happy` is happiness).
pub fn emotion(name: &str) -> Option<&'static EmotionPreset> {
    let name = EMOTION_ALIASES
        .iter()
        .find(|(alias, _)| alias.eq_ignore_ascii_case(name))
        .map_or(name, |(_, preset)| preset);
    EMOTIONS.iter().find(|e| e.name.eq_ignore_ascii_case(name))
}

/// A requested channel no rig channel can serve.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("no channel {name:?} in the rig, and no shapes or stand-in for it")]
pub struct UnknownChannel {
    /// The name asked for.
    pub name: String,
}

/// Adds `weight` of channel `name` to `weights` (one per `channels`): the
/// channel itself when the rig has it; else an AU channel through its ICT
/// shapes ([`ICT_AU_CHANNELS`]) or its stand-in ([`AU_SUBSTITUTES`]).
pub fn add_channel_weight(
    channels: &[String],
    name: &str,
    weight: f32,
    weights: &mut [f32],
) -> Result<(), UnknownChannel> {
    // A shape is found in any spelling (`mouthSmile_R` in a rig named as
    // ARKit's, `mouthSmileRight`); ICT's split `browInnerUp_L`/`_R` in a rig
    // with ARKit's one `browInnerUp` is half of it each.
    let shape_of = |c: &str| match crate::arkit::parse_shape_name(c) {
        Some(crate::arkit::ShapeName::Shape(k)) => Some(k),
        _ => None,
    };
    let position = |name: &str| -> Option<(usize, f32)> {
        if let Some(k) = channels.iter().position(|c| c == name) {
            return Some((k, 1.0));
        }
        let key = shape_of(name)?;
        if let Some(k) = channels.iter().position(|c| shape_of(c) == Some(key)) {
            return Some((k, 1.0));
        }
        let unsided = crate::arkit::ShapeKey { side: None, ..key };
        key.side?;
        channels
            .iter()
            .position(|c| shape_of(c) == Some(unsided))
            .map(|k| (k, 0.5))
    };
    if let Some((k, factor)) = position(name) {
        weights[k] += weight * factor;
        return Ok(());
    }
    if let Some(au) = ICT_AU_CHANNELS.iter().find(|c| c.name == name) {
        let found: Option<Vec<(usize, f32)>> = au.shapes.iter().map(|s| position(s)).collect();
        if let Some(found) = found {
            for (k, factor) in found {
                weights[k] += weight * factor;
            }
            return Ok(());
        }
    }
    if let Some((_, stand_in, w)) = AU_SUBSTITUTES.iter().find(|(au, _, _)| *au == name) {
        return add_channel_weight(channels, stand_in, weight * w, weights);
    }
    Err(UnknownChannel { name: name.into() })
}

/// Per-channel weights of an emotion at `intensity`.
pub fn emotion_weights(
    channels: &[String],
    preset: &EmotionPreset,
    intensity: f32,
) -> Result<Vec<f32>, UnknownChannel> {
    let mut weights = vec![0.0; channels.len()];
    for (name, w) in preset.weights {
        add_channel_weight(channels, name, w * intensity, &mut weights)?;
    }
    Ok(weights)
}

/// What one of VRM's preset expressions is made of.
#[derive(Clone, Copy, Debug)]
pub enum VrmRecipe {
    /// An EMFACS emotion ([`EMOTIONS`]) at full intensity.
    Emotion(&'static str),
    /// Shapes (ICT-FaceKit spelling; found in any spelling) and weights.
    Shapes(&'static [(&'static str, f32)]),
}

/// VRM 1.0's preset expressions (VRM 0.x's preset name beside it, `None`
/// where 0.x has none) and what movemap binds each to. Emotions are the
/// EMFACS prototypes `--emotion` uses; `relaxed` (content) is a soft smile
/// with the lids a quarter down; the visemes follow the mouth shapes of each
/// vowel: `aa` the jaw well open, `ih` a little open and stretched wide,
/// `ou` puckered, `ee` stretched with a slight smile, `oh` funnelled and
/// half open; `lookLeft` is the avatar's own left (its left eye out, its
/// right eye in); `neutral` binds nothing.
pub const VRM_PRESETS: [(&str, Option<&str>, VrmRecipe); 18] = [
    ("happy", Some("joy"), VrmRecipe::Emotion("happiness")),
    ("angry", Some("angry"), VrmRecipe::Emotion("anger")),
    ("sad", Some("sorrow"), VrmRecipe::Emotion("sadness")),
    ("surprised", None, VrmRecipe::Emotion("surprise")),
    (
        "relaxed",
        Some("fun"),
        VrmRecipe::Shapes(&[
            ("mouthSmile_L", 0.4),
            ("mouthSmile_R", 0.4),
            ("eyeBlink_L", 0.25),
            ("eyeBlink_R", 0.25),
        ]),
    ),
    ("aa", Some("a"), VrmRecipe::Shapes(&[("jawOpen", 0.8)])),
    (
        "ih",
        Some("i"),
        VrmRecipe::Shapes(&[
            ("jawOpen", 0.25),
            ("mouthStretch_L", 0.5),
            ("mouthStretch_R", 0.5),
        ]),
    ),
    (
        "ou",
        Some("u"),
        VrmRecipe::Shapes(&[("mouthPucker", 0.9), ("jawOpen", 0.2)]),
    ),
    (
        "ee",
        Some("e"),
        VrmRecipe::Shapes(&[
            ("jawOpen", 0.15),
            ("mouthStretch_L", 0.7),
            ("mouthStretch_R", 0.7),
            ("mouthSmile_L", 0.2),
            ("mouthSmile_R", 0.2),
        ]),
    ),
    (
        "oh",
        Some("o"),
        VrmRecipe::Shapes(&[("mouthFunnel", 0.8), ("jawOpen", 0.4)]),
    ),
    (
        "blink",
        Some("blink"),
        VrmRecipe::Shapes(&[("eyeBlink_L", 1.0), ("eyeBlink_R", 1.0)]),
    ),
    (
        "blinkLeft",
        Some("blink_l"),
        VrmRecipe::Shapes(&[("eyeBlink_L", 1.0)]),
    ),
    (
        "blinkRight",
        Some("blink_r"),
        VrmRecipe::Shapes(&[("eyeBlink_R", 1.0)]),
    ),
    (
        "lookUp",
        Some("lookup"),
        VrmRecipe::Shapes(&[("eyeLookUp_L", 1.0), ("eyeLookUp_R", 1.0)]),
    ),
    (
        "lookDown",
        Some("lookdown"),
        VrmRecipe::Shapes(&[("eyeLookDown_L", 1.0), ("eyeLookDown_R", 1.0)]),
    ),
    (
        "lookLeft",
        Some("lookleft"),
        VrmRecipe::Shapes(&[("eyeLookOut_L", 1.0), ("eyeLookIn_R", 1.0)]),
    ),
    (
        "lookRight",
        Some("lookright"),
        VrmRecipe::Shapes(&[("eyeLookIn_L", 1.0), ("eyeLookOut_R", 1.0)]),
    ),
    ("neutral", Some("neutral"), VrmRecipe::Shapes(&[])),
];

/// One VRM preset as weights of a rig's channels.
pub struct VrmPreset {
    /// VRM 1.0's name (`happy`).
    pub name: &'static str,
    /// VRM 0.x's preset name (`joy`), where it has one.
    pub name_0x: Option<&'static str>,
    /// (channel index, weight 0..1), weights above zero; or the channel missing.
    pub binds: Result<Vec<(usize, f32)>, UnknownChannel>,
}

/// Each VRM preset ([`VRM_PRESETS`]) as weights of `channels`.
pub fn vrm_presets(channels: &[String]) -> Vec<VrmPreset> {
    VRM_PRESETS
        .iter()
        .map(|&(name, name_0x, recipe)| {
            let weights = match recipe {
                VrmRecipe::Emotion(name) => {
                    let preset = emotion(name).expect("a listed emotion");
                    emotion_weights(channels, preset, 1.0)
                }
                VrmRecipe::Shapes(shapes) => {
                    let mut weights = vec![0.0; channels.len()];
                    shapes
                        .iter()
                        .try_for_each(|(s, w)| add_channel_weight(channels, s, *w, &mut weights))
                        .map(|()| weights)
                }
            };
            let binds = weights.map(|w| {
                w.into_iter()
                    .enumerate()
                    .filter(|(_, w)| *w > 0.0)
                    .map(|(k, w)| (k, w.min(1.0)))
                    .collect()
            });
            VrmPreset {
                name,
                name_0x,
                binds,
            }
        })
        .collect()
}

/// The perfect-sync name of a channel: ARKit's shape in Unity's UpperCamel
/// spelling (`EyeBlinkLeft`), for a channel that is one of ARKit's 52.
pub fn perfect_sync_name(channel: &str) -> Option<String> {
    let Some(crate::arkit::ShapeName::Shape(key)) = crate::arkit::parse_shape_name(channel) else {
        return None;
    };
    if !crate::arkit::ARKIT_SHAPES.contains(&key) {
        return None;
    }
    let name = key.arkit_name();
    let mut chars = name.chars();
    let first = chars.next()?;
    Some(first.to_ascii_uppercase().to_string() + chars.as_str())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shapes_only() -> Vec<String> {
        let mut names: Vec<String> = ICT_AU_CHANNELS
            .iter()
            .flat_map(|c| c.shapes.iter().map(|s| s.to_string()))
            .collect();
        names.sort();
        names.dedup();
        names
    }

    #[test]
    fn vrm_names_find_the_same_emotions() {
        for (alias, preset) in EMOTION_ALIASES {
            assert_eq!(emotion(alias).map(|e| e.name), Some(preset), "{alias}");
            assert!(emotion(preset).is_some(), "{preset} is a preset");
        }
        assert_eq!(emotion("Happy").map(|e| e.name), Some("happiness"));
        assert!(emotion("glad").is_none());
    }

    #[test]
    fn vrm_presets_bind_an_arkit_rig() {
        let channels: Vec<String> = crate::arkit::ARKIT_SHAPES
            .iter()
            .map(|k| k.arkit_name())
            .collect();
        let presets = vrm_presets(&channels);
        assert_eq!(presets.len(), 18);
        for preset in &presets {
            let binds = preset
                .binds
                .as_ref()
                .unwrap_or_else(|e| panic!("{}: {e}", preset.name));
            assert_eq!(
                binds.is_empty(),
                preset.name == "neutral",
                "{}",
                preset.name
            );
        }
        // Sadness's AU1 reaches ARKit's one browInnerUp, half from each ICT side.
        let sad = presets.iter().find(|p| p.name == "sad").expect("sad");
        let brow = channels
            .iter()
            .position(|c| c == "browInnerUp")
            .expect("brow");
        let w = sad
            .binds
            .as_ref()
            .expect("binds")
            .iter()
            .find(|(k, _)| *k == brow)
            .map(|(_, w)| *w);
        assert_eq!(w, Some(1.0));
        assert_eq!(
            perfect_sync_name("eyeBlink_L").as_deref(),
            Some("EyeBlinkLeft")
        );
        assert_eq!(perfect_sync_name("jawOpen").as_deref(), Some("JawOpen"));
        assert_eq!(
            perfect_sync_name("browInnerUp_L"),
            None,
            "not one of ARKit's 52"
        );
    }

    #[test]
    fn shapes_are_found_in_any_spelling() {
        let channels: Vec<String> = ["mouthSmileRight", "jawOpen"].map(String::from).to_vec();
        let mut weights = vec![0.0; 2];
        add_channel_weight(&channels, "mouthSmile_R", 0.5, &mut weights).expect("ICT spelling");
        assert_eq!(weights, [0.5, 0.0]);
        assert!(add_channel_weight(&channels, "mouthSmile_L", 0.5, &mut weights).is_err());
    }

    #[test]
    fn every_preset_resolves_on_shapes_and_on_au_channels() {
        let shapes = shapes_only();
        let mut both = shapes.clone();
        both.extend(ICT_AU_CHANNELS.iter().map(|c| c.name.to_string()));
        for preset in &EMOTIONS {
            for channels in [&shapes, &both] {
                let w = emotion_weights(channels, preset, 0.8).expect(preset.name);
                assert!(w.iter().any(|&x| x > 0.0), "{}", preset.name);
                assert!(w.iter().all(|&x| (0.0..=1.6).contains(&x)));
            }
        }
        // Happiness on shapes: both smiles and both cheek squints at 0.8.
        let w = emotion_weights(&shapes, emotion("Happiness").expect("preset"), 0.8).expect("w");
        for s in [
            "mouthSmile_L",
            "mouthSmile_R",
            "cheekSquint_L",
            "cheekSquint_R",
        ] {
            let k = shapes.iter().position(|c| c == s).expect(s);
            assert!((w[k] - 0.8).abs() < 1e-6, "{s}");
        }
        assert_eq!(w.iter().filter(|&&x| x > 0.0).count(), 4);
        // Surprise's AU26 stands in as half a jaw opening.
        let w = emotion_weights(&both, emotion("surprise").expect("preset"), 1.0).expect("w");
        let k = both.iter().position(|c| c == "AU27").expect("AU27");
        assert!((w[k] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn letters_and_unknown_names() {
        assert_eq!(intensity_of_letter('b'), Some(0.4));
        assert_eq!(intensity_of_letter('E'), Some(1.0));
        assert_eq!(intensity_of_letter('F'), None);
        let mut w = vec![0.0; 1];
        assert!(add_channel_weight(&["jawOpen".into()], "AU99", 1.0, &mut w).is_err());
        add_channel_weight(&["jawOpen".into()], "AU27", 0.5, &mut w).expect("AU27 via jawOpen");
        assert_eq!(w, vec![0.5]);
    }
}
