//! Settings of the rig and where each vertex's movement came from.

use crate::align::warp::VectorMode;

/// How vertices without a map sample get their displacement.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum HiddenFill {
    /// They do not move.
    Zero,
    /// They copy the nearest sampled vertex (along the mesh's edges), up to
    /// the fade distance; beyond it they do not move.
    Nearest,
    /// A smooth fill over the mesh from the sampled vertices that fades to
    /// zero at the fade distance (harmonic: each filled vertex is the mean
    /// of its neighbours).
    #[default]
    Diffuse,
}

/// Where a target vertex's displacement came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum VertexSource {
    /// Sampled from the maps.
    Sampled = 0,
    /// Behind another surface of the target in its frontal view; filled.
    Hidden,
    /// Visible, but warped outside the reference's coverage; filled.
    Uncovered,
    /// Visible, but warped onto a line where two surfaces of the reference
    /// meet in its frontal view (closed lips, eyelids), where the map cannot
    /// tell which side the vertex belongs to; filled from its own side over
    /// the mesh.
    OnLine,
    /// Matched on the reference surface in 3D ([`super::rig_vertices_surface`]).
    Surface,
}

/// Settings of [`super::rig_vertices`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigOptions {
    /// How vectors are carried into the target. Default: by the faces'
    /// scale (and the change of units), which measured closer to
    /// the truth than the local Jacobian on another person
    /// (docs/rig-accuracy.md): a face's movements do not stretch with every
    /// local difference of shape.
    pub vectors: VectorMode,
    /// The faces' size ratio, reference pixels per target pixel, that the
    /// similarity vectors and the depth registration scale by (`None`: the
    /// warp's affine part; see [`crate::align::warp::warp_scale`]).
    /// [`super::rig_target`] sets it from the feature anchors where it is
    /// `None`.
    pub face_scale_px: Option<f64>,
    /// How much of the movements' scale the similarity vectors take from
    /// the faces' sizes where both units are known, the rest from the
    /// change of units (0–1, on a log scale; default
    /// [`crate::align::warp::FACE_SCALE_SHARE`]; 1: the faces' scale alone;
    /// see [`crate::align::warp::movement_scale`]).
    pub face_scale_share: f64,
    /// How vertices without a sample are filled.
    pub hidden: HiddenFill,
    /// Distance over the mesh, in target pixels, over which filled values
    /// fade to zero away from the sampled vertices.
    pub fade_px: f64,
    /// A vertex is hidden when the target's front surface lies more than
    /// this many pixels (as a depth, in the frame's scale) in front of it.
    pub depth_tolerance_px: f64,
    /// Smoothing sweeps of the diffuse fill after its initial guess.
    pub diffuse_sweeps: usize,
    /// Map pixels whose depth differs from the vertex's (registered) depth
    /// by more than this many reference pixels are not sampled (0: off):
    /// they show another surface, e.g. the inside of the head through an
    /// eye opening.
    pub occlusion_px: f64,
    /// How far, in reference pixels, a vertex's sample moves on the maps to
    /// the point of the reference's frontal surface (the map's x, y and
    /// depth) nearest the vertex in 3D (its warped x, y and registered
    /// depth); 0 samples where the warp sends it, as the paper does. The
    /// warp registers the faces in the frontal view only: where the surface
    /// is steep (a lid, the side of the nose, the lips' roll) the frontal
    /// projection's neighbour is a point far along the surface. Decided on
    /// the people's dev half (docs/rig-accuracy-people.md): 2, 3, 4, 6 px
    /// gave the map lookup 12.5, 12.3, 12.3, 12.3 % visible against 13.3 %,
    /// and with anchors found 15.9, 16.2, 16.5, 16.9 % against 17.5 %.
    /// It needs the depth registration of [`RigOptions::occlusion_px`] and
    /// is off with it (a photo's flat depth), and off with Jacobian vectors.
    pub nearest_px: f64,
    /// Lines where the maps jump between neighbouring pixels (two surfaces
    /// meeting in the frontal view: closed lips, eyelids) are widened by
    /// this many reference pixels; a vertex whose taps touch one steps off
    /// it to its own side (0: off).
    pub line_guard_px: u32,
    /// A jump between neighbouring pixels larger than this fraction of a
    /// channel's largest displacement marks a line.
    pub line_jump: f32,
    /// A vertex on a line whose normal, seen from the front, has at least
    /// this length steps off the line to its own side, up to
    /// `line_escape_px` target pixels; other vertices on lines are filled.
    pub line_side_min: f64,
    /// See `line_side_min`.
    pub line_escape_px: u32,
    /// Movements no longer than this fraction of the channel's longest are
    /// stored as still (default [`super::RELATIVE_EPSILON`], 0.1 %: 30 µm of a 3 cm
    /// jaw opening; 0 keeps every movement): what keeps a rig's memory and
    /// file proportional to what moves ([`crate::VertexDeltas`]).
    pub still_fraction: f32,
}

impl Default for RigOptions {
    fn default() -> Self {
        RigOptions {
            vectors: VectorMode::Similarity,
            face_scale_px: None,
            face_scale_share: crate::align::warp::FACE_SCALE_SHARE,
            hidden: HiddenFill::Diffuse,
            fade_px: 24.0,
            depth_tolerance_px: 2.0,
            diffuse_sweeps: 12,
            occlusion_px: 8.0,
            nearest_px: 2.0,
            line_guard_px: 1,
            line_jump: 0.6,
            line_side_min: 0.2,
            line_escape_px: 6,
            still_fraction: super::RELATIVE_EPSILON,
        }
    }
}
