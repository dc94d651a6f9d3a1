//! Does a warp fold? A backward warp W whose Jacobian determinant changes
//! sign inside the anchors (mirrored or left/right-swapped anchors, shuffled
//! names) sends two target pixels to one reference pixel and the rig tears;
//! one whose determinant is negative everywhere mirrors the face.

use glam::DVec2;

use super::placement::inside_polygon;
use super::rbf::RbfTransform;

/// The convex hull of `points`, counter-clockwise (Andrew's monotone chain);
/// fewer than 3 distinct points give what there is.
pub fn convex_hull(points: &[DVec2]) -> Vec<DVec2> {
    let mut p: Vec<DVec2> = points.iter().copied().filter(|q| q.is_finite()).collect();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<DVec2> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let ordered: Box<dyn Iterator<Item = &DVec2>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in ordered {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Share (0–1) of a grid of `steps`² points over the convex hull of
/// `anchors_px` (the target's anchors) where W's Jacobian determinant is not
/// positive: 0 for a warp that neither folds nor mirrors there.
pub fn folded_share(warp: &RbfTransform, anchors_px: &[DVec2], steps: u32) -> f64 {
    let hull = convex_hull(anchors_px);
    if hull.len() < 3 {
        return 0.0;
    }
    let (lo, hi) = hull.iter().fold(
        (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let (mut inside, mut folded) = (0usize, 0usize);
    for j in 0..steps {
        for i in 0..steps {
            let t = DVec2::new(
                (i as f64 + 0.5) / steps as f64,
                (j as f64 + 0.5) / steps as f64,
            );
            let p = lo + (hi - lo) * t;
            if !inside_polygon(&hull, p) {
                continue;
            }
            inside += 1;
            let det = warp.jacobian(p).determinant();
            if det.is_nan() || det <= 0.0 {
                folded += 1;
            }
        }
    }
    folded as f64 / inside.max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::align::rbf::Kernel;

    fn ring() -> Vec<DVec2> {
        (0..12)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 12.0;
                DVec2::new(100.0 + 60.0 * a.cos(), 100.0 + 80.0 * a.sin())
            })
            .chain([DVec2::new(100.0, 100.0), DVec2::new(80.0, 90.0)])
            .collect()
    }

    #[test]
    fn mirrored_and_shuffled_anchors_fold_a_faithful_warp_does_not() {
        let target = ring();
        let hull = convex_hull(&target);
        assert_eq!(hull.len(), 12, "the ring is the hull");
        let shifted: Vec<DVec2> = target
            .iter()
            .map(|p| *p * 1.1 + DVec2::new(5.0, -3.0))
            .collect();
        let fit =
            |to: &[DVec2]| RbfTransform::fit(&target, to, Kernel::ThinPlate, 0.0).expect("fit");
        assert_eq!(folded_share(&fit(&shifted), &target, 32), 0.0);
        // Left and right swapped: a mirror, negative everywhere.
        let mirrored: Vec<DVec2> = target
            .iter()
            .map(|p| DVec2::new(200.0 - p.x, p.y))
            .collect();
        assert!(folded_share(&fit(&mirrored), &target, 32) > 0.99);
        // Two anchors' names swapped: a fold between them.
        let mut shuffled = shifted.clone();
        shuffled.swap(0, 6);
        assert!(folded_share(&fit(&shuffled), &target, 32) > 0.02);
    }
}
