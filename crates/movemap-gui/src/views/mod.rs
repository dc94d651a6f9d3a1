//! The three views, and what they share: images shown as textures, and the
//! mapping between an image's pixels and the screen.
//!
//! Data flows down, actions flow up: each view holds its own state, draws
//! from the [`Session`](crate::session::Session) it is handed (editing it
//! where an edit is the session's own: anchors, weights, settings) and
//! returns [`Action`]s for what belongs to the application (undo history,
//! the unsaved flag, jobs, messages, the path prompt). No view knows the
//! application.

pub mod align;
pub mod maps;
pub mod synthesis;

use egui::{Pos2, Rect, Sense, TextureHandle, TextureOptions, Vec2};
use movemap_core::glam::DVec2;
use movemap_core::render::RgbImage;

use crate::history::AnchorState;
use crate::prompt::PathPurpose;

/// What a view asks the application to do, in the order it happened.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Keep the anchors as they were before an edit, for undo.
    RecordAnchors(AnchorState),
    /// The anchors or the warp settings changed and the session is refitted;
    /// `finished` (not in the middle of a drag) re-rigs the target.
    AnchorsChanged {
        /// The edit is complete.
        finished: bool,
    },
    /// Undo the last anchor edit.
    Undo,
    /// Redo the last undone anchor edit.
    Redo,
    /// The pose (weights) changed by the user's hand: unsaved.
    PoseChanged,
    /// A one-line notice.
    Notice(String),
    /// An error to show.
    Error(String),
    /// Ask for a path.
    AskPath(PathPurpose),
    /// Load this project in place of the current one, as an unsaved
    /// change (a target found turned stands in its head frame: the undo
    /// history starts again).
    Reload(Box<crate::project::Project>),
}

/// A texture that is uploaded again when marked stale.
#[derive(Default)]
pub struct ImageSlot {
    handle: Option<TextureHandle>,
    stale: bool,
    /// How the texture is sampled: bilinearly (egui's default), or by
    /// nearest texel ([`ImageSlot::pixel_exact`]).
    options: TextureOptions,
}

impl ImageSlot {
    /// A slot for an image drawn at its own size in pixels (the 3D
    /// viewport): sampled by nearest texel, which shows the same pixels as
    /// bilinear sampling there and is cheaper for a software GL driver to
    /// draw every frame.
    pub fn pixel_exact() -> ImageSlot {
        ImageSlot {
            options: TextureOptions::NEAREST,
            ..ImageSlot::default()
        }
    }

    /// Marks the texture for upload on next use.
    pub fn invalidate(&mut self) {
        self.stale = true;
    }

    /// The texture of `image`, uploaded if new or stale.
    pub fn texture(&mut self, ctx: &egui::Context, name: &str, image: &RgbImage) -> TextureHandle {
        self.texture_with(ctx, name, || colour_image_of(image))
    }

    /// The texture made by `make`, called only when new or stale. A stale
    /// texture of the same size is written in place (a sub-image upload),
    /// not made anew.
    pub fn texture_with(
        &mut self,
        ctx: &egui::Context,
        name: &str,
        make: impl FnOnce() -> egui::ColorImage,
    ) -> TextureHandle {
        let options = self.options;
        match &mut self.handle {
            Some(handle) if !self.stale => handle.clone(),
            Some(handle) => {
                let image = make();
                if handle.size() == image.size {
                    handle.set_partial([0, 0], image, options);
                } else {
                    handle.set(image, options);
                }
                self.stale = false;
                handle.clone()
            }
            None => {
                let handle = ctx.load_texture(name, make(), options);
                self.handle = Some(handle.clone());
                self.stale = false;
                handle
            }
        }
    }
}

/// An RGB image as egui's texture image.
pub fn colour_image_of(image: &RgbImage) -> egui::ColorImage {
    egui::ColorImage::from_rgb(
        image.size_px.map(|s| s as usize),
        image.pixels.as_flattened(),
    )
}

/// Where an image of `size_px` pixels is on screen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelRect {
    /// Screen rectangle.
    pub rect: Rect,
    /// Image size.
    pub size_px: [u32; 2],
}

impl PixelRect {
    /// Screen points per image pixel.
    pub fn scale(&self) -> f32 {
        self.rect.width() / self.size_px[0].max(1) as f32
    }

    /// Screen position of image pixel coordinates `p` (origin top-left).
    pub fn screen_from_pixel(&self, p: DVec2) -> Pos2 {
        self.rect.min + Vec2::new(p.x as f32, p.y as f32) * self.scale()
    }

    /// Image pixel coordinates of a screen position.
    pub fn pixel_from_screen(&self, q: Pos2) -> DVec2 {
        let v = (q - self.rect.min) / self.scale();
        DVec2::new(v.x as f64, v.y as f64)
    }
}

/// A combo box labelled `label` choosing `value` among `choices` (value,
/// text shown), each text written once.
pub fn choice<T: Copy + PartialEq>(
    ui: &mut egui::Ui,
    label: &str,
    value: &mut T,
    choices: &[(T, &str)],
) -> egui::Response {
    let selected = choices
        .iter()
        .find(|(v, _)| v == value)
        .map_or("", |(_, text)| text);
    egui::ComboBox::from_label(label)
        .selected_text(selected)
        .show_ui(ui, |ui| {
            for (v, text) in choices {
                ui.selectable_value(value, *v, *text);
            }
        })
        .response
}

/// The largest size of an image of `size_px` that fits `available`.
pub fn fit(available: Vec2, size_px: [u32; 2]) -> Vec2 {
    let (w, h) = (size_px[0].max(1) as f32, size_px[1].max(1) as f32);
    let s = (available.x / w).min(available.y / h).max(0.05);
    Vec2::new(w * s, h * s)
}

/// Shows `texture` at `size` and returns its response and pixel mapping.
pub fn show_image(
    ui: &mut egui::Ui,
    texture: &TextureHandle,
    size_px: [u32; 2],
    size: Vec2,
    sense: Sense,
) -> (egui::Response, PixelRect) {
    let (rect, response) = ui.allocate_exact_size(size, sense);
    ui.painter().image(
        texture.id(),
        rect,
        Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)),
        egui::Color32::WHITE,
    );
    (response, PixelRect { rect, size_px })
}

/// Whether `name` belongs to the upper face (brows, lids, cheeks raised:
/// FACS AU1–AU7 and AU41–AU46, and the shapes that make them).
pub fn is_upper_face(name: &str) -> bool {
    if let Some(number) = name.strip_prefix("AU").and_then(|n| n.parse::<u32>().ok()) {
        return number <= 7 || (41..=46).contains(&number);
    }
    let lower = name.to_ascii_lowercase();
    ["brow", "eye", "pupil", "cheeksquint", "cheekraiser"]
        .iter()
        .any(|p| lower.starts_with(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixels_and_screen_map_both_ways() {
        let r = PixelRect {
            rect: Rect::from_min_size(Pos2::new(10.0, 20.0), Vec2::new(256.0, 256.0)),
            size_px: [512, 512],
        };
        let p = DVec2::new(100.0, 300.0);
        let back = r.pixel_from_screen(r.screen_from_pixel(p));
        assert!((back - p).length() < 1e-3);
        assert_eq!(r.screen_from_pixel(DVec2::ZERO), Pos2::new(10.0, 20.0));
        assert_eq!(
            fit(Vec2::new(300.0, 100.0), [512, 256]),
            Vec2::new(200.0, 100.0)
        );
    }

    #[test]
    fn a_stale_texture_of_the_same_size_is_written_in_place() {
        let ctx = egui::Context::default();
        // The uploads asked for since the last call, of texture `id`.
        let deltas = |id: egui::TextureId| -> Vec<egui::epaint::ImageDelta> {
            let mut delta = ctx.tex_manager().write().take_delta();
            let ours = delta.set.remove(&id).map(|d| d.into_vec());
            delta.clear(); // the font atlas's, not looked at here
            ours.unwrap_or_default()
        };
        let image = |w: usize, shade: u8| {
            egui::ColorImage::new([w, 4], vec![egui::Color32::from_gray(shade); w * 4])
        };
        let mut slot = ImageSlot::pixel_exact();
        let id = slot.texture_with(&ctx, "viewport", || image(8, 10)).id();
        let made = deltas(id);
        assert_eq!(made.len(), 1);
        assert_eq!(made[0].pos, None);
        assert_eq!(made[0].options, TextureOptions::NEAREST);
        // Not stale: nothing uploaded, `make` not called.
        let _ = slot.texture_with(&ctx, "viewport", || unreachable!("not stale"));
        assert!(deltas(id).is_empty());
        // Stale, same size: a sub-image of the whole texture, same id.
        slot.invalidate();
        let again = slot.texture_with(&ctx, "viewport", || image(8, 200));
        let written = deltas(id);
        assert_eq!(again.id(), id);
        assert_eq!(written.len(), 1);
        assert_eq!(written[0].pos, Some([0, 0]));
        assert_eq!(written[0].image.size(), [8, 4]);
        // Stale, another size: the texture is made anew.
        slot.invalidate();
        let _ = slot.texture_with(&ctx, "viewport", || image(16, 200));
        let resized = deltas(id);
        assert_eq!(resized.len(), 1);
        assert_eq!(resized[0].pos, None);
        assert_eq!(resized[0].image.size(), [16, 4]);
        // Images drawn scaled keep bilinear sampling.
        let mut scaled = ImageSlot::default();
        let map = scaled.texture_with(&ctx, "map", || image(8, 10)).id();
        assert_eq!(deltas(map)[0].options, TextureOptions::LINEAR);
    }

    #[test]
    fn channels_split_into_upper_and_lower_face() {
        for upper in [
            "AU1",
            "AU2",
            "AU4",
            "AU6",
            "AU45",
            "browDown_L",
            "eyeBlink_R",
            "cheekSquint_L",
        ] {
            assert!(is_upper_face(upper), "{upper}");
        }
        for lower in [
            "AU9",
            "AU12",
            "AU26",
            "jawOpen",
            "mouthSmile_L",
            "noseSneer_L",
            "cheekPuff_L",
        ] {
            assert!(!is_upper_face(lower), "{lower}");
        }
    }
}
