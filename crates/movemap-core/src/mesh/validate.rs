//! The checks behind [`Mesh::new`](crate::Mesh::new): indices in range, one attribute index
//! per corner, one label per face, one delta per vertex, finite values.

use super::{CornerAttribute, FaceLabels, MeshError, MorphTarget};

pub(super) fn check_finite<'a>(
    what: impl Fn() -> String,
    values: impl Iterator<Item = &'a [f32]>,
) -> Result<(), MeshError> {
    for (index, v) in values.enumerate() {
        if v.iter().any(|c| !c.is_finite()) {
            return Err(MeshError::NonFinite {
                what: what(),
                index,
            });
        }
    }
    Ok(())
}

pub(super) fn check_attribute<T>(
    attribute: &'static str,
    attr: &CornerAttribute<T>,
    corner_count: usize,
) -> Result<(), MeshError> {
    if attr.indices.len() != corner_count {
        return Err(MeshError::AttributeLength {
            attribute,
            expected: corner_count,
            found: attr.indices.len(),
        });
    }
    let len = attr.values.len();
    if let Some((corner, &index)) = attr
        .indices
        .iter()
        .enumerate()
        .find(|(_, &i)| i as usize >= len)
    {
        return Err(MeshError::AttributeIndex {
            attribute,
            corner,
            index,
            len,
        });
    }
    Ok(())
}

pub(super) fn check_labels(
    what: &'static str,
    labels: &FaceLabels,
    face_count: usize,
) -> Result<(), MeshError> {
    if labels.names.is_empty() {
        if labels.of_face.is_empty() {
            return Ok(());
        }
        return Err(MeshError::Labels {
            what,
            detail: "faces carry labels but there are no names".into(),
        });
    }
    if labels.of_face.len() != face_count {
        return Err(MeshError::Labels {
            what,
            detail: format!(
                "{} face labels for {} faces",
                labels.of_face.len(),
                face_count
            ),
        });
    }
    if let Some((face, &label)) = labels
        .of_face
        .iter()
        .enumerate()
        .find(|(_, &l)| l as usize >= labels.names.len())
    {
        return Err(MeshError::Labels {
            what,
            detail: format!(
                "face {face} has label {label} but there are {} names",
                labels.names.len()
            ),
        });
    }
    Ok(())
}

pub(super) fn check_morph_target(
    target: &MorphTarget,
    vertex_count: usize,
) -> Result<(), MeshError> {
    if target.position_deltas.len() != vertex_count {
        return Err(MeshError::MorphTargetLength {
            name: target.name.clone(),
            expected: vertex_count,
            found: target.position_deltas.len(),
        });
    }
    let (indices, values) = target.position_deltas.stored();
    match values.iter().position(|d| !d.is_finite()) {
        None => Ok(()),
        Some(k) => Err(MeshError::NonFinite {
            what: format!("delta of morph target {:?} at vertex", target.name),
            index: indices.map_or(k, |i| i[k] as usize),
        }),
    }
}
