//! Lines where the maps jump between neighbouring pixels: two surfaces
//! meeting in the frontal view (closed lips, eyelids).

use rayon::prelude::*;

use crate::MovementMaps;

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
    let mut edges = vec![0u8; w * h];
    edges.par_chunks_mut(w).enumerate().for_each(|(j, row)| {
        for (channel, limit) in maps.channels.iter().zip(&limits) {
            let d = &channel.displacement;
            for (i, e) in row.iter_mut().enumerate() {
                let p = j * w + i;
                if *e == 3 || !maps.covered[p] {
                    continue;
                }
                if i + 1 < w && maps.covered[p + 1] && (d[p] - d[p + 1]).length_squared() > *limit {
                    *e |= 1;
                }
                if j + 1 < h && maps.covered[p + w] && (d[p] - d[p + w]).length_squared() > *limit {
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
