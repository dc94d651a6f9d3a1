//! The bundled ICT-FaceKit reference and its maps as `movemap build-maps`
//! makes them, shared by the rig evaluations.

use std::path::Path;

use movemap_core::glam::Vec3;
use movemap_core::maps::build::{build_reference_maps, BuildOptions, ChannelSelection};
use movemap_core::rig::ReferenceMesh;
use movemap_core::{Mesh, MovementMaps};

/// The reference, its 68 landmark vertex ids, its shapes, its maps (shapes
/// only, the groups reference.json names: the skin) and its reference mesh.
pub struct BundledReference {
    pub mesh: Mesh,
    pub landmark_ids: Vec<u32>,
    pub shapes: Vec<(String, Vec<Vec3>)>,
    pub maps: MovementMaps,
    pub reference_mesh: ReferenceMesh,
}

pub fn bundled_reference(root: &Path) -> BundledReference {
    let mesh = movemap_io::read_mesh(&root.join("assets/ict/reference.glb")).expect("reference");
    let info: serde_json::Value = serde_json::from_slice(
        &std::fs::read(root.join("assets/ict/reference.json")).expect("reference.json"),
    )
    .expect("json");
    let landmark_ids: Vec<u32> = info["landmarks68"]
        .as_array()
        .expect("landmarks68")
        .iter()
        .map(|v| v.as_u64().expect("id") as u32)
        .collect();
    assert_eq!(landmark_ids.len(), 68);
    let shapes = mesh.morph_target_shapes();
    let options = BuildOptions {
        channels: ChannelSelection::Shapes,
        groups: info["map_groups"].as_array().map(|g| {
            g.iter()
                .filter_map(|n| n.as_str().map(str::to_string))
                .collect()
        }),
        ..BuildOptions::default()
    };
    let mut built = build_reference_maps(&mesh, &shapes, &options).expect("maps");
    let reference_mesh = built
        .take_reference_mesh(mesh.positions())
        .expect("reference mesh");
    BundledReference {
        mesh,
        landmark_ids,
        shapes,
        maps: built.maps,
        reference_mesh,
    }
}
