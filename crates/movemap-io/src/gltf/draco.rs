//! `KHR_draco_mesh_compression`: a primitive whose geometry is a Draco
//! stream is decoded (`draco-core`, pure Rust, under [`limits`]) into plain
//! data before anything reads it: the decoded attributes and triangles go
//! into one new buffer, each gets a view, the primitive's accessors point at
//! them (in the component types the accessors declare; the indices as
//! `UNSIGNED_INT`), and the extension is removed from the primitives and the
//! document's lists, so the asset reads, and is written back, plain. The
//! decoded attributes get their own bounds (the file's are those of the
//! data before quantization), and one float set of skin weights is scaled
//! back to a sum of one (quantization leaves 1 − 1e-4). Morph
//! targets are never Draco-compressed (the extension leaves them as plain
//! accessors). A primitive whose accessors keep uncompressed fallback data
//! is read from that data.

use std::path::Path;

use draco_core::{DataType, DecodeLimits, DecoderBuffer, FaceIndex, MeshDecoder};
use serde_json::{json, Value};

use super::buffers::Buffers;
use crate::{FormatError, FormatResult};

/// The extension's name.
pub(super) const KHR_DRACO: &str = "KHR_draco_mesh_compression";

/// What one primitive's stream may decode to: far above any face model
/// (a 2 M-vertex scan is 2 M points), far below what would exhaust memory.
fn limits() -> DecodeLimits {
    DecodeLimits::default()
        .with_max_points(16_000_000)
        .with_max_faces(32_000_000)
        .with_max_decoded_bytes(1 << 30)
}

/// The largest value of an integer component type, for normalisation.
fn integer_max(component_type: u64) -> Option<f64> {
    match component_type {
        5120 => Some(127.0),
        5121 => Some(255.0),
        5122 => Some(32767.0),
        5123 => Some(65535.0),
        5125 => Some(4_294_967_295.0),
        _ => None,
    }
}

fn draco_max(ty: DataType) -> Option<f64> {
    match ty {
        DataType::Int8 => Some(127.0),
        DataType::Uint8 => Some(255.0),
        DataType::Int16 => Some(32767.0),
        DataType::Uint16 => Some(65535.0),
        DataType::Int32 => Some(2_147_483_647.0),
        DataType::Uint32 => Some(4_294_967_295.0),
        _ => None,
    }
}

fn components_of(ty: &str) -> Option<usize> {
    match ty {
        "SCALAR" => Some(1),
        "VEC2" => Some(2),
        "VEC3" => Some(3),
        "VEC4" => Some(4),
        _ => None,
    }
}

/// `value` written as one component of `component_type` (little endian);
/// returns the value as stored.
fn push_component(out: &mut Vec<u8>, component_type: u64, value: f64) -> f64 {
    let clamped = |lo: f64, hi: f64| value.round().clamp(lo, hi);
    match component_type {
        5120 => {
            let v = clamped(-128.0, 127.0);
            out.push(v as i8 as u8);
            v
        }
        5121 => {
            let v = clamped(0.0, 255.0);
            out.push(v as u8);
            v
        }
        5122 => {
            let v = clamped(-32768.0, 32767.0);
            out.extend_from_slice(&(v as i16).to_le_bytes());
            v
        }
        5123 => {
            let v = clamped(0.0, 65535.0);
            out.extend_from_slice(&(v as u16).to_le_bytes());
            v
        }
        5125 => {
            let v = clamped(0.0, 4_294_967_295.0);
            out.extend_from_slice(&(v as u32).to_le_bytes());
            v
        }
        _ => {
            let v = value as f32;
            out.extend_from_slice(&v.to_le_bytes());
            f64::from(v)
        }
    }
}

/// Removes `name` from the document's `extensionsUsed` and
/// `extensionsRequired` (each list dropped once empty).
fn remove_from_lists(doc: &mut Value, name: &str) {
    for list in ["extensionsUsed", "extensionsRequired"] {
        let emptied = doc
            .get_mut(list)
            .and_then(Value::as_array_mut)
            .is_some_and(|names| {
                names.retain(|n| n.as_str() != Some(name));
                names.is_empty()
            });
        if emptied {
            if let Some(object) = doc.as_object_mut() {
                object.remove(list);
            }
        }
    }
}

/// Decodes every Draco-compressed primitive of `doc` into plain data (see
/// the module's documentation): the decoded bytes are a new buffer pushed
/// onto `buffers` and `doc.buffers`. Returns whether any accessor changed,
/// in which case the document must be parsed again.
///
/// # Errors
/// A stream that does not decode or decodes past [`limits`], an attribute
/// the stream lacks, an accessor whose count or type does not fit what was
/// decoded, a triangle naming a point the stream does not have.
pub(super) fn decode_primitives(
    doc: &mut Value,
    buffers: &mut Buffers,
    path: &Path,
) -> FormatResult<bool> {
    let mut data: Vec<u8> = Vec::new();
    let mut new_views: Vec<Value> = Vec::new();
    let view_base = doc["bufferViews"].as_array().map_or(0, Vec::len);
    let buffer_index = buffers.0.len();
    let mut changed = false;
    let meshes = doc["meshes"].as_array().map_or(0, Vec::len);
    for m in 0..meshes {
        let primitives = doc["meshes"][m]["primitives"]
            .as_array()
            .map_or(0, Vec::len);
        for p in 0..primitives {
            let Some(ext) = doc["meshes"][m]["primitives"][p]["extensions"]
                .get(KHR_DRACO)
                .cloned()
            else {
                continue;
            };
            let item = format!("meshes[{m}].primitives[{p}].extensions.{KHR_DRACO}");
            let primitive = doc["meshes"][m]["primitives"][p].clone();
            let accessor_of = |name: &str| primitive["attributes"][name].as_u64();
            let has_fallback = ext["attributes"]
                .as_object()
                .into_iter()
                .flatten()
                .filter_map(|(name, _)| accessor_of(name))
                .all(|a| !doc["accessors"][a as usize]["bufferView"].is_null());
            if !has_fallback {
                decode_one(
                    doc,
                    buffers,
                    &ext,
                    &primitive,
                    &item,
                    (buffer_index, view_base),
                    &mut data,
                    &mut new_views,
                    path,
                )?;
                changed = true;
            }
            let prim = &mut doc["meshes"][m]["primitives"][p];
            if let Some(extensions) = prim["extensions"].as_object_mut() {
                extensions.remove(KHR_DRACO);
                if extensions.is_empty() {
                    if let Some(object) = prim.as_object_mut() {
                        object.remove("extensions");
                    }
                }
            }
        }
    }
    remove_from_lists(doc, KHR_DRACO);
    if changed {
        if !doc["bufferViews"].is_array() {
            doc["bufferViews"] = json!([]);
        }
        doc["bufferViews"]
            .as_array_mut()
            .expect("made an array above")
            .extend(new_views);
        if !doc["buffers"].is_array() {
            doc["buffers"] = json!([]);
        }
        doc["buffers"]
            .as_array_mut()
            .expect("made an array above")
            .push(json!({"byteLength": data.len()}));
        buffers.0.push(data);
    }
    Ok(changed)
}

/// Decodes one primitive's stream into `data` (new views in `views`, the
/// first of which will be `view_base + views.len()`), pointing its
/// accessors at them.
#[allow(clippy::too_many_arguments)]
fn decode_one(
    doc: &mut Value,
    buffers: &Buffers,
    ext: &Value,
    primitive: &Value,
    item: &str,
    (buffer_index, view_base): (usize, usize),
    data: &mut Vec<u8>,
    views: &mut Vec<Value>,
    path: &Path,
) -> FormatResult<()> {
    let bad = |what: String| FormatError::item(path, item, what);
    let view = ext["bufferView"]
        .as_u64()
        .ok_or_else(|| bad("has no bufferView".into()))? as usize;
    let view_json = &doc["bufferViews"][view];
    let buffer = view_json["buffer"].as_u64().unwrap_or(u64::MAX) as usize;
    let offset = view_json["byteOffset"].as_u64().unwrap_or(0) as usize;
    let length = view_json["byteLength"].as_u64().unwrap_or(0) as usize;
    let stream = buffers
        .0
        .get(buffer)
        .and_then(|b| b.get(offset..offset.checked_add(length)?))
        .ok_or_else(|| bad(format!("bufferViews[{view}] lies outside its buffer")))?;
    let mut mesh = draco_core::Mesh::new();
    MeshDecoder::new()
        .decode(
            &mut DecoderBuffer::new(stream).with_limits(limits()),
            &mut mesh,
        )
        .map_err(|e| bad(format!("the Draco stream does not decode: {e}")))?;
    let points = mesh.num_points();
    let mut new_view = |bytes: Vec<u8>, stride: Option<usize>, target: u32| -> usize {
        data.resize(data.len().next_multiple_of(4), 0);
        let mut view = json!({
            "buffer": buffer_index,
            "byteOffset": data.len(),
            "byteLength": bytes.len(),
            "target": target,
        });
        if let Some(stride) = stride {
            view["byteStride"] = json!(stride);
        }
        data.extend_from_slice(&bytes);
        views.push(view);
        view_base + views.len() - 1
    };
    for (name, id) in ext["attributes"].as_object().into_iter().flatten() {
        let at = format!("{item}.attributes.{name}");
        let Some(accessor) = primitive["attributes"][name].as_u64() else {
            return Err(FormatError::item(
                path,
                at,
                "names an attribute the primitive does not have",
            ));
        };
        let attribute = id
            .as_u64()
            .and_then(|id| mesh.attribute_by_unique_id(u32::try_from(id).ok()?))
            .ok_or_else(|| {
                FormatError::item(path, &at, format!("the stream has no attribute {id}"))
            })?;
        let json_accessor = &doc["accessors"][accessor as usize];
        let component_type = json_accessor["componentType"].as_u64().unwrap_or(0);
        let Some(components) = json_accessor["type"].as_str().and_then(components_of) else {
            return Err(FormatError::item(
                path,
                format!("accessors[{accessor}]"),
                "has no vector type",
            ));
        };
        let count = json_accessor["count"].as_u64().unwrap_or(0) as usize;
        if count != points {
            return Err(FormatError::item(
                path,
                format!("accessors[{accessor}]"),
                format!("counts {count} elements but the Draco stream decodes {points} points"),
            ));
        }
        let normalized = json_accessor["normalized"].as_bool().unwrap_or(false);
        let mut values = attribute.read_f32s(points, components);
        // Quantized skin weights no longer sum to one (1 − 1e-4 seen, which
        // glTF calls invalid): one float set is scaled back to a sum of one.
        let single_weights = name == "WEIGHTS_0"
            && component_type == 5126
            && primitive["attributes"].get("WEIGHTS_1").is_none();
        if single_weights {
            for weights in values.chunks_exact_mut(components) {
                let sum: f32 = weights.iter().sum();
                if sum > 0.0 {
                    weights.iter_mut().for_each(|w| *w /= sum);
                }
            }
        }
        // Normalised integers the stream holds, as floats the accessor wants.
        let from_stream = match (component_type, attribute.normalized()) {
            (5126, true) => draco_max(attribute.data_type()).map_or(1.0, |m| 1.0 / m),
            _ => 1.0,
        };
        // Floats the stream holds, as normalised integers the accessor wants.
        let to_accessor = match (integer_max(component_type), normalized) {
            (Some(max), true) if draco_max(attribute.data_type()).is_none() => max,
            _ => 1.0,
        };
        let size = integer_max(component_type).map_or(4, |max| match max as u64 {
            127 | 255 => 1,
            32767 | 65535 => 2,
            _ => 4,
        });
        let element = size * components;
        let stride = element.next_multiple_of(4);
        let mut bytes = Vec::with_capacity(points * stride);
        let mut lo = vec![f64::INFINITY; components];
        let mut hi = vec![f64::NEG_INFINITY; components];
        for value in values.chunks_exact(components) {
            for (c, v) in value.iter().enumerate() {
                let stored = push_component(
                    &mut bytes,
                    component_type,
                    f64::from(*v) * from_stream * to_accessor,
                );
                lo[c] = lo[c].min(stored);
                hi[c] = hi[c].max(stored);
            }
            bytes.resize(bytes.len() + stride - element, 0);
        }
        let index = new_view(bytes, (stride != element).then_some(stride), 34962);
        let accessor = &mut doc["accessors"][accessor as usize];
        accessor["bufferView"] = json!(index);
        if let Some(object) = accessor.as_object_mut() {
            object.remove("byteOffset");
        }
        // The bounds of what was decoded (the file's are those of the data
        // before quantization); POSITION must have them.
        if points > 0 && (name == "POSITION" || !accessor["min"].is_null()) {
            accessor["min"] = json!(lo);
            accessor["max"] = json!(hi);
        }
    }
    let faces = mesh.num_faces();
    let mut bytes = Vec::with_capacity(faces * 12);
    for f in 0..faces {
        for point in mesh.face(FaceIndex(f as u32)) {
            if point.0 as usize >= points {
                return Err(bad(format!(
                    "triangle {f} names point {} of {points}",
                    point.0
                )));
            }
            bytes.extend_from_slice(&point.0.to_le_bytes());
        }
    }
    let index = new_view(bytes, None, 34963);
    let Some(a) = primitive["indices"].as_u64() else {
        return Err(bad("the primitive has no indices accessor".into()));
    };
    let accessor = &mut doc["accessors"][a as usize];
    accessor["bufferView"] = json!(index);
    accessor["componentType"] = json!(5125);
    accessor["count"] = json!(faces * 3);
    accessor["type"] = json!("SCALAR");
    if let Some(object) = accessor.as_object_mut() {
        for stale in ["byteOffset", "min", "max", "normalized"] {
            object.remove(stale);
        }
    }
    Ok(())
}

/// Whether any primitive of `doc` is Draco-compressed.
pub(super) fn uses_draco(doc: &Value) -> bool {
    doc["meshes"].as_array().into_iter().flatten().any(|mesh| {
        mesh["primitives"]
            .as_array()
            .into_iter()
            .flatten()
            .any(|p| p["extensions"].get(KHR_DRACO).is_some())
    })
}

/// The file as the `gltf` crate is first given it where it holds Draco
/// primitives: its buffers alone (the crate refuses accessors whose data is
/// still compressed), enough to load them; `checked` is what
/// [`super::container::check_container`] returned, `doc` the document.
pub(super) fn buffers_only(checked: &[u8], doc: &Value, path: &Path) -> FormatResult<Vec<u8>> {
    let mut only = json!({"asset": doc["asset"]});
    if !doc["buffers"].is_null() {
        only["buffers"] = doc["buffers"].clone();
    }
    let mut json = serde_json::to_vec(&only)
        .map_err(|e| FormatError::item(path, "document", e.to_string()))?;
    if !checked.starts_with(b"glTF") {
        return Ok(json);
    }
    let glb = ::gltf::binary::Glb::from_slice(checked)
        .map_err(|e| FormatError::item(path, "GLB", e.to_string()))?;
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let bin = glb.bin.as_deref().unwrap_or_default();
    let padded = bin.len().next_multiple_of(4);
    let mut out = Vec::with_capacity(28 + json.len() + padded);
    super::write::write_glb_head(&json, padded, &mut out, path)?;
    out.extend_from_slice(bin);
    out.resize(out.len() + padded - bin.len(), 0);
    Ok(out)
}

/// `doc` and `buffers` with every Draco primitive decoded
/// ([`decode_primitives`]), and the `gltf` crate's view of the document as
/// it now is.
///
/// # Errors
/// [`decode_primitives`]' errors; the decoded document refused by the
/// `gltf` crate.
pub(super) fn decoded(
    doc: &mut Value,
    buffers: &mut Buffers,
    path: &Path,
) -> FormatResult<::gltf::Document> {
    decode_primitives(doc, buffers, path)?;
    let json =
        serde_json::to_vec(doc).map_err(|e| FormatError::item(path, "document", e.to_string()))?;
    let bytes = super::container::for_the_gltf_crate(&json, doc.clone(), None, path)?;
    let gltf = ::gltf::Gltf::from_slice(&bytes).map_err(|e| {
        FormatError::item(path, "document", format!("after decoding {KHR_DRACO}: {e}"))
    })?;
    Ok(gltf.document)
}
