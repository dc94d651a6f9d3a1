//! How far a target's head is turned from the reference's frontal pose,
//! from the anchors: each face's feature anchors (eyes, brows, nose, lips;
//! not the contour, which lies on silhouettes) are lifted onto its own
//! frontal depth and the rotation between the two point sets is fitted
//! (Umeyama, with scale). A head that does not face +z gets a bad rig from
//! a frontal map, so the front ends warn past a few degrees.

use glam::{DVec2, Vec2, Vec3};

use super::anchors::{AnchorPairs, FEATURE_GROUPS};
use crate::maps::{sample_bilinear, ScanDepth};
use crate::{MapFrame, MovementMaps, Similarity};

/// The head's rotation relative to the reference's, in degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadRotation {
    /// The whole rotation's angle.
    pub angle_deg: f64,
    /// About the vertical axis (turning left or right).
    pub yaw_deg: f64,
    /// About the horizontal axis (nodding).
    pub pitch_deg: f64,
    /// About the view axis (tilting).
    pub roll_deg: f64,
    /// Anchors it was fitted on.
    pub anchors: usize,
}

impl HeadRotation {
    /// Past these, a head counts as turned: yaw and roll 10°, pitch 20°
    /// (pitch trades depth against height, so the two faces' shapes alone
    /// give it several degrees: the bundled MakeHuman head and MediaPipe
    /// face measure 6–11° of pitch facing front).
    pub const LIMITS_DEG: [f64; 3] = [10.0, 20.0, 10.0];

    /// Whether the head is turned past [`HeadRotation::LIMITS_DEG`] (yaw,
    /// pitch, roll).
    pub fn is_turned(&self) -> bool {
        let [yaw, pitch, roll] = Self::LIMITS_DEG;
        self.yaw_deg.abs() > yaw || self.pitch_deg.abs() > pitch || self.roll_deg.abs() > roll
    }
}

/// The rotation from the reference's lifted feature anchors to the
/// target's (`target_depth`: the target's frontal depth image in
/// `target_frame`); `None` with fewer than 6 anchors that both faces' depth
/// holds.
pub fn head_rotation(
    maps: &MovementMaps,
    pairs: &AnchorPairs,
    target_frame: &MapFrame,
    target_depth: &ScanDepth,
) -> Option<HeadRotation> {
    let lift = |frame: &MapFrame, p: DVec2, z: f32| -> Option<Vec3> {
        Some(frame.model_from_pixel_point(p.as_vec2())?.extend(z))
    };
    let (mut from, mut to) = (Vec::new(), Vec::new());
    for ((name, r), t) in pairs.names.iter().zip(&pairs.reference).zip(&pairs.target) {
        let group = name.split('.').next().unwrap_or_default();
        if !FEATURE_GROUPS.contains(&group) {
            continue;
        }
        let rz = sample_bilinear(maps.frame.size_px, &maps.covered, &maps.depth, r.as_vec2());
        let tz = target_depth.sample(Vec2::new(t.x as f32, t.y as f32));
        let _: &DVec2 = t;
        if let (Some(rz), Some(tz)) = (rz, tz) {
            if let (Some(a), Some(b)) = (lift(&maps.frame, *r, rz), lift(target_frame, *t, tz)) {
                from.push(a);
                to.push(b);
            }
        }
    }
    if from.len() < 6 {
        return None;
    }
    let (fit, _) = Similarity::fit(&from, &to, true)?;
    let r = fit.rotation;
    let angle = ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos();
    // Yaw about y, pitch about x, roll about z (R = Ry · Rx · Rz).
    let yaw = r.z_axis.x.atan2(r.z_axis.z);
    let pitch = (-r.z_axis.y).clamp(-1.0, 1.0).asin();
    let roll = r.x_axis.y.atan2(r.y_axis.y);
    Some(HeadRotation {
        angle_deg: angle.to_degrees(),
        yaw_deg: yaw.to_degrees(),
        pitch_deg: pitch.to_degrees(),
        roll_deg: roll.to_degrees(),
        anchors: from.len(),
    })
}
