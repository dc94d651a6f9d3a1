//! Rigs the bundled test character through the library: the reference's
//! maps, the character's parts told apart and its skin rigged, then the
//! whole asset written back with every part's morph targets.
//!
//! `cargo run --release -p movemap-io --example rig_a_character -- OUT.glb`

use std::error::Error;
use std::path::{Path, PathBuf};

use movemap_core::align::anchors::shared_pairs;
use movemap_core::maps::build::{build_reference_maps, BuildOptions};
use movemap_core::rig::{rig_target, RigSettings, RigTarget};
use movemap_io::anchors_json::read_anchors;
use movemap_io::reference_sidecar::ReferenceSidecar;

fn main() -> Result<(), Box<dyn Error>> {
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let out: PathBuf = std::env::args_os().nth(1).map_or_else(
        || std::env::temp_dir().join("character.rig.glb"),
        PathBuf::from,
    );
    // 1. The reference's maps.
    let reference_path = assets.join("ict/reference.glb");
    let reference = movemap_io::read_mesh(&reference_path)?;
    let options = BuildOptions {
        groups: ReferenceSidecar::beside(&reference_path).and_then(|s| s.map_groups),
        ..BuildOptions::default()
    };
    // The reference's own mesh too: the default lookup (registered) fits it
    // to the target's surface.
    let mut built = build_reference_maps(&reference, &reference.morph_target_shapes(), &options)?;
    let reference_mesh = built.take_reference_mesh(reference.positions())?;
    let maps = built.maps;

    // 2. The character: its parts' roles from the anchors, its skin as the target.
    let anchors = assets.join("character/anchors.json");
    let (character, skin) =
        movemap_io::character::load(&assets.join("character/character.glb"), &anchors, &[], 512)?
            .ok_or("not a character")?;
    for (part, role) in character.asset.parts.iter().zip(&character.roles) {
        println!("{}: {}", part.label(), role.name());
    }
    let reference_px = read_anchors(&assets.join("ict/anchors.json"))?.in_pixels(&maps.frame)?;
    let target_px = read_anchors(&anchors)?.in_pixels(&skin.frame)?;
    let pairs = shared_pairs(&reference_px, &target_px)?;

    // 3. The skin's rig, then every part's targets in the whole asset.
    let target = RigTarget {
        positions: skin.positions(),
        triangles: &skin.triangles,
        frame: &skin.frame,
    };
    let rigged = rig_target(
        &maps,
        Some(&reference_mesh),
        &target,
        &pairs,
        &RigSettings::default(),
    )?;
    let names: Vec<String> = maps.channels.iter().map(|c| c.name.clone()).collect();
    let (parts, _) = movemap_io::character::write(
        &character,
        &skin.mesh,
        &skin.triangles,
        &names,
        rigged.result.deltas,
        false,
        &out,
    )?;
    println!(
        "wrote {} ({} channels on {} parts)",
        out.display(),
        names.len(),
        parts.len()
    );
    Ok(())
}
