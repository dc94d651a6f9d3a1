//! `movemap build-maps`: geometry movement maps of a reference subject.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use movemap_core::glam::Vec3;
use movemap_core::maps::build::{build_reference_maps, BuildOptions, ChannelSelection};
use movemap_core::maps::eval::{mean_relative_rms, reproduction_errors, EvalOptions};
use movemap_core::maps::normalise::Normalisation;
use movemap_core::maps::{apply_scan_depth, ScanDepth};
use movemap_core::{LengthUnit, Mesh};
use movemap_io::reference_sidecar::ReferenceSidecar;
use serde_json::{json, Value};

/// Which channels to write.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Channels {
    /// The shapes as given.
    Shapes,
    /// FACS Action Units composed from the shapes (ICT/ARKit table).
    Au,
    /// Shapes, then Action Units.
    Both,
}

/// How shapes are registered to the neutral.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum NormaliseMode {
    /// Already registered.
    None,
    /// Similarity on the three feature points (left temple, right temple, nose tip).
    Features,
    /// Least-squares rigid fit over the rigid vertices.
    Rigid,
}

/// Arguments of `movemap build-maps`.
#[derive(clap::Args)]
pub struct Args {
    /// One glTF/GLB whose morph targets are the expressions (default: the
    /// bundled reference), or, with --neutral, expression meshes and folders
    /// of them (channel name = file stem).
    pub inputs: Vec<PathBuf>,
    /// The neutral mesh, when the expressions are separate files.
    #[arg(long)]
    pub neutral: Option<PathBuf>,
    /// Output OpenEXR file.
    #[arg(long, short, default_value = "maps.exr")]
    pub out: PathBuf,
    /// Map width and height in pixels.
    #[arg(long, default_value_t = 512, value_parser = crate::values::size_px)]
    pub size: u32,
    /// Free border on each side, as a fraction of the size.
    #[arg(long, default_value_t = 0.05, value_parser = crate::values::margin)]
    pub margin: f64,
    /// Channels to write.
    #[arg(long, value_enum, default_value = "both")]
    pub channels: Channels,
    /// Normalisation (default: features if --features, rigid if
    /// --rigid-vertices, else what the reference's sidecar JSON says, else none).
    #[arg(long, value_enum)]
    pub normalise: Option<NormaliseMode>,
    /// Feature points as vertex ids: left temple, right temple, nose tip.
    #[arg(long, value_delimiter = ',', num_args = 3)]
    pub features: Option<Vec<u32>>,
    /// JSON file with rigid vertex ids (a list, or an object with `rigid_vertices`).
    #[arg(long)]
    pub rigid_vertices: Option<PathBuf>,
    /// Rasterise only these groups of the neutral (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub groups: Option<Vec<String>>,
    /// Measured neutral surface (any topology, registered to the neutral) for the depth component.
    #[arg(long)]
    pub neutral_scan: Option<PathBuf>,
    /// Measured expression surface for a channel: NAME=FILE (repeatable).
    #[arg(long = "scan", value_name = "NAME=FILE")]
    pub scans: Vec<String>,
    /// Folder of preview images (grayscale PNG and BMP per channel, contact sheet).
    #[arg(long)]
    pub preview: Option<PathBuf>,
    /// Unit of the input coordinates when the files do not record one.
    #[arg(long)]
    pub unit: Option<LengthUnit>,
    /// Print how well the maps reproduce each vertex's displacement.
    #[arg(long)]
    pub report: bool,
    /// How the displacements are stored: `half` (16-bit floats, within
    /// 2⁻¹¹ of each value, half the file) or `float` (32-bit, exact).
    #[arg(long, value_enum, default_value = "half")]
    pub precision: crate::values::MapsPrecision,
}

/// The shapes to build maps from, and what the reference's sidecar says.
struct Inputs {
    neutral: Mesh,
    shapes: Vec<(String, Vec<Vec3>)>,
    sidecar: Option<ReferenceSidecar>,
    files: Vec<String>,
}

fn mesh_files(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(input)
                .with_context(|| format!("cannot list {}", input.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| movemap_io::MeshFormat::from_path(p).is_ok())
                .collect();
            found.sort();
            if found.is_empty() {
                bail!(
                    "{}: no mesh files (.obj, .ply, .gltf, .glb) in this folder",
                    input.display()
                );
            }
            files.extend(found);
        } else {
            files.push(input.clone());
        }
    }
    Ok(files)
}

fn load_inputs(args: &Args) -> Result<Inputs> {
    if let Some(neutral_path) = &args.neutral {
        let neutral = movemap_io::read_mesh_with_unit(neutral_path, args.unit)?;
        let files: Vec<PathBuf> = mesh_files(&args.inputs)?
            .into_iter()
            .filter(|p| p.canonicalize().ok() != neutral_path.canonicalize().ok())
            .collect();
        if files.is_empty() {
            bail!("no expression meshes given beside --neutral");
        }
        let shapes: Vec<(String, Vec<Vec3>)> =
            movemap_io::read_shapes(&neutral, neutral_path, &files)?
                .into_iter()
                .map(|(name, mesh)| (name, mesh.positions().to_vec()))
                .collect();
        return Ok(Inputs {
            sidecar: None,
            files: std::iter::once(neutral_path)
                .chain(&files)
                .map(|p| p.display().to_string())
                .collect(),
            neutral,
            shapes,
        });
    }
    let path = match args.inputs.as_slice() {
        [] => movemap_io::bundled::assets_dir()
            .context(movemap_io::bundled::NOT_FOUND)?
            .join("ict/reference.glb"),
        [one] => one.clone(),
        _ => bail!("several inputs need --neutral; or give one glTF/GLB with morph targets"),
    };
    let neutral = movemap_io::read_mesh_with_unit(&path, args.unit)?;
    if neutral.morph_targets().is_empty() {
        bail!(
            "{}: no morph targets; give expression meshes with --neutral {} EXPRESSION…",
            path.display(),
            path.display()
        );
    }
    let shapes = neutral.morph_target_shapes();
    let sidecar = ReferenceSidecar::beside(&path);
    Ok(Inputs {
        neutral,
        shapes,
        sidecar,
        files: vec![path.display().to_string()],
    })
}

fn read_ids(path: &Path) -> Result<Vec<u32>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let value: Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let list = if value.is_array() {
        value
    } else {
        value["rigid_vertices"].clone()
    };
    serde_json::from_value(list).with_context(|| {
        format!(
            "{}: expected a list of vertex ids or {{\"rigid_vertices\": [...]}}",
            path.display()
        )
    })
}

fn choose_normalisation(args: &Args, sidecar: Option<&ReferenceSidecar>) -> Result<Normalisation> {
    let features = match (&args.features, sidecar) {
        (Some(ids), _) => Some([ids[0], ids[1], ids[2]]),
        (None, Some(s)) => s.features,
        _ => None,
    };
    let rigid = match (&args.rigid_vertices, sidecar) {
        (Some(path), _) => Some(read_ids(path)?),
        (None, Some(s)) => s.rigid_vertices.clone(),
        _ => None,
    };
    let mode = args.normalise.unwrap_or(if args.features.is_some() {
        NormaliseMode::Features
    } else if args.rigid_vertices.is_some() {
        NormaliseMode::Rigid
    } else {
        match sidecar.and_then(|s| s.normalisation.as_deref()) {
            Some("rigid") => NormaliseMode::Rigid,
            Some("features") => NormaliseMode::Features,
            _ => NormaliseMode::None,
        }
    });
    Ok(match mode {
        NormaliseMode::None => Normalisation::None,
        NormaliseMode::Features => {
            Normalisation::Features(features.context(
                "--normalise features needs --features LEFT_TEMPLE,RIGHT_TEMPLE,NOSE_TIP",
            )?)
        }
        NormaliseMode::Rigid => {
            Normalisation::Rigid(rigid.context("--normalise rigid needs --rigid-vertices FILE")?)
        }
    })
}

fn progress(message: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_message(message.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    bar
}

/// Runs `movemap build-maps`.
pub fn run(args: &Args) -> Result<()> {
    let scan_files: Vec<PathBuf> = args
        .scans
        .iter()
        .filter_map(|s| s.split_once('=').map(|(_, f)| PathBuf::from(f)))
        .collect();
    let inputs: Vec<&Path> = args
        .inputs
        .iter()
        .chain(&args.neutral)
        .chain(&args.rigid_vertices)
        .chain(&args.neutral_scan)
        .chain(&scan_files)
        .map(PathBuf::as_path)
        .collect();
    crate::outputs::expect_extension(&args.out, &["exr"], "the maps file (OpenEXR)")?;
    crate::outputs::check(
        &inputs,
        &[&args.out],
        &args
            .preview
            .iter()
            .map(PathBuf::as_path)
            .collect::<Vec<_>>(),
    )?;
    let started = Instant::now();
    let bar = progress("reading shapes");
    let inputs = load_inputs(args)?;
    let read_s = started.elapsed().as_secs_f64();
    // Per pixel: the raster (front triangle, weights, depth) and, per
    // channel, the displacements and their copy for the EXR encoder.
    let channels = inputs.shapes.len() as u64 + 29;
    crate::values::check_memory(
        &format!("--size {}: {channels} maps", args.size),
        args.size,
        |s| u64::from(s).pow(2) * (24 + channels * 24),
    )?;
    bar.set_message("normalising and rasterising");
    let normalisation = choose_normalisation(args, inputs.sidecar.as_ref())?;
    // Groups: as given, else the reference's sidecar `map_groups` (the
    // bundled ICT reference maps its skin: eyeballs seen through the eye
    // openings would lend their movement to the eyelid margins of targets).
    let groups: Option<Vec<String>> = args
        .groups
        .clone()
        .or_else(|| inputs.sidecar.as_ref()?.map_groups.clone());
    let options = BuildOptions {
        size_px: args.size,
        margin: args.margin,
        normalisation: normalisation.clone(),
        channels: match args.channels {
            Channels::Shapes => ChannelSelection::Shapes,
            Channels::Au => ChannelSelection::ActionUnits,
            Channels::Both => ChannelSelection::Both,
        },
        groups: groups.clone(),
        frame: None,
    };
    let build_started = Instant::now();
    let mut built = build_reference_maps(&inputs.neutral, &inputs.shapes, &options)?;
    let build_s = build_started.elapsed().as_secs_f64();

    // Depth from measured surfaces (paper §2.3 step 5).
    let mut scan_notes = serde_json::Map::new();
    if !args.scans.is_empty() && args.neutral_scan.is_none() {
        bail!("--scan needs --neutral-scan (the depth of the neutral surface)");
    }
    if let Some(neutral_scan) = &args.neutral_scan {
        bar.set_message("sampling scan depth");
        let frame = built.maps.frame;
        let scan_depth = |path: &Path| -> Result<ScanDepth> {
            let mesh = movemap_io::read_mesh(path)?;
            Ok(ScanDepth::new(&frame, mesh.positions(), &mesh.triangles()))
        };
        let neutral_depth = scan_depth(neutral_scan)?;
        for spec in &args.scans {
            let Some((name, file)) = spec.split_once('=') else {
                bail!("--scan {spec:?}: expected NAME=FILE");
            };
            let Some(index) = built.maps.channels.iter().position(|c| c.name == name) else {
                bail!("--scan {spec:?}: there is no channel {name:?}");
            };
            let shape_depth = scan_depth(Path::new(file))?;
            let replaced = apply_scan_depth(
                &frame,
                &built.maps.covered,
                &mut built.maps.channels[index].displacement,
                &neutral_depth,
                &shape_depth,
            );
            scan_notes.insert(name.to_string(), json!({"file": file, "pixels": replaced}));
        }
    }

    let max_residual = built.residuals.iter().map(|(_, r)| *r).fold(0.0, f64::max);
    // The reference's anchors as `anchors detect` finds them: what a rig
    // whose target anchors are found pairs them with (like with like).
    let found_anchors =
        match super::detect::on_mesh(&inputs.neutral, Path::new("the reference"), None) {
            Ok(found) => serde_json::from_str::<serde_json::Value>(
                &movemap_io::anchors_json::anchors_to_json(&found.set),
            )
            .ok(),
            Err(e) => {
                eprintln!(
                "warning: {e:#}: `rig` will need --reference-anchors for targets without anchors"
            );
                None
            }
        };
    let source = json!({
        "generator": concat!("movemap ", env!("CARGO_PKG_VERSION")),
        "inputs": inputs.files,
        "normalisation": match &normalisation {
            Normalisation::None => json!({"mode": "none"}),
            Normalisation::Features(ids) => json!({"mode": "features", "vertices": ids}),
            Normalisation::Rigid(ids) => json!({"mode": "rigid", "vertex_count": ids.len()}),
        },
        "residuals": built.residuals.iter().map(|(n, r)| (n.clone(), json!(r))).collect::<serde_json::Map<_, _>>(),
        "groups": groups,
        "scans": scan_notes,
        "missing_action_units": built.missing_action_units,
        "found_anchors": found_anchors,
    });
    bar.set_message(format!("writing {}", args.out.display()));
    let write_started = Instant::now();
    // The lines where the maps jump, found once here for every rig of them
    // (with the rig's guard), on the maps before they are stored in half
    // precision.
    movemap_core::rig::keep_line_pixels(&mut built.maps, &movemap_core::rig::RigOptions::default());
    // The reference's own mesh goes with the maps, for `rig --lookup surface`.
    let reference = built
        .take_reference_mesh(inputs.neutral.positions())
        .context("the reference mesh stored with the maps")?;
    movemap_io::maps_exr::write_maps_exr_with(
        &args.out,
        &built.maps,
        Some(&reference),
        source,
        args.precision.into(),
    )?;
    let write_s = write_started.elapsed().as_secs_f64();
    let mut previews = Vec::new();
    if let Some(dir) = &args.preview {
        bar.set_message(format!("writing previews to {}", dir.display()));
        previews = movemap_io::preview::write_previews(&built.maps, dir)?;
    }
    bar.finish_and_clear();

    let maps = &built.maps;
    let coverage = maps.covered.iter().filter(|&&c| c).count() as f64 / maps.covered.len() as f64;
    eprintln!(
        "wrote {} ({} channels, {}×{} px, {:.1}% covered, {:.3} px per {}; normalisation residual ≤ {:.2e} {})",
        args.out.display(),
        maps.channels.len(),
        maps.frame.size_px[0],
        maps.frame.size_px[1],
        coverage * 100.0,
        maps.frame.px_per_unit(),
        maps.frame.unit,
        max_residual,
        maps.frame.unit,
    );
    if !built.missing_action_units.is_empty() {
        eprintln!(
            "  AU channels not built (their shapes are missing): {}",
            built.missing_action_units.join(", ")
        );
    }
    if let Some(dir) = &args.preview {
        eprintln!(
            "  previews: {} files in {} (contact_sheet.png)",
            previews.len(),
            dir.display()
        );
    }
    eprintln!(
        "  time: read {:.0} ms, build {:.0} ms, write {:.0} ms, total {:.0} ms",
        read_s * 1e3,
        build_s * 1e3,
        write_s * 1e3,
        started.elapsed().as_secs_f64() * 1e3
    );
    if args.report {
        let deltas: Vec<&[Vec3]> = built.vertex_deltas.iter().map(Vec::as_slice).collect();
        let errors = reproduction_errors(
            maps,
            inputs.neutral.positions(),
            &built.triangles,
            &deltas,
            EvalOptions::default(),
        );
        let mut text = String::from(
            "channel                     visible-away  visible-near  visible       all   (relative RMS, %)\n",
        );
        let pct = |e: movemap_core::maps::eval::SetError| {
            e.relative_rms
                .map_or("-".to_string(), |r| format!("{:.2}", r * 100.0))
        };
        for e in &errors {
            text.push_str(&format!(
                "{:<28}{:>12}{:>14}{:>10}{:>10}\n",
                e.name,
                pct(e.visible_away),
                pct(e.visible_near),
                pct(e.visible),
                pct(e.all)
            ));
        }
        text.push_str(&format!(
            "{:<28}{:>12.2}{:>14.2}{:>10.2}{:>10.2}\n",
            "mean",
            mean_relative_rms(&errors, |e| e.visible_away) * 100.0,
            mean_relative_rms(&errors, |e| e.visible_near) * 100.0,
            mean_relative_rms(&errors, |e| e.visible) * 100.0,
            mean_relative_rms(&errors, |e| e.all) * 100.0
        ));
        super::print_stdout(&text)?;
    }
    Ok(())
}
