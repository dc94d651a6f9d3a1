//! `movemap convert IN OUT`.

use std::path::PathBuf;

use anyhow::Result;
use movemap_core::LengthUnit;
use movemap_io::{PlyEncoding, WriteOptions};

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
}

/// Runs `movemap convert`.
pub fn run(args: &Args) -> Result<()> {
    crate::outputs::check(&[&args.input], &[&args.output], &[])?;
    let mesh = movemap_io::read_mesh_with_unit(&args.input, args.unit)?;
    let options = WriteOptions {
        ply_encoding: if args.ascii {
            PlyEncoding::Ascii
        } else {
            PlyEncoding::BinaryLittleEndian
        },
    };
    movemap_io::write_mesh(&args.output, &mesh, &options)?;
    eprintln!(
        "wrote {} ({} vertices, {} faces, {} morph targets)",
        args.output.display(),
        mesh.vertex_count(),
        mesh.face_count(),
        mesh.morph_targets().len()
    );
    Ok(())
}
