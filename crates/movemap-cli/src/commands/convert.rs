//! `movemap convert IN OUT`.

use std::path::PathBuf;

use anyhow::{bail, Result};
use movemap_core::LengthUnit;
use movemap_io::{MeshFormat, PlyEncoding, WriteOptions};

/// Arguments of `movemap convert`.
#[derive(clap::Args)]
pub struct Args {
    /// Input mesh (.obj, .ply, .gltf, .glb).
    pub input: PathBuf,
    /// Output mesh; the format follows the extension.
    pub output: PathBuf,
    /// Unit of the input coordinates when the file does not record one.
    #[arg(long)]
    pub unit: Option<LengthUnit>,
    /// Write PLY as text instead of binary.
    #[arg(long)]
    pub ascii: bool,
    /// glTF/GLB: give every morph target NORMAL deltas too.
    #[arg(long)]
    pub normal_targets: bool,
}

/// Runs `movemap convert`.
pub fn run(args: &Args) -> Result<()> {
    crate::outputs::check(&[&args.input], &[&args.output], &[])?;
    let mesh = movemap_io::read_mesh_with_unit(&args.input, args.unit)?;
    if mesh.vertex_count() == 0 || mesh.face_count() == 0 {
        bail!(
            "{}: no faces read: not a mesh of its format, or an empty one",
            args.input.display()
        );
    }
    let options = WriteOptions {
        ply_encoding: if args.ascii {
            PlyEncoding::Ascii
        } else {
            PlyEncoding::BinaryLittleEndian
        },
        glb: movemap_io::gltf::GlbOptions {
            normal_targets: args.normal_targets,
        },
    };
    movemap_io::write_mesh(&args.output, &mesh, &options)?;
    // What the output's format cannot hold is said, not dropped in silence.
    let format = movemap_io::MeshFormat::from_path(&args.output)?;
    let kept_targets = matches!(format, MeshFormat::Gltf | MeshFormat::Glb);
    let mut dropped = Vec::new();
    if !kept_targets && !mesh.morph_targets().is_empty() {
        dropped.push(format!(
            "{} morph targets (OBJ and PLY hold one shape; write .glb to keep them, or `rig --format obj-dir` for one OBJ per channel)",
            mesh.morph_targets().len()
        ));
    }
    if format == MeshFormat::Ply {
        for (what, labels) in [("groups", mesh.groups()), ("materials", mesh.materials())] {
            if !labels.is_empty() {
                dropped.push(format!(
                    "{} {what} (PLY has none; write .obj or .glb to keep them)",
                    labels.names.len()
                ));
            }
        }
    }
    // glTF is written in metres: said where that changed the numbers.
    let unit = match (kept_targets, mesh.unit()) {
        (true, u @ (LengthUnit::Millimetre | LengthUnit::Centimetre | LengthUnit::Decimetre)) => {
            format!("{u}, written in metres")
        }
        (_, u) => u.to_string(),
    };
    eprintln!(
        "wrote {} ({} vertices, {} faces, {} morph targets, {unit})",
        args.output.display(),
        mesh.vertex_count(),
        mesh.face_count(),
        if kept_targets {
            mesh.morph_targets().len()
        } else {
            0
        }
    );
    for what in dropped {
        eprintln!("warning: {}: dropped {what}", args.output.display());
    }
    Ok(())
}
