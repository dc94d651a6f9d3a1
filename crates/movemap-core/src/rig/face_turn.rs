//! The target face's yaw and roll against the reference's, from a lookup's
//! dense correspondence, by which every movement is turned (beyond the
//! paper, whose maps move a face as the reference faces).
//!
//! A face modelled a few degrees off the reference's pose gets the
//! reference's movements in the reference's directions: a jaw that drops
//! straight down on a face turned 3° is 5 % off its own. The surface lookups
//! pair each matched target vertex with a reference point, the map lookup
//! each sampled vertex with the point of the maps' surface it samples (its
//! pixel and depth); the rotation of
//! the similarity fitted to those pairs (Umeyama) is the face's turn. Only
//! its yaw (about y) and roll (about z) are used: they move the face's plane
//! of symmetry, which the two faces' shapes do not (faces are symmetric),
//! while its pitch (about x) trades depth against height and is as much the
//! face's shape as its pose: the eight evaluation people made in the
//! reference's exact pose measure −4.9° to +3.5° of pitch this way, and
//! turning their movements by it cost them up to 1.1 points; yaw and roll alone moved the people's medians
//! by −0.5 points (docs/rig-accuracy-people.md: the dev half decided, the
//! test half agreed), the untouched people's by at most +0.2. Half the
//! pitch, tried later, helped the dev half's turned people (its median
//! 6.7 → 5.7 %) but not the test half's mean (8.78 → 8.82 %): dropped.
//!
//! The surface lookups then take the yaw and roll from the two faces'
//! planes of symmetry instead ([`FaceTurn::by_symmetry`], [`SymmetryPlane`]:
//! mirror ICP, point to plane): the correspondence's own errors tip the
//! similarity towards the reference's pose (the people turned 3° of yaw and
//! 2° of roll measured 1.9° and 0.9° by it, 3.0° and 1.7° by the planes;
//! the first subject turned 30° and stood back up by its frame found, a
//! residual 1.38° of yaw and −0.12° of roll, 1.06° and 0.16° by it, 1.38°
//! and −0.12° by the planes). On the people's dev half the turn's share of
//! the registered lookup's error went 1.2 → 0.6 % and the rig 8.9 → 8.8 %
//! (the test half 2.4 → 0.9 %, 8.9 → 8.8 %): what the turn still loses is
//! its pitch.

use glam::{DMat3, DQuat, EulerRot, Mat3, Vec3};

use super::point_grid::PointGrid;
use crate::Similarity;

/// Largest yaw or roll turned by: past it the correspondence is more likely
/// wrong than the face so turned (the front ends warn of a turned head past
/// 10°, [`crate::align::pose::HeadRotation::LIMITS_DEG`]).
pub const MAX_FACE_TURN_DEG: f64 = 20.0;

/// Fewest pairs a turn is fitted on.
pub const MIN_FACE_TURN_PAIRS: usize = 100;

/// The target face's yaw and roll against the reference's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaceTurn {
    /// About the vertical axis y, degrees (positive: the face turns towards +x).
    pub yaw_deg: f64,
    /// About the view axis z, degrees (counter-clockwise as seen from +z).
    pub roll_deg: f64,
    /// About x, degrees: measured, not used (see the module's notes).
    pub pitch_deg: f64,
    /// Pairs it was fitted on.
    pub pairs: usize,
}

impl FaceTurn {
    /// The turn of the similarity taking `reference[i]` onto `target[i]`
    /// (reference and target model space, each its own unit); `None` with
    /// fewer than [`MIN_FACE_TURN_PAIRS`] pairs, a degenerate fit, or a
    /// yaw or roll past [`MAX_FACE_TURN_DEG`].
    pub fn fit(reference: &[Vec3], target: &[Vec3]) -> Option<FaceTurn> {
        if reference.len() < MIN_FACE_TURN_PAIRS {
            return None;
        }
        let (similarity, _) = Similarity::fit(reference, target, true)?;
        let (yaw, pitch, roll) = DQuat::from_mat3(&similarity.rotation).to_euler(EulerRot::YXZ);
        let turn = FaceTurn {
            yaw_deg: yaw.to_degrees(),
            roll_deg: roll.to_degrees(),
            pitch_deg: pitch.to_degrees(),
            pairs: reference.len(),
        };
        let within = |a: f64| a.is_finite() && a.abs() <= MAX_FACE_TURN_DEG;
        (within(turn.yaw_deg) && within(turn.roll_deg)).then_some(turn)
    }

    /// This turn with its yaw and roll taken from the two faces' planes of
    /// symmetry ([`SymmetryPlane::fit`], each face as a cloud of its
    /// surface's points and the points of it mirrored, with their normals,
    /// and its own reach), the target's started
    /// from this turn's plane; itself where either plane is not found or the
    /// result is past [`MAX_FACE_TURN_DEG`]. Its pitch (measured, unused)
    /// stays the similarity's: a plane of symmetry says nothing of it.
    pub fn by_symmetry(
        self,
        (target, target_points, target_normals): (&OrientedPoints, &[Vec3], &[Vec3]),
        target_reach: f32,
        (reference, reference_points, reference_normals): (&OrientedPoints, &[Vec3], &[Vec3]),
        reference_reach: f32,
    ) -> FaceTurn {
        let start = |points: &[Vec3], normal: glam::DVec3| {
            let mut along: Vec<f64> = points.iter().map(|p| normal.dot(p.as_dvec3())).collect();
            along.sort_by(f64::total_cmp);
            SymmetryPlane {
                normal,
                offset: along.get(along.len() / 2).copied().unwrap_or(0.0),
                pairs: 0,
            }
        };
        let Some(reference_plane) = SymmetryPlane::fit(
            reference,
            reference_points,
            reference_normals,
            start(reference_points, glam::DVec3::X),
            reference_reach,
        ) else {
            return self;
        };
        let guess = self.rotation().as_dmat3() * reference_plane.normal;
        let Some(target_plane) = SymmetryPlane::fit(
            target,
            target_points,
            target_normals,
            start(target_points, guess),
            target_reach,
        ) else {
            return self;
        };
        let (yaw_deg, roll_deg) = target_plane.yaw_roll_from(&reference_plane);
        let within = |a: f64| a.is_finite() && a.abs() <= MAX_FACE_TURN_DEG;
        if within(yaw_deg) && within(roll_deg) {
            FaceTurn {
                yaw_deg,
                roll_deg,
                ..self
            }
        } else {
            self
        }
    }

    /// The rotation movements are turned by: yaw, then roll about the view
    /// axis before it (`Ry · Rz`), no pitch.
    pub fn rotation(&self) -> Mat3 {
        DMat3::from_euler(
            EulerRot::YXZ,
            self.yaw_deg.to_radians(),
            0.0,
            self.roll_deg.to_radians(),
        )
        .as_mat3()
    }
}

/// Points of a surface with their unit normals, gridded for the nearest
/// one: what [`SymmetryPlane::fit`] seeks mirror partners among (a sample
/// of a face's vertices stands for its surface: the partner's tangent plane
/// does the rest).
#[derive(Clone, Debug)]
pub struct OrientedPoints {
    points: Vec<Vec3>,
    normals: Vec<Vec3>,
    grid: PointGrid,
}

impl OrientedPoints {
    /// The points (those finite, with a finite nonzero normal, which is
    /// normalised) on a grid of `cell` model units: a search within at most
    /// `cell` visits 27 cells.
    pub fn new(points: &[Vec3], normals: &[Vec3], cell: f32) -> OrientedPoints {
        let cell = if cell.is_finite() && cell > 0.0 {
            cell
        } else {
            1.0
        };
        let (points, normals): (Vec<Vec3>, Vec<Vec3>) = points
            .iter()
            .zip(normals)
            .filter(|(p, n)| p.is_finite() && n.is_finite() && n.length_squared() > 0.0)
            .map(|(p, n)| (*p, n.normalize()))
            .unzip();
        let grid = PointGrid::new(&points, cell, |_| true);
        OrientedPoints {
            points,
            normals,
            grid,
        }
    }

    /// The nearest point within `reach` (at most the grid's cell) of `p`
    /// whose normal has a dot product of at least `min_dot` with `normal`:
    /// its position, normal and distance.
    pub fn nearest(
        &self,
        p: Vec3,
        normal: Vec3,
        reach: f32,
        min_dot: f32,
    ) -> Option<(Vec3, Vec3, f32)> {
        if !p.is_finite() {
            return None;
        }
        let reach = reach.min(self.grid.cell());
        let mut best: Option<(f32, u32)> = None;
        self.grid.for_each_near(p, |i| {
            let d = (self.points[i as usize] - p).length();
            let better = best.is_none_or(|(bd, bi)| d < bd || (d == bd && i < bi));
            if d <= reach && better && self.normals[i as usize].dot(normal) >= min_dot {
                best = Some((d, i));
            }
        });
        best.map(|(d, i)| (self.points[i as usize], self.normals[i as usize], d))
    }
}

/// A plane `normal · p = offset` (unit normal, model units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SymmetryPlane {
    /// Unit normal (a fitted plane's points the way its start's did).
    pub normal: glam::DVec3,
    /// Signed distance of the plane from the origin along `normal`.
    pub offset: f64,
    /// Pairs of mirror partners it was fitted on at the last pass.
    pub pairs: usize,
}

/// Passes of [`SymmetryPlane::fit`].
const SYMMETRY_PASSES: usize = 30;

/// A pass of [`SymmetryPlane::fit`] turning the mirror by less than this
/// (radians) ends the fit.
const SYMMETRY_CONVERGED_RAD: f64 = 2e-5;

/// Share of the pairs, the farthest from mirroring each other, that
/// [`SymmetryPlane::fit`] leaves out of each pass.
const SYMMETRY_TRIM: f64 = 0.2;

impl SymmetryPlane {
    /// The plane that mirrors the surface sampled by `cloud` onto itself
    /// best, over the points `points` (with their normals) of it: mirror ICP
    /// from the plane `start` (each point mirrored, its partner the nearest
    /// point of the cloud within `reach` whose normal agrees with the
    /// mirrored normal; per pass the rigid step that brings the images onto
    /// their partners' tangent planes, point to plane, the fifth of the
    /// pairs farthest apart left out, until a pass turns the mirror by less
    /// than a thousandth of a degree). `None` with fewer than
    /// [`MIN_FACE_TURN_PAIRS`] partners.
    pub fn fit(
        cloud: &OrientedPoints,
        points: &[Vec3],
        normals: &[Vec3],
        start: SymmetryPlane,
        reach: f32,
    ) -> Option<SymmetryPlane> {
        use glam::DVec3;
        use rayon::prelude::*;
        // The mirror map x -> A x + b, refined by rigid fits of each point's
        // image onto its partner.
        let n0 = start.normal.normalize_or(DVec3::X);
        let mut a = DMat3::IDENTITY - 2.0 * DMat3::from_cols(n0 * n0.x, n0 * n0.y, n0 * n0.z);
        let mut b = n0 * (2.0 * start.offset);
        let mut count = 0;
        for _ in 0..SYMMETRY_PASSES {
            let pairs: Vec<(Vec3, Vec3, f64, Vec3)> = points
                .par_iter()
                .zip(normals)
                .filter_map(|(p, normal)| {
                    let image = (a * p.as_dvec3() + b).as_vec3();
                    let mirrored = (a * normal.as_dvec3()).as_vec3();
                    let (partner, partner_normal, distance) =
                        cloud.nearest(image, mirrored, reach, 0.5)?;
                    Some((image, partner, distance as f64, partner_normal))
                })
                .collect();
            if pairs.len() < MIN_FACE_TURN_PAIRS {
                return None;
            }
            let mut order: Vec<usize> = (0..pairs.len()).collect();
            order.sort_by(|&i, &j| pairs[i].2.total_cmp(&pairs[j].2));
            order.truncate(((pairs.len() as f64 * (1.0 - SYMMETRY_TRIM)) as usize).max(3));
            // Point-to-plane: the small rotation ω and shift t that bring
            // each image onto its partner's tangent plane (about the images'
            // centroid).
            let centre =
                order.iter().map(|&i| pairs[i].0.as_dvec3()).sum::<DVec3>() / order.len() as f64;
            let mut normal_matrix = nalgebra::Matrix6::<f64>::zeros();
            let mut rhs = nalgebra::Vector6::<f64>::zeros();
            for &i in &order {
                let (x, q, _, n) = pairs[i];
                let (x, q, n) = (x.as_dvec3() - centre, q.as_dvec3() - centre, n.as_dvec3());
                let c = x.cross(n);
                let j = nalgebra::Vector6::new(c.x, c.y, c.z, n.x, n.y, n.z);
                normal_matrix += j * j.transpose();
                rhs += j * (q - x).dot(n);
            }
            let step = normal_matrix.cholesky().map(|c| c.solve(&rhs))?;
            let omega = DVec3::new(step[0], step[1], step[2]);
            let shift = DVec3::new(step[3], step[4], step[5]);
            let rotation = if omega.length() > 0.0 {
                DMat3::from_axis_angle(omega.normalize(), omega.length())
            } else {
                DMat3::IDENTITY
            };
            // x -> R (x - c) + c + t.
            let translation = centre - rotation * centre + shift;
            a = rotation * a;
            b = rotation * b + translation;
            count = pairs.len();
            // Converged: a step below a thousandth of a degree.
            if omega.length() < SYMMETRY_CONVERGED_RAD {
                break;
            }
        }
        // The plane: A's direction reversed (nn^T = (I - A_sym) / 2), its
        // offset the median of each point's and its image's midpoint.
        let flip = DMat3::IDENTITY - (a + a.transpose()) * 0.5;
        let mut normal = (0..3)
            .map(|k| flip.col(k))
            .max_by(|u, v| u.length_squared().total_cmp(&v.length_squared()))
            .unwrap_or(DVec3::X);
        for _ in 0..8 {
            normal = (flip * normal).normalize_or_zero();
        }
        if normal == DVec3::ZERO {
            return None;
        }
        if normal.dot(n0) < 0.0 {
            normal = -normal;
        }
        let mut middles: Vec<f64> = points
            .iter()
            .map(|p| {
                let p = p.as_dvec3();
                normal.dot((p + a * p + b) / 2.0)
            })
            .collect();
        middles.sort_by(f64::total_cmp);
        Some(SymmetryPlane {
            normal,
            offset: middles[middles.len() / 2],
            pairs: count,
        })
    }

    /// The yaw (about y) and roll (about z) that turn `reference`'s normal
    /// onto this one's, degrees (the convention of [`FaceTurn`]).
    pub fn yaw_roll_from(&self, reference: &SymmetryPlane) -> (f64, f64) {
        let angles = |n: glam::DVec3| ((-n.z).atan2(n.x), n.y.clamp(-1.0, 1.0).asin());
        let (yaw_t, roll_t) = angles(self.normal);
        let (yaw_r, roll_r) = angles(reference.normal);
        ((yaw_t - yaw_r).to_degrees(), (roll_t - roll_r).to_degrees())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lumpy, asymmetric cloud of points (a face's size, cm).
    fn cloud() -> Vec<Vec3> {
        (0..400)
            .map(|i| {
                let (a, b) = (i as f32 * 0.37, i as f32 * 0.11);
                Vec3::new(
                    7.0 * a.sin(),
                    9.0 * b.cos(),
                    3.0 * (a + b).sin() + 0.2 * a.cos(),
                )
            })
            .collect()
    }

    #[test]
    fn the_yaw_and_roll_of_a_turned_copy_are_found_and_its_pitch_left_out() {
        let reference = cloud();
        let truth = DMat3::from_euler(
            EulerRot::YXZ,
            3f64.to_radians(),
            (-2f64).to_radians(),
            2f64.to_radians(),
        );
        let target: Vec<Vec3> = reference
            .iter()
            .map(|p| (truth * p.as_dvec3() * 10.0).as_vec3() + Vec3::new(1.0, 2.0, 3.0))
            .collect();
        let turn = FaceTurn::fit(&reference, &target).expect("a turn");
        assert!((turn.yaw_deg - 3.0).abs() < 1e-3, "{turn:?}");
        assert!((turn.roll_deg - 2.0).abs() < 1e-3, "{turn:?}");
        assert!((turn.pitch_deg + 2.0).abs() < 1e-3, "{turn:?}");
        assert_eq!(turn.pairs, reference.len());
        // The rotation turns by yaw and roll alone.
        let expected = DMat3::from_euler(EulerRot::YXZ, 3f64.to_radians(), 0.0, 2f64.to_radians());
        let moved = turn.rotation() * Vec3::Y;
        assert!((moved.as_dvec3() - expected * glam::DVec3::Y).length() < 1e-6);
        // The view axis keeps its height: no pitch.
        assert!((turn.rotation() * Vec3::Z).y.abs() < 1e-6);
    }

    /// A sheet symmetric about x = 0.5 with features that pin its plane of
    /// symmetry (two bumps mirrored, a ridge along the middle, a dimple
    /// below), centred on the origin and turned by `yaw`, `roll` (degrees).
    fn symmetric_sheet(yaw: f64, roll: f64) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let (flat, triangles) = crate::rig::test_sheet::sheet(61, |x, y| {
            let u = (x - 0.5).abs();
            let bump =
                |cx: f32, cy: f32, r: f32| (-((u - cx).powi(2) + (y - cy).powi(2)) / r).exp();
            0.1 * bump(0.25, 0.65, 0.01) + 0.05 * bump(0.0, 0.5, 0.02)
                - 0.04 * bump(0.0, 0.2, 0.005)
                + 0.03 * bump(0.3, 0.25, 0.008)
        });
        let turn = DMat3::from_euler(EulerRot::YXZ, yaw.to_radians(), 0.0, roll.to_radians());
        let turned = flat
            .iter()
            .map(|p| (turn * (*p - Vec3::new(0.5, 0.5, 0.0)).as_dvec3()).as_vec3())
            .collect();
        (turned, triangles)
    }

    fn plane_of(positions: &[Vec3], triangles: &[[u32; 3]], start: glam::DVec3) -> SymmetryPlane {
        let normals = crate::vertex_normals(positions, triangles);
        let cloud = OrientedPoints::new(positions, &normals, 0.1);
        SymmetryPlane::fit(
            &cloud,
            positions,
            &normals,
            SymmetryPlane {
                normal: start,
                offset: 0.0,
                pairs: 0,
            },
            0.1,
        )
        .expect("a plane")
    }

    #[test]
    fn the_plane_of_symmetry_of_a_turned_sheet_gives_its_yaw_and_roll() {
        let (upright, triangles) = symmetric_sheet(0.0, 0.0);
        let reference = plane_of(&upright, &triangles, glam::DVec3::X);
        assert!(
            (reference.normal - glam::DVec3::X).length() < 1e-6,
            "{reference:?}"
        );
        assert!(reference.offset.abs() < 1e-4, "{reference:?}");
        // Turned 4° and 3°, fitted from the unturned plane: found to within
        // a hundredth of a degree.
        let (turned, _) = symmetric_sheet(4.0, 3.0);
        let plane = plane_of(&turned, &triangles, glam::DVec3::X);
        let (yaw, roll) = plane.yaw_roll_from(&reference);
        assert!(
            (yaw - 4.0).abs() < 0.01 && (roll - 3.0).abs() < 0.01,
            "{yaw} {roll}"
        );
        // A turn that the correspondence underestimated gets the planes' yaw
        // and roll, and keeps its pitch.
        let normals = |p: &[Vec3]| crate::vertex_normals(p, &triangles);
        let cloud = |p: &[Vec3]| OrientedPoints::new(p, &normals(p), 0.1);
        let (t, r) = (cloud(&turned), cloud(&upright));
        let rough = FaceTurn {
            yaw_deg: 2.0,
            roll_deg: 0.5,
            pitch_deg: -1.0,
            pairs: 500,
        };
        let refined = rough.by_symmetry(
            (&t, &turned, &normals(&turned)),
            0.1,
            (&r, &upright, &normals(&upright)),
            0.1,
        );
        assert!((refined.yaw_deg - 4.0).abs() < 0.01, "{refined:?}");
        assert!((refined.roll_deg - 3.0).abs() < 0.01, "{refined:?}");
        assert_eq!((refined.pitch_deg, refined.pairs), (-1.0, 500));
        // No partner within reach: the turn as it was.
        let far: Vec<Vec3> = turned.iter().map(|p| *p + Vec3::X * 10.0).collect();
        let kept = rough.by_symmetry(
            (&t, &far, &normals(&turned)),
            0.1,
            (&r, &upright, &normals(&upright)),
            0.1,
        );
        assert_eq!(kept, rough);
    }

    #[test]
    fn the_nearest_oriented_point_keeps_to_its_reach_and_its_normal() {
        let points = [
            Vec3::ZERO,
            Vec3::new(0.5, 0.0, 0.0),
            Vec3::new(0.0, 0.3, 0.0),
            Vec3::NAN,
        ];
        let normals = [Vec3::Z, Vec3::Z * 2.0, -Vec3::Z, Vec3::Z];
        let cloud = OrientedPoints::new(&points, &normals, 1.0);
        // The nearest whose normal agrees (the point at 0.3 faces away).
        let (p, n, d) = cloud
            .nearest(Vec3::new(0.0, 0.2, 0.1), Vec3::Z, 1.0, 0.5)
            .expect("a point");
        assert_eq!((p, n), (Vec3::ZERO, Vec3::Z));
        assert!((d - 0.05f32.sqrt()).abs() < 1e-6);
        // Normals are normalised; the reach bounds the search.
        let (p, n, _) = cloud
            .nearest(Vec3::new(0.45, 0.0, 0.0), Vec3::Z, 0.1, 0.5)
            .expect("a point");
        assert_eq!((p, n), (Vec3::new(0.5, 0.0, 0.0), Vec3::Z));
        assert!(cloud
            .nearest(Vec3::new(0.25, 0.0, 0.0), Vec3::Z, 0.2, 0.5)
            .is_none());
        // A reach past the grid's cell is the cell's; a non-finite query has
        // no match.
        assert!(cloud
            .nearest(Vec3::new(3.0, 0.0, 0.0), Vec3::Z, 5.0, 0.5)
            .is_none());
        assert!(cloud.nearest(Vec3::NAN, Vec3::Z, 1.0, 0.5).is_none());
    }

    #[test]
    fn an_unturned_copy_has_no_turn_and_a_wild_one_is_refused() {
        let reference = cloud();
        let scaled: Vec<Vec3> = reference.iter().map(|p| *p * 0.1).collect();
        let turn = FaceTurn::fit(&reference, &scaled).expect("a turn");
        assert!(turn.yaw_deg.abs() < 1e-4 && turn.roll_deg.abs() < 1e-4);
        assert!((turn.rotation() * Vec3::X - Vec3::X).length() < 1e-6);
        let wild = DMat3::from_rotation_y(40f64.to_radians());
        let turned: Vec<Vec3> = reference
            .iter()
            .map(|p| (wild * p.as_dvec3()).as_vec3())
            .collect();
        assert_eq!(FaceTurn::fit(&reference, &turned), None);
        assert_eq!(FaceTurn::fit(&reference[..50], &scaled[..50]), None);
    }
}
