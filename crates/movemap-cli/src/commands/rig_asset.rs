//! What `movemap rig` says of a character's VRM expressions (the character
//! itself is `movemap_io::character`).

/// One line on the VRM expressions bound.
pub fn vrm_line(vrm: &movemap_io::gltf::VrmExpressions) -> String {
    let mut line = format!(
        "VRM {} expressions: {} presets bound ({})",
        vrm.version,
        vrm.presets_added.len(),
        vrm.presets_added.join(", ")
    );
    if !vrm.presets_kept.is_empty() {
        line.push_str(&format!(
            "; kept as the avatar had them: {}",
            vrm.presets_kept.join(", ")
        ));
    }
    if !vrm.presets_missing.is_empty() {
        let missing: Vec<String> = vrm
            .presets_missing
            .iter()
            .map(|(p, c)| format!("{p} (no {c})"))
            .collect();
        line.push_str(&format!("; left out: {}", missing.join(", ")));
    }
    line.push_str(&format!(
        "; {} perfect-sync expressions (Unity's ARKit names)",
        vrm.custom_added
    ));
    line
}
