//! `movemap animate`: AU intensities from OpenFace or Py-Feat, or ARKit
//! blendshape weights from Live Link Face or MediaPipe, become a glTF
//! animation of a rig's morph-target weights (and, where the file has the
//! head's angles, of its rotation).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use movemap_core::expressions::add_channel_weight;
use movemap_io::au_csv::{read_au_csv, AuTrack};
use movemap_io::gltf::MorphAnimation;

/// Arguments of `movemap animate`.
#[derive(clap::Args)]
pub struct Args {
    /// The rig (from `movemap rig`).
    #[arg(long)]
    pub rig: PathBuf,
    /// OpenFace (`AUxx_r`, 0–5) or Py-Feat (`AUxx`, 0–1) CSV; the layout is detected.
    #[arg(
        long,
        visible_alias = "csv",
        required_unless_present = "arkit",
        conflicts_with = "arkit"
    )]
    pub openface: Option<PathBuf>,
    /// ARKit blendshape weights: a Live Link Face CSV, a CSV of weights
    /// (MediaPipe Face Landmarker's, any spelling of the 52 names), or
    /// MediaPipe-style JSON records; the format is detected, or `--format`.
    #[arg(long)]
    pub arkit: Option<PathBuf>,
    /// The format of `--arkit` (default: detected from its contents).
    #[arg(long, value_enum, requires = "arkit")]
    pub format: Option<ArkitFormat>,
    /// The scale of `--arkit`'s weights (default: 0–100 where any weight is above 1.5).
    #[arg(long, value_enum, default_value = "auto", requires = "arkit")]
    pub scale: ArkitScale,
    /// Leave out the head rotation track (Live Link's HeadYaw/Pitch/Roll).
    #[arg(long, requires = "arkit")]
    pub no_head: bool,
    /// The file names sides as seen in the image, not the subject's: swap
    /// left and right (and jawLeft/jawRight, mouthLeft/mouthRight; the head's
    /// yaw and roll change sign).
    #[arg(long, requires = "arkit")]
    pub mirror: bool,
    /// Output GLB: the rig with the animation.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Frames with lower tracker confidence (or `success` = 0) hold the last good frame.
    #[arg(long, default_value_t = 0.75, value_parser = crate::values::fraction)]
    pub min_confidence: f32,
    /// Centred moving average over this many frames (1: none).
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1001))]
    pub smooth: usize,
    /// Frame rate of files without timestamps (Py-Feat, CSV rows, frame
    /// numbers; default 30), and of Live Link timecodes (default: the rate
    /// their frame numbers show).
    #[arg(long, value_parser = crate::values::fps)]
    pub fps: Option<f64>,
    /// JSON mapping that overrides the FACS table: `{"AU12": {"mouthSmile_L": 1, "mouthSmile_R": 1}}`
    /// (for `--arkit`, keyed by the file's shape names: `{"jawOpen": {"AU27": 1}}`).
    #[arg(long)]
    pub mapping: Option<PathBuf>,
}

/// `--format` of `movemap animate --arkit`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ArkitFormat {
    /// Live Link Face's CSV (`Timecode,BlendShapeCount,EyeBlinkLeft,…`).
    LiveLink,
    /// A CSV of shape columns and a time column.
    Csv,
    /// MediaPipe-style JSON records.
    Json,
}

/// `--scale` of `movemap animate --arkit`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ArkitScale {
    /// 0–100 where any weight is above 1.5, else 0–1.
    Auto,
    /// 0–1.
    #[value(name = "1")]
    Unit,
    /// 0–100.
    #[value(name = "100")]
    Percent,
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
    Ok((smoothed(held, smooth), held_count))
}

/// A centred moving average over `smooth` frames (1: the rows as they
/// are), by running sums (prefix sums in f64): the cost is frames × columns
/// whatever the window.
fn smoothed(rows: Vec<Vec<f32>>, smooth: usize) -> Vec<Vec<f32>> {
    if smooth <= 1 || rows.is_empty() {
        return rows;
    }
    let half = smooth / 2;
    let n = rows.len();
    let width = rows.first().map_or(0, Vec::len);
    let mut prefix = vec![0.0f64; (n + 1) * width];
    for (i, row) in rows.iter().enumerate() {
        for (k, v) in row.iter().enumerate() {
            prefix[(i + 1) * width + k] = prefix[i * width + k] + f64::from(*v);
        }
    }
    (0..n)
        .map(|i| {
            let (lo, hi) = (i.saturating_sub(half), (i + half).min(n - 1));
            let count = (hi - lo + 1) as f64;
            (0..width)
                .map(|k| ((prefix[(hi + 1) * width + k] - prefix[lo * width + k]) / count) as f32)
                .collect()
        })
        .collect()
}

type Mapping = BTreeMap<String, BTreeMap<String, f32>>;

/// Reads `--mapping`: per input name, weights on rig channels (finite, within ±10).
fn read_mapping(path: Option<&Path>) -> Result<Mapping> {
    let Some(path) = path else {
        return Ok(BTreeMap::new());
    };
    let text = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mapping: Mapping = serde_json::from_slice(&text).with_context(|| {
        format!(
            "{}: expected {{\"AU12\": {{\"mouthSmile_L\": 1.0, …}}, …}}",
            path.display()
        )
    })?;
    if let Some((au, channel, w)) = mapping
        .iter()
        .flat_map(|(au, m)| m.iter().map(move |(c, w)| (au, c, *w)))
        .find(|(_, _, w)| !(w.is_finite() && w.abs() <= 10.0))
    {
        bail!(
            "{}: {au}.{channel}: weight {w} is not finite or beyond ±10",
            path.display()
        );
    }
    Ok(mapping)
}

/// Runs `movemap animate`.
pub fn run(args: &Args) -> Result<()> {
    let input = match (&args.openface, &args.arkit) {
        (Some(p), None) | (None, Some(p)) => p,
        _ => bail!("give one of --openface and --arkit"),
    };
    let inputs: Vec<&Path> = [&args.rig, input]
        .into_iter()
        .chain(&args.mapping)
        .map(|p| p.as_path())
        .collect();
    crate::outputs::expect_extension(&args.out, &["glb"], "the animated rig (GLB)")?;
    crate::outputs::check(&inputs, &[&args.out], &[])?;
    let mapping = read_mapping(args.mapping.as_deref())?;
    // The take is read before the rig: a bad take is refused at once.
    let bytes = std::fs::read(input).with_context(|| format!("cannot read {}", input.display()))?;
    let take = match &args.arkit {
        Some(path) => Take::Arkit(read_arkit(args, path, &bytes)?),
        None => Take::Au(read_au_csv(&bytes, input, args.fps.unwrap_or(30.0))?),
    };
    let rig = movemap_io::read_mesh(&args.rig)?;
    if rig.morph_targets().is_empty() {
        bail!("{}: no morph targets (not a rig)", args.rig.display());
    }
    let channels: Vec<String> = rig.morph_targets().iter().map(|t| t.name.clone()).collect();
    let name = input
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("take")
        .to_string();
    let (animation, summary) = match take {
        Take::Arkit(track) => arkit_animation(args, input, track, &channels, &mapping, name)?,
        Take::Au(track) => openface_animation(args, input, &track, &channels, &mapping, name)?,
    };
    movemap_io::gltf::write_glb_animated_file(&args.out, &rig, &animation)?;
    eprintln!(
        "wrote {} ({} frames over {:.3} s, {summary})",
        args.out.display(),
        animation.times_s.len(),
        animation.times_s.last().copied().unwrap_or(0.0),
    );
    Ok(())
}

/// A take as read.
enum Take {
    Au(AuTrack),
    Arkit(movemap_io::arkit_weights::WeightTrack),
}

/// Reads `--arkit` as `--format` and `--scale` say.
fn read_arkit(
    args: &Args,
    path: &Path,
    bytes: &[u8],
) -> Result<movemap_io::arkit_weights::WeightTrack> {
    use movemap_io::arkit_weights::{read_weights, WeightScale, WeightsFormat};
    let format = args.format.map(|f| match f {
        ArkitFormat::LiveLink => WeightsFormat::LiveLinkCsv,
        ArkitFormat::Csv => WeightsFormat::Csv,
        ArkitFormat::Json => WeightsFormat::Json,
    });
    let scale = match args.scale {
        ArkitScale::Auto => WeightScale::Auto,
        ArkitScale::Unit => WeightScale::Unit,
        ArkitScale::Percent => WeightScale::Percent,
    };
    Ok(read_weights(bytes, path, format, args.fps, scale)?)
}

/// The listed names, or "none".
fn listed(names: &[&str]) -> String {
    if names.is_empty() {
        "none".to_string()
    } else {
        names.join(" ")
    }
}

fn openface_animation(
    args: &Args,
    path: &Path,
    track: &AuTrack,
    channels: &[String],
    mapping: &Mapping,
    name: String,
) -> Result<(MorphAnimation, String)> {
    let per_au = au_to_channels(track, channels, mapping)?;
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
            path.display(),
            track.aus.join(", "),
            args.rig.display()
        );
    }
    let (intensities, held) = clean_intensities(track, args.min_confidence, args.smooth)
        .with_context(|| format!("{}", path.display()))?;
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
        name,
        times_s: track.times_s.iter().map(|t| (t - t0) as f32).collect(),
        weights,
        rotations: Vec::new(),
    };
    let summary = format!(
        "{:?} layout; AUs used: {}; ignored: {}; {held} frames held",
        track.layout,
        used.join(" "),
        listed(&ignored),
    );
    Ok((animation, summary))
}

fn arkit_animation(
    args: &Args,
    path: &Path,
    mut track: movemap_io::arkit_weights::WeightTrack,
    channels: &[String],
    mapping: &Mapping,
    name: String,
) -> Result<(MorphAnimation, String)> {
    use movemap_core::arkit::{eye_look_weights, parse_shape_name, ShapeMapping, ShapeName, Side};
    use movemap_io::arkit_weights::{FrameTiming, WeightsFormat};
    if args.mirror {
        for name in &mut track.names {
            if let Some(ShapeName::Shape(k)) = parse_shape_name(name) {
                *name = k.mirrored().ict_name();
            }
        }
        for h in track.head_deg.iter_mut().flatten() {
            *h = [-h[0], h[1], -h[2]];
        }
        for [l, r] in track.eyes_deg.iter_mut().flatten() {
            let (left, right) = (*l, *r);
            *l = [-right[0], right[1]];
            *r = [-left[0], left[1]];
        }
    }
    // Eye angles stand in for the eyeLook* weights a file does not have.
    let has_look = track.names.iter().any(|n| {
        matches!(parse_shape_name(n), Some(ShapeName::Shape(k)) if k.base.starts_with("eyeLook"))
    });
    let mut from_eyes = false;
    if let (Some(eyes), false) = (&track.eyes_deg, has_look) {
        from_eyes = true;
        for side in [Side::Left, Side::Right] {
            for (key, _) in eye_look_weights(side, 0.0, 0.0) {
                track.names.push(key.arkit_name());
            }
        }
        for (row, eyes) in track.weights.iter_mut().zip(eyes) {
            for (side, k) in [(Side::Left, 0), (Side::Right, 1)] {
                let [yaw, pitch] = eyes[k];
                row.extend(eye_look_weights(side, yaw, pitch).map(|(_, w)| w));
            }
        }
    }
    let mut shapes = ShapeMapping::new(&track.names, channels);
    // `--mapping` rows replace the table's for the names it lists.
    for (input, row) in track.names.iter().zip(shapes.rows.iter_mut()) {
        let Some(targets) = mapping.get(input) else {
            continue;
        };
        let mut r = vec![0.0; channels.len()];
        for (channel, w) in targets {
            add_channel_weight(channels, channel, *w, &mut r)
                .with_context(|| format!("--mapping: {input}"))?;
        }
        *row = Some(r);
    }
    shapes.not_in_rig.retain(|n| !mapping.contains_key(n));
    if !shapes.drives_anything() {
        bail!(
            "{}: none of its shapes ({}) maps to a channel of {}",
            path.display(),
            track.names.join(", "),
            args.rig.display()
        );
    }
    if !track.ignored.is_empty() {
        eprintln!(
            "warning: {}: columns that are no ARKit shape, ignored: {}",
            path.display(),
            track.ignored.join(" ")
        );
    }
    if !shapes.not_in_rig.is_empty() {
        eprintln!(
            "note: {} has no channel for {} of {}",
            args.rig.display(),
            shapes.not_in_rig.join(" "),
            path.display()
        );
    }
    let frames: Vec<Vec<f32>> = track
        .weights
        .iter()
        .map(|row| {
            let mut w = vec![0.0f32; channels.len()];
            shapes.channel_weights(row, &mut w);
            w
        })
        .collect();
    let weights = smoothed(frames, args.smooth);
    let rotations: Vec<[f32; 4]> = match (&track.head_deg, args.no_head) {
        (Some(head), false) => head
            .iter()
            .map(|h| movemap_core::arkit::head_rotation(*h).to_array())
            .collect(),
        _ => Vec::new(),
    };
    let times_s: Vec<f32> = track.times_s.iter().map(|t| *t as f32).collect();
    if let Some(k) = times_s.windows(2).position(|w| w[1] <= w[0]) {
        bail!(
            "{}: frames {k} and {} are closer in time than a glTF key time (f32) can tell apart",
            path.display(),
            k + 1
        );
    }
    let used = shapes.rows.iter().filter(|r| r.is_some()).count();
    let summary = format!(
        "{}{}; {used} of {} shapes drive the rig{}{}; {} values held{}{}",
        match track.format {
            WeightsFormat::LiveLinkCsv => "Live Link Face CSV",
            WeightsFormat::Csv => "CSV",
            WeightsFormat::Json => "JSON",
        },
        match track.timing {
            FrameTiming::FromFile => String::new(),
            FrameTiming::GivenRate(r) => format!(" at {r} fps"),
            FrameTiming::InferredRate(r) => format!(" at {r} fps (from its frame numbers)"),
        },
        track.names.len(),
        if track.percent {
            ", weights on 0–100"
        } else {
            ""
        },
        if from_eyes {
            ", eyeLook* from the eye angles"
        } else {
            ""
        },
        track.held,
        if track.sorted || track.duplicates > 0 {
            format!(
                "; rows sorted by time, {} at a repeated time dropped",
                track.duplicates
            )
        } else {
            String::new()
        },
        if rotations.is_empty() {
            ""
        } else {
            "; head rotation track"
        },
    );
    Ok((
        MorphAnimation {
            name,
            times_s,
            weights,
            rotations,
        },
        summary,
    ))
}
