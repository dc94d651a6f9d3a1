//! A 2D similarity (rotation, uniform scale, translation) fitted to point
//! pairs in closed form.

use glam::DVec2;

/// `p ↦ (a, b) ⊗ p + t`, where `(a, b) ⊗ p = (a·x − b·y, b·x + a·y)`: a
/// rotation by atan2(b, a) and a scale of |(a, b)|.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Similarity2 {
    pub ab: DVec2,
    pub t: DVec2,
}

impl Similarity2 {
    /// The least-squares similarity taking `from[i]` to `to[i]` (no
    /// reflection); `None` when the `from` points coincide.
    pub fn fit(from: &[DVec2], to: &[DVec2]) -> Option<Self> {
        let n = from.len().min(to.len());
        if n == 0 {
            return None;
        }
        let mean = |v: &[DVec2]| v[..n].iter().copied().sum::<DVec2>() / n as f64;
        let (fm, tm) = (mean(from), mean(to));
        let (mut num, mut den) = (DVec2::ZERO, 0.0);
        for (f, t) in from[..n].iter().zip(&to[..n]) {
            let (f, t) = (*f - fm, *t - tm);
            // t · conj(f), as complex numbers.
            num += DVec2::new(t.x * f.x + t.y * f.y, t.y * f.x - t.x * f.y);
            den += f.length_squared();
        }
        if den.is_nan() || den <= 0.0 || !num.is_finite() {
            return None;
        }
        let ab = num / den;
        Some(Similarity2 {
            ab,
            t: tm - rotate(ab, fm),
        })
    }

    pub fn apply(&self, p: DVec2) -> DVec2 {
        rotate(self.ab, p) + self.t
    }

    /// The scale factor.
    pub fn scale(&self) -> f64 {
        self.ab.length()
    }

    /// The inverse transform (`None` for a zero scale).
    pub fn inverse(&self) -> Option<Self> {
        let s2 = self.ab.length_squared();
        if s2.is_nan() || s2 <= 0.0 {
            return None;
        }
        let ab = DVec2::new(self.ab.x, -self.ab.y) / s2;
        Some(Similarity2 {
            ab,
            t: -rotate(ab, self.t),
        })
    }
}

fn rotate(ab: DVec2, p: DVec2) -> DVec2 {
    DVec2::new(ab.x * p.x - ab.y * p.y, ab.y * p.x + ab.x * p.y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_similarity_and_inverse_undoes_it() {
        let truth = Similarity2 {
            ab: DVec2::new(0.8, 0.3),
            t: DVec2::new(5.0, -2.0),
        };
        let from = [
            DVec2::new(0.0, 0.0),
            DVec2::new(3.0, 1.0),
            DVec2::new(-1.0, 4.0),
            DVec2::new(2.0, 2.0),
        ];
        let to: Vec<DVec2> = from.iter().map(|p| truth.apply(*p)).collect();
        let fit = Similarity2::fit(&from, &to).expect("fit");
        assert!((fit.ab - truth.ab).length() < 1e-12 && (fit.t - truth.t).length() < 1e-12);
        let back = fit.inverse().expect("inverse");
        for p in from {
            assert!((back.apply(fit.apply(p)) - p).length() < 1e-12);
        }
        assert!(Similarity2::fit(&[DVec2::ONE; 3], &to[..3]).is_none());
    }
}
