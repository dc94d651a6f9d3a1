//! Lines where the maps jump between neighbouring pixels: two surfaces
//! meeting in the frontal view (closed lips, eyelids).

use glam::Vec3;
use rayon::prelude::*;

use super::RigOptions;
use crate::MovementMaps;

/// [`line_pixels`] found once, with what they were found with, to be kept
/// with maps picked from the ones they were found on
/// ([`MovementMaps::lines`]).
#[derive(Clone, Debug, PartialEq)]
pub struct LinePixels {
    /// The guard's width, pixels.
    pub guard_px: u32,
    /// The jump, as a share of a channel's largest displacement.
    pub jump: f32,
    /// One flag per pixel of the maps' frame.
    pub pixels: Vec<bool>,
}

impl LinePixels {
    /// The line pixels of `maps` over all its channels.
    pub fn of(maps: &MovementMaps, guard_px: u32, jump: f32) -> LinePixels {
        LinePixels {
            guard_px,
            jump,
            pixels: line_pixels(maps, guard_px, jump),
        }
    }

    /// Whether these are the lines a rig guarding with `guard_px` and
    /// `jump` would find, on maps of `pixel_count` pixels.
    pub fn serves(&self, guard_px: u32, jump: f32, pixel_count: usize) -> bool {
        self.guard_px == guard_px && self.jump == jump && self.pixels.len() == pixel_count
    }
}

/// Keeps with `maps` the line pixels a rig with `options` guards with: those
/// it keeps already where they serve (read with the maps), else found now
/// over all its channels, before any are picked or named.
pub fn keep_line_pixels(maps: &mut MovementMaps, options: &RigOptions) {
    let (guard_px, jump) = (options.line_guard_px, options.line_jump);
    if !maps
        .lines
        .as_ref()
        .is_some_and(|l| l.serves(guard_px, jump, maps.covered.len()))
    {
        maps.lines = Some(std::sync::Arc::new(LinePixels::of(maps, guard_px, jump)));
    }
}

/// The line pixels a rig guards with: those kept with the maps where they
/// were found with the same guard and jump, else found over `maps`' own
/// channels.
pub(crate) fn lines_for(
    maps: &MovementMaps,
    guard_px: u32,
    jump: f32,
) -> std::borrow::Cow<'_, [bool]> {
    match &maps.lines {
        Some(kept) if kept.serves(guard_px, jump, maps.covered.len()) => {
            std::borrow::Cow::Borrowed(&kept.pixels)
        }
        _ => std::borrow::Cow::Owned(line_pixels(maps, guard_px, jump)),
    }
}

/// Reference pixels on or within `guard_px` of a line where some channel
/// jumps between neighbouring covered pixels by more than `jump` of its
/// largest displacement.
pub fn line_pixels(maps: &MovementMaps, guard_px: u32, jump: f32) -> Vec<bool> {
    let [w, h] = maps.frame.size_px.map(|v| v as usize);
    let longest: Vec<f32> = (0..maps.channels.len())
        .into_par_iter()
        .map(|c| maps.max_length(c))
        .collect();
    let global = longest.iter().copied().fold(0.0, f32::max);
    let limits: Vec<f32> = longest
        .iter()
        .map(|l| {
            let s = l.max(global * 0.05).max(f32::MIN_POSITIVE);
            (jump * s) * (jump * s)
        })
        .collect();
    // Per pixel: bit 0, it jumps to its right neighbour; bit 1, to the one below.
    // Rows in parallel, channels inside (each channel's rows are contiguous).
    // Only the covered span of each row can jump.
    let mut edges = vec![0u8; w * h];
    edges.par_chunks_mut(w).enumerate().for_each(|(j, row)| {
        let covered = &maps.covered[j * w..(j + 1) * w];
        let Some(first) = covered.iter().position(|&c| c) else {
            return;
        };
        let last = covered.iter().rposition(|&c| c).unwrap_or(first);
        // This row's pixels first..=last + 1 and the next row's
        // first..=last, read from the tiles once per channel.
        let end = (last + 2).min(w);
        let mut here = vec![Vec3::ZERO; end - first];
        let mut below = vec![Vec3::ZERO; end - first];
        for (channel, limit) in maps.channels.iter().zip(&limits) {
            let d = &channel.displacement;
            d.row_into(j, first, &mut here);
            if j + 1 < h {
                d.row_into(j + 1, first, &mut below);
            }
            for (i, e) in row.iter_mut().enumerate().take(last + 1).skip(first) {
                let p = j * w + i;
                if *e == 3 || !maps.covered[p] {
                    continue;
                }
                let k = i - first;
                if i + 1 < w
                    && maps.covered[p + 1]
                    && (here[k] - here[k + 1]).length_squared() > *limit
                {
                    *e |= 1;
                }
                if j + 1 < h
                    && maps.covered[p + w]
                    && (here[k] - below[k]).length_squared() > *limit
                {
                    *e |= 2;
                }
            }
        }
    });
    let mut line: Vec<bool> = (0..w * h)
        .into_par_iter()
        .map(|p| {
            let (i, j) = (p % w, p / w);
            edges[p] != 0 || (i > 0 && edges[p - 1] & 1 != 0) || (j > 0 && edges[p - w] & 2 != 0)
        })
        .collect();
    for _ in 0..guard_px {
        let grown: Vec<bool> = (0..w * h)
            .into_par_iter()
            .map(|p| {
                let (i, j) = (p % w, p / w);
                line[p]
                    || (i > 0 && line[p - 1])
                    || (i + 1 < w && line[p + 1])
                    || (j > 0 && line[p - w])
                    || (j + 1 < h && line[p + w])
            })
            .collect();
        line = grown;
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LengthUnit, MapChannel, MapFrame};
    use glam::Vec3;

    /// 16² covered maps: `step` jumps at column 8 (a lip line), `flat` moves
    /// every pixel alike.
    fn two_channels() -> MovementMaps {
        let frame = MapFrame {
            size_px: [16, 16],
            pixel_from_model: [[1.0, 0.0, 8.0], [0.0, -1.0, 8.0]],
            unit: LengthUnit::Centimetre,
        };
        let mut maps = MovementMaps::uniform(frame, "flat", Vec3::Y);
        let step: Vec<Vec3> = (0..256)
            .map(|p| if p % 16 < 8 { Vec3::ZERO } else { Vec3::Y })
            .collect();
        maps.channels.push(MapChannel {
            name: "step".into(),
            displacement: crate::maps::VectorTiles::from_dense([16, 16], &step),
        });
        maps
    }

    #[test]
    fn lines_kept_with_picked_channels_are_those_of_all_channels() {
        let maps = two_channels();
        let all = line_pixels(&maps, 1, 0.6);
        // Columns 6..=9: the jump between 7 and 8, widened by the guard.
        for (p, on) in all.iter().enumerate() {
            assert_eq!(*on, (6..=9).contains(&(p % 16)), "pixel {p}");
        }
        let mut flat_only = maps.clone();
        flat_only.channels.truncate(1);
        assert!(lines_for(&flat_only, 1, 0.6).iter().all(|l| !l));
        flat_only.lines = Some(std::sync::Arc::new(LinePixels::of(&maps, 1, 0.6)));
        assert_eq!(&*lines_for(&flat_only, 1, 0.6), all.as_slice());
        // Other parameters than the kept ones: found again, over what is there.
        assert!(lines_for(&flat_only, 2, 0.6).iter().all(|l| !l));
    }
}
