//! `movemap align`: warp movement maps onto a target's frontal frame by the
//! RBF transform of the anchors (paper §3), with the 50:50 blend check.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use movemap_core::align::anchors::shared_pairs;
use movemap_core::align::rbf::{Kernel, RbfTransform};
use movemap_core::align::warp::{blend_half, warp_field, warp_image_rgb, warp_maps, VectorMode};
use movemap_core::render::RgbImage;
use serde_json::json;

/// Radial function of the transform.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum KernelName {
    /// Thin-plate spline r² log r.
    ThinPlate,
    /// r.
    Linear,
    /// exp(−(r/σ)²), σ = --kernel-width pixels.
    Gaussian,
    /// √(r² + c²), c = --kernel-width pixels.
    Multiquadric,
    /// 1/√(r² + c²), c = --kernel-width pixels.
    InverseMultiquadric,
}

/// How vectors are carried into the target.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Vectors {
    /// Local Jacobian for x, y, its scale for z (also converts units).
    Jacobian,
    /// The faces' scale (their size ratio by the feature anchors) on all
    /// axes, drawn toward life size where both units are known.
    Similarity,
    /// The change of units alone: movements keep their physical length
    /// (life-size models with known units).
    Units,
    /// Unchanged.
    None,
}

impl Vectors {
    /// The core's mode.
    pub fn mode(self) -> VectorMode {
        match self {
            Vectors::Jacobian => VectorMode::Jacobian,
            Vectors::Similarity => VectorMode::Similarity,
            Vectors::Units => VectorMode::Units,
            Vectors::None => VectorMode::None,
        }
    }
}

/// How the anchor warp is fitted (shared by `align` and `rig`).
#[derive(clap::Args)]
pub struct WarpArgs {
    /// Radial function of the anchor warp (linear r by default: closer than
    /// the thin-plate spline on the evaluation people, see
    /// docs/rig-accuracy-people.md).
    #[arg(long, value_enum, default_value = "linear")]
    pub kernel: KernelName,
    /// σ or c of the Gaussian and multiquadric kernels, in target pixels.
    #[arg(long, default_value_t = 64.0, value_parser = crate::values::positive)]
    pub kernel_width: f64,
    /// Smoothing λ ≥ 0 (0 interpolates the anchors exactly).
    #[arg(long, default_value_t = 0.0, value_parser = crate::values::non_negative)]
    pub smoothing: f64,
}

/// The backward anchor warp, target pixels → reference pixels, fitted on the
/// anchor names two files share.
pub struct AnchorWarp {
    /// The shared names, in the order fitted.
    pub names: Vec<String>,
    /// The radial function used.
    pub kernel: Kernel,
    /// W: target pixel → reference pixel.
    pub transform: RbfTransform,
    /// Largest distance between W(target anchor) and its reference anchor, px.
    pub residual_px: f64,
    /// The faces' size ratio by their feature anchors, reference pixels per
    /// target pixel (`AnchorPairs::face_scale_px`).
    pub face_scale_px: Option<f64>,
}

/// The anchor pairs two files share and how to fit them (`rig` fits them
/// itself, with the mouth line where its lookup wants it).
pub struct AnchorFit {
    /// The anchor pairs, reference and target pixels.
    pub pairs: movemap_core::align::anchors::AnchorPairs,
    /// The radial function.
    pub kernel: Kernel,
    /// Smoothing λ.
    pub smoothing: f64,
}

impl AnchorWarp {
    /// Reads both anchor files and pairs their shared names in the two frames.
    pub fn pairs(
        reference_frame: &movemap_core::MapFrame,
        target_frame: &movemap_core::MapFrame,
        reference_anchors: &std::path::Path,
        target_anchors: &std::path::Path,
        settings: &WarpArgs,
    ) -> Result<AnchorFit> {
        let (kernel_width, smoothing) = (settings.kernel_width, settings.smoothing);
        let reference = movemap_io::anchors_json::read_anchors(reference_anchors)?;
        let target = movemap_io::anchors_json::read_anchors(target_anchors)?;
        let reference_px = reference
            .in_pixels(reference_frame)
            .with_context(|| format!("{}", reference_anchors.display()))?;
        let target_px = target
            .in_pixels(target_frame)
            .with_context(|| format!("{}", target_anchors.display()))?;
        let pairs = shared_pairs(&reference_px, &target_px).with_context(|| {
            format!(
                "{} and {}",
                reference_anchors.display(),
                target_anchors.display()
            )
        })?;
        let kernel = match settings.kernel {
            KernelName::ThinPlate => Kernel::ThinPlate,
            KernelName::Linear => Kernel::Linear,
            KernelName::Gaussian => Kernel::Gaussian {
                sigma: kernel_width,
            },
            KernelName::Multiquadric => Kernel::Multiquadric { c: kernel_width },
            KernelName::InverseMultiquadric => Kernel::InverseMultiquadric { c: kernel_width },
        };
        Ok(AnchorFit {
            pairs,
            kernel,
            smoothing,
        })
    }

    /// Reads both anchor files and fits the warp between the two frames.
    pub fn fit(
        reference_frame: &movemap_core::MapFrame,
        target_frame: &movemap_core::MapFrame,
        reference_anchors: &std::path::Path,
        target_anchors: &std::path::Path,
        settings: &WarpArgs,
    ) -> Result<AnchorWarp> {
        let AnchorFit {
            pairs,
            kernel,
            smoothing,
        } = Self::pairs(
            reference_frame,
            target_frame,
            reference_anchors,
            target_anchors,
            settings,
        )?;
        let (r, t) = (&pairs.reference, &pairs.target);
        let transform = RbfTransform::fit(t, r, kernel, smoothing)?;
        let residual_px = t
            .iter()
            .zip(r)
            .map(|(a, b)| (transform.apply(*a) - *b).length())
            .fold(0.0, f64::max);
        Ok(AnchorWarp {
            names: pairs.names.clone(),
            kernel,
            transform,
            residual_px,
            face_scale_px: pairs.face_scale_px(),
        })
    }
}

/// Arguments of `movemap align`.
#[derive(clap::Args)]
pub struct Args {
    /// Reference movement maps (from `build-maps`).
    #[arg(long)]
    pub maps: PathBuf,
    /// Anchors on the reference (model space of the reference, or image space of the maps' frame).
    #[arg(long)]
    pub reference_anchors: PathBuf,
    /// Anchors on the target (model space, or image space of --target-frame).
    #[arg(long)]
    pub target_anchors: PathBuf,
    /// The target's frame: the `.json` written beside `movemap render`'s image.
    #[arg(long)]
    pub target_frame: PathBuf,
    /// Output: the maps in the target's frame (OpenEXR).
    #[arg(long, short)]
    pub out: PathBuf,
    /// How the displacements are stored: `half` (16-bit floats, within
    /// 2⁻¹¹ of each value) or `float` (32-bit, exact).
    #[arg(long, value_enum, default_value = "half")]
    pub precision: crate::values::MapsPrecision,
    /// The anchor warp's kernel and smoothing.
    #[command(flatten)]
    pub warp: WarpArgs,
    /// How displacement vectors are carried into the target.
    #[arg(long, value_enum, default_value = "jacobian")]
    pub vectors: Vectors,
    /// Frontal image of the reference in the maps' frame (for --blend-check).
    #[arg(long)]
    pub reference_image: Option<PathBuf>,
    /// Frontal image of the target in its frame (for --blend-check).
    #[arg(long)]
    pub target_image: Option<PathBuf>,
    /// Write the 50:50 blend of the warped reference image over the target image.
    #[arg(long)]
    pub blend_check: Option<PathBuf>,
}

/// Runs `movemap align`.
pub fn run(args: &Args) -> Result<()> {
    let inputs: Vec<&std::path::Path> = [
        &args.maps,
        &args.reference_anchors,
        &args.target_anchors,
        &args.target_frame,
    ]
    .into_iter()
    .chain(&args.reference_image)
    .chain(&args.target_image)
    .map(|p| p.as_path())
    .collect();
    let outputs: Vec<&std::path::Path> = std::iter::once(&args.out)
        .chain(&args.blend_check)
        .map(|p| p.as_path())
        .collect();
    crate::outputs::expect_extension(&args.out, &["exr"], "the warped maps file (OpenEXR)")?;
    if let Some(blend) = &args.blend_check {
        crate::outputs::expect_extension(blend, &["png", "bmp"], "the blend check (an image)")?;
        if args.reference_image.is_none() || args.target_image.is_none() {
            bail!("--blend-check needs --reference-image and --target-image");
        }
    }
    crate::outputs::check(&inputs, &outputs, &[])?;
    let started = Instant::now();
    let (maps, header) = movemap_io::maps_exr::read_reference_maps_exr(&args.maps)?;
    let target_frame = movemap_io::frame_json::read_frame(&args.target_frame)?;
    // Per target pixel: W and its Jacobian, the taps, and per channel the
    // warped displacements and their copy for the EXR encoder.
    let channels = maps.channels.len() as u64;
    let [w, h] = target_frame.size_px.map(u64::from);
    crate::values::check_memory(
        &format!(
            "{}: {channels} maps warped to {w}×{h} px",
            args.target_frame.display()
        ),
        target_frame.size_px[0].max(target_frame.size_px[1]),
        |_| w * h * (96 + channels * 24),
    )?;
    let warp = AnchorWarp::fit(
        &maps.frame,
        &target_frame,
        &args.reference_anchors,
        &args.target_anchors,
        &args.warp,
    )?;
    let (names, kernel, reference_from_target) = (&warp.names, warp.kernel, &warp.transform);
    let residual = warp.residual_px;
    let mode = args.vectors.mode();
    let field = warp_field(
        &maps.frame,
        target_frame,
        reference_from_target,
        mode,
        warp.face_scale_px,
    );
    let warped = warp_maps(&maps, &field);
    let source = json!({
        "generator": concat!("movemap ", env!("CARGO_PKG_VERSION")),
        "kind": "warped",
        "reference_maps": args.maps.display().to_string(),
        "reference_source": header.source,
        "reference_anchors": args.reference_anchors.display().to_string(),
        "target_anchors": args.target_anchors.display().to_string(),
        "anchors_used": names,
        "kernel": format!("{kernel:?}"),
        "smoothing": args.warp.smoothing,
        "vectors": format!("{mode:?}"),
        "max_anchor_residual_px": residual,
    });
    movemap_io::maps_exr::write_maps_exr_with(
        &args.out,
        &warped,
        None,
        source,
        args.precision.into(),
    )?;
    eprintln!(
        "wrote {} ({} channels warped into {}×{} px, {}; {} anchors shared, largest anchor residual {:.2e} px; {:.0} ms)",
        args.out.display(),
        warped.channels.len(),
        target_frame.size_px[0],
        target_frame.size_px[1],
        target_frame.unit,
        names.len(),
        residual,
        started.elapsed().as_secs_f64() * 1e3
    );
    if let Some(blend_path) = &args.blend_check {
        let (Some(ref_path), Some(target_path)) = (&args.reference_image, &args.target_image)
        else {
            bail!("--blend-check needs --reference-image and --target-image");
        };
        let reference_image = super::load_rgb(ref_path)?;
        let target_image = super::load_rgb(target_path)?;
        if reference_image.size_px != maps.frame.size_px {
            bail!(
                "{}: {}×{} px, but the maps' frame is {}×{} (render it with --frame {})",
                ref_path.display(),
                reference_image.size_px[0],
                reference_image.size_px[1],
                maps.frame.size_px[0],
                maps.frame.size_px[1],
                args.maps.display()
            );
        }
        if target_image.size_px != target_frame.size_px {
            bail!(
                "{}: its size does not match the target frame {}",
                target_path.display(),
                args.target_frame.display()
            );
        }
        let warped_image = warp_image_rgb(&reference_image.pixels, reference_image.size_px, &field);
        let blend = RgbImage {
            size_px: target_frame.size_px,
            pixels: blend_half(&warped_image, &target_image.pixels),
        };
        super::save_rgb(blend_path, &blend)?;
        eprintln!("  blend check: {}", blend_path.display());
    }
    Ok(())
}
