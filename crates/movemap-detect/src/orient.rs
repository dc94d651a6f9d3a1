//! Which way a head looks, found without clicks: the face found on renders
//! from the 24 axis-aligned views when the front (+z, y up) shows none,
//! then the rotation refined from its landmarks lifted onto the surface (the
//! left–right axis from the mirror pairs, up from the eyes and the mouth);
//! a head refined to nearly a quarter-turn view, or to nearly upright about
//! one of the model's axes, is taken as exactly so.

use glam::{DMat3, DQuat, DVec2, DVec3, EulerRot, Vec3};
use movemap_core::align::ibug68;
use movemap_core::maps::project;
use movemap_core::maps::raster::{rasterize, Raster, NO_TRIANGLE};
use movemap_core::Mesh;

use crate::mesh::{find_on_mesh_at, MeshFace, MeshFaceError};
use crate::FaceFinder;

/// Facing the camera, the line from a face's mouth corners up to its outer
/// eye corners leans back by about this angle (its top further from the
/// viewer): the mean of the frontal heads bundled (landmarks found and
/// lifted onto the surface, both eyes' corners over the mouth corners):
/// ICT-FaceKit 11.9°, MakeHuman 7.5°, MediaPipe's canonical face 8.5°. A
/// turned head is turned until its line leans so; people differ by a few
/// degrees, so pitch is the least certain angle found (a test checks the
/// three within 3° of it; the evaluation people, ICT's identities at
/// extreme mixes too, spread further: see [`FRONTAL_PITCH_DEG`]).
///
/// Tried and dropped: standing turned heads at the reference's own lean
/// (ICT's 11.9°) instead, so that their frontal view is the one the maps
/// were made from. The first evaluation subject turned (yaw 30°, pitch
/// −10°, z up) then rigged 8.7 % against 10.1 % here (unturned, anchors
/// found: 8.4 %), but MakeHuman turned came back 4.5° off its own pose and
/// its rig moved away from its unturned rig's by 82 % RMS on eyeBlink_R
/// (18 % here), 15–25 % on the others (7–18 % here): the rig follows the
/// pitch so closely that no one lean serves heads that lean differently.
pub const EYES_OVER_MOUTH_LEAN_DEG: f64 = 9.3;

/// Within this yaw and roll (degrees), a head faces the camera and is left
/// in its own frame: the rig turns its movements by a few degrees of yaw and
/// roll itself (`movemap_core::rig::FaceTurn`), and the turn found is less
/// exact than that. Decided on the evaluation people's dev half
/// (docs/rig-accuracy-people.md): at 2°, p08 (turned −2° / 3° / −1°) was
/// found turned −3.7° in yaw and stood so, its no-click rig 9.7 → 12.2 %.
pub const FRONTAL_YAW_ROLL_DEG: f64 = 5.0;

/// Within this pitch (degrees), a head faces the camera: the spread of the
/// lean between people (above) and a margin. Decided on the evaluation
/// people's dev half: faces made unpitched (or 2° down) were found pitched
/// by up to 8.1° (p04 −8.0°, p10 −8.1°), and turned so (at 5°) their
/// no-click rigs went 9.3 → 12.3 % and 31.5 → 38.3 %; at 10° every dev
/// face keeps its frame. A head pitched less than this is rigged as it
/// comes.
pub const FRONTAL_PITCH_DEG: f64 = 10.0;

/// Within this yaw and roll (degrees) of a quarter-turn view, or of upright
/// about one of the model's axes, a head found turned and refined is taken
/// as exactly so; its pitch within [`SNAP_PITCH_DEG`]. Tighter than the
/// frontal tolerance: a head that comes turned was turned by someone, and
/// a tilt of 10° is as likely meant as a face's own lean (MakeHuman turned
/// 30° and tilted 10° down, z up, snapped upright at the frontal tolerance:
/// its rig 26 % RMS off its front rig turned on jawOpen, 8–21 % here).
pub const SNAP_YAW_ROLL_DEG: f64 = 2.0;

/// Pitch within which a refined head is snapped ([`SNAP_YAW_ROLL_DEG`]).
pub const SNAP_PITCH_DEG: f64 = 5.0;

/// The mirror pairs the left–right axis is taken from: eye corners,
/// nostril wings and mouth corners, which lie on the front of every face
/// (the jaw's and the brows' ends lift onto a steep or hidden surface).
const ACROSS_PAIRS: [(usize, usize); 6] =
    [(36, 45), (39, 42), (31, 35), (32, 34), (48, 54), (21, 22)];

/// The lean of the eyes-over-mouth line of landmarks lifted onto a head
/// (degrees, positive: its top further from the viewer), in the frame they
/// were lifted in: what [`EYES_OVER_MOUTH_LEAN_DEG`] was measured with.
pub fn eyes_over_mouth_lean_deg(lm3: &[Option<DVec3>; ibug68::COUNT]) -> Option<f64> {
    let mean = |ids: &[usize]| {
        ids.iter()
            .map(|&i| lm3[i])
            .sum::<Option<DVec3>>()
            .map(|s| s / ids.len() as f64)
    };
    let up = mean(&[36, 39, 42, 45])? - mean(&[48, 54])?;
    Some((-up.z).atan2(up.y).to_degrees())
}

/// Refinements at most.
const MAX_REFINEMENTS: usize = 6;

/// Turns (yaw, pitch, degrees) about the best axis-aligned view that are
/// also tried when its face scores below [`CONFIDENT_VIEW_SCORE`].
const NEAR_VIEW_TURNS_DEG: [(f64, f64); 4] = [(-30.0, 0.0), (30.0, 0.0), (0.0, -20.0), (0.0, 20.0)];

/// How far from a landmark's pixel its surface point is looked for (pixels
/// of the 512² render around the face).
pub const LIFT_REACH_PX: i64 = 12;

/// A head's frame: `head = rotation · (model − centre) + centre` faces +z
/// with y up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadFrame {
    /// A proper rotation, head from model.
    pub rotation: DMat3,
    /// The point turned about (model units): the centre of the mesh's bounds.
    pub centre: DVec3,
}

impl HeadFrame {
    /// No rotation.
    pub const IDENTITY: HeadFrame = HeadFrame {
        rotation: DMat3::IDENTITY,
        centre: DVec3::ZERO,
    };

    /// A point of the model in the head's frame.
    pub fn head_from_model(&self, p: Vec3) -> Vec3 {
        (self.rotation * (p.as_dvec3() - self.centre) + self.centre).as_vec3()
    }

    /// A vector of the head's frame (a movement) in the model's.
    pub fn model_from_head_vector(&self, v: Vec3) -> Vec3 {
        (self.rotation.transpose() * v.as_dvec3()).as_vec3()
    }

    /// The angle of the rotation, degrees.
    pub fn angle_deg(&self) -> f64 {
        DQuat::from_mat3(&self.rotation)
            .to_axis_angle()
            .1
            .to_degrees()
    }

    /// How the model's head is turned from facing +z: yaw (about y), pitch
    /// (about x), roll (about z), degrees, applied in that order.
    pub fn yaw_pitch_roll_deg(&self) -> [f64; 3] {
        let (yaw, pitch, roll) =
            DQuat::from_mat3(&self.rotation.transpose()).to_euler(EulerRot::YXZ);
        [yaw, pitch, roll].map(f64::to_degrees)
    }

    /// Whether the head already faces the camera (yaw and roll within
    /// [`FRONTAL_YAW_ROLL_DEG`], pitch within [`FRONTAL_PITCH_DEG`]).
    pub fn is_frontal(&self) -> bool {
        self.is_within(FRONTAL_YAW_ROLL_DEG, FRONTAL_PITCH_DEG)
    }

    /// Whether the head's yaw and roll are within `yaw_roll_deg` and its
    /// pitch within `pitch_deg`.
    pub fn is_within(&self, yaw_roll_deg: f64, pitch_deg: f64) -> bool {
        let [yaw, pitch, roll] = self.yaw_pitch_roll_deg();
        yaw.abs() <= yaw_roll_deg && roll.abs() <= yaw_roll_deg && pitch.abs() <= pitch_deg
    }
}

/// A face found on a mesh in any orientation.
#[derive(Clone, Debug)]
pub struct OrientedFace {
    /// The head's frame.
    pub frame: HeadFrame,
    /// The face found on the mesh turned into that frame.
    pub face: MeshFace,
    /// Orientations tried before a face was found (0: the front showed one).
    pub views_searched: usize,
}

/// The 24 rotations taking an axis direction (where the face may look) to
/// +z and a perpendicular axis (the head's up) to +y.
/// A found face scoring at least this ends the search of the views (the
/// bundled heads' fronts score 0.94–0.96; a view that shows a face sideways
/// or upside down scores far less, and the refinement that follows corrects
/// a few degrees).
const CONFIDENT_VIEW_SCORE: f32 = 0.9;

/// The 24 axis-aligned rotations (each takes a model direction to +z and
/// another to +y), the usual exports first: facing −z with y up (VRM 0.x,
/// Unity), then z up facing −y or +y (Blender, 3D scanners), then facing
/// sideways, then the rest.
fn axis_rotations() -> Vec<DMat3> {
    let axes = [
        DVec3::X,
        DVec3::NEG_X,
        DVec3::Y,
        DVec3::NEG_Y,
        DVec3::Z,
        DVec3::NEG_Z,
    ];
    let usual = [
        (DVec3::Z, DVec3::Y),
        (DVec3::NEG_Z, DVec3::Y),
        (DVec3::NEG_Y, DVec3::Z),
        (DVec3::Y, DVec3::Z),
        (DVec3::X, DVec3::Y),
        (DVec3::NEG_X, DVec3::Y),
    ];
    let mut out: Vec<(usize, DMat3)> = Vec::new();
    for forward in axes {
        for up in axes {
            if forward.dot(up).abs() > 0.5 {
                continue;
            }
            let right = up.cross(forward);
            let rank = usual
                .iter()
                .position(|&u| u == (forward, up))
                .unwrap_or(usual.len());
            // Rows: right → +x, up → +y, forward → +z.
            out.push((rank, DMat3::from_cols(right, up, forward).transpose()));
        }
    }
    out.sort_by_key(|(rank, _)| *rank);
    out.into_iter().map(|(_, r)| r).collect()
}

fn turned(positions: &[Vec3], frame: &HeadFrame) -> Vec<Vec3> {
    positions
        .iter()
        .map(|p| frame.head_from_model(*p))
        .collect()
}

/// The 68 landmarks of `face` (found on `positions`; MediaPipe's own
/// vertices, [`crate::FaceLandmarks::table68`]) lifted onto the surface:
/// the front triangle under each landmark's pixel (or the nearest pixel
/// within [`LIFT_REACH_PX`] whose front triangle faces the viewer: a
/// lid's landmark over an empty eye socket, which shows the inside of the
/// back of the head). `None` for a landmark off the mesh.
pub fn lifted(mesh: &Mesh, positions: &[Vec3], face: &MeshFace) -> [Option<DVec3>; ibug68::COUNT] {
    let triangles = mesh.triangles();
    let [w, h] = face.frame.size_px;
    let raster = rasterize(
        &project(&face.frame, positions),
        &triangles,
        face.frame.size_px,
    );
    let usable = facing_pixels(&raster, positions, &triangles);
    let lm = face.landmarks.table68();
    std::array::from_fn(|k| {
        let p = lm[k];
        let mut best: Option<(f64, usize)> = None;
        for dy in -LIFT_REACH_PX..=LIFT_REACH_PX {
            for dx in -LIFT_REACH_PX..=LIFT_REACH_PX {
                let (x, y) = (p.x.floor() as i64 + dx, p.y.floor() as i64 + dy);
                if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                    continue;
                }
                let at = (y as usize) * w as usize + x as usize;
                if !usable[at] {
                    continue;
                }
                let d = (DVec2::new(x as f64 + 0.5, y as f64 + 0.5) - p).length_squared();
                if best.is_none_or(|(b, _)| d < b) {
                    best = Some((d, at));
                }
            }
        }
        best.map(|(_, at)| {
            let t = triangles[raster.triangle[at] as usize];
            let wts = raster.weights[at];
            (0..3)
                .map(|i| positions[t[i] as usize].as_dvec3() * wts[i] as f64)
                .sum::<DVec3>()
        })
    })
}

/// Per pixel of `raster`, whether its front triangle faces the viewer (+z):
/// where the front surface faces away, the view goes through a hole (an
/// eye socket without an eyeball, a parted mouth) onto the inside of the
/// head, 15–20 cm behind the face on the evaluation people's ICT skin. A
/// mesh whose covered pixels mostly face away is wound inside out, and its
/// facing is taken the other way.
fn facing_pixels(raster: &Raster, positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<bool> {
    let toward: Vec<Option<bool>> = raster
        .triangle
        .iter()
        .map(|&t| {
            (t != NO_TRIANGLE).then(|| {
                let [a, b, c] = triangles[t as usize].map(|v| positions[v as usize]);
                (b - a).cross(c - a).z > 0.0
            })
        })
        .collect();
    let front = toward.iter().filter(|f| **f == Some(true)).count();
    let back = toward.iter().filter(|f| **f == Some(false)).count();
    let sense = front >= back;
    toward.iter().map(|f| *f == Some(sense)).collect()
}

/// The rotation that turns the head whose landmarks (lifted, in the frame
/// they were found in) are `lm3` to face +z with y up, the eyes-over-mouth
/// line leaning back by [`EYES_OVER_MOUTH_LEAN_DEG`]. `image_x`: the
/// landmarks' x on the render, which tells the subject's left (+x) from
/// the right.
pub fn correction_from_landmarks(
    lm3: &[Option<DVec3>; ibug68::COUNT],
    image_x: &[f64; ibug68::COUNT],
) -> Option<DMat3> {
    let mut across = DVec3::ZERO;
    for (k, m) in ACROSS_PAIRS {
        let (Some(a), Some(b)) = (lm3[k], lm3[m]) else {
            continue;
        };
        let sign = (image_x[m] - image_x[k]).signum();
        across += (b - a) * sign;
    }
    let x = across.try_normalize()?;
    let mean = |ids: &[usize]| {
        let found: Vec<DVec3> = ids.iter().filter_map(|&i| lm3[i]).collect();
        (!found.is_empty()).then(|| found.iter().copied().sum::<DVec3>() / found.len() as f64)
    };
    // Both eyes' corners over both mouth corners (what is found of them).
    let up = mean(&[36, 39, 42, 45])? - mean(&[48, 54])?;
    let y = (up - x * up.dot(x)).try_normalize()?;
    let z = x.cross(y);
    // Measured: the columns of the head's frame; frontal: the lean about x.
    let measured = DMat3::from_cols(x, y, z);
    let lean = EYES_OVER_MOUTH_LEAN_DEG.to_radians();
    let frontal = DMat3::from_cols(
        DVec3::X,
        DVec3::new(0.0, lean.cos(), -lean.sin()),
        DVec3::new(0.0, lean.sin(), lean.cos()),
    );
    Some(frontal * measured.transpose())
}

/// Finds the face of `mesh` whichever way its head looks: the front first,
/// else the best of the 24 axis-aligned views; then the rotation refined
/// from the landmarks until it changes by less than a degree. A head that
/// faces +z already ([`HeadFrame::is_frontal`]) is left as it is (the
/// identity); one refined to within [`SNAP_YAW_ROLL_DEG`] and
/// [`SNAP_PITCH_DEG`] of another quarter-turn view is taken in exactly that
/// view, and one refined to within them of upright about one of the model's
/// axes stands exactly upright, its yaw about that axis as found.
pub fn find_oriented(
    finder: &FaceFinder,
    mesh: &Mesh,
    size_px: u32,
) -> Result<OrientedFace, MeshFaceError> {
    let positions = mesh.positions();
    let (lo, hi) = positions.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(p.as_dvec3()), hi.max(p.as_dvec3())),
    );
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(MeshFaceError::Empty);
    }
    let centre = (lo + hi) * 0.5;
    // The quarter-turn views: searched, and a found frame snapped to.
    let views = axis_rotations();
    let mut views_searched = 0;
    let (mut frame, mut face) = match find_on_mesh_at(finder, mesh, positions, size_px) {
        Ok(face) => (HeadFrame::IDENTITY, face),
        Err(MeshFaceError::NotFound {
            best_score,
            min,
            render,
        }) => {
            let mut best: Option<(f32, HeadFrame, MeshFace)> = None;
            let mut best_score = best_score;
            for &rotation in &views {
                if rotation == DMat3::IDENTITY {
                    continue;
                }
                views_searched += 1;
                let candidate = HeadFrame { rotation, centre };
                match find_on_mesh_at(finder, mesh, &turned(positions, &candidate), size_px) {
                    Ok(face) => {
                        let score = face.landmarks.detection.score;
                        if best.as_ref().is_none_or(|(s, _, _)| score > *s) {
                            best = Some((score, candidate, face));
                        }
                        if score >= CONFIDENT_VIEW_SCORE {
                            break;
                        }
                    }
                    Err(MeshFaceError::NotFound { best_score: s, .. }) => {
                        best_score = best_score.max(s);
                    }
                    Err(e) => return Err(e),
                }
            }
            match best {
                // A face seen well: its view.
                Some((score, frame, face)) if score >= CONFIDENT_VIEW_SCORE => (frame, face),
                // Seen poorly (a head turned between the axes: its landmarks
                // would mislead the refinement), also from a little to each
                // side of its view, and the best taken.
                Some((score, view, face)) => {
                    let mut best = (score, view, face);
                    for (yaw, pitch) in NEAR_VIEW_TURNS_DEG {
                        let turn = DMat3::from_euler(
                            EulerRot::YXZ,
                            yaw.to_radians(),
                            pitch.to_radians(),
                            0.0,
                        );
                        let candidate = HeadFrame {
                            rotation: turn * view.rotation,
                            centre,
                        };
                        views_searched += 1;
                        if let Ok(face) =
                            find_on_mesh_at(finder, mesh, &turned(positions, &candidate), size_px)
                        {
                            let score = face.landmarks.detection.score;
                            if score > best.0 {
                                best = (score, candidate, face);
                            }
                        }
                    }
                    (best.1, best.2)
                }
                None => {
                    return Err(MeshFaceError::NotFound {
                        best_score,
                        min,
                        render,
                    })
                }
            }
        }
        Err(e) => return Err(e),
    };
    // The view the face was found in: a head within the frontal tolerance of
    // it is left exactly so (an export turned by quarter turns is exactly so);
    // of a view turned between the axes (searched for a head seen poorly),
    // only within the snap's tolerance.
    let view = frame;
    let axis_view = views.contains(&view.rotation);
    for _ in 0..MAX_REFINEMENTS {
        let here = turned(positions, &frame);
        let lm3 = lifted(mesh, &here, &face);
        let image_x = face.landmarks.table68().map(|p| p.x);
        let Some(correction) = correction_from_landmarks(&lm3, &image_x) else {
            break;
        };
        // A head facing the camera in its view is left exactly so.
        let step = HeadFrame {
            rotation: correction,
            centre,
        };
        let as_it_comes = if axis_view {
            step.is_frontal()
        } else {
            step.is_within(SNAP_YAW_ROLL_DEG, SNAP_PITCH_DEG)
        };
        if frame == view && as_it_comes {
            break;
        }
        let next = HeadFrame {
            rotation: correction * frame.rotation,
            centre,
        };
        let Ok(next_face) = find_on_mesh_at(finder, mesh, &turned(positions, &next), size_px)
        else {
            break;
        };
        frame = next;
        face = next_face;
        if step.angle_deg() < 1.0 {
            break;
        }
    }
    // Refined back to (nearly) a quarter-turn view: exactly that view (the
    // front: the input as it is).
    let nearest_view = views.iter().copied().find(|&axis| {
        HeadFrame {
            rotation: frame.rotation * axis.transpose(),
            centre,
        }
        .is_within(SNAP_YAW_ROLL_DEG, SNAP_PITCH_DEG)
    });
    // Else, refined to (nearly) upright about one of the model's axes: a
    // head modelled upright and turned about its up axis only (placed in a
    // scene facing some way) keeps that axis exactly as its up, and its
    // yaw as found.
    let nearest = nearest_view.or_else(|| upright_about_an_axis(frame.rotation));
    if let Some(axis) = nearest.filter(|&axis| axis != frame.rotation) {
        let snapped = if axis == DMat3::IDENTITY {
            HeadFrame::IDENTITY
        } else {
            HeadFrame {
                rotation: axis,
                centre,
            }
        };
        if let Ok(found) = find_on_mesh_at(finder, mesh, &turned(positions, &snapped), size_px) {
            frame = snapped;
            face = found;
        }
    }
    Ok(OrientedFace {
        frame: HeadFrame {
            centre: if frame == HeadFrame::IDENTITY {
                DVec3::ZERO
            } else {
                centre
            },
            ..frame
        },
        face,
        views_searched,
    })
}

/// The rotation (head from model) nearest `rotation` whose up is one of
/// the model's axes and whose facing is `rotation`'s turned about that
/// axis, where the turn between the two is within the snap's tolerance
/// ([`SNAP_YAW_ROLL_DEG`], [`SNAP_PITCH_DEG`]); `None` otherwise.
fn upright_about_an_axis(rotation: DMat3) -> Option<DMat3> {
    // The model's directions that the head's +y and +z come from.
    let up = rotation.transpose() * DVec3::Y;
    let forward = rotation.transpose() * DVec3::Z;
    let axis = [DVec3::X, DVec3::Y, DVec3::Z]
        .into_iter()
        .map(|a| a * up.dot(a).signum())
        .max_by(|a, b| up.dot(*a).total_cmp(&up.dot(*b)))?;
    let facing = (forward - axis * forward.dot(axis)).try_normalize()?;
    let right = axis.cross(facing);
    // Rows: right → +x, up → +y, facing → +z.
    let upright = DMat3::from_cols(right, axis, facing).transpose();
    HeadFrame {
        rotation: rotation * upright.transpose(),
        centre: DVec3::ZERO,
    }
    .is_within(SNAP_YAW_ROLL_DEG, SNAP_PITCH_DEG)
    .then_some(upright)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_24_views_are_distinct_proper_rotations() {
        let r = axis_rotations();
        assert_eq!(r.len(), 24);
        for (i, a) in r.iter().enumerate() {
            assert!((a.determinant() - 1.0).abs() < 1e-12);
            assert!(r[..i]
                .iter()
                .all(|b| !(*a - *b).abs_diff_eq(DMat3::ZERO, 1e-9)));
        }
        assert!(r.contains(&DMat3::IDENTITY));
    }

    #[test]
    fn a_head_turned_about_its_up_axis_is_stood_upright() {
        let frame = |yaw: f64, pitch: f64, roll: f64| {
            DMat3::from_euler(
                EulerRot::YXZ,
                yaw.to_radians(),
                pitch.to_radians(),
                roll.to_radians(),
            )
            .transpose()
        };
        // A yaw of 37° with a few degrees of pitch and roll found: the yaw
        // kept, upright exactly.
        let upright = upright_about_an_axis(frame(37.0, -3.8, 0.9)).expect("upright");
        let [y, p, r] = HeadFrame {
            rotation: upright,
            centre: DVec3::ZERO,
        }
        .yaw_pitch_roll_deg();
        assert!((y - 37.0).abs() < 0.2, "yaw {y}");
        assert!(p.abs() < 1e-9 && r.abs() < 1e-9, "pitch {p}, roll {r}");
        assert!((upright.determinant() - 1.0).abs() < 1e-12);
        // Z up (the face looking along −y), turned 1 rad about its up, with
        // 3° of pitch and 1° of roll found.
        let z_up = DMat3::from_rotation_x(-std::f64::consts::FRAC_PI_2);
        let found = frame(0.0, 3.0, -1.0) * DMat3::from_rotation_y(1.0) * z_up;
        let upright = upright_about_an_axis(found).expect("z up");
        assert!((upright.transpose() * DVec3::Y - DVec3::Z).length() < 1e-12);
        // A real pitch or roll is kept.
        assert!(upright_about_an_axis(frame(37.0, -15.0, 0.0)).is_none());
        assert!(upright_about_an_axis(frame(37.0, 0.0, 10.0)).is_none());
    }

    #[test]
    fn yaw_pitch_roll_of_a_known_turn() {
        let turn = DMat3::from_euler(EulerRot::YXZ, 0.5, -0.2, 0.3);
        let frame = HeadFrame {
            rotation: turn.transpose(),
            centre: DVec3::ZERO,
        };
        let [y, p, r] = frame.yaw_pitch_roll_deg();
        assert!((y - 0.5f64.to_degrees()).abs() < 1e-9);
        assert!((p + 0.2f64.to_degrees()).abs() < 1e-9);
        assert!((r - 0.3f64.to_degrees()).abs() < 1e-9);
        let v = Vec3::new(0.1, 0.2, 0.3);
        let back = frame.model_from_head_vector((frame.rotation * v.as_dvec3()).as_vec3());
        assert!((back - v).length() < 1e-6);
    }
}
