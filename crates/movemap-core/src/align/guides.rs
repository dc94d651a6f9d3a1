//! The anchor placement rule of the paper (§3.2, Fig. 6).
//!
//! A feature (the face contour, an eye, a brow, the lips) is first marked by
//! four extreme points P1…P4 (for the face: left temple, under the chin,
//! right temple, top of the forehead). The segments l = P1P3 and m = P2P4
//! cross at o; the four angles at o are each split into quarters by three
//! rays, twelve in all. Opposite angles at a crossing are equal, so the twelve
//! rays lie on six lines through o: the *guide lines*. The remaining twelve
//! anchors are where the rays cross the feature's contour.

use glam::DVec2;

/// The guides of one feature.
#[derive(Clone, Debug, PartialEq)]
pub struct Guides {
    /// The extreme points P1…P4 (image or model space, as given).
    pub extremes: [DVec2; 4],
    /// Where l = P1P3 and m = P2P4 cross (or the centre given to
    /// [`Guides::about`]).
    pub crossing: DVec2,
    /// Unit directions of the twelve rays from the crossing, in order: the
    /// three between P1 and P2 (from P1's side), then P2–P3, P3–P4, P4–P1.
    pub rays: [DVec2; 12],
}

impl Guides {
    /// The guides of the extremes `p` = [P1, P2, P3, P4], or `None` when l and
    /// m are parallel, do not cross between their end points, or a point
    /// coincides with the crossing.
    ///
    /// ```
    /// use glam::DVec2;
    /// use movemap_core::align::guides::Guides;
    /// // a diamond: l horizontal, m vertical, crossing at the origin
    /// let g = Guides::new([DVec2::new(-1.0, 0.0), DVec2::new(0.0, 1.0), DVec2::new(1.0, 0.0), DVec2::new(0.0, -1.0)]).unwrap();
    /// assert!(g.crossing.length() < 1e-12);
    /// // the middle ray between P1 and P2 bisects the right angle
    /// assert!((g.rays[1] - DVec2::new(-1.0, 1.0).normalize()).length() < 1e-12);
    /// ```
    pub fn new(p: [DVec2; 4]) -> Option<Guides> {
        let (a, b) = (p[0], p[2] - p[0]); // l: a + t b
        let (c, d) = (p[1], p[3] - p[1]); // m: c + s d
        let denom = b.perp_dot(d);
        if denom.abs() < 1e-12 * b.length() * d.length() {
            return None;
        }
        let t = (c - a).perp_dot(d) / denom;
        let s = (c - a).perp_dot(b) / denom;
        if !(0.0..=1.0).contains(&t) || !(0.0..=1.0).contains(&s) {
            return None;
        }
        Guides::about(p, a + b * t)
    }

    /// The guides of the extremes `p` with the rays drawn from `o` instead of
    /// the crossing of l and m: for a feature whose extremes do not make two
    /// crossing segments (a mouth whose corners droop below the middle of the
    /// lower lip, or rise above the upper lip's, puts l outside m). `None`
    /// unless each extreme follows the one before it counterclockwise or each
    /// clockwise about `o`, less than half a turn apart (`o` sees the four
    /// in order around it), or when a point coincides with `o`.
    pub fn about(p: [DVec2; 4], o: DVec2) -> Option<Guides> {
        let dirs: Vec<DVec2> = p.iter().map(|q| (*q - o).normalize_or_zero()).collect();
        if dirs.contains(&DVec2::ZERO) {
            return None;
        }
        let turns: Vec<f64> = (0..4)
            .map(|k| dirs[k].perp_dot(dirs[(k + 1) % 4]))
            .collect();
        if !(turns.iter().all(|&t| t > 0.0) || turns.iter().all(|&t| t < 0.0)) {
            return None;
        }
        let mut rays = [DVec2::ZERO; 12];
        for k in 0..4 {
            let (from, to) = (dirs[k], dirs[(k + 1) % 4]);
            // the angle from `from` to `to`, taken the short way (< π, as the
            // four angles at a crossing of two segments are)
            let angle = from.perp_dot(to).atan2(from.dot(to));
            for q in 1..=3 {
                rays[3 * k + q - 1] = DVec2::from_angle(angle * q as f64 / 4.0).rotate(from);
            }
        }
        Some(Guides {
            extremes: p,
            crossing: o,
            rays,
        })
    }

    /// The six guide lines through the crossing, as unit directions: ray k
    /// and ray k + 6 are opposite, so each line carries two rays.
    pub fn lines(&self) -> [DVec2; 6] {
        std::array::from_fn(|k| self.rays[k])
    }

    /// The points where each ray leaves a region, found by marching from the
    /// crossing: `inside(p)` says whether p is in the feature (e.g. covered
    /// by the rendered silhouette). Each crossing is the last inside point,
    /// refined by bisection to `tolerance`; `None` for a ray that never
    /// leaves within `max_distance`.
    pub fn contour_crossings(
        &self,
        inside: impl Fn(DVec2) -> bool,
        step: f64,
        max_distance: f64,
        tolerance: f64,
    ) -> [Option<DVec2>; 12] {
        std::array::from_fn(|k| {
            let dir = self.rays[k];
            let mut t = 0.0;
            if !inside(self.crossing) {
                return None;
            }
            while t < max_distance {
                let next = t + step;
                if !inside(self.crossing + dir * next) {
                    let (mut lo, mut hi) = (t, next);
                    while hi - lo > tolerance {
                        let mid = (lo + hi) * 0.5;
                        if inside(self.crossing + dir * mid) {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    return Some(self.crossing + dir * lo);
                }
                t = next;
            }
            None
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mouth_with_drooping_corners_has_guides_about_its_centre() {
        // Right corner, lower lip middle, left corner, upper lip middle: the
        // corners 1 below the lower lip's middle, so l = P1P3 passes under m.
        let p = [
            DVec2::new(5.0, -2.0),
            DVec2::new(0.0, -1.0),
            DVec2::new(-5.0, -2.0),
            DVec2::new(0.0, 2.0),
        ];
        assert!(Guides::new(p).is_none(), "l and m do not cross");
        let g = Guides::about(p, DVec2::new(0.0, 0.0)).expect("guides about the centre");
        // Every ray lies strictly between the two extremes it splits.
        for k in 0..4 {
            let (from, to) = (p[k].normalize(), p[(k + 1) % 4].normalize());
            let span = from.perp_dot(to).atan2(from.dot(to));
            for q in 0..3 {
                let ray = g.rays[3 * k + q];
                let a = from.perp_dot(ray).atan2(from.dot(ray));
                assert!(a * span > 0.0 && a.abs() < span.abs(), "ray {}", 3 * k + q);
            }
        }
        // A centre that does not see the four in order (below the corners'
        // line, the lower lip's middle is on the wrong side) is refused.
        assert!(Guides::about(p, DVec2::new(0.0, -3.0)).is_none());
    }

    #[test]
    fn opposite_rays_make_six_lines() {
        let g = Guides::new([
            DVec2::new(-7.0, 1.0),
            DVec2::new(0.5, -9.0),
            DVec2::new(7.5, 1.5),
            DVec2::new(-0.3, 8.0),
        ])
        .expect("crossing");
        for k in 0..6 {
            assert!(
                (g.rays[k] + g.rays[k + 6]).length() < 1e-9,
                "ray {k} and {} are opposite",
                k + 6
            );
        }
        // each angle is split into equal quarters
        for k in 0..4 {
            let from = (g.extremes[k] - g.crossing).normalize();
            let first = from.angle_to(g.rays[3 * k]);
            let second = g.rays[3 * k].angle_to(g.rays[3 * k + 1]);
            assert!((first - second).abs() < 1e-9);
        }
    }

    #[test]
    fn crossings_of_a_circle_lie_on_it() {
        let g = Guides::new([
            DVec2::new(-5.0, 0.0),
            DVec2::new(0.0, -5.0),
            DVec2::new(5.0, 0.0),
            DVec2::new(0.0, 5.0),
        ])
        .expect("crossing");
        let points = g.contour_crossings(|p| p.length() < 4.0, 0.25, 100.0, 1e-9);
        for p in points {
            let p = p.expect("leaves the circle");
            assert!((p.length() - 4.0).abs() < 1e-6);
        }
        assert!(Guides::new([DVec2::ZERO, DVec2::X, DVec2::X * 2.0, DVec2::X * 3.0]).is_none());
    }
}
