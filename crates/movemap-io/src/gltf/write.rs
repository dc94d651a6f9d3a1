//! Writing one GLB (or a `.gltf` with its buffer embedded): one mesh, one
//! triangle primitive, seam copies after the mesh's own vertices, morph
//! targets sparse where smaller; positions and their deltas in metres,
//! smooth normals where the mesh has none.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use movemap_core::glam::{Vec2, Vec3};
use movemap_core::{unit_vertex_normals, LengthUnit, Mesh, MorphNormals, VertexDeltas};
use serde_json::{json, Value};

use super::animation::{animation_json, MorphAnimation};
use super::extras::{label_runs, runs_of, MovemapExtras};
use crate::{FormatError, FormatResult};

// ---------------------------------------------------------------- writing

/// How a GLB is written, beyond the mesh itself.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GlbOptions {
    /// Give every morph target a NORMAL delta too (the smooth normals of
    /// its shape at weight 1 minus the base's), so that shading follows an
    /// expression. Off by default: viewers look right without for most
    /// expressions, and it about doubles the morph data (the MakeHuman
    /// head's 86-channel rig: 2.1 → 4.3 MB).
    pub normal_targets: bool,
}

/// Changes of a normal shorter than this are not stored (a unit vector's
/// change; 1e-4 is 0.006°).
pub(super) const NORMAL_DELTA_KEEP_ABOVE: f32 = 1e-4;

/// The factor that takes `unit` to metres, glTF's unit: 1 where the unit
/// is not known (the data is written as it is, and said to be of unknown
/// unit).
fn metres_per(unit: LengthUnit) -> f64 {
    unit.metres_per_unit().unwrap_or(1.0)
}

/// `v` scaled by `scale` ([`movemap_core::rescaled`]), as it is at 1.
fn scaled(v: Vec3, scale: f64) -> Vec3 {
    if scale == 1.0 {
        return v;
    }
    movemap_core::rescaled(v, scale)
}

/// The GLB's vertices: the mesh's own, then seam copies.
pub(super) struct SplitVertices {
    /// glTF vertex of every corner.
    pub(super) vertex_of_corner: Vec<u32>,
    /// Source vertex of each copy past the mesh's vertex count.
    pub(super) copy_source: Vec<u32>,
    pub(super) uvs: Option<Vec<Vec2>>,
    pub(super) normals: Option<Vec<Vec3>>,
}

pub(super) fn split_seams(mesh: &Mesh) -> SplitVertices {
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

/// A piece of the BIN chunk: bytes made here, or data borrowed from the
/// mesh and encoded as it is written (a rig's morph targets are not copied).
enum Piece<'a> {
    Bytes(Vec<u8>),
    Floats(&'a [Vec3]),
    /// Vectors written scaled (a unit's data in metres), block by block.
    ScaledFloats(&'a [Vec3], f64),
    Indices(&'a [u32]),
}

impl<'a> Piece<'a> {
    /// `values` scaled by `scale`: borrowed as they lie when the scale is 1.
    fn vectors(values: &'a [Vec3], scale: f64) -> Piece<'a> {
        if scale == 1.0 {
            Piece::Floats(values)
        } else {
            Piece::ScaledFloats(values, scale)
        }
    }

    fn len(&self) -> usize {
        match self {
            Piece::Bytes(b) => b.len(),
            Piece::Floats(v) | Piece::ScaledFloats(v, _) => v.len() * 12,
            Piece::Indices(i) => i.len() * 4,
        }
    }

    fn write(&self, out: &mut dyn Write) -> std::io::Result<()> {
        match self {
            Piece::Bytes(b) => out.write_all(b),
            Piece::Floats(values) => write_words(bytemuck::cast_slice(values), out),
            Piece::ScaledFloats(values, scale) => {
                let mut block: Vec<Vec3> = Vec::with_capacity(4096);
                for chunk in values.chunks(4096) {
                    block.clear();
                    block.extend(chunk.iter().map(|&v| scaled(v, *scale)));
                    write_words(bytemuck::cast_slice(&block), out)?;
                }
                Ok(())
            }
            Piece::Indices(indices) => write_words(indices, out),
        }
    }
}

/// Writes 32-bit words little-endian (glTF's order): as they lie in memory
/// where that is the machine's order, else word by word.
fn write_words(words: &[u32], out: &mut dyn Write) -> std::io::Result<()> {
    if cfg!(target_endian = "little") {
        return out.write_all(bytemuck::cast_slice(words));
    }
    let mut buffer = Vec::with_capacity(4096 * 4);
    for block in words.chunks(4096) {
        buffer.clear();
        buffer.extend(block.iter().flat_map(|w| w.to_le_bytes()));
        out.write_all(&buffer)?;
    }
    Ok(())
}

/// Builds the BIN chunk (as pieces, written at the end) and the JSON lists
/// that describe it.
#[derive(Default)]
pub(super) struct BinBuilder<'a> {
    pieces: Vec<Piece<'a>>,
    /// Where this builder's pieces start in the BIN chunk, and the views
    /// and accessors made before it (a GLB written in steps).
    start: usize,
    view_base: usize,
    accessor_base: usize,
    len: usize,
    pub(super) views: Vec<Value>,
    pub(super) accessors: Vec<Value>,
}

pub(super) const ARRAY_BUFFER: u32 = 34962;
pub(super) const ELEMENT_ARRAY_BUFFER: u32 = 34963;
pub(super) const FLOAT: u32 = 5126;
pub(super) const UNSIGNED_SHORT: u32 = 5123;
pub(super) const UNSIGNED_INT: u32 = 5125;

impl<'a> BinBuilder<'a> {
    /// A builder continuing a BIN chunk of `start` bytes with `views` views
    /// and `accessors` accessors made before it.
    pub(super) fn after(start: usize, views: usize, accessors: usize) -> BinBuilder<'a> {
        BinBuilder {
            start,
            view_base: views,
            accessor_base: accessors,
            ..BinBuilder::default()
        }
    }

    /// The end of this builder's pieces in the BIN chunk.
    fn end(&self) -> usize {
        self.start + self.len
    }

    fn view_of(&mut self, piece: Piece<'a>, target: Option<u32>) -> usize {
        let pad = self.end().next_multiple_of(4) - self.end();
        if pad > 0 {
            self.pieces.push(Piece::Bytes(vec![0; pad]));
            self.len += pad;
        }
        let mut view = json!({"buffer": 0, "byteOffset": self.end(), "byteLength": piece.len()});
        if let Some(target) = target {
            view["target"] = json!(target);
        }
        self.len += piece.len();
        self.pieces.push(piece);
        self.views.push(view);
        self.view_base + self.views.len() - 1
    }

    pub(super) fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        self.view_of(Piece::Bytes(bytes.to_vec()), target)
    }

    pub(super) fn accessor(&mut self, accessor: Value) -> usize {
        self.accessors.push(accessor);
        self.accessor_base + self.accessors.len() - 1
    }

    /// The BIN chunk's length, padded to 4 bytes.
    pub(super) fn padded_len(&self) -> usize {
        self.end().next_multiple_of(4)
    }

    /// Writes this builder's pieces.
    fn write_pieces(&self, out: &mut dyn Write) -> std::io::Result<()> {
        for piece in &self.pieces {
            piece.write(out)?;
        }
        Ok(())
    }

    /// Writes the BIN chunk's content, padded to 4 bytes with zeros.
    pub(super) fn write_to(&self, out: &mut dyn Write) -> std::io::Result<()> {
        self.write_pieces(out)?;
        out.write_all(&[0; 3][..self.padded_len() - self.end()])
    }

    /// The BIN chunk as bytes (for a buffer embedded in a `.gltf`).
    fn to_bytes(&self) -> Vec<u8> {
        let mut bytes = Vec::with_capacity(self.padded_len());
        self.write_to(&mut bytes).expect("writing to memory");
        bytes
    }

    pub(super) fn floats<const N: usize>(
        &mut self,
        values: &[[f32; N]],
        with_bounds: bool,
    ) -> usize {
        let bytes: Vec<u8> = values
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let view = self.view_of(Piece::Bytes(bytes), Some(ARRAY_BUFFER));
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

    /// A morph target's deltas over the GLB's `total` vertices (the
    /// mesh's, then the seam copies of `copy_source`), each scaled by
    /// `scale`: sparse when fewer than about 3/4 of the vertices move, dense
    /// otherwise. A target stored sparse, without seam copies, is written
    /// from where it lies.
    fn deltas(&mut self, deltas: &'a VertexDeltas, copy_source: &[u32], scale: f64) -> usize {
        self.deltas_from(deltas, copy_source, scale, Some(deltas))
    }

    /// [`BinBuilder::deltas`] of deltas that do not outlive the builder,
    /// without seam copies and unscaled: copied into the BIN chunk.
    pub(super) fn deltas_copied(&mut self, deltas: &VertexDeltas) -> usize {
        self.deltas_from(deltas, &[], 1.0, None)
    }

    /// [`BinBuilder::deltas`] of deltas made for the file (normal changes):
    /// copied into the BIN chunk, as they do not outlive the builder.
    fn owned_deltas(&mut self, deltas: VertexDeltas, copy_source: &[u32]) -> usize {
        self.deltas_from(&deltas, copy_source, 1.0, None)
    }

    /// [`BinBuilder::deltas`], borrowing the stored data where `borrowable`
    /// (the same deltas, living as long as the builder) is given.
    fn deltas_from(
        &mut self,
        deltas: &VertexDeltas,
        copy_source: &[u32],
        scale: f64,
        borrowable: Option<&'a VertexDeltas>,
    ) -> usize {
        let n = deltas.len();
        let total = n + copy_source.len();
        let copies: Vec<(u32, Vec3)> = copy_source
            .iter()
            .enumerate()
            .map(|(k, &s)| ((n + k) as u32, deltas.get(s as usize)))
            .filter(|(_, d)| *d != Vec3::ZERO)
            .map(|(v, d)| (v, scaled(d, scale)))
            .collect();
        let moved = deltas.moving_count() + copies.len();
        let (stored_indices, stored_values) = deltas.stored();
        if moved * 16 >= total * 12 {
            if let Some(stored_values) = borrowable
                .map(|b| b.stored())
                .filter(|(indices, _)| indices.is_none() && copy_source.is_empty())
                .map(|(_, values)| values)
            {
                // Stored dense, no copies: written from where it lies.
                let (min, max) = bounds(stored_values.iter().map(|&d| scaled(d, scale).to_array()));
                let view = self.view_of(Piece::vectors(stored_values, scale), Some(ARRAY_BUFFER));
                return self.accessor(json!({
                    "bufferView": view, "componentType": FLOAT, "count": total, "type": "VEC3",
                    "min": min, "max": max,
                }));
            }
            let values: Vec<[f32; 3]> = deltas
                .iter()
                .chain(copy_source.iter().map(|&s| deltas.get(s as usize)))
                .map(|d| scaled(d, scale).to_array())
                .collect();
            return self.floats(&values, true);
        }
        // A sparse accessor needs at least one entry: store vertex 0 as is.
        let moving: Vec<(u32, Vec3)>;
        let entries: &[(u32, Vec3)] = if moved == 0 {
            moving = vec![(0, scaled(deltas.get(0), scale))];
            &moving
        } else {
            &copies
        };
        let all_stored_move = stored_values.iter().all(|d| *d != Vec3::ZERO);
        let (min, max) = bounds(
            deltas
                .moving()
                .map(|(v, d)| (v, scaled(d, scale)))
                .chain(entries.iter().copied())
                .map(|(_, d)| d.to_array())
                .chain((moved < total).then_some([0.0; 3])),
        );
        let count = if moved == 0 { 1 } else { moved };
        let borrowed = borrowable
            .map(|b| b.stored())
            .filter(|_| moved > 0 && total > u16::MAX as usize && all_stored_move)
            .filter(|_| copies.is_empty() && stored_indices.is_some());
        let (index_view, index_type, value_view) = match borrowed {
            // Borrowed: the stored entries (no copies).
            Some((Some(indices), values)) => (
                self.view_of(Piece::Indices(indices), None),
                UNSIGNED_INT,
                self.view_of(Piece::vectors(values, scale), None),
            ),
            _ => {
                let list: Vec<(u32, Vec3)> = if moved == 0 {
                    entries.to_vec()
                } else {
                    deltas
                        .moving()
                        .map(|(v, d)| (v, scaled(d, scale)))
                        .chain(copies.iter().copied())
                        .collect()
                };
                let (index_bytes, index_type): (Vec<u8>, u32) = if total <= u16::MAX as usize {
                    (
                        list.iter()
                            .flat_map(|&(i, _)| (i as u16).to_le_bytes())
                            .collect(),
                        UNSIGNED_SHORT,
                    )
                } else {
                    (
                        list.iter().flat_map(|&(i, _)| i.to_le_bytes()).collect(),
                        UNSIGNED_INT,
                    )
                };
                let index_view = self.view_of(Piece::Bytes(index_bytes), None);
                let value_bytes: Vec<u8> = list
                    .iter()
                    .flat_map(|(_, d)| d.to_array())
                    .flat_map(f32::to_le_bytes)
                    .collect();
                (
                    index_view,
                    index_type,
                    self.view_of(Piece::Bytes(value_bytes), None),
                )
            }
        };
        self.accessor(json!({
            "componentType": FLOAT, "count": total, "type": "VEC3",
            "min": min, "max": max,
            "sparse": {
                "count": count,
                "indices": {"bufferView": index_view, "componentType": index_type},
                "values": {"bufferView": value_view},
            },
        }))
    }
}

pub(super) fn bounds<const N: usize>(
    values: impl Iterator<Item = [f32; N]>,
) -> (Vec<f32>, Vec<f32>) {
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

/// What every GLB of a mesh holds before its morph targets: the attributes,
/// the triangle indices and movemap's extras; and what its targets are
/// written with.
#[derive(Clone)]
struct Base {
    attributes: serde_json::Map<String, Value>,
    index_accessor: usize,
    copy_source: Vec<u32>,
    movemap: MovemapExtras,
    /// Metres per unit of the mesh's data.
    scale: f64,
    /// The base's smooth normals, for NORMAL morph targets when asked.
    normals: Option<std::sync::Arc<MorphNormals>>,
}

impl Base {
    /// The `targets` entry of a morph target: its POSITION deltas in
    /// metres and, when asked, its NORMAL deltas.
    fn target<'a>(&self, deltas: &'a VertexDeltas, bin: &mut BinBuilder<'a>) -> Value {
        let mut target = json!({"POSITION": bin.deltas(deltas, &self.copy_source, self.scale)});
        if let Some(normals) = &self.normals {
            let changes = normals.deltas(deltas, NORMAL_DELTA_KEEP_ABOVE);
            target["NORMAL"] = json!(bin.owned_deltas(changes, &self.copy_source));
        }
        target
    }
}

fn base(
    mesh: &Mesh,
    options: &GlbOptions,
    bin: &mut BinBuilder,
    path: &Path,
) -> FormatResult<Base> {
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
    let scale = metres_per(mesh.unit());
    let positions: Vec<[f32; 3]> = (0..total)
        .map(|v| scaled(mesh.positions()[source_of(v)], scale).to_array())
        .collect();
    let mut attributes = serde_json::Map::new();
    attributes.insert("POSITION".into(), json!(bin.floats(&positions, true)));
    let triangles = || mesh.triangles();
    let morph_normals = options
        .normal_targets
        .then(|| std::sync::Arc::new(MorphNormals::new(mesh.positions(), &triangles())));
    // The mesh's own normals, else smooth ones (a seam copy takes its
    // source's: UV seams are not creases).
    let normals: Vec<Vec3> = match (&split.normals, &morph_normals) {
        (Some(own), _) => own.clone(),
        (None, Some(morph)) => (0..total).map(|v| morph.base()[source_of(v)]).collect(),
        (None, None) => {
            let smooth = unit_vertex_normals(mesh.positions(), &triangles());
            (0..total).map(|v| smooth[source_of(v)]).collect()
        }
    };
    let values: Vec<[f32; 3]> = normals.iter().map(|v| v.to_array()).collect();
    attributes.insert("NORMAL".into(), json!(bin.floats(&values, false)));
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
    let index_view = bin.view_of(Piece::Bytes(index_bytes), Some(ELEMENT_ARRAY_BUFFER));
    let index_accessor = bin.accessor(json!({
        "bufferView": index_view, "componentType": index_type, "count": indices.len(), "type": "SCALAR",
    }));
    let movemap = MovemapExtras {
        version: 1,
        unit: Some(
            match mesh.unit() {
                LengthUnit::Unknown => LengthUnit::Unknown,
                _ => LengthUnit::Metre,
            }
            .symbol()
            .to_string(),
        ),
        vertex_count: n,
        seam_copy_source: split.copy_source.clone(),
        face_sizes: runs_of(mesh.faces().map(|f| f.len() as u32)),
        groups: label_runs(mesh.groups()),
        materials: label_runs(mesh.materials()),
    };
    Ok(Base {
        attributes,
        index_accessor,
        copy_source: split.copy_source,
        movemap,
        scale,
        normals: morph_normals,
    })
}

/// [`base`] and the mesh's own morph targets (their `targets` entries).
fn base_with_targets<'a>(
    mesh: &'a Mesh,
    options: &GlbOptions,
    bin: &mut BinBuilder<'a>,
    path: &Path,
) -> FormatResult<(Base, Vec<Value>)> {
    let base = base(mesh, options, bin, path)?;
    let targets = mesh
        .morph_targets()
        .iter()
        .map(|t| base.target(&t.position_deltas, bin))
        .collect();
    Ok((base, targets))
}

/// The glTF document: one node, one mesh with one primitive.
#[allow(clippy::too_many_arguments)]
fn assemble(
    name: &str,
    base: Base,
    targets: Vec<Value>,
    names: &[&str],
    animations: Vec<Value>,
    views: Vec<Value>,
    accessors: Vec<Value>,
    bin_length: usize,
) -> Value {
    let mut primitive =
        json!({"attributes": base.attributes, "indices": base.index_accessor, "mode": 4});
    let mut gltf_mesh = json!({
        "name": name,
        "primitives": [],
        "extras": {"targetNames": names, "movemap": base.movemap},
    });
    if !targets.is_empty() {
        gltf_mesh["weights"] = json!(vec![0.0f32; targets.len()]);
        primitive["targets"] = json!(targets);
    }
    gltf_mesh["primitives"] = json!([primitive]);
    let mut document = json!({
        "asset": {"version": "2.0", "generator": concat!("movemap ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": name}],
        "meshes": [gltf_mesh],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin_length}],
    });
    if !animations.is_empty() {
        document["animations"] = json!(animations);
    }
    document
}

/// The JSON document and BIN chunk of a mesh.
fn build_document<'a>(
    mesh: &'a Mesh,
    name: &str,
    animation: Option<&MorphAnimation>,
    options: &GlbOptions,
    path: &Path,
) -> FormatResult<(Value, BinBuilder<'a>)> {
    let mut bin = BinBuilder::default();
    let (base, targets) = base_with_targets(mesh, options, &mut bin, path)?;
    let names: Vec<&str> = mesh
        .morph_targets()
        .iter()
        .map(|t| t.name.as_str())
        .collect();
    let animations = match animation {
        Some(animation) => vec![animation_json(animation, targets.len(), &mut bin, path)?],
        None => Vec::new(),
    };
    let bin_length = bin.padded_len();
    let document = assemble(
        name,
        base,
        targets,
        &names,
        animations,
        std::mem::take(&mut bin.views),
        std::mem::take(&mut bin.accessors),
        bin_length,
    );
    Ok((document, bin))
}

/// Writes a GLB: header, JSON chunk, then a BIN chunk of `bin_length`
/// bytes (a multiple of 4) that `write_bin` writes (glTF 2.0 §4.4).
fn write_glb_chunks(
    document: &Value,
    bin_length: usize,
    write_bin: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    out: &mut dyn Write,
    path: &Path,
) -> FormatResult<()> {
    let mut json_bytes = serde_json::to_vec(document)
        .map_err(|e| FormatError::item(path, "document", e.to_string()))?;
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    write_glb_head(&json_bytes, bin_length, out, path)?;
    write_bin(out).map_err(|e| FormatError::io(path, e))
}

/// Writes a GLB's header, its JSON chunk (`json_bytes`, a multiple of 4
/// long) and the header of a BIN chunk of `bin_length` bytes.
pub(super) fn write_glb_head(
    json_bytes: &[u8],
    bin_length: usize,
    out: &mut dyn Write,
    path: &Path,
) -> FormatResult<()> {
    let length = 12 + 8 + json_bytes.len() + 8 + bin_length;
    let length = u32::try_from(length)
        .map_err(|_| FormatError::item(path, "buffers[0]", "GLB would exceed 4 GiB"))?;
    let mut write = || -> std::io::Result<()> {
        out.write_all(b"glTF")?;
        out.write_all(&2u32.to_le_bytes())?;
        out.write_all(&length.to_le_bytes())?;
        out.write_all(&(json_bytes.len() as u32).to_le_bytes())?;
        out.write_all(b"JSON")?;
        out.write_all(json_bytes)?;
        out.write_all(&(bin_length as u32).to_le_bytes())?;
        out.write_all(b"BIN\0")
    };
    write().map_err(|e| FormatError::io(path, e))
}

/// Writes `mesh` (base shape and morph targets) as a binary glTF (GLB)
/// with the default [`GlbOptions`]. `name` names the glTF mesh and node.
///
/// Positions and deltas are written in metres (glTF's unit), converted
/// from the mesh's unit (as they are where it is unknown), and the file
/// says `m`; reading it back gives the mesh in metres. Normals are the
/// mesh's own, or smooth ones (area-weighted) where it has none.
pub fn write_glb(mesh: &Mesh, name: &str, out: &mut dyn Write, path: &Path) -> FormatResult<()> {
    write_glb_with(mesh, name, None, &GlbOptions::default(), out, path)
}

/// [`write_glb`] with, optionally, an animation of the morph-target weights.
pub fn write_glb_animated(
    mesh: &Mesh,
    name: &str,
    animation: Option<&MorphAnimation>,
    out: &mut dyn Write,
    path: &Path,
) -> FormatResult<()> {
    write_glb_with(mesh, name, animation, &GlbOptions::default(), out, path)
}

/// [`write_glb_animated`] with `options`.
pub fn write_glb_with(
    mesh: &Mesh,
    name: &str,
    animation: Option<&MorphAnimation>,
    options: &GlbOptions,
    out: &mut dyn Write,
    path: &Path,
) -> FormatResult<()> {
    let (document, bin) = build_document(mesh, name, animation, options, path)?;
    write_glb_chunks(
        &document,
        bin.padded_len(),
        |out| bin.write_to(out),
        out,
        path,
    )
}

/// Writes `mesh` with `animation` to the `.glb` file `path`, atomically;
/// the glTF mesh and node are named after the file. Any other extension is
/// refused before anything is written.
pub fn write_glb_animated_file(
    path: &Path,
    mesh: &Mesh,
    animation: &MorphAnimation,
) -> FormatResult<()> {
    if crate::MeshFormat::from_path(path)? != crate::MeshFormat::Glb {
        return Err(FormatError::unusable(
            path,
            "an animation is written as .glb",
        ));
    }
    let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("rig");
    crate::write_atomic(path, |out| {
        write_glb_animated(mesh, name, Some(animation), out, path)
    })
}

/// Writes `mesh` as a `.gltf` JSON file with its buffer embedded as a
/// `data:` URI; in metres, with normals, as [`write_glb`].
pub fn write_gltf_embedded(
    mesh: &Mesh,
    name: &str,
    options: &GlbOptions,
    out: &mut dyn Write,
    path: &Path,
) -> FormatResult<()> {
    use base64::Engine as _;
    let (mut document, bin) = build_document(mesh, name, None, options, path)?;
    document["buffers"][0]["uri"] = json!(format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bin.to_bytes())
    ));
    serde_json::to_writer(out, &document)
        .map_err(|e| FormatError::item(path, "document", e.to_string()))
}

/// A GLB written morph target by morph target, for rigs too large to hold
/// whole: the mesh's data and each target's are written to the output's
/// temporary file as they come, after room left for the JSON chunk (its
/// size bounded from the target names given up front), and
/// [`GlbTargetWriter::finish`] fills in the header and the JSON (padded with
/// spaces to the room left) and renames the file over the target. Memory
/// stays one target's, and every byte is written once; the file holds the
/// document and data [`write_glb`] writes for the same mesh and targets.
pub struct GlbTargetWriter {
    path: std::path::PathBuf,
    name: String,
    file: crate::atomic::AtomicFile,
    json_room: usize,
    bin_end: usize,
    views: Vec<Value>,
    accessors: Vec<Value>,
    base: Base,
    vertex_count: usize,
    names: Vec<String>,
    targets: Vec<Value>,
}

/// The most JSON one morph target adds besides its name: its accessor
/// (f32 bounds are at most 16 characters each), up to three buffer views,
/// its `targets` entry and its weight.
const TARGET_JSON_BOUND: usize = 1024;

impl GlbTargetWriter {
    /// Starts the GLB at `path` with `mesh` (its base shape and any morph
    /// targets it has), to be followed by one [`GlbTargetWriter::push`] per
    /// name of `target_names`, in order; `name` names the glTF mesh and
    /// node. Deltas pushed are in the mesh's unit (written in metres).
    pub fn new(
        mesh: &Mesh,
        name: &str,
        target_names: &[String],
        options: &GlbOptions,
        path: &Path,
    ) -> FormatResult<GlbTargetWriter> {
        let mut names: Vec<String> = mesh
            .morph_targets()
            .iter()
            .map(|t| t.name.clone())
            .collect();
        for n in target_names {
            if names.contains(n) {
                return Err(FormatError::item(
                    path,
                    format!("morph target {n:?}"),
                    "is named twice",
                ));
            }
            names.push(n.clone());
        }
        let mut file = crate::atomic::AtomicFile::create(path)?;
        let mut bin = BinBuilder::default();
        let (base, targets) = base_with_targets(mesh, options, &mut bin, path)?;
        let per_target = TARGET_JSON_BOUND * if options.normal_targets { 2 } else { 1 };
        // Room for the JSON: the document as it is now, plus the bound of
        // every target still to come and its name (escaped, at most six
        // bytes per byte).
        let now = assemble(
            name,
            base.clone(),
            targets.clone(),
            &names.iter().map(String::as_str).collect::<Vec<_>>(),
            Vec::new(),
            bin.views.clone(),
            bin.accessors.clone(),
            u32::MAX as usize,
        );
        let now_len = serde_json::to_vec(&now)
            .map_err(|e| FormatError::item(path, "document", e.to_string()))?
            .len();
        let json_room = (now_len
            + 64
            + target_names
                .iter()
                .map(|n| per_target + 6 * n.len())
                .sum::<usize>())
        .next_multiple_of(4);
        let io = |e: std::io::Error| FormatError::io(path, e);
        let out = file.out();
        std::io::Write::write_all(out, &vec![0u8; 12 + 8 + json_room + 8]).map_err(io)?;
        bin.write_pieces(out).map_err(io)?;
        Ok(GlbTargetWriter {
            path: path.to_path_buf(),
            name: name.to_string(),
            file,
            json_room,
            bin_end: bin.end(),
            views: std::mem::take(&mut bin.views),
            accessors: std::mem::take(&mut bin.accessors),
            base,
            vertex_count: mesh.vertex_count(),
            names,
            targets,
        })
    }

    /// Adds the next morph target. Errors when all the names given are
    /// used, or `deltas` does not have one finite value per vertex.
    pub fn push(&mut self, deltas: &VertexDeltas) -> FormatResult<()> {
        let Some(name) = self.names.get(self.targets.len()) else {
            return Err(FormatError::item(
                &self.path,
                "morph targets",
                format!("more than the {} named", self.names.len()),
            ));
        };
        let target = format!("morph target {name:?}");
        if deltas.len() != self.vertex_count {
            return Err(FormatError::item(
                &self.path,
                target,
                format!("{} deltas for {} vertices", deltas.len(), self.vertex_count),
            ));
        }
        if deltas.stored().1.iter().any(|d| !d.is_finite()) {
            return Err(FormatError::item(
                &self.path,
                target,
                "a delta is not finite",
            ));
        }
        let mut bin = BinBuilder::after(self.bin_end, self.views.len(), self.accessors.len());
        let target = self.base.target(deltas, &mut bin);
        bin.write_pieces(self.file.out())
            .map_err(|e| FormatError::io(&self.path, e))?;
        self.bin_end = bin.end();
        self.views.append(&mut bin.views);
        self.accessors.append(&mut bin.accessors);
        self.targets.push(target);
        Ok(())
    }

    /// Writes the header and the JSON and renames the file over the target.
    /// Errors when fewer targets were pushed than named.
    pub fn finish(mut self) -> FormatResult<()> {
        use std::io::{Seek, SeekFrom, Write as _};
        let path = self.path;
        if self.targets.len() != self.names.len() {
            return Err(FormatError::item(
                &path,
                "morph targets",
                format!(
                    "{} of the {} named were written",
                    self.targets.len(),
                    self.names.len()
                ),
            ));
        }
        let io = |e: std::io::Error| FormatError::io(&path, e);
        let bin_length = self.bin_end.next_multiple_of(4);
        let names: Vec<&str> = self.names.iter().map(String::as_str).collect();
        let document = assemble(
            &self.name,
            self.base,
            self.targets,
            &names,
            Vec::new(),
            self.views,
            self.accessors,
            bin_length,
        );
        let mut json_bytes = serde_json::to_vec(&document)
            .map_err(|e| FormatError::item(&path, "document", e.to_string()))?;
        if json_bytes.len() > self.json_room {
            return Err(FormatError::item(
                &path,
                "document",
                format!(
                    "{} bytes of JSON exceed the {} left for it",
                    json_bytes.len(),
                    self.json_room
                ),
            ));
        }
        json_bytes.resize(self.json_room, b' ');
        let out = self.file.out();
        out.write_all(&[0; 3][..bin_length - self.bin_end])
            .map_err(io)?;
        out.seek(SeekFrom::Start(0)).map_err(io)?;
        write_glb_head(&json_bytes, bin_length, out, &path)?;
        self.file.commit()
    }
}
