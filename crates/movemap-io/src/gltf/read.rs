//! Reading: primitives of the default scene with node transforms, joined
//! into one mesh, or the source mesh rebuilt from movemap's own extras.

use std::path::Path;

use ::gltf::accessor::{DataType, Dimensions};
use ::gltf::mesh::Mode;
use movemap_core::glam::{Mat3, Mat4, Vec2, Vec3};
use movemap_core::{
    CornerAttribute, FaceLabels, LengthUnit, Mesh, MeshParts, MorphTarget, VertexDeltas,
};
use serde_json::Value;

use super::accessors::{read_accessor, to_vec3s};
use super::buffers::{load_buffers, Buffers};
use super::container::check_container;
use super::extras::{expand_runs, read_extras, LabelRuns, MovemapExtras};
use crate::{FormatError, FormatResult};

/// One primitive's data, in glTF vertex space.
pub(super) struct Piece {
    pub(super) positions: Vec<Vec3>,
    pub(super) normals: Option<Vec<Vec3>>,
    pub(super) uvs: Option<Vec<Vec2>>,
    pub(super) triangles: Vec<[u32; 3]>,
    pub(super) targets: Vec<(String, Vec<Vec3>)>,
    pub(super) movemap: Option<Value>,
    pub(super) item: String,
}

pub(super) fn read_primitive(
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

/// Places a piece read in its vertex space by one matrix per vertex (a
/// skin's bind pose): positions, normals and target deltas.
fn apply_per_vertex(piece: &mut Piece, per_vertex: &[Mat4]) {
    for (p, m) in piece.positions.iter_mut().zip(per_vertex) {
        *p = m.transform_point3(*p);
    }
    if let Some(normals) = &mut piece.normals {
        for (nrm, m) in normals.iter_mut().zip(per_vertex) {
            let normal_matrix = Mat3::from_mat4(*m).inverse().transpose();
            *nrm = (normal_matrix * *nrm).normalize_or_zero();
        }
    }
    for (_, deltas) in &mut piece.targets {
        for (d, m) in deltas.iter_mut().zip(per_vertex) {
            *d = Mat3::from_mat4(*m) * *d;
        }
    }
}

pub(super) fn collect_pieces(
    document: &::gltf::Document,
    buffers: &Buffers,
    path: &Path,
) -> FormatResult<Vec<Piece>> {
    let mut pieces = Vec::new();
    if document.scenes().next().is_none() {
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
    // The scene's mesh nodes, where the scene puts them (one traversal for
    // this reader and the asset's).
    let (world, mesh_nodes) = super::asset::world_matrices(document, path)?;
    let nodes: Vec<::gltf::Node> = document.nodes().collect();
    for n in mesh_nodes {
        let node = &nodes[n];
        let Some(mesh) = node.mesh() else { continue };
        // A skinned mesh stands where its bind pose puts it (its node's
        // transform is ignored, glTF §3.7.3).
        let joints = match node.skin() {
            Some(skin) => Some(super::asset::skin_matrices(&skin, &world, buffers, path)?),
            None => None,
        };
        let node_world = world[n].unwrap_or(Mat4::IDENTITY);
        for primitive in mesh.primitives() {
            match &joints {
                Some(joints) => {
                    let mut piece =
                        read_primitive(&mesh, &primitive, Mat4::IDENTITY, buffers, path)?;
                    let per_vertex = super::asset::bind_pose(
                        &primitive,
                        joints,
                        piece.positions.len(),
                        buffers,
                        path,
                    )?;
                    apply_per_vertex(&mut piece, &per_vertex);
                    pieces.push(piece);
                }
                None => pieces.push(read_primitive(
                    &mesh, &primitive, node_world, buffers, path,
                )?),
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

/// What movemap's extras say of a primitive, checked against it: the
/// source mesh's polygons, labels and unit, ready to be rebuilt.
pub(super) struct Rebuilt {
    n: usize,
    source_of: Vec<u32>,
    face_offsets: Vec<u32>,
    corner_gltf: Vec<u32>,
    groups: FaceLabels,
    materials: FaceLabels,
    unit: LengthUnit,
}

/// Checks movemap's extras against the primitive they describe (written by
/// [`write_glb`]); an error says why they do not fit it, as when another
/// tool reordered, split or merged its vertices or triangles and kept the
/// extras.
pub(super) fn check_movemap_extras(
    piece: &Piece,
    extras: MovemapExtras,
) -> Result<Rebuilt, String> {
    let n = extras.vertex_count;
    let total = piece.positions.len();
    if n.checked_add(extras.seam_copy_source.len()) != Some(total) {
        return Err(format!(
            "vertexCount {n} plus {} seam copies does not match the {total} vertices",
            extras.seam_copy_source.len()
        ));
    }
    let mut source_of: Vec<u32> = (0..n as u32).collect();
    for (k, &s) in extras.seam_copy_source.iter().enumerate() {
        if s as usize >= n || piece.positions[s as usize] != piece.positions[n + k] {
            return Err(format!("seam copy {} has an invalid source {s}", n + k));
        }
        source_of.push(s);
    }
    // Check the runs against the triangles before expanding them, so that a
    // crafted run length cannot make us allocate.
    let mut triangle_total: u64 = 0;
    for &[size, count] in &extras.face_sizes {
        if size < 3 {
            return Err(format!("faceSizes has a polygon of {size} corners"));
        }
        triangle_total =
            triangle_total.saturating_add((size as u64 - 2).saturating_mul(count as u64));
    }
    if triangle_total != piece.triangles.len() as u64 {
        return Err(format!(
            "faceSizes describe {triangle_total} triangles, the primitive has {}",
            piece.triangles.len()
        ));
    }
    let face_count: usize = extras.face_sizes.iter().map(|r| r[1] as usize).sum();
    let sizes = expand_runs(&extras.face_sizes, face_count)
        .ok_or_else(|| "faceSizes is malformed".to_string())?;
    let mut face_offsets = vec![0u32];
    let mut corner_gltf: Vec<u32> = Vec::with_capacity(piece.triangles.len() + 2 * sizes.len());
    let mut t = 0;
    for &size in &sizes {
        let fan = &piece.triangles[t..t + size as usize - 2];
        corner_gltf.extend_from_slice(&fan[0]);
        for k in 1..fan.len() {
            if fan[k][0] != fan[0][0] || fan[k][1] != fan[k - 1][2] {
                return Err(format!("triangles {t}.. do not form the fan of a polygon"));
            }
            corner_gltf.push(fan[k][2]);
        }
        t += fan.len();
        face_offsets.push(corner_gltf.len() as u32);
    }
    let labels = |runs: Option<LabelRuns>, what: &str| -> Result<FaceLabels, String> {
        let Some(runs) = runs else {
            return Ok(FaceLabels::default());
        };
        let of_face = expand_runs(&runs.runs, face_count)
            .ok_or_else(|| format!("{what} runs do not cover the {face_count} faces"))?;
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
    Ok(Rebuilt {
        n,
        source_of,
        face_offsets,
        corner_gltf,
        groups,
        materials,
        unit,
    })
}

/// Rebuilds the source mesh from a single primitive written by
/// [`write_glb`], with what [`check_movemap_extras`] found.
pub(super) fn rebuild_from_movemap(piece: Piece, r: Rebuilt, path: &Path) -> FormatResult<Mesh> {
    let corner_positions = r
        .corner_gltf
        .iter()
        .map(|&v| r.source_of[v as usize])
        .collect();
    let n = r.n;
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
        face_offsets: r.face_offsets,
        uvs: attribute(piece.uvs, &r.corner_gltf),
        normals: attribute(piece.normals, &r.corner_gltf),
        corner_positions,
        groups: r.groups,
        materials: r.materials,
        unit: r.unit,
        morph_targets: piece
            .targets
            .into_iter()
            .map(|(name, deltas)| MorphTarget {
                name,
                position_deltas: VertexDeltas::keeping_longer_than(
                    &deltas[..n.min(deltas.len())],
                    0.0,
                ),
            })
            .collect(),
    })
    .map_err(|e| FormatError::mesh(path, e))
}

/// Joins primitives into one triangle mesh in glTF vertex order.
pub(super) fn join_pieces(pieces: Vec<Piece>, path: &Path) -> FormatResult<Mesh> {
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
    let mut targets: Vec<Vec<Vec3>> = target_names
        .iter()
        .map(|_| Vec::with_capacity(total))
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
        for (target, target_name) in targets.iter_mut().zip(&target_names) {
            match piece.targets.iter().find(|(name, _)| name == target_name) {
                Some((_, deltas)) => target.extend_from_slice(deltas),
                None => target.extend(std::iter::repeat_n(Vec3::ZERO, n)),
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
    parts.morph_targets = target_names
        .into_iter()
        .zip(targets)
        .map(|(name, deltas)| MorphTarget {
            name,
            position_deltas: VertexDeltas::keeping_longer_than(&deltas, 0.0),
        })
        .collect();
    Mesh::new(parts).map_err(|e| FormatError::mesh(path, e))
}

/// Reads a `.gltf` or `.glb` file's bytes. External buffers are looked up in
/// `base_dir` (the file's folder); with `None`, only GLB and `data:` buffers
/// are allowed. `path` is used in error messages.
pub fn read_gltf(bytes: &[u8], path: &Path, base_dir: Option<&Path>) -> FormatResult<Mesh> {
    let (bytes, mut raw) = check_container(bytes, path)?;
    let draco = super::draco::uses_draco(&raw);
    let bytes = match draco {
        true => std::borrow::Cow::Owned(super::draco::buffers_only(&bytes, &raw, path)?),
        false => bytes,
    };
    let gltf = ::gltf::Gltf::from_slice(&bytes)
        .map_err(|e| FormatError::item(path, "document", e.to_string()))?;
    let mut buffers = load_buffers(&gltf.document, &raw, gltf.blob, path, base_dir)?;
    let document = match draco {
        true => super::draco::decoded(&mut raw, &mut buffers, path)?,
        false => gltf.document,
    };
    let mut pieces = collect_pieces(&document, &buffers, path)?;
    if pieces.len() == 1 {
        if let Some(value) = pieces[0].movemap.clone() {
            let extras: MovemapExtras = serde_json::from_value(value).map_err(|e| {
                FormatError::item(
                    path,
                    format!("{}: mesh.extras.movemap", pieces[0].item),
                    e.to_string(),
                )
            })?;
            // Extras that do not fit the data: another tool changed the
            // mesh and kept them (Blender's export with custom properties,
            // gltf-transform's reordering). The data is the truth: it is
            // read as any glTF below (the extras' unit still holds).
            if let Ok(rebuilt) = check_movemap_extras(&pieces[0], extras) {
                let piece = pieces.remove(0);
                return rebuild_from_movemap(piece, rebuilt, path);
            }
        }
    }
    let unit = pieces
        .iter()
        .find_map(|p| p.movemap.as_ref()?.get("unit")?.as_str()?.parse().ok());
    let mut mesh = join_pieces(pieces, path)?;
    mesh.set_unit(unit.unwrap_or(LengthUnit::Metre));
    Ok(mesh)
}
