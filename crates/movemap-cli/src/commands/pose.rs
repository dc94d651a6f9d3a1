//! `movemap pose`: a rig posed by channel intensities or an emotion preset.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use movemap_core::expressions::{
    add_channel_weight, emotion, emotion_weights, intensity_of_letter, EMOTIONS,
};
use movemap_core::glam::Vec3;
use movemap_core::render::{render_frontal, Texture};
use movemap_core::rig::{Rig, RigChannel, RELATIVE_EPSILON};
use movemap_core::{MapFrame, Mesh};

/// Arguments of `movemap pose`.
#[derive(clap::Args)]
pub struct Args {
    /// The rig (from `movemap rig`, or any GLB with morph targets).
    #[arg(long)]
    pub rig: PathBuf,
    /// Intensities per channel, 0..1 or FACS letters A–E: `AU12=0.8,AU6=C,jawOpen=0.3`.
    #[arg(long, value_delimiter = ',', conflicts_with = "emotion")]
    pub weights: Option<Vec<String>>,
    /// An emotion preset: happiness, sadness, surprise, fear, anger, disgust, contempt
    /// (VRM's happy, angry, sad, surprised, joy and sorrow name them too).
    #[arg(long)]
    pub emotion: Option<String>,
    /// Intensity of the emotion preset.
    #[arg(long, default_value_t = 1.0, value_parser = crate::values::intensity)]
    pub intensity: f32,
    /// Output: .obj, .ply, .glb (the posed mesh) or .png (a frontal render).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Size of the PNG.
    #[arg(long, default_value_t = 512, value_parser = crate::values::size_px)]
    pub size: u32,
    /// Render the PNG in this frame (a frame .json or maps .exr) instead of
    /// the one fitted to the neutral.
    #[arg(long)]
    pub frame: Option<PathBuf>,
    /// Texture for the PNG (where the rig has UVs).
    #[arg(long)]
    pub texture: Option<PathBuf>,
    /// A photo rig's photo (`rig --image`): the PNG is the photo with the
    /// posed face drawn over it, unlit, in the photo's frame (`--frame <rig>.json`).
    #[arg(long, conflicts_with = "texture")]
    pub photo: Option<PathBuf>,
}

/// A rig file as its neutral mesh (no morph targets) and its sparse channels.
pub fn load_rig(path: &Path) -> Result<(Mesh, Rig)> {
    let mesh = movemap_io::read_mesh(path)?;
    if mesh.morph_targets().is_empty() {
        bail!("{}: no morph targets (not a rig)", path.display());
    }
    let channels = mesh
        .morph_targets()
        .iter()
        .map(|t| RigChannel::from_deltas(t.name.clone(), &t.position_deltas, RELATIVE_EPSILON))
        .collect();
    let rig = Rig {
        vertex_count: mesh.vertex_count(),
        channels,
    };
    let mut parts = mesh.into_parts();
    parts.morph_targets.clear();
    Ok((Mesh::new(parts)?, rig))
}

/// Parses `NAME=VALUE` items into per-channel weights of `rig`.
pub fn parse_weights(rig: &Rig, items: &[String]) -> Result<Vec<f32>> {
    let names: Vec<String> = rig.channels.iter().map(|c| c.name.clone()).collect();
    let mut weights = vec![0.0; names.len()];
    for item in items {
        let Some((name, value)) = item.split_once('=') else {
            bail!("--weights: {item:?} is not NAME=VALUE");
        };
        let (name, value) = (name.trim(), value.trim());
        let mut letters = value.chars();
        let w = match (letters.next(), letters.next()) {
            (Some(c), None) if c.is_ascii_alphabetic() => intensity_of_letter(c)
                .with_context(|| format!("--weights: {item:?}: FACS letters are A to E"))?,
            _ => crate::values::intensity(value).map_err(|e| {
                anyhow::anyhow!(
                    "--weights: {item:?}: {e} (a weight, −10 to 10, or a FACS letter A–E)"
                )
            })?,
        };
        add_channel_weight(&names, name, w, &mut weights)
            .with_context(|| format!("--weights: {item:?}"))?;
    }
    Ok(weights)
}

/// Runs `movemap pose`.
pub fn run(args: &Args) -> Result<()> {
    let inputs: Vec<&std::path::Path> = std::iter::once(&args.rig)
        .chain(&args.frame)
        .chain(&args.texture)
        .chain(&args.photo)
        .map(|p| p.as_path())
        .collect();
    crate::outputs::check(&inputs, &[&args.out], &[])?;
    let (neutral, rig) = load_rig(&args.rig)?;
    let names: Vec<String> = rig.channels.iter().map(|c| c.name.clone()).collect();
    let weights = match (&args.weights, &args.emotion) {
        (Some(items), None) => parse_weights(&rig, items)?,
        (None, Some(name)) => {
            let Some(preset) = emotion(name) else {
                let known: Vec<&str> = EMOTIONS.iter().map(|e| e.name).collect();
                bail!("--emotion {name:?}: unknown (one of {})", known.join(", "));
            };
            emotion_weights(&names, preset, args.intensity)
                .with_context(|| format!("{}: emotion {}", args.rig.display(), preset.name))?
        }
        _ => bail!("give --weights or --emotion"),
    };
    let mut posed = Vec::new();
    rig.pose(neutral.positions(), &weights, &mut posed)?;
    let is_png = args
        .out
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if is_png {
        let (frame, head) = match &args.frame {
            Some(path) => movemap_io::frame_json::read_frame_in_head(path)?,
            None => (super::rig::default_frame(&neutral, args.size)?, None),
        };
        // A turned character's frame is over its head turned to face +z.
        let turned = head.map(|head| {
            let mut mesh = neutral.clone();
            for p in mesh.positions_mut() {
                *p = head.head_from_model_point(*p);
            }
            let posed: Vec<Vec3> = posed
                .iter()
                .map(|p| head.head_from_model_point(*p))
                .collect();
            (mesh, posed)
        });
        let (neutral, posed) = match &turned {
            Some((mesh, posed)) => (mesh, posed.as_slice()),
            None => (&neutral, posed.as_slice()),
        };
        let image = match &args.photo {
            Some(photo) => render_over_photo(neutral, posed, &frame, photo)?,
            None => render_posed(neutral, posed, &frame, args.texture.as_deref(), true)?,
        };
        super::save_rgb(&args.out, &image)?;
    } else {
        let mut mesh = neutral;
        mesh.positions_mut().copy_from_slice(&posed);
        movemap_io::write_mesh(&args.out, &mesh, &movemap_io::WriteOptions::default())?;
    }
    let active: Vec<String> = names
        .iter()
        .zip(&weights)
        .filter(|(_, w)| **w != 0.0)
        .map(|(n, w)| format!("{n}={w:.2}"))
        .collect();
    eprintln!("wrote {} ({})", args.out.display(), active.join(", "));
    Ok(())
}

/// A frontal render of `neutral` moved to `posed`, textured when given.
pub fn render_posed(
    neutral: &Mesh,
    posed: &[movemap_core::glam::Vec3],
    frame: &MapFrame,
    texture: Option<&Path>,
    shaded: bool,
) -> Result<movemap_core::render::RgbImage> {
    let texture_image = match texture {
        Some(path) => Some(
            image::open(path)
                .with_context(|| format!("cannot read texture {}", path.display()))?
                .to_rgb8(),
        ),
        None => None,
    };
    let pixels: Option<Vec<[u8; 3]>> = texture_image
        .as_ref()
        .map(|t| t.pixels().map(|p| p.0).collect());
    let texture = texture_image
        .as_ref()
        .zip(pixels.as_deref())
        .map(|(t, pixels)| Texture {
            size_px: [t.width(), t.height()],
            pixels,
            shaded,
        });
    let triangles = neutral.triangulate().corners;
    Ok(render_frontal(
        neutral,
        Some(posed),
        frame,
        &triangles,
        texture,
    ))
}

/// The photo with the posed photo mesh drawn over it (unlit, textured by the
/// photo), in `frame` (the photo's, from `rig --image`).
pub fn render_over_photo(
    neutral: &Mesh,
    posed: &[movemap_core::glam::Vec3],
    frame: &MapFrame,
    photo: &Path,
) -> Result<movemap_core::render::RgbImage> {
    let background = super::load_rgb(photo)?;
    if background.size_px != frame.size_px {
        bail!(
            "{}: {}×{} px, but the frame is {}×{} (give the rig's `<rig>.json` as --frame)",
            photo.display(),
            background.size_px[0],
            background.size_px[1],
            frame.size_px[0],
            frame.size_px[1]
        );
    }
    let drawn = render_posed(neutral, posed, frame, Some(photo), false)?;
    let triangles = neutral.triangles();
    let raster = movemap_core::maps::raster::rasterize(
        &movemap_core::maps::project(frame, posed),
        &triangles,
        frame.size_px,
    );
    let pixels = (0..background.pixels.len())
        .map(|p| {
            if raster.is_covered(p) {
                drawn.pixels[p]
            } else {
                background.pixels[p]
            }
        })
        .collect();
    Ok(movemap_core::render::RgbImage {
        size_px: frame.size_px,
        pixels,
    })
}
