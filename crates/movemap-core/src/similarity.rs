//! Similarity and rigid transforms fitted to point correspondences, for the
//! normalisation of expression shapes (paper §2.2).

use glam::{DMat3, DVec3, Vec3};
use nalgebra::{Matrix3, Vector3};

/// `p ↦ scale · rotation · p + translation`, in model space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    /// Uniform scale (1 for a rigid transform).
    pub scale: f64,
    /// A proper rotation (determinant +1).
    pub rotation: DMat3,
    /// Translation, in model units.
    pub translation: DVec3,
}

impl Similarity {
    /// The identity.
    pub const IDENTITY: Similarity = Similarity {
        scale: 1.0,
        rotation: DMat3::IDENTITY,
        translation: DVec3::ZERO,
    };

    /// Applies the transform to a point.
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        (self.rotation * p.as_dvec3() * self.scale + self.translation).as_vec3()
    }

    /// The least-squares transform taking points `from[i]` onto `to[i]`
    /// (Umeyama 1991): with `allow_scale`, a similarity, else a rigid motion.
    /// Returns the transform and the RMS distance left between the moved
    /// `from` points and `to`. `None` for fewer than three pairs, different
    /// lengths, or collinear points.
    ///
    /// ```
    /// use glam::Vec3;
    /// use movemap_core::Similarity;
    /// let from = [Vec3::ZERO, Vec3::X, Vec3::Y];
    /// let to = from.map(|p| p * 2.0 + Vec3::Z);
    /// let (s, residual) = Similarity::fit(&from, &to, true).unwrap();
    /// assert!((s.scale - 2.0).abs() < 1e-9 && residual < 1e-6);
    /// ```
    pub fn fit(from: &[Vec3], to: &[Vec3], allow_scale: bool) -> Option<(Similarity, f64)> {
        if from.len() != to.len() || from.len() < 3 {
            return None;
        }
        let n = from.len() as f64;
        let mean = |ps: &[Vec3]| ps.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / n;
        let (mu_from, mu_to) = (mean(from), mean(to));
        let mut covariance = Matrix3::<f64>::zeros();
        let mut variance_from = 0.0;
        for (a, b) in from.iter().zip(to) {
            let a = a.as_dvec3() - mu_from;
            let b = b.as_dvec3() - mu_to;
            covariance += Vector3::new(b.x, b.y, b.z) * Vector3::new(a.x, a.y, a.z).transpose();
            variance_from += a.length_squared();
        }
        covariance /= n;
        variance_from /= n;
        if variance_from < 1e-24 {
            return None;
        }
        let svd = covariance.svd(true, true);
        let (u, v_t) = (svd.u?, svd.v_t?);
        let sigma = svd.singular_values;
        // Collinear points leave the rotation about their line undetermined.
        if sigma[1] < 1e-12 * sigma[0].max(f64::MIN_POSITIVE) {
            return None;
        }
        let mut d = Matrix3::<f64>::identity();
        if (u.determinant() * v_t.determinant()) < 0.0 {
            d[(2, 2)] = -1.0;
        }
        let r = u * d * v_t;
        let scale = if allow_scale {
            (sigma[0] * d[(0, 0)] + sigma[1] * d[(1, 1)] + sigma[2] * d[(2, 2)]) / variance_from
        } else {
            1.0
        };
        let rotation = DMat3::from_cols(
            DVec3::new(r[(0, 0)], r[(1, 0)], r[(2, 0)]),
            DVec3::new(r[(0, 1)], r[(1, 1)], r[(2, 1)]),
            DVec3::new(r[(0, 2)], r[(1, 2)], r[(2, 2)]),
        );
        let translation = mu_to - rotation * mu_from * scale;
        let similarity = Similarity {
            scale,
            rotation,
            translation,
        };
        let residual = (from
            .iter()
            .zip(to)
            .map(|(a, b)| {
                (similarity.transform_point(*a) - *b)
                    .as_dvec3()
                    .length_squared()
            })
            .sum::<f64>()
            / n)
            .sqrt();
        Some((similarity, residual))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    #[test]
    fn recovers_a_known_similarity() {
        let rotation = DMat3::from_quat(DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -0.2, 0.7));
        let truth = Similarity {
            scale: 1.3,
            rotation,
            translation: DVec3::new(1.0, -2.0, 0.5),
        };
        let from = [
            Vec3::new(-7.0, 2.0, 1.0),
            Vec3::new(7.0, 2.0, 1.0),
            Vec3::new(0.0, -1.0, 11.0),
            Vec3::new(0.5, 3.0, -2.0),
        ];
        let to = from.map(|p| truth.transform_point(p));
        let (fit, residual) = Similarity::fit(&from, &to, true).expect("fit");
        assert!((fit.scale - 1.3).abs() < 1e-6);
        assert!(residual < 1e-5);
        let (rigid, rigid_residual) = Similarity::fit(&from, &to, false).expect("fit");
        assert_eq!(rigid.scale, 1.0);
        assert!(
            rigid_residual > 0.1,
            "a rigid fit cannot absorb a scale of 1.3"
        );
        assert!(Similarity::fit(&from[..2], &to[..2], true).is_none());
        let line = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        assert!(Similarity::fit(&line, &line, true).is_none());
    }
}
