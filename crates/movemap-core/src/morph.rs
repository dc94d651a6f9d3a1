//! Morph targets from pairs of shapes.

use glam::Vec3;

/// The delta `d` for which `base + d` equals `shape` exactly in `f32`, when one
/// exists near `shape − base`; else the nearest one (`shape − base` rounded).
fn exact_delta(base: f32, shape: f32) -> (f32, bool) {
    let first = shape - base;
    if base + first == shape {
        return (first, true);
    }
    let (mut up, mut down) = (first, first);
    for _ in 0..8 {
        up = up.next_up();
        down = down.next_down();
        if base + up == shape {
            return (up, true);
        }
        if base + down == shape {
            return (down, true);
        }
    }
    (first, false)
}

/// Per-vertex deltas that take `base` to `shape`, chosen so that
/// `base[i] + delta[i] == shape[i]` holds exactly in `f32` arithmetic
/// (which is how glTF viewers and [`crate::Mesh::morph_target_positions`]
/// apply a morph target at weight 1) wherever such a delta exists.
///
/// Returns the deltas and the number of components where no exact delta
/// exists (then the error is below one unit in the last place of the delta).
///
/// ```
/// use glam::Vec3;
/// use movemap_core::exact_deltas;
/// let base = [Vec3::new(10.0, 0.1, -3.0)];
/// let shape = [Vec3::new(10.000001, 0.3, -2.9)];
/// let (deltas, inexact) = exact_deltas(&base, &shape);
/// assert_eq!(inexact, 0);
/// assert_eq!(base[0] + deltas[0], shape[0]);
/// ```
///
/// # Panics
/// If the slices differ in length.
pub fn exact_deltas(base: &[Vec3], shape: &[Vec3]) -> (Vec<Vec3>, usize) {
    assert_eq!(base.len(), shape.len(), "base and shape differ in length");
    let mut inexact = 0;
    let deltas = base
        .iter()
        .zip(shape)
        .map(|(b, s)| {
            let mut d = [0.0f32; 3];
            for k in 0..3 {
                let (value, exact) = exact_delta(b[k], s[k]);
                d[k] = value;
                inexact += usize::from(!exact);
            }
            Vec3::from_array(d)
        })
        .collect();
    (deltas, inexact)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn deltas_reproduce_shapes(b in -50.0f32..50.0, s in -50.0f32..50.0) {
            let (d, inexact) = exact_deltas(&[Vec3::splat(b)], &[Vec3::splat(s)]);
            if inexact == 0 {
                prop_assert_eq!(Vec3::splat(b) + d[0], Vec3::splat(s));
            } else {
                prop_assert!(((b + d[0].x) - s).abs() <= (s - b).abs() * 1e-6);
            }
        }
    }
}
