//! `movemap pack-reference`: builds `assets/ict/` from the ICT-FaceKit files.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use movemap_core::ict::{
    bundled_vertex_ids, BUNDLED_REGIONS, ICT_FACE_COUNT, ICT_FEATURES, ICT_REGIONS,
    ICT_VERTEX_COUNT,
};
use movemap_core::{exact_deltas, FaceLabels, LengthUnit, Mesh, MorphTarget};
use serde_json::json;

/// Arguments of `movemap pack-reference`.
#[derive(clap::Args)]
pub struct Args {
    /// The ICT-FaceKit folder (holding FaceXModel/ and LICENSE).
    #[arg(long, default_value = "../shared/data/ict")]
    pub ict: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "assets/ict")]
    pub out: PathBuf,
}

/// The expression OBJ files of an ICT-FaceKit folder, sorted by name: every
/// `.obj` except the neutral mesh and the identity modes.
pub fn expression_files(face_dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(face_dir)
        .with_context(|| format!("cannot list {}", face_dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            p.extension().is_some_and(|e| e == "obj")
                && stem != "generic_neutral_mesh"
                && !stem.starts_with("identity")
        })
        .collect();
    files.sort();
    Ok(files)
}

/// Runs `movemap pack-reference`.
pub fn run(args: &Args) -> Result<()> {
    crate::outputs::check(&[&args.ict], &[], &[&args.out])?;
    let face_dir = args.ict.join("FaceXModel");
    let neutral_path = face_dir.join("generic_neutral_mesh.obj");
    let neutral = movemap_io::read_mesh_with_unit(&neutral_path, Some(LengthUnit::Centimetre))?;
    if neutral.vertex_count() != ICT_VERTEX_COUNT as usize {
        bail!(
            "{}: {} vertices, expected the ICT topology's {ICT_VERTEX_COUNT}",
            neutral_path.display(),
            neutral.vertex_count()
        );
    }
    let files = expression_files(&face_dir)?;
    if files.is_empty() {
        bail!("{}: no expression OBJ files", face_dir.display());
    }
    let shapes = movemap_io::read_shapes(&neutral, &neutral_path, &files)?;

    if neutral.face_count() != ICT_FACE_COUNT as usize {
        bail!(
            "{}: {} faces, expected the ICT topology's {ICT_FACE_COUNT}",
            neutral_path.display(),
            neutral.face_count()
        );
    }
    // ICT regions as groups, by polygon range (from ICT-FaceKit's README).
    let mut parts = neutral.into_parts();
    parts.groups = FaceLabels {
        names: ICT_REGIONS.iter().map(|r| r.name.to_string()).collect(),
        of_face: ICT_REGIONS
            .iter()
            .enumerate()
            .flat_map(|(i, r)| r.faces.clone().map(move |_| i as u32))
            .collect(),
    };
    let neutral = Mesh::new(parts)?;
    let keep = bundled_vertex_ids();
    // Faces with a vertex outside the kept regions go; unused group names too.
    let mut reference = neutral.select_vertices(&keep)?;

    let mut inexact_total = 0;
    for (name, shape) in &shapes {
        let moved: Vec<_> = keep
            .iter()
            .map(|&v| shape.positions()[v as usize])
            .collect();
        let (deltas, inexact) = exact_deltas(reference.positions(), &moved);
        inexact_total += inexact;
        reference.push_morph_target(MorphTarget {
            name: name.clone(),
            position_deltas: deltas.into(),
        })?;
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let glb_path = args.out.join("reference.glb");
    movemap_io::write_mesh(&glb_path, &reference, &Default::default())?;

    let index_of: std::collections::HashMap<u32, u32> = keep
        .iter()
        .enumerate()
        .map(|(i, &v)| (v, i as u32))
        .collect();
    let read_ids = |key: &str| -> Result<Vec<u32>> {
        let path = face_dir.join("vertex_indices.json");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
        let ids: Vec<u32> = serde_json::from_value(value[key].clone())
            .with_context(|| format!("{}: {key} is not a list of vertex ids", path.display()))?;
        Ok(ids
            .iter()
            .filter_map(|v| index_of.get(v).copied())
            .collect())
    };
    let mut regions = Vec::new();
    let mut start = 0u32;
    for region in ICT_REGIONS
        .iter()
        .filter(|r| BUNDLED_REGIONS.contains(&r.name))
    {
        let len = region.vertices.end - region.vertices.start;
        regions.push(json!({
            "name": region.name,
            "vertices": [start, start + len],
            "ict_vertices": [region.vertices.start, region.vertices.end],
        }));
        start += len;
    }
    let metadata = json!({
        "format": "movemap-reference",
        "version": 1,
        "source": "ICT-FaceKit Face Model Light (github.com/ICT-VGL/ICT-FaceKit, commit da5f95a), MIT licence",
        "unit": "cm",
        "mesh": "reference.glb",
        "vertex_count": reference.vertex_count(),
        "regions": regions,
        "features": {
            "left_temple": ICT_FEATURES[0],
            "right_temple": ICT_FEATURES[1],
            "nose_tip": ICT_FEATURES[2],
        },
        // ICT's shapes are registered already; a fit would only distort them
        // (its rigid set holds jaw vertices: 2.5 mm residual on jawOpen; the
        // nose tip moves up to 3.2 mm), so `build-maps` takes them as they are.
        "normalisation": "none",
        "map_groups": ["face", "head_neck"],
        "landmarks68": read_ids("idx_to_landmark_verts")?,
        "rigid_vertices": read_ids("idx_to_rigid_verts")?,
        "channels": shapes.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
    });
    let json_path = args.out.join("reference.json");
    movemap_io::write_json_atomic(&json_path, &metadata)?;
    let licence = args.ict.join("LICENSE");
    let licence_text =
        std::fs::read(&licence).with_context(|| format!("cannot read {}", licence.display()))?;
    let licence_out = args.out.join("LICENSE");
    movemap_io::write_bytes_atomic(&licence_out, &licence_text)?;
    let size = std::fs::metadata(&glb_path).map(|m| m.len()).unwrap_or(0);
    eprintln!(
        "wrote {} ({} vertices, {} faces, {} morph targets, {:.2} MB; {} components without an exact f32 delta)",
        glb_path.display(),
        reference.vertex_count(),
        reference.face_count(),
        reference.morph_targets().len(),
        size as f64 / 1e6,
        inexact_total
    );
    Ok(())
}
