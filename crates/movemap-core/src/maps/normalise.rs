//! Normalisation of expression shapes onto the neutral (paper §2.2): each
//! shape is moved by the transform that best puts its reference points onto
//! the neutral's, so that only the expression's own movement is left.

use glam::Vec3;

use crate::Similarity;

/// How expression shapes are registered to the neutral before their
/// displacements are taken.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Normalisation {
    /// The shapes are already registered (displacement = shape − neutral).
    None,
    /// The paper's rule: the similarity that puts the three feature points
    /// (left temple, right temple, nose tip; vertex ids) of each shape onto
    /// the neutral's.
    Features([u32; 3]),
    /// A least-squares rigid fit over a set of vertices that do not move with
    /// expressions (e.g. ICT-FaceKit's rigid vertices).
    Rigid(Vec<u32>),
}

/// The displacements of one shape after normalisation.
#[derive(Clone, Debug, PartialEq)]
pub struct Normalised {
    /// One displacement per vertex (normalised shape − neutral).
    pub deltas: Vec<Vec3>,
    /// The transform applied to the shape.
    pub transform: Similarity,
    /// RMS distance, after the transform, between the shape's reference points
    /// and the neutral's (model units); 0 for [`Normalisation::None`].
    pub residual: f64,
}

/// Why a shape cannot be normalised.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NormaliseError {
    /// The shape has another vertex count than the neutral.
    #[error("shape has {found} vertices, the neutral has {expected}")]
    VertexCount {
        /// Neutral's vertex count.
        expected: usize,
        /// Shape's vertex count.
        found: usize,
    },
    /// A reference vertex id is out of range.
    #[error("reference vertex {index} does not exist ({vertex_count} vertices)")]
    VertexIndex {
        /// The id.
        index: u32,
        /// The mesh's vertex count.
        vertex_count: usize,
    },
    /// The reference points do not determine a transform (fewer than three, or collinear).
    #[error("the reference points are degenerate (fewer than 3, or collinear)")]
    Degenerate,
}

/// Normalises one shape (`shape`, same vertex order as `neutral`).
pub fn normalise_shape(
    neutral: &[Vec3],
    shape: &[Vec3],
    normalisation: &Normalisation,
) -> Result<Normalised, NormaliseError> {
    if shape.len() != neutral.len() {
        return Err(NormaliseError::VertexCount {
            expected: neutral.len(),
            found: shape.len(),
        });
    }
    let (ids, allow_scale): (&[u32], bool) = match normalisation {
        Normalisation::None => {
            return Ok(Normalised {
                deltas: shape.iter().zip(neutral).map(|(s, n)| *s - *n).collect(),
                transform: Similarity::IDENTITY,
                residual: 0.0,
            })
        }
        Normalisation::Features(ids) => (ids, true),
        Normalisation::Rigid(ids) => (ids, false),
    };
    if let Some(&index) = ids.iter().find(|&&i| i as usize >= neutral.len()) {
        return Err(NormaliseError::VertexIndex {
            index,
            vertex_count: neutral.len(),
        });
    }
    let from: Vec<Vec3> = ids.iter().map(|&i| shape[i as usize]).collect();
    let to: Vec<Vec3> = ids.iter().map(|&i| neutral[i as usize]).collect();
    let (transform, residual) =
        Similarity::fit(&from, &to, allow_scale).ok_or(NormaliseError::Degenerate)?;
    let deltas = shape
        .iter()
        .zip(neutral)
        .map(|(s, n)| transform.transform_point(*s) - *n)
        .collect();
    Ok(Normalised {
        deltas,
        transform,
        residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DMat3, DVec3};

    #[test]
    fn a_moved_head_is_put_back() {
        let neutral: Vec<Vec3> = (0..20)
            .map(|i| Vec3::new((i % 5) as f32, (i / 5) as f32, ((i * 7) % 3) as f32))
            .collect();
        let motion = Similarity {
            scale: 1.1,
            rotation: DMat3::from_rotation_y(0.2),
            translation: DVec3::new(0.5, -1.0, 2.0),
        };
        // the expression: vertex 19 moves by +z, then the whole head moves
        let mut expression = neutral.clone();
        expression[19].z += 0.5;
        let shape: Vec<Vec3> = expression
            .iter()
            .map(|&p| motion.transform_point(p))
            .collect();
        let features = Normalisation::Features([0, 4, 12]);
        let out = normalise_shape(&neutral, &shape, &features).expect("fit");
        assert!(out.residual < 1e-4, "{}", out.residual);
        assert!((out.deltas[19] - Vec3::new(0.0, 0.0, 0.5)).length() < 1e-4);
        assert!(out.deltas[3].length() < 1e-4);
        let rigid = Normalisation::Rigid((0..19).collect());
        let out = normalise_shape(&neutral, &shape, &rigid).expect("fit");
        assert!(out.residual > 0.05, "a rigid fit leaves the scale");
        assert_eq!(
            normalise_shape(&neutral, &shape, &Normalisation::Features([0, 1, 99])),
            Err(NormaliseError::VertexIndex {
                index: 99,
                vertex_count: 20
            })
        );
        assert_eq!(
            normalise_shape(&neutral, &shape, &Normalisation::Features([0, 1, 2])),
            Err(NormaliseError::Degenerate)
        );
    }
}
