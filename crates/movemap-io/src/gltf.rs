//! glTF 2.0 (`.gltf` and `.glb`): reader and GLB writer with morph targets.
//!
//! Read: every mesh primitive of the default scene (or of every mesh when the
//! file has no scene), with node transforms applied; triangle lists, strips
//! and fans, indexed or not; `POSITION`, `NORMAL`, `TEXCOORD_0` (float or
//! normalised integers); morph targets, dense or sparse, named by
//! `mesh.extras.targetNames`. Buffers come from the GLB's BIN chunk, from
//! `data:` URIs, or from files inside the glTF file's own folder; any other
//! URI (absolute, `..`, a URL) is refused.
//!
//! Written: one GLB, one mesh with one triangle primitive. The first N
//! vertices are the mesh's N vertices in order; copies made where texture
//! coordinates or normals differ between corners of one vertex (UV seams)
//! follow, and `mesh.extras.movemap.seamCopySource` gives each copy's source
//! vertex. Polygon sizes, groups, materials and the unit are kept in
//! `mesh.extras.movemap` too, so that reading the file back gives the same
//! polygons and vertex order. Morph targets are stored sparse when that is
//! smaller. Texture coordinates are stored with v flipped (glTF's v points
//! down), which can change the last bit of a v coordinate.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Component, Path};

use ::gltf::accessor::{DataType, Dimensions};
use ::gltf::mesh::Mode;
use movemap_core::glam::{Mat3, Mat4, Vec2, Vec3};
use movemap_core::{CornerAttribute, FaceLabels, LengthUnit, Mesh, MeshParts, MorphTarget};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use crate::{FormatError, FormatResult};

/// Label runs: `runs[k] = [label, count]` assigns `label` to the next `count` faces.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
struct LabelRuns {
    names: Vec<String>,
    runs: Vec<[u32; 2]>,
}

/// What movemap keeps in `mesh.extras.movemap`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "camelCase")]
struct MovemapExtras {
    version: u32,
    unit: Option<String>,
    /// Vertices of the source mesh; those past it are seam copies.
    vertex_count: usize,
    #[serde(default)]
    seam_copy_source: Vec<u32>,
    /// Runs `[corners, count]` of polygon sizes, in face order.
    #[serde(default)]
    face_sizes: Vec<[u32; 2]>,
    #[serde(default)]
    groups: Option<LabelRuns>,
    #[serde(default)]
    materials: Option<LabelRuns>,
}

fn runs_of(values: impl IntoIterator<Item = u32>) -> Vec<[u32; 2]> {
    let mut runs: Vec<[u32; 2]> = Vec::new();
    for v in values {
        match runs.last_mut() {
            Some([last, count]) if *last == v => *count += 1,
            _ => runs.push([v, 1]),
        }
    }
    runs
}

fn expand_runs(runs: &[[u32; 2]], total: usize) -> Option<Vec<u32>> {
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

fn label_runs(labels: &FaceLabels) -> Option<LabelRuns> {
    (!labels.is_empty()).then(|| LabelRuns {
        names: labels.names.clone(),
        runs: runs_of(labels.of_face.iter().copied()),
    })
}

// ---------------------------------------------------------------- reading

/// Decoded buffers of a document.
struct Buffers(Vec<Vec<u8>>);

fn percent_decode(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

fn decode_data_uri(uri: &str) -> Option<Vec<u8>> {
    use base64::Engine as _;
    let rest = uri.strip_prefix("data:")?;
    let (header, data) = rest.split_once(',')?;
    if !header.ends_with(";base64") {
        return None;
    }
    base64::engine::general_purpose::STANDARD.decode(data).ok()
}

fn load_external(
    uri: &str,
    item: &str,
    path: &Path,
    base_dir: Option<&Path>,
) -> FormatResult<Vec<u8>> {
    let refuse = |why: &str| FormatError::item(path, item, format!("URI {uri:?} {why}"));
    let Some(base_dir) = base_dir else {
        return Err(refuse("is an external file, which is not allowed here"));
    };
    let decoded =
        percent_decode(uri).ok_or_else(|| refuse("is not valid percent-encoded UTF-8"))?;
    if decoded.contains(':') || decoded.starts_with('/') || decoded.starts_with('\\') {
        return Err(refuse(
            "is absolute or a URL; only files beside the glTF file can be read",
        ));
    }
    let relative = Path::new(&decoded);
    if relative
        .components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
        || decoded.contains('\\')
    {
        return Err(refuse("leaves the folder of the glTF file"));
    }
    let full = base_dir.join(relative);
    let (Ok(canonical), Ok(canonical_base)) = (full.canonicalize(), base_dir.canonicalize()) else {
        return Err(refuse("names a file that cannot be found"));
    };
    if !canonical.starts_with(&canonical_base) {
        return Err(refuse(
            "leaves the folder of the glTF file (through a link)",
        ));
    }
    std::fs::read(&canonical).map_err(|e| FormatError::io(&canonical, e))
}

fn load_buffers(
    document: &::gltf::Document,
    blob: Option<Vec<u8>>,
    path: &Path,
    base_dir: Option<&Path>,
) -> FormatResult<Buffers> {
    let mut blob = blob;
    let mut out = Vec::new();
    for buffer in document.buffers() {
        let item = format!("buffers[{}]", buffer.index());
        let data = match buffer.source() {
            ::gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                FormatError::item(path, &item, "refers to a GLB BIN chunk that is missing")
            })?,
            ::gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => decode_data_uri(uri)
                .ok_or_else(|| FormatError::item(path, &item, "data URI is not base64 data"))?,
            ::gltf::buffer::Source::Uri(uri) => load_external(uri, &item, path, base_dir)?,
        };
        if data.len() < buffer.length() {
            return Err(FormatError::item(
                path,
                &item,
                format!(
                    "declares {} bytes but holds {}",
                    buffer.length(),
                    data.len()
                ),
            ));
        }
        out.push(data);
    }
    Ok(Buffers(out))
}

/// The bytes of a buffer view, checked against its buffer.
fn view_bytes<'b>(
    view: &::gltf::buffer::View,
    buffers: &'b Buffers,
    path: &Path,
) -> FormatResult<&'b [u8]> {
    let item = format!("bufferViews[{}]", view.index());
    let buffer = buffers
        .0
        .get(view.buffer().index())
        .ok_or_else(|| FormatError::item(path, &item, "buffer is missing"))?;
    let end = view.offset().checked_add(view.length());
    end.and_then(|end| buffer.get(view.offset()..end))
        .ok_or_else(|| {
            FormatError::item(
                path,
                &item,
                format!(
                    "bytes {}..{} lie outside its buffer of {} bytes",
                    view.offset(),
                    view.offset() as u128 + view.length() as u128,
                    buffer.len()
                ),
            )
        })
}

fn component(bytes: &[u8], ty: DataType, normalized: bool) -> f64 {
    let raw = match ty {
        DataType::I8 => bytes[0] as i8 as f64,
        DataType::U8 => bytes[0] as f64,
        DataType::I16 => i16::from_le_bytes([bytes[0], bytes[1]]) as f64,
        DataType::U16 => u16::from_le_bytes([bytes[0], bytes[1]]) as f64,
        DataType::U32 => u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64,
        DataType::F32 => f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64,
    };
    if !normalized {
        return raw;
    }
    match ty {
        DataType::I8 => (raw / 127.0).max(-1.0),
        DataType::U8 => raw / 255.0,
        DataType::I16 => (raw / 32767.0).max(-1.0),
        DataType::U16 => raw / 65535.0,
        _ => raw,
    }
}

/// Reads `count × dims` components from `bytes` starting at `offset` with `stride`.
#[allow(clippy::too_many_arguments)]
fn read_strided(
    bytes: &[u8],
    offset: usize,
    stride: Option<usize>,
    count: usize,
    dims: usize,
    ty: DataType,
    normalized: bool,
    item: &str,
    path: &Path,
    out: &mut Vec<f64>,
) -> FormatResult<()> {
    let size = ty.size();
    let element = size * dims;
    let stride = stride.unwrap_or(element);
    if stride < element {
        return Err(FormatError::item(
            path,
            item,
            format!("byte stride {stride} is smaller than an element ({element} bytes)"),
        ));
    }
    if count == 0 {
        return Ok(());
    }
    let end = stride
        .checked_mul(count - 1)
        .and_then(|s| s.checked_add(element))
        .and_then(|s| s.checked_add(offset));
    if end.is_none_or(|end| end > bytes.len()) {
        return Err(FormatError::item(
            path,
            item,
            format!(
                "{count} elements of {element} bytes (stride {stride}) from offset {offset} do not fit in its buffer view of {} bytes",
                bytes.len()
            ),
        ));
    }
    out.reserve(count * dims);
    for i in 0..count {
        let start = offset + i * stride;
        for d in 0..dims {
            let at = start + d * size;
            out.push(component(&bytes[at..at + size], ty, normalized));
        }
    }
    Ok(())
}

/// Reads an accessor as `f64` components (exact for every glTF component
/// type), applying sparse substitution. `max_count` caps accessors without a
/// buffer view, whose size the file's bytes do not bound.
fn read_accessor(
    accessor: &::gltf::Accessor,
    buffers: &Buffers,
    dims_wanted: &[usize],
    max_count: usize,
    path: &Path,
) -> FormatResult<(Vec<f64>, usize)> {
    let item = format!("accessors[{}]", accessor.index());
    let dims = accessor.dimensions().multiplicity();
    if !dims_wanted.contains(&dims)
        || matches!(
            accessor.dimensions(),
            Dimensions::Mat2 | Dimensions::Mat3 | Dimensions::Mat4
        )
    {
        return Err(FormatError::item(
            path,
            &item,
            format!(
                "has {:?} elements; expected {dims_wanted:?} components",
                accessor.dimensions()
            ),
        ));
    }
    let count = accessor.count();
    let ty = accessor.data_type();
    let normalized = accessor.normalized();
    let mut values = Vec::new();
    match accessor.view() {
        Some(view) => {
            let bytes = view_bytes(&view, buffers, path)?;
            read_strided(
                bytes,
                accessor.offset(),
                view.stride(),
                count,
                dims,
                ty,
                normalized,
                &item,
                path,
                &mut values,
            )?;
        }
        None => {
            if count > max_count {
                return Err(FormatError::item(
                    path,
                    &item,
                    format!("has no buffer view and {count} elements, more than the {max_count} allowed here"),
                ));
            }
            values.resize(count * dims, 0.0);
        }
    }
    if let Some(sparse) = accessor.sparse() {
        let n = sparse.count();
        if n > count {
            return Err(FormatError::item(
                path,
                format!("{item}.sparse"),
                format!("replaces {n} elements of an accessor of {count}"),
            ));
        }
        let indices = sparse.indices();
        let index_type = match indices.index_type() {
            ::gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            ::gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            ::gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        let mut index_values = Vec::new();
        read_strided(
            view_bytes(&indices.view(), buffers, path)?,
            indices.offset(),
            None,
            n,
            1,
            index_type,
            false,
            &format!("{item}.sparse.indices"),
            path,
            &mut index_values,
        )?;
        let sparse_values_view = sparse.values().view();
        let mut sparse_values = Vec::new();
        read_strided(
            view_bytes(&sparse_values_view, buffers, path)?,
            sparse.values().offset(),
            None,
            n,
            dims,
            ty,
            normalized,
            &format!("{item}.sparse.values"),
            path,
            &mut sparse_values,
        )?;
        for (k, &index) in index_values.iter().enumerate() {
            let index = index as usize;
            if index >= count {
                return Err(FormatError::item(
                    path,
                    format!("{item}.sparse.indices"),
                    format!("index {index} is out of range ({count} elements)"),
                ));
            }
            values[index * dims..(index + 1) * dims]
                .copy_from_slice(&sparse_values[k * dims..(k + 1) * dims]);
        }
    }
    Ok((values, dims))
}

fn to_vec3s(values: &[f64]) -> Vec<Vec3> {
    values
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
        .collect()
}

fn read_extras(extras: &::gltf::json::Extras) -> (Option<Vec<String>>, Option<Value>) {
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

/// One primitive's data, in glTF vertex space.
struct Piece {
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    uvs: Option<Vec<Vec2>>,
    triangles: Vec<[u32; 3]>,
    targets: Vec<(String, Vec<Vec3>)>,
    movemap: Option<Value>,
    item: String,
}

fn read_primitive(
    mesh: &::gltf::Mesh,
    primitive: &::gltf::Primitive,
    world_from_node: Mat4,
    buffers: &Buffers,
    path: &Path,
) -> FormatResult<Piece> {
    let item = format!("meshes[{}].primitives[{}]", mesh.index(), primitive.index());
    let Some(position_accessor) = primitive.get(&::gltf::Semantic::Positions) else {
        return Err(FormatError::item(path, &item, "has no POSITION attribute"));
    };
    if position_accessor.view().is_none() && position_accessor.sparse().is_none() {
        return Err(FormatError::item(
            path,
            &item,
            "POSITION accessor has no data",
        ));
    }
    let (raw, _) = read_accessor(&position_accessor, buffers, &[3], 0, path)?;
    let mut positions = to_vec3s(&raw);
    let n = positions.len();
    let normals = match primitive.get(&::gltf::Semantic::Normals) {
        Some(a) => Some(to_vec3s(&read_accessor(&a, buffers, &[3], n, path)?.0)),
        None => None,
    };
    let uvs = match primitive.get(&::gltf::Semantic::TexCoords(0)) {
        Some(a) => Some(
            read_accessor(&a, buffers, &[2], n, path)?
                .0
                .chunks_exact(2)
                // glTF's v points down; movemap keeps OBJ's v up.
                .map(|c| Vec2::new(c[0] as f32, 1.0 - c[1] as f32))
                .collect::<Vec<_>>(),
        ),
        None => None,
    };
    for (what, len) in [
        ("NORMAL", normals.as_ref().map(Vec::len)),
        ("TEXCOORD_0", uvs.as_ref().map(Vec::len)),
    ] {
        if let Some(len) = len.filter(|&len| len != n) {
            return Err(FormatError::item(
                path,
                &item,
                format!("{what} has {len} elements but POSITION has {n}"),
            ));
        }
    }
    let indices: Vec<u32> = match primitive.indices() {
        Some(a) => {
            if a.data_type() == DataType::F32 || a.dimensions() != Dimensions::Scalar {
                return Err(FormatError::item(
                    path,
                    format!("accessors[{}]", a.index()),
                    "indices must be unsigned integer scalars",
                ));
            }
            let (values, _) = read_accessor(&a, buffers, &[1], 0, path)?;
            let mut out = Vec::with_capacity(values.len());
            for v in values {
                if v < 0.0 || v >= n as f64 {
                    return Err(FormatError::item(
                        path,
                        format!("accessors[{}]", a.index()),
                        format!("vertex index {v} is out of range ({n} vertices)"),
                    ));
                }
                out.push(v as u32);
            }
            out
        }
        None => (0..n as u32).collect(),
    };
    let triangles: Vec<[u32; 3]> = match primitive.mode() {
        Mode::Triangles => indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect(),
        Mode::TriangleStrip => (2..indices.len())
            .map(|i| {
                if i % 2 == 0 {
                    [indices[i - 2], indices[i - 1], indices[i]]
                } else {
                    [indices[i - 1], indices[i - 2], indices[i]]
                }
            })
            .collect(),
        Mode::TriangleFan => (2..indices.len())
            .map(|i| [indices[0], indices[i - 1], indices[i]])
            .collect(),
        other => {
            return Err(FormatError::item(
                path,
                &item,
                format!("mode {other:?} has no faces; only triangles, strips and fans are read"),
            ))
        }
    };
    let (names, movemap) = read_extras(mesh.extras());
    let mut targets = Vec::new();
    for (t, target) in primitive.morph_targets().enumerate() {
        let deltas = match target.positions() {
            Some(a) => {
                let deltas = to_vec3s(&read_accessor(&a, buffers, &[3], n, path)?.0);
                if deltas.len() != n {
                    return Err(FormatError::item(
                        path,
                        format!("{item}.targets[{t}]"),
                        format!("POSITION has {} elements, expected {n}", deltas.len()),
                    ));
                }
                deltas
            }
            None => vec![Vec3::ZERO; n],
        };
        let name = names
            .as_ref()
            .and_then(|names| names.get(t).cloned())
            .unwrap_or_else(|| format!("target_{t}"));
        targets.push((name, deltas));
    }
    let mut normals = normals;
    if world_from_node != Mat4::IDENTITY {
        let linear = Mat3::from_mat4(world_from_node);
        let normal_matrix = linear.inverse().transpose();
        for p in &mut positions {
            *p = world_from_node.transform_point3(*p);
        }
        for (_, deltas) in &mut targets {
            for d in deltas.iter_mut() {
                *d = linear * *d;
            }
        }
        if let Some(normals) = &mut normals {
            for nrm in normals.iter_mut() {
                *nrm = (normal_matrix * *nrm).normalize_or_zero();
            }
        }
    }
    Ok(Piece {
        positions,
        normals,
        uvs,
        triangles,
        targets,
        movemap,
        item,
    })
}

fn collect_pieces(
    document: &::gltf::Document,
    buffers: &Buffers,
    path: &Path,
) -> FormatResult<Vec<Piece>> {
    let mut pieces = Vec::new();
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next());
    match scene {
        Some(scene) => {
            let mut stack: Vec<(::gltf::Node, Mat4, usize)> =
                scene.nodes().map(|n| (n, Mat4::IDENTITY, 0)).collect();
            stack.reverse();
            let mut visited = 0usize;
            while let Some((node, parent, depth)) = stack.pop() {
                visited += 1;
                if depth > 64 || visited > 100_000 {
                    return Err(FormatError::item(
                        path,
                        format!("nodes[{}]", node.index()),
                        "node hierarchy is too deep or has a cycle",
                    ));
                }
                let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
                if let Some(mesh) = node.mesh() {
                    for primitive in mesh.primitives() {
                        pieces.push(read_primitive(&mesh, &primitive, world, buffers, path)?);
                    }
                }
                let children: Vec<_> = node.children().collect();
                for child in children.into_iter().rev() {
                    stack.push((child, world, depth + 1));
                }
            }
        }
        None => {
            for mesh in document.meshes() {
                for primitive in mesh.primitives() {
                    pieces.push(read_primitive(
                        &mesh,
                        &primitive,
                        Mat4::IDENTITY,
                        buffers,
                        path,
                    )?);
                }
            }
        }
    }
    if pieces.is_empty() {
        return Err(FormatError::item(
            path,
            "meshes",
            "the file holds no mesh primitive",
        ));
    }
    Ok(pieces)
}

/// Checks the container before the `gltf` crate parses it: a clear error for
/// bytes that are neither GLB nor JSON and for a GLB whose chunks do not fit
/// its length; then the accessor indices of mesh primitives.
fn check_container(bytes: &[u8], path: &Path) -> FormatResult<()> {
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
        return check_primitive_accessors(&glb.json, path);
    }
    let first = bytes.iter().find(|b| !b.is_ascii_whitespace());
    if first != Some(&b'{') && !bytes.starts_with(b"\xEF\xBB\xBF{") {
        return Err(FormatError::item(
            path,
            "document",
            "not glTF: neither a GLB (starting with `glTF`) nor a JSON object",
        ));
    }
    check_primitive_accessors(bytes, path)
}

/// Accessor indices in mesh primitives, checked before the `gltf` crate sees
/// the document: its validation of POSITION's min/max indexes the accessor
/// list before checking the index, and panics on a bad one (gltf-json 1.4.1;
/// found by the fuzzer, `fuzz/regressions/crash-gltf-json-position-index.glb`).
fn check_primitive_accessors(json: &[u8], path: &Path) -> FormatResult<()> {
    // Refuse what we cannot parse rather than pass it on: the gltf crate
    // accepts JSON with invalid UTF-8, which glTF forbids (found by the fuzzer).
    let doc = serde_json::from_slice::<Value>(json)
        .map_err(|e| FormatError::item(path, "document", format!("not valid glTF JSON: {e}")))?;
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
    Ok(())
}

/// Rebuilds the source mesh from a single primitive written by [`write_glb`].
fn rebuild_from_movemap(piece: Piece, extras: MovemapExtras, path: &Path) -> FormatResult<Mesh> {
    let item = format!("{}: mesh.extras.movemap", piece.item);
    let bad = |why: String| FormatError::item(path, &item, why);
    let n = extras.vertex_count;
    let total = piece.positions.len();
    if n.checked_add(extras.seam_copy_source.len()) != Some(total) {
        return Err(bad(format!(
            "vertexCount {n} plus {} seam copies does not match the {total} vertices",
            extras.seam_copy_source.len()
        )));
    }
    let mut source_of: Vec<u32> = (0..n as u32).collect();
    for (k, &s) in extras.seam_copy_source.iter().enumerate() {
        if s as usize >= n || piece.positions[s as usize] != piece.positions[n + k] {
            return Err(bad(format!(
                "seam copy {} has an invalid source {s}",
                n + k
            )));
        }
        source_of.push(s);
    }
    // Check the runs against the triangles before expanding them, so that a
    // crafted run length cannot make us allocate.
    let mut triangle_total: u64 = 0;
    for &[size, count] in &extras.face_sizes {
        if size < 3 {
            return Err(bad(format!("faceSizes has a polygon of {size} corners")));
        }
        triangle_total =
            triangle_total.saturating_add((size as u64 - 2).saturating_mul(count as u64));
    }
    if triangle_total != piece.triangles.len() as u64 {
        return Err(bad(format!(
            "faceSizes describe {triangle_total} triangles, the primitive has {}",
            piece.triangles.len()
        )));
    }
    let face_count: usize = extras.face_sizes.iter().map(|r| r[1] as usize).sum();
    let sizes = expand_runs(&extras.face_sizes, face_count)
        .ok_or_else(|| bad("faceSizes is malformed".into()))?;
    let mut face_offsets = vec![0u32];
    let mut corner_gltf: Vec<u32> = Vec::with_capacity(piece.triangles.len() + 2 * sizes.len());
    let mut t = 0;
    for &size in &sizes {
        let fan = &piece.triangles[t..t + size as usize - 2];
        corner_gltf.extend_from_slice(&fan[0]);
        for k in 1..fan.len() {
            if fan[k][0] != fan[0][0] || fan[k][1] != fan[k - 1][2] {
                return Err(bad(format!(
                    "triangles {t}.. do not form the fan of a polygon"
                )));
            }
            corner_gltf.push(fan[k][2]);
        }
        t += fan.len();
        face_offsets.push(corner_gltf.len() as u32);
    }
    let labels = |runs: Option<LabelRuns>, what: &str| -> FormatResult<FaceLabels> {
        let Some(runs) = runs else {
            return Ok(FaceLabels::default());
        };
        let of_face = expand_runs(&runs.runs, face_count)
            .ok_or_else(|| bad(format!("{what} runs do not cover the {face_count} faces")))?;
        Ok(FaceLabels {
            names: runs.names,
            of_face,
        })
    };
    let groups = labels(extras.groups.clone(), "groups")?;
    let materials = labels(extras.materials.clone(), "materials")?;
    let unit = extras
        .unit
        .as_deref()
        .and_then(|u| u.parse().ok())
        .unwrap_or(LengthUnit::Metre);
    let corner_positions = corner_gltf.iter().map(|&v| source_of[v as usize]).collect();
    let mut positions = piece.positions;
    positions.truncate(n);
    fn attribute<T>(values: Option<Vec<T>>, corners: &[u32]) -> Option<CornerAttribute<T>> {
        values.map(|values| CornerAttribute {
            values,
            indices: corners.to_vec(),
        })
    }
    Mesh::new(MeshParts {
        positions,
        face_offsets,
        uvs: attribute(piece.uvs, &corner_gltf),
        normals: attribute(piece.normals, &corner_gltf),
        corner_positions,
        groups,
        materials,
        unit,
        morph_targets: piece
            .targets
            .into_iter()
            .map(|(name, mut position_deltas)| {
                position_deltas.truncate(n);
                MorphTarget {
                    name,
                    position_deltas,
                }
            })
            .collect(),
    })
    .map_err(|e| FormatError::mesh(path, e))
}

/// Joins primitives into one triangle mesh in glTF vertex order.
fn join_pieces(pieces: Vec<Piece>, path: &Path) -> FormatResult<Mesh> {
    let total: usize = pieces.iter().map(|p| p.positions.len()).sum();
    let all_uvs = pieces.iter().all(|p| p.uvs.is_some());
    let all_normals = pieces.iter().all(|p| p.normals.is_some());
    let mut target_names: Vec<String> = Vec::new();
    for piece in &pieces {
        for (name, _) in &piece.targets {
            if !target_names.contains(name) {
                target_names.push(name.clone());
            }
        }
    }
    let mut targets: Vec<MorphTarget> = target_names
        .iter()
        .map(|name| MorphTarget {
            name: name.clone(),
            position_deltas: Vec::with_capacity(total),
        })
        .collect();
    let mut parts = MeshParts {
        unit: LengthUnit::Metre,
        ..Default::default()
    };
    let mut uvs = Vec::new();
    let mut normals = Vec::new();
    for piece in pieces {
        let base = parts.positions.len() as u32;
        for tri in &piece.triangles {
            parts.corner_positions.extend(tri.iter().map(|&v| v + base));
            parts.face_offsets.push(parts.corner_positions.len() as u32);
        }
        let n = piece.positions.len();
        for target in &mut targets {
            match piece.targets.iter().find(|(name, _)| *name == target.name) {
                Some((_, deltas)) => target.position_deltas.extend_from_slice(deltas),
                None => target
                    .position_deltas
                    .extend(std::iter::repeat_n(Vec3::ZERO, n)),
            }
        }
        parts.positions.extend(piece.positions);
        uvs.extend(piece.uvs.unwrap_or_default());
        normals.extend(piece.normals.unwrap_or_default());
    }
    if !parts.face_offsets.is_empty() {
        parts.face_offsets.insert(0, 0);
    }
    if all_uvs {
        parts.uvs = Some(CornerAttribute::per_vertex(uvs, &parts.corner_positions));
    }
    if all_normals {
        parts.normals = Some(CornerAttribute::per_vertex(
            normals,
            &parts.corner_positions,
        ));
    }
    parts.morph_targets = targets;
    Mesh::new(parts).map_err(|e| FormatError::mesh(path, e))
}

/// Reads a `.gltf` or `.glb` file's bytes. External buffers are looked up in
/// `base_dir` (the file's folder); with `None`, only GLB and `data:` buffers
/// are allowed. `path` is used in error messages.
pub fn read_gltf(bytes: &[u8], path: &Path, base_dir: Option<&Path>) -> FormatResult<Mesh> {
    check_container(bytes, path)?;
    let gltf = ::gltf::Gltf::from_slice(bytes)
        .map_err(|e| FormatError::item(path, "document", e.to_string()))?;
    let buffers = load_buffers(&gltf.document, gltf.blob, path, base_dir)?;
    let mut pieces = collect_pieces(&gltf.document, &buffers, path)?;
    if pieces.len() == 1 {
        if let Some(value) = pieces[0].movemap.clone() {
            let extras: MovemapExtras = serde_json::from_value(value).map_err(|e| {
                FormatError::item(
                    path,
                    format!("{}: mesh.extras.movemap", pieces[0].item),
                    e.to_string(),
                )
            })?;
            let piece = pieces.remove(0);
            return rebuild_from_movemap(piece, extras, path);
        }
    }
    let unit = pieces
        .iter()
        .find_map(|p| p.movemap.as_ref()?.get("unit")?.as_str()?.parse().ok());
    let mut mesh = join_pieces(pieces, path)?;
    mesh.set_unit(unit.unwrap_or(LengthUnit::Metre));
    Ok(mesh)
}

// ---------------------------------------------------------------- writing

/// The GLB's vertices: the mesh's own, then seam copies.
struct SplitVertices {
    /// glTF vertex of every corner.
    vertex_of_corner: Vec<u32>,
    /// Source vertex of each copy past the mesh's vertex count.
    copy_source: Vec<u32>,
    uvs: Option<Vec<Vec2>>,
    normals: Option<Vec<Vec3>>,
}

fn split_seams(mesh: &Mesh) -> SplitVertices {
    let n = mesh.vertex_count();
    let corner_key = |c: usize| -> [u32; 5] {
        let mut key = [0u32; 5];
        if let Some(uvs) = mesh.uvs() {
            let t = uvs.values[uvs.indices[c] as usize];
            key[0] = t.x.to_bits();
            key[1] = t.y.to_bits();
        }
        if let Some(normals) = mesh.normals() {
            let v = normals.values[normals.indices[c] as usize];
            key[2] = v.x.to_bits();
            key[3] = v.y.to_bits();
            key[4] = v.z.to_bits();
        }
        key
    };
    let mut claimed: Vec<Option<[u32; 5]>> = vec![None; n];
    let mut copies: HashMap<(u32, [u32; 5]), u32> = HashMap::new();
    let mut copy_source = Vec::new();
    let mut vertex_of_corner = Vec::with_capacity(mesh.corner_count());
    let mut corner_of_vertex: Vec<usize> = vec![usize::MAX; n];
    for (c, &v) in mesh.corner_positions().iter().enumerate() {
        let key = corner_key(c);
        let slot = &mut claimed[v as usize];
        let out = match slot {
            None => {
                *slot = Some(key);
                corner_of_vertex[v as usize] = c;
                v
            }
            Some(existing) if *existing == key => v,
            Some(_) => *copies.entry((v, key)).or_insert_with(|| {
                copy_source.push(v);
                corner_of_vertex.push(c);
                (n + copy_source.len() - 1) as u32
            }),
        };
        vertex_of_corner.push(out);
    }
    let uvs = mesh.uvs().map(|a| {
        corner_of_vertex
            .iter()
            .map(|&c| {
                if c == usize::MAX {
                    Vec2::ZERO
                } else {
                    a.values[a.indices[c] as usize]
                }
            })
            .collect()
    });
    let normals = mesh.normals().map(|a| {
        corner_of_vertex
            .iter()
            .map(|&c| {
                if c == usize::MAX {
                    Vec3::Z
                } else {
                    a.values[a.indices[c] as usize]
                }
            })
            .collect()
    });
    SplitVertices {
        vertex_of_corner,
        copy_source,
        uvs,
        normals,
    }
}

/// Builds the BIN chunk and the JSON lists that describe it.
#[derive(Default)]
struct BinBuilder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;

impl BinBuilder {
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut view =
            json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()});
        if let Some(target) = target {
            view["target"] = json!(target);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(view);
        self.views.len() - 1
    }

    fn accessor(&mut self, accessor: Value) -> usize {
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    fn floats<const N: usize>(&mut self, values: &[[f32; N]], with_bounds: bool) -> usize {
        let bytes: Vec<u8> = values
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let view = self.view(&bytes, Some(ARRAY_BUFFER));
        let type_name = ["SCALAR", "VEC2", "VEC3", "VEC4"][N - 1];
        let mut accessor = json!({
            "bufferView": view, "componentType": FLOAT, "count": values.len(), "type": type_name,
        });
        if with_bounds {
            let (min, max) = bounds(values.iter().copied());
            accessor["min"] = json!(min);
            accessor["max"] = json!(max);
        }
        self.accessor(accessor)
    }

    /// A morph target's POSITION deltas: sparse when fewer than about 3/4 of
    /// the vertices move, dense otherwise.
    fn deltas(&mut self, deltas: &[[f32; 3]]) -> usize {
        let moved: Vec<u32> = deltas
            .iter()
            .enumerate()
            .filter(|(_, d)| d.iter().any(|c| c.to_bits() != 0))
            .map(|(i, _)| i as u32)
            .collect();
        if moved.len() * 16 >= deltas.len() * 12 {
            return self.floats(deltas, true);
        }
        // A sparse accessor needs at least one entry: store vertex 0 as is.
        let moved = if moved.is_empty() { vec![0] } else { moved };
        let (min, max) = bounds(
            moved
                .iter()
                .map(|&i| deltas[i as usize])
                .chain((moved.len() < deltas.len()).then_some([0.0; 3])),
        );
        let (index_bytes, index_type): (Vec<u8>, u32) = if deltas.len() <= u16::MAX as usize {
            (
                moved
                    .iter()
                    .flat_map(|&i| (i as u16).to_le_bytes())
                    .collect(),
                UNSIGNED_SHORT,
            )
        } else {
            (
                moved.iter().flat_map(|&i| i.to_le_bytes()).collect(),
                UNSIGNED_INT,
            )
        };
        let index_view = self.view(&index_bytes, None);
        let value_bytes: Vec<u8> = moved
            .iter()
            .flat_map(|&i| deltas[i as usize])
            .flat_map(f32::to_le_bytes)
            .collect();
        let value_view = self.view(&value_bytes, None);
        self.accessor(json!({
            "componentType": FLOAT, "count": deltas.len(), "type": "VEC3",
            "min": min, "max": max,
            "sparse": {
                "count": moved.len(),
                "indices": {"bufferView": index_view, "componentType": index_type},
                "values": {"bufferView": value_view},
            },
        }))
    }
}

fn bounds<const N: usize>(values: impl Iterator<Item = [f32; N]>) -> (Vec<f32>, Vec<f32>) {
    let mut min = [f32::INFINITY; N];
    let mut max = [f32::NEG_INFINITY; N];
    for v in values {
        for k in 0..N {
            min[k] = min[k].min(v[k]);
            max[k] = max[k].max(v[k]);
        }
    }
    (min.to_vec(), max.to_vec())
}

/// The JSON document and BIN chunk of a mesh.
fn build_document(
    mesh: &Mesh,
    name: &str,
    animation: Option<&MorphAnimation>,
    path: &Path,
) -> FormatResult<(Value, Vec<u8>)> {
    if mesh.face_count() == 0 {
        return Err(FormatError::item(
            path,
            "mesh",
            "has no faces; a glTF mesh needs at least one triangle",
        ));
    }
    let split = split_seams(mesh);
    let n = mesh.vertex_count();
    let source_of = |v: usize| {
        if v < n {
            v
        } else {
            split.copy_source[v - n] as usize
        }
    };
    let total = n + split.copy_source.len();
    let positions: Vec<[f32; 3]> = (0..total)
        .map(|v| mesh.positions()[source_of(v)].to_array())
        .collect();
    let mut bin = BinBuilder::default();
    let mut attributes = serde_json::Map::new();
    attributes.insert("POSITION".into(), json!(bin.floats(&positions, true)));
    if let Some(normals) = &split.normals {
        let values: Vec<[f32; 3]> = normals.iter().map(|v| v.to_array()).collect();
        attributes.insert("NORMAL".into(), json!(bin.floats(&values, false)));
    }
    if let Some(uvs) = &split.uvs {
        let values: Vec<[f32; 2]> = uvs.iter().map(|t| [t.x, 1.0 - t.y]).collect();
        attributes.insert("TEXCOORD_0".into(), json!(bin.floats(&values, false)));
    }
    let triangulation = mesh.triangulate();
    let indices: Vec<u32> = triangulation
        .corners
        .iter()
        .flatten()
        .map(|&c| split.vertex_of_corner[c as usize])
        .collect();
    let (index_bytes, index_type): (Vec<u8>, u32) = if total <= u16::MAX as usize {
        (
            indices
                .iter()
                .flat_map(|&i| (i as u16).to_le_bytes())
                .collect(),
            UNSIGNED_SHORT,
        )
    } else {
        (
            indices.iter().flat_map(|&i| i.to_le_bytes()).collect(),
            UNSIGNED_INT,
        )
    };
    let index_view = bin.view(&index_bytes, Some(ELEMENT_ARRAY_BUFFER));
    let index_accessor = bin.accessor(json!({
        "bufferView": index_view, "componentType": index_type, "count": indices.len(), "type": "SCALAR",
    }));
    let targets: Vec<Value> = mesh
        .morph_targets()
        .iter()
        .map(|t| {
            let deltas: Vec<[f32; 3]> = (0..total)
                .map(|v| t.position_deltas[source_of(v)].to_array())
                .collect();
            json!({"POSITION": bin.deltas(&deltas)})
        })
        .collect();
    let movemap = MovemapExtras {
        version: 1,
        unit: Some(mesh.unit().symbol().to_string()),
        vertex_count: n,
        seam_copy_source: split.copy_source.clone(),
        face_sizes: runs_of(mesh.faces().map(|f| f.len() as u32)),
        groups: label_runs(mesh.groups()),
        materials: label_runs(mesh.materials()),
    };
    let names: Vec<&str> = mesh
        .morph_targets()
        .iter()
        .map(|t| t.name.as_str())
        .collect();
    let mut primitive = json!({"attributes": attributes, "indices": index_accessor, "mode": 4});
    let mut gltf_mesh = json!({
        "name": name,
        "primitives": [],
        "extras": {"targetNames": names, "movemap": movemap},
    });
    if !targets.is_empty() {
        primitive["targets"] = json!(targets);
        gltf_mesh["weights"] = json!(vec![0.0f32; targets.len()]);
    }
    gltf_mesh["primitives"] = json!([primitive]);
    let animations = match animation {
        Some(animation) => vec![animation_json(animation, targets.len(), &mut bin, path)?],
        None => Vec::new(),
    };
    let mut document = json!({
        "asset": {"version": "2.0", "generator": concat!("movemap ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": name}],
        "meshes": [gltf_mesh],
        "accessors": bin.accessors,
        "bufferViews": bin.views,
        "buffers": [{"byteLength": bin.bin.len()}],
    });
    if !animations.is_empty() {
        document["animations"] = json!(animations);
    }
    Ok((document, bin.bin))
}

/// Morph-target weights over time: one glTF animation of the mesh node's
/// `weights`, linear between keys.
#[derive(Clone, Debug, PartialEq)]
pub struct MorphAnimation {
    /// Animation name.
    pub name: String,
    /// Key times in seconds, strictly increasing, from 0 or later.
    pub times_s: Vec<f32>,
    /// Per key, one weight per morph target.
    pub weights: Vec<Vec<f32>>,
}

fn animation_json(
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
    Ok(json!({
        "name": animation.name,
        "samplers": [{"input": input, "output": output, "interpolation": "LINEAR"}],
        "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
    }))
}

/// Writes `mesh` (base shape and morph targets) as a binary glTF (GLB).
/// `name` names the glTF mesh and node.
pub fn write_glb(mesh: &Mesh, name: &str, out: &mut dyn Write, path: &Path) -> FormatResult<()> {
    write_glb_animated(mesh, name, None, out, path)
}

/// [`write_glb`] with, optionally, an animation of the morph-target weights.
pub fn write_glb_animated(
    mesh: &Mesh,
    name: &str,
    animation: Option<&MorphAnimation>,
    out: &mut dyn Write,
    path: &Path,
) -> FormatResult<()> {
    let (document, mut bin) = build_document(mesh, name, animation, path)?;
    let mut json_bytes = serde_json::to_vec(&document)
        .map_err(|e| FormatError::item(path, "document", e.to_string()))?;
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let length = 12 + 8 + json_bytes.len() + 8 + bin.len();
    let length = u32::try_from(length)
        .map_err(|_| FormatError::item(path, "buffers[0]", "GLB would exceed 4 GiB"))?;
    let glb = ::gltf::binary::Glb {
        header: ::gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length,
        },
        json: std::borrow::Cow::Owned(json_bytes),
        bin: Some(std::borrow::Cow::Owned(bin)),
    };
    glb.to_writer(out)
        .map_err(|e| FormatError::item(path, "GLB", e.to_string()))
}

/// Writes `mesh` as a `.gltf` JSON file with its buffer embedded as a `data:` URI.
pub fn write_gltf_embedded(
    mesh: &Mesh,
    name: &str,
    out: &mut dyn Write,
    path: &Path,
) -> FormatResult<()> {
    use base64::Engine as _;
    let (mut document, bin) = build_document(mesh, name, None, path)?;
    document["buffers"][0]["uri"] = json!(format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    ));
    serde_json::to_writer(out, &document)
        .map_err(|e| FormatError::item(path, "document", e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Mesh {
        let parts = MeshParts {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(0.0, 1.0, 0.25),
                Vec3::new(2.0, 0.5, 0.0),
            ],
            face_offsets: vec![0, 4, 7],
            corner_positions: vec![0, 1, 2, 3, 1, 4, 2],
            uvs: Some(CornerAttribute {
                values: vec![
                    Vec2::new(0.0, 0.0),
                    Vec2::new(0.5, 0.0),
                    Vec2::new(0.5, 0.5),
                    Vec2::new(0.0, 0.5),
                    Vec2::new(0.75, 0.0),
                    Vec2::new(1.0, 0.25),
                ],
                // vertex 1 and 2 get other uvs in the second face: seams
                indices: vec![0, 1, 2, 3, 4, 5, 2],
            }),
            groups: FaceLabels {
                names: vec!["a".into(), "b".into()],
                of_face: vec![0, 1],
            },
            unit: LengthUnit::Centimetre,
            morph_targets: vec![
                MorphTarget {
                    name: "up".into(),
                    position_deltas: vec![Vec3::ZERO, Vec3::ZERO, Vec3::Y, Vec3::ZERO, Vec3::ZERO],
                },
                MorphTarget {
                    name: "all".into(),
                    position_deltas: vec![Vec3::splat(0.1); 5],
                },
            ],
            ..Default::default()
        };
        Mesh::new(parts).expect("valid")
    }

    fn glb(mesh: &Mesh) -> Vec<u8> {
        let mut out = Vec::new();
        write_glb(mesh, "sample", &mut out, Path::new("t.glb")).expect("write");
        out
    }

    #[test]
    fn glb_round_trip_keeps_polygons_order_and_targets() {
        let mesh = sample();
        let bytes = glb(&mesh);
        let back = read_gltf(&bytes, Path::new("t.glb"), None).expect("read");
        assert_eq!(back.positions(), mesh.positions());
        assert_eq!(back.corner_positions(), mesh.corner_positions());
        assert_eq!(back.face_offsets(), mesh.face_offsets());
        assert_eq!(back.groups(), mesh.groups());
        assert_eq!(back.unit(), LengthUnit::Centimetre);
        assert_eq!(back.morph_targets(), mesh.morph_targets());
        let (a, b) = (mesh.uvs().expect("uvs"), back.uvs().expect("uvs"));
        for c in 0..mesh.corner_count() {
            let (ta, tb) = (
                a.values[a.indices[c] as usize],
                b.values[b.indices[c] as usize],
            );
            assert!((ta - tb).abs().max_element() < 1e-7, "corner {c}");
        }
    }

    #[test]
    fn seam_copies_follow_the_vertices() {
        let mesh = sample();
        let split = split_seams(&mesh);
        assert_eq!(split.copy_source, vec![1]);
        assert_eq!(split.vertex_of_corner, vec![0, 1, 2, 3, 5, 4, 2]);
    }

    #[test]
    fn embedded_gltf_reads_back() {
        let mesh = sample();
        let mut out = Vec::new();
        write_gltf_embedded(&mesh, "sample", &mut out, Path::new("t.gltf")).expect("write");
        let back = read_gltf(&out, Path::new("t.gltf"), None).expect("read");
        assert_eq!(back.positions(), mesh.positions());
        assert_eq!(back.morph_targets(), mesh.morph_targets());
    }

    #[test]
    fn plain_gltf_without_movemap_extras() {
        // two triangles, non-indexed, one sparse morph target, named
        use base64::Engine as _;
        let mut bin: Vec<u8> = Vec::new();
        for v in [
            [0.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
        ] {
            bin.extend(v.iter().flat_map(|c| c.to_le_bytes()));
        }
        bin.extend(2u16.to_le_bytes());
        bin.extend([0, 0]);
        bin.extend([0.0f32, 0.0, 3.0].iter().flat_map(|c| c.to_le_bytes()));
        let uri = format!(
            "data:application/gltf-buffer;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&bin)
        );
        let doc = json!({
            "asset": {"version": "2.0"},
            "buffers": [{"byteLength": bin.len(), "uri": uri}],
            "bufferViews": [
                {"buffer": 0, "byteOffset": 0, "byteLength": 72},
                {"buffer": 0, "byteOffset": 72, "byteLength": 4},
                {"buffer": 0, "byteOffset": 76, "byteLength": 12}
            ],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "count": 6, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]},
                {"componentType": 5126, "count": 6, "type": "VEC3",
                 "sparse": {"count": 1, "indices": {"bufferView": 1, "componentType": 5123}, "values": {"bufferView": 2}}}
            ],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "targets": [{"POSITION": 1}]}],
                        "extras": {"targetNames": ["lift"]}}],
            "nodes": [{"mesh": 0, "translation": [0, 0, 1]}],
            "scenes": [{"nodes": [0]}]
        });
        let text = serde_json::to_vec(&doc).expect("json");
        let mesh = read_gltf(&text, Path::new("t.gltf"), None).expect("read");
        assert_eq!(mesh.vertex_count(), 6);
        assert_eq!(mesh.face_count(), 2);
        assert_eq!(mesh.positions()[1], Vec3::new(1.0, 0.0, 1.0));
        assert_eq!(mesh.unit(), LengthUnit::Metre);
        let lift = mesh.morph_target("lift").expect("named");
        assert_eq!(lift.position_deltas[2], Vec3::new(0.0, 0.0, 3.0));
        assert_eq!(lift.moved_vertices(), vec![2]);
    }

    #[test]
    fn external_uris_are_confined() {
        let doc = |uri: &str| {
            serde_json::to_vec(&json!({
                "asset": {"version": "2.0"},
                "buffers": [{"byteLength": 4, "uri": uri}],
            }))
            .expect("json")
        };
        let dir = tempfile::tempdir().expect("tempdir");
        for uri in [
            "../secret.bin",
            "/etc/passwd",
            "file:///etc/passwd",
            "a/../../b.bin",
            "%2e%2e/x.bin",
            "C:\\x.bin",
        ] {
            let err = read_gltf(&doc(uri), Path::new("t.gltf"), Some(dir.path())).expect_err(uri);
            assert!(err.to_string().contains("buffers[0]"), "{uri}: {err}");
        }
        let err = read_gltf(&doc("x.bin"), Path::new("t.gltf"), None).expect_err("no base");
        assert!(err.to_string().contains("not allowed"), "{err}");
    }

    #[test]
    fn external_buffer_beside_the_file_is_read_and_links_out_are_not() {
        use base64::Engine as _;
        let mut out = Vec::new();
        write_gltf_embedded(&sample(), "s", &mut out, Path::new("t.gltf")).expect("write");
        let mut doc: Value = serde_json::from_slice(&out).expect("json");
        let uri = doc["buffers"][0]["uri"].as_str().expect("uri").to_string();
        let (_, data) = uri.split_once(',').expect("data uri");
        let bin = base64::engine::general_purpose::STANDARD
            .decode(data)
            .expect("base64");
        let root = tempfile::tempdir().expect("tempdir");
        let dir = root.path().join("model");
        std::fs::create_dir(&dir).expect("mkdir");
        std::fs::write(dir.join("my mesh.bin"), &bin).expect("bin");
        doc["buffers"][0]["uri"] = json!("my%20mesh.bin");
        let text = serde_json::to_vec(&doc).expect("json");
        let mesh = read_gltf(&text, &dir.join("m.gltf"), Some(&dir)).expect("external buffer");
        assert_eq!(mesh.positions(), sample().positions());
        #[cfg(unix)]
        {
            std::fs::write(root.path().join("outside.bin"), &bin).expect("bin");
            std::os::unix::fs::symlink(root.path().join("outside.bin"), dir.join("link.bin"))
                .expect("symlink");
            doc["buffers"][0]["uri"] = json!("link.bin");
            let text = serde_json::to_vec(&doc).expect("json");
            let err = read_gltf(&text, &dir.join("m.gltf"), Some(&dir)).expect_err("escapes");
            assert!(err.to_string().contains("through a link"), "{err}");
        }
    }

    #[test]
    fn accessor_bounds_are_checked() {
        let mut doc: Value = serde_json::from_slice(&{
            let mut out = Vec::new();
            write_gltf_embedded(&sample(), "s", &mut out, Path::new("t.gltf")).expect("write");
            out
        })
        .expect("json");
        doc["accessors"][0]["count"] = json!(1_000_000);
        let err = read_gltf(
            &serde_json::to_vec(&doc).expect("json"),
            Path::new("t.gltf"),
            None,
        )
        .expect_err("too many");
        assert!(err.to_string().contains("accessors[0]"), "{err}");
    }
}
