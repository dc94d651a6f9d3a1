//! The target face's yaw and roll against the reference's, from a lookup's
//! dense correspondence, by which every movement is turned (beyond the
//! paper, whose maps move a face as the reference faces).
//!
//! A face modelled a few degrees off the reference's pose gets the
//! reference's movements in the reference's directions: a jaw that drops
//! straight down on a face turned 3° is 5 % off its own. The surface lookups
//! pair each matched target vertex with a reference point, the map lookup
//! each sampled vertex with the point of the maps' surface it samples (its
//! pixel and depth); the rotation of
//! the similarity fitted to those pairs (Umeyama) is the face's turn. Only
//! its yaw (about y) and roll (about z) are used: they move the face's plane
//! of symmetry, which the two faces' shapes do not (faces are symmetric),
//! while its pitch (about x) trades depth against height and is as much the
//! face's shape as its pose: the eight evaluation people made in the
//! reference's exact pose measure −4.9° to +3.5° of pitch this way, and
//! turning their movements by it cost them up to 1.1 points; yaw and roll alone moved the people's medians
//! by −0.5 points (docs/rig-accuracy-people.md: the dev half decided, the
//! test half agreed), the untouched people's by at most +0.2.

use glam::{DMat3, DQuat, EulerRot, Mat3, Vec3};

use crate::Similarity;

/// Largest yaw or roll turned by: past it the correspondence is more likely
/// wrong than the face so turned (the front ends warn of a turned head past
/// 10°, [`crate::align::pose::HeadRotation::LIMITS_DEG`]).
pub const MAX_FACE_TURN_DEG: f64 = 20.0;

/// Fewest pairs a turn is fitted on.
pub const MIN_FACE_TURN_PAIRS: usize = 100;

/// The target face's yaw and roll against the reference's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaceTurn {
    /// About the vertical axis y, degrees (positive: the face turns towards +x).
    pub yaw_deg: f64,
    /// About the view axis z, degrees (counter-clockwise as seen from +z).
    pub roll_deg: f64,
    /// About x, degrees: measured, not used (see the module's notes).
    pub pitch_deg: f64,
    /// Pairs it was fitted on.
    pub pairs: usize,
}

impl FaceTurn {
    /// The turn of the similarity taking `reference[i]` onto `target[i]`
    /// (reference and target model space, each its own unit); `None` with
    /// fewer than [`MIN_FACE_TURN_PAIRS`] pairs, a degenerate fit, or a
    /// yaw or roll past [`MAX_FACE_TURN_DEG`].
    pub fn fit(reference: &[Vec3], target: &[Vec3]) -> Option<FaceTurn> {
        if reference.len() < MIN_FACE_TURN_PAIRS {
            return None;
        }
        let (similarity, _) = Similarity::fit(reference, target, true)?;
        let (yaw, pitch, roll) = DQuat::from_mat3(&similarity.rotation).to_euler(EulerRot::YXZ);
        let turn = FaceTurn {
            yaw_deg: yaw.to_degrees(),
            roll_deg: roll.to_degrees(),
            pitch_deg: pitch.to_degrees(),
            pairs: reference.len(),
        };
        let within = |a: f64| a.is_finite() && a.abs() <= MAX_FACE_TURN_DEG;
        (within(turn.yaw_deg) && within(turn.roll_deg)).then_some(turn)
    }

    /// The rotation movements are turned by: yaw, then roll about the view
    /// axis before it (`Ry · Rz`), no pitch.
    pub fn rotation(&self) -> Mat3 {
        DMat3::from_euler(
            EulerRot::YXZ,
            self.yaw_deg.to_radians(),
            0.0,
            self.roll_deg.to_radians(),
        )
        .as_mat3()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lumpy, asymmetric cloud of points (a face's size, cm).
    fn cloud() -> Vec<Vec3> {
        (0..400)
            .map(|i| {
                let (a, b) = (i as f32 * 0.37, i as f32 * 0.11);
                Vec3::new(
                    7.0 * a.sin(),
                    9.0 * b.cos(),
                    3.0 * (a + b).sin() + 0.2 * a.cos(),
                )
            })
            .collect()
    }

    #[test]
    fn the_yaw_and_roll_of_a_turned_copy_are_found_and_its_pitch_left_out() {
        let reference = cloud();
        let truth = DMat3::from_euler(
            EulerRot::YXZ,
            3f64.to_radians(),
            (-2f64).to_radians(),
            2f64.to_radians(),
        );
        let target: Vec<Vec3> = reference
            .iter()
            .map(|p| (truth * p.as_dvec3() * 10.0).as_vec3() + Vec3::new(1.0, 2.0, 3.0))
            .collect();
        let turn = FaceTurn::fit(&reference, &target).expect("a turn");
        assert!((turn.yaw_deg - 3.0).abs() < 1e-3, "{turn:?}");
        assert!((turn.roll_deg - 2.0).abs() < 1e-3, "{turn:?}");
        assert!((turn.pitch_deg + 2.0).abs() < 1e-3, "{turn:?}");
        assert_eq!(turn.pairs, reference.len());
        // The rotation turns by yaw and roll alone.
        let expected = DMat3::from_euler(EulerRot::YXZ, 3f64.to_radians(), 0.0, 2f64.to_radians());
        let moved = turn.rotation() * Vec3::Y;
        assert!((moved.as_dvec3() - expected * glam::DVec3::Y).length() < 1e-6);
        // The view axis keeps its height: no pitch.
        assert!((turn.rotation() * Vec3::Z).y.abs() < 1e-6);
    }

    #[test]
    fn an_unturned_copy_has_no_turn_and_a_wild_one_is_refused() {
        let reference = cloud();
        let scaled: Vec<Vec3> = reference.iter().map(|p| *p * 0.1).collect();
        let turn = FaceTurn::fit(&reference, &scaled).expect("a turn");
        assert!(turn.yaw_deg.abs() < 1e-4 && turn.roll_deg.abs() < 1e-4);
        assert!((turn.rotation() * Vec3::X - Vec3::X).length() < 1e-6);
        let wild = DMat3::from_rotation_y(40f64.to_radians());
        let turned: Vec<Vec3> = reference
            .iter()
            .map(|p| (wild * p.as_dvec3()).as_vec3())
            .collect();
        assert_eq!(FaceTurn::fit(&reference, &turned), None);
        assert_eq!(FaceTurn::fit(&reference[..50], &scaled[..50]), None);
    }
}
