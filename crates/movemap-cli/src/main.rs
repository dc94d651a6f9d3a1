//! `movemap`: FACS expressions for any face model from geometry movement maps.
//!
//! The binary only parses arguments, runs one command, and turns an error
//! into a message and a non-zero exit code; the work lives in the commands
//! and the library crates.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod commands;
mod outputs;
mod values;

/// movemap: give any face model a full set of FACS expressions.
#[derive(Parser)]
#[command(name = "movemap", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Warp movement maps onto a target by the RBF transform of the anchors, with a blend check.
    Align(commands::align::Args),
    /// Animate a rig from OpenFace or Py-Feat AU intensities (a glTF animation of morph weights).
    Animate(commands::animate::Args),
    /// Anchors: from templates, and the placement rule's guides.
    #[command(subcommand)]
    Anchors(commands::anchors::Command),
    /// The whole pipeline on the bundled data: maps, anchors, rigs of two targets, emotions, summary.
    Demo(commands::demo::Args),
    /// Start the desktop application (the separate `movemap-gui` binary).
    Gui(commands::gui::Args),
    /// Build geometry movement maps (OpenEXR) from a neutral face and its expressions.
    BuildMaps(commands::build_maps::Args),
    /// Print what a mesh file holds: vertices, faces, groups, bounding box, unit, morph targets.
    Info(commands::info::Args),
    /// Convert a mesh between OBJ, PLY, glTF and GLB (vertex order kept).
    Convert(commands::convert::Args),
    /// Render a frontal image of a mesh (shaded or textured) and its frame.
    Render(commands::render::Args),
    /// Pose a rig by channel intensities or an emotion preset (mesh or frontal PNG).
    Pose(commands::pose::Args),
    /// Rig any target mesh: one morph target per channel of the maps (GLB or OBJs).
    Rig(commands::rig::Args),
    /// Rebuild the bundled ICT-FaceKit reference (assets/ict) from the original OBJ files.
    PackReference(commands::pack_reference::Args),
}

fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Align(args) => commands::align::run(&args),
        Command::Anchors(command) => commands::anchors::run(&command),
        Command::Animate(args) => commands::animate::run(&args),
        Command::BuildMaps(args) => commands::build_maps::run(&args),
        Command::Demo(args) => commands::demo::run(&args),
        Command::Gui(args) => commands::gui::run(&args),
        Command::Info(args) => commands::info::run(&args),
        Command::Convert(args) => commands::convert::run(&args),
        Command::PackReference(args) => commands::pack_reference::run(&args),
        Command::Render(args) => commands::render::run(&args),
        Command::Rig(args) => commands::rig::run(&args),
        Command::Pose(args) => commands::pose::run(&args),
    }
}

/// Runs one command given as its words (`["rig", "--maps", …]`), in process.
pub(crate) fn run_words<S: AsRef<str>>(words: &[S]) -> anyhow::Result<()> {
    let all = std::iter::once("movemap").chain(words.iter().map(AsRef::as_ref));
    let cli = Cli::try_parse_from(all)?;
    run(cli.command)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Interrupted (Ctrl-C, SIGTERM): no temporary file of a write in
    // progress is left behind; the targets were never touched.
    let _ = ctrlc::set_handler(|| {
        movemap_io::remove_pending_temp_files();
        eprintln!(
            "interrupted: the write in progress was abandoned and its temporary file removed"
        );
        std::process::exit(130);
    });
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
