//! Anchor templates: anchors defined once on a mesh topology, by vertex id or
//! by triangle and barycentric weights, that give anchors for every mesh of
//! that topology.
//!
//! `{"format":"movemap-anchor-template","version":1,"topology":{"vertex_count":468},
//!   "points":{"lm.00":{"vertex":127},"lips.03":{"triangle":[1,2,3],"weights":[0.2,0.3,0.5]}}}`

use std::collections::BTreeMap;
use std::path::Path;

use movemap_core::align::anchors::{AnchorSet, AnchorSpace};
use movemap_core::glam::DVec2;
use movemap_core::Mesh;
use serde::Deserialize;

use crate::{FormatError, FormatResult};

#[derive(Deserialize)]
#[serde(untagged)]
enum TemplatePoint {
    Vertex {
        vertex: u32,
    },
    Triangle {
        triangle: [u32; 3],
        weights: [f64; 3],
    },
}

#[derive(Deserialize)]
struct Topology {
    vertex_count: usize,
}

#[derive(Deserialize)]
struct TemplateFile {
    format: String,
    version: u32,
    topology: Topology,
    /// Parsed one by one, so that a bad point is named (an untagged enum's
    /// own error says only "did not match any variant").
    points: BTreeMap<String, serde_json::Value>,
}

/// Anchors (model space, the mesh's unit) of `mesh` from the template at `path`.
pub fn anchors_from_template(mesh: &Mesh, template: &[u8], path: &Path) -> FormatResult<AnchorSet> {
    let file: TemplateFile = serde_json::from_slice(template)
        .map_err(|e| FormatError::line(path, e.line(), e.to_string()))?;
    if file.format != "movemap-anchor-template" || file.version != 1 {
        return Err(FormatError::item(
            path,
            "format",
            "expected movemap-anchor-template version 1",
        ));
    }
    if file.topology.vertex_count != mesh.vertex_count() {
        return Err(FormatError::item(
            path,
            "topology",
            format!(
                "is for meshes of {} vertices; this mesh has {}",
                file.topology.vertex_count,
                mesh.vertex_count()
            ),
        ));
    }
    let at = |v: u32, name: &str| -> FormatResult<DVec2> {
        mesh.positions()
            .get(v as usize)
            .map(|p| p.truncate().as_dvec2())
            .ok_or_else(|| {
                FormatError::item(
                    path,
                    format!("points.{name}"),
                    format!("vertex {v} does not exist"),
                )
            })
    };
    let mut points = BTreeMap::new();
    for (name, value) in &file.points {
        let point: TemplatePoint = serde_json::from_value(value.clone()).map_err(|_| {
            FormatError::item(
                path,
                format!("points.{name}"),
                format!(
                    "{value} is not {{\"vertex\": N}} nor {{\"triangle\": [a, b, c], \"weights\": [wa, wb, wc]}}"
                ),
            )
        })?;
        let p = match &point {
            TemplatePoint::Vertex { vertex } => at(*vertex, name)?,
            TemplatePoint::Triangle { triangle, weights } => {
                let sum: f64 = weights.iter().sum();
                if !(sum - 1.0).abs().lt(&1e-6) {
                    return Err(FormatError::item(
                        path,
                        format!("points.{name}"),
                        "weights must sum to 1",
                    ));
                }
                let mut p = DVec2::ZERO;
                for k in 0..3 {
                    p += at(triangle[k], name)? * weights[k];
                }
                p
            }
        };
        points.insert(name.clone(), p);
    }
    Ok(AnchorSet {
        space: AnchorSpace::Model,
        unit: mesh.unit(),
        points,
    })
}
/// The standard anchors of `mesh` (read from `mesh_path`) by the placement
/// rule, from the 68 landmarks (`lm.00`…`lm.67`) of the landmark template at
/// `path` and the hole-filled silhouettes of its face groups and
/// (optionally) its neck groups (`None` for the face: all faces; no neck
/// groups: no neck anchors). Errors name the file at fault: the template for
/// its own faults, the mesh for groups it lacks, a face with no area in the
/// frontal view, or landmarks that do not make a face.
pub fn place_anchors_from_template(
    mesh: &Mesh,
    mesh_path: &Path,
    template: &[u8],
    path: &Path,
    face_groups: Option<&[String]>,
    neck_groups: Option<&[String]>,
) -> FormatResult<AnchorSet> {
    let landmarks = anchors_from_template(mesh, template, path)?;
    let mut lm = [DVec2::ZERO; 68];
    for (k, slot) in lm.iter_mut().enumerate() {
        let name = format!("lm.{k:02}");
        *slot = *landmarks.points.get(&name).ok_or_else(|| {
            FormatError::item(
                path,
                &name,
                "missing (a landmark template has lm.00 to lm.67)",
            )
        })?;
    }
    let silhouette = |groups: Option<&[String]>| {
        let triangles = movemap_core::maps::build::triangles_of_groups(mesh, groups)
            .map_err(|e| FormatError::item(mesh_path, "groups", e.to_string()))?;
        // Twice the frontal (x, y) area of the triangles: none means every
        // triangle is degenerate or edge-on to the viewer.
        let positions = mesh.positions();
        let frontal_area: f64 = triangles
            .iter()
            .map(|&[a, b, c]| {
                let (a, b, c) = (
                    positions[a as usize].truncate().as_dvec2(),
                    positions[b as usize].truncate().as_dvec2(),
                    positions[c as usize].truncate().as_dvec2(),
                );
                (b - a).perp_dot(c - a).abs()
            })
            .sum();
        if triangles.is_empty() || frontal_area.is_nan() || frontal_area <= 0.0 {
            return Err(FormatError::item(
                mesh_path,
                "faces",
                format!(
                    "{} triangles{} with no area in the frontal view (x, y): the mesh is degenerate or edge-on; a face must face +z with y up",
                    triangles.len(),
                    groups.map_or(String::new(), |g| format!(" in the groups {g:?}"))
                ),
            ));
        }
        movemap_core::align::placement::filled_silhouette(positions, &triangles, mesh.unit())
            .ok_or_else(|| {
                FormatError::item(
                    mesh_path,
                    "groups",
                    format!("no faces in the groups {groups:?}"),
                )
            })
    };
    let face = silhouette(face_groups)?;
    let neck = match neck_groups {
        Some(groups) => Some(silhouette(Some(groups))?),
        None => None,
    };
    let neck_ref: Option<&dyn Fn(DVec2) -> bool> =
        neck.as_ref().map(|f| f as &dyn Fn(DVec2) -> bool);
    let points = movemap_core::align::placement::place_anchors(&lm, &face, neck_ref)
        .map_err(|e| {
            FormatError::item(
                mesh_path,
                "placement",
                format!(
                    "{e} (the landmarks of {} on this mesh do not make a face: is it the template's topology, facing +z with y up?)",
                    path.display()
                ),
            )
        })?;
    Ok(AnchorSet {
        space: AnchorSpace::Model,
        unit: mesh.unit(),
        points,
    })
}
