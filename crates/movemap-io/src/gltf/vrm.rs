//! VRM expressions for a rigged avatar: VRM 1.0's `VRMC_vrm.expressions`
//! (the presets and the 52 perfect-sync custom expressions, Unity's ARKit
//! names) or VRM 0.x's `VRM.blendShapeMaster` (mesh index, weights 0–100),
//! bound to the morph targets movemap added. What the avatar already binds
//! is kept: movemap fills only presets and names it lacks.

use std::collections::BTreeMap;

use movemap_core::expressions::{perfect_sync_name, vrm_presets};
use serde_json::{json, Value};

/// What was bound.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VrmExpressions {
    /// `1.0` or `0.x`.
    pub version: &'static str,
    /// Presets movemap bound.
    pub presets_added: Vec<String>,
    /// Presets the avatar had already (kept as they were).
    pub presets_kept: Vec<String>,
    /// Presets left out: the channel the rig lacks.
    pub presets_missing: Vec<(String, String)>,
    /// Perfect-sync custom expressions bound.
    pub custom_added: usize,
}

/// Adds expressions to a VRM document; `target_index[mesh][c]` is the
/// morph-target index of channel `names[c]` in that mesh. `None` when the
/// document is not a VRM.
pub(super) fn add_expressions(
    doc: &mut Value,
    names: &[String],
    target_index: &BTreeMap<usize, Vec<usize>>,
) -> Option<VrmExpressions> {
    let nodes: Vec<(usize, usize)> = doc["nodes"]
        .as_array()
        .map(|nodes| {
            nodes
                .iter()
                .enumerate()
                .filter_map(|(n, node)| {
                    let m = node.get("mesh")?.as_u64()? as usize;
                    target_index.contains_key(&m).then_some((n, m))
                })
                .collect()
        })
        .unwrap_or_default();
    let presets = vrm_presets(names);
    let perfect_sync: Vec<(String, usize)> = names
        .iter()
        .enumerate()
        .filter_map(|(c, n)| Some((perfect_sync_name(n)?, c)))
        .collect();
    let mut summary = VrmExpressions::default();
    if doc["extensions"].get("VRMC_vrm").is_some() {
        summary.version = "1.0";
        let binds = |channels: &[(usize, f32)]| -> Value {
            let list: Vec<Value> = nodes
                .iter()
                .flat_map(|&(n, m)| {
                    channels.iter().map(move |&(c, w)| {
                        json!({"node": n, "index": target_index[&m][c], "weight": w})
                    })
                })
                .collect();
            json!({
                "morphTargetBinds": list, "isBinary": false,
                "overrideBlink": "none", "overrideLookAt": "none", "overrideMouth": "none",
            })
        };
        let vrm = &mut doc["extensions"]["VRMC_vrm"];
        if !vrm["expressions"].is_object() {
            vrm["expressions"] = json!({});
        }
        let expressions = &mut vrm["expressions"];
        for list in ["preset", "custom"] {
            if !expressions[list].is_object() {
                expressions[list] = json!({});
            }
        }
        for preset in &presets {
            let existing = &expressions["preset"][preset.name];
            let has_binds = [
                "morphTargetBinds",
                "materialColorBinds",
                "textureTransformBinds",
            ]
            .iter()
            .any(|k| existing[k].as_array().is_some_and(|a| !a.is_empty()));
            if has_binds {
                summary.presets_kept.push(preset.name.to_owned());
                continue;
            }
            match &preset.binds {
                Ok(channels) => {
                    expressions["preset"][preset.name] = binds(channels);
                    summary.presets_added.push(preset.name.to_owned());
                }
                Err(e) => summary
                    .presets_missing
                    .push((preset.name.to_owned(), e.name.clone())),
            }
        }
        for (name, c) in &perfect_sync {
            if expressions["custom"].get(name).is_none() {
                expressions["custom"][name] = binds(&[(*c, 1.0)]);
                summary.custom_added += 1;
            }
        }
        return Some(summary);
    }
    if doc["extensions"].get("VRM").is_some() {
        summary.version = "0.x";
        let meshes: Vec<usize> = target_index.keys().copied().collect();
        let binds = |channels: &[(usize, f32)]| -> Vec<Value> {
            meshes
                .iter()
                .flat_map(|&m| {
                    channels.iter().map(move |&(c, w)| {
                        json!({"mesh": m, "index": target_index[&m][c], "weight": 100.0 * w})
                    })
                })
                .collect()
        };
        let master = &mut doc["extensions"]["VRM"]["blendShapeMaster"];
        if !master["blendShapeGroups"].is_array() {
            master["blendShapeGroups"] = json!([]);
        }
        let groups = master["blendShapeGroups"]
            .as_array_mut()
            .expect("made an array above");
        let taken = |groups: &[Value], preset: &str, name: &str| {
            groups.iter().any(|g| {
                let p = g["presetName"].as_str().unwrap_or("unknown");
                (p != "unknown" && p == preset)
                    || (p == "unknown"
                        && g["name"]
                            .as_str()
                            .is_some_and(|n| n.eq_ignore_ascii_case(name)))
            })
        };
        for preset in &presets {
            let preset_name = preset.name_0x.unwrap_or("unknown");
            let mut display: String = preset.name.to_owned();
            if let Some(first) = display.get_mut(0..1) {
                first.make_ascii_uppercase();
            }
            if taken(groups, preset_name, &display) {
                summary.presets_kept.push(preset.name.to_owned());
                continue;
            }
            match &preset.binds {
                Ok(channels) => {
                    groups.push(json!({
                        "name": display, "presetName": preset_name, "binds": binds(channels),
                        "materialValues": [], "isBinary": false,
                    }));
                    summary.presets_added.push(preset.name.to_owned());
                }
                Err(e) => summary
                    .presets_missing
                    .push((preset.name.to_owned(), e.name.clone())),
            }
        }
        for (name, c) in &perfect_sync {
            if !taken(groups, "unknown", name) {
                groups.push(json!({
                    "name": name, "presetName": "unknown", "binds": binds(&[(*c, 1.0)]),
                    "materialValues": [], "isBinary": false,
                }));
                summary.custom_added += 1;
            }
        }
        return Some(summary);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arkit_names() -> Vec<String> {
        movemap_core::arkit::ARKIT_SHAPES
            .iter()
            .map(|k| k.arkit_name())
            .filter(|n| n != "tongueOut")
            .collect()
    }

    #[test]
    fn vrm_1_presets_and_perfect_sync_are_bound_and_the_avatars_own_kept() {
        let names = arkit_names();
        // Mesh 0 had 2 targets before; mesh 1 got the new ones from 0.
        let index: BTreeMap<usize, Vec<usize>> = [
            (0, (2..2 + names.len()).collect()),
            (1, (0..names.len()).collect()),
        ]
        .into();
        let mut doc = json!({
            "nodes": [{"mesh": 0}, {"mesh": 1}, {"name": "no mesh"}],
            "extensions": {"VRMC_vrm": {"specVersion": "1.0", "expressions": {"preset": {
                "happy": {"morphTargetBinds": [{"node": 0, "index": 0, "weight": 1.0}]},
            }}}},
        });
        let summary = add_expressions(&mut doc, &names, &index).expect("a VRM");
        assert_eq!(summary.version, "1.0");
        assert_eq!(summary.presets_kept, ["happy"]);
        assert_eq!(summary.presets_added.len(), 17);
        assert_eq!(summary.custom_added, 51);
        let expressions = &doc["extensions"]["VRMC_vrm"]["expressions"];
        assert_eq!(
            expressions["preset"]["happy"]["morphTargetBinds"]
                .as_array()
                .map(Vec::len),
            Some(1)
        );
        // blinkLeft: eyeBlinkLeft on both nodes, each at its mesh's index.
        let blink = &expressions["preset"]["blinkLeft"]["morphTargetBinds"];
        let c = names
            .iter()
            .position(|n| n == "eyeBlinkLeft")
            .expect("name");
        assert_eq!(
            blink,
            &json!([{"node": 0, "index": 2 + c, "weight": 1.0}, {"node": 1, "index": c, "weight": 1.0}])
        );
        assert_eq!(
            expressions["custom"]["JawOpen"]["morphTargetBinds"]
                .as_array()
                .map(Vec::len),
            Some(2)
        );
        assert!(
            expressions["custom"].get("TongueOut").is_none(),
            "no tongueOut target"
        );
        assert_eq!(
            expressions["preset"]["neutral"]["morphTargetBinds"],
            json!([])
        );
    }

    #[test]
    fn vrm_0_groups_use_mesh_indices_and_weights_to_100() {
        let names = arkit_names();
        let index: BTreeMap<usize, Vec<usize>> = [(3, (0..names.len()).collect())].into();
        let mut doc = json!({
            "nodes": [{"mesh": 3}],
            "extensions": {"VRM": {"blendShapeMaster": {"blendShapeGroups": [
                {"name": "Joy", "presetName": "joy", "binds": []},
                {"name": "EyeBlinkLeft", "presetName": "unknown", "binds": []},
            ]}}},
        });
        let summary = add_expressions(&mut doc, &names, &index).expect("a VRM");
        assert_eq!(summary.version, "0.x");
        assert_eq!(summary.presets_kept, ["happy"]);
        assert_eq!(summary.custom_added, 50, "EyeBlinkLeft was there");
        let groups = doc["extensions"]["VRM"]["blendShapeMaster"]["blendShapeGroups"]
            .as_array()
            .expect("groups");
        let group = |preset: &str| {
            groups
                .iter()
                .find(|g| g["presetName"] == preset)
                .expect(preset)
        };
        let c = names.iter().position(|n| n == "jawOpen").expect("jawOpen");
        assert_eq!(
            group("a")["binds"],
            json!([{"mesh": 3, "index": c, "weight": 80.0}])
        );
        let surprised = groups
            .iter()
            .find(|g| g["name"] == "Surprised")
            .expect("surprised");
        assert_eq!(
            surprised["presetName"], "unknown",
            "0.x has no surprised preset"
        );
        assert!(add_expressions(&mut json!({"nodes": []}), &names, &index).is_none());
    }
}
