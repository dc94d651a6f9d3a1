//! A whole glTF/VRM character as a rig's target (issue 16): its parts told
//! apart (the face's skin is what lies in front under the target anchors;
//! eyes, teeth, tongue and lashes by name and shape), the skin handed to the
//! rig as one target mesh, and the rig's channels written back onto every
//! part (`movemap_core::rig::parts`) in the asset, whole
//! ([`crate::gltf::write_gltf_asset`]). `movemap rig` and the library use it
//! alike.

use std::path::Path;

use crate::anchors_json::HeadFromModel;
use crate::gltf::{AssetPart, GltfAsset, PartTargets, VrmExpressions};
use crate::target::LoadedTarget;
use crate::{FormatError, FormatResult};
use movemap_core::align::anchors::AnchorSet;
use movemap_core::arkit::Side;
use movemap_core::glam::{DVec2, Vec3};
use movemap_core::rig::parts::{
    cavity_channel, channel_motion, chin_vertices, eye_centre, jaw_motion, part_deltas,
    skin_cavity, ChannelMotion, Followers, MouthLine, PartRole, SkinMotion,
};
use movemap_core::{LengthUnit, Mesh, VertexDeltas};

/// Names that make a part a mouth cavity ([`PartRole::Mouth`]) alone.
/// (Not "oral": it is inside "floral", "coral".)
const CAVITY_NAMES: &[&str] = &["cavity", "throat", "mouthbag", "mouth_bag"];

/// Words that make a part a mouth cavity beside "mouth" ("Mouth socket",
/// "mouth_inside"; an eye socket is not one).
const MOUTH_CAVITY_WORDS: &[&str] = &["socket", "inside", "inner", "interior", "bag"];

/// An unnamed part in the mouth's box that reaches this many mouth widths
/// above and below the mouth line is a cavity, not teeth.
const CAVITY_SPAN_WIDTHS: f64 = 0.2;

/// Fewest target anchors (the eyes' aside) a part must lie under to be taken for skin.
const SKIN_MIN_ANCHORS: usize = 8;

/// The head box is the anchors' box grown by this share of its size on each side.
const HEAD_MARGIN: f64 = 0.25;

/// A skin taller than this many head boxes (a body) gets its frame fitted
/// to the head alone.
const BODY_HEIGHT_RATIO: f32 = 2.5;

/// Whether `path` names a glTF document (`.gltf`, `.glb`, `.vrm`).
pub fn is_asset(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| {
        ["gltf", "glb", "vrm"]
            .iter()
            .any(|x| x.eq_ignore_ascii_case(e))
    })
}

/// A part named by the user (`--part NAME=ROLE`) with the role it gets.
#[derive(Clone, Debug)]
pub struct PartFlag {
    /// A node, mesh or material name.
    pub name: String,
    /// What it does.
    pub role: PartRole,
}

/// Parses `NAME=ROLE`.
pub fn parse_part_flag(s: &str) -> Result<PartFlag, String> {
    let (name, role) = s.rsplit_once('=').ok_or_else(|| {
        format!("{s:?}: give NAME=ROLE (ROLE: skin, follow, jaw, skull, mouth, eye, still)")
    })?;
    let role = PartRole::from_name(role).ok_or_else(|| {
        format!("{role:?} is not a role: skin, follow, jaw, skull, mouth, eye or still")
    })?;
    if name.trim().is_empty() {
        return Err(format!("{s:?}: the part's name is empty"));
    }
    Ok(PartFlag {
        name: name.trim().to_owned(),
        role,
    })
}

/// The anchors that place the head: their model-space points (metres).
struct HeadAnchors {
    points: std::collections::BTreeMap<String, DVec2>,
    lo: DVec2,
    hi: DVec2,
}

impl HeadAnchors {
    /// `set` (model space, any unit) and the head frame `head` in the
    /// set's unit, in metres; `path` names them in errors.
    fn new(
        set: &AnchorSet,
        head: Option<HeadFromModel>,
        path: &Path,
    ) -> FormatResult<(HeadAnchors, Option<HeadFromModel>)> {
        if !matches!(set.space, movemap_core::align::anchors::AnchorSpace::Model) {
            return Err(FormatError::unusable(
                path,
                "the anchors of a glTF character must be in model space (the scene's metres), not image pixels",
            ));
        }
        let scale = match set.unit {
            LengthUnit::Unknown => 1.0,
            unit => unit.metres_per_unit().unwrap_or(1.0),
        };
        let points: std::collections::BTreeMap<String, DVec2> = set
            .points
            .iter()
            .map(|(k, p)| (k.clone(), *p * scale))
            .collect();
        let (lo, hi) = points.values().fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        if !(lo.is_finite() && hi.is_finite()) || (hi - lo).min_element() <= 0.0 {
            return Err(FormatError::unusable(path, "the anchors span no area"));
        }
        // Its centre in the anchors' unit, as their points.
        Ok((
            HeadAnchors { points, lo, hi },
            head.map(|h| h.scaled(scale)),
        ))
    }

    /// The line between the mouth's corners (`lips.00`, `lips.02`).
    fn mouth_line(&self) -> Option<MouthLine> {
        let (l, r) = (self.points.get("lips.00")?, self.points.get("lips.02")?);
        let width = (*l - *r).length() as f32;
        (width > 0.0).then(|| MouthLine {
            y: ((l.y + r.y) / 2.0) as f32,
            width,
        })
    }

    /// Model-space `points` in the mesh's own unit, as they are.
    fn from_points(points: std::collections::BTreeMap<String, DVec2>) -> Option<HeadAnchors> {
        let (lo, hi) = points.values().fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        (lo.is_finite() && hi.is_finite() && (hi - lo).min_element() > 0.0).then_some(HeadAnchors {
            points,
            lo,
            hi,
        })
    }

    /// The chin's skin vertices of the mesh at `positions`, by the lips'
    /// and the face contour's anchors (see `chin_vertices`).
    fn chin(&self, positions: &[Vec3]) -> Vec<u32> {
        let get = |k: &str| self.points.get(k).copied();
        match (get("lips.00"), get("lips.02"), get("lips.01")) {
            (Some(l), Some(r), Some(bottom)) => {
                let chin_y = self
                    .group("face.")
                    .map(|p| p.y)
                    .fold(f64::INFINITY, f64::min);
                chin_vertices(
                    positions,
                    bottom.y as f32,
                    chin_y as f32,
                    (l.x as f32, r.x as f32),
                )
            }
            _ => Vec::new(),
        }
    }

    fn group<'a>(&'a self, prefix: &'a str) -> impl Iterator<Item = DVec2> + 'a {
        self.points
            .iter()
            .filter(move |(k, _)| k.starts_with(prefix))
            .map(|(_, p)| *p)
    }

    fn head_box(&self) -> (DVec2, DVec2) {
        let grow = (self.hi - self.lo) * HEAD_MARGIN;
        (self.lo - grow, self.hi + grow)
    }

    fn in_head(&self, p: Vec3) -> bool {
        let (lo, hi) = self.head_box();
        let (x, y) = (f64::from(p.x), f64::from(p.y));
        x >= lo.x && x <= hi.x && y >= lo.y && y <= hi.y
    }

    /// The group's box grown by `grow` of its size.
    fn group_box(&self, prefix: &str, grow: f64) -> Option<(DVec2, DVec2)> {
        let (lo, hi) = self.group(prefix).fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(p), hi.max(p)),
        );
        lo.is_finite().then(|| {
            let g = (hi - lo) * grow;
            (lo - g, hi + g)
        })
    }

    fn width(&self) -> f64 {
        self.hi.x - self.lo.x
    }

    /// The face's middle (x), from the nose anchors or the whole set.
    fn centre_x(&self) -> f64 {
        let nose: Vec<DVec2> = self.group("nose.").collect();
        if nose.is_empty() {
            (self.lo.x + self.hi.x) / 2.0
        } else {
            nose.iter().map(|p| p.x).sum::<f64>() / nose.len() as f64
        }
    }
}

/// The frontmost `z` of `part` under the frontal point `q`, if any of its
/// triangles covers it.
fn front_z(part: &AssetPart, q: DVec2) -> Option<f32> {
    let q = movemap_core::glam::Vec2::new(q.x as f32, q.y as f32);
    let mut best: Option<f32> = None;
    for t in &part.triangles {
        let [a, b, c] = t.map(|v| part.positions[v as usize]);
        let (a2, b2, c2) = (a.truncate(), b.truncate(), c.truncate());
        let area = (b2 - a2).perp_dot(c2 - a2);
        if area.abs() < f32::EPSILON * 1e-3 {
            continue;
        }
        let w1 = (q - a2).perp_dot(c2 - a2) / area;
        let w2 = (b2 - a2).perp_dot(q - a2) / area;
        let w0 = 1.0 - w1 - w2;
        if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
            continue;
        }
        let z = a.z * w0 + b.z * w1 + c.z * w2;
        if best.is_none_or(|b| z > b) {
            best = Some(z);
        }
    }
    best
}

fn has_any(names: &[String], words: &[&str]) -> bool {
    names.iter().any(|n| words.iter().any(|w| n.contains(w)))
}

/// Each part's role: the flags' where given, else found from the anchors
/// (the skin lies in front under them), names and geometry.
fn part_roles(
    asset: &GltfAsset,
    anchors: &HeadAnchors,
    flags: &[PartFlag],
) -> FormatResult<Vec<PartRole>> {
    for flag in flags {
        if !asset
            .parts
            .iter()
            .any(|p| p.names().any(|n| n.eq_ignore_ascii_case(&flag.name)))
        {
            let names: std::collections::BTreeSet<&str> =
                asset.parts.iter().flat_map(AssetPart::names).collect();
            return Err(FormatError::unusable(
                asset.path(),
                format!(
                    "--part {}: no node, mesh or material is called so (it has: {})",
                    flag.name,
                    names.into_iter().collect::<Vec<_>>().join(", ")
                ),
            ));
        }
    }
    let flagged = |part: &AssetPart| {
        flags
            .iter()
            .rev()
            .find(|f| part.names().any(|n| n.eq_ignore_ascii_case(&f.name)))
            .map(|f| f.role)
    };
    let in_head: Vec<bool> = asset
        .parts
        .iter()
        .map(|p| p.positions.iter().any(|&q| anchors.in_head(q)))
        .collect();
    // The skin: the part in front under the anchors (the eyes' own anchors
    // outline openings where an eyeball may be in front).
    let mut votes = vec![0usize; asset.parts.len()];
    let not_eyes = anchors
        .points
        .iter()
        .filter(|(name, _)| !name.starts_with("eye_"))
        .map(|(_, q)| q);
    for q in not_eyes {
        let front = asset
            .parts
            .iter()
            .enumerate()
            .filter(|(k, _)| in_head[*k])
            .filter_map(|(k, p)| Some((k, front_z(p, *q)?)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((k, _)) = front {
            votes[k] += 1;
        }
    }
    let lower_names =
        |part: &AssetPart| -> Vec<String> { part.names().map(str::to_ascii_lowercase).collect() };
    let mouth_y = {
        let corners: Vec<f64> = ["lips.00", "lips.02"]
            .iter()
            .filter_map(|k| anchors.points.get(*k).map(|p| p.y))
            .collect();
        if corners.is_empty() {
            anchors.group("lips.").map(|p| p.y).sum::<f64>() / 16.0
        } else {
            corners.iter().sum::<f64>() / corners.len() as f64
        }
    };
    let mouth_width = anchors.mouth_line().map_or(0.0, |m| f64::from(m.width));
    let eye_boxes: Vec<(DVec2, DVec2)> = ["eye_l.", "eye_r."]
        .iter()
        .filter_map(|g| anchors.group_box(g, 0.5))
        .collect();
    let mouth_box = anchors.group_box("lips.", 0.6);
    let inside = |b: &(DVec2, DVec2), c: Vec3| {
        let c = DVec2::new(f64::from(c.x), f64::from(c.y));
        c.x >= b.0.x && c.x <= b.1.x && c.y >= b.0.y && c.y <= b.1.y
    };
    let roles: Vec<PartRole> = asset
        .parts
        .iter()
        .enumerate()
        .map(|(k, part)| {
            if let Some(role) = flagged(part) {
                return role;
            }
            if !in_head[k] {
                return PartRole::Still;
            }
            let names = lower_names(part);
            let centre = eye_centre(&part.positions);
            let below_mouth = f64::from(centre.y) < mouth_y;
            let named_teeth = has_any(&names, &["teeth", "tooth", "dent", "gum"]);
            if has_any(
                &names,
                &["lash", "brow", "hair", "beard", "mustache", "moustache"],
            ) {
                return PartRole::Follow;
            }
            if has_any(&names, &["tongue"]) {
                return PartRole::Jaw;
            }
            if named_teeth {
                return if below_mouth {
                    PartRole::Jaw
                } else {
                    PartRole::Skull
                };
            }
            let mouth_named = names
                .iter()
                .any(|n| n.contains("mouth") && MOUTH_CAVITY_WORDS.iter().any(|w| n.contains(w)));
            if mouth_named || has_any(&names, CAVITY_NAMES) {
                return PartRole::Mouth;
            }
            let (lo, hi) = part.positions.iter().fold(
                (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |(lo, hi), &p| (lo.min(p), hi.max(p)),
            );
            let extent = hi - lo;
            let round = extent.min_element() > 0.6 * extent.max_element();
            if has_any(&names, &["eye", "iris", "pupil", "cornea", "sclera"])
                || (round && eye_boxes.iter().any(|b| inside(b, centre)))
            {
                return PartRole::Eye;
            }
            if votes[k] >= SKIN_MIN_ANCHORS {
                return PartRole::Skin;
            }
            if mouth_box.is_some_and(|b| inside(&b, centre)) {
                // A bag from above the mouth line to below it is a cavity;
                // a part on one side of it, teeth.
                let reach = CAVITY_SPAN_WIDTHS * mouth_width;
                if f64::from(lo.y) < mouth_y - reach && f64::from(hi.y) > mouth_y + reach {
                    return PartRole::Mouth;
                }
                return if below_mouth {
                    PartRole::Jaw
                } else {
                    PartRole::Skull
                };
            }
            PartRole::Follow
        })
        .collect();
    if !roles.contains(&PartRole::Skin) {
        return Err(FormatError::unusable(
            asset.path(),
            "no part of the scene lies in front under the target anchors, so the face's skin was not found; check that the anchors are in the scene's frame (metres, where the scene shows the character), or name the skin (--part NAME=skin)",
        ));
    }
    Ok(roles)
}

/// A character read for rigging: the skin as one target mesh, and what the
/// other parts need.
pub struct Character {
    /// The asset as read; where the anchors record a turned head
    /// ([`Character::head_turn`]), its parts' positions are in the head's
    /// frame (facing +z, y up), as the rig sees them.
    pub asset: GltfAsset,
    /// The turn into the head's frame (metres), for a character that does
    /// not face +z with y up (a VRM 0.x avatar faces −z): the rig works in
    /// that frame and [`write()`] turns every movement back into the scene's.
    pub head_turn: Option<HeadFromModel>,
    /// Each part's role.
    pub roles: Vec<PartRole>,
    /// The skin parts, and where each starts in the merged skin.
    skin: Vec<(usize, u32)>,
    /// The chin's skin vertices (merged skin ids).
    chin: Vec<u32>,
    /// A point on the jaw's hinge axis (metres).
    hinge: Vec3,
    /// The face's middle (x, metres), for telling the eyes apart.
    centre_x: f32,
    /// The skin's frontal width under the anchors (metres), for followers' reach.
    face_width: f32,
    /// The mouth line, for a cavity's weights.
    mouth: Option<MouthLine>,
    /// The skin's own mouth cavity, if it has one.
    cavity: Option<SkinCavity>,
}

/// The mouth cavity of a rig target's skin (hidden behind the lips, where
/// the maps see nothing: `movemap_core::rig::parts::skin_cavity`), found
/// once from the target's anchors, and each jaw channel's movement of it
/// ([`SkinCavity::apply`]). A glTF character, a mesh (`movemap rig` of an
/// OBJ, PLY or GLB head) and the GUI's target all use it.
#[derive(Clone, Debug)]
pub struct SkinCavity {
    chin: Vec<u32>,
    hinge: Vec3,
    mouth: MouthLine,
    cavity: Vec<(u32, f32)>,
}

impl SkinCavity {
    /// The cavity of the skin at `positions` (its `triangles`, seen in the
    /// rig's `frame`) under `anchors`; `None` where the anchors have no
    /// mouth corners or the skin no hidden vertex in the mouth.
    fn of(
        anchors: &HeadAnchors,
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        frame: &movemap_core::MapFrame,
    ) -> Option<SkinCavity> {
        let mouth = anchors.mouth_line()?;
        let visible = movemap_core::rig::visible_vertices(
            frame,
            positions,
            triangles,
            movemap_core::rig::RigOptions::default().occlusion_px,
        );
        let hidden: Vec<bool> = visible.iter().map(|v| !v).collect();
        let cavity = skin_cavity(positions, &hidden, mouth, anchors.centre_x() as f32);
        if cavity.is_empty() {
            return None;
        }
        let chin = anchors.chin(positions);
        let hinge = jaw_hinge(anchors, positions, &chin);
        Some(SkinCavity {
            chin,
            hinge,
            mouth,
            cavity,
        })
    }

    /// `SkinCavity::of` a mesh target: `anchors` are the target's, in
    /// model space and the mesh's unit (for a turned head, in its frame, as
    /// `positions` are).
    pub fn find(
        anchors: &std::collections::BTreeMap<String, DVec2>,
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        frame: &movemap_core::MapFrame,
    ) -> Option<SkinCavity> {
        let anchors = HeadAnchors::from_points(anchors.clone())?;
        SkinCavity::of(&anchors, positions, triangles, frame)
    }

    /// How many vertices it has.
    pub fn len(&self) -> usize {
        self.cavity.len()
    }

    /// Whether it has none (never, once found).
    pub fn is_empty(&self) -> bool {
        self.cavity.is_empty()
    }

    /// The channel `name`'s `deltas` over the skin at `positions` with the
    /// cavity moved, for a jaw channel; as they are for any other.
    pub fn apply(&self, positions: &[Vec3], name: &str, deltas: VertexDeltas) -> VertexDeltas {
        if channel_motion(name) != ChannelMotion::Jaw {
            return deltas;
        }
        cavity_channel(
            positions,
            &self.chin,
            self.hinge,
            self.mouth,
            &self.cavity,
            &deltas,
        )
        .unwrap_or(deltas)
    }
}

impl Character {
    /// What to tell the user where the eyeballs turn by morph targets and
    /// the VRM's runtime also turns its eye bones
    /// ([`GltfAsset::vrm_turns_eye_bones`]): an app that drives both turns
    /// the eyes twice. movemap turns the eyeballs by morph targets wherever
    /// it finds them, since only morph targets answer ARKit's `eyeLook*`
    /// weights in three.js, Blender and blendshape-driven faces; the eye
    /// bones and the look-at are left as the avatar has them.
    /// The note, and the names the eyeballs go by (for `--part NAME=still`).
    pub fn eye_bones_note(&self) -> Option<(String, Vec<String>)> {
        let mut eyes: Vec<String> = self
            .asset
            .parts
            .iter()
            .zip(&self.roles)
            .filter(|(_, r)| **r == PartRole::Eye)
            .filter_map(|(p, _)| p.names().next().map(str::to_owned))
            .collect();
        eyes.dedup();
        (!eyes.is_empty() && self.asset.vrm_turns_eye_bones()).then(|| {
            (
                "the eyeballs turn by the eyeLook* morph targets, and this VRM's look-at also turns its eye bones (type bone): an app that drives both turns the eyes twice".to_owned(),
                eyes,
            )
        })
    }
}

/// Reads a glTF/VRM character and makes its skin the rig's target; `None`
/// for a mesh movemap wrote (a head rigged or converted before), which is
/// rigged as a mesh.
pub fn load(
    path: &Path,
    anchors_path: &Path,
    flags: &[PartFlag],
    size_px: u32,
) -> FormatResult<Option<(Character, LoadedTarget)>> {
    let asset = crate::gltf::read_gltf_asset(path)?;
    if asset.written_by_movemap() {
        return Ok(None);
    }
    let bytes = std::fs::read(anchors_path).map_err(|e| FormatError::io(anchors_path, e))?;
    let set = crate::anchors_json::parse_anchors(&bytes, anchors_path)?;
    let head = crate::anchors_json::parse_head_from_model(&bytes, anchors_path)?;
    from_asset(asset, &set, head, anchors_path, flags, size_px).map(Some)
}

/// [`load`] of an asset already read, with its target anchors `set` (model
/// space) and the head frame they record (`head`, in the set's unit);
/// `anchors_path` names the anchors in errors (the GUI's project file).
///
/// # Errors
/// Anchors not in model space or spanning no area; no skin found under them;
/// a skin with no faces in the head.
pub fn from_asset(
    mut asset: GltfAsset,
    set: &AnchorSet,
    head: Option<HeadFromModel>,
    anchors_path: &Path,
    flags: &[PartFlag],
    size_px: u32,
) -> FormatResult<(Character, LoadedTarget)> {
    let path = asset.path().to_owned();
    let path = path.as_path();
    let (anchors, head_turn) = HeadAnchors::new(set, head, anchors_path)?;
    // A turned head: every part seen in the head's frame, like the anchors.
    if let Some(turn) = &head_turn {
        for part in &mut asset.parts {
            for p in &mut part.positions {
                *p = turn.head_from_model_point(*p);
            }
        }
    }
    let roles = part_roles(&asset, &anchors, flags)?;
    let mut positions: Vec<Vec3> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut skin = Vec::new();
    for (k, part) in asset.parts.iter().enumerate() {
        if roles[k] != PartRole::Skin {
            continue;
        }
        let start = positions.len() as u32;
        skin.push((k, start));
        positions.extend_from_slice(&part.positions);
        triangles.extend(part.triangles.iter().map(|t| t.map(|v| v + start)));
    }
    let mut mesh =
        Mesh::from_triangles(positions, &triangles).map_err(|e| FormatError::mesh(path, e))?;
    mesh.set_unit(LengthUnit::Metre);
    // A body's frame covers its head alone.
    let (lo, hi) = anchors.head_box();
    let head_height = (hi.y - lo.y) as f32;
    let (y_lo, y_hi) = mesh
        .positions()
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), p| {
            (a.min(p.y), b.max(p.y))
        });
    let frame_triangles: Vec<[u32; 3]> = if y_hi - y_lo > BODY_HEIGHT_RATIO * head_height {
        triangles
            .iter()
            .copied()
            .filter(|t| {
                t.iter()
                    .all(|&v| anchors.in_head(mesh.positions()[v as usize]))
            })
            .collect()
    } else {
        triangles.clone()
    };
    let frame = crate::target::fitted_frame(&mesh, &frame_triangles, size_px)
        .ok_or_else(|| FormatError::unusable(path, "the skin has no faces in the head"))?;
    let chin = anchors.chin(mesh.positions());
    let hinge = jaw_hinge(&anchors, mesh.positions(), &chin);
    let cavity = SkinCavity::of(&anchors, mesh.positions(), &triangles, &frame);
    let target = LoadedTarget {
        mesh,
        triangles,
        frame,
    };
    Ok((
        Character {
            asset,
            head_turn,
            roles,
            skin,
            chin,
            hinge,
            centre_x: anchors.centre_x() as f32,
            face_width: anchors.width() as f32,
            mouth: anchors.mouth_line(),
            cavity,
        },
        target,
    ))
}

/// Behind the chin, how far the jaw's joints lie, in face widths (the face
/// contour's x extent): about 8 cm on a face 11 cm wide.
const HINGE_DEPTH_FACE_WIDTHS: f64 = 0.75;

/// Where the jaw turns: the joints in front of the ears, on an axis parallel
/// to x, at the height of the nose's wings (the alae anchors), and
/// [`HINGE_DEPTH_FACE_WIDTHS`] behind the front of the chin.
fn jaw_hinge(anchors: &HeadAnchors, skin: &[Vec3], chin: &[u32]) -> Vec3 {
    let alae: Vec<f64> = ["nose.01", "nose.03"]
        .iter()
        .filter_map(|k| anchors.points.get(*k).map(|p| p.y))
        .collect();
    let y = if alae.is_empty() {
        (anchors.lo.y + anchors.hi.y) / 2.0
    } else {
        alae.iter().sum::<f64>() / alae.len() as f64
    };
    let front = chin
        .iter()
        .map(|&v| skin[v as usize].z)
        .fold(f32::NEG_INFINITY, f32::max);
    let front = if front.is_finite() {
        f64::from(front)
    } else {
        skin.iter()
            .map(|p| f64::from(p.z))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let (lo, hi) = anchors
        .group_box("face.", 0.0)
        .unwrap_or((anchors.lo, anchors.hi));
    let width = hi.x - lo.x;
    Vec3::new(
        anchors.centre_x() as f32,
        y as f32,
        (front - HINGE_DEPTH_FACE_WIDTHS * width) as f32,
    )
}

/// What happened to each part, for the summary and the report.
pub struct PartSummary {
    /// The part's label.
    pub label: String,
    /// Its role.
    pub role: PartRole,
    /// Its vertex count.
    pub vertices: usize,
    /// For followers: vertices that found the skin; for the jaw: the RMS
    /// residual of the chin's rigid fit at the first jaw channel (metres).
    pub detail: Option<String>,
}

/// Writes the asset with the rig's channels (`skin_deltas`, over the merged
/// skin) on the skin and the head's other parts: [`part_targets`], then
/// [`write_targets`].
pub fn write(
    target: &Character,
    skin_mesh: &Mesh,
    skin_triangles: &[[u32; 3]],
    names: &[String],
    skin_deltas: Vec<VertexDeltas>,
    normal_targets: bool,
    out: &Path,
) -> FormatResult<(Vec<PartSummary>, Option<VrmExpressions>)> {
    let (added, summary) = part_targets(
        target,
        skin_mesh.positions(),
        skin_triangles,
        names,
        skin_deltas,
    );
    let vrm = write_targets(target, names, added, normal_targets, out)?;
    Ok((summary, vrm))
}

/// The rig's channels (`skin_deltas`, one per name, over the merged skin
/// at `skin_positions`) on every part that moves: the skin's split into its
/// parts, the followers', the jaw's and the eyes' (skull and still parts
/// get none). Movements are in the frame the rig worked in (the head's, for
/// a turned character).
pub fn part_targets(
    target: &Character,
    skin_positions: &[Vec3],
    skin_triangles: &[[u32; 3]],
    names: &[String],
    skin_deltas: Vec<VertexDeltas>,
) -> (Vec<PartTargets>, Vec<PartSummary>) {
    let asset = &target.asset;
    let motions: Vec<ChannelMotion> = names.iter().map(|n| channel_motion(n)).collect();
    // The jaw is fitted to the chin as the rig gave it (the cavity's new
    // motion comes from that fit and must not feed it back).
    let rigged = SkinMotion {
        positions: skin_positions,
        triangles: skin_triangles,
        chin: &target.chin,
        hinge: target.hinge,
        deltas: &skin_deltas,
        motions: &motions,
        mouth: target.mouth,
    };
    // The skin's own mouth cavity (hidden behind the lips, where the maps
    // see nothing) moves as a cavity part does.
    let with_cavity: Option<Vec<VertexDeltas>> = target.cavity.as_ref().map(|cavity| {
        names
            .iter()
            .zip(&skin_deltas)
            .map(|(name, d)| cavity.apply(skin_positions, name, d.clone()))
            .collect()
    });
    let motion = SkinMotion {
        deltas: with_cavity.as_deref().unwrap_or(&skin_deltas),
        ..rigged
    };
    let mut added = Vec::new();
    let mut summary = Vec::new();
    for (k, part) in asset.parts.iter().enumerate() {
        let role = target.roles[k];
        let mut detail = None;
        let deltas = match role {
            // Split off below, once the other parts have used the skin's movement.
            PartRole::Skin => {
                let start = target.skin.iter().find(|(j, _)| *j == k).map_or(0, |s| s.1);
                let end = start + part.positions.len() as u32;
                let inside = target.cavity.as_ref().map_or(0, |c| {
                    c.cavity
                        .iter()
                        .filter(|(v, _)| (start..end).contains(v))
                        .count()
                });
                if inside > 0 {
                    detail = Some(format!(
                        "{inside} vertices of a mouth cavity behind the lips: floor with the jaw, roof with the skull"
                    ));
                }
                None
            }
            PartRole::Follow => {
                let reach = 0.1 * target.face_width;
                let followers = Followers::new(&motion, &part.positions, reach);
                detail = Some(format!(
                    "{} of {} vertices on the skin",
                    followers.attached(),
                    part.positions.len()
                ));
                Some(part_deltas(
                    role,
                    &part.positions,
                    &motion,
                    None,
                    Some(&followers),
                ))
            }
            PartRole::Mouth => {
                detail = Some(match target.mouth {
                    Some(_) => "floor with the jaw, roof with the skull".to_owned(),
                    None => "no mouth corners among the anchors: still".to_owned(),
                });
                Some(part_deltas(role, &part.positions, &rigged, None, None))
            }
            PartRole::Jaw => {
                // Reported at jawOpen where there is one, else the first jaw channel.
                let first_jaw = names
                    .iter()
                    .position(|n| {
                        channel_motion(n) == ChannelMotion::Jaw && (n == "jawOpen" || n == "AU27")
                    })
                    .or_else(|| motions.iter().position(|m| *m == ChannelMotion::Jaw));
                detail = Some(
                    match first_jaw.and_then(|c| {
                        jaw_motion(
                            motion.positions,
                            &target.chin,
                            &skin_deltas[c],
                            target.hinge,
                        )
                    }) {
                        Some((_, rms)) => format!(
                            "chin fit on {} vertices, RMS {:.2} mm at {}",
                            target.chin.len(),
                            rms * 1e3,
                            names[first_jaw.unwrap_or(0)]
                        ),
                        None if first_jaw.is_none() => "no jaw channel".to_owned(),
                        None => format!(
                            "the chin ({} vertices) gave no rigid fit: still",
                            target.chin.len()
                        ),
                    },
                );
                Some(part_deltas(role, &part.positions, &rigged, None, None))
            }
            PartRole::Eye => {
                let side = if eye_centre(&part.positions).x >= target.centre_x {
                    Side::Left
                } else {
                    Side::Right
                };
                detail = Some(format!("{side:?} eye"));
                Some(part_deltas(
                    role,
                    &part.positions,
                    &motion,
                    Some(side),
                    None,
                ))
            }
            PartRole::Skull | PartRole::Still => None,
        };
        if let Some(deltas) = deltas {
            added.push(PartTargets { part: k, deltas });
        }
        summary.push(PartSummary {
            label: part.label(),
            role,
            vertices: part.positions.len(),
            detail,
        });
    }
    // The skin's channels (its cavity moved), split into its parts (one
    // part takes them whole).
    let skin_deltas = with_cavity.unwrap_or(skin_deltas);
    if let [(k, _)] = target.skin[..] {
        added.push(PartTargets {
            part: k,
            deltas: skin_deltas,
        });
    } else {
        for &(k, start) in &target.skin {
            let ids: Vec<u32> = (start..start + asset.parts[k].positions.len() as u32).collect();
            added.push(PartTargets {
                part: k,
                deltas: skin_deltas.iter().map(|d| d.select(&ids)).collect(),
            });
        }
    }
    (added, summary)
}

/// Writes the character's asset to `out` with `added` ([`part_targets`]'
/// movements, named `names`), each turned back into the scene's frame
/// where the character was rigged in its head's.
///
/// # Errors
/// What [`crate::gltf::write_gltf_asset`] refuses.
pub fn write_targets(
    target: &Character,
    names: &[String],
    mut added: Vec<PartTargets>,
    normal_targets: bool,
    out: &Path,
) -> FormatResult<Option<VrmExpressions>> {
    if let Some(turn) = &target.head_turn {
        for part in &mut added {
            for deltas in &mut part.deltas {
                deltas.map_stored(|v| turn.model_from_head_vector(v));
            }
        }
    }
    let options = crate::gltf::AssetOptions { normal_targets };
    crate::gltf::write_gltf_asset(&target.asset, names, &added, &options, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_front_of_a_part_is_found_inside_its_triangles_only() {
        // One triangle tilted in depth, either winding; a point inside, on
        // its mirror image across a corner, and outside.
        let corners = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(0.0, 1.0, 2.0),
        ];
        for triangle in [[0, 1, 2], [0, 2, 1]] {
            let part = AssetPart::for_tests(corners.to_vec(), vec![triangle]);
            let z = front_z(&part, DVec2::new(0.25, 0.25)).expect("inside");
            assert!((z - 0.75).abs() < 1e-6, "{z}");
            assert_eq!(
                front_z(&part, DVec2::new(-0.25, 0.25)),
                None,
                "mirrored across a"
            );
            assert_eq!(front_z(&part, DVec2::new(0.8, 0.8)), None, "outside");
        }
    }

    #[test]
    fn part_flags_name_a_part_and_a_role() {
        let flag = parse_part_flag("Eyelashes = follow").expect("flag");
        assert_eq!(
            (flag.name.as_str(), flag.role),
            ("Eyelashes", PartRole::Follow)
        );
        assert!(parse_part_flag("Eyelashes").is_err());
        assert!(parse_part_flag("=eye").is_err());
        assert!(parse_part_flag("Eyes=wink").is_err());
    }
}
