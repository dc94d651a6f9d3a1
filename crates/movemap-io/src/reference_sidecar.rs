//! The sidecar JSON of a reference subject (`reference.json` beside
//! `reference.glb`, `"format": "movemap-reference"`): how its shapes are
//! normalised and which of its groups the maps cover.

use std::path::{Path, PathBuf};

use movemap_core::maps::normalise::Normalisation;
use serde_json::Value;

/// What a reference's sidecar says.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReferenceSidecar {
    /// The sidecar file.
    pub path: PathBuf,
    /// Feature points (vertex ids): left temple, right temple, nose tip.
    pub features: Option<[u32; 3]>,
    /// Vertex ids that do not move between expressions.
    pub rigid_vertices: Option<Vec<u32>>,
    /// `"features"`, `"rigid"` or `"none"`, as written.
    pub normalisation: Option<String>,
    /// The groups the maps cover (e.g. the skin, without the eyeballs).
    pub map_groups: Option<Vec<String>>,
}

impl ReferenceSidecar {
    /// The sidecar of `mesh_path` (same name, `.json`), or `None` when there is
    /// none or it is not a movemap reference sidecar.
    pub fn beside(mesh_path: &Path) -> Option<ReferenceSidecar> {
        let path = mesh_path.with_extension("json");
        let text = std::fs::read_to_string(&path).ok()?;
        let value: Value = serde_json::from_str(&text).ok()?;
        if value["format"] != "movemap-reference" {
            return None;
        }
        let features = serde_json::from_value::<[u32; 3]>(serde_json::json!([
            value["features"]["left_temple"],
            value["features"]["right_temple"],
            value["features"]["nose_tip"]
        ]))
        .ok();
        Some(ReferenceSidecar {
            path,
            features,
            rigid_vertices: serde_json::from_value(value["rigid_vertices"].clone()).ok(),
            normalisation: value["normalisation"].as_str().map(str::to_string),
            map_groups: serde_json::from_value(value["map_groups"].clone()).ok(),
        })
    }

    /// The normalisation the sidecar asks for, when it names one and gives
    /// the vertices it needs.
    pub fn normalisation(&self) -> Option<Normalisation> {
        match self.normalisation.as_deref() {
            Some("rigid") => self.rigid_vertices.clone().map(Normalisation::Rigid),
            Some("features") => self.features.map(Normalisation::Features),
            Some("none") => Some(Normalisation::None),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bundled_reference_maps_its_skin_and_is_registered_already() {
        let glb = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/ict/reference.glb");
        let sidecar = ReferenceSidecar::beside(&glb).expect("bundled sidecar");
        assert_eq!(
            sidecar.map_groups.as_deref(),
            Some(&["face".to_string(), "head_neck".to_string()][..])
        );
        assert!(sidecar.features.is_some());
        assert!(sidecar
            .rigid_vertices
            .as_ref()
            .is_some_and(|ids| ids.len() > 100));
        // ICT's shapes share the neutral's registration.
        assert_eq!(sidecar.normalisation(), Some(Normalisation::None));
        assert!(ReferenceSidecar::beside(Path::new("no/such/file.glb")).is_none());
    }
}
