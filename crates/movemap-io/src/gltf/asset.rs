//! A whole glTF asset kept as it is, for a rig that adds morph targets to
//! some of its primitives and gives everything else back untouched: nodes,
//! meshes, materials, textures, skins, animations, cameras, extensions and
//! extras.
//!
//! Read: the document as JSON (every field kept, known or not), its buffers
//! and the images it names by URI, and each primitive of the default scene
//! as a [`AssetPart`]: positions where the scene shows them at rest (node
//! transforms, and a skinned mesh's bind pose: the joints' world matrices
//! times their inverse bind matrices, blended by the skin weights, as glTF
//! §3.7.3 defines it; the skinned node's own transform is ignored as the
//! spec says) and triangles.
//!
//! Written ([`write_gltf_asset`]): one GLB. Every input buffer becomes part
//! of its BIN chunk (views moved, nothing else changed), images named by
//! URI are embedded (a GLB carries its textures), and the new morph targets
//! are appended after the existing ones of each mesh that gets them: on
//! every primitive of that mesh (glTF needs the same number on each; a
//! primitive that does not move gets one still accessor, sparse with a
//! single zero), named in `mesh.extras.targetNames`, with `mesh.weights`
//! and any node's `weights` lengthened with zeros, and weight animations of
//! those nodes given a zero for each new target at every key.

use std::path::{Path, PathBuf};

use movemap_core::glam::{Mat3, Mat4, Vec3};
use movemap_core::VertexDeltas;
use serde_json::{json, Value};

use super::accessors::read_accessor;
use super::buffers::{decode_data_uri, load_buffers, load_external, Buffers};
use super::container::check_container;
use super::write::{write_glb_head, BinBuilder};
use crate::{FormatError, FormatResult};

/// How a part's scene-space displacements become its own (the primitive's
/// vertex space).
#[derive(Clone, Debug)]
enum LocalFrame {
    /// One linear map for every vertex (a node transform, or a skin whose
    /// joints agree).
    One(Mat3),
    /// One per vertex (a skin whose joints differ at rest).
    PerVertex(Vec<Mat3>),
}

/// One mesh primitive of the asset's scene, where the scene shows it.
#[derive(Clone, Debug)]
pub struct AssetPart {
    /// Its mesh's index in the document.
    pub mesh: usize,
    /// Its index among its mesh's primitives.
    pub primitive: usize,
    /// The node that places it (the first one met, when several share the mesh).
    pub node: usize,
    /// The mesh's name, if any.
    pub mesh_name: Option<String>,
    /// The node's name, if any.
    pub node_name: Option<String>,
    /// Its material's name, if any.
    pub material_name: Option<String>,
    /// Positions in scene space at rest (metres, glTF's unit).
    pub positions: Vec<Vec3>,
    /// Triangles (vertex ids of this primitive).
    pub triangles: Vec<[u32; 3]>,
    /// Morph targets it has already.
    pub existing_targets: usize,
    local_from_scene: LocalFrame,
    /// Positions in its own vertex space (what its morph targets move).
    local_positions: Vec<Vec3>,
    /// Whether it has a NORMAL attribute (NORMAL targets need one).
    has_normals: bool,
    /// Its material's index in the document, if any.
    pub(super) material: Option<usize>,
    /// `TEXCOORD_0`, v up (as movemap keeps texture coordinates).
    pub(super) uvs: Option<Vec<movemap_core::glam::Vec2>>,
}

impl AssetPart {
    /// A part of nothing but positions and triangles (for tests elsewhere in the crate).
    #[cfg(test)]
    pub(crate) fn for_tests(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> AssetPart {
        AssetPart {
            mesh: 0,
            primitive: 0,
            node: 0,
            mesh_name: None,
            node_name: None,
            material_name: None,
            local_positions: positions.clone(),
            positions,
            triangles,
            existing_targets: 0,
            local_from_scene: LocalFrame::One(Mat3::IDENTITY),
            has_normals: false,
            material: None,
            uvs: None,
        }
    }

    /// A name for messages: `meshes[M].primitives[P]` with the mesh's,
    /// node's and material's names where the file gives them.
    pub fn label(&self) -> String {
        let mut label = format!("meshes[{}].primitives[{}]", self.mesh, self.primitive);
        let names: Vec<String> = [
            self.node_name.as_ref().map(|n| format!("node {n:?}")),
            self.mesh_name.as_ref().map(|n| format!("mesh {n:?}")),
            self.material_name
                .as_ref()
                .map(|n| format!("material {n:?}")),
        ]
        .into_iter()
        .flatten()
        .collect();
        if !names.is_empty() {
            label.push_str(&format!(" ({})", names.join(", ")));
        }
        label
    }

    /// The names a user may pick the part by: its node's, mesh's and material's.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        [&self.node_name, &self.mesh_name, &self.material_name]
            .into_iter()
            .filter_map(|n| n.as_deref())
    }

    /// Scene-space displacements of this part's vertices in its own vertex
    /// space (what its morph targets hold).
    pub fn local_deltas(&self, mut deltas: VertexDeltas) -> VertexDeltas {
        match &self.local_from_scene {
            LocalFrame::One(m) if *m == Mat3::IDENTITY => deltas,
            LocalFrame::One(m) => {
                let m = *m;
                deltas.map_stored(|d| m * d);
                deltas
            }
            LocalFrame::PerVertex(ms) => {
                let (indices, values): (Vec<u32>, Vec<Vec3>) = deltas
                    .moving()
                    .map(|(v, d)| (v, ms[v as usize] * d))
                    .unzip();
                VertexDeltas::sparse(deltas.len(), indices, values)
                    .expect("the moving vertices of valid deltas")
            }
        }
    }
}

/// A glTF asset as read: the document, its data, and its scene's primitives.
pub struct GltfAsset {
    pub(super) path: PathBuf,
    document: Value,
    /// The `gltf` crate's view of it (animations, accessors).
    pub(super) gltf: ::gltf::Document,
    pub(super) buffers: Buffers,
    /// Images named by URI (file or `data:`): their bytes and MIME type.
    pub(super) images: Vec<Option<(Vec<u8>, String)>>,
    /// The scene's primitives, in scene order.
    pub parts: Vec<AssetPart>,
}

impl GltfAsset {
    /// The file it was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The document as read.
    pub fn document(&self) -> &Value {
        &self.document
    }

    /// Whether it is a mesh movemap wrote (`mesh.extras.movemap`: its source
    /// mesh's polygons and unit), which reads back as that mesh rather than
    /// as an asset.
    pub fn written_by_movemap(&self) -> bool {
        self.document["meshes"]
            .as_array()
            .is_some_and(|meshes| meshes.iter().any(|m| m["extras"].get("movemap").is_some()))
    }

    /// Whether a VRM runtime turns this avatar's eyes by its eye bones: a
    /// VRM whose humanoid has `leftEye` and `rightEye` and whose look-at is
    /// of bone type (1.0's `lookAt.type` `bone`, 0.x's `lookAtTypeName`
    /// `Bone`). Its runtime turns those bones from its gaze, beside any
    /// `eyeLook*` morph target that turns the eyeballs too.
    pub fn vrm_turns_eye_bones(&self) -> bool {
        let extensions = &self.document["extensions"];
        let vrm1 = &extensions["VRMC_vrm"];
        if vrm1.is_object() {
            let bones = &vrm1["humanoid"]["humanBones"];
            return vrm1["lookAt"]["type"].as_str() == Some("bone")
                && bones["leftEye"].is_object()
                && bones["rightEye"].is_object();
        }
        let vrm0 = &extensions["VRM"];
        let has = |name: &str| {
            vrm0["humanoid"]["humanBones"]
                .as_array()
                .into_iter()
                .flatten()
                .any(|b| b["bone"].as_str() == Some(name))
        };
        vrm0["firstPerson"]["lookAtTypeName"].as_str() == Some("Bone")
            && has("leftEye")
            && has("rightEye")
    }

    /// Whether the document carries VRM (1.0's `VRMC_vrm` or 0.x's `VRM`).
    pub fn vrm_version(&self) -> Option<&'static str> {
        let extensions = self.document.get("extensions")?;
        if extensions.get("VRMC_vrm").is_some() {
            Some("1.0")
        } else if extensions.get("VRM").is_some() {
            Some("0.x")
        } else {
            None
        }
    }
}

/// How [`write_gltf_asset`] writes the targets.
#[derive(Clone, Copy, Debug, Default)]
pub struct AssetOptions {
    /// Give each new target of a part with normals its NORMAL changes too
    /// (the smooth normals of the part's own triangles, before and after).
    pub normal_targets: bool,
}

/// The morph targets a rig adds to one part, in scene space.
pub struct PartTargets {
    /// Index into [`GltfAsset::parts`].
    pub part: usize,
    /// One per added target name, each over the part's vertices.
    pub deltas: Vec<VertexDeltas>,
}

/// Reads a glTF or GLB file (or VRM, which is GLB) as a whole asset.
///
/// # Errors
/// What [`super::read_gltf`] refuses (the container, compressed data,
/// accessors), a skin whose data does not fit its primitive, and images
/// whose URIs cannot be read.
pub fn read_gltf_asset(path: &Path) -> FormatResult<GltfAsset> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    let base_dir = path.parent().map(|p| {
        if p.as_os_str().is_empty() {
            Path::new(".")
        } else {
            p
        }
    });
    let (checked, mut document) = check_container(&bytes, path)?;
    let draco = super::draco::uses_draco(&document);
    let checked = match draco {
        true => std::borrow::Cow::Owned(super::draco::buffers_only(&checked, &document, path)?),
        false => checked,
    };
    let gltf = ::gltf::Gltf::from_slice(&checked)
        .map_err(|e| FormatError::item(path, "document", e.to_string()))?;
    let mut buffers = load_buffers(&gltf.document, &document, gltf.blob.clone(), path, base_dir)?;
    let gltf_document = match draco {
        true => super::draco::decoded(&mut document, &mut buffers, path)?,
        false => gltf.document,
    };
    let mut images = Vec::new();
    for image in gltf_document.images() {
        let item = format!("images[{}]", image.index());
        images.push(match image.source() {
            ::gltf::image::Source::View { .. } => None,
            ::gltf::image::Source::Uri { uri, mime_type } => {
                let data = if uri.starts_with("data:") {
                    decode_data_uri(uri).ok_or_else(|| {
                        FormatError::item(path, &item, "data URI is not base64 data")
                    })?
                } else {
                    load_external(uri, &item, path, base_dir)?
                };
                let mime = mime_type
                    .map(str::to_owned)
                    .or_else(|| data_uri_mime(uri))
                    .or_else(|| image_mime(&data))
                    .ok_or_else(|| {
                        FormatError::item(
                            path,
                            &item,
                            "has no MIME type and is not PNG, JPEG, WebP or KTX2",
                        )
                    })?;
                Some((data, mime))
            }
        });
    }
    let parts = scene_parts(&gltf_document, &buffers, path)?;
    Ok(GltfAsset {
        path: path.to_owned(),
        document,
        gltf: gltf_document,
        buffers,
        images,
        parts,
    })
}

fn data_uri_mime(uri: &str) -> Option<String> {
    let header = uri.strip_prefix("data:")?.split_once(',')?.0;
    let mime = header.split(';').next()?;
    mime.starts_with("image/").then(|| mime.to_owned())
}

fn image_mime(data: &[u8]) -> Option<String> {
    let mime = if data.starts_with(b"\x89PNG") {
        "image/png"
    } else if data.starts_with(&[0xFF, 0xD8, 0xFF]) {
        "image/jpeg"
    } else if data.len() >= 12 && &data[0..4] == b"RIFF" && &data[8..12] == b"WEBP" {
        "image/webp"
    } else if data.starts_with(b"\xABKTX 20") {
        "image/ktx2"
    } else {
        return None;
    };
    Some(mime.to_owned())
}

/// Every node's world matrix in the default scene (or the first), and the
/// scene's mesh nodes in order.
pub(super) fn world_matrices(
    document: &::gltf::Document,
    path: &Path,
) -> FormatResult<(Vec<Option<Mat4>>, Vec<usize>)> {
    let mut world = vec![None; document.nodes().len()];
    let mut mesh_nodes = Vec::new();
    let Some(scene) = document
        .default_scene()
        .or_else(|| document.scenes().next())
    else {
        return Ok((world, mesh_nodes));
    };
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
        let matrix = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if world[node.index()].is_none() {
            world[node.index()] = Some(matrix);
        }
        if node.mesh().is_some() {
            mesh_nodes.push(node.index());
        }
        let children: Vec<_> = node.children().collect();
        for child in children.into_iter().rev() {
            stack.push((child, matrix, depth + 1));
        }
    }
    Ok((world, mesh_nodes))
}

fn scene_parts(
    document: &::gltf::Document,
    buffers: &Buffers,
    path: &Path,
) -> FormatResult<Vec<AssetPart>> {
    let (world, mesh_nodes) = world_matrices(document, path)?;
    let nodes: Vec<::gltf::Node> = document.nodes().collect();
    let mut seen_meshes = std::collections::BTreeSet::new();
    let mut parts = Vec::new();
    for &n in &mesh_nodes {
        let node = &nodes[n];
        let Some(mesh) = node.mesh() else { continue };
        // A mesh placed by several nodes has one set of morph targets: it is
        // rigged where its first node places it.
        if !seen_meshes.insert(mesh.index()) {
            continue;
        }
        let node_world = world[n].unwrap_or(Mat4::IDENTITY);
        let joint_matrices = match node.skin() {
            Some(skin) => Some(skin_matrices(&skin, &world, buffers, path)?),
            None => None,
        };
        for primitive in mesh.primitives() {
            let piece =
                super::read::read_primitive(&mesh, &primitive, Mat4::IDENTITY, buffers, path)?;
            let n_vertices = piece.positions.len();
            let triangles = piece.triangles.clone();
            let (positions, local_from_scene) = match &joint_matrices {
                None => {
                    let local = Mat3::from_mat4(node_world).inverse();
                    let positions = piece
                        .positions
                        .iter()
                        .map(|&p| node_world.transform_point3(p))
                        .collect();
                    (positions, LocalFrame::One(local))
                }
                Some(joints) => {
                    let per_vertex = bind_pose(&primitive, joints, n_vertices, buffers, path)?;
                    let positions = piece
                        .positions
                        .iter()
                        .zip(&per_vertex)
                        .map(|(&p, m)| m.transform_point3(p))
                        .collect();
                    let first = per_vertex.first().copied().unwrap_or(Mat4::IDENTITY);
                    let frame = if per_vertex.iter().all(|m| m.abs_diff_eq(first, 1e-6)) {
                        LocalFrame::One(Mat3::from_mat4(first).inverse())
                    } else {
                        LocalFrame::PerVertex(
                            per_vertex
                                .iter()
                                .map(|m| Mat3::from_mat4(*m).inverse())
                                .collect(),
                        )
                    };
                    (positions, frame)
                }
            };
            let degenerate = match &local_from_scene {
                LocalFrame::One(m) => !m.is_finite(),
                LocalFrame::PerVertex(ms) => ms.iter().any(|m| !m.is_finite()),
            };
            if degenerate {
                return Err(FormatError::item(
                    path,
                    format!("nodes[{n}]"),
                    "places its mesh with a transform that cannot be inverted (a zero scale)",
                ));
            }
            parts.push(AssetPart {
                mesh: mesh.index(),
                primitive: primitive.index(),
                node: n,
                mesh_name: mesh.name().map(str::to_owned),
                node_name: node.name().map(str::to_owned),
                material_name: primitive.material().name().map(str::to_owned),
                positions,
                triangles,
                existing_targets: piece.targets.len(),
                local_from_scene,
                local_positions: piece.positions,
                has_normals: piece.normals.is_some(),
                material: primitive.material().index(),
                uvs: piece.uvs,
            });
        }
    }
    if parts.is_empty() {
        return Err(FormatError::item(
            path,
            "scenes",
            "the scene holds no mesh primitive",
        ));
    }
    Ok(parts)
}

/// Each joint's world matrix times its inverse bind matrix.
pub(super) fn skin_matrices(
    skin: &::gltf::Skin,
    world: &[Option<Mat4>],
    buffers: &Buffers,
    path: &Path,
) -> FormatResult<Vec<Mat4>> {
    let item = format!("skins[{}]", skin.index());
    let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
    let inverse_binds: Vec<Mat4> = match skin.inverse_bind_matrices() {
        Some(accessor) => {
            let (values, _) = read_accessor(&accessor, buffers, &[16], joints.len(), path)?;
            if values.len() != joints.len() * 16 {
                return Err(FormatError::item(
                    path,
                    &item,
                    format!(
                        "has {} inverse bind matrices for {} joints",
                        values.len() / 16,
                        joints.len()
                    ),
                ));
            }
            values
                .chunks_exact(16)
                .map(|c| {
                    let mut m = [0f32; 16];
                    for (out, v) in m.iter_mut().zip(c) {
                        *out = *v as f32;
                    }
                    Mat4::from_cols_array(&m)
                })
                .collect()
        }
        None => vec![Mat4::IDENTITY; joints.len()],
    };
    joints
        .iter()
        .zip(inverse_binds)
        .map(|(&j, inverse_bind)| {
            let joint_world = world.get(j).copied().flatten().ok_or_else(|| {
                FormatError::item(path, &item, format!("joint nodes[{j}] is not in the scene"))
            })?;
            Ok(joint_world * inverse_bind)
        })
        .collect()
}

/// Each vertex's bind-pose matrix: its joints' matrices blended by its
/// weights (JOINTS_0/WEIGHTS_0; a vertex without weights, none at all, or
/// weights summing to zero, is placed by the first joint).
pub(super) fn bind_pose(
    primitive: &::gltf::Primitive,
    joints: &[Mat4],
    n: usize,
    buffers: &Buffers,
    path: &Path,
) -> FormatResult<Vec<Mat4>> {
    let item = format!("primitives[{}]", primitive.index());
    let first = joints.first().copied().unwrap_or(Mat4::IDENTITY);
    let (Some(joint_ids), Some(weights)) = (
        primitive.get(&::gltf::Semantic::Joints(0)),
        primitive.get(&::gltf::Semantic::Weights(0)),
    ) else {
        return Ok(vec![first; n]);
    };
    let (ids, _) = read_accessor(&joint_ids, buffers, &[4], n, path)?;
    let (ws, _) = read_accessor(&weights, buffers, &[4], n, path)?;
    if ids.len() != n * 4 || ws.len() != n * 4 {
        return Err(FormatError::item(
            path,
            &item,
            format!("JOINTS_0 or WEIGHTS_0 does not have one element per vertex ({n})"),
        ));
    }
    let mut out = Vec::with_capacity(n);
    for v in 0..n {
        let mut m = Mat4::ZERO;
        let mut total = 0.0f32;
        for k in 0..4 {
            let w = ws[v * 4 + k] as f32;
            if w == 0.0 {
                continue;
            }
            let j = ids[v * 4 + k] as usize;
            let joint = joints.get(j).ok_or_else(|| {
                FormatError::item(
                    path,
                    &item,
                    format!("vertex {v} names joint {j} of a skin with {}", joints.len()),
                )
            })?;
            m += *joint * w;
            total += w;
        }
        out.push(if total > 0.0 && total.is_finite() {
            m * (1.0 / total)
        } else {
            first
        });
    }
    Ok(out)
}

/// Writes `asset` as one GLB with `names` added as morph targets: `added`
/// gives each rigged part its deltas (scene space, one per name); every
/// other primitive of a mesh that gets targets gets still ones. A VRM gets
/// its expressions bound to them (what was bound is returned).
///
/// # Errors
/// A mesh whose primitives disagree on their target count, extras that are
/// not an object, a weight animation that cannot be read, and I/O.
pub fn write_gltf_asset(
    asset: &GltfAsset,
    names: &[String],
    added: &[PartTargets],
    options: &AssetOptions,
    out_path: &Path,
) -> FormatResult<Option<super::vrm::VrmExpressions>> {
    let path = &asset.path;
    let mut doc = asset.document.clone();
    // 1. Every buffer into one BIN chunk, 8-byte aligned each.
    let mut bin: Vec<u8> = Vec::new();
    let mut base = Vec::with_capacity(asset.buffers.0.len());
    for (b, data) in asset.buffers.0.iter().enumerate() {
        bin.resize(bin.len().next_multiple_of(8), 0);
        base.push(bin.len());
        let declared = doc["buffers"][b]["byteLength"]
            .as_u64()
            .map_or(data.len(), |l| l as usize)
            .min(data.len());
        bin.extend_from_slice(&data[..declared]);
    }
    if let Some(views) = doc.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for view in views {
            let b = view["buffer"].as_u64().unwrap_or(0) as usize;
            let offset = view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0);
            view["buffer"] = json!(0);
            view["byteOffset"] = json!(base.get(b).copied().unwrap_or(0) as u64 + offset);
        }
    }
    // Meshopt-compressed views were decoded into their fallback buffers,
    // which are now part of the BIN chunk: the views are written plain.
    if let Some(views) = doc.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for view in views {
            if let Some(extensions) = view.get_mut("extensions").and_then(Value::as_object_mut) {
                extensions.remove(super::meshopt::EXT_MESHOPT);
                let emptied = extensions.is_empty();
                if emptied {
                    if let Some(object) = view.as_object_mut() {
                        object.remove("extensions");
                    }
                }
            }
        }
    }
    for list in ["extensionsUsed", "extensionsRequired"] {
        let emptied = doc
            .get_mut(list)
            .and_then(Value::as_array_mut)
            .is_some_and(|names| {
                names.retain(|n| n.as_str() != Some(super::meshopt::EXT_MESHOPT));
                names.is_empty()
            });
        if emptied {
            if let Some(object) = doc.as_object_mut() {
                object.remove(list);
            }
        }
    }
    // 2. Images named by URI, embedded.
    for (i, image) in asset.images.iter().enumerate() {
        let Some((data, mime)) = image else { continue };
        bin.resize(bin.len().next_multiple_of(4), 0);
        let view = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len()});
        bin.extend_from_slice(data);
        if !doc["bufferViews"].is_array() {
            doc["bufferViews"] = json!([]);
        }
        let list = doc["bufferViews"]
            .as_array_mut()
            .expect("made an array above");
        list.push(view);
        let index = list.len() - 1;
        if let Some(object) = doc["images"][i].as_object_mut() {
            object.remove("uri");
            object.insert("bufferView".into(), json!(index));
            object.insert("mimeType".into(), json!(mime));
        }
    }
    // 3. The new morph targets.
    let view_count = doc["bufferViews"].as_array().map_or(0, Vec::len);
    let accessor_count = doc["accessors"].as_array().map_or(0, Vec::len);
    let mut builder = BinBuilder::after(bin.len(), view_count, accessor_count);
    let mut meshes: std::collections::BTreeMap<usize, Vec<&PartTargets>> = Default::default();
    for targets in added {
        let part = &asset.parts[targets.part];
        if targets.deltas.len() != names.len() {
            return Err(FormatError::item(
                out_path,
                part.label(),
                format!("{} targets for {} names", targets.deltas.len(), names.len()),
            ));
        }
        meshes.entry(part.mesh).or_default().push(targets);
    }
    let local: Vec<Vec<VertexDeltas>> = added
        .iter()
        .map(|t| {
            let part = &asset.parts[t.part];
            t.deltas
                .iter()
                .map(|d| part.local_deltas(d.clone()))
                .collect()
        })
        .collect();
    let mut grown: Vec<(usize, usize, usize)> = Vec::new(); // (mesh, targets before, appended)
    let mut zero_views: Option<(usize, usize)> = None;
    let mut target_index: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (&m, rigged) in &meshes {
        let item = format!("meshes[{m}]");
        let primitive_count = doc["meshes"][m]["primitives"]
            .as_array()
            .map_or(0, Vec::len);
        let before: Vec<usize> = (0..primitive_count)
            .map(|p| {
                doc["meshes"][m]["primitives"][p]["targets"]
                    .as_array()
                    .map_or(0, Vec::len)
            })
            .collect();
        let old = before.first().copied().unwrap_or(0);
        // A target named as a new one (a character rigged before) is replaced
        // where it is; the rest are appended.
        let old_names: Vec<String> = doc["meshes"][m]["extras"]["targetNames"]
            .as_array()
            .map(|names| {
                names
                    .iter()
                    .take(old)
                    .map(|n| n.as_str().unwrap_or_default().to_owned())
                    .collect()
            })
            .unwrap_or_default();
        let slot: Vec<Option<usize>> = names
            .iter()
            .map(|n| old_names.iter().position(|o| o == n))
            .collect();
        let appended = slot.iter().filter(|s| s.is_none()).count();
        let mut next = old;
        target_index.insert(
            m,
            slot.iter()
                .map(|s| {
                    s.unwrap_or_else(|| {
                        next += 1;
                        next - 1
                    })
                })
                .collect(),
        );
        if before.iter().any(|&b| b != old) {
            return Err(FormatError::item(
                path,
                &item,
                format!("its primitives have different numbers of morph targets ({before:?}), which glTF does not allow"),
            ));
        }
        for p in 0..primitive_count {
            let rigged_here = rigged.iter().find(|t| asset.parts[t.part].primitive == p);
            let mut new_targets = Vec::with_capacity(names.len());
            match rigged_here {
                Some(targets) => {
                    let k = added
                        .iter()
                        .position(|t| std::ptr::eq(t, *targets))
                        .expect("from added");
                    let part = &asset.parts[targets.part];
                    let normals = (options.normal_targets && part.has_normals).then(|| {
                        movemap_core::MorphNormals::new(&part.local_positions, &part.triangles)
                    });
                    for deltas in &local[k] {
                        let mut target = json!({"POSITION": builder.deltas_copied(deltas)});
                        if let Some(normals) = &normals {
                            let changes =
                                normals.deltas(deltas, super::write::NORMAL_DELTA_KEEP_ABOVE);
                            target["NORMAL"] = json!(builder.deltas_copied(&changes));
                        }
                        new_targets.push(target);
                    }
                }
                None => {
                    // Still: a sparse accessor of one zero (an accessor without
                    // any data is zeros to glTF, but the `gltf` crate, and so
                    // Bevy, refuses it). Its two tiny views are shared.
                    let count = vertex_count(&doc, m, p).ok_or_else(|| {
                        FormatError::item(
                            path,
                            format!("{item}.primitives[{p}]"),
                            "has no POSITION accessor",
                        )
                    })?;
                    let (index_view, value_view) = *zero_views.get_or_insert_with(|| {
                        (
                            builder.view(&0u32.to_le_bytes(), None),
                            builder.view(&[0; 12], None),
                        )
                    });
                    let still = builder.accessor(json!({
                        "componentType": super::write::FLOAT, "count": count, "type": "VEC3",
                        "min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 0.0],
                        "sparse": {
                            "count": 1,
                            "indices": {"bufferView": index_view, "componentType": super::write::UNSIGNED_INT},
                            "values": {"bufferView": value_view},
                        },
                    }));
                    // NORMAL too where the mesh's other targets carry it.
                    let has_normal = doc["meshes"][m]["primitives"][p]["attributes"]
                        .get("NORMAL")
                        .is_some();
                    let target = if options.normal_targets && has_normal {
                        json!({"POSITION": still, "NORMAL": still})
                    } else {
                        json!({"POSITION": still})
                    };
                    new_targets.extend((0..names.len()).map(|_| target.clone()));
                }
            }
            let primitive = &mut doc["meshes"][m]["primitives"][p];
            if !primitive["targets"].is_array() {
                primitive["targets"] = json!([]);
            }
            let list = primitive["targets"]
                .as_array_mut()
                .expect("made an array above");
            for (target, slot) in new_targets.into_iter().zip(&slot) {
                match slot {
                    Some(i) => list[*i] = target,
                    None => list.push(target),
                }
            }
        }
        let mesh = &mut doc["meshes"][m];
        let zeros = |n: usize| (0..n).map(|_| json!(0.0));
        match mesh.get_mut("weights").and_then(Value::as_array_mut) {
            Some(weights) => weights.extend(zeros(appended)),
            None => mesh["weights"] = Value::Array(zeros(old + appended).collect()),
        }
        let extras = mesh
            .as_object_mut()
            .expect("a mesh is an object")
            .entry("extras")
            .or_insert_with(|| json!({}));
        let Some(extras) = extras.as_object_mut() else {
            return Err(FormatError::item(
                path,
                format!("{item}.extras"),
                "is not an object, so the targets' names cannot be added to it",
            ));
        };
        let mut all_names: Vec<Value> = extras
            .get("targetNames")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default();
        all_names.truncate(old);
        while all_names.len() < old {
            all_names.push(json!(format!("target_{}", all_names.len())));
        }
        all_names.extend(
            names
                .iter()
                .zip(&slot)
                .filter(|(_, s)| s.is_none())
                .map(|(n, _)| json!(n)),
        );
        extras.insert("targetNames".into(), Value::Array(all_names));
        grown.push((m, old, appended));
    }
    // Nodes' own weights, and weight animations of the grown meshes' nodes.
    let mut grown_nodes: std::collections::BTreeMap<usize, (usize, usize)> = Default::default();
    if let Some(nodes) = doc.get_mut("nodes").and_then(Value::as_array_mut) {
        for (n, node) in nodes.iter_mut().enumerate() {
            let Some(m) = node.get("mesh").and_then(Value::as_u64) else {
                continue;
            };
            let Some(&(_, old, appended)) = grown.iter().find(|(gm, _, _)| *gm == m as usize)
            else {
                continue;
            };
            grown_nodes.insert(n, (old, appended));
            if let Some(weights) = node.get_mut("weights").and_then(Value::as_array_mut) {
                weights.extend((0..appended).map(|_| json!(0.0)));
            }
        }
    }
    for animation in asset.gltf.animations() {
        for channel in animation.channels() {
            let target = channel.target();
            if target.property() != ::gltf::animation::Property::MorphTargetWeights {
                continue;
            }
            let Some(&(old, appended)) = grown_nodes.get(&target.node().index()) else {
                continue;
            };
            if appended == 0 {
                continue;
            }
            let sampler = channel.sampler();
            let item = format!(
                "animations[{}].samplers[{}]",
                animation.index(),
                sampler.index()
            );
            let (values, _) = read_accessor(&sampler.output(), &asset.buffers, &[1], 0, path)?;
            let per_key =
                if sampler.interpolation() == ::gltf::animation::Interpolation::CubicSpline {
                    3 * old.max(1)
                } else {
                    old.max(1)
                };
            if old == 0 || values.len() % per_key != 0 {
                return Err(FormatError::item(
                    path,
                    &item,
                    format!(
                        "animates {} weights, not a whole number of keys of {old} targets",
                        values.len()
                    ),
                ));
            }
            let mut padded: Vec<[f32; 1]> =
                Vec::with_capacity(values.len() / old * (old + appended));
            for group in values.chunks_exact(old) {
                padded.extend(group.iter().map(|&v| [v as f32]));
                padded.extend((0..appended).map(|_| [0.0]));
            }
            let accessor = builder.floats(&padded, false);
            doc["animations"][animation.index()]["samplers"][sampler.index()]["output"] =
                json!(accessor);
        }
    }
    // VRM: expressions bound to the new targets.
    let vrm = super::vrm::add_expressions(&mut doc, names, &target_index);
    // 4. One buffer, the BIN chunk.
    let mut views = doc["bufferViews"].as_array().cloned().unwrap_or_default();
    views.append(&mut builder.views);
    let mut accessors = doc["accessors"].as_array().cloned().unwrap_or_default();
    accessors.append(&mut builder.accessors);
    doc["bufferViews"] = Value::Array(views);
    doc["accessors"] = Value::Array(accessors);
    let bin_length = builder.padded_len();
    doc["buffers"] = json!([{"byteLength": bin_length}]);
    let mut json_bytes = serde_json::to_vec(&doc)
        .map_err(|e| FormatError::item(out_path, "document", e.to_string()))?;
    while !json_bytes.len().is_multiple_of(4) {
        json_bytes.push(b' ');
    }
    let mut file = crate::atomic::AtomicFile::create(out_path)?;
    let out = file.out();
    write_glb_head(&json_bytes, bin_length, out, out_path)?;
    use std::io::Write as _;
    out.write_all(&bin)
        .map_err(|e| FormatError::io(out_path, e))?;
    builder
        .write_to(out)
        .map_err(|e| FormatError::io(out_path, e))?;
    file.commit()?;
    Ok(vrm)
}

/// The vertex count of a primitive, from its POSITION accessor.
fn vertex_count(doc: &Value, m: usize, p: usize) -> Option<u64> {
    let accessor = doc["meshes"][m]["primitives"][p]["attributes"]["POSITION"].as_u64()?;
    doc["accessors"][accessor as usize]["count"].as_u64()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f32_bytes(values: &[f32]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    /// A `.gltf` with an external buffer and image, two primitives (one with
    /// a morph target already), a node scaled by 2 with its own weights, a
    /// weight animation, a camera, an extension and extras.
    fn write_fixture(dir: &Path) -> PathBuf {
        let positions = f32_bytes(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let old_target = f32_bytes(&[0.0, 0.0, 0.5, 0.0, 0.0, 0.5, 0.0, 0.0, 0.5]);
        let times = f32_bytes(&[0.0, 1.0]);
        let weights = f32_bytes(&[0.25, 0.75]);
        let mut bin = Vec::new();
        for part in [&positions, &old_target, &times, &weights] {
            bin.extend_from_slice(part);
        }
        std::fs::write(dir.join("data.bin"), &bin).expect("bin");
        std::fs::write(dir.join("tex.png"), b"\x89PNG\r\n\x1a\nnot really").expect("png");
        let doc = json!({
            "asset": {"version": "2.0", "generator": "fixture"},
            "extensionsUsed": ["EXT_fixture_only"],
            "extensions": {"EXT_fixture_only": {"kept": [1, 2, 3]}},
            "scene": 0,
            "scenes": [{"nodes": [0, 1]}],
            "nodes": [
                {"name": "Head", "mesh": 0, "scale": [2.0, 2.0, 2.0], "weights": [0.1], "extras": {"x": 1}},
                {"name": "Cam", "camera": 0},
            ],
            "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1}}],
            "meshes": [{"name": "Face", "primitives": [
                {"attributes": {"POSITION": 0}, "targets": [{"POSITION": 1}], "material": 0},
                {"attributes": {"POSITION": 0}, "targets": [{"POSITION": 1}]},
            ], "weights": [0.3], "extras": {"targetNames": ["old"], "other": true}}],
            "materials": [{"name": "Skin", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
            "textures": [{"source": 0}],
            "images": [{"uri": "tex.png"}],
            "animations": [{"channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
                "samplers": [{"input": 2, "output": 3}]}],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
                {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0.5], "max": [0, 0, 0.5]},
                {"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]},
                {"bufferView": 3, "componentType": 5126, "count": 2, "type": "SCALAR"},
            ],
            "bufferViews": [
                {"buffer": 0, "byteOffset": 0, "byteLength": 36},
                {"buffer": 0, "byteOffset": 36, "byteLength": 36},
                {"buffer": 0, "byteOffset": 72, "byteLength": 8},
                {"buffer": 0, "byteOffset": 80, "byteLength": 8},
            ],
            "buffers": [{"uri": "data.bin", "byteLength": bin.len()}],
        });
        let path = dir.join("head.gltf");
        std::fs::write(&path, serde_json::to_vec(&doc).expect("json")).expect("gltf");
        path
    }

    fn chunks(path: &Path) -> (Value, Vec<u8>) {
        let bytes = std::fs::read(path).expect("glb");
        let glb = ::gltf::binary::Glb::from_slice(&bytes).expect("a GLB");
        (
            serde_json::from_slice(&glb.json).expect("json"),
            glb.bin.expect("bin").into_owned(),
        )
    }

    fn view<'a>(doc: &Value, bin: &'a [u8], v: u64) -> &'a [u8] {
        let view = &doc["bufferViews"][v as usize];
        let offset = view["byteOffset"].as_u64().unwrap_or(0) as usize;
        &bin[offset..offset + view["byteLength"].as_u64().expect("length") as usize]
    }

    #[test]
    fn an_asset_comes_back_whole_with_its_new_targets() {
        let dir = tempfile::tempdir().expect("tempdir");
        let input = write_fixture(dir.path());
        let asset = read_gltf_asset(&input).expect("asset");
        assert_eq!(asset.parts.len(), 2);
        // The node's scale places the parts.
        assert_eq!(asset.parts[0].positions[1], Vec3::new(2.0, 0.0, 0.0));
        assert_eq!(asset.parts[0].existing_targets, 1);
        // A new target on the first primitive: vertex 2 moves 1 up in the scene.
        let deltas = VertexDeltas::sparse(3, vec![2], vec![Vec3::Y]).expect("deltas");
        let out = dir.path().join("rig.glb");
        write_gltf_asset(
            &asset,
            &["smile".to_owned()],
            &[PartTargets {
                part: 0,
                deltas: vec![deltas],
            }],
            &AssetOptions::default(),
            &out,
        )
        .expect("write");
        let before = asset.document().clone();
        let (after, bin) = chunks(&out);
        for key in [
            "asset",
            "extensionsUsed",
            "extensions",
            "scenes",
            "cameras",
            "materials",
            "textures",
        ] {
            assert_eq!(before[key], after[key], "{key}");
        }
        // Nodes: the same, the mesh node's weights lengthened.
        assert_eq!(after["nodes"][1], before["nodes"][1]);
        assert_eq!(after["nodes"][0]["weights"], json!([0.1, 0.0]));
        assert_eq!(after["nodes"][0]["extras"], before["nodes"][0]["extras"]);
        let mesh = &after["meshes"][0];
        assert_eq!(mesh["weights"], json!([0.3, 0.0]));
        assert_eq!(
            mesh["extras"],
            json!({"targetNames": ["old", "smile"], "other": true})
        );
        for p in 0..2 {
            assert_eq!(mesh["primitives"][p]["targets"][0], json!({"POSITION": 1}));
            assert_eq!(
                mesh["primitives"][p]["targets"].as_array().map(Vec::len),
                Some(2)
            );
        }
        // One buffer, the BIN chunk; the input's views hold the same bytes.
        assert_eq!(after["buffers"].as_array().map(Vec::len), Some(1));
        assert!(after["buffers"][0].get("uri").is_none());
        let data = std::fs::read(dir.path().join("data.bin")).expect("bin");
        for (v, range) in [(0u64, 0..36), (1, 36..72), (2, 72..80), (3, 80..88)] {
            assert_eq!(view(&after, &bin, v), &data[range], "bufferViews[{v}]");
        }
        // The image is embedded with its bytes and type.
        let image = &after["images"][0];
        assert!(image.get("uri").is_none());
        assert_eq!(image["mimeType"], "image/png");
        assert_eq!(
            view(&after, &bin, image["bufferView"].as_u64().expect("view")),
            std::fs::read(dir.path().join("tex.png")).expect("png")
        );
        // The weight animation: a zero for the new target at each key.
        let output = after["animations"][0]["samplers"][0]["output"]
            .as_u64()
            .expect("output");
        assert_ne!(output, 3);
        let accessor = &after["accessors"][output as usize];
        assert_eq!(accessor["count"], 4);
        let values = view(&after, &bin, accessor["bufferView"].as_u64().expect("view"));
        assert_eq!(values, f32_bytes(&[0.25, 0.0, 0.75, 0.0]));
        // Read back: the new target in the primitive's own space (the node's
        // scale undone), the other primitive still; the old target kept.
        let back = read_gltf_asset(&out).expect("read back");
        assert_eq!(back.parts[0].existing_targets, 2);
        let mesh = crate::read_mesh(&out).expect("mesh");
        let names: Vec<&str> = mesh
            .morph_targets()
            .iter()
            .map(|t| t.name.as_str())
            .collect();
        assert_eq!(names, ["old", "smile"]);
        let smile = &mesh.morph_targets()[1].position_deltas;
        assert!((smile.get(2) - Vec3::Y).length() < 1e-6, "{}", smile.get(2));
        assert_eq!(smile.get(3 + 2), Vec3::ZERO, "the other primitive is still");
        // The gltf crate (Bevy's reader) takes the still targets too.
        ::gltf::Gltf::from_slice(&std::fs::read(&out).expect("glb"))
            .expect("the gltf crate reads it");
    }

    #[test]
    fn primitives_that_disagree_on_their_targets_are_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let input = write_fixture(dir.path());
        let mut doc: Value =
            serde_json::from_slice(&std::fs::read(&input).expect("read")).expect("json");
        doc["meshes"][0]["primitives"][1]
            .as_object_mut()
            .expect("primitive")
            .remove("targets");
        std::fs::write(&input, serde_json::to_vec(&doc).expect("json")).expect("write");
        let asset = read_gltf_asset(&input).expect("asset");
        let out = dir.path().join("rig.glb");
        let error = write_gltf_asset(
            &asset,
            &["smile".to_owned()],
            &[PartTargets {
                part: 0,
                deltas: vec![VertexDeltas::still(3)],
            }],
            &AssetOptions::default(),
            &out,
        )
        .expect_err("refused");
        assert!(
            error
                .to_string()
                .contains("different numbers of morph targets"),
            "{error}"
        );
        assert!(!out.exists(), "nothing written");
    }
}
