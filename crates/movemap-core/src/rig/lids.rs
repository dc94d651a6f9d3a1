//! Lids that meet at a blink and never pass through each other (issue 17).
//!
//! Any lookup carries a reference's blink onto a target whose eyes open
//! wider or narrower, through a correspondence and a face scale that are
//! each a little off: a lid margin that takes the reference's full travel
//! on a face judged 16 % too large overshoots its partner by a millimetre
//! and a half. The eye anchors give each eye's lids on the target: pairs of
//! an upper and a lower lid vertex facing each other across the opening.
//! Where a channel would push a pair through each other (close it further
//! than the reference's own lids close under it, and past their meeting),
//! its movements about that eye are scaled down until the pair closes that
//! far: by a factor that follows the lids from corner to corner
//! (interpolated between the pairs) and fades to none a lid's height above
//! and below the eye.

use glam::{DVec2, Vec3};

use crate::align::anchors::AnchorPairs;
use crate::maps::project;
use crate::maps::raster::Raster;
use crate::rig::twins::Twins;
use crate::rig::visibility::is_visible;
use crate::{MapFrame, VertexDeltas};

/// The anchor groups of the eyes.
const EYES: [&str; 2] = ["eye_l", "eye_r"];

/// Least anchors of an eye for its lids to be found.
const MIN_EYE_ANCHORS: usize = 8;

/// Pairs are taken between these fractions of the way from one corner to
/// the other (near the corners the opening closes by itself).
const ALONG: [f64; 2] = [0.2, 0.8];

/// A pair's anchors lie within this share of the eye's width of each other
/// along the corners' line.
const PAIR_ALONG: f64 = 0.15;

/// A lid vertex lies within this share of the eye's width of its anchor.
const VERTEX_REACH: f64 = 0.1;

/// Pairs whose open gap is below this share of the eye's widest are left
/// out (their ratio of travel to gap is noise).
const MIN_GAP_SHARE: f32 = 0.3;

/// How far a pair's lids may close, in shares of their open gap, before
/// they are held: where they meet, or as far as the reference's own lids
/// close under the same channel at their pairs where that is further (a
/// blink may bring two margins a millimetre thick a little past each
/// other; what the reference does, a target may).
pub const MAX_CLOSURE: f64 = 1.0;

/// A hold fades out over this share of the eye's width beyond its corners.
const FADE_ALONG: f64 = 0.25;

/// A hold is whole within this many lid heights (the widest open gap) of
/// the corners' line, and fades out over one more.
const HOLD_HEIGHTS: f64 = 1.5;

/// One upper lid vertex and the lower lid vertex across the opening from it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LidPair {
    /// The upper lid's vertex.
    pub upper: u32,
    /// The lower lid's vertex.
    pub lower: u32,
    /// Their distance along the eye's up direction (model units), open.
    pub gap: f32,
    /// The eye's up direction (model x, y: perpendicular to the corners'
    /// line, toward the brow).
    pub up: DVec2,
}

impl LidPair {
    /// How far `delta` (a displacement per vertex) closes the pair: the
    /// lower lid's movement up against the upper's (model units; the gap
    /// when they just meet).
    fn travel(&self, delta: &dyn Fn(usize) -> Vec3) -> f64 {
        (delta(self.lower as usize) - delta(self.upper as usize))
            .truncate()
            .as_dvec2()
            .dot(self.up)
    }
}

/// One eye's lids, and the vertices about it that a hold scales.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EyeLids {
    /// Its anchor group (`eye_l`, `eye_r`).
    pub group: &'static str,
    /// Its pairs, by their place along the corners' line.
    pub pairs: Vec<LidPair>,
    /// Per pair, its place from one corner (0) to the other (1).
    pub along: Vec<f64>,
    /// The vertices about the eye (ascending): each one's place along the
    /// corners' line and how much of a hold it takes (1 about the lids,
    /// fading to 0).
    pub region: Vec<(u32, f64, f32)>,
}

/// The lids of a target's eyes, found from its eye anchors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Lids {
    /// Every eye found.
    pub eyes: Vec<EyeLids>,
}

impl Lids {
    /// The lid pairs of each eye whose anchors (`pairs.target`, target
    /// pixels; groups `eye_l`, `eye_r`) are there: each anchor's nearest
    /// vertex the frontal view shows (`raster`: the target's frontal raster
    /// in `frame`), an upper and a lower anchor paired where they face each
    /// other along the corners' line. `twins`: the mesh's seam copies
    /// welded ([`Twins::of`]), where it has any.
    pub(crate) fn find(
        pairs: &AnchorPairs,
        frame: &MapFrame,
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        twins: Option<&Twins>,
        raster: &Raster,
        tolerance_px: f64,
    ) -> Lids {
        let mut out = Vec::new();
        let mut points: Option<Vec<Vec3>> = None;
        // Lids are skin: vertices of the mesh's largest connected piece (an
        // eyeball in the opening, its own piece, is not a lid).
        let mut skin: Option<Vec<bool>> = None;
        for group in EYES {
            let prefix = format!("{group}.");
            let anchors: Vec<DVec2> = pairs
                .names
                .iter()
                .zip(&pairs.target)
                .filter(|(n, _)| n.starts_with(&prefix))
                .filter_map(|(_, p)| frame.model_from_pixel_point(p.as_vec2()))
                .map(|p| p.as_dvec2())
                .filter(|p| p.is_finite())
                .collect();
            if anchors.len() < MIN_EYE_ANCHORS {
                continue;
            }
            // The corners: the two anchors farthest apart.
            let mut corners = (anchors[0], anchors[0]);
            for (i, &a) in anchors.iter().enumerate() {
                for &b in &anchors[i + 1..] {
                    if a.distance_squared(b) > corners.0.distance_squared(corners.1) {
                        corners = (a, b);
                    }
                }
            }
            let width = corners.0.distance(corners.1);
            if !width.is_finite() || width <= 0.0 {
                continue;
            }
            let along = (corners.1 - corners.0) / width;
            let up = if along.perp().y >= 0.0 {
                along.perp()
            } else {
                -along.perp()
            };
            let reach = VERTEX_REACH * width;
            // The vertices near the eye, then those the frontal view shows.
            let (lo, hi) = anchors
                .iter()
                .fold((DVec2::INFINITY, DVec2::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(*p), hi.max(*p))
                });
            let near: Vec<usize> = (0..positions.len())
                .filter(|&v| {
                    let q = positions[v].truncate().as_dvec2();
                    q.cmpge(lo - reach).all() && q.cmple(hi + reach).all()
                })
                .collect();
            if near.is_empty() {
                continue;
            }
            let points = points.get_or_insert_with(|| project(frame, positions));
            let skin = skin.get_or_insert_with(|| largest_piece(positions.len(), triangles, twins));
            let shown: Vec<usize> = near
                .into_iter()
                .filter(|&v| skin[v])
                .filter(|&v| is_visible(raster, points, frame, triangles, v, tolerance_px))
                .collect();
            let nearest = |p: DVec2| -> Option<u32> {
                shown
                    .iter()
                    .map(|&v| (v, positions[v].truncate().as_dvec2().distance(p)))
                    .filter(|(_, d)| *d <= reach)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(v, _)| v as u32)
            };
            let place = |p: DVec2| ((p - corners.0).dot(along) / width, (p - corners.0).dot(up));
            let (upper, lower): (Vec<DVec2>, Vec<DVec2>) =
                anchors.iter().partition(|p| place(**p).1 > 0.0);
            let mut eye: Vec<(f64, LidPair)> = Vec::new();
            for &u in &upper {
                let t = place(u).0;
                if !(ALONG[0]..=ALONG[1]).contains(&t) {
                    continue;
                }
                let Some(&l) = lower.iter().min_by(|a, b| {
                    (place(**a).0 - t)
                        .abs()
                        .total_cmp(&(place(**b).0 - t).abs())
                }) else {
                    continue;
                };
                if (place(l).0 - t).abs() > PAIR_ALONG {
                    continue;
                }
                let (Some(vu), Some(vl)) = (nearest(u), nearest(l)) else {
                    continue;
                };
                let gap = (positions[vu as usize] - positions[vl as usize])
                    .truncate()
                    .as_dvec2()
                    .dot(up) as f32;
                if vu != vl && gap > 0.0 {
                    eye.push((
                        t,
                        LidPair {
                            upper: vu,
                            lower: vl,
                            gap,
                            up,
                        },
                    ));
                }
            }
            let widest = eye.iter().map(|p| p.1.gap).fold(0.0f32, f32::max);
            eye.retain(|p| p.1.gap >= MIN_GAP_SHARE * widest);
            if eye.is_empty() {
                continue;
            }
            eye.sort_by(|a, b| a.0.total_cmp(&b.0));
            // The region a hold scales: the eye from corner to corner and a
            // lid's height (the widest gap) above and below its corners'
            // line, fading to nothing a quarter of its width beyond the
            // corners and another height above and below.
            let height = widest as f64;
            let region: Vec<(u32, f64, f32)> = (0..positions.len())
                .filter_map(|v| {
                    let (t, s) = place(positions[v].truncate().as_dvec2());
                    let beyond_corners = (-t).max(t - 1.0).max(0.0) / FADE_ALONG;
                    let beyond_lids = ((s.abs() - HOLD_HEIGHTS * height) / height).max(0.0);
                    let w = 1.0 - beyond_corners.max(beyond_lids);
                    (w > 0.0).then_some((v as u32, t.clamp(0.0, 1.0), w as f32))
                })
                .collect();
            out.push(EyeLids {
                group,
                along: eye.iter().map(|p| p.0).collect(),
                pairs: eye.into_iter().map(|p| p.1).collect(),
                region,
            });
        }
        Lids { eyes: out }
    }

    /// The most any pair of `group`'s eye closes under `deltas`, in shares
    /// of its gap (1: the lids just meet); `None` without that eye.
    pub fn closure(&self, group: &str, deltas: &dyn Fn(usize) -> Vec3) -> Option<f64> {
        let eye = self.eyes.iter().find(|e| e.group == group)?;
        eye.pairs
            .iter()
            .map(|p| p.travel(deltas) / p.gap as f64)
            .reduce(f64::max)
    }

    /// Holds `deltas` where they would push an eye's lids through each
    /// other: the movements about that eye scaled down until each such pair
    /// closes `allowed(group)` of its gap, at least [`MAX_CLOSURE`] (the
    /// reference's own closure there, [`Lids::closure`]; the factor
    /// interpolated along the lids between the
    /// pairs, fading outside them). The smallest factor, or `None` where no
    /// pair passes its partner.
    pub fn hold(&self, deltas: &mut VertexDeltas, allowed: &dyn Fn(&str) -> f64) -> Option<f32> {
        let mut smallest: Option<f32> = None;
        for eye in &self.eyes {
            let allowed = allowed(eye.group).max(MAX_CLOSURE);
            let factors: Vec<f64> = eye
                .pairs
                .iter()
                .map(|p| {
                    let travel = p.travel(&|v| deltas.get(v));
                    let most = allowed * p.gap as f64;
                    if travel > most {
                        most / travel
                    } else {
                        1.0
                    }
                })
                .collect();
            let least = factors.iter().copied().fold(1.0f64, f64::min);
            if !least.is_finite() || least >= 1.0 - 1e-4 {
                continue;
            }
            // Piecewise linear between the pairs, constant beyond.
            let at = |t: f64| -> f64 {
                let k = eye.along.partition_point(|&a| a < t);
                if k == 0 {
                    factors[0]
                } else if k == factors.len() {
                    factors[k - 1]
                } else {
                    let (a, b) = (eye.along[k - 1], eye.along[k]);
                    let u = if b > a { (t - a) / (b - a) } else { 0.0 };
                    factors[k - 1] + (factors[k] - factors[k - 1]) * u
                }
            };
            let scale: Vec<(u32, f32)> = eye
                .region
                .iter()
                .map(|&(v, t, w)| (v, 1.0 - w * (1.0 - at(t) as f32)))
                .collect();
            deltas.scale_vertices(&scale);
            smallest = Some(smallest.map_or(least as f32, |s: f32| s.min(least as f32)));
        }
        smallest
    }
}

/// Which vertices belong to the mesh's largest connected piece (by its
/// vertices, joined by triangles, a seam's copies as one: `twins`, where
/// the mesh has any; glTF exports split UV seams, which would cut the skin
/// into pieces).
fn largest_piece(vertices: usize, triangles: &[[u32; 3]], twins: Option<&Twins>) -> Vec<bool> {
    let Some(twins) = twins else {
        return largest_by_triangles(vertices, triangles);
    };
    twins.expand(&largest_by_triangles(
        twins.positions.len(),
        &twins.triangles,
    ))
}

/// [`largest_piece`] of `vertices` joined by `triangles` alone.
fn largest_by_triangles(vertices: usize, triangles: &[[u32; 3]]) -> Vec<bool> {
    use crate::rig::clusters::find as root;
    let mut parent: Vec<u32> = (0..vertices as u32).collect();
    for t in triangles {
        if t.iter().any(|&v| v as usize >= vertices) {
            continue;
        }
        let a = root(&mut parent, t[0]);
        for &v in &t[1..] {
            let b = root(&mut parent, v);
            if a != b {
                parent[b as usize] = a;
            }
        }
    }
    let roots: Vec<u32> = (0..vertices as u32).map(|v| root(&mut parent, v)).collect();
    let mut size = vec![0u32; vertices];
    for &r in &roots {
        size[r as usize] += 1;
    }
    let biggest = (0..vertices).max_by_key(|&r| size[r]).unwrap_or(0) as u32;
    roots.iter().map(|&r| r == biggest).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maps::raster::rasterize;
    use crate::LengthUnit;

    /// A flat sheet over [-2, 2]² (z = 0), 81² vertices; anchors of one eye
    /// on an ellipse about the origin, 1.6 wide and 0.6 high.
    fn sheet() -> (Vec<Vec3>, Vec<[u32; 3]>, MapFrame, AnchorPairs) {
        let (unit, triangles) = crate::rig::test_sheet::sheet(81, |_, _| 0.0);
        let positions: Vec<Vec3> = unit
            .iter()
            .map(|p| *p * 4.0 - Vec3::new(2.0, 2.0, 0.0))
            .collect();
        let frame =
            MapFrame::fit_to_triangles(&positions, &triangles, 256, 0.05, LengthUnit::Centimetre)
                .expect("frame");
        let names: Vec<String> = (0..16).map(|k| format!("eye_l.{k:02}")).collect();
        let target: Vec<DVec2> = (0..16)
            .map(|k| {
                let a = k as f64 / 16.0 * std::f64::consts::TAU;
                let model = glam::Vec2::new(0.8 * a.cos() as f32, 0.3 * a.sin() as f32);
                frame.pixel_from_model_point(model).as_dvec2()
            })
            .collect();
        let pairs = AnchorPairs {
            names,
            reference: target.clone(),
            target,
        };
        (positions, triangles, frame, pairs)
    }

    #[test]
    fn a_blink_that_pushes_the_lids_through_is_held_where_they_meet() {
        let (positions, triangles, frame, pairs) = sheet();
        let raster = rasterize(&project(&frame, &positions), &triangles, frame.size_px);
        let lids = Lids::find(&pairs, &frame, &positions, &triangles, None, &raster, 8.0);
        assert_eq!(lids.eyes.len(), 1);
        let eye = &lids.eyes[0];
        assert!(eye.pairs.len() >= 3, "{} pairs", eye.pairs.len());
        for p in &eye.pairs {
            let (u, l) = (positions[p.upper as usize], positions[p.lower as usize]);
            assert!(u.y > 0.2 && l.y < -0.2, "{u} over {l}");
            assert!((p.gap - (u.y - l.y)).abs() < 1e-6 && (p.up - DVec2::Y).length() < 1e-9);
        }
        // Every vertex above the corners' line moves down by `depth`, those
        // below stay: a blink of `depth` against gaps of about 0.6.
        let blink = |depth: f32| {
            VertexDeltas::dense(
                positions
                    .iter()
                    .map(|p| {
                        if p.y > 0.0 {
                            Vec3::new(0.0, -depth, 0.0)
                        } else {
                            Vec3::ZERO
                        }
                    })
                    .collect(),
            )
        };
        let travel = |d: &VertexDeltas, p: &LidPair| d[p.lower as usize].y - d[p.upper as usize].y;
        // Twice the widest gap: every pair held where it closes
        // `MAX_CLOSURE` of its gap, the movements far from the eye as they
        // were.
        let widest = eye.pairs.iter().map(|p| p.gap).fold(0.0f32, f32::max);
        let mut held = blink(2.0 * widest);
        let f = lids.hold(&mut held, &|_| 1.0).expect("held");
        assert!((f - 0.5 * MAX_CLOSURE as f32).abs() < 1e-5, "{f}");
        for p in &eye.pairs {
            let most = MAX_CLOSURE as f32 * p.gap;
            assert!((travel(&held, p) - most).abs() < 1e-5, "{p:?}");
        }
        for (v, q) in positions.iter().enumerate() {
            if q.y > 0.0 && (q.x.abs() > 1.3 || q.y > 1.6) {
                assert_eq!(held[v], Vec3::new(0.0, -2.0 * widest, 0.0), "{q}");
            }
        }
        // Where the reference's own lids close to 1.2 of their gap, so may
        // these; and never less far than they meet.
        let mut held = blink(2.0 * widest);
        let f = lids.hold(&mut held, &|_| 1.2).expect("held");
        assert!((f - 0.6).abs() < 1e-5, "{f}");
        assert_eq!(
            lids.closure("eye_l", &|v| held[v])
                .map(|c| (c * 1e4).round()),
            Some(1.2e4)
        );
        let mut held = blink(2.0 * widest);
        let f = lids.hold(&mut held, &|_| 0.5).expect("held");
        assert!((f - 0.5).abs() < 1e-5, "{f}");
        assert_eq!(lids.closure("eye_r", &|v| held[v]), None);
        // Short of the narrowest pair's gap: left as it is; and lids moving
        // apart.
        let narrowest = eye.pairs.iter().map(|p| p.gap).fold(f32::MAX, f32::min);
        for depth in [0.95 * narrowest, -1.0] {
            let mut d = blink(depth);
            assert_eq!(lids.hold(&mut d, &|_| 1.0), None);
            assert_eq!(d, blink(depth));
        }
        // An eyeball in the opening (a piece of its own, nearer the anchors
        // than the lids' vertices) is no lid.
        let mut with_eyeball = positions.clone();
        let mut eyeball_triangles = triangles.clone();
        let first = with_eyeball.len() as u32;
        for k in 0..12 {
            let a = k as f32 / 12.0 * std::f32::consts::TAU;
            with_eyeball.push(Vec3::new(0.78 * a.cos(), 0.29 * a.sin(), 0.01));
        }
        with_eyeball.push(Vec3::new(0.0, 0.0, 0.01));
        for k in 0..12 {
            eyeball_triangles.push([first + 12, first + k, first + (k + 1) % 12]);
        }
        let raster2 = rasterize(
            &project(&frame, &with_eyeball),
            &eyeball_triangles,
            frame.size_px,
        );
        let seen = Lids::find(
            &pairs,
            &frame,
            &with_eyeball,
            &eyeball_triangles,
            None,
            &raster2,
            8.0,
        );
        assert_eq!(seen.eyes[0].pairs, lids.eyes[0].pairs);
        // The sheet cut along a seam (its upper half's triangles on copies
        // of the vertices there, as glTF exports split UV seams): the lids
        // are still one piece with the rest of the skin.
        let mut seamed = positions.clone();
        let copies: Vec<u32> = (0..positions.len() as u32)
            .map(|v| {
                if positions[v as usize].y.abs() < 1e-6 {
                    seamed.push(positions[v as usize]);
                    (seamed.len() - 1) as u32
                } else {
                    v
                }
            })
            .collect();
        let seamed_triangles: Vec<[u32; 3]> = triangles
            .iter()
            .map(|t| {
                let upper = t.iter().any(|&v| positions[v as usize].y > 1e-6);
                if upper {
                    t.map(|v| copies[v as usize])
                } else {
                    *t
                }
            })
            .collect();
        let twins = Twins::of(&seamed, &seamed_triangles);
        assert!(!largest_piece(seamed.len(), &seamed_triangles, None)
            .iter()
            .all(|&p| p));
        let piece = largest_piece(seamed.len(), &seamed_triangles, twins.as_ref());
        assert!(piece.iter().all(|&p| p), "one piece across the seam");
        // No eye anchors: no lids, nothing held.
        let none = Lids::find(
            &pairs.without_group("eye_l"),
            &frame,
            &positions,
            &triangles,
            None,
            &raster,
            8.0,
        );
        assert!(none.eyes.is_empty());
        assert_eq!(none.hold(&mut blink(10.0), &|_| 1.0), None);
    }
}
