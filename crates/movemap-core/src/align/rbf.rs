//! The 2D radial basis function transform of the paper (§3.1):
//! `W(p) = M p + b + Σᵢ aᵢ g(|p − pᵢ|)`, fitted so that `W(pᵢ) = p′ᵢ` for the
//! anchor pairs, with the side conditions `Σ aᵢ = 0`, `Σ aᵢ pᵢᵀ = 0` that make
//! the affine part `M p + b` the one an affine map would be.

use glam::{DMat2, DVec2};
use nalgebra::DMatrix;
use rayon::prelude::*;

/// The radial function g(r).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kernel {
    /// Thin-plate spline, r² log r (minimal bending energy).
    ThinPlate,
    /// r (the rig's default, [`crate::rig::RigSettings::kernel`]).
    Linear,
    /// exp(−(r/σ)²), σ in the anchors' units.
    Gaussian {
        /// Width σ.
        sigma: f64,
    },
    /// √(r² + c²).
    Multiquadric {
        /// Shape parameter c.
        c: f64,
    },
    /// 1 / √(r² + c²).
    InverseMultiquadric {
        /// Shape parameter c.
        c: f64,
    },
}

impl Kernel {
    /// g(r).
    pub fn value(self, r: f64) -> f64 {
        match self {
            Kernel::ThinPlate => {
                if r <= 0.0 {
                    0.0
                } else {
                    r * r * r.ln()
                }
            }
            Kernel::Linear => r,
            Kernel::Gaussian { sigma } => (-(r / sigma).powi(2)).exp(),
            Kernel::Multiquadric { c } => (r * r + c * c).sqrt(),
            Kernel::InverseMultiquadric { c } => 1.0 / (r * r + c * c).sqrt(),
        }
    }

    /// g′(r) / r, so that ∇ₚ g(|p − q|) = (g′(r)/r) (p − q).
    fn derivative_over_r(self, r: f64) -> f64 {
        match self {
            Kernel::ThinPlate => {
                if r <= 0.0 {
                    0.0
                } else {
                    2.0 * r.ln() + 1.0
                }
            }
            Kernel::Linear => {
                if r <= 0.0 {
                    0.0
                } else {
                    1.0 / r
                }
            }
            Kernel::Gaussian { sigma } => -2.0 / (sigma * sigma) * (-(r / sigma).powi(2)).exp(),
            Kernel::Multiquadric { c } => 1.0 / (r * r + c * c).sqrt(),
            Kernel::InverseMultiquadric { c } => -1.0 / (r * r + c * c).powf(1.5),
        }
    }

    /// Scales a length parameter (σ or c) by `factor`.
    fn scaled(self, factor: f64) -> Kernel {
        match self {
            Kernel::Gaussian { sigma } => Kernel::Gaussian {
                sigma: sigma * factor,
            },
            Kernel::Multiquadric { c } => Kernel::Multiquadric { c: c * factor },
            Kernel::InverseMultiquadric { c } => Kernel::InverseMultiquadric { c: c * factor },
            other => other,
        }
    }
}

/// Why a transform cannot be fitted.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RbfError {
    /// Fewer than three anchor pairs, or lists of different lengths.
    #[error("{0}")]
    Count(String),
    /// Two anchors at the same place.
    #[error("anchors {0} and {1} are at the same place")]
    Duplicate(usize, usize),
    /// All anchors on one line: the affine part is undetermined.
    #[error("the anchors are collinear; an affine map in 2D needs three points not on one line")]
    Collinear,
    /// A coordinate is NaN or infinite.
    #[error("anchor {0} is not finite")]
    NonFinite(usize),
    /// The linear system has no (stable) solution.
    #[error("the RBF system is singular (kernel parameters or anchor layout); try the thin-plate kernel or a smoothing > 0")]
    Singular,
}

/// A fitted RBF transform from one 2D space to another.
///
/// # Invariants
/// `weights.len() == centres.len()`; with smoothing 0, `apply(centres[i])`
/// reproduces the target points up to rounding.
#[derive(Clone, Debug, PartialEq)]
pub struct RbfTransform {
    kernel: Kernel,
    /// Centres pᵢ, normalised: (p − origin) / scale.
    centres: Vec<DVec2>,
    weights: Vec<DVec2>,
    /// Affine part in normalised coordinates: W(q) = linear q + offset + Σ …
    linear: DMat2,
    offset: DVec2,
    origin: DVec2,
    scale: f64,
}

impl RbfTransform {
    /// Fits the transform taking each `from[i]` to `to[i]`. `smoothing` λ ≥ 0
    /// relaxes interpolation into approximation (λ is added to the kernel
    /// matrix's diagonal, in normalised units). Coordinates are normalised to
    /// the anchors' bounding box for conditioning; the kernel's σ or c is in
    /// the anchors' own units.
    ///
    /// ```
    /// use glam::DVec2;
    /// use movemap_core::align::rbf::{Kernel, RbfTransform};
    /// let from = [DVec2::new(0.0, 0.0), DVec2::new(1.0, 0.0), DVec2::new(0.0, 1.0), DVec2::new(1.0, 1.0)];
    /// let to = from.map(|p| p * 2.0 + DVec2::new(3.0, 0.0));
    /// let w = RbfTransform::fit(&from, &to, Kernel::ThinPlate, 0.0).unwrap();
    /// assert!((w.apply(DVec2::new(0.5, 0.5)) - DVec2::new(4.0, 1.0)).length() < 1e-9);
    /// ```
    pub fn fit(
        from: &[DVec2],
        to: &[DVec2],
        kernel: Kernel,
        smoothing: f64,
    ) -> Result<RbfTransform, RbfError> {
        let n = from.len();
        if n != to.len() {
            return Err(RbfError::Count(format!(
                "{n} source anchors but {} targets",
                to.len()
            )));
        }
        if n < 3 {
            return Err(RbfError::Count(format!(
                "{n} anchor pairs; at least 3 are needed"
            )));
        }
        for (i, p) in from.iter().chain(to).enumerate() {
            if !p.is_finite() {
                return Err(RbfError::NonFinite(i % n));
            }
        }
        let (lo, hi) = from
            .iter()
            .fold((from[0], from[0]), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let scale = (hi - lo).max_element().max(f64::MIN_POSITIVE);
        let origin = (lo + hi) * 0.5;
        let centres: Vec<DVec2> = from.iter().map(|p| (*p - origin) / scale).collect();
        for i in 0..n {
            for j in i + 1..n {
                if (centres[i] - centres[j]).length() < 1e-12 {
                    return Err(RbfError::Duplicate(i, j));
                }
            }
        }
        if is_collinear(&centres, 1e-12) {
            return Err(RbfError::Collinear);
        }
        let kernel_n = kernel.scaled(1.0 / scale);
        let size = n + 3;
        let mut a = DMatrix::<f64>::zeros(size, size);
        for i in 0..n {
            for j in 0..n {
                a[(i, j)] = kernel_n.value((centres[i] - centres[j]).length());
            }
            a[(i, i)] += smoothing.max(0.0);
            let row = [centres[i].x, centres[i].y, 1.0];
            for k in 0..3 {
                a[(i, n + k)] = row[k];
                a[(n + k, i)] = row[k];
            }
        }
        let mut rhs = DMatrix::<f64>::zeros(size, 2);
        for i in 0..n {
            rhs[(i, 0)] = to[i].x;
            rhs[(i, 1)] = to[i].y;
        }
        let lu = a.clone().lu();
        let mut solution = lu.solve(&rhs).ok_or(RbfError::Singular)?;
        // One step of iterative refinement recovers digits lost to poor
        // conditioning (wide Gaussians, multiquadrics).
        if let Some(correction) = lu.solve(&(&rhs - &a * &solution)) {
            solution += correction;
        }
        if solution.iter().any(|v| !v.is_finite()) {
            return Err(RbfError::Singular);
        }
        // A nearly singular system solves to garbage: the anchors must come
        // back to within 1e-9 of their magnitude, at least 1e-6 (px or model
        // units) for coordinates up to 1000.
        let residual = (&a * &solution - &rhs).abs().max();
        let magnitude = rhs.abs().max();
        if residual > 1e-9 * magnitude.max(1000.0) {
            return Err(RbfError::Singular);
        }
        let weights = (0..n)
            .map(|i| DVec2::new(solution[(i, 0)], solution[(i, 1)]))
            .collect();
        let linear = DMat2::from_cols(
            DVec2::new(solution[(n, 0)], solution[(n, 1)]),
            DVec2::new(solution[(n + 1, 0)], solution[(n + 1, 1)]),
        );
        let offset = DVec2::new(solution[(n + 2, 0)], solution[(n + 2, 1)]);
        let transform = RbfTransform {
            kernel: kernel_n,
            centres,
            weights,
            linear,
            offset,
            origin,
            scale,
        };
        // The system's residual is not the whole story: with huge weights
        // (ill-conditioned kernels) evaluating W cancels them in another
        // order. Without smoothing, W itself must give the anchors back.
        if smoothing <= 0.0 {
            let tolerance = 1e-9 * magnitude.max(1000.0);
            if from
                .iter()
                .zip(to)
                .any(|(p, q)| (transform.apply(*p) - *q).length() > tolerance)
            {
                return Err(RbfError::Singular);
            }
        }
        Ok(transform)
    }

    /// The centres pᵢ the transform was fitted on, in the source space
    /// (`from` of [`RbfTransform::fit`]); with smoothing 0, `apply` takes
    /// each to its own `to` point.
    pub fn centres(&self) -> Vec<DVec2> {
        self.centres
            .iter()
            .map(|c| *c * self.scale + self.origin)
            .collect()
    }

    /// W(p).
    pub fn apply(&self, p: DVec2) -> DVec2 {
        let q = (p - self.origin) / self.scale;
        let mut out = self.linear * q + self.offset;
        for (c, w) in self.centres.iter().zip(&self.weights) {
            out += *w * self.kernel.value((q - *c).length());
        }
        out
    }

    /// The 2×2 Jacobian of W at p (columns: ∂W/∂x, ∂W/∂y).
    pub fn jacobian(&self, p: DVec2) -> DMat2 {
        let q = (p - self.origin) / self.scale;
        let mut j = self.linear;
        for (c, w) in self.centres.iter().zip(&self.weights) {
            let d = q - *c;
            let g = self.kernel.derivative_over_r(d.length());
            // ∂/∂q of w g(|q − c|) = w (g'/r) dᵀ
            j += DMat2::from_cols(*w * (g * d.x), *w * (g * d.y));
        }
        j * (1.0 / self.scale)
    }

    /// The same transform without its radial terms: only `M p + b`.
    pub fn affine_only(&self) -> RbfTransform {
        RbfTransform {
            centres: Vec::new(),
            weights: Vec::new(),
            ..self.clone()
        }
    }

    /// The affine part as a map of the original coordinates: `(M, b)` with
    /// W_affine(p) = M p + b.
    pub fn affine_part(&self) -> (DMat2, DVec2) {
        let m = self.linear * (1.0 / self.scale);
        (m, self.offset - m * self.origin)
    }

    /// W at the centre of every pixel of a `size_px` grid (row-major), exactly.
    pub fn apply_to_pixel_centres(&self, size_px: [u32; 2]) -> Vec<DVec2> {
        let [w, h] = size_px;
        (0..h)
            .into_par_iter()
            .flat_map_iter(|j| (0..w).map(move |i| DVec2::new(i as f64 + 0.5, j as f64 + 0.5)))
            .map(|p| self.apply(p))
            .collect()
    }

    /// W at the centre of every pixel, evaluated exactly every `step` pixels
    /// and bilinearly in between (W is smooth, so this is accurate to well
    /// under a pixel; [`RbfTransform::grid_error`] measures by how much).
    pub fn apply_to_pixel_centres_fast(&self, size_px: [u32; 2], step: u32) -> Vec<DVec2> {
        interpolated_grid(size_px, step, |p| self.apply(p))
    }

    /// The Jacobian at every pixel centre, exact every `step` pixels and
    /// bilinear in between.
    pub fn jacobians_at_pixel_centres_fast(&self, size_px: [u32; 2], step: u32) -> Vec<DMat2> {
        interpolated_grid(size_px, step, |p| self.jacobian(p))
    }

    /// The largest distance between [`RbfTransform::apply_to_pixel_centres_fast`]
    /// and the exact values over the grid.
    pub fn grid_error(&self, size_px: [u32; 2], step: u32) -> f64 {
        let exact = self.apply_to_pixel_centres(size_px);
        let fast = self.apply_to_pixel_centres_fast(size_px, step);
        exact
            .iter()
            .zip(&fast)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, f64::max)
    }
}

/// True when `points` span (almost) only one direction: the determinant of
/// their 2×2 scatter matrix is at most `tolerance` times its squared trace.
pub fn is_collinear(points: &[DVec2], tolerance: f64) -> bool {
    if points.is_empty() {
        return true;
    }
    let mean = points.iter().sum::<DVec2>() / points.len() as f64;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let d = *p - mean;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    sxx * syy - sxy * sxy <= tolerance * (sxx + syy).powi(2).max(f64::MIN_POSITIVE)
}

/// `f` at every pixel centre of a `size_px` grid: exact every `step` pixels
/// (in parallel), bilinear in between.
fn interpolated_grid<T, F>(size_px: [u32; 2], step: u32, f: F) -> Vec<T>
where
    T: Copy + Send + Sync + Default + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
    F: Fn(DVec2) -> T + Sync,
{
    let [w, h] = size_px;
    let step = step.max(1);
    let (gw, gh) = (w.div_ceil(step) + 1, h.div_ceil(step) + 1);
    let coarse: Vec<T> = (0..gh)
        .into_par_iter()
        .flat_map_iter(|gj| (0..gw).map(move |gi| (gi, gj)))
        .map(|(gi, gj)| {
            f(DVec2::new(
                (gi * step) as f64 + 0.5,
                (gj * step) as f64 + 0.5,
            ))
        })
        .collect();
    let mut out = vec![T::default(); w as usize * h as usize];
    out.par_chunks_mut(w as usize)
        .enumerate()
        .for_each(|(j, row)| {
            let (gj, fy) = ((j as u32) / step, ((j as u32) % step) as f64 / step as f64);
            for (i, value) in row.iter_mut().enumerate() {
                let (gi, fx) = ((i as u32) / step, ((i as u32) % step) as f64 / step as f64);
                let at = |a: u32, b: u32| coarse[(b * gw + a) as usize];
                let top = at(gi, gj) * (1.0 - fx) + at(gi + 1, gj) * fx;
                let bottom = at(gi, gj + 1) * (1.0 - fx) + at(gi + 1, gj + 1) * fx;
                *value = top * (1.0 - fy) + bottom * fy;
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn anchors(n: usize, seed: u64) -> Vec<DVec2> {
        // deterministic scattered points in a 512 px square
        let mut state = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (0..n)
            .map(|_| {
                let mut next = || {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    ((state >> 11) as f64 / (1u64 << 53) as f64) * 512.0
                };
                DVec2::new(next(), next())
            })
            .collect()
    }

    const KERNELS: [Kernel; 5] = [
        Kernel::ThinPlate,
        Kernel::Linear,
        Kernel::Gaussian { sigma: 150.0 },
        Kernel::Multiquadric { c: 40.0 },
        Kernel::InverseMultiquadric { c: 40.0 },
    ];

    proptest! {
        #[test]
        fn reproduces_its_anchors(seed in 0u64..1000, n in 6usize..60) {
            let from = anchors(n, seed);
            let to: Vec<DVec2> = anchors(n, seed + 7).iter().zip(&from).map(|(d, p)| *p + (*d - DVec2::splat(256.0)) * 0.05).collect();
            for kernel in KERNELS {
                // Thin-plate (the default) always fits; wide Gaussians and
                // multiquadrics can be too ill-conditioned, and then say so.
                let w = match RbfTransform::fit(&from, &to, kernel, 0.0) {
                    Ok(w) => w,
                    Err(RbfError::Singular) if kernel != Kernel::ThinPlate => continue,
                    Err(e) => return Err(TestCaseError::fail(format!("{kernel:?}: {e}"))),
                };
                for (p, q) in from.iter().zip(&to) {
                    prop_assert!((w.apply(*p) - *q).length() <= 1e-6, "{kernel:?}");
                }
            }
        }

        #[test]
        fn reproduces_affine_maps_exactly(seed in 0u64..1000, a in -2.0f64..2.0, b in -2.0f64..2.0, c in -2.0f64..2.0, d in -2.0f64..2.0) {
            let m = DMat2::from_cols(DVec2::new(1.0 + a * 0.3, b * 0.3), DVec2::new(c * 0.3, 1.0 + d * 0.3));
            let t = DVec2::new(a * 40.0, c * 40.0);
            let from = anchors(12, seed);
            let to: Vec<DVec2> = from.iter().map(|p| m * *p + t).collect();
            let w = RbfTransform::fit(&from, &to, Kernel::ThinPlate, 0.0).expect("fit");
            for p in anchors(20, seed + 99) {
                prop_assert!((w.apply(p) - (m * p + t)).length() <= 1e-6);
            }
            let jac = w.jacobian(DVec2::new(100.0, 300.0));
            prop_assert!((jac.x_axis - m.x_axis).length() < 1e-6 && (jac.y_axis - m.y_axis).length() < 1e-6);
        }
    }

    #[test]
    fn identity_anchors_give_the_identity() {
        let from = anchors(110, 3);
        for kernel in KERNELS {
            let w = RbfTransform::fit(&from, &from, kernel, 0.0).expect("fit");
            for p in anchors(50, 4) {
                assert!((w.apply(p) - p).length() < 1e-6, "{kernel:?}");
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let from = anchors(30, 5);
        let to: Vec<DVec2> = from
            .iter()
            .map(|p| *p + DVec2::new((p.y * 0.02).sin() * 10.0, (p.x * 0.015).cos() * 8.0))
            .collect();
        for kernel in KERNELS {
            let w = RbfTransform::fit(&from, &to, kernel, 0.0).expect("fit");
            let p = DVec2::new(211.3, 97.8);
            let h = 1e-4;
            let dx = (w.apply(p + DVec2::X * h) - w.apply(p - DVec2::X * h)) / (2.0 * h);
            let dy = (w.apply(p + DVec2::Y * h) - w.apply(p - DVec2::Y * h)) / (2.0 * h);
            let j = w.jacobian(p);
            assert!(
                (j.x_axis - dx).length() < 1e-5 && (j.y_axis - dy).length() < 1e-5,
                "{kernel:?}: {j:?} vs {dx} {dy}"
            );
        }
    }

    #[test]
    fn smoothing_approximates_and_bad_layouts_are_errors() {
        let from = anchors(20, 8);
        let to: Vec<DVec2> = from
            .iter()
            .enumerate()
            .map(|(i, p)| *p + DVec2::splat(if i % 2 == 0 { 5.0 } else { -5.0 }))
            .collect();
        let exact = RbfTransform::fit(&from, &to, Kernel::ThinPlate, 0.0).expect("fit");
        let smooth = RbfTransform::fit(&from, &to, Kernel::ThinPlate, 1.0).expect("fit");
        assert!((exact.apply(from[0]) - to[0]).length() < 1e-6);
        assert!((smooth.apply(from[0]) - to[0]).length() > 0.5);
        let line: Vec<DVec2> = (0..5)
            .map(|i| DVec2::new(i as f64, 2.0 * i as f64))
            .collect();
        assert_eq!(
            RbfTransform::fit(&line, &line, Kernel::ThinPlate, 0.0),
            Err(RbfError::Collinear)
        );
        let twice = vec![DVec2::ZERO, DVec2::X, DVec2::Y, DVec2::X];
        assert_eq!(
            RbfTransform::fit(&twice, &twice, Kernel::ThinPlate, 0.0),
            Err(RbfError::Duplicate(1, 3))
        );
        assert!(matches!(
            RbfTransform::fit(&twice[..2], &twice[..2], Kernel::ThinPlate, 0.0),
            Err(RbfError::Count(_))
        ));
        let nan = vec![DVec2::ZERO, DVec2::X, DVec2::new(f64::NAN, 1.0)];
        assert_eq!(
            RbfTransform::fit(&nan, &nan, Kernel::ThinPlate, 0.0),
            Err(RbfError::NonFinite(2))
        );
    }

    #[test]
    fn fast_grid_is_close_to_exact() {
        let from = anchors(110, 9);
        let to: Vec<DVec2> = from
            .iter()
            .map(|p| *p + DVec2::new((p.y * 0.01).sin() * 12.0, (p.x * 0.012).cos() * 9.0))
            .collect();
        let w = RbfTransform::fit(&from, &to, Kernel::ThinPlate, 0.0).expect("fit");
        let error = w.grid_error([256, 256], 4);
        assert!(error < 0.05, "interpolated grid off by {error} px");
    }
}
