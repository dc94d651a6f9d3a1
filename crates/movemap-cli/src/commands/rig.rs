//! `movemap rig`: a blendshape rig of any target mesh from the reference maps
//! (paper §4): one morph target per channel.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use movemap_core::glam::{DVec2, Vec2, Vec3};
use movemap_core::rig::{
    rig_target_each, HiddenFill, MouthLineFit, RigOptions, RigSettings, RigTarget,
};
use movemap_core::{LengthUnit, MapFrame, Mesh, MorphTarget, VertexDeltas};
use movemap_io::target::{load_target, LoadedTarget, TargetFrame};
use serde_json::json;

use super::align::{AnchorWarp, Vectors, WarpArgs};

/// How vertices the frontal map cannot see are filled.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Hidden {
    /// They do not move.
    Zero,
    /// They copy the nearest sampled vertex (over the mesh), up to the fade distance.
    Nearest,
    /// A smooth fill from the sampled vertices that fades to zero (default).
    Diffuse,
}

/// How each vertex finds its movement.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Lookup {
    /// The paper's rule: sample the frontal maps where the warp sends the
    /// vertex (moved to the nearest point of the maps' surface within 2 px).
    Map,
    /// 3D correspondence: the closest point of the reference surface with a
    /// compatible normal (the reference mesh stored in the maps file).
    Surface,
    /// The surface lookup on the reference's surface fitted to the target
    /// first by non-rigid ICP (dense registration).
    Registered,
}

/// Which channels a rig gets, and how they are named.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Names {
    /// The maps' channels as they are: ICT-FaceKit's shapes (`eyeBlink_L`), then FACS AUs.
    Maps,
    /// ARKit's shapes in ARKit's order and spelling (`eyeBlinkLeft`, `browInnerUp`), made from
    /// the maps' shapes (split sides added); `tongueOut` has no ICT-FaceKit source.
    Arkit,
    /// The maps' shapes alone, in ICT-FaceKit's spelling (`eyeBlink_L`).
    Ict,
    /// The FACS Action Units alone (`AU1`, `AU12`, …).
    Au,
    /// ARKit's shapes, then the AUs.
    Both,
}

/// Output layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RigFormat {
    /// One GLB with a morph target per channel (names in `mesh.extras.targetNames`).
    Glb,
    /// A folder: `neutral.obj` and one `<channel>.obj` per channel.
    ObjDir,
}

/// Arguments of `movemap rig`.
#[derive(clap::Args)]
pub struct Args {
    /// Reference movement maps (from `build-maps`).
    #[arg(long)]
    pub maps: PathBuf,
    /// Anchors on the reference. Required with --target-anchors; without
    /// both, the target's are found on it and the reference's are those
    /// found on the reference when the maps were built (stored in them), so
    /// like is paired with like; both are written beside the rig.
    #[arg(long)]
    pub reference_anchors: Option<PathBuf>,
    /// The target mesh (.obj, .ply, .gltf, .glb).
    #[arg(long, required_unless_present = "image", conflicts_with = "image")]
    pub target: Option<PathBuf>,
    /// A frontal photo as the target (paper Fig. 8): a flat grid over the
    /// face (--grid squares across), textured with the photo; anchors in its
    /// image space. Also writes `<out>.json`, the photo's frame, for `pose --frame`.
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// Squares across the face box of a photo target (68 → about 4,600 squares).
    #[arg(long, default_value_t = 68)]
    pub grid: u32,
    /// Anchors on the target (model space, or image space of --target-frame).
    /// Without it, the face is found on the target (its frontal render, or the
    /// photo), the anchors are placed by the rule and written to
    /// `<out>.anchors.json`, to edit and pass back here.
    #[arg(long)]
    pub target_anchors: Option<PathBuf>,
    /// The target's frame (`movemap render`'s `.json`); default: the frame
    /// `movemap render` fits to the mesh at --size.
    #[arg(long)]
    pub target_frame: Option<PathBuf>,
    /// Output: a .glb, or a folder with --format obj-dir.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Output layout.
    #[arg(long, value_enum, default_value = "glb")]
    pub format: RigFormat,
    /// Which channels, named how: the maps' own, ARKit's shapes, ICT's shapes, the AUs, or
    /// ARKit's and the AUs. Default: `arkit` for a glTF/VRM character (what ARKit and VRM
    /// users drive), `maps` for a mesh.
    #[arg(long, value_enum)]
    pub names: Option<Names>,
    /// Only these channels (comma-separated names; shapes in any spelling), in this order.
    #[arg(long, value_delimiter = ',')]
    pub channels: Option<Vec<String>>,
    /// How each vertex finds its movement. Default: `registered` where the maps file holds
    /// the reference's mesh (every `build-maps` file does; best on people it was not tuned
    /// on, see docs/rig-accuracy-people.md), `map` for a photo or maps without the mesh.
    #[arg(long, value_enum)]
    pub lookup: Option<Lookup>,
    /// How vertices hidden in the frontal view (or outside the map) are filled.
    #[arg(long, value_enum, default_value = "diffuse")]
    pub hidden: Hidden,
    /// Distance over the mesh, in target frame pixels, over which filled values fade to zero.
    #[arg(long, default_value_t = 24.0, value_parser = crate::values::non_negative)]
    pub fade_px: f64,
    /// How displacement vectors are carried into the target (similarity: the
    /// faces' size ratio by their feature anchors, drawn toward life size
    /// where both units are known; measured best on people it was not tuned
    /// on, see docs/rig-accuracy-people.md).
    #[arg(long, value_enum, default_value = "similarity")]
    pub vectors: Vectors,
    /// The anchor warp's kernel and smoothing.
    #[command(flatten)]
    pub warp: WarpArgs,
    /// Size of the fitted target frame when --target-frame is not given.
    #[arg(long, default_value_t = 512, value_parser = crate::values::size_px)]
    pub size: u32,
    /// Unit of the target's coordinates when the file does not record one.
    #[arg(long)]
    pub unit: Option<LengthUnit>,
    /// Also write a JSON report (vertex counts, hidden share, timings).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Give every morph target NORMAL deltas too (shading follows the
    /// expression; it about doubles the morph data).
    #[arg(long)]
    pub normal_targets: bool,
    /// For a glTF/VRM character: what a part does, NAME=ROLE (a node, mesh or
    /// material name; ROLE: skin, follow, jaw, skull, mouth, eye, still); parts not
    /// named are found from the anchors, their names and their shape.
    #[arg(long = "part", value_name = "NAME=ROLE", value_parser = movemap_io::character::parse_part_flag, value_delimiter = ',')]
    pub parts: Vec<movemap_io::character::PartFlag>,
}

/// The default target frame: the one `movemap render` fits.
pub fn default_frame(mesh: &Mesh, size: u32) -> Result<MapFrame> {
    movemap_io::target::fitted_frame(mesh, &mesh.triangles(), size)
        .context("the target has no faces")
}

impl Lookup {
    /// The core's lookup.
    pub fn core(self) -> movemap_core::rig::Lookup {
        match self {
            Lookup::Map => movemap_core::rig::Lookup::Map,
            Lookup::Surface => movemap_core::rig::Lookup::Surface,
            Lookup::Registered => movemap_core::rig::Lookup::Registered,
        }
    }
}

/// Above this share of the anchors' hull where the warp folds, `rig` warns
/// (the bundled MakeHuman head's warp folds on 0.31 %; above
/// [`movemap_core::rig::MAX_FOLDED_SHARE`] it refuses).
const FOLD_WARNING_SHARE: f64 = 0.005;

/// Above this share of vertices outside the maps, `rig` warns.
const OUTSIDE_WARNING_SHARE: f64 = 0.05;

/// Where `rig` writes the anchors it found when none were given
/// (`<out>.anchors.json`, `<out>.reference-anchors.json`).
pub fn detected_anchors_path(out: &Path, what: &str) -> PathBuf {
    let mut name = out.as_os_str().to_owned();
    name.push(format!(".{what}.json"));
    PathBuf::from(name)
}

/// Runs `movemap rig`.
pub fn run(args: &Args) -> Result<()> {
    let inputs: Vec<&Path> = std::iter::once(&args.maps)
        .chain(&args.reference_anchors)
        .chain(&args.target_anchors)
        .chain(&args.target)
        .chain(&args.image)
        .chain(&args.target_frame)
        .map(PathBuf::as_path)
        .collect();
    // A glTF/VRM target comes back whole (the asset with its new targets).
    let asset_mode = args.image.is_none()
        && args.format == RigFormat::Glb
        && args
            .target
            .as_deref()
            .is_some_and(movemap_io::character::is_asset);
    // A photo's frame, or a character's head frame, is written beside the rig.
    let photo_frame = (args.image.is_some() || asset_mode).then(|| super::sidecar_path(&args.out));
    // Anchors found on the target are written beside the rig.
    let detected_anchors = args
        .target_anchors
        .is_none()
        .then(|| detected_anchors_path(&args.out, "anchors"));
    if args.target_anchors.is_some() && args.reference_anchors.is_none() {
        bail!("--target-anchors needs --reference-anchors (placed the same way on the reference); or give neither, and both are found");
    }
    if let (None, Some(reference)) = (&args.target_anchors, &args.reference_anchors) {
        // Measured on the evaluation subject: anchors found on the target
        // against hand-placed ones on the reference, 25 % error; found on
        // both, 9 % (docs/rig-accuracy.md).
        eprintln!(
            "warning: the target's anchors will be found by the face detector, but the reference's are given ({}): unless they were found the same way, the two conventions differ and the rig suffers; leave out --reference-anchors to use those found on the reference when the maps were built",
            reference.display()
        );
    }
    let stored_reference_anchors = args
        .reference_anchors
        .is_none()
        .then(|| detected_anchors_path(&args.out, "reference-anchors"));
    let files: Vec<&Path> = (args.format == RigFormat::Glb)
        .then_some(args.out.as_path())
        .into_iter()
        .chain(args.report.as_deref())
        .chain(photo_frame.as_deref())
        .chain(detected_anchors.as_deref())
        .chain(stored_reference_anchors.as_deref())
        .collect();
    let folders: Vec<&Path> = (args.format == RigFormat::ObjDir)
        .then_some(args.out.as_path())
        .into_iter()
        .collect();
    crate::outputs::check(&inputs, &files, &folders)?;
    if !asset_mode && !args.parts.is_empty() {
        bail!("--part names parts of a glTF/VRM character (--target .glb, .gltf or .vrm, written as .glb or .vrm)");
    }
    let vrm_out = args
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("vrm"));
    if args.format == RigFormat::Glb {
        if vrm_out && !asset_mode {
            bail!(
                "{}: a VRM needs a humanoid skeleton (hips, spine, head, arms, legs), which a head mesh does not have; write the rig as .glb",
                args.out.display()
            );
        }
        let allowed: &[&str] = if asset_mode {
            &["glb", "vrm"]
        } else {
            &["glb"]
        };
        crate::outputs::expect_extension(&args.out, allowed, "a rig (or use --format obj-dir)")?;
    }
    if let Some(report) = &args.report {
        crate::outputs::expect_extension(report, &["json"], "the report (JSON)")?;
    }
    let started = Instant::now();
    // The lookup asked for, or the default: registered, which reads the
    // reference mesh where the maps file has one; a photo is flat, its depth
    // says nothing of which surface a point lies on: the map lookup.
    let wanted = args.lookup.unwrap_or(if args.image.is_some() {
        Lookup::Map
    } else {
        Lookup::Registered
    });
    // The maps and the target are read side by side (the target's read is
    // mostly one thread's parsing; the maps' decoding takes what is left).
    let read_maps = || -> Result<(
        movemap_core::MovementMaps,
        Option<movemap_core::rig::ReferenceMesh>,
        f64,
        serde_json::Value,
    )> {
        let started = Instant::now();
        // The surface lookups need the reference mesh stored beside the maps:
        // both come from one decoding of the file.
        let (maps, reference, found) = match wanted {
            // Channels picked by the maps' own names: only those are decoded.
            // (A character's default is ARKit's names, known once it is read.)
            Lookup::Map => match (&args.channels, args.names.or((!asset_mode).then_some(Names::Maps))) {
                (Some(only), Some(Names::Maps)) => {
                    let (maps, header) =
                        movemap_io::maps_exr::read_reference_maps_exr_channels(&args.maps, only)?;
                    (maps, None, header.source["found_anchors"].clone())
                }
                _ => {
                    let (maps, header) = movemap_io::maps_exr::read_reference_maps_exr(&args.maps)?;
                    (maps, None, header.source["found_anchors"].clone())
                }
            },
            Lookup::Surface | Lookup::Registered => {
                let (maps, header, mesh) =
                    movemap_io::maps_exr::read_reference_maps_exr_with_mesh(&args.maps)?;
                match (mesh, args.lookup) {
                    (Some(mesh), _) => (maps, Some(mesh), header.source["found_anchors"].clone()),
                    (None, None) => {
                        eprintln!(
                            "{}: holds no reference mesh (maps from another tool, or written before it was stored): --lookup map",
                            args.maps.display()
                        );
                        (maps, None, header.source["found_anchors"].clone())
                    }
                    (None, Some(_)) => bail!(
                        "{}: holds no reference mesh for --lookup surface or registered (rebuild it with `movemap build-maps`)",
                        args.maps.display()
                    ),
                }
            }
        };
        Ok((maps, reference, started.elapsed().as_secs_f64() * 1e3, found))
    };
    #[allow(clippy::type_complexity)]
    let read_target = || -> Result<(
        LoadedTarget,
        PathBuf,
        f64,
        Option<movemap_io::character::Character>,
        PathBuf,
        Option<movemap_io::anchors_json::HeadFromModel>,
    )> {
        let started = Instant::now();
        // A mesh target read for its face is not read again.
        let mut read_once: Option<Mesh> = None;
        let target_anchors = match (&args.target_anchors, &detected_anchors) {
            (Some(path), _) => path.clone(),
            (None, Some(out)) => {
                let detected = match (&args.image, &args.target) {
                    (Some(photo), _) => super::detect::on_photo(&super::load_rgb(photo)?, photo)?,
                    (None, Some(path)) => {
                        let mesh = movemap_io::read_mesh_with_unit(path, args.unit)?;
                        let detected = super::detect::on_mesh(&mesh, path, None)?;
                        read_once = Some(mesh);
                        detected
                    }
                    (None, None) => bail!("give --target MESH or --image PHOTO"),
                };
                detected.report();
                detected.write(out)?;
                let with = stored_reference_anchors.as_ref().map_or(String::new(), |r| {
                    format!(", with --reference-anchors {}", r.display())
                });
                eprintln!(
                    "no --target-anchors: wrote the {} anchors found to {} (to adjust: edit them and pass --target-anchors{with})",
                    detected.set.points.len(),
                    out.display()
                );
                out.clone()
            }
            (None, None) => unreachable!("a path for detected anchors when none are given"),
        };
        // Anchors placed in a turned head's frame say so: the target is
        // rigged in that frame and its movements turned back.
        let bytes = std::fs::read(&target_anchors)
            .with_context(|| format!("cannot read {}", target_anchors.display()))?;
        let head = movemap_io::anchors_json::parse_head_from_model(&bytes, &target_anchors)?;
        if head.is_some() && (args.image.is_some() || args.target_frame.is_some()) {
            bail!(
                "{}: the anchors are in a turned head's frame (head_from_model), which only a mesh or a character rigged in its fitted frame takes; leave out --target-frame",
                target_anchors.display(),
            );
        }
        if asset_mode {
            let path = args.target.as_ref().expect("asset mode has a target");
            let loaded =
                movemap_io::character::load(path, &target_anchors, &args.parts, args.size)?;
            if vrm_out && loaded.as_ref().is_none_or(|(a, _)| a.asset.vrm_version().is_none()) {
                bail!(
                    "{}: {} is not a VRM (no VRMC_vrm or VRM extension), so the rig cannot be one; write it as .glb",
                    args.out.display(),
                    path.display()
                );
            }
            match loaded {
                Some((asset, target)) => {
                    return Ok((target, path.clone(), started.elapsed().as_secs_f64() * 1e3, Some(asset), target_anchors, None));
                }
                // A head movemap wrote: rigged as the mesh it holds.
                None if !args.parts.is_empty() => bail!(
                    "{}: a mesh movemap wrote is rigged as one mesh; --part is for characters",
                    path.display()
                ),
                None => {}
            }
        }
        let (target, name) = match (&args.target, &args.image) {
            (_, Some(photo)) => {
                let (mesh, frame) = photo_target(photo, &target_anchors, args.grid)?;
                let triangles = mesh.triangles();
                let target = LoadedTarget {
                    mesh,
                    triangles,
                    frame,
                };
                (target, photo.clone())
            }
            (Some(path), None) => {
                let frame = match &args.target_frame {
                    Some(frame_path) => TargetFrame::File(frame_path),
                    None => TargetFrame::Fit { size_px: args.size },
                };
                let target = match read_once.take() {
                    Some(mesh) => movemap_io::target::target_from_mesh(mesh, path, frame)?,
                    None => load_target(path, args.unit, frame)?,
                };
                (target, path.clone())
            }
            (None, None) => bail!("give --target MESH or --image PHOTO"),
        };
        Ok((target, name, started.elapsed().as_secs_f64() * 1e3, None, target_anchors, head))
    };
    let (maps_read, target_read) = rayon::join(read_maps, read_target);
    // The maps' error first, as when they were read first.
    let (maps, reference, maps_ms, found_reference) = maps_read?;
    // A surface lookup without the mesh was refused above unless it was the
    // default, which then falls back to the map lookup.
    let lookup = if reference.is_none() {
        Lookup::Map
    } else {
        wanted
    };
    let reference_anchors = match (&args.reference_anchors, &stored_reference_anchors) {
        (Some(path), _) => path.clone(),
        (None, Some(out)) => {
            if found_reference.is_null() {
                bail!(
                    "{}: holds no anchors found on its reference (made by an older movemap, or its reference showed no face): rebuild it with `movemap build-maps`, or give --reference-anchors and --target-anchors",
                    args.maps.display()
                );
            }
            let bytes = serde_json::to_vec(&found_reference)?;
            let set = movemap_io::anchors_json::parse_anchors(&bytes, &args.maps)?;
            movemap_io::anchors_json::write_anchors(out, &set)?;
            eprintln!(
                "no --reference-anchors: wrote the {} anchors found on the reference when {} was built to {}",
                set.points.len(),
                args.maps.display(),
                out.display()
            );
            out.clone()
        }
        (None, None) => unreachable!("a path for the stored reference anchors when none are given"),
    };
    let (target, target_name, target_ms, asset, target_anchors, head) = target_read?;
    // A turned head: its frame fitted to it turned (the anchors' frame), the
    // positions the rig sees turned, the movements turned back at the end.
    let head = head.map(|h| {
        let turned: Vec<Vec3> = target
            .mesh
            .positions()
            .iter()
            .map(|p| h.head_from_model_point(*p))
            .collect();
        (h, turned)
    });
    let target = match &head {
        Some((_, turned)) => {
            let frame = MapFrame::fit_to_triangles(
                turned,
                &target.triangles,
                args.size,
                movemap_io::target::TARGET_FRAME_MARGIN,
                target.mesh.unit(),
            )
            .with_context(|| format!("{}: no faces with extent", target_name.display()))?;
            LoadedTarget { frame, ..target }
        }
        None => target,
    };
    let warp = AnchorWarp::pairs(
        &maps.frame,
        &target.frame,
        &reference_anchors,
        &target_anchors,
        &args.warp,
    )?;
    if matches!(args.vectors, Vectors::Units) && target.mesh.unit() == LengthUnit::Unknown {
        bail!(
            "{}: --vectors units keeps each movement's physical length, so it needs the target's unit, which the file does not record: give --unit (mm, cm, dm, m)",
            target_name.display()
        );
    }
    if args.image.is_none() {
        let xs = warp.pairs.target.iter().filter_map(|p| {
            let model = target.frame.model_from_pixel_point(p.as_vec2())?;
            Some(f64::from(model.x))
        });
        if let Some(width) = movemap_io::target::implausible_face_width(target.mesh.unit(), xs) {
            eprintln!(
                "warning: {}: its anchors span {:.3} m across in {} (a life-size face is 0.12–0.20 m): is the unit right? (--unit)",
                target_name.display(),
                width,
                target.mesh.unit()
            );
        }
    }
    // The lines where the maps jump (closed lips, eyelids) belong to the
    // maps: found over all their channels before any are picked or named,
    // so that a rig of jawOpen alone guards the lips as a rig of all does.
    let lines_started = Instant::now();
    // Files from `build-maps` hold them; other maps have them found here.
    let mut maps = maps;
    movemap_core::rig::keep_line_pixels(&mut maps, &RigOptions::default());
    let lines_ms = lines_started.elapsed().as_secs_f64() * 1e3;
    let names = args.names.unwrap_or(if asset.is_some() {
        Names::Arkit
    } else {
        Names::Maps
    });
    let (maps, reference) = name_channels(maps, reference, names, &args.maps)?;
    let maps = select_channels(maps, args.channels.as_deref(), &args.maps)?;
    let settings = RigSettings {
        lookup: lookup.core(),
        kernel: warp.kernel,
        smoothing: warp.smoothing,
        // A photo is flat: no depth shows where its lips meet (the deepest
        // point of a flat cross-section is any), so its warp takes the
        // anchors alone.
        mouth_line: args.image.is_none(),
        options: RigOptions {
            vectors: args.vectors.mode(),
            hidden: match args.hidden {
                Hidden::Zero => HiddenFill::Zero,
                Hidden::Nearest => HiddenFill::Nearest,
                Hidden::Diffuse => HiddenFill::Diffuse,
            },
            fade_px: args.fade_px,
            // A photo is flat: its depth says nothing about which surface of the
            // reference a point belongs to.
            occlusion_px: if args.image.is_some() {
                0.0
            } else {
                RigOptions::default().occlusion_px
            },
            ..RigOptions::default()
        },
        ..RigSettings::default()
    };
    let read_ms = started.elapsed().as_secs_f64() * 1e3;
    if args.format == RigFormat::Glb
        && !(asset_mode && vrm_out)
        && movemap_io::MeshFormat::from_path(&args.out)? != movemap_io::MeshFormat::Glb
    {
        bail!(
            "{}: a rig is written as .glb (or use --format obj-dir)",
            args.out.display()
        );
    }
    let rig_started = Instant::now();
    let LoadedTarget {
        mesh: target_mesh,
        triangles,
        frame: target_frame,
    } = target;
    // Replace whatever morph targets the input had.
    let mut parts = target_mesh.into_parts();
    parts.morph_targets.clear();
    let mut mesh = Mesh::new(parts)?;
    let n = mesh.vertex_count();
    let channel_names: Vec<String> = maps.channels.iter().map(|c| c.name.clone()).collect();
    // A GLB is written channel by channel as the rig hands them over, so
    // the whole rig is never held (a 2 M-vertex head's is a gigabyte). The
    // time spent writing (the base mesh here, each channel as it comes, the
    // document at the end) is the report's `write`, not the rig's.
    let write_started = Instant::now();
    let mut streamed = match args.format {
        // A character is written whole once the other parts have their movement.
        RigFormat::Glb if asset.is_some() => None,
        RigFormat::Glb => {
            let name = args
                .out
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("mesh");
            Some(movemap_io::gltf::GlbTargetWriter::new(
                &mesh,
                name,
                &channel_names,
                &movemap_io::gltf::GlbOptions {
                    normal_targets: args.normal_targets,
                },
                &args.out,
            )?)
        }
        RigFormat::ObjDir => None,
    };
    // A mesh's own mouth cavity (hidden behind the lips) moves with the
    // jaw as a character's does (a character's parts are moved in
    // `character::write`; a photo is flat).
    let rig_positions = head.as_ref().map_or(mesh.positions(), |(_, turned)| turned);
    let cavity = match (&asset, &args.image) {
        (None, None) => {
            let points: std::collections::BTreeMap<String, movemap_core::glam::DVec2> = warp
                .pairs
                .names
                .iter()
                .zip(&warp.pairs.target)
                .filter_map(|(name, px)| {
                    let model = target_frame.model_from_pixel_point(px.as_vec2())?;
                    Some((name.clone(), model.as_dvec2()))
                })
                .collect();
            movemap_io::character::SkinCavity::find(
                &points,
                rig_positions,
                &triangles,
                &target_frame,
            )
        }
        _ => None,
    };
    let mut kept: Vec<VertexDeltas> = Vec::new();
    let mut write_error: Option<movemap_io::FormatError> = None;
    let mut write_s = write_started.elapsed().as_secs_f64();
    let rigged = rig_target_each(
        &maps,
        reference.as_ref(),
        &RigTarget {
            positions: rig_positions,
            triangles: &triangles,
            frame: &target_frame,
        },
        &warp.pairs,
        &settings,
        &mut |c, mut deltas| {
            if let Some(cavity) = &cavity {
                deltas = cavity.apply(rig_positions, &channel_names[c], deltas);
            }
            if let Some((h, _)) = &head {
                // Back into the model's frame.
                deltas.map_stored(|v| h.model_from_head_vector(v));
            }
            match &mut streamed {
                Some(writer) if write_error.is_none() => {
                    let t = Instant::now();
                    // Channels come in order: the c-th is the c-th name.
                    debug_assert!(c < channel_names.len());
                    if let Err(e) = writer.push(&deltas) {
                        write_error = Some(e);
                    }
                    write_s += t.elapsed().as_secs_f64();
                }
                Some(_) => {}
                None => kept.push(deltas),
            }
        },
    )
    .with_context(|| format!("rigging {}", target_name.display()))?;
    if let Some(e) = write_error {
        return Err(e.into());
    }
    let rig_ms = (rig_started.elapsed().as_secs_f64() - write_s) * 1e3;
    let report = &rigged.report;
    let counts = report.counts;
    // The maps are done with: their memory is not held while the rig is written.
    drop(maps);
    drop(reference);
    let finish_started = Instant::now();
    let mut part_summary = Vec::new();
    let mut vrm_summary = None;
    match streamed {
        Some(writer) => writer.finish()?,
        None if asset.is_some() => {
            let asset = asset.as_ref().expect("checked");
            (part_summary, vrm_summary) = movemap_io::character::write(
                asset,
                &mesh,
                &triangles,
                &channel_names,
                std::mem::take(&mut kept),
                args.normal_targets,
                &args.out,
            )?;
        }
        None => {
            for (name, deltas) in channel_names.iter().zip(kept) {
                mesh.push_morph_target(MorphTarget {
                    name: name.clone(),
                    position_deltas: deltas,
                })?;
            }
            write_obj_dir(&args.out, &mesh)?;
        }
    }
    if let Some(photo) = &args.image {
        // The photo's frame, for `pose --frame` (written after the rig, so a
        // failed run leaves nothing).
        movemap_io::frame_json::write_frame_json(
            &super::sidecar_path(&args.out),
            &target_frame,
            json!({"photo": photo.display().to_string(), "generator": concat!("movemap ", env!("CARGO_PKG_VERSION"))}),
        )?;
    } else if let Some(character) = &asset {
        // The head's frame, for `pose --frame` (a close-up of the face; a
        // turned character's turn with it).
        movemap_io::frame_json::write_frame_json_in_head(
            &super::sidecar_path(&args.out),
            &target_frame,
            character.head_turn.as_ref(),
            json!({"character": target_name.display().to_string(), "generator": concat!("movemap ", env!("CARGO_PKG_VERSION"))}),
        )?;
    }
    let write_ms = (write_s + finish_started.elapsed().as_secs_f64()) * 1e3;
    let total_ms = started.elapsed().as_secs_f64() * 1e3;
    let share = |k: usize| 100.0 * k as f64 / n as f64;
    let mouth_line_points = report.mouth_line.as_ref().map_or(0, |m| m.target_px.len());
    eprintln!(
        "wrote {} ({} channels on {} vertices, {}; matched on the reference surface {:.1} %, sampled {:.1} %, hidden {:.1} %, outside the map {:.1} %, on a line of the map {:.1} %; {} anchors{}{}; rig {:.0} ms, write {:.0} ms, total {:.0} ms)",
        args.out.display(),
        channel_names.len(),
        n,
        match (args.format, mesh.unit()) {
            (RigFormat::Glb, unit @ (LengthUnit::Millimetre | LengthUnit::Centimetre | LengthUnit::Decimetre)) =>
                format!("{unit}, written in metres"),
            (_, unit) => unit.to_string(),
        },
        share(counts.matched_on_surface),
        share(counts.sampled),
        share(counts.hidden),
        share(counts.outside_map),
        share(counts.on_line),
        report.anchors.len(),
        match &report.mouth_line {
            None => String::new(),
            Some(MouthLineFit { fallback: Some(why), .. }) => format!(" (anchors alone: {why})"),
            Some(m) => format!(" and {} mouth-line points", m.target_px.len()),
        },
        match report.face_turn {
            Some(t) if t.yaw_deg.abs() >= 0.05 || t.roll_deg.abs() >= 0.05 => format!(
                "; movements turned with the face (yaw {:.1}°, roll {:.1}°)",
                t.yaw_deg, t.roll_deg
            ),
            _ => String::new(),
        },
        rig_ms,
        write_ms,
        total_ms
    );
    if !report.lids_held.is_empty() {
        let held: Vec<String> = report
            .lids_held
            .iter()
            .map(|(name, factor)| format!("{name} ×{factor:.2}"))
            .collect();
        eprintln!(
            "  lids held where they meet: {} (at full weight they would have passed through each other)",
            held.join(", ")
        );
    }
    if let Some(vrm) = &vrm_summary {
        eprintln!("  {}", super::rig_asset::vrm_line(vrm));
    }
    if let Some(cavity) = &cavity {
        eprintln!(
            "  the mouth cavity: {} vertices hidden behind the lips, floor with the jaw, roof with the skull",
            cavity.len()
        );
    }
    if let Some((note, eyes)) = asset.as_ref().and_then(|a| a.eye_bones_note()) {
        let parts: Vec<String> = eyes.iter().map(|n| format!("--part {n}=still")).collect();
        eprintln!(
            "note: {note}; to leave the eyes to the bones, rig with {}",
            parts.join(" ")
        );
    }
    for part in &part_summary {
        eprintln!(
            "  {}: {} ({} vertices{})",
            part.label,
            part.role.name(),
            part.vertices,
            part.detail
                .as_ref()
                .map_or(String::new(), |d| format!("; {d}"))
        );
    }
    if let Some(share) = report.neck_left_out {
        eprintln!(
            "warning: {}: the neck's anchors were left out: with them the warp folded {:.1} % of the face (the neck's silhouette is far from where the reference's is); the face's anchors alone do not fold. Check the neck in the blend image (`movemap align`).",
            target_name.display(),
            100.0 * share
        );
    }
    if report.flipped_winding {
        eprintln!(
            "note: {}: its triangles face away from the viewer in the frontal view (flipped winding); the rig took them the other way round",
            target_name.display()
        );
    }
    if let (Some(turn), None) = (report.head_rotation, &args.image) {
        if turn.is_turned() {
            eprintln!(
                "warning: the head is turned {:.0}° from the reference's frontal pose (yaw {:.0}°, pitch {:.0}°, roll {:.0}°, from {} anchors): a frontal map rigs a turned head badly; rotate it to face +z (y up) first",
                turn.angle_deg, turn.yaw_deg, turn.pitch_deg, turn.roll_deg, turn.anchors
            );
        }
    }
    // The default vectors scale every movement by the faces' size ratio: far
    // from 1, a blink pushes the lids through each other or leaves them open
    // (docs/rig-accuracy-people.md).
    if let (Vectors::Similarity, Some(warning)) =
        (args.vectors, report.far_physical_scale_warning())
    {
        eprintln!(
            "warning: {}: {warning}: --vectors units keeps the movements' physical length",
            target_name.display(),
        );
    }
    // Where a unit is unknown (not a photo: its pixels have none) the
    // default vectors cannot draw the face's scale toward life size: said,
    // not silent.
    if matches!(args.vectors, Vectors::Similarity)
        && report.unit_ratio.is_none()
        && args.image.is_none()
    {
        let whose = if target_frame.unit == LengthUnit::Unknown {
            "its unit is unknown"
        } else {
            "the maps' unit is unknown"
        };
        eprintln!(
            "note: {}: {whose}, so its movements are scaled by its face's size alone ({:.3}×; with both units known, they are drawn toward life size: --unit)",
            target_name.display(),
            report.face_scale,
        );
    }
    if report.folded_share > FOLD_WARNING_SHARE {
        eprintln!(
            "warning: the anchor warp folds on {:.2} % of the face: check the anchors",
            100.0 * report.folded_share
        );
    }
    // A character's body lies outside its face: only what lies within the
    // anchors' box counts.
    let outside_share = if asset.is_some() {
        let (lo, hi) = warp.pairs.target.iter().fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let (mut inside, mut outside) = (0usize, 0usize);
        for (p, source) in mesh.positions().iter().zip(&rigged.result.source) {
            let px = target_frame.pixel_from_model_point(p.truncate()).as_dvec2();
            if px.cmpge(lo).all() && px.cmple(hi).all() {
                inside += 1;
                outside += usize::from(*source == movemap_core::rig::VertexSource::Uncovered);
            }
        }
        outside as f64 / inside.max(1) as f64
    } else {
        counts.outside_share()
    };
    if outside_share > OUTSIDE_WARNING_SHARE {
        eprintln!(
            "warning: {:.1} % of the target's vertices fall outside the reference's maps and were filled: check the anchors and the target's frame",
            100.0 * outside_share
        );
    }
    if let Some(path) = &args.report {
        let report = json!({
            "generator": concat!("movemap ", env!("CARGO_PKG_VERSION")),
            "target": target_name.display().to_string(),
            "vertices": n,
            "channels": channel_names,
            "sampled": counts.sampled,
            "hidden": counts.hidden,
            "outside_map": counts.outside_map,
            "on_line": counts.on_line,
            "matched_on_surface": counts.matched_on_surface,
            "lookup": format!("{lookup:?}"),
            "anchors_used": report.anchors,
            "mouth_line_points": mouth_line_points,
            "mouth_line_px": report.mouth_line.as_ref().map(|m| m.target_px.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>()),
            "mouth_line_fallback": report.mouth_line.as_ref().and_then(|m| m.fallback.clone()),
            "max_anchor_residual_px": report.max_anchor_residual_px,
            "folded_share": report.folded_share,
            "neck_left_out_folded_share": report.neck_left_out,
            "face_scale": report.face_scale,
            "physical_face_scale": report.physical_scale(),
            "movement_scale": report.movement_scale,
            "physical_movement_scale": report.physical_movement_scale(),
            "head_rotation_deg": report.head_rotation.map(|t| json!({"angle": t.angle_deg, "yaw": t.yaw_deg, "pitch": t.pitch_deg, "roll": t.roll_deg, "anchors": t.anchors})),
            "face_turn_deg": report.face_turn.map(|t| json!({"yaw": t.yaw_deg, "roll": t.roll_deg, "pitch_not_used": t.pitch_deg, "pairs": t.pairs})),
            "lids_held": report.lids_held.iter().map(|(channel, factor)| json!({"channel": channel, "factor": factor})).collect::<Vec<_>>(),
            "flipped_winding": report.flipped_winding,
            "parts": part_summary.iter().map(|p| json!({"part": p.label, "role": p.role.name(), "vertices": p.vertices, "detail": p.detail})).collect::<Vec<_>>(),
            "hidden_fill": format!("{:?}", settings.options.hidden),
            "time_ms": {"read": read_ms, "read_maps": maps_ms, "read_target": target_ms, "map_lines": lines_ms, "warp": report.warp_ms, "lookup": report.lookup_ms, "rig": rig_ms, "write": write_ms, "total": total_ms},
            "vertex_source": rigged.result.source.iter().map(|s| *s as u8).collect::<Vec<_>>(),
        });
        movemap_io::write_json_atomic(path, &report)?;
    }
    Ok(())
}

/// The channels `names` asks for, each the sum of some of the maps'
/// channels (and so of the reference mesh's, which carries the same ones).
pub fn name_channels(
    maps: movemap_core::MovementMaps,
    reference: Option<movemap_core::rig::ReferenceMesh>,
    names: Names,
    path: &Path,
) -> Result<(
    movemap_core::MovementMaps,
    Option<movemap_core::rig::ReferenceMesh>,
)> {
    let channel_names: Vec<String> = maps.channels.iter().map(|c| c.name.clone()).collect();
    let is_au = |name: &str| {
        movemap_core::facs::ICT_AU_CHANNELS
            .iter()
            .any(|a| a.name == name)
    };
    let one = |pick: &dyn Fn(&str) -> bool| -> Vec<(String, Vec<usize>)> {
        channel_names
            .iter()
            .enumerate()
            .filter(|(_, n)| pick(n))
            .map(|(k, n)| (n.clone(), vec![k]))
            .collect()
    };
    let arkit = || {
        let (made, missing) = movemap_core::arkit::arkit_from_channels(&channel_names);
        if !missing.is_empty() && !made.is_empty() {
            let names: Vec<String> = missing.iter().map(|k| k.arkit_name()).collect();
            let why = if names == ["tongueOut"] {
                " (ICT-FaceKit has no tongue shape)"
            } else {
                ""
            };
            eprintln!(
                "note: {}: no channel makes ARKit's {}{why}: not in the rig",
                path.display(),
                names.join(", ")
            );
        }
        made.into_iter()
            .map(|(k, sources)| (k.arkit_name(), sources))
            .collect::<Vec<_>>()
    };
    let recipe: Vec<(String, Vec<usize>)> = match names {
        Names::Maps => return Ok((maps, reference)),
        Names::Ict => one(&|n| !is_au(n)),
        Names::Au => one(&|n| is_au(n)),
        Names::Arkit => arkit(),
        Names::Both => arkit().into_iter().chain(one(&|n| is_au(n))).collect(),
    };
    if recipe.is_empty() {
        bail!(
            "{}: none of its channels ({}) makes what --names {} asks for",
            path.display(),
            channel_names.join(", "),
            format!("{names:?}").to_lowercase()
        );
    }
    use movemap_core::arkit::sum_of_channels as sum;
    let reference = match reference {
        None => None,
        Some(mesh) => {
            let index: Vec<usize> = channel_names
                .iter()
                .map(|n| mesh.channels().iter().position(|c| c == n))
                .collect::<Option<_>>()
                .with_context(|| {
                    format!(
                        "{}: the reference mesh does not carry every channel of the maps",
                        path.display()
                    )
                })?;
            let deltas = recipe
                .iter()
                .map(|(_, sources)| sum(sources, |k| &mesh.deltas()[index[k]]))
                .collect();
            Some(movemap_core::rig::ReferenceMesh::new(
                mesh.positions().to_vec(),
                mesh.triangles().to_vec(),
                recipe.iter().map(|(n, _)| n.clone()).collect(),
                deltas,
            )?)
        }
    };
    let channels = recipe
        .iter()
        .map(|(name, sources)| movemap_core::MapChannel {
            name: name.clone(),
            displacement: {
                let mut total = maps.channels[sources[0]].displacement.clone();
                for &k in &sources[1..] {
                    total.add_assign(&maps.channels[k].displacement);
                }
                total
            },
        })
        .collect();
    Ok((movemap_core::MovementMaps { channels, ..maps }, reference))
}

/// Keeps the named channels, in the order given; an unknown name is an error.
pub fn select_channels(
    mut maps: movemap_core::MovementMaps,
    names: Option<&[String]>,
    path: &Path,
) -> Result<movemap_core::MovementMaps> {
    let Some(names) = names else {
        return Ok(maps);
    };
    let mut picked = Vec::with_capacity(names.len());
    // A shape is found in any spelling (`eyeBlink_L` in ARKit's names).
    let shape_of = |name: &str| match movemap_core::arkit::parse_shape_name(name) {
        Some(movemap_core::arkit::ShapeName::Shape(key)) => Some(key),
        _ => None,
    };
    for name in names {
        let found = maps
            .channels
            .iter()
            .position(|c| &c.name == name)
            .or_else(|| {
                let key = shape_of(name)?;
                maps.channels
                    .iter()
                    .position(|c| shape_of(&c.name) == Some(key))
            });
        let Some(k) = found else {
            let known: Vec<&str> = maps.channels.iter().map(|c| c.name.as_str()).collect();
            bail!(
                "{}: no channel {name:?} (it has {})",
                path.display(),
                known.join(", ")
            );
        };
        picked.push(maps.channels[k].clone());
    }
    maps.channels = picked;
    Ok(maps)
}

fn write_obj_dir(dir: &Path, rig: &Mesh) -> Result<()> {
    let mut neutral = rig.clone().into_parts();
    neutral.morph_targets.clear();
    let neutral = Mesh::new(neutral)?;
    let options = movemap_io::WriteOptions::default();
    movemap_io::write_mesh(&dir.join("neutral.obj"), &neutral, &options)?;
    for target in rig.morph_targets() {
        let safe: String = target
            .name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        let mut shape = neutral.clone();
        for (p, d) in shape
            .positions_mut()
            .iter_mut()
            .zip(target.position_deltas.iter())
        {
            *p += d;
        }
        movemap_io::write_mesh(&dir.join(format!("{safe}.obj")), &shape, &options)?;
    }
    Ok(())
}

/// A photo as a target: a flat grid of `grid` squares across the box of its
/// anchors (widened by half on each side, kept inside the photo), at z = 0 in
/// the photo's pixel units (x right, y up), with UVs into the photo; and the
/// photo's frame (pixel = model with y flipped).
pub fn photo_target(photo: &Path, anchors_path: &Path, grid: u32) -> Result<(Mesh, MapFrame)> {
    let (w, h) = image::image_dimensions(photo)
        .with_context(|| format!("cannot read image {}", photo.display()))?;
    let anchors = movemap_io::anchors_json::read_anchors(anchors_path)?;
    let movemap_core::align::anchors::AnchorSpace::Image { size_px } = anchors.space else {
        bail!(
            "{}: a photo target needs image-space anchors (\"space\": \"image\")",
            anchors_path.display()
        );
    };
    if size_px != [w, h] {
        bail!(
            "{}: anchors for a {}×{} image, but {} is {w}×{h}",
            anchors_path.display(),
            size_px[0],
            size_px[1],
            photo.display()
        );
    }
    if !(4..=1024).contains(&grid) {
        bail!("--grid {grid} is out of range (4 to 1024)");
    }
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for p in anchors.points.values() {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let pad = (hi - lo) * 0.5;
    let lo = (lo - pad).max(DVec2::ZERO);
    let hi = (hi + pad).min(DVec2::new(w as f64, h as f64));
    let cell = (hi - lo).max_element() / grid as f64;
    let (nx, ny) = (
        ((hi.x - lo.x) / cell).ceil() as u32,
        ((hi.y - lo.y) / cell).ceil() as u32,
    );
    let mut positions = Vec::new();
    let mut uvs = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            let px = (lo.x + i as f64 * cell).min(w as f64);
            let py = (lo.y + j as f64 * cell).min(h as f64);
            positions.push(Vec3::new(px as f32, (h as f64 - py) as f32, 0.0));
            uvs.push(Vec2::new(
                (px / w as f64) as f32,
                1.0 - (py / h as f64) as f32,
            ));
        }
    }
    let mut corner_positions = Vec::new();
    let mut face_offsets = vec![0u32];
    for j in 0..ny {
        for i in 0..nx {
            let a = j * (nx + 1) + i;
            // Counter-clockwise seen from +z (y up): bottom-left, bottom-right, top-right, top-left.
            corner_positions.extend([a + nx + 1, a + nx + 2, a + 1, a]);
            face_offsets.push(corner_positions.len() as u32);
        }
    }
    let uvs = movemap_core::CornerAttribute::per_vertex(uvs, &corner_positions);
    let mesh = Mesh::new(movemap_core::MeshParts {
        positions,
        face_offsets,
        corner_positions,
        uvs: Some(uvs),
        ..Default::default()
    })?;
    let frame = MapFrame {
        size_px: [w, h],
        pixel_from_model: [[1.0, 0.0, 0.0], [0.0, -1.0, h as f64]],
        unit: LengthUnit::Unknown,
    };
    Ok((mesh, frame))
}
