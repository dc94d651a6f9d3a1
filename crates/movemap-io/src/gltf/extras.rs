//! What movemap keeps in `mesh.extras.movemap` (label runs, polygon sizes,
//! seam copies, the unit) and `mesh.extras.targetNames`.

use movemap_core::FaceLabels;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// Label runs: `runs[k] = [label, count]` assigns `label` to the next `count` faces.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub(super) struct LabelRuns {
    pub(super) names: Vec<String>,
    pub(super) runs: Vec<[u32; 2]>,
}

/// What movemap keeps in `mesh.extras.movemap`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "camelCase")]
pub(super) struct MovemapExtras {
    pub(super) version: u32,
    pub(super) unit: Option<String>,
    /// Vertices of the source mesh; those past it are seam copies.
    pub(super) vertex_count: usize,
    #[serde(default)]
    pub(super) seam_copy_source: Vec<u32>,
    /// Runs `[corners, count]` of polygon sizes, in face order.
    #[serde(default)]
    pub(super) face_sizes: Vec<[u32; 2]>,
    #[serde(default)]
    pub(super) groups: Option<LabelRuns>,
    #[serde(default)]
    pub(super) materials: Option<LabelRuns>,
}

pub(super) fn runs_of(values: impl IntoIterator<Item = u32>) -> Vec<[u32; 2]> {
    let mut runs: Vec<[u32; 2]> = Vec::new();
    for v in values {
        match runs.last_mut() {
            Some([last, count]) if *last == v => *count += 1,
            _ => runs.push([v, 1]),
        }
    }
    runs
}

pub(super) fn expand_runs(runs: &[[u32; 2]], total: usize) -> Option<Vec<u32>> {
    let sum: u64 = runs.iter().map(|r| r[1] as u64).sum();
    if sum != total as u64 {
        return None;
    }
    let mut out = Vec::with_capacity(total);
    for &[value, count] in runs {
        out.extend(std::iter::repeat_n(value, count as usize));
    }
    Some(out)
}

pub(super) fn label_runs(labels: &FaceLabels) -> Option<LabelRuns> {
    (!labels.is_empty()).then(|| LabelRuns {
        names: labels.names.clone(),
        runs: runs_of(labels.of_face.iter().copied()),
    })
}

pub(super) fn read_extras(extras: &::gltf::json::Extras) -> (Option<Vec<String>>, Option<Value>) {
    let Some(raw) = extras else {
        return (None, None);
    };
    let Ok(value) = serde_json::from_str::<Value>(raw.get()) else {
        return (None, None);
    };
    let names = value
        .get("targetNames")
        .and_then(|n| serde_json::from_value::<Vec<String>>(n.clone()).ok());
    (names, value.get("movemap").cloned())
}
