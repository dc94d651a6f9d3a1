//! glTF 2.0 (`.gltf` and `.glb`): reader and GLB writer with morph targets.
//!
//! Read: every mesh primitive of the default scene (or of every mesh when the
//! file has no scene), with node transforms applied; triangle lists, strips
//! and fans, indexed or not; `POSITION`, `NORMAL`, `TEXCOORD_0` (float or
//! normalised integers); morph targets, dense or sparse, named by
//! `mesh.extras.targetNames`. Buffers come from the GLB's BIN chunk, from
//! `data:` URIs, or from files inside the glTF file's own folder; any other
//! URI (absolute, `..`, a URL) is refused. Compressed and quantized data
//! (`EXT_meshopt_compression`, `KHR_draco_mesh_compression`,
//! `KHR_mesh_quantization`) is decoded as it is read.
//!
//! Written: one GLB, one mesh with one triangle primitive, in metres (glTF's
//! unit: positions and deltas converted from the mesh's unit, so that
//! Blender, three.js and Unity show it life size) with normals (the mesh's
//! own, else smooth ones; NORMAL morph targets under
//! [`GlbOptions::normal_targets`]). The first N
//! vertices are the mesh's N vertices in order; copies made where texture
//! coordinates or normals differ between corners of one vertex (UV seams)
//! follow, and `mesh.extras.movemap.seamCopySource` gives each copy's source
//! vertex. Polygon sizes, groups, materials and the unit are kept in
//! `mesh.extras.movemap` too, so that reading the file back gives the same
//! polygons and vertex order. Morph targets are stored sparse when that is
//! smaller. Texture coordinates are stored with v flipped (glTF's v points
//! down), which can change the last bit of a v coordinate.

mod accessors;
mod animation;
mod asset;
mod buffers;
mod container;
mod draco;
mod extras;
mod look;
mod meshopt;
mod read;
#[cfg(test)]
mod tests;
mod vrm;
mod write;

pub use animation::MorphAnimation;
pub use asset::{
    read_gltf_asset, write_gltf_asset, AssetOptions, AssetPart, GltfAsset, PartTargets,
};
pub use read::read_gltf;
pub use vrm::VrmExpressions;
pub use write::{
    write_glb, write_glb_animated, write_glb_animated_file, write_glb_with, write_gltf_embedded,
    GlbOptions, GlbTargetWriter,
};
