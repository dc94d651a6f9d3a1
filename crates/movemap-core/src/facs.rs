//! The FACS catalogue (Ekman & Friesen) and the table that builds AU
//! channels from the ICT-FaceKit / ARKit-style shapes.

/// Where on the face an Action Unit acts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FaceRegion {
    /// Brows, lids, cheeks (AU 1–7, 43–46).
    Upper,
    /// Nose, lips, chin, jaw, cheeks below the eyes (AU 9–38).
    Lower,
    /// Eye movements (AU 61–64).
    Eyes,
}

/// One FACS Action Unit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActionUnit {
    /// The AU number, e.g. 12.
    pub number: u16,
    /// The FACS name, e.g. "Lip Corner Puller".
    pub name: &'static str,
    /// Upper face, lower face or eyes.
    pub region: FaceRegion,
}

const fn au(number: u16, name: &'static str, region: FaceRegion) -> ActionUnit {
    ActionUnit {
        number,
        name,
        region,
    }
}

/// The main FACS Action Units (FACS 2002 numbering).
pub const ACTION_UNITS: [ActionUnit; 38] = {
    use FaceRegion::*;
    [
        au(1, "Inner Brow Raiser", Upper),
        au(2, "Outer Brow Raiser", Upper),
        au(4, "Brow Lowerer", Upper),
        au(5, "Upper Lid Raiser", Upper),
        au(6, "Cheek Raiser", Upper),
        au(7, "Lid Tightener", Upper),
        au(9, "Nose Wrinkler", Lower),
        au(10, "Upper Lip Raiser", Lower),
        au(11, "Nasolabial Deepener", Lower),
        au(12, "Lip Corner Puller", Lower),
        au(13, "Sharp Lip Puller", Lower),
        au(14, "Dimpler", Lower),
        au(15, "Lip Corner Depressor", Lower),
        au(16, "Lower Lip Depressor", Lower),
        au(17, "Chin Raiser", Lower),
        au(18, "Lip Pucker", Lower),
        au(20, "Lip Stretcher", Lower),
        au(22, "Lip Funneler", Lower),
        au(23, "Lip Tightener", Lower),
        au(24, "Lip Pressor", Lower),
        au(25, "Lips Part", Lower),
        au(26, "Jaw Drop", Lower),
        au(27, "Mouth Stretch", Lower),
        au(28, "Lip Suck", Lower),
        au(29, "Jaw Thrust", Lower),
        au(30, "Jaw Sideways", Lower),
        au(31, "Jaw Clencher", Lower),
        au(33, "Cheek Blow", Lower),
        au(34, "Cheek Puff", Lower),
        au(35, "Cheek Suck", Lower),
        au(38, "Nostril Dilator", Lower),
        au(43, "Eyes Closed", Upper),
        au(45, "Blink", Upper),
        au(46, "Wink", Upper),
        au(61, "Eyes Turn Left", Eyes),
        au(62, "Eyes Turn Right", Eyes),
        au(63, "Eyes Up", Eyes),
        au(64, "Eyes Down", Eyes),
    ]
};

/// The Action Unit with this number.
pub fn action_unit(number: u16) -> Option<&'static ActionUnit> {
    ACTION_UNITS.iter().find(|a| a.number == number)
}

/// An AU channel made by adding shape channels (at weight 1 each).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AuChannel {
    /// Channel name: `AU12`, or `AU30_L` / `AU30_R` for the two directions of AU30.
    pub name: &'static str,
    /// The AU number.
    pub au: u16,
    /// The shapes whose displacements are added.
    pub shapes: &'static [&'static str],
}

const fn ch(name: &'static str, au: u16, shapes: &'static [&'static str]) -> AuChannel {
    AuChannel { name, au, shapes }
}

/// ICT-FaceKit's table of its shapes' closest FACS units (its README; ICT has
/// no AU23, AU25 or AU26 shape). Left and right are the subject's.
pub const ICT_AU_CHANNELS: [AuChannel; 29] = [
    ch("AU1", 1, &["browInnerUp_L", "browInnerUp_R"]),
    ch("AU2", 2, &["browOuterUp_L", "browOuterUp_R"]),
    ch("AU4", 4, &["browDown_L", "browDown_R"]),
    ch("AU5", 5, &["eyeWide_L", "eyeWide_R"]),
    ch("AU6", 6, &["cheekSquint_L", "cheekSquint_R"]),
    ch("AU7", 7, &["eyeSquint_L", "eyeSquint_R"]),
    ch("AU9", 9, &["noseSneer_L", "noseSneer_R"]),
    ch("AU10", 10, &["mouthShrugUpper"]),
    ch("AU11", 11, &["mouthUpperUp_L", "mouthUpperUp_R"]),
    ch("AU12", 12, &["mouthSmile_L", "mouthSmile_R"]),
    ch("AU14", 14, &["mouthDimple_L", "mouthDimple_R"]),
    ch("AU15", 15, &["mouthFrown_L", "mouthFrown_R"]),
    ch("AU16", 16, &["mouthLowerDown_L", "mouthLowerDown_R"]),
    ch("AU17", 17, &["mouthShrugLower"]),
    ch("AU18", 18, &["mouthPucker"]),
    ch("AU20", 20, &["mouthStretch_L", "mouthStretch_R"]),
    ch("AU22", 22, &["mouthFunnel"]),
    ch("AU24", 24, &["mouthPress_L", "mouthPress_R"]),
    ch("AU27", 27, &["jawOpen"]),
    ch("AU28", 28, &["mouthRollLower", "mouthRollUpper"]),
    ch("AU29", 29, &["jawForward"]),
    ch("AU30_L", 30, &["jawLeft"]),
    ch("AU30_R", 30, &["jawRight"]),
    ch("AU33", 33, &["cheekPuff_L", "cheekPuff_R"]),
    ch("AU45", 45, &["eyeBlink_L", "eyeBlink_R"]),
    ch("AU61", 61, &["eyeLookOut_L", "eyeLookIn_R"]),
    ch("AU62", 62, &["eyeLookOut_R", "eyeLookIn_L"]),
    ch("AU63", 63, &["eyeLookUp_L", "eyeLookUp_R"]),
    ch("AU64", 64, &["eyeLookDown_L", "eyeLookDown_R"]),
];

/// AU channels composed from shape channels by [`ICT_AU_CHANNELS`]: each AU's
/// displacement is the sum of its shapes' displacements. AUs whose shapes
/// are not all in `shapes` are left out and listed in the second result.
pub fn compose_au_channels(
    shapes: &[(String, Vec<glam::Vec3>)],
) -> (Vec<(String, Vec<glam::Vec3>)>, Vec<&'static str>) {
    let mut composed = Vec::new();
    let mut missing = Vec::new();
    for channel in &ICT_AU_CHANNELS {
        let parts: Option<Vec<&Vec<glam::Vec3>>> = channel
            .shapes
            .iter()
            .map(|name| shapes.iter().find(|(n, _)| n == name).map(|(_, d)| d))
            .collect();
        match parts {
            Some(parts) if !parts.is_empty() => {
                let mut sum = parts[0].clone();
                for part in &parts[1..] {
                    for (s, d) in sum.iter_mut().zip(part.iter()) {
                        *s += *d;
                    }
                }
                composed.push((channel.name.to_string(), sum));
            }
            _ => missing.push(channel.name),
        }
    }
    (composed, missing)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_au_channel_names_a_catalogued_unit() {
        for channel in &ICT_AU_CHANNELS {
            assert!(action_unit(channel.au).is_some(), "{}", channel.name);
            assert!(!channel.shapes.is_empty());
        }
        assert_eq!(action_unit(12).map(|a| a.name), Some("Lip Corner Puller"));
        assert_eq!(action_unit(45).map(|a| a.region), Some(FaceRegion::Upper));
    }

    #[test]
    fn composites_add_their_shapes() {
        use glam::Vec3;
        let shapes = vec![
            ("mouthSmile_L".to_string(), vec![Vec3::X, Vec3::ZERO]),
            ("mouthSmile_R".to_string(), vec![Vec3::ZERO, Vec3::Y]),
            ("jawOpen".to_string(), vec![Vec3::Z, Vec3::Z]),
        ];
        let (composed, missing) = compose_au_channels(&shapes);
        let names: Vec<&str> = composed.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["AU12", "AU27"]);
        assert_eq!(composed[0].1, vec![Vec3::X, Vec3::Y]);
        assert_eq!(missing.len(), ICT_AU_CHANNELS.len() - 2);
    }
}
