//! What an asset's parts look like, for a viewer that draws them (the GUI):
//! each vertex's colour from its material's base colour factor times its
//! base colour texture sampled at the vertex's `TEXCOORD_0` (nearest
//! texel, repeat wrapping). Colours are sRGB bytes. A texture that cannot
//! be shown (KTX2, WebP, another `texCoord`, an image too large or broken)
//! leaves the factor alone: a viewer's approximation, never an error.

use movemap_core::glam::{Vec2, Vec3};

use super::accessors::view_bytes;
use super::asset::GltfAsset;

/// Longest side of a texture decoded for vertex colours.
const MAX_TEXTURE_SIDE_PX: u32 = 8192;

/// A part's colour where its material says nothing (glTF's default
/// material is white; a light skin tone reads better in a viewer).
pub const DEFAULT_COLOUR: [u8; 3] = [222, 196, 178];

fn srgb_from_linear(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// A decoded base colour texture: RGB bytes, row-major from the top.
struct Texture {
    size_px: [u32; 2],
    rgb: Vec<[u8; 3]>,
}

impl Texture {
    /// The texel under glTF's texture coordinate `uv` (v down), repeated.
    fn sample(&self, uv: Vec2) -> Vec3 {
        let [w, h] = self.size_px;
        let x = ((uv.x.rem_euclid(1.0) * w as f32) as u32).min(w - 1);
        let y = ((uv.y.rem_euclid(1.0) * h as f32) as u32).min(h - 1);
        let [r, g, b] = self.rgb[(y * w + x) as usize];
        Vec3::new(r as f32, g as f32, b as f32) / 255.0
    }
}

impl GltfAsset {
    fn texture(&self, texture: usize) -> Option<Texture> {
        let texture = self.gltf.textures().nth(texture)?;
        let image = texture.source();
        let bytes: &[u8] = match image.source() {
            ::gltf::image::Source::View { view, .. } => {
                view_bytes(&view, &self.buffers, &self.path).ok()?
            }
            ::gltf::image::Source::Uri { .. } => &self.images.get(image.index())?.as_ref()?.0,
        };
        let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .ok()?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_TEXTURE_SIDE_PX);
        limits.max_image_height = Some(MAX_TEXTURE_SIDE_PX);
        reader.limits(limits);
        let rgb = reader.decode().ok()?.into_rgb8();
        let size_px = [rgb.width(), rgb.height()];
        if size_px.contains(&0) {
            return None;
        }
        Some(Texture {
            size_px,
            rgb: bytemuck::cast_slice(rgb.as_raw()).to_vec(),
        })
    }

    /// Every part's vertex colours (sRGB), in [`GltfAsset::parts`] order.
    pub fn vertex_colours(&self) -> Vec<Vec<[u8; 3]>> {
        let mut textures: std::collections::BTreeMap<usize, Option<Texture>> = Default::default();
        self.parts
            .iter()
            .map(|part| {
                let n = part.positions.len();
                let Some(material) = part.material.and_then(|m| self.gltf.materials().nth(m))
                else {
                    return vec![DEFAULT_COLOUR; n];
                };
                let pbr = material.pbr_metallic_roughness();
                let [r, g, b, _] = pbr.base_color_factor();
                let factor = Vec3::new(r, g, b);
                let key = pbr
                    .base_color_texture()
                    .filter(|t| t.tex_coord() == 0)
                    .map(|t| t.texture().index());
                if let Some(k) = key {
                    textures.entry(k).or_insert_with(|| self.texture(k));
                }
                let texture = key.and_then(|k| textures.get(&k)?.as_ref());
                let colour = |linear: Vec3| -> [u8; 3] {
                    linear
                        .to_array()
                        .map(|c| (srgb_from_linear(c) * 255.0).round() as u8)
                };
                match (texture, &part.uvs) {
                    (Some(texture), Some(uvs)) => {
                        let factor = factor.to_array().map(srgb_from_linear);
                        uvs.iter()
                            .map(|uv| {
                                // Back to glTF's v, which points down.
                                let texel = texture.sample(Vec2::new(uv.x, 1.0 - uv.y));
                                std::array::from_fn(|k| {
                                    (texel[k] * factor[k] * 255.0).round().clamp(0.0, 255.0) as u8
                                })
                            })
                            .collect()
                    }
                    _ => vec![colour(factor); n],
                }
            })
            .collect()
    }
}
