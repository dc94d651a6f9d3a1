//! `movemap render`: a frontal image of any mesh, with its frame beside it.

use std::path::PathBuf;

use anyhow::{Context, Result};
use movemap_core::maps::build::triangles_of_groups;
use movemap_core::render::{render_frontal, Texture};
use movemap_core::{LengthUnit, MapFrame};
use serde_json::json;

/// Arguments of `movemap render`.
#[derive(clap::Args)]
pub struct Args {
    /// The mesh (.obj, .ply, .gltf, .glb).
    #[arg(long)]
    pub mesh: PathBuf,
    /// Output PNG; the frame goes to `<out>.json`.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Image width and height in pixels.
    #[arg(long, default_value_t = 512, value_parser = crate::values::size_px)]
    pub size: u32,
    /// Free border on each side, as a fraction of the size.
    #[arg(long, default_value_t = 0.05, value_parser = crate::values::margin)]
    pub margin: f64,
    /// Render in this frame instead of fitting one: a maps .exr or a frame .json.
    #[arg(long)]
    pub frame: Option<PathBuf>,
    /// Texture image (used where the mesh has UVs).
    #[arg(long)]
    pub texture: Option<PathBuf>,
    /// Render only these groups (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub groups: Option<Vec<String>>,
    /// Unit of the mesh coordinates when the file does not record one.
    #[arg(long)]
    pub unit: Option<LengthUnit>,
}

/// Runs `movemap render`.
pub fn run(args: &Args) -> Result<()> {
    let inputs: Vec<&std::path::Path> = std::iter::once(&args.mesh)
        .chain(&args.frame)
        .chain(&args.texture)
        .map(|p| p.as_path())
        .collect();
    crate::outputs::expect_extension(&args.out, &["png", "bmp"], "the frontal image")?;
    crate::outputs::check(&inputs, &[&args.out, &super::sidecar_path(&args.out)], &[])?;
    let mesh = movemap_io::read_mesh_with_unit(&args.mesh, args.unit)?;
    if !(16..=8192).contains(&args.size) {
        anyhow::bail!("--size {} is out of range (16 to 8192)", args.size);
    }
    let triangulation = mesh.triangulate();
    let vertex_triangles = triangles_of_groups(&mesh, args.groups.as_deref())?;
    let keep: Vec<[u32; 3]> = match &args.groups {
        None => triangulation.corners.clone(),
        Some(_) => {
            let wanted: std::collections::HashSet<[u32; 3]> =
                vertex_triangles.iter().copied().collect();
            let corners = mesh.corner_positions();
            triangulation
                .corners
                .iter()
                .filter(|t| wanted.contains(&t.map(|c| corners[c as usize])))
                .copied()
                .collect()
        }
    };
    if keep.is_empty() {
        anyhow::bail!("{}: no faces to render", args.mesh.display());
    }
    let frame = match &args.frame {
        Some(path) => movemap_io::frame_json::read_frame(path)?,
        None => MapFrame::fit_to_triangles(
            mesh.positions(),
            &vertex_triangles,
            args.size,
            args.margin,
            mesh.unit(),
        )
        .context("no faces to render")?,
    };
    let texture_image = match &args.texture {
        Some(path) => Some(
            image::open(path)
                .with_context(|| format!("cannot read texture {}", path.display()))?
                .to_rgb8(),
        ),
        None => None,
    };
    let texture_pixels: Option<Vec<[u8; 3]>> = texture_image
        .as_ref()
        .map(|t| t.pixels().map(|p| p.0).collect());
    let texture = texture_image
        .as_ref()
        .zip(texture_pixels.as_deref())
        .map(|(t, pixels)| Texture {
            size_px: [t.width(), t.height()],
            pixels,
            shaded: true,
        });
    let image = render_frontal(&mesh, None, &frame, &keep, texture);
    super::save_rgb(&args.out, &image)?;
    let sidecar = super::sidecar_path(&args.out);
    movemap_io::frame_json::write_frame_json(
        &sidecar,
        &frame,
        json!({"mesh": args.mesh.display().to_string(), "generator": concat!("movemap ", env!("CARGO_PKG_VERSION"))}),
    )?;
    eprintln!(
        "wrote {} ({}×{} px, {:.3} px per {}) and {}",
        args.out.display(),
        frame.size_px[0],
        frame.size_px[1],
        frame.px_per_unit(),
        frame.unit,
        sidecar.display()
    );
    Ok(())
}
