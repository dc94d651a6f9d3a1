//! What the application works on, without any UI: the loaded reference (its
//! maps and frontal image), the target (mesh, frame, frontal image), the
//! anchors of both in pixels, the warp and blend check they give, the rig and
//! the posed mesh. Every view reads this; edits go through its methods so the
//! derived parts stay current.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use movemap_core::align::anchors::{shared_pairs, AnchorPairs, AnchorSet, AnchorSpace};
use movemap_core::align::rbf::{Kernel, RbfTransform};
use movemap_core::align::warp::{blend_half, warp_field, warp_image_rgb, VectorMode};
use movemap_core::glam::{DVec2, Vec3};
use movemap_core::maps::build::{build_reference_maps, BuildOptions, ChannelSelection};
use movemap_core::maps::normalise::Normalisation;
use movemap_core::render::{render_frontal, RgbImage};
use movemap_core::rig::{
    rig_target as rig_with_settings, ReferenceMesh, Rig, RigChannel, RigOptions, RigReport,
    RigSettings, RigTarget, RELATIVE_EPSILON,
};
use movemap_core::{LengthUnit, MapFrame, Mesh, MovementMaps, VertexDeltas};
use movemap_io::reference_sidecar::ReferenceSidecar;
use rayon::prelude::*;

use crate::jobs::Progress;
use crate::project::{KernelName, Lookup, Project, Settings, Vectors};

/// The bundled assets ([`movemap_io::bundled::assets_dir`]).
pub fn bundled_assets() -> Result<PathBuf> {
    movemap_io::bundled::assets_dir().context(movemap_io::bundled::NOT_FOUND)
}

/// The reference subject, ready to use.
pub struct Reference {
    /// Its mesh file.
    pub path: PathBuf,
    /// The movement maps (shapes, then AUs).
    pub maps: MovementMaps,
    /// The neutral mesh, its mapped triangles and per-vertex displacements.
    pub surface: ReferenceMesh,
    /// The frontal image in the maps' frame.
    pub image: RgbImage,
    /// Longest displacement per channel (model units).
    pub max_length: Vec<f32>,
}

/// The target model, ready to use.
pub struct Target {
    /// Its mesh file.
    pub path: PathBuf,
    /// The mesh.
    pub mesh: Mesh,
    /// Its triangles (vertex ids).
    pub triangles: Vec<[u32; 3]>,
    /// Its frontal frame.
    pub frame: MapFrame,
    /// Its frontal image.
    pub image: RgbImage,
    /// A turned target's head frame and its file's own positions: `mesh`
    /// stands in the head frame, exports are turned back.
    pub turn: Option<TargetTurn>,
    /// Per-vertex colours (sRGB) of a glTF/VRM character's materials
    /// (`None` for any other target).
    pub colours: Option<Vec<[u8; 3]>>,
    /// A glTF/VRM character with anchors: its parts told apart, the skin the
    /// rig works on. `mesh` is all its parts joined, in the asset's order.
    pub character: Option<TargetCharacter>,
    /// Why a character with anchors could not have its parts told apart
    /// (it is then rigged as one mesh; the window shows this).
    pub character_error: Option<String>,
}

/// A character as the GUI rigs it: the skin is rigged from the maps, the
/// other parts (eyes, teeth, tongue, lashes) take their movement from the
/// skin's as `movemap rig` gives them ([`movemap_io::character`]).
pub struct TargetCharacter {
    /// The asset and its parts' roles (positions in the head frame).
    pub character: movemap_io::character::Character,
    /// The skin parts merged (head frame), what the rig works on.
    pub skin_positions: Vec<Vec3>,
    /// The merged skin's triangles.
    pub skin_triangles: Vec<[u32; 3]>,
    /// Where each of the asset's parts starts in [`Target::mesh`].
    pub part_starts: Vec<u32>,
}

impl Target {
    /// Whether the target was read as a glTF/VRM character (its parts in
    /// their materials' colours; told apart once it has anchors).
    pub fn is_character_asset(&self) -> bool {
        self.colours.is_some()
    }
}

/// How a turned target stands in its head frame.
pub struct TargetTurn {
    /// The head frame (as anchor and project files record it).
    pub head_from_model: movemap_io::anchors_json::HeadFromModel,
    /// The positions as the file has them.
    pub model_positions: Vec<Vec3>,
}

/// Reads the reference and builds its maps (steps 0–0.4 of `progress`).
pub fn load_reference(project: &Project, progress: &Progress) -> Result<Reference> {
    let path = match &project.reference_mesh {
        Some(p) => p.clone(),
        None => bundled_assets()?.join("ict/reference.glb"),
    };
    progress.step(0.02, format!("reading {}", path.display()))?;
    let mesh = movemap_io::read_mesh(&path)?;
    if mesh.morph_targets().is_empty() {
        bail!(
            "{}: the reference has no morph targets (expressions)",
            path.display()
        );
    }
    if mesh.unit() == LengthUnit::Unknown {
        bail!("{}: the reference's unit is not recorded", path.display());
    }
    let sidecar = ReferenceSidecar::beside(&path);
    let options = BuildOptions {
        size_px: project.settings.map_size_px,
        normalisation: sidecar
            .as_ref()
            .and_then(ReferenceSidecar::normalisation)
            .unwrap_or(Normalisation::None),
        channels: ChannelSelection::Both,
        groups: sidecar.and_then(|s| s.map_groups),
        ..BuildOptions::default()
    };
    progress.step(0.15, "building the movement maps".into())?;
    let mut built = build_reference_maps(&mesh, &mesh.morph_target_shapes(), &options)
        .with_context(|| format!("{}: building the maps", path.display()))?;
    let surface = built
        .take_reference_mesh(mesh.positions())
        .with_context(|| format!("{}: the reference mesh", path.display()))?;
    // The lines where the maps jump depend on the maps alone: found once
    // here, not at every re-rig.
    movemap_core::rig::keep_line_pixels(&mut built.maps, &RigOptions::default());
    progress.step(0.3, "rendering the reference".into())?;
    let image = render_frontal(
        &mesh,
        None,
        &built.maps.frame,
        &mesh.triangulate().corners,
        None,
    );
    let max_length = (0..built.maps.channels.len())
        .map(|c| built.maps.max_length(c))
        .collect();
    Ok(Reference {
        path,
        surface,
        maps: built.maps,
        image,
        max_length,
    })
}

/// Reads the target and renders its frontal image.
pub fn load_target(project: &Project, progress: &Progress) -> Result<Option<Target>> {
    let Some(path) = project.target_mesh.clone() else {
        return Ok(None);
    };
    progress.step(0.45, format!("reading {}", path.display()))?;
    if movemap_io::character::is_asset(&path) {
        let asset = movemap_io::gltf::read_gltf_asset(&path)?;
        // A head movemap wrote reads back as the mesh it holds.
        if !asset.written_by_movemap() {
            return load_character(project, path, asset, progress).map(Some);
        }
    }
    let mut mesh = movemap_io::read_mesh_with_unit(&path, project.target_unit)?;
    // A turned head stands in its head frame.
    let turn = project.target_head_from_model.map(|head| {
        let model_positions = mesh.positions().to_vec();
        for p in mesh.positions_mut() {
            *p = head.head_from_model_point(*p);
        }
        TargetTurn {
            head_from_model: head,
            model_positions,
        }
    });
    let movemap_io::target::LoadedTarget {
        mesh,
        triangles,
        frame,
    } = movemap_io::target::target_from_mesh(
        mesh,
        &path,
        movemap_io::target::TargetFrame::Fit {
            size_px: project.settings.frame_size_px,
        },
    )?;
    progress.step(0.55, "rendering the target".into())?;
    let image = render_frontal(&mesh, None, &frame, &mesh.triangulate().corners, None);
    Ok(Some(Target {
        path,
        mesh,
        triangles,
        frame,
        image,
        turn,
        colours: None,
        character: None,
        character_error: None,
    }))
}

/// The points of `positions` whose frontal projection lies inside `frame`
/// (a character's head, where the frame is fitted to it).
pub fn in_frame(positions: &[Vec3], frame: &MapFrame) -> Vec<Vec3> {
    let [w, h] = frame.size_px.map(|s| s as f32);
    positions
        .iter()
        .copied()
        .filter(|p| {
            let px = frame.pixel_from_model_point(p.truncate());
            (0.0..=w).contains(&px.x) && (0.0..=h).contains(&px.y)
        })
        .collect()
}

/// All of an asset's parts joined in its order (positions as the parts
/// hold them), and where each starts.
fn joined_parts(asset: &movemap_io::gltf::GltfAsset) -> (Vec<Vec3>, Vec<[u32; 3]>, Vec<u32>) {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let mut starts = Vec::new();
    for part in &asset.parts {
        let start = positions.len() as u32;
        starts.push(start);
        positions.extend_from_slice(&part.positions);
        triangles.extend(part.triangles.iter().map(|t| t.map(|v| v + start)));
    }
    (positions, triangles, starts)
}

/// A glTF/VRM character: every part shown in its material's colours; with
/// target anchors, its parts told apart and the frame fitted to its head
/// (a whole body's face fills the frontal image as a head's does).
fn load_character(
    project: &Project,
    path: PathBuf,
    asset: movemap_io::gltf::GltfAsset,
    progress: &Progress,
) -> Result<Target> {
    let colours: Vec<[u8; 3]> = asset.vertex_colours().into_iter().flatten().collect();
    let (model_positions, triangles, part_starts) = joined_parts(&asset);
    let head = project.target_head_from_model;
    let turned = |positions: &[Vec3]| -> Vec<Vec3> {
        match &head {
            Some(h) => positions
                .iter()
                .map(|p| h.head_from_model_point(*p))
                .collect(),
            None => positions.to_vec(),
        }
    };
    let mut character_error = None;
    // Named in errors: the anchors come from the project.
    let anchors_path = Path::new("the project's target anchors");
    let told_apart = match &project.target_anchors {
        Some(set) => match movemap_io::character::from_asset(
            asset,
            set,
            head,
            anchors_path,
            &[],
            project.settings.frame_size_px,
        ) {
            Ok(told) => Some(told),
            Err(e) => {
                // Rigged as one mesh rather than not opened at all.
                character_error = Some(format!(
                    "{e}: the character's parts were not told apart, it is rigged as one mesh"
                ));
                None
            }
        },
        None => None,
    };
    let (positions, frame, character) = match told_apart {
        Some((character, skin)) => {
            let (positions, _, _) = joined_parts(&character.asset);
            let skin_positions = skin.mesh.positions().to_vec();
            (
                positions,
                Some(skin.frame),
                Some(TargetCharacter {
                    character,
                    skin_positions,
                    skin_triangles: skin.triangles,
                    part_starts,
                }),
            )
        }
        None => (turned(&model_positions), None, None),
    };
    let mut mesh = Mesh::from_triangles(positions, &triangles)
        .with_context(|| format!("{}: joining the character's parts", path.display()))?;
    mesh.set_unit(LengthUnit::Metre);
    let frame = match frame {
        Some(frame) => frame,
        None => movemap_io::target::fitted_frame(&mesh, &triangles, project.settings.frame_size_px)
            .with_context(|| {
                format!("{}: the character has no faces with extent", path.display())
            })?,
    };
    progress.step(0.55, "rendering the target".into())?;
    let image = render_frontal(&mesh, None, &frame, &mesh.triangulate().corners, None);
    Ok(Target {
        path,
        mesh,
        triangles,
        frame,
        image,
        turn: head.map(|head_from_model| TargetTurn {
            head_from_model,
            model_positions,
        }),
        colours: Some(colours),
        character,
        character_error,
    })
}

/// The anchors of both sides in their frames' pixels, and what they give.
pub struct Alignment {
    /// Reference anchors, reference map pixels.
    pub reference_px: BTreeMap<String, DVec2>,
    /// Target anchors, target frame pixels.
    pub target_px: BTreeMap<String, DVec2>,
    /// W: target pixel → reference pixel (None with fewer than 3 shared anchors).
    pub warp: Option<RbfTransform>,
    /// The anchor pairs W was fitted on (with W).
    pub pairs: Option<AnchorPairs>,
    /// Why there is no warp.
    pub warp_error: Option<String>,
    /// The reference image warped onto the target frame.
    pub warped: Option<RgbImage>,
    /// 50:50 blend of the warped reference over the target.
    pub blend: Option<RgbImage>,
}

/// A loaded project: everything the views show.
pub struct Session {
    /// The project (anchors there are refreshed from `alignment` on save).
    pub project: Project,
    /// The reference (shared with rigging jobs).
    pub reference: Arc<Reference>,
    /// The target, when the project has one (shared with rigging jobs).
    pub target: Option<Arc<Target>>,
    /// Anchors, warp, blend.
    pub alignment: Alignment,
    /// The rig of the target (None until rigged or after anchors moved).
    pub rig: Option<Rig>,
    /// What the last rig did (where each vertex's movement came from, the
    /// mouth line or why the anchors were used alone).
    pub rig_report: Option<RigReport>,
    /// Channel names of the rig (the maps' channels).
    pub channel_names: Vec<String>,
    /// Weights per channel, in channel order.
    pub weights: Vec<f32>,
    /// The target posed by `weights` (its neutral without a rig).
    pub posed: Vec<Vec3>,
}

fn anchors_in_pixels(
    set: &AnchorSet,
    frame: &MapFrame,
    what: &str,
) -> Result<BTreeMap<String, DVec2>> {
    set.in_pixels(frame)
        .with_context(|| format!("anchors of the {what}"))
}

fn kernel_of(name: KernelName) -> Kernel {
    match name {
        KernelName::ThinPlate => Kernel::ThinPlate,
        KernelName::Linear => Kernel::Linear,
    }
}

impl Session {
    /// Loads a project (the long part: run it off the UI thread).
    pub fn load(project: Project, progress: &Progress) -> Result<Session> {
        let reference = load_reference(&project, progress)?;
        let target = load_target(&project, progress)?;
        progress.step(0.65, "anchors and warp".into())?;
        // The bundled anchors belong to the bundled reference only; another
        // reference starts without anchors (place them in the align view).
        let reference_set = match (&project.reference_anchors, &project.reference_mesh) {
            (Some(set), _) => Some(set.clone()),
            (None, None) => Some(movemap_io::anchors_json::read_anchors(
                &bundled_assets()?.join("ict/anchors.json"),
            )?),
            (None, Some(_)) => None,
        };
        let reference_px = match &reference_set {
            Some(set) => anchors_in_pixels(set, &reference.maps.frame, "reference")?,
            None => BTreeMap::new(),
        };
        let target_px = match (&project.target_anchors, &target) {
            (Some(set), Some(t)) => anchors_in_pixels(set, &t.frame, "target")?,
            _ => BTreeMap::new(),
        };
        let channel_names: Vec<String> = reference
            .maps
            .channels
            .iter()
            .map(|c| c.name.clone())
            .collect();
        let weights = channel_names
            .iter()
            .map(|n| project.weights.get(n).copied().unwrap_or(0.0))
            .collect();
        let posed = target
            .as_ref()
            .map(|t| t.mesh.positions().to_vec())
            .unwrap_or_default();
        let mut session = Session {
            project,
            reference: Arc::new(reference),
            target: target.map(Arc::new),
            alignment: Alignment {
                reference_px,
                target_px,
                warp: None,
                pairs: None,
                warp_error: None,
                warped: None,
                blend: None,
            },
            rig: None,
            rig_report: None,
            channel_names,
            weights,
            posed,
        };
        session.refit();
        if session.alignment.warp.is_some() {
            progress.step(0.75, "rigging the target".into())?;
            if let Some((rig, report)) = session.build_rig_with_report()? {
                session.rig = Some(rig);
                session.rig_report = Some(report);
            }
            session.pose();
        }
        progress.step(1.0, "ready".into())?;
        Ok(session)
    }

    /// Refits the warp and redraws the blend check after anchors moved
    /// (the rig goes stale: [`Session::build_rig`] makes a new one).
    pub fn refit(&mut self) {
        let a = &mut self.alignment;
        (a.warp, a.pairs, a.warped, a.blend, a.warp_error) = (None, None, None, None, None);
        let Some(target) = &self.target else {
            return;
        };
        let pairs = match shared_pairs(&a.reference_px, &a.target_px) {
            Ok(p) => p,
            Err(e) => {
                a.warp_error = Some(e.to_string());
                return;
            }
        };
        let settings = &self.project.settings;
        match RbfTransform::fit(
            &pairs.target,
            &pairs.reference,
            kernel_of(settings.kernel),
            settings.smoothing,
        ) {
            Ok(warp) => {
                let field = warp_field(
                    &self.reference.maps.frame,
                    target.frame,
                    &warp,
                    VectorMode::None,
                    None,
                );
                let warped = warp_image_rgb(
                    &self.reference.image.pixels,
                    self.reference.image.size_px,
                    &field,
                );
                a.blend = Some(RgbImage {
                    size_px: target.frame.size_px,
                    pixels: blend_half(&warped, &target.image.pixels),
                });
                a.warped = Some(RgbImage {
                    size_px: target.frame.size_px,
                    pixels: warped,
                });
                a.warp = Some(warp);
                a.pairs = Some(pairs);
            }
            Err(e) => a.warp_error = Some(e.to_string()),
        }
    }

    /// Rigs the target on the current anchors (None without target or warp).
    pub fn build_rig(&self) -> Result<Option<Rig>> {
        Ok(self.build_rig_with_report()?.map(|(rig, _)| rig))
    }

    /// [`Session::build_rig`] with the rig's report.
    pub fn build_rig_with_report(&self) -> Result<Option<(Rig, RigReport)>> {
        let (Some(target), Some(_), Some(pairs)) =
            (&self.target, &self.alignment.warp, &self.alignment.pairs)
        else {
            return Ok(None);
        };
        rig_target(
            &self.reference,
            target,
            pairs,
            &self.project.settings,
            &self.channel_names,
        )
        .map(Some)
    }

    /// Recomputes `posed` from `weights` (the target's neutral without a rig).
    pub fn pose(&mut self) {
        let Some(target) = &self.target else {
            return;
        };
        match &self.rig {
            Some(rig) => {
                if rig
                    .pose(target.mesh.positions(), &self.weights, &mut self.posed)
                    .is_err()
                {
                    self.posed = target.mesh.positions().to_vec();
                }
            }
            None => self.posed = target.mesh.positions().to_vec(),
        }
    }

    /// Sets one channel's weight and reposes.
    pub fn set_weight(&mut self, channel: usize, weight: f32) {
        if let Some(w) = self.weights.get_mut(channel) {
            *w = weight;
            self.pose();
        }
    }

    /// The project as it stands now: anchors from the alignment (model
    /// space), weights by name.
    pub fn current_project(&self) -> Project {
        let mut project = self.project.clone();
        let model_set = |px: &BTreeMap<String, DVec2>, frame: &MapFrame, unit: LengthUnit| {
            let set = AnchorSet {
                space: AnchorSpace::Image {
                    size_px: frame.size_px,
                },
                unit,
                points: px.clone(),
            };
            AnchorSet {
                space: AnchorSpace::Model,
                unit,
                points: set.in_model(frame),
            }
        };
        let frame = &self.reference.maps.frame;
        project.reference_anchors =
            Some(model_set(&self.alignment.reference_px, frame, frame.unit));
        if let Some(t) = &self.target {
            project.target_anchors = (!self.alignment.target_px.is_empty())
                .then(|| model_set(&self.alignment.target_px, &t.frame, t.frame.unit));
        }
        project.weights = self
            .channel_names
            .iter()
            .zip(&self.weights)
            .filter(|(_, w)| **w != 0.0)
            .map(|(n, w)| (n.clone(), *w))
            .collect();
        project
    }

    /// The target with one morph target per channel (what `movemap rig` writes).
    pub fn rigged_mesh(&self) -> Result<Mesh> {
        let (Some(target), Some(rig)) = (&self.target, &self.rig) else {
            bail!("nothing to export: the target is not rigged yet");
        };
        let mut parts = target.mesh.clone().into_parts();
        parts.morph_targets.clear();
        // A turned target is written back in its file's own frame.
        if let Some(turn) = &target.turn {
            parts.positions.clone_from(&turn.model_positions);
        }
        let mut mesh = Mesh::new(parts)?;
        for channel in &rig.channels {
            let mut deltas = channel.to_dense(rig.vertex_count);
            if let Some(turn) = &target.turn {
                for d in &mut deltas {
                    *d = turn.head_from_model.model_from_head_vector(*d);
                }
            }
            mesh.push_morph_target(movemap_core::MorphTarget {
                name: channel.name.clone(),
                position_deltas: deltas.into(),
            })?;
        }
        Ok(mesh)
    }

    /// Whether the target is a character with its parts told apart (its
    /// rig is exported as the whole asset: [`Session::write_rigged_character`]).
    pub fn is_character(&self) -> bool {
        self.target.as_ref().is_some_and(|t| t.character.is_some())
    }

    /// Writes a character's whole asset with the rig's movements to `out`
    /// (`.glb`, or `.vrm` for a VRM), named as `movemap rig` names a
    /// character's (ARKit's names, each the sum of the channels that make
    /// it); returns what was written, for the status line.
    pub fn write_rigged_character(&self, out: &Path) -> Result<String> {
        let (Some(target), Some(rig)) = (&self.target, &self.rig) else {
            bail!("nothing to export: the target is not rigged yet");
        };
        let Some(c) = &target.character else {
            bail!("the target is not a glTF/VRM character");
        };
        let asset = &c.character.asset;
        let extension = out
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match extension.as_deref() {
            Some("glb") => {}
            Some("vrm") if asset.vrm_version().is_some() => {}
            Some("vrm") => bail!(
                "{}: {} is not a VRM (no VRMC_vrm or VRM extension), so the rig cannot be one; write it as .glb",
                out.display(),
                target.path.display()
            ),
            _ => bail!(
                "{}: a character's rig is written as .glb (or .vrm for a VRM)",
                out.display()
            ),
        }
        if std::path::absolute(out).ok() == std::path::absolute(&target.path).ok() {
            bail!(
                "{}: is the character itself; write the rig to another file",
                out.display()
            );
        }
        let dense: Vec<Vec<Vec3>> = rig
            .channels
            .par_iter()
            .map(|channel| channel.to_dense(rig.vertex_count))
            .collect();
        let (made, missing) = movemap_core::arkit::arkit_from_channels(&self.channel_names);
        let recipe: Vec<(String, Vec<usize>)> = if made.is_empty() {
            (0..self.channel_names.len())
                .map(|k| (self.channel_names[k].clone(), vec![k]))
                .collect()
        } else {
            made.into_iter()
                .map(|(key, sources)| (key.arkit_name(), sources))
                .collect()
        };
        let sums: Vec<Vec<Vec3>> = recipe
            .par_iter()
            .map(|(_, sources)| movemap_core::arkit::sum_of_channels(sources, |k| &dense[k]))
            .collect();
        let names: Vec<String> = recipe.into_iter().map(|(n, _)| n).collect();
        let mut added = Vec::new();
        for (k, part) in asset.parts.iter().enumerate() {
            use movemap_core::rig::parts::PartRole;
            if matches!(c.character.roles[k], PartRole::Skull | PartRole::Still) {
                continue;
            }
            let start = c.part_starts[k] as usize;
            let end = start + part.positions.len();
            added.push(movemap_io::gltf::PartTargets {
                part: k,
                deltas: sums
                    .iter()
                    .map(|d| VertexDeltas::keeping_longer_than(&d[start..end], 0.0))
                    .collect(),
            });
        }
        let vrm = movemap_io::character::write_targets(&c.character, &names, added, false, out)?;
        let mut notice = format!(
            "wrote {} (the whole character with {} morph targets on {} parts",
            out.display(),
            names.len(),
            asset.parts.len()
        );
        if let Some(vrm) = vrm {
            notice.push_str(&format!(
                "; VRM {}: {} presets and {} perfect-sync expressions bound",
                vrm.version,
                vrm.presets_added.len(),
                vrm.custom_added
            ));
        }
        notice.push(')');
        if !missing.is_empty() {
            let names: Vec<String> = missing.iter().map(|k| k.arkit_name()).collect();
            notice.push_str(&format!("; no channel makes {}", names.join(", ")));
        }
        if let Some((note, _)) = c.character.eye_bones_note() {
            notice.push_str(&format!("; note: {note}"));
        }
        Ok(notice)
    }

    /// The target posed as it is now.
    pub fn posed_mesh(&self) -> Result<Mesh> {
        let Some(target) = &self.target else {
            bail!("nothing to export: the project has no target");
        };
        let mut parts = target.mesh.clone().into_parts();
        parts.morph_targets.clear();
        parts.positions = match &target.turn {
            Some(turn) => self
                .posed
                .iter()
                .map(|p| turn.head_from_model.model_from_head_point(*p))
                .collect(),
            None => self.posed.clone(),
        };
        Ok(Mesh::new(parts)?)
    }
}

/// The settings of [`movemap_core::rig::rig_target`] a project's settings give
/// (what `movemap rig` does with the same flags).
pub fn rig_settings(settings: &Settings) -> RigSettings {
    RigSettings {
        lookup: match settings.lookup {
            Lookup::Map => movemap_core::rig::Lookup::Map,
            Lookup::Surface => movemap_core::rig::Lookup::Surface,
            Lookup::Registered => movemap_core::rig::Lookup::Registered,
        },
        kernel: kernel_of(settings.kernel),
        smoothing: settings.smoothing,
        options: RigOptions {
            vectors: match settings.vectors {
                Vectors::Similarity => VectorMode::Similarity,
                Vectors::Units => VectorMode::Units,
            },
            ..RigOptions::default()
        },
        ..RigSettings::default()
    }
}

/// The rig of `target` from `reference`'s maps on the anchor `pairs` with
/// `settings`, through the one rig path ([`movemap_core::rig::rig_target`]),
/// and its report.
pub fn rig_target(
    reference: &Reference,
    target: &Target,
    pairs: &AnchorPairs,
    settings: &Settings,
    names: &[String],
) -> Result<(Rig, RigReport)> {
    // A character's skin is rigged; its other parts follow it.
    let (positions, triangles) = match &target.character {
        Some(c) => (&c.skin_positions[..], &c.skin_triangles[..]),
        None => (target.mesh.positions(), &target.triangles[..]),
    };
    let rigged = rig_with_settings(
        &reference.maps,
        Some(&reference.surface),
        &RigTarget {
            positions,
            triangles,
            frame: &target.frame,
        },
        pairs,
        &rig_settings(settings),
    )?;
    let Some(c) = &target.character else {
        // A mesh's own mouth cavity moves with the jaw, as `movemap rig`
        // moves it.
        let points: BTreeMap<String, DVec2> = pairs
            .names
            .iter()
            .zip(&pairs.target)
            .filter_map(|(name, px)| {
                let model = target.frame.model_from_pixel_point(px.as_vec2())?;
                Some((name.clone(), model.as_dvec2()))
            })
            .collect();
        let mut result = rigged.result;
        if let Some(cavity) =
            movemap_io::character::SkinCavity::find(&points, positions, triangles, &target.frame)
        {
            result.deltas = std::mem::take(&mut result.deltas)
                .into_iter()
                .zip(names)
                .map(|(d, name)| cavity.apply(positions, name, d))
                .collect();
        }
        return Ok((result.into_rig(names, RELATIVE_EPSILON), rigged.report));
    };
    let (added, _) = movemap_io::character::part_targets(
        &c.character,
        &c.skin_positions,
        &c.skin_triangles,
        names,
        rigged.result.deltas,
    );
    let vertex_count = target.mesh.vertex_count();
    let channels = names
        .par_iter()
        .enumerate()
        .map(|(channel, name)| {
            let mut dense = vec![Vec3::ZERO; vertex_count];
            for part in &added {
                let start = c.part_starts[part.part] as usize;
                for (v, d) in part.deltas[channel].moving() {
                    dense[start + v as usize] = d;
                }
            }
            RigChannel::from_dense(name.clone(), &dense, RELATIVE_EPSILON)
        })
        .collect();
    Ok((
        Rig {
            vertex_count,
            channels,
        },
        rigged.report,
    ))
}
