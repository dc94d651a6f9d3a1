//! `movemap info FILE`.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Result};
use movemap_core::{FaceLabels, LengthUnit, Mesh};
use serde_json::json;

/// Arguments of `movemap info`.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh file (.obj, .ply, .gltf, .glb).
    pub file: PathBuf,
    /// Unit of the coordinates when the file does not record one (mm, cm, dm, m).
    #[arg(long)]
    pub unit: Option<LengthUnit>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

fn labels_json(labels: &FaceLabels) -> serde_json::Value {
    let counts = labels.face_counts();
    labels
        .names
        .iter()
        .zip(counts)
        .map(|(name, faces)| json!({"name": name, "faces": faces}))
        .collect()
}

/// A JSON summary of a mesh.
pub fn summary(mesh: &Mesh) -> serde_json::Value {
    let (triangles, quads, ngons) = mesh.face_size_histogram();
    // f32 values printed as their shortest decimal, not as widened f64 noise.
    let short = |v: movemap_core::glam::Vec3| -> Vec<f64> {
        v.to_array()
            .iter()
            .map(|c| c.to_string().parse().unwrap_or(f64::NAN))
            .collect()
    };
    let bbox = mesh
        .bounding_box()
        .map(|b| json!({"min": short(b.min), "max": short(b.max), "size": short(b.size())}));
    json!({
        "vertices": mesh.vertex_count(),
        "faces": mesh.face_count(),
        "triangles": triangles,
        "quads": quads,
        "ngons": ngons,
        "corners": mesh.corner_count(),
        "uvs": mesh.uvs().map(|a| a.values.len()),
        "normals": mesh.normals().map(|a| a.values.len()),
        "groups": labels_json(mesh.groups()),
        "materials": labels_json(mesh.materials()),
        "bounding_box": bbox,
        "unit": mesh.unit().symbol(),
        "morph_targets": mesh.morph_targets().iter().map(|t| t.name.clone()).collect::<Vec<_>>(),
    })
}

/// Runs `movemap info`.
pub fn run(args: &Args) -> Result<()> {
    let mesh = movemap_io::read_mesh_with_unit(&args.file, args.unit)?;
    if mesh.vertex_count() == 0 {
        bail!(
            "{}: no vertices read: not a mesh of its format, or an empty one",
            args.file.display()
        );
    }
    if args.json {
        let mut value = summary(&mesh);
        value["file"] = json!(args.file.display().to_string());
        return super::print_stdout(&(serde_json::to_string_pretty(&value)? + "\n"));
    }
    let mut text = String::new();
    macro_rules! line {
        ($($arg:tt)*) => {{
            let _ = writeln!(text, $($arg)*);
        }};
    }
    let (triangles, quads, ngons) = mesh.face_size_histogram();
    line!("file:        {}", args.file.display());
    line!("vertices:    {}", mesh.vertex_count());
    line!(
        "faces:       {} ({triangles} triangles, {quads} quads, {ngons} n-gons)",
        mesh.face_count()
    );
    line!(
        "uvs:         {}",
        mesh.uvs()
            .map_or("none".to_string(), |a| format!("{} values", a.values.len()))
    );
    line!(
        "normals:     {}",
        mesh.normals()
            .map_or("none".to_string(), |a| format!("{} values", a.values.len()))
    );
    for (what, labels) in [("groups", mesh.groups()), ("materials", mesh.materials())] {
        if labels.is_empty() {
            line!("{what:<12} none");
            continue;
        }
        line!("{what:<12} {}", labels.names.len());
        for (name, faces) in labels.names.iter().zip(labels.face_counts()) {
            line!("  {name:<24} {faces} faces");
        }
    }
    let unit = mesh.unit();
    match mesh.bounding_box() {
        Some(b) => {
            let f = |v: movemap_core::glam::Vec3| format!("({:.4}, {:.4}, {:.4})", v.x, v.y, v.z);
            line!("bounding box: min {} max {}", f(b.min), f(b.max));
            line!("size:        {} {unit}", f(b.size()));
        }
        None => line!("bounding box: empty"),
    }
    line!("unit:        {unit}");
    let targets = mesh.morph_targets();
    line!("morph targets: {}", targets.len());
    for target in targets {
        line!(
            "  {:<24} moves {} vertices",
            target.name,
            target.moved_vertices().len()
        );
    }
    super::print_stdout(&text)
}
