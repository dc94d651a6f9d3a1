//! `movemap anchors …`: anchors from templates, and the placement rule's guides.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use movemap_core::align::anchors::AnchorSpace;
use movemap_core::align::guides::Guides;
use movemap_core::glam::DVec2;
use movemap_core::LengthUnit;

/// `movemap anchors` subcommands.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Anchors of a mesh from a template defined on its topology.
    FromTemplate(FromTemplateArgs),
    /// Place the 110 anchors by the paper's rule from a mesh's 68 landmarks
    /// (given by a template) and the silhouettes of its face and neck.
    Place(PlaceArgs),
    /// Find the face on a mesh's frontal render or on a photo (MediaPipe's
    /// detector and face mesh, in-process) and place the 110 anchors by the
    /// rule: no template, no clicks.
    Detect(DetectArgs),
    /// Draw the placement rule's guides of a group over a frontal image, and
    /// optionally snap the group's 12 contour anchors to the image's silhouette.
    Guides(GuidesArgs),
}

/// Arguments of `movemap anchors from-template`.
#[derive(clap::Args)]
pub struct FromTemplateArgs {
    /// The mesh.
    #[arg(long)]
    pub mesh: PathBuf,
    /// The template (vertex id or triangle + weights per anchor name).
    #[arg(long)]
    pub template: PathBuf,
    /// Output anchors (model space).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Unit of the mesh coordinates when the file does not record one.
    #[arg(long)]
    pub unit: Option<LengthUnit>,
}

/// Arguments of `movemap anchors place`.
#[derive(clap::Args)]
pub struct PlaceArgs {
    /// The mesh.
    #[arg(long)]
    pub mesh: PathBuf,
    /// Template giving the 68 iBUG landmarks `lm.00`…`lm.67` on the mesh's topology.
    #[arg(long)]
    pub landmarks: PathBuf,
    /// Groups whose silhouette is the face contour (default: the whole mesh).
    #[arg(long, value_delimiter = ',')]
    pub face_groups: Option<Vec<String>>,
    /// Groups whose silhouette is the neck (no neck anchors when not given).
    #[arg(long, value_delimiter = ',')]
    pub neck_groups: Option<Vec<String>>,
    /// Output anchors (model space).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Also draw the anchors over a frontal render of the mesh into this PNG.
    #[arg(long)]
    pub draw: Option<PathBuf>,
    /// Unit of the mesh coordinates when the file does not record one.
    #[arg(long)]
    pub unit: Option<LengthUnit>,
}

/// Arguments of `movemap anchors detect`.
#[derive(clap::Args)]
pub struct DetectArgs {
    /// The mesh (facing +z, y up): anchors in its model space.
    #[arg(long, required_unless_present = "image", conflicts_with = "image")]
    pub mesh: Option<PathBuf>,
    /// A frontal photo: anchors in its image space.
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// Output anchors.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Also draw the landmarks (blue) and anchors over the picture they were
    /// found on into this PNG.
    #[arg(long)]
    pub draw: Option<PathBuf>,
    /// Unit of the mesh coordinates when the file does not record one.
    #[arg(long)]
    pub unit: Option<LengthUnit>,
}

/// Arguments of `movemap anchors guides`.
#[derive(clap::Args)]
pub struct GuidesArgs {
    /// Frontal image (with its `.json` frame beside it, from `movemap render`).
    #[arg(long)]
    pub image: PathBuf,
    /// Anchors holding the group's four extremes `GROUP.00`…`GROUP.03`.
    #[arg(long)]
    pub anchors: PathBuf,
    /// The group (`face`, `eye_l`, `lips`, …).
    #[arg(long, default_value = "face")]
    pub group: String,
    /// Output image with the guides drawn.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Also place `GROUP.04`…`GROUP.15` where the guides leave the image's
    /// silhouette (non-black pixels), written to this anchors file.
    #[arg(long)]
    pub snap_to: Option<PathBuf>,
}

/// Writes model-space anchors and says so.
fn write_and_report(
    path: &std::path::Path,
    set: &movemap_core::align::anchors::AnchorSet,
) -> Result<()> {
    movemap_io::anchors_json::write_anchors(path, set)?;
    eprintln!(
        "wrote {} ({} anchors, model space, {})",
        path.display(),
        set.points.len(),
        set.unit
    );
    Ok(())
}

/// Runs `movemap anchors …`.
pub fn run(command: &Command) -> Result<()> {
    match command {
        Command::FromTemplate(args) => {
            crate::outputs::check(&[&args.mesh, &args.template], &[&args.out], &[])?
        }
        Command::Place(args) => {
            let outputs: Vec<&std::path::Path> = std::iter::once(&args.out)
                .chain(&args.draw)
                .map(|p| p.as_path())
                .collect();
            crate::outputs::expect_extension(&args.out, &["json"], "an anchor file (JSON)")?;
            if let Some(draw) = &args.draw {
                crate::outputs::expect_extension(draw, &["png", "bmp"], "the drawing (an image)")?;
            }
            crate::outputs::check(&[&args.mesh, &args.landmarks], &outputs, &[])?
        }
        Command::Detect(args) => {
            let outputs: Vec<&std::path::Path> = std::iter::once(&args.out)
                .chain(&args.draw)
                .map(|p| p.as_path())
                .collect();
            crate::outputs::expect_extension(&args.out, &["json"], "an anchor file (JSON)")?;
            if let Some(draw) = &args.draw {
                crate::outputs::expect_extension(draw, &["png", "bmp"], "the drawing (an image)")?;
            }
            let inputs: Vec<&std::path::Path> = args
                .mesh
                .iter()
                .chain(&args.image)
                .map(|p| p.as_path())
                .collect();
            crate::outputs::check(&inputs, &outputs, &[])?
        }
        Command::Guides(args) => {
            let inputs: Vec<&std::path::Path> = [&args.image, &args.anchors]
                .into_iter()
                .chain(&args.snap_to)
                .map(|p| p.as_path())
                .collect();
            crate::outputs::expect_extension(&args.out, &["png", "bmp"], "the guides (an image)")?;
            crate::outputs::check(&inputs, &[&args.out], &[])?
        }
    }
    match command {
        Command::FromTemplate(args) => {
            let mesh = movemap_io::read_mesh_with_unit(&args.mesh, args.unit)?;
            let template = std::fs::read(&args.template)
                .with_context(|| format!("cannot read {}", args.template.display()))?;
            let set =
                movemap_io::template_json::anchors_from_template(&mesh, &template, &args.template)?;
            write_and_report(&args.out, &set)
        }
        Command::Guides(args) => guides(args),
        Command::Place(args) => place(args),
        Command::Detect(args) => detect(args),
    }
}

fn draw_line(image: &mut movemap_core::render::RgbImage, a: DVec2, b: DVec2, colour: [u8; 3]) {
    let [w, h] = image.size_px;
    let steps = ((b - a).length().ceil() as usize).max(1) * 2;
    for k in 0..=steps {
        let p = a + (b - a) * (k as f64 / steps as f64);
        if p.x >= 0.0 && p.y >= 0.0 && p.x < w as f64 && p.y < h as f64 {
            image.pixels[(p.y as u32 * w + p.x as u32) as usize] = colour;
        }
    }
}

pub(crate) fn draw_dot(image: &mut movemap_core::render::RgbImage, p: DVec2, colour: [u8; 3]) {
    for dy in -2..=2 {
        for dx in -2..=2 {
            draw_line(
                image,
                p + DVec2::new(dx as f64, dy as f64),
                p + DVec2::new(dx as f64, dy as f64),
                colour,
            );
        }
    }
}

fn guides(args: &GuidesArgs) -> Result<()> {
    let mut image = super::load_rgb(&args.image)?;
    let frame = movemap_io::frame_json::read_frame(&super::sidecar_path(&args.image))?;
    let mut set = movemap_io::anchors_json::read_anchors(&args.anchors)?;
    let pixels = set.in_pixels(&frame)?;
    let extreme = |k: usize| -> Result<DVec2> {
        let name = format!("{}.{k:02}", args.group);
        pixels.get(&name).copied().with_context(|| {
            format!(
                "{}: no anchor {name} (the group's extremes are {group}.00…{group}.03)",
                args.anchors.display(),
                group = args.group
            )
        })
    };
    let extremes = [extreme(0)?, extreme(1)?, extreme(2)?, extreme(3)?];
    let Some(g) = Guides::new(extremes) else {
        bail!(
            "the extremes of {} do not make two crossing segments (P1–P3 and P2–P4)",
            args.group
        );
    };
    let reach = (image.size_px[0].max(image.size_px[1])) as f64 * 1.5;
    let silhouette = image.clone();
    let [w, h] = image.size_px;
    let inside = |p: DVec2| {
        p.x >= 0.0
            && p.y >= 0.0
            && p.x < w as f64
            && p.y < h as f64
            && silhouette.pixels[(p.y as u32 * w + p.x as u32) as usize] != [0, 0, 0]
    };
    let crossings = g.contour_crossings(inside, 1.0, reach, 0.05);
    draw_line(&mut image, extremes[0], extremes[2], [255, 200, 0]);
    draw_line(&mut image, extremes[1], extremes[3], [255, 200, 0]);
    for ray in g.rays {
        draw_line(
            &mut image,
            g.crossing,
            g.crossing + ray * reach,
            [0, 170, 255],
        );
    }
    for p in extremes {
        draw_dot(&mut image, p, [255, 60, 60]);
    }
    for p in crossings.iter().flatten() {
        draw_dot(&mut image, *p, [60, 255, 60]);
    }
    super::save_rgb(&args.out, &image)?;
    eprintln!("wrote {}", args.out.display());
    if let Some(path) = &args.snap_to {
        for (k, p) in crossings.iter().enumerate() {
            let Some(p) = p else {
                bail!(
                    "guide ray {} of {} never leaves the silhouette",
                    k,
                    args.group
                );
            };
            let name = format!("{}.{:02}", args.group, k + 4);
            let value = match set.space {
                AnchorSpace::Image { .. } => *p,
                AnchorSpace::Model => frame
                    .model_from_pixel_point(p.as_vec2())
                    .context("singular frame")?
                    .as_dvec2(),
            };
            set.points.insert(name, value);
        }
        movemap_io::anchors_json::write_anchors(path, &set)?;
        eprintln!("wrote {} ({} anchors)", path.display(), set.points.len());
    }
    Ok(())
}

fn place(args: &PlaceArgs) -> Result<()> {
    let mesh = movemap_io::read_mesh_with_unit(&args.mesh, args.unit)?;
    let template = std::fs::read(&args.landmarks)
        .with_context(|| format!("cannot read {}", args.landmarks.display()))?;
    let set = movemap_io::template_json::place_anchors_from_template(
        &mesh,
        &args.mesh,
        &template,
        &args.landmarks,
        args.face_groups.as_deref(),
        args.neck_groups.as_deref(),
    )?;
    write_and_report(&args.out, &set)?;
    if let Some(path) = &args.draw {
        let bounds = mesh.bounding_box().context("the mesh has no vertices")?;
        let frame = movemap_core::MapFrame::fit_frontal(
            bounds.min.truncate(),
            bounds.max.truncate(),
            768,
            0.03,
            mesh.unit(),
        );
        let mut image = movemap_core::render::render_frontal(
            &mesh,
            None,
            &frame,
            &mesh.triangulate().corners,
            None,
        );
        for (name, p) in &set.points {
            let q = frame.pixel_from_model_point(p.as_vec2()).as_dvec2();
            let colour = if name.ends_with(".00")
                || name.ends_with(".01")
                || name.ends_with(".02")
                || name.ends_with(".03")
            {
                [255, 60, 60]
            } else {
                [40, 220, 40]
            };
            draw_dot(&mut image, q, colour);
        }
        super::save_rgb(path, &image)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

fn detect(args: &DetectArgs) -> Result<()> {
    let detected = match (&args.mesh, &args.image) {
        (Some(path), _) => {
            let mesh = movemap_io::read_mesh_with_unit(path, args.unit)?;
            super::detect::on_mesh(&mesh, path, args.draw.as_deref())?
        }
        (None, Some(path)) => super::detect::on_photo(&super::load_rgb(path)?, path)?,
        (None, None) => bail!("give --mesh MESH or --image PHOTO"),
    };
    detected.report();
    if let Some(path) = &args.draw {
        super::save_rgb(path, &detected.drawing())?;
        eprintln!("wrote {}", path.display());
    }
    detected.write(&args.out)?;
    eprintln!(
        "wrote {} ({} anchors, {}, {})",
        args.out.display(),
        detected.set.points.len(),
        if detected.head.is_some() {
            "the head's frame"
        } else {
            "model space"
        },
        detected.set.unit
    );
    Ok(())
}
