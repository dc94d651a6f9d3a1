//! The frame of a movement map: how model space maps onto the pixel grid.

use glam::{DVec2, Vec2};

use crate::LengthUnit;

/// Smallest side of a map or a frontal frame, in pixels.
pub const MIN_SIZE_PX: u32 = 16;

/// Largest side of a map or a frontal frame, in pixels. Commands also check
/// what their buffers at a given size would take against the memory the
/// machine has (57 float maps at 8192² take 46 GB).
pub const MAX_SIZE_PX: u32 = 8192;

/// Checks both sides of `size_px` against [`MIN_SIZE_PX`]..=[`MAX_SIZE_PX`];
/// the error says what is wrong.
pub fn check_size_px(size_px: [u32; 2]) -> Result<(), String> {
    match size_px
        .iter()
        .find(|s| !(MIN_SIZE_PX..=MAX_SIZE_PX).contains(s))
    {
        None => Ok(()),
        Some(s) => Err(format!(
            "size {s} px is out of range ({MIN_SIZE_PX} to {MAX_SIZE_PX} px a side)"
        )),
    }
}

/// An orthographic frontal frame: a square grid of pixels over the model's
/// xy plane (the view looks along −z).
///
/// Pixel space: origin at the top-left corner, x right, y down; pixel
/// `(i, j)` covers `[i, i + 1) × [j, j + 1)`, its centre is `(i + 0.5, j + 0.5)`.
/// `pixel_from_model` is the 2×3 affine `pixel = A · (x, y, 1)`; for a frontal
/// frame it is a uniform scale with y flipped, plus a translation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapFrame {
    /// Width and height in pixels.
    pub size_px: [u32; 2],
    /// Rows of the 2×3 affine from model (x, y, 1) to pixel (x, y).
    pub pixel_from_model: [[f64; 3]; 2],
    /// Unit of the model coordinates.
    pub unit: LengthUnit,
}

impl MapFrame {
    /// A square frame of `size_px`² pixels over the model-space rectangle
    /// `min..max` (x, y), centred, with `margin` (a fraction of the size,
    /// e.g. 0.05) left free on every side.
    ///
    /// ```
    /// use glam::Vec2;
    /// use movemap_core::{LengthUnit, MapFrame};
    /// let frame = MapFrame::fit_frontal(Vec2::new(-1.0, -1.0), Vec2::new(1.0, 1.0), 100, 0.0, LengthUnit::Centimetre);
    /// assert_eq!(frame.pixel_from_model_point(Vec2::new(-1.0, 1.0)), Vec2::new(0.0, 0.0));
    /// assert_eq!(frame.pixel_from_model_point(Vec2::new(1.0, -1.0)), Vec2::new(100.0, 100.0));
    /// ```
    pub fn fit_frontal(
        min: Vec2,
        max: Vec2,
        size_px: u32,
        margin: f64,
        unit: LengthUnit,
    ) -> MapFrame {
        let (min, max) = (min.as_dvec2(), max.as_dvec2());
        let extent = (max - min).max_element().max(f64::MIN_POSITIVE);
        let usable = size_px as f64 * (1.0 - 2.0 * margin.clamp(0.0, 0.49));
        let scale = usable / extent;
        let centre = (min + max) * 0.5;
        let half = size_px as f64 * 0.5;
        MapFrame {
            size_px: [size_px, size_px],
            pixel_from_model: [
                [scale, 0.0, half - scale * centre.x],
                [0.0, -scale, half + scale * centre.y],
            ],
            unit,
        }
    }

    /// [`MapFrame::fit_frontal`] to the x, y bounds of the vertices used by
    /// `triangles`; `None` when there are none, or their frontal extent is
    /// zero or not finite (a point seen from the front).
    pub fn fit_to_triangles(
        positions: &[glam::Vec3],
        triangles: &[[u32; 3]],
        size_px: u32,
        margin: f64,
        unit: LengthUnit,
    ) -> Option<MapFrame> {
        let mut corners = triangles
            .iter()
            .flatten()
            .map(|&v| positions[v as usize].truncate());
        let first = corners.next()?;
        let (lo, hi) = corners.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p)));
        let extent = (hi - lo).max_element();
        if !(extent.is_finite() && extent > 0.0) {
            return None;
        }
        Some(MapFrame::fit_frontal(lo, hi, size_px, margin, unit))
    }

    /// Pixel coordinates of a model-space point (x, y).
    pub fn pixel_from_model_point(&self, model: Vec2) -> Vec2 {
        let [a, b] = self.pixel_from_model;
        let (x, y) = (model.x as f64, model.y as f64);
        Vec2::new(
            (a[0] * x + a[1] * y + a[2]) as f32,
            (b[0] * x + b[1] * y + b[2]) as f32,
        )
    }

    /// Model-space (x, y) of a pixel-space point, or `None` if the affine is singular.
    pub fn model_from_pixel_point(&self, pixel: Vec2) -> Option<Vec2> {
        let [a, b] = self.pixel_from_model;
        let det = a[0] * b[1] - a[1] * b[0];
        if det.abs() < f64::MIN_POSITIVE {
            return None;
        }
        let p = DVec2::new(pixel.x as f64 - a[2], pixel.y as f64 - b[2]);
        Some(Vec2::new(
            ((b[1] * p.x - a[1] * p.y) / det) as f32,
            ((-b[0] * p.x + a[0] * p.y) / det) as f32,
        ))
    }

    /// Pixels per model unit (the square root of the affine's determinant).
    pub fn px_per_unit(&self) -> f64 {
        let [a, b] = self.pixel_from_model;
        (a[0] * b[1] - a[1] * b[0]).abs().sqrt()
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.size_px[0] as usize * self.size_px[1] as usize
    }

    /// The same frame for model coordinates in `unit`: every model point
    /// lands on the pixel it did in the frame's own unit. `None` when either
    /// unit is unknown.
    pub fn in_unit(&self, unit: LengthUnit) -> Option<MapFrame> {
        let scale = unit.scale_to(self.unit)?;
        let [a, b] = self.pixel_from_model;
        Some(MapFrame {
            size_px: self.size_px,
            pixel_from_model: [
                [a[0] * scale, a[1] * scale, a[2]],
                [b[0] * scale, b[1] * scale, b[2]],
            ],
            unit,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_in_another_unit_puts_every_point_on_the_same_pixel() {
        let cm = MapFrame::fit_frontal(
            Vec2::new(-8.0, -10.0),
            Vec2::new(8.0, 12.0),
            512,
            0.05,
            LengthUnit::Centimetre,
        );
        let m = cm.in_unit(LengthUnit::Metre).expect("both known");
        assert_eq!(m.unit, LengthUnit::Metre);
        for p in [Vec2::new(-8.0, -10.0), Vec2::new(3.5, 7.25), Vec2::ZERO] {
            let (a, b) = (
                cm.pixel_from_model_point(p),
                m.pixel_from_model_point(p * 0.01),
            );
            assert!((a - b).length() < 1e-3, "{p}: {a} vs {b}");
        }
        assert!((m.px_per_unit() - 100.0 * cm.px_per_unit()).abs() < 1e-6 * m.px_per_unit());
        assert!(cm.in_unit(LengthUnit::Unknown).is_none());
    }

    #[test]
    fn model_and_pixel_are_inverse() {
        let frame = MapFrame::fit_frontal(
            Vec2::new(-8.0, -10.0),
            Vec2::new(8.0, 12.0),
            512,
            0.05,
            LengthUnit::Centimetre,
        );
        for p in [
            Vec2::new(0.3, -2.0),
            Vec2::new(-8.0, 12.0),
            Vec2::new(7.5, 0.0),
        ] {
            let back = frame.model_from_pixel_point(frame.pixel_from_model_point(p));
            assert!((back.expect("invertible") - p).length() < 1e-5);
        }
        // y up in model space is y down in pixels; margins are kept
        let top = frame.pixel_from_model_point(Vec2::new(0.0, 12.0));
        assert!((top.y - 512.0 * 0.05).abs() < 1e-3, "{top}");
        assert!((frame.px_per_unit() - 512.0 * 0.9 / 22.0).abs() < 1e-9);
    }
}
