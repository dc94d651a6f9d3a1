//! Registration of a target's depths with the reference's: median offsets
//! over cells of the target's frontal frame.

use glam::Vec3;
use rayon::prelude::*;

use crate::MapFrame;

/// Cell size, in target pixels, of the depth registration in [`keep_consistent_taps`].
pub(super) const DEPTH_CELL_PX: f64 = 16.0;

/// Cell of the surface lookup's depth registration (target pixels). Its
/// offsets are interpolated between cells, so finer cells follow the lips'
/// own depth: with 16-px cells a lower-lip vertex of the MakeHuman head took
/// the upper lip's depth and movement (the CLI's lips-open test).
pub(super) const SURFACE_DEPTH_CELL_PX: f64 = 8.0;

/// Largest spread of the reference's four neighbouring depths, in pixels'
/// worth, for a sample of the surface lookup's depth registration: on
/// steeper slopes and at depth cliffs (nostrils, the lips' crease, eyelid
/// folds) a small error in x, y gives a large one in z.
pub(super) const SURFACE_DEPTH_SPREAD_PX: f64 = 2.0;

/// Offsets between the reference's depth and a target's (registered by the
/// warp's scale) on a grid of target cells (16 px for the map pass's taps,
/// 8 px for the surface lookup): per cell, the median over
/// the samples in its 3×3 block; the global median where a block has none.
pub(super) struct DepthOffsets {
    frame: MapFrame,
    cell_px: f64,
    cols: usize,
    rows: usize,
    local: Vec<Option<f32>>,
    global: Option<f32>,
}

pub(super) fn median(values: &mut [f32]) -> Option<f32> {
    if values.is_empty() {
        return None;
    }
    let mid = values.len() / 2;
    values.select_nth_unstable_by(mid, f32::total_cmp);
    Some(values[mid])
}

impl DepthOffsets {
    fn grid(frame: &MapFrame, cell_px: f64) -> (usize, usize) {
        let [w, h] = frame.size_px;
        (
            (w as f64 / cell_px).ceil() as usize,
            (h as f64 / cell_px).ceil() as usize,
        )
    }

    fn cell_of(&self, q: Vec3) -> Option<usize> {
        let p = self.frame.pixel_from_model_point(q.truncate()).as_dvec2();
        let (i, j) = ((p.x / self.cell_px).floor(), (p.y / self.cell_px).floor());
        let (cols, rows) = (self.cols, self.rows);
        (i >= 0.0 && j >= 0.0 && (i as usize) < cols && (j as usize) < rows)
            .then(|| j as usize * cols + i as usize)
    }

    /// From `(target vertex, reference depth − its depth)` samples, on cells
    /// of `cell_px` target pixels.
    pub(super) fn new(
        frame: &MapFrame,
        cell_px: f64,
        samples: impl Iterator<Item = (Vec3, f32)>,
    ) -> DepthOffsets {
        let (cols, rows) = Self::grid(frame, cell_px);
        let mut offsets = DepthOffsets {
            frame: *frame,
            cell_px,
            cols,
            rows,
            local: Vec::new(),
            global: None,
        };
        let mut cells: Vec<Vec<f32>> = vec![Vec::new(); cols * rows];
        let mut all = Vec::new();
        for (q, offset) in samples {
            if let Some(cell) = offsets.cell_of(q) {
                cells[cell].push(offset);
                all.push(offset);
            }
        }
        offsets.local = (0..cols * rows)
            .into_par_iter()
            .map(|c| {
                let (i, j) = ((c % cols) as i64, (c / cols) as i64);
                let mut block = Vec::new();
                for dj in -1..=1 {
                    for di in -1..=1 {
                        let (x, y) = (i + di, j + dj);
                        if x >= 0 && y >= 0 && (x as usize) < cols && (y as usize) < rows {
                            block.extend_from_slice(&cells[y as usize * cols + x as usize]);
                        }
                    }
                }
                median(&mut block)
            })
            .collect();
        offsets.global = median(&mut all);
        offsets
    }

    /// The median of the 3×3 block around `q`'s cell (`None`: no samples there).
    pub(super) fn local(&self, q: Vec3) -> Option<f32> {
        self.cell_of(q).and_then(|c| self.local[c])
    }

    /// [`DepthOffsets::local`], else the global median, else 0.
    pub(super) fn at(&self, q: Vec3) -> f32 {
        self.local(q).or(self.global).unwrap_or(0.0)
    }

    /// The cells' medians interpolated bilinearly between cell centres (over
    /// the neighbouring cells that have one), else [`DepthOffsets::at`]:
    /// no steps at cell borders.
    pub(super) fn smooth_at(&self, q: Vec3) -> f32 {
        let p = self.frame.pixel_from_model_point(q.truncate()).as_dvec2() / self.cell_px
            - glam::DVec2::splat(0.5);
        let (i0, j0) = (p.x.floor(), p.y.floor());
        let (fx, fy) = ((p.x - i0) as f32, (p.y - j0) as f32);
        let (mut sum, mut total) = (0.0f32, 0.0f32);
        for (di, dj, w) in [
            (0, 0, (1.0 - fx) * (1.0 - fy)),
            (1, 0, fx * (1.0 - fy)),
            (0, 1, (1.0 - fx) * fy),
            (1, 1, fx * fy),
        ] {
            let (i, j) = (i0 as i64 + di, j0 as i64 + dj);
            if i < 0 || j < 0 || i as usize >= self.cols || j as usize >= self.rows {
                continue;
            }
            if let Some(v) = self.local[j as usize * self.cols + i as usize] {
                sum += v * w;
                total += w;
            }
        }
        if total > 1e-6 {
            sum / total
        } else {
            self.at(q)
        }
    }
}
