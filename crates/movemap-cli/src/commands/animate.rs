//! `movemap animate`: AU intensities from OpenFace or Py-Feat become a glTF
//! animation of a rig's morph-target weights.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use movemap_core::expressions::add_channel_weight;
use movemap_core::Mesh;
use movemap_io::au_csv::{read_au_csv, AuTrack};
use movemap_io::gltf::MorphAnimation;

/// Arguments of `movemap animate`.
#[derive(clap::Args)]
pub struct Args {
    /// The rig (from `movemap rig`).
    #[arg(long)]
    pub rig: PathBuf,
    /// OpenFace (`AUxx_r`, 0–5) or Py-Feat (`AUxx`, 0–1) CSV; the layout is detected.
    #[arg(long, visible_alias = "csv")]
    pub openface: PathBuf,
    /// Output GLB: the rig with the animation.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Frames with lower tracker confidence (or `success` = 0) hold the last good frame.
    #[arg(long, default_value_t = 0.75, value_parser = crate::values::fraction)]
    pub min_confidence: f32,
    /// Centred moving average over this many frames (1: none).
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1001))]
    pub smooth: usize,
    /// Frame rate of CSVs without timestamps (Py-Feat).
    #[arg(long, default_value_t = 30.0, value_parser = crate::values::fps)]
    pub fps: f64,
    /// JSON mapping that overrides the FACS table: `{"AU12": {"mouthSmile_L": 1, "mouthSmile_R": 1}}`.
    #[arg(long)]
    pub mapping: Option<PathBuf>,
}

/// Per AU of the track, its weight on each rig channel (None: not in the rig).
fn au_to_channels(
    track: &AuTrack,
    channels: &[String],
    mapping: &BTreeMap<String, BTreeMap<String, f32>>,
) -> Result<Vec<Option<Vec<f32>>>> {
    track
        .aus
        .iter()
        .map(|au| {
            let mut row = vec![0.0; channels.len()];
            match mapping.get(au) {
                Some(targets) => {
                    for (channel, w) in targets {
                        add_channel_weight(channels, channel, *w, &mut row)
                            .with_context(|| format!("--mapping: {au}"))?;
                    }
                    Ok(Some(row))
                }
                None => Ok(add_channel_weight(channels, au, 1.0, &mut row)
                    .ok()
                    .map(|()| row)),
            }
        })
        .collect()
}

/// Intensities with bad frames held at the last good one (leading bad
/// frames at the first good one), then smoothed.
fn clean_intensities(
    track: &AuTrack,
    min_confidence: f32,
    smooth: usize,
) -> Result<(Vec<Vec<f32>>, usize)> {
    let Some((held, held_count)) = track.held_intensities(min_confidence) else {
        bail!("no frame has success = 1 and confidence ≥ {min_confidence}");
    };
    if smooth <= 1 {
        return Ok((held, held_count));
    }
    // A centred moving average by running sums (prefix sums in f64): the
    // cost is frames × AUs whatever the window.
    let half = smooth / 2;
    let n = held.len();
    let width = held.first().map_or(0, Vec::len);
    let mut prefix = vec![0.0f64; (n + 1) * width];
    for (i, row) in held.iter().enumerate() {
        for (k, v) in row.iter().enumerate() {
            prefix[(i + 1) * width + k] = prefix[i * width + k] + f64::from(*v);
        }
    }
    let smoothed = (0..n)
        .map(|i| {
            let (lo, hi) = (i.saturating_sub(half), (i + half).min(n - 1));
            let count = (hi - lo + 1) as f64;
            (0..width)
                .map(|k| ((prefix[(hi + 1) * width + k] - prefix[lo * width + k]) / count) as f32)
                .collect()
        })
        .collect();
    Ok((smoothed, held_count))
}

/// Runs `movemap animate`.
pub fn run(args: &Args) -> Result<()> {
    let inputs: Vec<&std::path::Path> = [&args.rig, &args.openface]
        .into_iter()
        .chain(&args.mapping)
        .map(|p| p.as_path())
        .collect();
    crate::outputs::expect_extension(&args.out, &["glb"], "the animated rig (GLB)")?;
    crate::outputs::check(&inputs, &[&args.out], &[])?;
    let rig = movemap_io::read_mesh(&args.rig)?;
    if rig.morph_targets().is_empty() {
        bail!("{}: no morph targets (not a rig)", args.rig.display());
    }
    let bytes = std::fs::read(&args.openface)
        .with_context(|| format!("cannot read {}", args.openface.display()))?;
    let track = read_au_csv(&bytes, &args.openface, args.fps)?;
    let mapping: BTreeMap<String, BTreeMap<String, f32>> = match &args.mapping {
        Some(path) => {
            let text =
                std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
            serde_json::from_slice(&text).with_context(|| {
                format!(
                    "{}: expected {{\"AU12\": {{\"mouthSmile_L\": 1.0, …}}, …}}",
                    path.display()
                )
            })?
        }
        None => BTreeMap::new(),
    };
    if let (Some(path), Some((au, channel, w))) = (
        &args.mapping,
        mapping
            .iter()
            .flat_map(|(au, m)| m.iter().map(move |(c, w)| (au, c, *w)))
            .find(|(_, _, w)| !(w.is_finite() && w.abs() <= 10.0)),
    ) {
        bail!(
            "{}: {au}.{channel}: weight {w} is not finite or beyond ±10",
            path.display()
        );
    }
    let channels: Vec<String> = rig.morph_targets().iter().map(|t| t.name.clone()).collect();
    let per_au = au_to_channels(&track, &channels, &mapping)?;
    let used: Vec<&str> = track
        .aus
        .iter()
        .zip(&per_au)
        .filter(|(_, m)| m.is_some())
        .map(|(a, _)| a.as_str())
        .collect();
    let ignored: Vec<&str> = track
        .aus
        .iter()
        .zip(&per_au)
        .filter(|(_, m)| m.is_none())
        .map(|(a, _)| a.as_str())
        .collect();
    if used.is_empty() {
        bail!(
            "{}: none of its AUs ({}) maps to a channel of {}",
            args.openface.display(),
            track.aus.join(", "),
            args.rig.display()
        );
    }
    let (intensities, held) = clean_intensities(&track, args.min_confidence, args.smooth)
        .with_context(|| format!("{}", args.openface.display()))?;
    let t0 = track.times_s[0];
    let weights: Vec<Vec<f32>> = intensities
        .iter()
        .map(|row| {
            let mut w = vec![0.0f32; channels.len()];
            for (value, map) in row.iter().zip(&per_au) {
                if let Some(map) = map {
                    for (wk, m) in w.iter_mut().zip(map) {
                        *wk += m * value;
                    }
                }
            }
            w
        })
        .collect();
    let animation = MorphAnimation {
        name: args
            .openface
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("au")
            .to_string(),
        times_s: track.times_s.iter().map(|t| (t - t0) as f32).collect(),
        weights,
    };
    write_animated(&args.out, &rig, &animation)?;
    eprintln!(
        "wrote {} ({} frames over {:.3} s, {:?} layout; AUs used: {}; ignored: {}; {} frames held)",
        args.out.display(),
        animation.times_s.len(),
        animation.times_s.last().copied().unwrap_or(0.0),
        track.layout,
        used.join(" "),
        if ignored.is_empty() {
            "none".to_string()
        } else {
            ignored.join(" ")
        },
        held
    );
    Ok(())
}

/// Writes the rig with its animation as a GLB, atomically.
pub fn write_animated(
    path: &std::path::Path,
    rig: &Mesh,
    animation: &MorphAnimation,
) -> Result<()> {
    if movemap_io::MeshFormat::from_path(path)? != movemap_io::MeshFormat::Glb {
        bail!("{}: an animation is written as .glb", path.display());
    }
    let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("rig");
    movemap_io::write_atomic(path, |out| {
        movemap_io::gltf::write_glb_animated(rig, name, Some(animation), out, path)
    })?;
    Ok(())
}
