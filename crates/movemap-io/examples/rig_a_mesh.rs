//! Rigs a mesh through the library, from the bundled data: the reference's
//! movement maps (process 1), both faces' anchors (process 2), one call to
//! the rig (process 3), then a pose.
//!
//! `cargo run --release -p movemap-io --example rig_a_mesh`

use std::error::Error;
use std::path::Path;

use movemap_core::align::anchors::shared_pairs;
use movemap_core::maps::build::{build_reference_maps, BuildOptions};
use movemap_core::rig::{rig_target, Lookup, RigSettings, RigTarget, RELATIVE_EPSILON};
use movemap_io::anchors_json::read_anchors;
use movemap_io::reference_sidecar::ReferenceSidecar;
use movemap_io::target::{load_target, TargetFrame};

fn main() -> Result<(), Box<dyn Error>> {
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    // 1. The reference's maps, of the skin its sidecar names, 512² by default.
    let reference_path = assets.join("ict/reference.glb");
    let reference = movemap_io::read_mesh(&reference_path)?;
    let options = BuildOptions {
        groups: ReferenceSidecar::beside(&reference_path).and_then(|s| s.map_groups),
        ..BuildOptions::default()
    };
    let mut built = build_reference_maps(&reference, &reference.morph_target_shapes(), &options)?;
    let reference_mesh = built.take_reference_mesh(reference.positions())?;
    let maps = built.maps;

    // 2. The target (MakeHuman's head, in decimetres) and the anchors of both faces.
    let target = load_target(
        &assets.join("makehuman/head.obj"),
        None,
        TargetFrame::Fit { size_px: 512 },
    )?;
    let reference_px = read_anchors(&assets.join("ict/anchors.json"))?.in_pixels(&maps.frame)?;
    let target_px =
        read_anchors(&assets.join("makehuman/anchors.json"))?.in_pixels(&target.frame)?;
    let pairs = shared_pairs(&reference_px, &target_px)?;

    // 3. The rig: one displacement per target vertex for every channel.
    let target_view = RigTarget {
        positions: target.positions(),
        triangles: &target.triangles,
        frame: &target.frame,
    };
    let settings = RigSettings {
        lookup: Lookup::Surface,
        ..RigSettings::default()
    };
    let rigged = rig_target(
        &maps,
        Some(&reference_mesh),
        &target_view,
        &pairs,
        &settings,
    )?;
    println!("{:?}", rigged.report.counts);

    // 4. Pose it: the jaw 60 % open.
    let names: Vec<String> = maps.channels.iter().map(|c| c.name.clone()).collect();
    let rig = rigged.result.into_rig(&names, RELATIVE_EPSILON);
    let mut weights = vec![0.0; names.len()];
    let jaw = rig.channel_index("jawOpen").ok_or("no jawOpen channel")?;
    weights[jaw] = 0.6;
    let mut posed = Vec::new();
    rig.pose(target.positions(), &weights, &mut posed)?;
    let moved = posed
        .iter()
        .zip(target.positions())
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0f32, f32::max);
    println!(
        "{} channels on {} vertices; jawOpen 0.6 moves a vertex by up to {moved:.3} {}",
        names.len(),
        posed.len(),
        target.mesh.unit()
    );
    Ok(())
}
