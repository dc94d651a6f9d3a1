//! `movemap demo`: the whole pipeline on the bundled data, from a fresh clone.
//!
//! Maps of the bundled ICT reference; frontal images and anchors of two
//! targets of other topology (the MediaPipe canonical face, anchors placed
//! from its landmark template; the MakeHuman head, committed anchors); blend
//! checks; rigs; the six basic emotions and contempt posed and rendered; one
//! summary picture. Every step is the same command a user would run.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};

use crate::run_words;

/// Arguments of `movemap demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Output folder.
    #[arg(long, short, default_value = "out/demo")]
    pub out: PathBuf,
}

/// The emotions posed, in the summary's column order.
pub const DEMO_EMOTIONS: [&str; 7] = [
    "happiness",
    "sadness",
    "surprise",
    "fear",
    "anger",
    "disgust",
    "contempt",
];

/// The bundled assets ([`movemap_io::bundled::assets_dir`]).
fn assets() -> Result<PathBuf> {
    movemap_io::bundled::assets_dir().ok_or_else(|| anyhow::anyhow!(movemap_io::bundled::NOT_FOUND))
}

struct Target {
    name: &'static str,
    mesh: PathBuf,
    unit: &'static str,
    anchors: PathBuf,
}

fn s(path: &Path) -> String {
    path.display().to_string()
}

/// Runs `movemap demo`.
pub fn run(args: &Args) -> Result<()> {
    let started = Instant::now();
    let assets = assets()?;
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let step = |what: &str| eprintln!("\n== {what} ({:.1} s)", started.elapsed().as_secs_f64());

    step("movement maps of the bundled ICT reference");
    let reference = assets.join("ict/reference.glb");
    let maps = out.join("maps.exr");
    run_words(&["build-maps", &s(&reference), "-o", &s(&maps)])?;
    let ref_png = out.join("reference.png");
    run_words(&[
        "render",
        "--mesh",
        &s(&reference),
        "--frame",
        &s(&maps),
        "-o",
        &s(&ref_png),
    ])?;

    step("anchors of the MediaPipe canonical face, placed from its landmark template");
    let mp_anchors = out.join("mediapipe.anchors.json");
    run_words(&[
        "anchors",
        "place",
        "--mesh",
        &s(&assets.join("mediapipe/canonical_face_model.obj")),
        "--unit",
        "cm",
        "--landmarks",
        &s(&assets.join("mediapipe/landmarks68.template.json")),
        "-o",
        &s(&mp_anchors),
    ])?;
    let targets = [
        Target {
            name: "reference",
            mesh: reference.clone(),
            unit: "cm",
            anchors: assets.join("ict/anchors.json"),
        },
        Target {
            name: "mediapipe",
            mesh: assets.join("mediapipe/canonical_face_model.obj"),
            unit: "cm",
            anchors: mp_anchors,
        },
        Target {
            name: "makehuman",
            mesh: assets.join("makehuman/head.obj"),
            unit: "dm",
            anchors: assets.join("makehuman/anchors.json"),
        },
    ];
    let mut rows: Vec<Vec<PathBuf>> = Vec::new();
    for target in &targets {
        step(&format!(
            "{}: frontal image, blend check, rig, emotions",
            target.name
        ));
        let front = out.join(format!("{}.front.png", target.name));
        run_words(&[
            "render",
            "--mesh",
            &s(&target.mesh),
            "--unit",
            target.unit,
            "-o",
            &s(&front),
        ])?;
        let mut row = vec![front.clone()];
        if target.name != "reference" {
            let blend = out.join(format!("{}.blend.png", target.name));
            let warped = out.join(format!("{}.warped.exr", target.name));
            run_words(&[
                "align",
                "--maps",
                &s(&maps),
                "--reference-anchors",
                &s(&assets.join("ict/anchors.json")),
                "--target-anchors",
                &s(&target.anchors),
                "--target-frame",
                &s(&super::sidecar_path(&front)),
                "-o",
                &s(&warped),
                "--reference-image",
                &s(&ref_png),
                "--target-image",
                &s(&front),
                "--blend-check",
                &s(&blend),
            ])?;
            row.push(blend);
        }
        let rig = out.join(format!("{}.rig.glb", target.name));
        run_words(&[
            "rig",
            "--maps",
            &s(&maps),
            "--reference-anchors",
            &s(&assets.join("ict/anchors.json")),
            "--target",
            &s(&target.mesh),
            "--unit",
            target.unit,
            "--target-anchors",
            &s(&target.anchors),
            "-o",
            &s(&rig),
        ])?;
        for emotion in DEMO_EMOTIONS {
            let png = out.join(format!("{}.{emotion}.png", target.name));
            run_words(&[
                "pose",
                "--rig",
                &s(&rig),
                "--emotion",
                emotion,
                "--intensity",
                "0.8",
                "-o",
                &s(&png),
            ])?;
            row.push(png);
        }
        rows.push(row);
    }

    step("makehuman: animated from an iPhone take (Live Link Face CSV, 1.5 s)");
    let take = out.join("makehuman.take.glb");
    run_words(&[
        "animate",
        "--rig",
        &s(&out.join("makehuman.rig.glb")),
        "--arkit",
        &s(&assets.join("arkit/livelink_take.csv")),
        "-o",
        &s(&take),
    ])?;

    step("a whole character (the MakeHuman test character, GLB), no clicks: its face found on a render, rigged with ARKit's shapes (a character's default), every part back");
    let character = out.join("character.rig.glb");
    run_words(&[
        "rig",
        "--maps",
        &s(&maps),
        "--target",
        &s(&assets.join("character/character.glb")),
        "-o",
        &s(&character),
    ])?;
    // Its head's frame, written beside the rig, frames the posed pictures.
    let head_frame = s(&super::sidecar_path(&character));
    let rig_path = s(&character);
    let mut row = Vec::new();
    for (name, emotion) in
        std::iter::once(("neutral", None)).chain(DEMO_EMOTIONS.iter().map(|e| (*e, Some(*e))))
    {
        let png = out.join(format!("character.{name}.png"));
        let png_path = s(&png);
        let mut words = vec![
            "pose",
            "--rig",
            &rig_path,
            "--frame",
            &head_frame,
            "-o",
            &png_path,
        ];
        match emotion {
            Some(emotion) => words.extend(["--emotion", emotion, "--intensity", "0.8"]),
            None => words.extend(["--weights", "jawOpen=0"]),
        }
        run_words(&words)?;
        row.push(png);
    }
    rows.push(row);

    step("summary picture");
    let summary = out.join("summary.png");
    write_summary(&summary, &rows)?;
    eprintln!(
        "\ndemo done in {:.1} s; everything is in {}:\n  maps.exr, reference.png                   the reference's movement maps and frontal image\n  <target>.front.png, <target>.blend.png     frontal images and 50:50 blend checks\n  <target>.rig.glb                           rigs (one morph target per channel)\n  <target>.<emotion>.png                     {} at intensity 0.8\n  makehuman.take.glb                         the MakeHuman rig animated by an ARKit take (weights and head turn)\n  character.rig.glb, .json                   the test character back whole, ARKit's shapes on skin, eyes, teeth, tongue, lashes; its head's frame\n  character.rig.glb.anchors.json             the anchors found on its face (no clicks), and the reference's they pair with\n  character.<emotion>.png                    the character's face posed\n  summary.png                                rows: reference, MediaPipe, MakeHuman, the character; columns: neutral, blend check, emotions",
        started.elapsed().as_secs_f64(),
        out.display(),
        DEMO_EMOTIONS.join(", ")
    );
    Ok(())
}

/// Tiles the images of each row (scaled to 256 px high) into one picture;
/// the reference row has no blend check, so its cell stays black.
fn write_summary(path: &Path, rows: &[Vec<PathBuf>]) -> Result<()> {
    const CELL: u32 = 256;
    let columns = rows.iter().map(Vec::len).max().unwrap_or(0) as u32;
    let mut canvas = image::RgbImage::new(columns * CELL, rows.len() as u32 * CELL);
    for (r, row) in rows.iter().enumerate() {
        // Rows without a blend check skip its column.
        let offset = columns as usize - row.len();
        for (c, file) in row.iter().enumerate() {
            let column = if c == 0 { 0 } else { c + offset };
            let tile = image::open(file)
                .with_context(|| format!("cannot read {}", file.display()))?
                .resize_exact(CELL, CELL, image::imageops::FilterType::Triangle)
                .to_rgb8();
            image::imageops::replace(
                &mut canvas,
                &tile,
                (column as u32 * CELL) as i64,
                (r as u32 * CELL) as i64,
            );
        }
    }
    let image = movemap_core::render::RgbImage {
        size_px: [canvas.width(), canvas.height()],
        pixels: canvas.pixels().map(|p| p.0).collect(),
    };
    super::save_rgb(path, &image)
}
