//! A CPU renderer of frontal images (orthographic, looking along −z): smooth
//! Lambert shading, or a texture where the mesh has UVs.

use glam::{Vec2, Vec3};

use crate::maps::project;
use crate::maps::raster::{rasterize, NO_TRIANGLE};
use crate::{vertex_normals, MapFrame, Mesh};

/// An 8-bit RGB image, row-major from the top-left.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    /// Width and height in pixels.
    pub size_px: [u32; 2],
    /// One RGB triple per pixel.
    pub pixels: Vec<[u8; 3]>,
}

/// A texture for [`render_frontal`]: texture coordinates (u right, v up) map
/// (0, 0) to the image's bottom-left corner and (1, 1) to its top-right.
#[derive(Clone, Copy, Debug)]
pub struct Texture<'a> {
    /// Width and height in pixels.
    pub size_px: [u32; 2],
    /// Row-major RGB pixels from the top-left.
    pub pixels: &'a [[u8; 3]],
    /// Whether the surface's shading darkens the texture (false: the
    /// texture as it is, e.g. a photo on a flat mesh).
    pub shaded: bool,
}

impl Texture<'_> {
    fn sample(&self, uv: Vec2) -> Vec3 {
        let [w, h] = self.size_px;
        let x = (uv.x.rem_euclid(1.0) * w as f32 - 0.5).clamp(0.0, w as f32 - 1.0);
        let y = ((1.0 - uv.y.rem_euclid(1.0)) * h as f32 - 0.5).clamp(0.0, h as f32 - 1.0);
        let (i, j) = (x.floor() as u32, y.floor() as u32);
        let (fx, fy) = (x - i as f32, y - j as f32);
        let at = |a: u32, b: u32| {
            let p = self.pixels[(b.min(h - 1) * w + a.min(w - 1)) as usize];
            Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32)
        };
        let top = at(i, j) * (1.0 - fx) + at(i + 1, j) * fx;
        let bottom = at(i, j + 1) * (1.0 - fx) + at(i + 1, j + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

/// Light direction (toward the light): from the viewer's upper left, in front.
const LIGHT: Vec3 = Vec3::new(-0.35, 0.45, 1.0);

/// Renders `corner_triangles` (triangles of corner indices, from
/// `mesh.triangulate()`, possibly a subset) of `mesh` at `positions` (its own
/// when `None`) in `frame`: smooth-shaded light gray, or `texture` where the
/// mesh has UVs, on black.
pub fn render_frontal(
    mesh: &Mesh,
    positions: Option<&[Vec3]>,
    frame: &MapFrame,
    corner_triangles: &[[u32; 3]],
    texture: Option<Texture>,
) -> RgbImage {
    let positions = positions.unwrap_or(mesh.positions());
    let corners = mesh.corner_positions();
    let triangles: Vec<[u32; 3]> = corner_triangles
        .iter()
        .map(|t| t.map(|c| corners[c as usize]))
        .collect();
    let raster = rasterize(&project(frame, positions), &triangles, frame.size_px);
    let normals = vertex_normals(positions, &triangles);
    let light = LIGHT.normalize();
    let uvs = mesh.uvs().filter(|_| texture.is_some());
    let pixels = raster
        .triangle
        .iter()
        .zip(&raster.weights)
        .map(|(&t, w)| {
            if t == NO_TRIANGLE {
                return [0, 0, 0];
            }
            let tri = triangles[t as usize];
            let n = (normals[tri[0] as usize] * w[0]
                + normals[tri[1] as usize] * w[1]
                + normals[tri[2] as usize] * w[2])
                .normalize_or_zero();
            let shade = 0.18 + 0.82 * n.dot(light).abs();
            let base = match (uvs, texture) {
                (Some(uvs), Some(texture)) => {
                    let c = corner_triangles[t as usize];
                    let uv = uvs.values[uvs.indices[c[0] as usize] as usize] * w[0]
                        + uvs.values[uvs.indices[c[1] as usize] as usize] * w[1]
                        + uvs.values[uvs.indices[c[2] as usize] as usize] * w[2];
                    if texture.shaded {
                        texture.sample(uv) * (0.55 + 0.45 * shade)
                    } else {
                        texture.sample(uv)
                    }
                }
                _ => Vec3::splat(215.0 * shade),
            };
            base.to_array().map(|c| c.round().clamp(0.0, 255.0) as u8)
        })
        .collect();
    RgbImage {
        size_px: frame.size_px,
        pixels,
    }
}
