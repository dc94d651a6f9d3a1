//! Deformation rules (paper §4): every vertex of a target mesh, whatever its
//! count or topology, takes its displacement per channel from the reference
//! movement maps through the anchor warp.
//!
//! A target vertex at model point `q` lies at target pixel `p = F_t(q)`; the
//! backward warp `W` (fitted from target-pixel anchors to reference-pixel
//! anchors) sends it to reference pixel `W(p)`, where the maps are sampled
//! (bilinear over covered pixels). The reference vector is carried into the
//! target's model space by the faces' scale (their size ratio by the feature
//! anchors, [`crate::align::warp::warp_scale`], drawn toward life size where
//! both units are known, [`crate::align::warp::movement_scale`]; default,
//! [`VectorMode::Similarity`](crate::align::warp::VectorMode::Similarity)) or by `L_t⁻¹ J_W(p)⁻¹ L_r` for x, y (L: the
//! frames' linear parts, so units convert too) and that map's scale for z,
//! as in [`crate::align::warp`].
//!
//! Two guards keep a sample on the vertex's own surface (see [`RigOptions`]):
//! taps whose depth disagrees with the vertex's are dropped, and a vertex on
//! a line where the maps jump steps off it to the side its normal faces.
//! Vertices the frontal map cannot speak for are filled over the mesh
//! ([`HiddenFill`]): those behind other surfaces of the target in its frontal
//! view, those whose warped position falls outside the reference's coverage,
//! and those left on a line. docs/rig-accuracy.md measures each choice.

use crate::VertexDeltas;

mod batches;
mod clusters;
mod depth;
pub mod face_turn;
mod fill;
pub mod lids;
mod lines;
mod map_lookup;
mod mesh_graph;
mod options;
pub mod parts;
mod pipeline;
mod point_grid;
mod reference;
pub mod register;
pub mod shaped;
mod storage;
pub mod surface;
mod surface_lookup;
mod twins;
#[cfg(test)]
pub(crate) mod test_sheet {
    //! A sheet of triangles for the rig's unit tests.
    use glam::Vec3;

    /// A grid of `k`² vertices over [0, 1]², z = f(x, y), facing +z.
    pub(crate) fn sheet(k: u32, f: impl Fn(f32, f32) -> f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for j in 0..k {
            for i in 0..k {
                let (x, y) = (i as f32 / (k - 1) as f32, j as f32 / (k - 1) as f32);
                p.push(Vec3::new(x, y, f(x, y)));
            }
        }
        (p, grid_triangles(k))
    }

    /// The triangles of a grid of `k`² vertices numbered row by row, two
    /// a square, facing +z where y grows with the row.
    pub(crate) fn grid_triangles(k: u32) -> Vec<[u32; 3]> {
        let mut t = Vec::new();
        for j in 0..k - 1 {
            for i in 0..k - 1 {
                let v = j * k + i;
                t.push([v, v + 1, v + k]);
                t.push([v + 1, v + k + 1, v + k]);
            }
        }
        t
    }
}
mod visibility;

pub use face_turn::{FaceTurn, SymmetryPlane};
pub use lids::{EyeLids, LidPair, Lids};
pub use lines::{keep_line_pixels, line_pixels, LinePixels};
pub use map_lookup::rig_vertices;
pub use options::{HiddenFill, RigOptions, VertexSource};
pub use pipeline::{
    rig_target, rig_target_each, rig_with_warp, Lookup, MouthLineFit, RigError, RigReport,
    RigSettings, RigTarget, RiggedTarget, SourceCounts, MAX_FOLDED_SHARE, PHYSICAL_SCALE_RANGE,
};
pub use reference::{
    ReferenceMesh, ReferenceMeshError, ReferenceSurface, MAX_REFERENCE_COORDINATE,
};
pub use storage::{PoseError, Rig, RigChannel, RELATIVE_EPSILON};
pub use surface_lookup::{rig_vertices_surface, SurfaceOptions};
pub use visibility::{faces_the_viewer, visible_vertices};

/// What [`rig_vertices`] found.
#[derive(Clone, Debug)]
pub struct RigResult {
    /// Per channel, one displacement per target vertex (target model units),
    /// stored as what moves ([`RigOptions::still_fraction`]).
    pub deltas: Vec<VertexDeltas>,
    /// Per vertex, where its displacement came from.
    pub source: Vec<VertexSource>,
}

impl RigResult {
    /// The result of a lookup that hands its channels to a sink one by one
    /// (`each` returns where each vertex's displacement came from).
    pub(crate) fn collect(
        each: impl FnOnce(&mut dyn FnMut(usize, VertexDeltas)) -> Vec<VertexSource>,
    ) -> RigResult {
        let mut deltas = Vec::new();
        let source = each(&mut |_, d| deltas.push(d));
        RigResult { deltas, source }
    }

    /// Counts of sampled, hidden, uncovered, on-line and surface-matched vertices.
    pub fn source_counts(&self) -> [usize; 5] {
        let mut counts = [0; 5];
        for s in &self.source {
            counts[*s as usize] += 1;
        }
        counts
    }

    /// The compact rig ([`RigChannel::from_dense`] with `relative_epsilon`).
    pub fn into_rig(self, names: &[String], relative_epsilon: f32) -> Rig {
        let vertex_count = self.source.len();
        Rig {
            vertex_count,
            channels: names
                .iter()
                .zip(&self.deltas)
                .map(|(n, d)| RigChannel::from_deltas(n.clone(), d, relative_epsilon))
                .collect(),
        }
    }
}
