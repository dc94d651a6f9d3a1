//! `movemap rig`: a blendshape rig of any target mesh from the reference maps
//! (paper §4): one morph target per channel.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use movemap_core::glam::{DVec2, Vec2, Vec3};
use movemap_core::rig::{
    rig_vertices, rig_vertices_surface, HiddenFill, RigOptions, SurfaceOptions,
};
use movemap_core::{LengthUnit, MapFrame, Mesh, MorphTarget};
use serde_json::json;

use super::align::{AnchorWarp, Vectors, WarpArgs};
use movemap_core::align::mouth::fit_with_mouth_line;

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
    /// The paper's rule: sample the frontal maps where the warp sends the vertex.
    Map,
    /// 3D correspondence: the closest point of the reference surface with a
    /// compatible normal (the reference mesh stored in the maps file); the
    /// warp adds the mouth line of both faces to the anchors.
    Surface,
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
    /// Anchors on the reference.
    #[arg(long)]
    pub reference_anchors: PathBuf,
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
    #[arg(long)]
    pub target_anchors: PathBuf,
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
    /// Only these channels (comma-separated names), in this order.
    #[arg(long, value_delimiter = ',')]
    pub channels: Option<Vec<String>>,
    /// How each vertex finds its movement (surface: see docs/rig-accuracy.md).
    #[arg(long, value_enum, default_value = "map")]
    pub lookup: Lookup,
    /// How vertices hidden in the frontal view (or outside the map) are filled.
    #[arg(long, value_enum, default_value = "diffuse")]
    pub hidden: Hidden,
    /// Distance over the mesh, in target frame pixels, over which filled values fade to zero.
    #[arg(long, default_value_t = 24.0)]
    pub fade_px: f64,
    /// How displacement vectors are carried into the target (similarity: the
    /// warp's overall scale and the change of units; measured best, see docs/rig-accuracy.md).
    #[arg(long, value_enum, default_value = "similarity")]
    pub vectors: Vectors,
    /// The anchor warp's kernel and smoothing.
    #[command(flatten)]
    pub warp: WarpArgs,
    /// Size of the fitted target frame when --target-frame is not given.
    #[arg(long, default_value_t = 512)]
    pub size: u32,
    /// Unit of the target's coordinates when the file does not record one.
    #[arg(long)]
    pub unit: Option<LengthUnit>,
    /// Also write a JSON report (vertex counts, hidden share, timings).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// The default target frame: the one `movemap render` fits.
pub fn default_frame(mesh: &Mesh, size: u32) -> Result<MapFrame> {
    MapFrame::fit_to_triangles(mesh.positions(), &mesh.triangles(), size, 0.05, mesh.unit())
        .context("the target has no faces")
}

/// Runs `movemap rig`.
pub fn run(args: &Args) -> Result<()> {
    let started = Instant::now();
    let (maps, _) = movemap_io::maps_exr::read_maps_exr(&args.maps)?;
    let (mut target, target_frame, target_name) = match (&args.target, &args.image) {
        (_, Some(photo)) => {
            let (mesh, frame) = photo_target(photo, &args.target_anchors, args.grid)?;
            (mesh, frame, photo.clone())
        }
        (Some(path), None) => {
            let mesh = movemap_io::read_mesh_with_unit(path, args.unit)?;
            if mesh.vertex_count() == 0 || mesh.face_count() == 0 {
                bail!("{}: the mesh is empty", path.display());
            }
            if mesh.unit() == LengthUnit::Unknown {
                bail!(
                    "{}: the unit is not recorded in the file; give it with --unit (mm, cm, dm, m)",
                    path.display()
                );
            }
            let frame = match &args.target_frame {
                Some(frame_path) => movemap_io::frame_json::read_frame(frame_path)?,
                None => default_frame(&mesh, args.size)?,
            };
            if frame.unit != mesh.unit() {
                bail!(
                    "{}: the frame is in {} but the target in {}",
                    args.target_frame
                        .as_deref()
                        .unwrap_or(Path::new("--target-frame"))
                        .display(),
                    frame.unit,
                    mesh.unit()
                );
            }
            (mesh, frame, path.clone())
        }
        (None, None) => bail!("give --target MESH or --image PHOTO"),
    };
    let warp = AnchorWarp::fit(
        &maps.frame,
        &target_frame,
        &args.reference_anchors,
        &args.target_anchors,
        &args.warp,
    )?;
    let reference = match args.lookup {
        Lookup::Map => None,
        Lookup::Surface => {
            let Some(mesh) = movemap_io::maps_exr::read_maps_reference(&args.maps)? else {
                bail!(
                    "{}: holds no reference mesh for --lookup surface (rebuild it with `movemap build-maps`)",
                    args.maps.display()
                );
            };
            Some(mesh)
        }
    };
    let all_names: Vec<String> = maps.channels.iter().map(|c| c.name.clone()).collect();
    let maps = select_channels(maps, args.channels.as_deref(), &args.maps)?;
    let reference = reference.map(|mut mesh| {
        // Keep the displacements of the selected channels, in their order.
        let mut by_name: std::collections::HashMap<&str, Vec<movemap_core::glam::Vec3>> = all_names
            .iter()
            .map(String::as_str)
            .zip(std::mem::take(&mut mesh.deltas))
            .collect();
        mesh.deltas = maps
            .channels
            .iter()
            .map(|c| by_name.remove(c.name.as_str()).unwrap_or_default())
            .collect();
        mesh
    });
    let options = RigOptions {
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
    };
    let read_ms = started.elapsed().as_secs_f64() * 1e3;
    let rig_started = Instant::now();
    let triangles = target.triangles();
    let mut mouth_line_points = 0;
    let result = match &reference {
        None => rig_vertices(
            &maps,
            &target_frame,
            &warp.transform,
            target.positions(),
            &triangles,
            &options,
        ),
        Some(mesh) => {
            // The anchors and the mouth line of both faces.
            let (surface_warp, added) = fit_with_mouth_line(
                &warp.pairs,
                warp.kernel,
                warp.smoothing,
                &maps,
                &target_frame,
                target.positions(),
                &triangles,
            )?;
            mouth_line_points = added;
            rig_vertices_surface(
                &maps,
                &target_frame,
                &surface_warp,
                target.positions(),
                &triangles,
                &mesh.surface(SurfaceOptions::default()),
                &options,
            )
        }
    };
    let rig_ms = rig_started.elapsed().as_secs_f64() * 1e3;
    let [sampled, hidden, uncovered, on_line, matched] = result.source_counts();
    let n = target.vertex_count();
    // Replace whatever morph targets the input had.
    let mut parts = target.into_parts();
    parts.morph_targets.clear();
    target = Mesh::new(parts)?;
    for (channel, deltas) in maps.channels.iter().zip(result.deltas) {
        target.push_morph_target(MorphTarget {
            name: channel.name.clone(),
            position_deltas: deltas,
        })?;
    }
    match args.format {
        RigFormat::Glb => {
            if movemap_io::MeshFormat::from_path(&args.out)? != movemap_io::MeshFormat::Glb {
                bail!(
                    "{}: a rig is written as .glb (or use --format obj-dir)",
                    args.out.display()
                );
            }
            movemap_io::write_mesh(&args.out, &target, &movemap_io::WriteOptions::default())?;
        }
        RigFormat::ObjDir => write_obj_dir(&args.out, &target)?,
    }
    if let Some(photo) = &args.image {
        // The photo's frame, for `pose --frame` (written after the rig, so a
        // failed run leaves nothing).
        movemap_io::frame_json::write_frame_json(
            &super::sidecar_path(&args.out),
            &target_frame,
            json!({"photo": photo.display().to_string(), "generator": concat!("movemap ", env!("CARGO_PKG_VERSION"))}),
        )?;
    }
    let total_ms = started.elapsed().as_secs_f64() * 1e3;
    let share = |k: usize| 100.0 * k as f64 / n as f64;
    eprintln!(
        "wrote {} ({} channels on {} vertices, {}; matched on the reference surface {:.1} %, sampled {:.1} %, hidden {:.1} %, outside the map {:.1} %, on a line of the map {:.1} %; {} anchors{}; rig {:.0} ms, total {:.0} ms)",
        args.out.display(),
        maps.channels.len(),
        n,
        target.unit(),
        share(matched),
        share(sampled),
        share(hidden),
        share(uncovered),
        share(on_line),
        warp.names.len(),
        match (args.lookup, mouth_line_points) {
            (Lookup::Map, _) => String::new(),
            (Lookup::Surface, 0) => " (no mouth line found: anchors alone)".to_string(),
            (Lookup::Surface, k) => format!(" and {k} mouth-line points"),
        },
        rig_ms,
        total_ms
    );
    if let Some(path) = &args.report {
        let report = json!({
            "generator": concat!("movemap ", env!("CARGO_PKG_VERSION")),
            "target": target_name.display().to_string(),
            "vertices": n,
            "channels": maps.channels.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
            "sampled": sampled,
            "hidden": hidden,
            "outside_map": uncovered,
            "on_line": on_line,
            "matched_on_surface": matched,
            "lookup": format!("{:?}", args.lookup),
            "anchors_used": warp.names,
            "mouth_line_points": mouth_line_points,
            "max_anchor_residual_px": warp.residual_px,
            "hidden_fill": format!("{:?}", options.hidden),
            "time_ms": {"read": read_ms, "rig": rig_ms, "total": total_ms},
            "vertex_source": result.source.iter().map(|s| *s as u8).collect::<Vec<_>>(),
        });
        movemap_io::write_json_atomic(path, &report)?;
    }
    Ok(())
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
    for name in names {
        let Some(k) = maps.channels.iter().position(|c| &c.name == name) else {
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
            .zip(&target.position_deltas)
        {
            *p += *d;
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
