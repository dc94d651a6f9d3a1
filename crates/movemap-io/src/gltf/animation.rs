//! Morph-target weights over time, and optionally the node's rotation, as
//! one glTF animation.

use std::path::Path;

use serde_json::{json, Value};

use super::write::{BinBuilder, FLOAT};
use crate::{FormatError, FormatResult};

/// Morph-target weights over time: one glTF animation of the mesh node's
/// `weights`, linear between keys, and where given of its `rotation`
/// (spherical linear between keys, glTF's `LINEAR` for rotations).
#[derive(Clone, Debug, PartialEq)]
pub struct MorphAnimation {
    /// Animation name.
    pub name: String,
    /// Key times in seconds, strictly increasing, from 0 or later.
    pub times_s: Vec<f32>,
    /// Per key, one weight per morph target.
    pub weights: Vec<Vec<f32>>,
    /// Per key, the node's rotation as a unit quaternion `[x, y, z, w]`
    /// (empty: the node does not turn).
    pub rotations: Vec<[f32; 4]>,
}

pub(super) fn animation_json(
    animation: &MorphAnimation,
    target_count: usize,
    bin: &mut BinBuilder,
    path: &Path,
) -> FormatResult<Value> {
    let item = "animations[0]";
    if target_count == 0 {
        return Err(FormatError::item(
            path,
            item,
            "the mesh has no morph targets to animate",
        ));
    }
    if animation.times_s.is_empty() || animation.times_s.len() != animation.weights.len() {
        return Err(FormatError::item(
            path,
            item,
            format!(
                "{} key times for {} weight rows",
                animation.times_s.len(),
                animation.weights.len()
            ),
        ));
    }
    if animation.times_s[0] < 0.0
        || !animation.times_s.iter().all(|t| t.is_finite())
        || animation.times_s.windows(2).any(|w| w[1] <= w[0])
    {
        return Err(FormatError::item(
            path,
            item,
            "key times must be finite, ≥ 0 and strictly increasing",
        ));
    }
    if let Some(k) = animation
        .weights
        .iter()
        .position(|w| w.len() != target_count)
    {
        return Err(FormatError::item(
            path,
            item,
            format!(
                "key {k} has {} weights for {target_count} morph targets",
                animation.weights[k].len()
            ),
        ));
    }
    if !animation.rotations.is_empty() {
        if animation.rotations.len() != animation.times_s.len() {
            return Err(FormatError::item(
                path,
                item,
                format!(
                    "{} rotations for {} key times",
                    animation.rotations.len(),
                    animation.times_s.len()
                ),
            ));
        }
        if let Some(k) = animation.rotations.iter().position(|q| {
            let n: f32 = q.iter().map(|x| x * x).sum();
            !(q.iter().all(|x| x.is_finite()) && (n.sqrt() - 1.0).abs() < 1e-3)
        }) {
            return Err(FormatError::item(
                path,
                item,
                format!("rotation {k} is not a unit quaternion"),
            ));
        }
    }
    let times: Vec<[f32; 1]> = animation.times_s.iter().map(|t| [*t]).collect();
    let input = {
        let bytes: Vec<u8> = times.iter().flat_map(|t| t[0].to_le_bytes()).collect();
        let view = bin.view(&bytes, None);
        let (lo, hi) = (times[0][0], times[times.len() - 1][0]);
        bin.accessor(json!({
            "bufferView": view, "componentType": FLOAT, "count": times.len(), "type": "SCALAR",
            "min": [lo], "max": [hi],
        }))
    };
    let output = {
        let bytes: Vec<u8> = animation
            .weights
            .iter()
            .flatten()
            .flat_map(|w| w.to_le_bytes())
            .collect();
        let view = bin.view(&bytes, None);
        bin.accessor(json!({
            "bufferView": view, "componentType": FLOAT,
            "count": animation.weights.len() * target_count, "type": "SCALAR",
        }))
    };
    let mut samplers = vec![json!({"input": input, "output": output, "interpolation": "LINEAR"})];
    let mut channels = vec![json!({"sampler": 0, "target": {"node": 0, "path": "weights"}})];
    if !animation.rotations.is_empty() {
        let bytes: Vec<u8> = animation
            .rotations
            .iter()
            .flatten()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let view = bin.view(&bytes, None);
        let output = bin.accessor(json!({
            "bufferView": view, "componentType": FLOAT,
            "count": animation.rotations.len(), "type": "VEC4",
        }));
        samplers.push(json!({"input": input, "output": output, "interpolation": "LINEAR"}));
        channels.push(json!({"sampler": 1, "target": {"node": 0, "path": "rotation"}}));
    }
    Ok(json!({
        "name": animation.name,
        "samplers": samplers,
        "channels": channels,
    }))
}
