//! # movemap-io
//!
//! File formats for movemap meshes: Wavefront OBJ, Stanford PLY and glTF 2.0
//! (`.gltf`, `.glb`). Every reader keeps the file's vertex order, reports a
//! malformed file with its name and the line, byte offset or glTF item at
//! fault, and never allocates more than the file's own size could justify.
//! Every writer writes atomically: a temporary file beside the target, then a
//! rename.
#![warn(missing_docs)]

pub mod anchors_json;
pub mod arkit_weights;
mod atomic;
pub mod au_csv;
pub mod bundled;
pub mod character;
mod error;
mod exr_parts;
pub mod frame_json;
pub mod gltf;
pub mod live;
pub mod maps_exr;
pub mod obj;
pub mod ply;
pub mod preview;
pub mod project_json;
pub mod reference_sidecar;
pub mod target;
pub mod template_json;

use std::path::Path;

use movemap_core::{LengthUnit, Mesh};

pub use atomic::{remove_pending_temp_files, write_atomic, write_bytes_atomic, write_json_atomic};
pub use error::{FormatError, FormatResult};
pub use ply::PlyEncoding;

/// A mesh file format, chosen by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront `.obj`.
    Obj,
    /// Stanford `.ply`.
    Ply,
    /// glTF 2.0 JSON, `.gltf`.
    Gltf,
    /// Binary glTF 2.0, `.glb`.
    Glb,
}

impl MeshFormat {
    /// The format named by `path`'s extension (case-insensitive).
    pub fn from_path(path: &Path) -> FormatResult<MeshFormat> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("obj") => Ok(MeshFormat::Obj),
            Some("ply") => Ok(MeshFormat::Ply),
            Some("gltf") => Ok(MeshFormat::Gltf),
            Some("glb") => Ok(MeshFormat::Glb),
            _ => Err(FormatError::UnknownFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// Options for [`write_mesh`].
#[derive(Clone, Debug, Default)]
pub struct WriteOptions {
    /// Encoding of PLY output.
    pub ply_encoding: PlyEncoding,
    /// How glTF/GLB output is written.
    pub glb: gltf::GlbOptions,
}

/// Reads a mesh from bytes in a known format. `path` names the file in
/// errors; for glTF, external buffers are looked up in `path`'s folder.
pub fn read_mesh_bytes(bytes: &[u8], format: MeshFormat, path: &Path) -> FormatResult<Mesh> {
    match format {
        MeshFormat::Obj => obj::read_obj(bytes, path),
        MeshFormat::Ply => ply::read_ply(bytes, path),
        MeshFormat::Gltf | MeshFormat::Glb => {
            let dir = match path.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            gltf::read_gltf(bytes, path, Some(dir))
        }
    }
}

/// Reads a mesh file, choosing the format by extension (`.vrm` is read as
/// the GLB it is).
///
/// The unit comes from the file where it records one (movemap's own OBJ/PLY
/// comments and glTF extras; glTF is metres otherwise), else it is
/// [`LengthUnit::Unknown`].
pub fn read_mesh(path: &Path) -> FormatResult<Mesh> {
    // A VRM (0.x or 1.0) is a GLB: read as one (written only by `rig`, which
    // keeps its extension).
    let vrm = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("vrm"));
    let format = if vrm {
        MeshFormat::Glb
    } else {
        MeshFormat::from_path(path)?
    };
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    read_mesh_bytes(&bytes, format, path)
}

/// Reads a mesh file and, when `unit` is given, sets its unit (without
/// changing coordinates), e.g. for OBJ files that do not record one.
pub fn read_mesh_with_unit(path: &Path, unit: Option<LengthUnit>) -> FormatResult<Mesh> {
    let mut mesh = read_mesh(path)?;
    if let Some(unit) = unit {
        mesh.set_unit(unit);
    }
    Ok(mesh)
}

/// Reads expression meshes that must share `neutral`'s topology (same vertex
/// count and polygons), in parallel, named by file stem (`jawOpen.obj` →
/// `jawOpen`). Errors name the file that differs, and a name used twice.
pub fn read_shapes(
    neutral: &Mesh,
    neutral_path: &Path,
    files: &[std::path::PathBuf],
) -> FormatResult<Vec<(String, Mesh)>> {
    use rayon::prelude::*;
    let shapes: Vec<(String, Mesh)> = files
        .par_iter()
        .map(|path| {
            let mesh = read_mesh(path)?;
            if mesh.vertex_count() != neutral.vertex_count() {
                return Err(FormatError::item(
                    path,
                    "vertices",
                    format!(
                        "{} vertices, but the neutral {} has {}",
                        mesh.vertex_count(),
                        neutral_path.display(),
                        neutral.vertex_count()
                    ),
                ));
            }
            if !mesh.has_same_topology(neutral) {
                return Err(FormatError::item(
                    path,
                    "faces",
                    format!(
                        "the polygons differ from those of the neutral {}",
                        neutral_path.display()
                    ),
                ));
            }
            let name = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or_default()
                .to_string();
            Ok((name, mesh))
        })
        .collect::<FormatResult<_>>()?;
    let mut names: Vec<(&str, &Path)> = shapes
        .iter()
        .map(|(n, _)| n.as_str())
        .zip(files.iter().map(|p| p.as_path()))
        .collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(FormatError::item(
            w[1].1,
            "name",
            format!(
                "channel name {:?} is also taken by {}",
                w[0].0,
                w[0].1.display()
            ),
        ));
    }
    Ok(shapes)
}

/// Writes a mesh file atomically, choosing the format by extension. OBJ and
/// PLY hold the base shape only; glTF/GLB hold morph targets too.
pub fn write_mesh(path: &Path, mesh: &Mesh, options: &WriteOptions) -> FormatResult<()> {
    let format = MeshFormat::from_path(path)?;
    let name = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("mesh")
        .to_string();
    write_atomic(path, |out| match format {
        MeshFormat::Obj => obj::write_obj(mesh, out, path),
        MeshFormat::Ply => ply::write_ply(mesh, options.ply_encoding, out, path),
        MeshFormat::Glb => gltf::write_glb_with(mesh, &name, None, &options.glb, out, path),
        MeshFormat::Gltf => gltf::write_gltf_embedded(mesh, &name, &options.glb, out, path),
    })
}
