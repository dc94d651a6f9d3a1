//! The channels of a rig computed in batches (one dense buffer per channel
//! of a batch, filled over the mesh) and kept as what moves.

use glam::Vec3;
use rayon::prelude::*;

use crate::VertexDeltas;

use super::fill::FillPlan;

/// How many channels are computed at once (one dense buffer each): the
/// memory of a rig stays what moves plus this many vertex-long buffers.
pub(super) const CHANNEL_BATCH: usize = 16;

/// The channels of a rig, `count` of them over `vertex_count` vertices:
/// `sample(start, batch)` writes the values of channels `start..` at every
/// vertex (one buffer each, zero where a vertex is not known to the fill),
/// the plan (`plan()`, made while the first batch is sampled: much of its
/// making is one Dijkstra on one thread) fills the band, and each channel is
/// kept as what moves longer than
/// `still_fraction` of its longest movement ([`VertexDeltas`]), computed
/// [`CHANNEL_BATCH`] at a time and handed to `sink` in channel order as
/// each batch is done.
pub(super) fn channels_in_batches(
    count: usize,
    vertex_count: usize,
    still_fraction: f32,
    plan: impl FnOnce() -> Option<FillPlan> + Send,
    sample: impl Fn(usize, &mut [Vec<Vec3>]) + Sync,
    sink: &mut dyn FnMut(usize, VertexDeltas),
) {
    let mut buffers = vec![vec![Vec3::ZERO; vertex_count]; CHANNEL_BATCH.min(count)];
    let mut make_plan = Some(plan);
    let mut plan: Option<FillPlan> = None;
    for start in (0..count).step_by(CHANNEL_BATCH) {
        let batch = &mut buffers[..(count - start).min(CHANNEL_BATCH)];
        match make_plan.take() {
            Some(make) => plan = rayon::join(make, || sample(start, batch)).0,
            None => sample(start, batch),
        }
        if let Some(plan) = &plan {
            plan.apply(batch);
        }
        let kept: Vec<VertexDeltas> = batch
            .par_iter()
            .map(|values| {
                let longest = values
                    .iter()
                    .map(|d| d.length_squared())
                    .fold(0.0f32, f32::max)
                    .sqrt();
                VertexDeltas::keeping_longer_than(values, still_fraction * longest)
            })
            .collect();
        for (k, deltas) in kept.into_iter().enumerate() {
            sink(start + k, deltas);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batches_keep_each_channel_what_moves_across_batch_boundaries() {
        let (count, n) = (CHANNEL_BATCH * 2 + 5, 1000);
        // Channel c moves vertices v ≡ c (mod 7) by c + 1, and every other
        // vertex by a trace 1e-4 of that (under the 0.1 % kept).
        let value = |c: usize, v: usize| {
            let big = (c + 1) as f32;
            if v % 7 == c % 7 {
                Vec3::new(big, 0.0, -big)
            } else {
                Vec3::splat(big * 1e-4)
            }
        };
        let mut order = Vec::new();
        let kept = crate::rig::RigResult::collect(|sink| {
            channels_in_batches(
                count,
                n,
                1e-3,
                || None,
                |start, batch| {
                    for (k, out) in batch.iter_mut().enumerate() {
                        for (v, out) in out.iter_mut().enumerate() {
                            *out = value(start + k, v);
                        }
                    }
                },
                &mut |c, d| {
                    order.push(c);
                    sink(c, d)
                },
            );
            Vec::new()
        })
        .deltas;
        assert_eq!(order, (0..count).collect::<Vec<_>>());
        assert_eq!(kept.len(), count);
        for (c, deltas) in kept.iter().enumerate() {
            assert!(deltas.is_sparse(), "channel {c}");
            for v in 0..n {
                let want = if v % 7 == c % 7 {
                    value(c, v)
                } else {
                    Vec3::ZERO
                };
                assert_eq!(deltas[v], want, "channel {c}, vertex {v}");
            }
        }
        // With 0, every movement is kept (dense: all vertices move).
        let all = crate::rig::RigResult::collect(|sink| {
            channels_in_batches(
                3,
                n,
                0.0,
                || None,
                |start, batch| {
                    for (k, out) in batch.iter_mut().enumerate() {
                        for (v, out) in out.iter_mut().enumerate() {
                            *out = value(start + k, v);
                        }
                    }
                },
                sink,
            );
            Vec::new()
        })
        .deltas;
        assert!((0..n).all(|v| all[2][v] == value(2, v)));
    }
}
