//! A rig stored for fast posing: runs of moving vertices quantised to 16 bits.

use glam::Vec3;
use rayon::prelude::*;

use crate::VertexDeltas;

/// One channel of a rig, stored for fast posing: runs of consecutive moving
/// vertices and their displacements quantised to 16 bits per component on
/// the channel's own scale (step = largest component / 32767, so a value is
/// within half a step of the original: about 0.5 µm for a 3 cm jaw opening).
#[derive(Clone, Debug, PartialEq)]
pub struct RigChannel {
    /// Channel name (as in the maps).
    pub name: String,
    /// `[first vertex, count, offset into values]` per run, ascending.
    runs: Vec<[u32; 3]>,
    values: Vec<[i16; 3]>,
    /// Model units per quantisation step.
    scale: f32,
}

impl RigChannel {
    /// A channel from one displacement per vertex, keeping the vertices
    /// whose displacement is longer than `relative_epsilon` times the
    /// channel's longest.
    pub fn from_dense(name: String, dense: &[Vec3], relative_epsilon: f32) -> RigChannel {
        RigChannel::from_moving(
            name,
            dense.iter().enumerate().map(|(v, d)| (v as u32, *d)),
            relative_epsilon,
        )
    }

    /// [`RigChannel::from_dense`] of a morph target's or a rig's stored
    /// displacements.
    pub fn from_deltas(name: String, deltas: &VertexDeltas, relative_epsilon: f32) -> RigChannel {
        RigChannel::from_moving(name, deltas.moving(), relative_epsilon)
    }

    fn from_moving(
        name: String,
        moving: impl Iterator<Item = (u32, Vec3)> + Clone,
        relative_epsilon: f32,
    ) -> RigChannel {
        let largest = moving
            .clone()
            .map(|(_, d)| d.abs().max_element())
            .fold(0.0f32, f32::max);
        let longest = moving
            .clone()
            .map(|(_, d)| d.length())
            .fold(0.0f32, f32::max);
        let scale = if largest > 0.0 {
            largest / 32767.0
        } else {
            1.0
        };
        let keep = relative_epsilon * longest;
        let mut runs: Vec<[u32; 3]> = Vec::new();
        let mut values = Vec::new();
        for (v, d) in moving {
            if d.length() <= keep || d == Vec3::ZERO {
                continue;
            }
            match runs.last_mut() {
                Some(run) if run[0] + run[1] == v => run[1] += 1,
                _ => runs.push([v, 1, values.len() as u32]),
            }
            values.push(
                d.to_array()
                    .map(|x| (x / scale).round().clamp(-32767.0, 32767.0) as i16),
            );
        }
        RigChannel {
            name,
            runs,
            values,
            scale,
        }
    }

    /// One displacement per vertex.
    pub fn to_dense(&self, vertex_count: usize) -> Vec<Vec3> {
        let mut out = vec![Vec3::ZERO; vertex_count];
        for &[first, count, offset] in &self.runs {
            for k in 0..count as usize {
                let q = self.values[offset as usize + k];
                out[first as usize + k] =
                    Vec3::new(q[0] as f32, q[1] as f32, q[2] as f32) * self.scale;
            }
        }
        out
    }

    /// How many vertices move.
    pub fn moving_count(&self) -> usize {
        self.values.len()
    }

    /// The largest difference between a stored and an original component.
    pub fn quantisation_error(&self) -> f32 {
        self.scale * 0.5
    }

    /// Adds `weight` times this channel to `out`, which holds vertices
    /// `first..first + out.len()`.
    fn add_to(&self, first: u32, weight: f32, out: &mut [Vec3]) {
        let end = first + out.len() as u32;
        let w = weight * self.scale;
        let start = self.runs.partition_point(|r| r[0] + r[1] <= first);
        for &[run_first, count, offset] in &self.runs[start..] {
            if run_first >= end {
                break;
            }
            let lo = run_first.max(first);
            let hi = (run_first + count).min(end);
            let values: &[i16] = bytemuck::cast_slice(
                &self.values
                    [(offset + lo - run_first) as usize..(offset + hi - run_first) as usize],
            );
            let out: &mut [f32] =
                bytemuck::cast_slice_mut(&mut out[(lo - first) as usize..(hi - first) as usize]);
            // Flat components: the conversion and the multiply-add vectorise.
            for (o, q) in out.iter_mut().zip(values) {
                *o += *q as f32 * w;
            }
        }
    }
}

/// The displacements [`Rig`]s built by movemap keep: longer than this
/// fraction of the channel's longest (0.1 %: 30 µm of a 3 cm jaw opening).
pub const RELATIVE_EPSILON: f32 = 1e-3;

/// A blendshape rig: per channel, sparse displacements of a base mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    /// Vertex count of the base mesh.
    pub vertex_count: usize,
    /// Channels in order.
    pub channels: Vec<RigChannel>,
}

/// An error of [`Rig::pose`].
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PoseError {
    /// The weights and the channels differ in count.
    #[error("{weights} weights for {channels} channels")]
    WeightCount {
        /// Weights given.
        weights: usize,
        /// Channels of the rig.
        channels: usize,
    },
    /// The base has another vertex count than the rig.
    #[error("base mesh has {base} vertices, the rig {rig}")]
    VertexCount {
        /// Base vertices.
        base: usize,
        /// Rig vertices.
        rig: usize,
    },
}

impl Rig {
    /// Index of the channel called `name`.
    pub fn channel_index(&self, name: &str) -> Option<usize> {
        self.channels.iter().position(|c| c.name == name)
    }

    /// `out = base + Σ weights[c] · channel c`. Zero weights cost nothing.
    ///
    /// # Performance
    /// Linear in the moving vertices of the channels with non-zero weight;
    /// vertex ranges are filled in parallel.
    pub fn pose(
        &self,
        base: &[Vec3],
        weights: &[f32],
        out: &mut Vec<Vec3>,
    ) -> Result<(), PoseError> {
        if weights.len() != self.channels.len() {
            return Err(PoseError::WeightCount {
                weights: weights.len(),
                channels: self.channels.len(),
            });
        }
        if base.len() != self.vertex_count {
            return Err(PoseError::VertexCount {
                base: base.len(),
                rig: self.vertex_count,
            });
        }
        out.clear();
        out.extend_from_slice(base);
        let active: Vec<(&RigChannel, f32)> = self
            .channels
            .iter()
            .zip(weights)
            .filter(|(_, w)| **w != 0.0)
            .map(|(c, w)| (c, *w))
            .collect();
        const CHUNK: usize = 8192;
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(k, chunk)| {
                for (channel, w) in &active {
                    channel.add_to((k * CHUNK) as u32, *w, chunk);
                }
            });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sparse_pose_equals_the_dense_sum() {
        let dense = [
            vec![Vec3::X, Vec3::ZERO, Vec3::Y],
            vec![Vec3::ZERO, Vec3::Z, Vec3::ONE],
        ];
        let rig = Rig {
            vertex_count: 3,
            channels: dense
                .iter()
                .enumerate()
                .map(|(k, d)| RigChannel::from_dense(format!("c{k}"), d, 0.0))
                .collect(),
        };
        assert_eq!(rig.channels[0].moving_count(), 2);
        let base = vec![Vec3::ZERO; 3];
        let mut out = Vec::new();
        rig.pose(&base, &[0.5, 2.0], &mut out).expect("pose");
        let expected = [
            Vec3::X * 0.5,
            Vec3::Z * 2.0,
            Vec3::Y * 0.5 + Vec3::ONE * 2.0,
        ];
        for (o, e) in out.iter().zip(expected) {
            assert!((*o - e).length() < 1e-4, "{o} vs {e}");
        }
        assert!(matches!(
            rig.pose(&base, &[1.0], &mut out),
            Err(PoseError::WeightCount { .. })
        ));
        assert_eq!(rig.channels[1].to_dense(3), dense[1]);
    }

    #[test]
    fn quantised_runs_pose_like_the_dense_sum_across_chunks() {
        // 20k vertices (three pose chunks), runs broken by zeros, a wide range of values.
        let n = 20_000;
        let dense: Vec<Vec<Vec3>> = (0..3)
            .map(|c| {
                (0..n)
                    .map(|v| {
                        if (v * (c + 3)) % 7 == 0 {
                            Vec3::ZERO
                        } else {
                            let t = v as f32 * 0.001 + c as f32;
                            Vec3::new(t.sin() * 3.0, t.cos() * 0.01, (t * 3.0).sin())
                                * (1.0 + c as f32)
                        }
                    })
                    .collect()
            })
            .collect();
        let rig = Rig {
            vertex_count: n,
            channels: dense
                .iter()
                .enumerate()
                .map(|(k, d)| RigChannel::from_dense(format!("c{k}"), d, 0.0))
                .collect(),
        };
        let weights = [0.3, -1.0, 0.7];
        let base: Vec<Vec3> = (0..n).map(|v| Vec3::splat(v as f32 * 1e-3)).collect();
        let mut out = Vec::new();
        rig.pose(&base, &weights, &mut out).expect("pose");
        let bound: f32 = rig
            .channels
            .iter()
            .zip(weights)
            .map(|(c, w)| c.quantisation_error() * w.abs() * 3f32.sqrt())
            .sum::<f32>()
            + 1e-5;
        for v in 0..n {
            let exact: Vec3 = base[v] + (0..3).map(|c| dense[c][v] * weights[c]).sum::<Vec3>();
            assert!(
                (out[v] - exact).length() <= bound,
                "vertex {v}: {} vs {exact}",
                out[v]
            );
        }
    }
}
