//! Axis-aligned bounding boxes in model space.

use glam::Vec3;

/// An axis-aligned box in model space, `min ≤ max` on every axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// The corner with the smallest coordinates.
    pub min: Vec3,
    /// The corner with the largest coordinates.
    pub max: Vec3,
}

impl Aabb {
    /// The smallest box holding all `points`, or `None` when there are none.
    ///
    /// ```
    /// use glam::Vec3;
    /// use movemap_core::Aabb;
    /// let b = Aabb::from_points(&[Vec3::ZERO, Vec3::new(1.0, -2.0, 3.0)]).unwrap();
    /// assert_eq!(b.min, Vec3::new(0.0, -2.0, 0.0));
    /// assert_eq!(b.size(), Vec3::new(1.0, 2.0, 3.0));
    /// ```
    pub fn from_points(points: &[Vec3]) -> Option<Aabb> {
        let first = *points.first()?;
        let (min, max) = points
            .iter()
            .fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        Some(Aabb { min, max })
    }

    /// Edge lengths along x, y and z.
    pub fn size(&self) -> Vec3 {
        self.max - self.min
    }

    /// The centre of the box.
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }
}
