//! Dense registration (issue 17, beyond the paper): the reference's surface
//! fitted to the target by non-rigid ICP, so that each target vertex takes
//! its movement from the point of the reference that lies where it lies.
//!
//! The anchor warp registers the two faces at the anchors and interpolates
//! between them in 2D. Here the target is first carried into the reference's
//! space by that warp (x, y) and a registered depth (z), as for the surface
//! lookup; then every reference vertex v gets a displacement d, found by
//! minimising
//!
//! E(d) = Σᵢ wᵢ |vᵢ + dᵢ − uᵢ|² + α Σ₍ᵢ,ⱼ₎ |dᵢ − dⱼ|² + ε Σᵢ |dᵢ|²
//!
//! where uᵢ is the closest point of the carried target to vᵢ + dᵢ whose
//! normal agrees with the reference's there (wᵢ = 1; 0 where there is none
//! within reach, or where it lies on the target's border); for a vertex on
//! the reference's border, the closest point of the target's border within
//! reach where there is one (wᵢ = [`RegisterOptions::border_weight`]): the
//! eyes' openings are the lids' margins on both faces, which the anchors
//! found by a face detector place a millimetre or two off. An inner match
//! then slides along the target (at most [`RegisterOptions::relief_slide_px`])
//! to where the target's *relief* equals the reference vertex's: each
//! vertex's height along its normal above the mean of the surface within
//! [`RegisterOptions::relief_radius_px`], positive on a ridge, negative in a
//! fold. The closest point says how far a vertex lies from the target, not
//! where along it; the relief gives folds, ridges and the lids' and lips'
//! rolls a pull along the surface that the anchors alone leave to the
//! membrane (on the evaluation people the anchors' own correspondence is
//! 1–2 mm off, and the dense one was no better). The second sum
//! runs over the reference's edges (a membrane on the displacements: the
//! reference keeps its own shape details while it slides; a bending energy
//! in its place or beside it was tried and dropped, see
//! docs/rig-accuracy-people.md), and α, the
//! stiffness, is annealed from stiff to supple, as in optimal-step NICP
//! (Amberg, Romdhani and Vetter, 2007), with displacements in place of its
//! per-vertex affine maps. Each pass is one sparse symmetric positive
//! definite solve (faer's sparse supernodal Cholesky, its ordering and
//! symbolic factorisation computed once). Lips and eyelids stay apart by the normal
//! test: the upper lip's underside faces down, the lower lip's top up.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, Mat, Par, Side};
use glam::Vec3;
use rayon::prelude::*;

use super::surface::{SurfaceLookup, SurfacePoint};

/// Settings of [`register`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegisterOptions {
    /// Stiffness α of the first step, against a matched vertex's weight 1.
    pub stiffness_start: f64,
    /// Stiffness α of the last step.
    pub stiffness_end: f64,
    /// Steps from the first stiffness to the last (geometric).
    pub steps: usize,
    /// Closest-point passes (each one solve) per step.
    pub passes: usize,
    /// Farthest match, in reference pixels (as a length).
    pub max_distance_px: f64,
    /// Least dot product between the reference's normal and the target
    /// triangle's.
    pub min_normal_dot: f32,
    /// Weight of a match between the two borders (a reference vertex on
    /// its border and the closest point of the target's border within
    /// reach: the eyes' and lips' openings), against an inner match's 1; 0
    /// leaves the borders to the membrane.
    pub border_weight: f64,
    /// Radius, in reference pixels, of the relief that slides a match along
    /// the target's surface ([`RELIEF_KAPPA`]); 0 leaves matches at their
    /// closest points.
    pub relief_radius_px: f64,
    /// Farthest a match slides along the target's surface to the point whose
    /// relief is the reference vertex's, in reference pixels.
    pub relief_slide_px: f64,
    /// A second fit on the target as it is shaped, from where this one
    /// leaves the reference ([`super::shaped`]); `None`: this fit alone.
    pub shaped: Option<super::shaped::ShapedOptions>,
}

impl Default for RegisterOptions {
    fn default() -> Self {
        RegisterOptions {
            stiffness_start: 200.0,
            stiffness_end: 5.0,
            steps: 5,
            passes: 2,
            max_distance_px: 12.0,
            min_normal_dot: 0.5,
            border_weight: 5.0,
            relief_radius_px: 6.0,
            relief_slide_px: 1.0,
            shaped: Some(super::shaped::ShapedOptions::default()),
        }
    }
}

/// A match's slide toward the relief of its reference vertex fades below
/// a relief gradient of about this (a rise of a tenth of the distance
/// along the surface): Δh ∇h / (|∇h|² + κ²), so that a flat stretch, whose
/// relief says nothing about where along it a point lies, keeps its
/// closest points.
pub const RELIEF_KAPPA: f32 = 0.1;

/// Weight ε of the pull of every displacement towards zero (keeps parts of
/// the reference with no target near them where the membrane puts them).
const EPSILON: f64 = 1e-3;

/// Above this many triangles the target is fitted to as a copy whose
/// vertices are clustered to one reference pixel (vertex clustering): a
/// 2.2 M-vertex head's 4.4 M triangles crowd each cell of the closest-point
/// grid, and the copy took its rig from 7.7 to 6.3 s. Every target of the
/// evaluations (at most 0.2 M triangles) is fitted to as it is.
pub const CLUSTER_ABOVE_TRIANGLES: usize = 1_000_000;

/// The surface `positions`, `triangles` with its vertices clustered on a grid
/// of `cell` (model units): one vertex per occupied cell at the mean of its
/// vertices, the triangles between three different cells, each set of three
/// once (vertex clustering, Rossignac and Borrel 1993). Triangles keep their
/// winding.
fn cluster_vertices(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    cell: f32,
) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut index: rustc_hash::FxHashMap<[i32; 3], u32> = Default::default();
    let mut sums: Vec<(Vec3, u32)> = Vec::new();
    let mut of_vertex = vec![u32::MAX; positions.len()];
    for &v in triangles.iter().flatten() {
        if of_vertex[v as usize] != u32::MAX {
            continue;
        }
        let p = positions[v as usize];
        let key = (p / cell).floor().as_ivec3().to_array();
        let k = *index.entry(key).or_insert_with(|| {
            sums.push((Vec3::ZERO, 0));
            (sums.len() - 1) as u32
        });
        sums[k as usize].0 += p;
        sums[k as usize].1 += 1;
        of_vertex[v as usize] = k;
    }
    let mut seen: rustc_hash::FxHashSet<[u32; 3]> = Default::default();
    let clustered_triangles = triangles
        .iter()
        .map(|t| t.map(|v| of_vertex[v as usize]))
        .filter(|&[a, b, c]| a != b && b != c && c != a)
        .filter(|t| {
            let mut key = *t;
            key.sort_unstable();
            seen.insert(key)
        })
        .collect();
    let clustered_positions = sums.iter().map(|(sum, n)| *sum / *n as f32).collect();
    (clustered_positions, clustered_triangles)
}

/// A point of the reference's surface (a triangle's corners and their
/// barycentric weights) held at a point of the target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pin {
    /// The reference triangle's corners.
    pub triangle: [u32; 3],
    /// Barycentric weights of the corners (summing to 1).
    pub weights: [f32; 3],
    /// Where the point is held (the target's space, reference units).
    pub target: Vec3,
}

/// What a fit holds beyond its matches ([`register_constrained`]): each
/// term adds weight · |fitted point − where it is held|² to the energy.
#[derive(Clone, Copy, Debug, Default)]
pub struct Constraints<'a> {
    /// Where the fit starts (one position per reference vertex): the first
    /// pass's matches are sought from there. `None`: the reference as it is.
    pub start: Option<&'a [Vec3]>,
    /// Points of the reference held at points of the target.
    pub pins: &'a [Pin],
    /// Weight of each pin, against an inner match's 1.
    pub pin_weight: f64,
    /// Reference vertices held at points (vertex, point).
    pub holds: &'a [(u32, Vec3)],
    /// Weight of each hold, against an inner match's 1.
    pub hold_weight: f64,
}

/// What [`register`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct Registration {
    /// The reference's positions, fitted (reference model units).
    pub positions: Vec<Vec3>,
    /// Reference vertices matched on the target at the last pass.
    pub matched: usize,
    /// Mean distance of those matches at the last pass (reference units).
    pub mean_distance: f32,
}

/// Fits the reference surface (`positions`, `triangles`) to the target
/// surface (`target`, `target_triangles`, already in the reference's model
/// space; triangles with a non-finite corner are left out), with
/// `px_per_unit` reference pixels per model unit. Returns the reference's
/// positions unchanged when no vertex finds a match, or when the solver
/// fails (a matrix that is not positive definite cannot arise: the
/// diagonal dominates by ε).
pub fn register(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    target: &[Vec3],
    target_triangles: &[[u32; 3]],
    px_per_unit: f64,
    options: &RegisterOptions,
) -> Registration {
    register_constrained(
        positions,
        triangles,
        target,
        target_triangles,
        px_per_unit,
        options,
        &Constraints::default(),
    )
}

/// [`register`] from `constraints.start`, with its pins and holds added to
/// the energy (each pin a point of the reference, each hold a vertex, drawn
/// towards where it is held). Pins and holds out of range or not finite are
/// left out. [`RegisterOptions::shaped`] is not read here.
pub fn register_constrained(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    target: &[Vec3],
    target_triangles: &[[u32; 3]],
    px_per_unit: f64,
    options: &RegisterOptions,
    constraints: &Constraints,
) -> Registration {
    let n = positions.len();
    let pins: Vec<&Pin> = constraints
        .pins
        .iter()
        .filter(|p| {
            p.triangle.iter().all(|&v| (v as usize) < n)
                && p.target.is_finite()
                && p.weights.iter().all(|w| w.is_finite())
        })
        .collect();
    let holds: Vec<&(u32, Vec3)> = constraints
        .holds
        .iter()
        .filter(|(v, q)| (*v as usize) < n && q.is_finite())
        .collect();
    let (pin_weight, hold_weight) = (
        constraints.pin_weight.max(0.0),
        constraints.hold_weight.max(0.0),
    );
    let unchanged = Registration {
        positions: positions.to_vec(),
        matched: 0,
        mean_distance: 0.0,
    };
    let valid: Vec<[u32; 3]> = target_triangles
        .iter()
        .filter(|t| t.iter().all(|&v| target[v as usize].is_finite()))
        .copied()
        .collect();
    if valid.is_empty() || n == 0 {
        return unchanged;
    }
    let reach = (options.max_distance_px / px_per_unit) as f32;
    // A target far denser than the reference is fitted to as a copy
    // clustered to a reference pixel: the fit needs the surface, not its
    // triangles, and the grid's cells would each hold thousands of them.
    let clustered;
    let (target, valid) = if valid.len() > CLUSTER_ABOVE_TRIANGLES {
        clustered = cluster_vertices(target, &valid, (1.0 / px_per_unit) as f32);
        (clustered.0.as_slice(), clustered.1)
    } else {
        (target, valid)
    };
    // Cells a quarter of the reach: the search stops at the first shell
    // nearer than its best match, and the fitted surface is soon within a
    // cell of the target (cells of the whole reach held a few hundred of a
    // dense target's triangles each: two thirds of a 100k-vertex rig).
    let lookup = SurfaceLookup::new(target, &valid, reach / 4.0);
    // The relief of both surfaces at one scale, and its gradient over each
    // target triangle: a match slides along the target to where the relief
    // is its reference vertex's (a fold to a fold, a ridge to a ridge).
    let reliefs = (options.relief_radius_px > 0.0 && options.relief_slide_px > 0.0).then(|| {
        let radius = (options.relief_radius_px / px_per_unit) as f32;
        let reference_normals = crate::vertex_normals(positions, triangles);
        let target_normals = crate::vertex_normals(target, &valid);
        let h_ref = relief(positions, triangles, &reference_normals, radius);
        let h_tgt = relief(target, &valid, &target_normals, radius);
        // Per target triangle, the gradient of its relief in its plane.
        let gradients: Vec<Vec3> = valid
            .iter()
            .map(|&[a, b, c]| {
                let [pa, pb, pc] = [a, b, c].map(|v| target[v as usize]);
                let [ha, hb, hc] = [a, b, c].map(|v| h_tgt[v as usize]);
                let n = (pb - pa).cross(pc - pa);
                let area2 = n.length_squared();
                if area2 <= 0.0 {
                    return Vec3::ZERO;
                }
                // ∇h = Σ h_i (n × e_i) / |n|², e_i the edge opposite i.
                (n.cross(pc - pb) * ha + n.cross(pa - pc) * hb + n.cross(pb - pa) * hc) / area2
            })
            .collect();
        // Per target vertex, the area-weighted mean of its triangles'
        // gradients: a field that matches read barycentrically, continuous
        // from one triangle to the next.
        let mut at_vertex = vec![Vec3::ZERO; target.len()];
        let mut area_at = vec![0.0f32; target.len()];
        for (t, &[a, b, c]) in valid.iter().enumerate() {
            let [pa, pb, pc] = [a, b, c].map(|v| target[v as usize]);
            let area = (pb - pa).cross(pc - pa).length();
            for v in [a, b, c] {
                at_vertex[v as usize] += gradients[t] * area;
                area_at[v as usize] += area;
            }
        }
        for (g, area) in at_vertex.iter_mut().zip(&area_at) {
            if *area > 0.0 {
                *g /= *area;
            }
        }
        (h_ref, h_tgt, at_vertex)
    });
    // Target edges used by one triangle: a match there is the target's end,
    // not a point of it.
    let border = border_edge_keys(&valid);
    let on_border = |t: u32, w: [f32; 3]| {
        let tri = valid[t as usize];
        (0..3).any(|k| {
            w[k] < 1e-4
                && border
                    .binary_search(&edge_key(tri[(k + 1) % 3], tri[(k + 2) % 3]))
                    .is_ok()
        })
    };

    // The borders' matches: the target's border edges (`border` holds each
    // as its two vertices' key), the reference's vertices on its own.
    let border_weight = options.border_weight;
    let border_segments: Vec<([u32; 2], Vec3)> = valid
        .iter()
        .flat_map(|&[a, b, c]| {
            let normal = (target[b as usize] - target[a as usize])
                .cross(target[c as usize] - target[a as usize])
                .normalize_or_zero();
            [[a, b], [b, c], [c, a]]
                .into_iter()
                .filter(|&[p, q]| border.binary_search(&edge_key(p, q)).is_ok())
                .map(move |e| (e, normal))
        })
        .collect();
    let target_border = BorderSegments::new(target, border_segments, reach);
    let reference_border = border_vertices(n, triangles);

    // The reference's edges and the matrix pattern: diagonal and edges.
    let mut edges: Vec<[u32; 2]> = triangles
        .iter()
        .flat_map(|&[a, b, c]| [[a, b], [b, c], [c, a]])
        .map(|[p, q]| [p.min(q), p.max(q)])
        .collect();
    edges.sort_unstable();
    edges.dedup();
    let mut degree = vec![0.0f64; n];
    for &[a, b] in &edges {
        degree[a as usize] += 1.0;
        degree[b as usize] += 1.0;
    }
    let matrix = |weights: &[f64], alpha: f64| {
        let mut entries: Vec<Triplet<usize, usize, f64>> =
            Vec::with_capacity(n + 2 * edges.len() + 9 * pins.len() + holds.len());
        for i in 0..n {
            entries.push(Triplet::new(i, i, weights[i] + alpha * degree[i] + EPSILON));
        }
        // A pin's |Σ wₖ (vₖ + dₖ) − q|² couples its triangle's corners (the
        // reference's edges: the pattern does not grow); repeated entries
        // are summed.
        for pin in &pins {
            for (a, wa) in pin.triangle.iter().zip(pin.weights) {
                for (b, wb) in pin.triangle.iter().zip(pin.weights) {
                    let value = pin_weight * f64::from(wa * wb);
                    entries.push(Triplet::new(*a as usize, *b as usize, value));
                }
            }
        }
        for (v, _) in &holds {
            entries.push(Triplet::new(*v as usize, *v as usize, hold_weight));
        }
        for &[a, b] in &edges {
            entries.push(Triplet::new(a as usize, b as usize, -alpha));
            entries.push(Triplet::new(b as usize, a as usize, -alpha));
        }
        SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &entries)
    };
    let Ok(first) = matrix(&vec![1.0; n], options.stiffness_start) else {
        return unchanged;
    };
    // Supernodal, not faer's default pick (simplicial for this pattern):
    // the ten factorisations and solves of an 11k-vertex rig took 133–222
    // ms simplicial, 79–134 ms supernodal (the same rig to the bit).
    let Ok(symbolic) = factorize_symbolic_cholesky(
        first.symbolic(),
        Side::Lower,
        SymmetricOrdering::Amd,
        CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        },
    ) else {
        return unchanged;
    };
    let par = Par::Seq;
    let mut workspace = MemBuffer::new(StackReq::any_of(&[
        symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
        symbolic.solve_in_place_scratch::<f64>(3, par),
    ]));
    let mut factor = vec![0.0f64; symbolic.len_val()];

    let steps = options.steps.max(1);
    let mut fitted = match constraints.start {
        Some(start) if start.len() == n && start.iter().all(|p| p.is_finite()) => start.to_vec(),
        _ => positions.to_vec(),
    };
    let mut result = unchanged.clone();
    let mut last_found: Vec<Option<SurfacePoint>> = vec![None; n];
    for step in 0..steps {
        let t = if steps == 1 {
            1.0
        } else {
            step as f64 / (steps - 1) as f64
        };
        let alpha =
            options.stiffness_start * (options.stiffness_end / options.stiffness_start).powf(t);
        for _ in 0..options.passes.max(1) {
            let normals = crate::vertex_normals(&fitted, triangles);
            // Each search starts from the vertex's match of the pass before
            // (the fit moves little from one pass to the next).
            let found: Vec<Option<SurfacePoint>> = fitted
                .par_iter()
                .zip(&normals)
                .zip(&last_found)
                .map(|((p, normal), last)| {
                    if *normal == Vec3::ZERO {
                        return None;
                    }
                    let hint = last.map(|m| m.triangle);
                    lookup.closest_near(*p, *normal, reach, options.min_normal_dot, hint)
                })
                .collect();
            let mut matches: Vec<Option<(Vec3, f32)>> = found
                .par_iter()
                .map(|m| {
                    let m = (*m)?;
                    if on_border(m.triangle, m.weights) {
                        return None;
                    }
                    let [a, b, c] = valid[m.triangle as usize].map(|v| target[v as usize]);
                    Some((
                        a * m.weights[0] + b * m.weights[1] + c * m.weights[2],
                        m.distance,
                    ))
                })
                .collect();
            if let Some((h_ref, h_tgt, gradients)) = reliefs.as_ref() {
                let max_slide = (options.relief_slide_px / px_per_unit) as f32;
                for (i, (m, f)) in matches.iter_mut().zip(&found).enumerate() {
                    let (Some((u, _)), Some(f)) = (m.as_mut(), f) else {
                        continue;
                    };
                    let tri = valid[f.triangle as usize];
                    let h_u: f32 = (0..3).map(|k| h_tgt[tri[k] as usize] * f.weights[k]).sum();
                    let g: Vec3 = (0..3)
                        .map(|k| gradients[tri[k] as usize] * f.weights[k])
                        .sum();
                    let step =
                        g * ((h_ref[i] - h_u) / (g.length_squared() + RELIEF_KAPPA * RELIEF_KAPPA));
                    if step.is_finite() {
                        *u += step.clamp_length_max(max_slide);
                    }
                }
            }
            last_found = found;
            let mut weights: Vec<f64> = matches
                .iter()
                .map(|m| if m.is_some() { 1.0 } else { 0.0 })
                .collect();
            // A reference vertex on its border takes the closest point of the
            // target's border, where one is within reach.
            if border_weight > 0.0 {
                let on_border: Vec<Option<(Vec3, f32)>> = fitted
                    .par_iter()
                    .enumerate()
                    .zip(&normals)
                    .map(|((i, p), normal)| {
                        if !reference_border[i] || *normal == Vec3::ZERO {
                            return None;
                        }
                        target_border.closest(*p, *normal, reach, options.min_normal_dot)
                    })
                    .collect();
                for (i, b) in on_border.into_iter().enumerate() {
                    if let Some(b) = b {
                        matches[i] = Some(b);
                        weights[i] = border_weight;
                    }
                }
            }
            let matched = matches.iter().flatten().count();
            if matched == 0 {
                return result;
            }
            let Ok(a) = matrix(&weights, alpha) else {
                return result;
            };
            let Ok(llt) = symbolic.factorize_numeric_llt(
                &mut factor,
                a.as_ref(),
                Side::Lower,
                LltRegularization::default(),
                par,
                MemStack::new(&mut workspace),
                Default::default(),
            ) else {
                return result;
            };
            let mut rhs = Mat::<f64>::from_fn(n, 3, |i, axis| match matches[i] {
                Some((u, _)) => weights[i] * (u - positions[i])[axis] as f64,
                None => 0.0,
            });
            for pin in &pins {
                let at: Vec3 = (0..3)
                    .map(|k| positions[pin.triangle[k] as usize] * pin.weights[k])
                    .sum();
                let pull = pin.target - at;
                for (v, w) in pin.triangle.iter().zip(pin.weights) {
                    for axis in 0..3 {
                        rhs[(*v as usize, axis)] += pin_weight * f64::from(w * pull[axis]);
                    }
                }
            }
            for (v, q) in &holds {
                let pull = *q - positions[*v as usize];
                for axis in 0..3 {
                    rhs[(*v as usize, axis)] += hold_weight * f64::from(pull[axis]);
                }
            }
            llt.solve_in_place_with_conj(
                Conj::No,
                rhs.as_mut(),
                par,
                MemStack::new(&mut workspace),
            );
            let next: Vec<Vec3> = (0..n)
                .map(|i| {
                    positions[i]
                        + Vec3::new(rhs[(i, 0)] as f32, rhs[(i, 1)] as f32, rhs[(i, 2)] as f32)
                })
                .collect();
            if next.iter().any(|p| !p.is_finite()) {
                return result;
            }
            fitted = next;
            let mean_distance = matches.iter().flatten().map(|m| m.1).sum::<f32>() / matched as f32;
            result = Registration {
                positions: fitted.clone(),
                matched,
                mean_distance,
            };
        }
    }
    result
}

/// Per vertex, its height along its normal above the area-weighted mean of
/// the surface's vertices within `radius` (model units): the relief of the
/// surface at that scale (positive on a ridge, negative in a fold).
fn relief(positions: &[Vec3], triangles: &[[u32; 3]], normals: &[Vec3], radius: f32) -> Vec<f32> {
    let mut area = vec![0.0f32; positions.len()];
    for &[a, b, c] in triangles {
        let [pa, pb, pc] = [a, b, c].map(|v| positions[v as usize]);
        let third = (pb - pa).cross(pc - pa).length() / 6.0;
        for v in [a, b, c] {
            area[v as usize] += third;
        }
    }
    let grid = super::point_grid::PointGrid::new(positions, radius, |v| {
        area[v] > 0.0 && positions[v].is_finite()
    });
    let r2 = radius * radius;
    positions
        .par_iter()
        .enumerate()
        .map(|(v, p)| {
            if area[v] == 0.0 || !p.is_finite() {
                return 0.0;
            }
            let (mut sum, mut weight) = (Vec3::ZERO, 0.0f32);
            grid.for_each_near(*p, |u| {
                let q = positions[u as usize];
                if (q - *p).length_squared() <= r2 {
                    sum += q * area[u as usize];
                    weight += area[u as usize];
                }
            });
            if weight > 0.0 {
                (*p - sum / weight).dot(normals[v])
            } else {
                0.0
            }
        })
        .collect()
}

/// The key of the edge between vertices `p` and `q`, either way round.
fn edge_key(p: u32, q: u32) -> u64 {
    (p.min(q) as u64) << 32 | p.max(q) as u64
}

/// The keys ([`edge_key`]) of the edges used by one triangle alone,
/// ascending.
fn border_edge_keys(triangles: &[[u32; 3]]) -> Vec<u64> {
    let mut edges: Vec<u64> = triangles
        .par_iter()
        .flat_map_iter(|&[a, b, c]| [edge_key(a, b), edge_key(b, c), edge_key(c, a)])
        .collect();
    edges.par_sort_unstable();
    edges
        .chunk_by(|a, b| a == b)
        .filter(|run| run.len() == 1)
        .map(|run| run[0])
        .collect()
}

/// Per vertex of a surface of `count` vertices, whether it lies on an edge
/// of one triangle only (its border).
pub(super) fn border_vertices(count: usize, triangles: &[[u32; 3]]) -> Vec<bool> {
    let mut on = vec![false; count];
    for key in border_edge_keys(triangles) {
        on[(key >> 32) as usize] = true;
        on[(key & 0xffff_ffff) as usize] = true;
    }
    on
}

/// The target's border edges (each with its triangle's normal) on a grid of
/// cells of one reach: the closest point of any of them to a point, within
/// that reach, whose triangle faces the way the point's surface does.
struct BorderSegments<'a> {
    points: &'a [Vec3],
    segments: Vec<([u32; 2], Vec3)>,
    cell: f32,
    cells: rustc_hash::FxHashMap<[i32; 3], Vec<u32>>,
}

impl<'a> BorderSegments<'a> {
    fn new(points: &'a [Vec3], segments: Vec<([u32; 2], Vec3)>, cell: f32) -> Self {
        let mut cells: rustc_hash::FxHashMap<[i32; 3], Vec<u32>> = Default::default();
        let key = |p: Vec3| (p / cell).floor().as_ivec3();
        for (k, &([a, b], _)) in segments.iter().enumerate() {
            let (p, q) = (points[a as usize], points[b as usize]);
            let (lo, hi) = (key(p.min(q)), key(p.max(q)));
            // An edge longer than 64 reaches is no lid's or lip's.
            if (hi - lo).max_element() > 64 {
                continue;
            }
            for z in lo.z..=hi.z {
                for y in lo.y..=hi.y {
                    for x in lo.x..=hi.x {
                        cells.entry([x, y, z]).or_default().push(k as u32);
                    }
                }
            }
        }
        BorderSegments {
            points,
            segments,
            cell,
            cells,
        }
    }

    fn closest(&self, p: Vec3, normal: Vec3, reach: f32, min_dot: f32) -> Option<(Vec3, f32)> {
        let c = (p / self.cell).floor().as_ivec3();
        let mut best: Option<(Vec3, f32)> = None;
        for z in -1..=1 {
            for y in -1..=1 {
                for x in -1..=1 {
                    let Some(list) = self.cells.get(&[c.x + x, c.y + y, c.z + z]) else {
                        continue;
                    };
                    for &k in list {
                        let ([a, b], facing) = self.segments[k as usize];
                        if facing.dot(normal) < min_dot {
                            continue;
                        }
                        let (a, b) = (self.points[a as usize], self.points[b as usize]);
                        let e = b - a;
                        let t = ((p - a).dot(e) / e.length_squared().max(1e-20)).clamp(0.0, 1.0);
                        let q = a + e * t;
                        let d = (p - q).length();
                        if d <= reach && best.is_none_or(|(_, bd)| d < bd) {
                            best = Some((q, d));
                        }
                    }
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::test_sheet::sheet;

    /// [`register`] of one test sheet onto another at 100 pixels per unit.
    fn fit_sheets(
        (reference, triangles): (&[Vec3], &[[u32; 3]]),
        (target, target_triangles): (&[Vec3], &[[u32; 3]]),
        options: RegisterOptions,
    ) -> Registration {
        register(
            reference,
            triangles,
            target,
            target_triangles,
            100.0,
            &options,
        )
    }

    #[test]
    fn a_flat_sheet_takes_the_shape_of_a_bump_below_it() {
        // The reference flat; the target a bump of height 0.05 over it.
        let (reference, triangles) = sheet(21, |_, _| 0.0);
        let bump = |x: f32, y: f32| 0.05 * (-((x - 0.5).powi(2) + (y - 0.5).powi(2)) / 0.05).exp();
        let (target, target_triangles) = sheet(41, bump);
        let supple = RegisterOptions {
            stiffness_end: 0.5,
            passes: 4,
            ..RegisterOptions::default()
        };
        let fit = register(
            &reference,
            &triangles,
            &target,
            &target_triangles,
            100.0,
            &supple,
        );
        assert!(fit.matched > 300, "{}", fit.matched);
        // Inside the border, the fitted vertices lie on the bump (mean
        // distance within 5 % of its height, the worst within 20 %: the
        // membrane rounds its foot) and each stays above its own (x, y)
        // (within 0.02).
        let (mut sum, mut count, mut worst) = (0.0f32, 0, 0.0f32);
        for (p, q) in reference.iter().zip(&fit.positions) {
            if p.x < 0.1 || p.x > 0.9 || p.y < 0.1 || p.y > 0.9 {
                continue;
            }
            let off = (q.z - bump(q.x, q.y)).abs();
            (sum, count, worst) = (sum + off, count + 1, worst.max(off));
            assert!((q.truncate() - p.truncate()).length() < 0.02, "{p} → {q}");
        }
        let mean = sum / count as f32;
        assert!(mean < 0.0025 && worst < 0.01, "mean {mean}, worst {worst}");
    }

    #[test]
    fn a_hole_slides_onto_the_targets_hole() {
        // Two flat sheets, each with a hole (an eye's opening); the
        // target's lies 0.03 higher. The reference's hole border ends on
        // the target's; without the borders' matches it stays where the
        // flat sheet below it put it.
        let holed = |k: u32, lift: f32| {
            let (p, t) = sheet(k, |_, _| 0.0);
            let inside =
                |q: Vec3| (0.4..=0.6).contains(&q.x) && (0.45 + lift..=0.55 + lift).contains(&q.y);
            let kept: Vec<[u32; 3]> = t
                .into_iter()
                .filter(|tri| {
                    let c = tri.iter().map(|&v| p[v as usize]).sum::<Vec3>() / 3.0;
                    !inside(c)
                })
                .collect();
            (p, kept)
        };
        let (reference, triangles) = holed(21, 0.0);
        let (target, target_triangles) = holed(41, 0.03);
        // The hole's upper and lower edges: how far each of the
        // reference's vertices there lies from the target's edge above or
        // below it (the target's hole as its triangles' centroids cut it:
        // y from 0.475 to 0.575).
        let edges: Vec<(usize, f32)> = (0..reference.len())
            .filter(|&v| reference[v].x > 0.41 && reference[v].x < 0.59)
            .filter_map(|v| match reference[v].y {
                y if (y - 0.45).abs() < 1e-4 => Some((v, 0.475)),
                y if (y - 0.55).abs() < 1e-4 => Some((v, 0.575)),
                _ => None,
            })
            .collect();
        assert!(edges.len() >= 6, "{}", edges.len());
        let off = |border_weight: f64| {
            let fit = fit_sheets(
                (&reference, &triangles),
                (&target, &target_triangles),
                RegisterOptions {
                    border_weight,
                    ..RegisterOptions::default()
                },
            );
            edges
                .iter()
                .map(|&(v, y)| (fit.positions[v].y - y).abs())
                .sum::<f32>()
                / edges.len() as f32
        };
        // Most of the way against the membrane, in ten passes (0.025 → 0.009).
        let (with, without) = (off(RegisterOptions::default().border_weight), off(0.0));
        assert!(
            without > 0.02,
            "no border matches: {without} off the target's hole"
        );
        assert!(
            with < 0.4 * without,
            "border matches: {with} off the target's hole"
        );
    }

    #[test]
    fn a_ridge_slides_onto_the_targets_ridge() {
        // Two sheets with a ridge along y; the target's lies 0.03 further
        // along x. The closest points leave the reference's ridge on the
        // target's flank (measured: at 0.455); its relief slides it most of
        // the way (to 0.473).
        let ridge = |at: f32| move |x: f32, _: f32| 0.02 * (-(x - at).powi(2) / 0.0015).exp();
        let (reference, triangles) = sheet(61, ridge(0.45));
        let (target, target_triangles) = sheet(81, ridge(0.48));
        let crest: Vec<usize> = (0..reference.len())
            .filter(|&v| (reference[v].x - 0.45).abs() < 1e-4)
            .filter(|&v| (0.2..=0.8).contains(&reference[v].y))
            .collect();
        assert!(crest.len() > 20, "{}", crest.len());
        let crest_x = |relief_radius_px: f64| {
            let fit = fit_sheets(
                (&reference, &triangles),
                (&target, &target_triangles),
                RegisterOptions {
                    relief_radius_px,
                    ..RegisterOptions::default()
                },
            );
            crest.iter().map(|&v| fit.positions[v].x).sum::<f32>() / crest.len() as f32
        };
        let (with, without) = (
            crest_x(RegisterOptions::default().relief_radius_px),
            crest_x(0.0),
        );
        assert!(
            (without - 0.48).abs() > 0.015,
            "closest points alone: the crest at {without}"
        );
        assert!(
            (with - 0.48).abs() < 0.5 * (without - 0.48).abs(),
            "with the relief: the crest at {with} (without {without})"
        );
    }

    #[test]
    fn clustering_keeps_the_surface_and_its_winding() {
        // A bump of 201² vertices clustered to cells of 0.02: about 50²
        // vertices, every one within half a cell's diagonal of the surface,
        // every triangle still facing +z.
        let bump = |x: f32, y: f32| 0.05 * (-((x - 0.5).powi(2) + (y - 0.5).powi(2)) / 0.05).exp();
        let (p, t) = sheet(201, bump);
        let (cp, ct) = cluster_vertices(&p, &t, 0.02);
        assert!((2_000..3_000).contains(&cp.len()), "{} vertices", cp.len());
        for q in &cp {
            assert!((q.z - bump(q.x, q.y)).abs() < 0.02, "{q}");
        }
        assert!(ct.len() > 4_000, "{} triangles", ct.len());
        for &[a, b, c] in &ct {
            let n = (cp[b as usize] - cp[a as usize]).cross(cp[c as usize] - cp[a as usize]);
            assert!(n.z > 0.0, "a triangle turned over");
        }
    }

    #[test]
    fn a_sheet_facing_away_is_not_matched() {
        let (reference, triangles) = sheet(11, |_, _| 0.0);
        let (target, target_triangles) = sheet(11, |_, _| 0.01);
        let flipped: Vec<[u32; 3]> = target_triangles
            .iter()
            .map(|&[a, b, c]| [a, c, b])
            .collect();
        let fit = register(
            &reference,
            &triangles,
            &target,
            &flipped,
            100.0,
            &RegisterOptions::default(),
        );
        assert_eq!(fit.matched, 0);
        assert_eq!(fit.positions, reference);
    }

    #[test]
    fn a_pin_draws_its_point_and_a_hold_its_vertex() {
        // Reference and target the same flat sheet: left alone, the fit
        // stays where it is; a pin at a triangle's centroid 3 px along x and
        // a hold on a vertex 2 px along y each draw the fit most of the way
        // there, along the sheet, and the far side less.
        let (reference, triangles) = sheet(21, |_, _| 0.0);
        let (target, target_triangles) = sheet(41, |_, _| 0.0);
        let near = |p: Vec3, q: [f32; 2]| (p.truncate() - glam::Vec2::from(q)).length();
        let pinned = *triangles
            .iter()
            .find(|t| {
                t.iter()
                    .all(|&v| near(reference[v as usize], [0.3, 0.5]) < 0.08)
            })
            .expect("a triangle near (0.3, 0.5)");
        let centroid = |p: &[Vec3]| pinned.iter().map(|&v| p[v as usize]).sum::<Vec3>() / 3.0;
        let held = (0..reference.len())
            .min_by(|&a, &b| {
                near(reference[a], [0.7, 0.5]).total_cmp(&near(reference[b], [0.7, 0.5]))
            })
            .expect("vertices");
        let far = (0..reference.len())
            .min_by(|&a, &b| {
                near(reference[a], [0.5, 0.05]).total_cmp(&near(reference[b], [0.5, 0.05]))
            })
            .expect("vertices");
        let fit = |constraints: &Constraints| {
            register_constrained(
                &reference,
                &triangles,
                &target,
                &target_triangles,
                100.0,
                &RegisterOptions::default(),
                constraints,
            )
            .positions
        };
        let free = fit(&Constraints::default());
        let moved = free
            .iter()
            .zip(&reference)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0f32, f32::max);
        assert!(moved < 1e-3, "{moved}");
        let pins = [Pin {
            triangle: pinned,
            weights: [1.0 / 3.0; 3],
            target: centroid(&reference) + Vec3::new(0.03, 0.0, 0.0),
        }];
        let holds = [(held as u32, reference[held] + Vec3::new(0.0, 0.02, 0.0))];
        let drawn = fit(&Constraints {
            pins: &pins,
            pin_weight: 100.0,
            holds: &holds,
            hold_weight: 100.0,
            ..Constraints::default()
        });
        let pin_moved = centroid(&drawn) - centroid(&reference);
        assert!(
            pin_moved.x > 0.02 && pin_moved.z.abs() < 1e-3,
            "{pin_moved}"
        );
        let hold_moved = drawn[held] - reference[held];
        assert!(
            hold_moved.y > 0.015 && hold_moved.z.abs() < 1e-3,
            "{hold_moved}"
        );
        // The membrane spreads the pull, fading with distance (the flat
        // target holds nothing along it).
        let far_moved = (drawn[far] - reference[far]).length();
        assert!(
            far_moved < 0.5 * pin_moved.length(),
            "{far_moved} vs {pin_moved}"
        );
    }

    #[test]
    fn a_fit_starts_where_it_is_told() {
        // A sheet 0.2 over the target is out of reach (12 px at 100 px per
        // unit); started on it, the fit is held there by its matches.
        let (reference, triangles) = sheet(21, |_, _| 0.2);
        let (target, target_triangles) = sheet(41, |_, _| 0.0);
        let start: Vec<Vec3> = reference
            .iter()
            .map(|p| *p - Vec3::new(0.0, 0.0, 0.2))
            .collect();
        let fit = |start: Option<&[Vec3]>| {
            register_constrained(
                &reference,
                &triangles,
                &target,
                &target_triangles,
                100.0,
                &RegisterOptions::default(),
                &Constraints {
                    start,
                    ..Constraints::default()
                },
            )
        };
        assert_eq!(fit(None).matched, 0);
        let started = fit(Some(&start));
        assert!(started.matched > 300, "{}", started.matched);
        let worst = started
            .positions
            .iter()
            .map(|p| p.z.abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 0.02, "{worst}");
        // A start of another length is not one.
        assert_eq!(fit(Some(&start[1..])).matched, 0);
    }
}
