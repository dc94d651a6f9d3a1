//! The head's other parts (issue 16): what eyes, teeth, tongue, lashes and
//! brows do when the rigged skin moves.
//!
//! The maps hold the skin's movement alone. A character's other head parts
//! take theirs from the skin's rig, channel by channel:
//! - [`PartRole::Follow`] (lashes, brows, other shells on the skin): each
//!   vertex moves as the closest point of the skin (barycentric over the
//!   skin triangle), so a lash stays on its lid;
//! - [`PartRole::Jaw`] (lower teeth, tongue): for the jaw's
//!   channels (`jawOpen`, `jawLeft`, `jawRight`, `jawForward`, AU26, AU27,
//!   AU29, AU30), the rigid motion that best carries the chin's skin to
//!   where the rig puts it (a turn about the jaw's hinge axis, then a
//!   translation: [`jaw_motion`]), applied to the whole part; still for the
//!   rest;
//! - [`PartRole::Mouth`] (a mouth cavity, or socket): its floor moves with
//!   the jaw and its roof stays: each vertex takes the jaw's rigid motion
//!   weighted by its height against the mouth line ([`cavity_weight`]);
//! - [`PartRole::Eye`]: for its side's `eyeLook*` channels, a turn about the
//!   eyeball's own centre by [`crate::arkit::EYE_LOOK_FULL_DEG`] (the angle a
//!   full weight stands for where movemap reads eye angles); still for the
//!   rest (an eyeball does not move when the lids blink);
//! - [`PartRole::Skull`] (upper teeth) and [`PartRole::Still`]: no movement.
//!
//! Positions are scene space: y up, the face towards +z, x to the subject's
//! left (ARCHITECTURE.md), in any one unit.

use glam::{Quat, Vec3};

use crate::arkit::{parse_shape_name, ShapeName, Side, EYE_LOOK_FULL_DEG};
use crate::mesh::VertexDeltas;
use crate::rig::surface::SurfaceLookup;
use crate::similarity::Similarity;

/// What a head part does when the face moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PartRole {
    /// Rigged from the maps.
    Skin,
    /// Follows the closest point of the skin (lashes, brows, shells).
    Follow,
    /// Moves rigidly with the jaw (lower teeth, tongue).
    Jaw,
    /// Stays with the skull (upper teeth).
    Skull,
    /// A mouth cavity: its floor moves with the jaw, its roof stays.
    Mouth,
    /// An eyeball: turns for its side's `eyeLook*` channels.
    Eye,
    /// Left alone.
    Still,
}

impl PartRole {
    /// Its name in flags and reports.
    pub fn name(self) -> &'static str {
        match self {
            PartRole::Skin => "skin",
            PartRole::Follow => "follow",
            PartRole::Jaw => "jaw",
            PartRole::Skull => "skull",
            PartRole::Mouth => "mouth",
            PartRole::Eye => "eye",
            PartRole::Still => "still",
        }
    }

    /// The role a flag names.
    pub fn from_name(name: &str) -> Option<PartRole> {
        [
            PartRole::Skin,
            PartRole::Follow,
            PartRole::Jaw,
            PartRole::Skull,
            PartRole::Mouth,
            PartRole::Eye,
            PartRole::Still,
        ]
        .into_iter()
        .find(|r| r.name().eq_ignore_ascii_case(name.trim()))
    }
}

/// How a channel moves the parts that are not skin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ChannelMotion {
    /// A jaw shape: jaw parts move rigidly with the chin.
    Jaw,
    /// An eye turn of one side's eye: yaw (positive towards the subject's
    /// left) and pitch (positive up), degrees.
    EyeLook {
        /// Whose eye.
        side: Side,
        /// Degrees towards the subject's left.
        yaw_deg: f32,
        /// Degrees up.
        pitch_deg: f32,
    },
    /// Anything else: only followers move.
    Skin,
}

/// How the channel called `name` (any spelling of
/// [`crate::arkit::parse_shape_name`], or a FACS AU channel) moves the
/// other parts.
pub fn channel_motion(name: &str) -> ChannelMotion {
    if matches!(
        name.trim().to_ascii_uppercase().as_str(),
        "AU26" | "AU27" | "AU29" | "AU30_L" | "AU30_R"
    ) {
        return ChannelMotion::Jaw;
    }
    let Some(ShapeName::Shape(key)) = parse_shape_name(name) else {
        return ChannelMotion::Skin;
    };
    if matches!(key.base, "jawOpen" | "jawLeft" | "jawRight" | "jawForward") {
        return ChannelMotion::Jaw;
    }
    let Some(side) = key.side else {
        return ChannelMotion::Skin;
    };
    let full = EYE_LOOK_FULL_DEG;
    // Looking out turns the left eye towards the subject's left, the right
    // eye towards the subject's right.
    let out = match side {
        Side::Left => full,
        Side::Right => -full,
    };
    let (yaw_deg, pitch_deg) = match key.base {
        "eyeLookOut" => (out, 0.0),
        "eyeLookIn" => (-out, 0.0),
        "eyeLookUp" => (0.0, full),
        "eyeLookDown" => (0.0, -full),
        _ => return ChannelMotion::Skin,
    };
    ChannelMotion::EyeLook {
        side,
        yaw_deg,
        pitch_deg,
    }
}

/// The eye's turn: yaw about +y, then pitch, as [`crate::arkit::head_rotation`] turns a head.
pub fn eye_rotation(yaw_deg: f32, pitch_deg: f32) -> Quat {
    (Quat::from_rotation_y(yaw_deg.to_radians()) * Quat::from_rotation_x(-pitch_deg.to_radians()))
        .normalize()
}

/// The skin as rigged, from which the other parts move.
pub struct SkinMotion<'a> {
    /// Skin positions, scene space.
    pub positions: &'a [Vec3],
    /// Skin triangles.
    pub triangles: &'a [[u32; 3]],
    /// The skin vertices of the chin, which carry the jaw (see [`chin_vertices`]).
    pub chin: &'a [u32],
    /// A point on the jaw's hinge axis (the jaw joints', parallel to x).
    pub hinge: Vec3,
    /// Per channel, the skin's displacements.
    pub deltas: &'a [VertexDeltas],
    /// Per channel, its motion ([`channel_motion`] of its name).
    pub motions: &'a [ChannelMotion],
    /// The mouth line, for a cavity's weights ([`cavity_weight`]).
    pub mouth: Option<MouthLine>,
}

/// The line between the mouth's corners: their mean height and their
/// distance (scene units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MouthLine {
    /// The corners' mean height.
    pub y: f32,
    /// The distance between the corners.
    pub width: f32,
}

/// How far below the mouth line (in mouth widths) a cavity moves wholly
/// with the jaw; above it, its share of the jaw's motion falls by a factor
/// e every [`CAVITY_FALL_WIDTHS`]. Read off ICT-FaceKit's mouth socket under
/// `jawOpen` (the only cavity with its true movement at hand) against the
/// mouth line the detector finds on it: its share is 0.6 at 0.1 mouth
/// widths below the line, 0.4 at the line, 0.21, 0.14, 0.09 and 0.04 at
/// 0.1 to 0.4 widths above it.
pub const CAVITY_FLOOR_WIDTHS: f32 = -0.2;
/// See [`CAVITY_FLOOR_WIDTHS`].
pub const CAVITY_FALL_WIDTHS: f32 = 0.2;

/// The share of the jaw's motion a cavity vertex at height `y` takes: 1 at
/// [`CAVITY_FLOOR_WIDTHS`] below the mouth line and lower, falling by e
/// every [`CAVITY_FALL_WIDTHS`] above that.
pub fn cavity_weight(y: f32, mouth: MouthLine) -> f32 {
    let width = mouth.width.max(f32::EPSILON);
    let rel = (y - mouth.y) / width;
    (-(rel - CAVITY_FLOOR_WIDTHS).max(0.0) / CAVITY_FALL_WIDTHS).exp()
}

/// How far a skin cavity reaches from the mouth's middle, in mouth widths:
/// sideways, below the mouth line and above it. Above, the nostrils begin
/// (0.46 widths up on ICT-FaceKit), whose insides must not follow the jaw.
pub const SKIN_CAVITY_REACH_WIDTHS: [f32; 3] = [0.75, 0.8, 0.45];

/// How deep behind the lips' front (in mouth widths) a hidden skin vertex
/// begins to move as a cavity, and from where it moves wholly as one.
/// Nearer the front (the lips' inner faces, the cavity's mouth) the maps'
/// fill from the lips is the better guess: on ICT-FaceKit's head with its
/// mouth socket as part of the skin, under `jawOpen`, the fill was nearer
/// the truth less than 0.3 mouth widths deep (0.4 against 4.8 mm at 0.1,
/// 8.7 against 10.7 mm at 0.2) and the cavity's motion deeper (9.6 against
/// 17.8 mm at 0.3, 6.1–7.9 against 10.5–18.8 mm beyond).
pub const SKIN_CAVITY_DEPTH_WIDTHS: [f32; 2] = [0.3, 0.5];

/// Deeper than this behind the lips' front (mouth widths) a hidden vertex
/// is the back of the head or neck, not a cavity: ICT-FaceKit's mouth
/// socket reaches 2.3 mouth widths deep (its throat), the back of its neck
/// at the mouth's height lies 3.5 deep.
pub const SKIN_CAVITY_MAX_DEPTH_WIDTHS: f32 = 2.8;

/// The skin's own mouth cavity (a mouth bag that is part of the skin's
/// mesh, as on artist-made heads): the vertices `hidden` in the frontal
/// view (behind the lips) that lie within [`SKIN_CAVITY_REACH_WIDTHS`] of
/// the mouth's middle `centre_x` on `mouth`, each with how much it moves as
/// a cavity (by its depth behind the lips' front,
/// [`SKIN_CAVITY_DEPTH_WIDTHS`]; the rest is the maps' fill). They take the
/// jaw's motion as a cavity part does ([`cavity_motion`]); the maps cannot
/// see them.
pub fn skin_cavity(
    positions: &[Vec3],
    hidden: &[bool],
    mouth: MouthLine,
    centre_x: f32,
) -> Vec<(u32, f32)> {
    let [side, below, above] = SKIN_CAVITY_REACH_WIDTHS.map(|r| r * mouth.width);
    // The lips' front: the frontmost skin about the mouth line's middle half.
    let front = positions
        .iter()
        .filter(|p| {
            (p.x - centre_x).abs() <= 0.5 * mouth.width
                && (p.y - mouth.y).abs() <= 0.3 * mouth.width
        })
        .map(|p| p.z)
        .fold(f32::NEG_INFINITY, f32::max);
    if !front.is_finite() {
        return Vec::new();
    }
    let [near, deep] = SKIN_CAVITY_DEPTH_WIDTHS.map(|d| d * mouth.width);
    positions
        .iter()
        .zip(hidden)
        .enumerate()
        .filter(|(_, (p, hidden))| {
            **hidden
                && (p.x - centre_x).abs() <= side
                && p.y >= mouth.y - below
                && p.y <= mouth.y + above
        })
        .filter_map(|(v, (p, _))| {
            let depth = front - p.z;
            if depth > SKIN_CAVITY_MAX_DEPTH_WIDTHS * mouth.width {
                return None;
            }
            let t = ((depth - near) / (deep - near)).clamp(0.0, 1.0);
            let share = t * t * (3.0 - 2.0 * t);
            (share > 0.0).then_some((v as u32, share))
        })
        .collect()
}

/// For each jaw channel, the skin `cavity` vertices' displacements moved
/// towards the jaw's rigid motion times [`cavity_weight`], by each one's
/// share (a channel whose chin gives no rigid fit is left as it is).
pub fn cavity_motion(skin: &SkinMotion, cavity: &[(u32, f32)]) -> Vec<VertexDeltas> {
    skin.deltas
        .iter()
        .zip(skin.motions)
        .map(|(deltas, motion)| match (motion, skin.mouth) {
            (ChannelMotion::Jaw, Some(mouth)) => {
                cavity_channel(skin.positions, skin.chin, skin.hinge, mouth, cavity, deltas)
                    .unwrap_or_else(|| deltas.clone())
            }
            _ => deltas.clone(),
        })
        .collect()
}

/// One jaw channel's `deltas` over the skin at `positions` with its
/// `cavity` moved as [`cavity_motion`] moves it; `None` where the `chin`
/// gives no rigid fit or there is no cavity.
pub fn cavity_channel(
    positions: &[Vec3],
    chin: &[u32],
    hinge: Vec3,
    mouth: MouthLine,
    cavity: &[(u32, f32)],
    deltas: &VertexDeltas,
) -> Option<VertexDeltas> {
    if cavity.is_empty() {
        return None;
    }
    let (rigid, _) = jaw_motion(positions, chin, deltas, hinge)?;
    let mut dense: Vec<Vec3> = deltas.iter().collect();
    for &(v, share) in cavity {
        let p = positions[v as usize];
        let jaw = (rigid.transform_point(p) - p) * cavity_weight(p.y, mouth);
        let fill = dense[v as usize];
        dense[v as usize] = fill + (jaw - fill) * share;
    }
    Some(VertexDeltas::keeping_longer_than(&dense, 0.0))
}

/// Where a follower's vertices lie on the skin: the closest skin point of
/// each (within `max_distance`; farther vertices stay still).
pub struct Followers {
    lookup: SurfaceLookup,
    points: Vec<Option<crate::rig::surface::SurfacePoint>>,
}

impl Followers {
    /// Finds the closest skin point of each of `part`'s vertices.
    pub fn new(skin: &SkinMotion, part: &[Vec3], max_distance: f32) -> Followers {
        let cell = (max_distance / 4.0).max(f32::MIN_POSITIVE);
        // Only the skin within reach of the part (a body's skin is mostly far).
        let (lo, hi) = part.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        let (lo, hi) = (
            lo - Vec3::splat(max_distance),
            hi + Vec3::splat(max_distance),
        );
        let near: Vec<[u32; 3]> = skin
            .triangles
            .iter()
            .copied()
            .filter(|t| {
                t.iter().any(|&v| {
                    let p = skin.positions[v as usize];
                    p.cmpge(lo).all() && p.cmple(hi).all()
                })
            })
            .collect();
        let lookup = SurfaceLookup::new(skin.positions, &near, cell);
        // Any facing: a lash's closest skin point may face any way.
        let normals = vec![Vec3::Z; part.len()];
        let points = lookup.closest_all(part, &normals, max_distance, -2.0);
        Followers { lookup, points }
    }

    /// How many vertices found a skin point.
    pub fn attached(&self) -> usize {
        self.points.iter().flatten().count()
    }

    /// The part's displacements for a channel whose skin moves by `skin_deltas`.
    pub fn deltas(&self, skin_deltas: &VertexDeltas) -> VertexDeltas {
        let dense = skin_deltas.to_dense();
        let values: Vec<Vec3> = self
            .points
            .iter()
            .map(|p| p.map_or(Vec3::ZERO, |p| self.lookup.interpolate(&p, &dense)))
            .collect();
        VertexDeltas::keeping_longer_than(&values, 0.0)
    }
}

/// The chin: skin vertices below the lower lip and above the chin's lowest
/// contour point, within the mouth corners' width, on the front half of the
/// face (`z` above the median of those), from the frontal anchors' lower
/// lip (`lower_lip_y`: its lowest point), the chin's lowest contour point
/// (`chin_y`) and the mouth corners' `x`.
pub fn chin_vertices(
    positions: &[Vec3],
    lower_lip_y: f32,
    chin_y: f32,
    mouth_x: (f32, f32),
) -> Vec<u32> {
    let (x0, x1) = (mouth_x.0.min(mouth_x.1), mouth_x.0.max(mouth_x.1));
    let (y0, y1) = (chin_y.min(lower_lip_y), chin_y.max(lower_lip_y));
    // Copies of one point (a glTF's seam copies) count once in the fit, so
    // the mesh fits as its unsplit source does.
    let mut seen = std::collections::HashSet::new();
    let inside: Vec<u32> = positions
        .iter()
        .enumerate()
        .filter(|(_, p)| p.x >= x0 && p.x <= x1 && p.y >= y0 && p.y <= y1)
        .filter(|(_, p)| seen.insert(p.to_array().map(f32::to_bits)))
        .map(|(v, _)| v as u32)
        .collect();
    if inside.is_empty() {
        return inside;
    }
    let mut z: Vec<f32> = inside.iter().map(|&v| positions[v as usize].z).collect();
    z.sort_by(f32::total_cmp);
    let median = z[z.len() / 2];
    inside
        .into_iter()
        .filter(|&v| positions[v as usize].z >= median)
        .collect()
}

/// The jaw's rigid motion for a channel: a turn about the hinge's axis
/// (parallel to x through `hinge`, where the jaw's joints are) by the angle
/// that best carries the chin's vertices to where `deltas` move them, then
/// the translation left on average (a jaw pushed forward or to a side);
/// with the RMS distance left. A free rigid fit on the chin alone is ill
/// posed (a small patch trades rotation for translation: on the test
/// character it turned the incisors twice as far as the chin moved); the
/// hinge fixes the lever. `None` with fewer than 3 chin vertices.
pub fn jaw_motion(
    positions: &[Vec3],
    chin: &[u32],
    deltas: &VertexDeltas,
    hinge: Vec3,
) -> Option<(Similarity, f64)> {
    if chin.len() < 3 {
        return None;
    }
    let pairs = || {
        chin.iter().map(|&v| {
            let p = positions[v as usize];
            (p, p + deltas.get(v as usize))
        })
    };
    // The angle about x: atan2 of the summed cross and dot products of the
    // (y, z) arms before and after.
    let (mut cross, mut dot) = (0.0f64, 0.0f64);
    for (p, q) in pairs() {
        let (a, b) = ((p - hinge).as_dvec3(), (q - hinge).as_dvec3());
        cross += a.y * b.z - a.z * b.y;
        dot += a.y * b.y + a.z * b.z;
    }
    let angle = cross.atan2(dot);
    let rotation = glam::DMat3::from_rotation_x(angle);
    let h = hinge.as_dvec3();
    let turned = |p: Vec3| h + rotation * (p.as_dvec3() - h);
    let n = chin.len() as f64;
    let shift = pairs()
        .map(|(p, q)| q.as_dvec3() - turned(p))
        .sum::<glam::DVec3>()
        / n;
    let motion = Similarity {
        scale: 1.0,
        rotation,
        translation: h - rotation * h + shift,
    };
    let rms = (pairs()
        .map(|(p, q)| (motion.transform_point(p) - q).as_dvec3().length_squared())
        .sum::<f64>()
        / n)
        .sqrt();
    Some((motion, rms))
}

/// A non-skin part's displacements for every channel of `skin`.
///
/// `eye_side`: which eye an [`PartRole::Eye`] part is (by its centre's side
/// of the face). `followers`: for [`PartRole::Follow`], its attachment.
pub fn part_deltas(
    role: PartRole,
    part: &[Vec3],
    skin: &SkinMotion,
    eye_side: Option<Side>,
    followers: Option<&Followers>,
) -> Vec<VertexDeltas> {
    let n = part.len();
    let still = || VertexDeltas::still(n);
    let centre = eye_centre(part);
    skin.deltas
        .iter()
        .zip(skin.motions)
        .map(|(skin_deltas, motion)| match (role, motion) {
            (PartRole::Follow, _) => followers.map_or_else(still, |f| f.deltas(skin_deltas)),
            (PartRole::Jaw, ChannelMotion::Jaw) => {
                match jaw_motion(skin.positions, skin.chin, skin_deltas, skin.hinge) {
                    Some((rigid, _)) => {
                        let values: Vec<Vec3> =
                            part.iter().map(|&p| rigid.transform_point(p) - p).collect();
                        VertexDeltas::keeping_longer_than(&values, 0.0)
                    }
                    None => still(),
                }
            }
            (PartRole::Mouth, ChannelMotion::Jaw) => {
                match (
                    jaw_motion(skin.positions, skin.chin, skin_deltas, skin.hinge),
                    skin.mouth,
                ) {
                    (Some((rigid, _)), Some(mouth)) => {
                        let values: Vec<Vec3> = part
                            .iter()
                            .map(|&p| (rigid.transform_point(p) - p) * cavity_weight(p.y, mouth))
                            .collect();
                        VertexDeltas::keeping_longer_than(&values, 0.0)
                    }
                    _ => still(),
                }
            }
            (
                PartRole::Eye,
                ChannelMotion::EyeLook {
                    side,
                    yaw_deg,
                    pitch_deg,
                },
            ) if Some(*side) == eye_side => {
                let turn = eye_rotation(*yaw_deg, *pitch_deg);
                let values: Vec<Vec3> = part
                    .iter()
                    .map(|&p| centre + turn * (p - centre) - p)
                    .collect();
                VertexDeltas::keeping_longer_than(&values, 0.0)
            }
            _ => still(),
        })
        .collect()
}

/// An eyeball's centre: the middle of its bounding box (its vertices may
/// crowd the cornea, which would pull a mean forward).
pub fn eye_centre(part: &[Vec3]) -> Vec3 {
    let (lo, hi) = part.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    );
    if lo.is_finite() && hi.is_finite() {
        (lo + hi) * 0.5
    } else {
        Vec3::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(centre: Vec3, radius: f32) -> Vec<Vec3> {
        let mut out = Vec::new();
        for i in 0..8 {
            for j in 0..16 {
                let (t, p) = (
                    std::f32::consts::PI * (i as f32 + 0.5) / 8.0,
                    std::f32::consts::TAU * j as f32 / 16.0,
                );
                out.push(
                    centre + radius * Vec3::new(t.sin() * p.cos(), t.cos(), t.sin() * p.sin()),
                );
            }
        }
        out
    }

    #[test]
    fn channels_are_told_apart_in_every_spelling() {
        assert_eq!(channel_motion("jawOpen"), ChannelMotion::Jaw);
        assert_eq!(channel_motion("AU27"), ChannelMotion::Jaw);
        assert_eq!(channel_motion("jawLeft"), ChannelMotion::Jaw);
        assert_eq!(channel_motion("mouthSmile_L"), ChannelMotion::Skin);
        assert_eq!(channel_motion("eyeBlinkLeft"), ChannelMotion::Skin);
        assert_eq!(
            channel_motion("eyeLookOut_L"),
            ChannelMotion::EyeLook {
                side: Side::Left,
                yaw_deg: EYE_LOOK_FULL_DEG,
                pitch_deg: 0.0
            }
        );
        assert_eq!(
            channel_motion("EyeLookInRight"),
            ChannelMotion::EyeLook {
                side: Side::Right,
                yaw_deg: EYE_LOOK_FULL_DEG,
                pitch_deg: 0.0
            }
        );
    }

    #[test]
    fn an_eye_turns_about_its_centre_towards_its_look() {
        let centre = Vec3::new(0.03, 1.6, 0.1);
        let mut eye = sphere(centre, 0.012);
        eye.push(centre + Vec3::Z * 0.012); // the pupil, straight ahead
        eye.push(centre - Vec3::Z * 0.012);
        let motions = [
            channel_motion("eyeLookOut_L"),
            channel_motion("eyeLookUp_L"),
            channel_motion("eyeLookOut_R"),
        ];
        let skin = SkinMotion {
            positions: &[],
            triangles: &[],
            chin: &[],
            hinge: Vec3::ZERO,
            deltas: &[
                VertexDeltas::still(0),
                VertexDeltas::still(0),
                VertexDeltas::still(0),
            ],
            motions: &motions,
            mouth: None,
        };
        let deltas = part_deltas(PartRole::Eye, &eye, &skin, Some(Side::Left), None);
        // The front of the eye (largest z) looks towards +x for Out, +y for Up.
        let front = eye
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.z.total_cmp(&b.1.z))
            .map(|(v, _)| v)
            .expect("points");
        let gaze = |d: &VertexDeltas| (eye[front] + d.get(front) - centre).normalize();
        let before = (eye[front] - centre).normalize();
        let out = gaze(&deltas[0]);
        assert!(out.x > before.x + 0.3, "{before} → {out}");
        let angle = before.angle_between(out).to_degrees();
        assert!((angle - EYE_LOOK_FULL_DEG).abs() < 0.1, "{angle}");
        assert!(gaze(&deltas[1]).y > before.y + 0.3);
        // Every vertex keeps its distance from the centre; the other eye's look is still.
        for (p, d) in eye.iter().zip(deltas[0].iter()) {
            assert!(((*p + d - centre).length() - (*p - centre).length()).abs() < 1e-5);
        }
        assert_eq!(deltas[2].moving_count(), 0);
    }

    #[test]
    fn jaw_parts_move_rigidly_with_the_chin_only_for_jaw_channels() {
        // A chin patch turned 10 degrees about an axis through the ears.
        let hinge = Vec3::new(0.0, 1.6, -0.02);
        let turn = Quat::from_rotation_x(10f32.to_radians());
        let chin: Vec<Vec3> = (0..30)
            .map(|k| {
                Vec3::new(
                    -0.02 + 0.002 * (k % 10) as f32,
                    1.52 + 0.005 * (k / 10) as f32,
                    0.08 + 0.001 * (k % 3) as f32,
                )
            })
            .collect();
        let moved: Vec<Vec3> = chin
            .iter()
            .map(|&p| hinge + turn * (p - hinge) - p)
            .collect();
        let ids: Vec<u32> = (0..chin.len() as u32).collect();
        let motions = [channel_motion("jawOpen"), channel_motion("mouthSmile_L")];
        let deltas = [
            VertexDeltas::dense(moved.clone()),
            VertexDeltas::dense(moved),
        ];
        let skin = SkinMotion {
            positions: &chin,
            triangles: &[],
            chin: &ids,
            hinge,
            deltas: &deltas,
            motions: &motions,
            mouth: None,
        };
        let teeth = sphere(Vec3::new(0.0, 1.54, 0.06), 0.01);
        let out = part_deltas(PartRole::Jaw, &teeth, &skin, None, None);
        for (p, d) in teeth.iter().zip(out[0].iter()) {
            let truth = hinge + turn * (*p - hinge) - *p;
            assert!((d - truth).length() < 1e-5, "{d} vs {truth}");
        }
        assert_eq!(out[1].moving_count(), 0, "a smile does not move the jaw");
        assert!(part_deltas(PartRole::Skull, &teeth, &skin, None, None)
            .iter()
            .all(|d| d.moving_count() == 0));
        // A cavity from below the mouth line to above it: its floor moves
        // as the jaw, its roof stays, and between the share falls with
        // height; without a mouth line it stays.
        let mouth = MouthLine {
            y: 1.56,
            width: 0.05,
        };
        let cavity: Vec<Vec3> = (0..=90)
            .map(|k| Vec3::new(0.0, 1.53 + 0.001 * k as f32, 0.05))
            .collect();
        assert!(part_deltas(PartRole::Mouth, &cavity, &skin, None, None)
            .iter()
            .all(|d| d.moving_count() == 0));
        let skin = SkinMotion {
            mouth: Some(mouth),
            ..skin
        };
        let out = part_deltas(PartRole::Mouth, &cavity, &skin, None, None);
        let mut last = f32::INFINITY;
        for (p, d) in cavity.iter().zip(out[0].iter()) {
            let jaw = hinge + turn * (*p - hinge) - *p;
            let rel = (p.y - mouth.y) / mouth.width;
            let share = d.length() / jaw.length();
            if rel <= CAVITY_FLOOR_WIDTHS {
                assert!((d - jaw).length() < 1e-5, "floor at {rel}: {d} vs {jaw}");
            }
            if rel >= CAVITY_FLOOR_WIDTHS + 4.0 * CAVITY_FALL_WIDTHS {
                assert!(share < 0.02, "roof at {rel}: {share}");
            }
            assert!(share <= last + 1e-4, "the share falls with height");
            last = share;
        }
        assert_eq!(out[1].moving_count(), 0);
    }

    #[test]
    fn a_cavity_in_the_skin_moves_with_the_jaw_by_depth_and_height() {
        // Skin points on a column at the mouth's middle: the lips' front at
        // z = 0.1, then deeper; one hidden point beside the mouth, one above
        // the reach (a nostril), one as deep as the back of the head.
        let mouth = MouthLine {
            y: 1.56,
            width: 0.05,
        };
        let at =
            |x: f32, y: f32, depth_widths: f32| Vec3::new(x, y, 0.1 - depth_widths * mouth.width);
        let positions = vec![
            at(0.0, 1.56, 0.0),  // 0: the lips' front, visible
            at(0.0, 1.56, 0.1),  // 1: just behind the lips: the fill
            at(0.0, 1.55, 0.4),  // 2: half way in
            at(0.0, 1.54, 1.0),  // 3: deep, below the line
            at(0.06, 1.55, 1.0), // 4: beyond the reach sideways
            at(0.0, 1.60, 1.0),  // 5: above the reach (0.8 widths up)
            at(0.0, 1.55, 3.5),  // 6: the back of the head
        ];
        let hidden = [false, true, true, true, true, true, true];
        let cavity = skin_cavity(&positions, &hidden, mouth, 0.0);
        let ids: Vec<u32> = cavity.iter().map(|(v, _)| *v).collect();
        assert_eq!(ids, [2, 3], "{cavity:?}");
        assert!(
            (cavity[0].1 - 0.5).abs() < 1e-4,
            "half way: {}",
            cavity[0].1
        );
        assert_eq!(cavity[1].1, 1.0);
        // jawOpen as a turn about a hinge carried by a chin; the cavity's
        // points move as the jaw times their height's share, the rest keep
        // the fill they had.
        let hinge = Vec3::new(0.0, 1.6, -0.02);
        let turn = Quat::from_rotation_x(10f32.to_radians());
        let mut all = positions.clone();
        let chin: Vec<u32> = (0..30u32)
            .map(|k| {
                all.push(Vec3::new(
                    -0.02 + 0.002 * (k % 10) as f32,
                    1.52 + 0.005 * (k / 10) as f32,
                    0.08 + 0.001 * (k % 3) as f32,
                ));
                positions.len() as u32 + k
            })
            .collect();
        let jaw = |p: Vec3| hinge + turn * (p - hinge) - p;
        let fill = Vec3::new(0.0, -0.001, 0.0);
        let dense: Vec<Vec3> = (0..all.len())
            .map(|v| {
                if v < positions.len() {
                    fill
                } else {
                    jaw(all[v])
                }
            })
            .collect();
        let deltas = [
            VertexDeltas::dense(dense.clone()),
            VertexDeltas::dense(dense),
        ];
        let motions = [channel_motion("jawOpen"), channel_motion("mouthSmile_L")];
        let skin = SkinMotion {
            positions: &all,
            triangles: &[],
            chin: &chin,
            hinge,
            deltas: &deltas,
            motions: &motions,
            mouth: Some(mouth),
        };
        let out = cavity_motion(&skin, &cavity);
        for v in [0, 1, 4, 5, 6] {
            assert!(
                (out[0].get(v) - fill).length() < 1e-7,
                "vertex {v} keeps its fill"
            );
        }
        let deep = all[3];
        let expected = jaw(deep) * cavity_weight(deep.y, mouth);
        assert!((out[0].get(3) - expected).length() < 1e-5);
        let half = all[2];
        let expected = fill + (jaw(half) * cavity_weight(half.y, mouth) - fill) * 0.5;
        assert!((out[0].get(2) - expected).length() < 1e-5);
        assert_eq!(out[1], deltas[1], "a smile keeps the fill");
    }

    #[test]
    fn followers_move_as_the_skin_point_under_them() {
        // A skin quad moving up at one edge; a lash floating 1 mm in front.
        let skin_positions = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let triangles = [[0, 1, 2], [0, 2, 3]];
        let deltas = [VertexDeltas::dense(vec![
            Vec3::ZERO,
            Vec3::ZERO,
            Vec3::Y,
            Vec3::Y,
        ])];
        let motions = [ChannelMotion::Skin];
        let skin = SkinMotion {
            positions: &skin_positions,
            triangles: &triangles,
            chin: &[],
            hinge: Vec3::ZERO,
            deltas: &deltas,
            motions: &motions,
            mouth: None,
        };
        let lash = [
            Vec3::new(0.5, 0.25, 0.001),
            Vec3::new(0.5, 0.75, 0.001),
            Vec3::new(9.0, 9.0, 9.0),
        ];
        let followers = Followers::new(&skin, &lash, 0.05);
        assert_eq!(followers.attached(), 2);
        let out = part_deltas(PartRole::Follow, &lash, &skin, None, Some(&followers));
        assert!((out[0].get(0) - Vec3::Y * 0.25).length() < 1e-5);
        assert!((out[0].get(1) - Vec3::Y * 0.75).length() < 1e-5);
        assert_eq!(out[0].get(2), Vec3::ZERO, "too far from the skin: still");
    }
}
