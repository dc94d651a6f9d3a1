//! Checks of the container before the `gltf` crate parses it.

use std::path::Path;

use serde_json::Value;

use crate::{FormatError, FormatResult};

/// Checks the container before the `gltf` crate parses it: a clear error for
/// bytes that are neither GLB nor JSON and for a GLB whose chunks do not fit
/// its length; then the required extensions and the accessor indices of
/// mesh primitives. Returns the bytes to hand the `gltf` crate (see
/// [`for_the_gltf_crate`]) and the document as the file has it.
pub(super) fn check_container<'b>(
    bytes: &'b [u8],
    path: &Path,
) -> FormatResult<(std::borrow::Cow<'b, [u8]>, Value)> {
    use ::gltf::binary::Error as GlbError;
    if bytes.starts_with(b"glTF") {
        // gltf 1.4.1 subtracts the 12-byte header from the declared length
        // unchecked (a panic with overflow checks; found by the fuzzer).
        if let Some(length) = bytes.get(8..12) {
            let length = u32::from_le_bytes([length[0], length[1], length[2], length[3]]);
            if length < 20 {
                return Err(FormatError::item(
                    path,
                    "GLB",
                    format!("header says the file is {length} bytes, less than a GLB header and JSON chunk header"),
                ));
            }
        }
        let glb = ::gltf::binary::Glb::from_slice(bytes).map_err(|error| {
            FormatError::item(
                path,
                "GLB",
                match error {
                    ::gltf::Error::Binary(GlbError::Length { length, length_read }) => format!(
                        "header says {length} bytes but the file has {length_read} (truncated?)"
                    ),
                    ::gltf::Error::Binary(GlbError::ChunkLength { ty, length, length_read }) => format!(
                        "{ty:?} chunk says {length} bytes but only {length_read} follow (truncated?)"
                    ),
                    ::gltf::Error::Binary(GlbError::Version(v)) => format!("version {v}; only glTF 2 is supported"),
                    other => other.to_string(),
                },
            )
        })?;
        let doc = check_primitive_accessors(&glb.json, path)?;
        let checked = for_the_gltf_crate(bytes, doc.clone(), glb.bin.as_deref(), path)?;
        return Ok((checked, doc));
    }
    let first = bytes.iter().find(|b| !b.is_ascii_whitespace());
    if first != Some(&b'{') && !bytes.starts_with(b"\xEF\xBB\xBF{") {
        return Err(FormatError::item(
            path,
            "document",
            "not glTF: neither a GLB (starting with `glTF`) nor a JSON object",
        ));
    }
    let doc = check_primitive_accessors(bytes, path)?;
    let checked = for_the_gltf_crate(bytes, doc.clone(), None, path)?;
    Ok((checked, doc))
}

/// Extensions movemap reads although the `gltf` crate does not know them:
/// `KHR_mesh_quantization` only allows integer (normalised or not) vertex
/// attributes, which movemap's accessor reader takes as it takes any
/// accessor, the dequantisation being the node transforms it applies;
/// `EXT_meshopt_compression` is decoded into its fallback buffers
/// (`meshopt.rs`) before anything reads them, `KHR_draco_mesh_compression`
/// into plain accessors (`draco.rs`).
const READ_HERE: [&str; 3] = [
    "KHR_mesh_quantization",
    super::meshopt::EXT_MESHOPT,
    super::draco::KHR_DRACO,
];

/// Extensions the file says it cannot be read without: unsupported is said
/// as such (the `gltf` crate calls it invalid glTF).
fn check_required_extensions(doc: &Value, path: &Path) -> FormatResult<()> {
    let required = doc["extensionsRequired"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .find(|name| !READ_HERE.contains(name));
    if let Some(name) = required {
        return Err(FormatError::unusable(
            path,
            format!("the file requires the glTF extension {name}, which movemap does not support"),
        ));
    }
    Ok(())
}

/// The file as the `gltf` crate is given it: `bytes` (its parsed JSON
/// `doc`, and for a GLB its BIN chunk `bin`) without the extensions movemap
/// reads itself ([`READ_HERE`]) in `extensionsUsed` and
/// `extensionsRequired`, which that crate would refuse (a GLB rebuilt around
/// the new JSON chunk); as it is where it names none.
pub(super) fn for_the_gltf_crate<'b>(
    bytes: &'b [u8],
    mut doc: Value,
    bin: Option<&[u8]>,
    path: &Path,
) -> FormatResult<std::borrow::Cow<'b, [u8]>> {
    use std::borrow::Cow;
    let mut changed = false;
    for list in ["extensionsUsed", "extensionsRequired"] {
        if let Some(names) = doc.get_mut(list).and_then(Value::as_array_mut) {
            let before = names.len();
            names.retain(|n| !n.as_str().is_some_and(|n| READ_HERE.contains(&n)));
            changed |= names.len() != before;
        }
    }
    if !changed {
        return Ok(Cow::Borrowed(bytes));
    }
    let mut json =
        serde_json::to_vec(&doc).map_err(|e| FormatError::item(path, "document", e.to_string()))?;
    if !bytes.starts_with(b"glTF") {
        return Ok(Cow::Owned(json));
    }
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let bin = bin.unwrap_or_default();
    let padded = bin.len().next_multiple_of(4);
    let mut out = Vec::with_capacity(28 + json.len() + padded);
    super::write::write_glb_head(&json, padded, &mut out, path)?;
    out.extend_from_slice(bin);
    out.resize(out.len() + padded - bin.len(), 0);
    Ok(Cow::Owned(out))
}

/// Accessor indices in mesh primitives, checked before the `gltf` crate sees
/// the document: its validation of POSITION's min/max indexes the accessor
/// list before checking the index, and panics on a bad one (gltf-json 1.4.1;
/// found by the fuzzer, `fuzz/regressions/crash-gltf-json-position-index.glb`).
pub(super) fn check_primitive_accessors(json: &[u8], path: &Path) -> FormatResult<Value> {
    // Refuse what we cannot parse rather than pass it on: the gltf crate
    // accepts JSON with invalid UTF-8, which glTF forbids (found by the fuzzer).
    let doc = serde_json::from_slice::<Value>(json)
        .map_err(|e| FormatError::item(path, "document", format!("not valid glTF JSON: {e}")))?;
    check_required_extensions(&doc, path)?;
    let accessors = doc["accessors"].as_array().map_or(0, Vec::len);
    let check = |value: &Value, item: String| -> FormatResult<()> {
        match value.as_u64() {
            Some(i) if (i as usize) < accessors => Ok(()),
            _ => Err(FormatError::item(
                path,
                item,
                format!("{value} is not an accessor index (the file has {accessors} accessors)"),
            )),
        }
    };
    for (m, mesh) in doc["meshes"].as_array().into_iter().flatten().enumerate() {
        for (p, primitive) in mesh["primitives"]
            .as_array()
            .into_iter()
            .flatten()
            .enumerate()
        {
            let at = format!("meshes[{m}].primitives[{p}]");
            for (name, value) in primitive["attributes"].as_object().into_iter().flatten() {
                check(value, format!("{at}.attributes.{name}"))?;
            }
            if !primitive["indices"].is_null() {
                check(&primitive["indices"], format!("{at}.indices"))?;
            }
            for (t, target) in primitive["targets"]
                .as_array()
                .into_iter()
                .flatten()
                .enumerate()
            {
                for (name, value) in target.as_object().into_iter().flatten() {
                    check(value, format!("{at}.targets[{t}].{name}"))?;
                }
            }
        }
    }
    Ok(doc)
}
