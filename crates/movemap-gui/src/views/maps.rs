//! The maps view (paper §2): the channel list, the magnitude of the selected
//! channel's movement map over the reference's frontal image, and the vector
//! under the cursor.

use egui::{Color32, Sense};
use movemap_core::render::RgbImage;
use movemap_core::MovementMaps;

use super::{choice, colour_image_of, fit, show_image, ImageSlot};
use crate::session::Session;

/// How magnitudes are coloured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ColourMap {
    /// Grey levels, as in the paper (black: still, white: the channel's longest movement).
    #[default]
    Grey,
    /// A perceptual blue–green–yellow–red ramp.
    Turbo,
}

/// State of the maps view.
pub struct MapsView {
    /// The channel shown.
    pub channel: usize,
    /// Filter of the channel list.
    pub search: String,
    /// Colour map.
    pub colours: ColourMap,
    /// Opacity of the magnitude over the frontal image, 0–1.
    pub opacity: f32,
    shown: Option<(usize, ColourMap, u32)>,
    slot: ImageSlot,
}

impl Default for MapsView {
    fn default() -> Self {
        MapsView {
            channel: 0,
            search: String::new(),
            colours: ColourMap::Grey,
            opacity: 0.85,
            shown: None,
            slot: ImageSlot::default(),
        }
    }
}

/// Colour of a magnitude `t` in 0–1.
pub fn colour_of(t: f32, map: ColourMap) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    match map {
        ColourMap::Grey => [(t * 255.0).round() as u8; 3],
        ColourMap::Turbo => {
            // Piecewise-linear through the Turbo colour map's key colours.
            const KEYS: [[f32; 3]; 6] = [
                [48.0, 18.0, 59.0],
                [40.0, 144.0, 254.0],
                [26.0, 228.0, 182.0],
                [164.0, 252.0, 60.0],
                [251.0, 185.0, 56.0],
                [122.0, 4.0, 3.0],
            ];
            let x = t * (KEYS.len() - 1) as f32;
            let k = (x.floor() as usize).min(KEYS.len() - 2);
            let f = x - k as f32;
            std::array::from_fn(|c| (KEYS[k][c] * (1.0 - f) + KEYS[k + 1][c] * f).round() as u8)
        }
    }
}

/// The magnitude image of `channel` over `base` (the frontal image in the
/// maps' frame): covered pixels show |d| / max |d| in `colours` at `opacity`.
pub fn magnitude_image(
    maps: &MovementMaps,
    channel: usize,
    base: &RgbImage,
    colours: ColourMap,
    opacity: f32,
) -> RgbImage {
    let max = maps.max_length(channel).max(f32::MIN_POSITIVE);
    let d = &maps.channels[channel].displacement;
    let pixels = base
        .pixels
        .iter()
        .enumerate()
        .map(|(k, b)| {
            if !maps.covered[k] {
                return b.map(|c| (c as f32 * 0.45) as u8);
            }
            let m = colour_of(d.at(k).length() / max, colours);
            std::array::from_fn(|c| {
                (b[c] as f32 * (1.0 - opacity) + m[c] as f32 * opacity).round() as u8
            })
        })
        .collect();
    RgbImage {
        size_px: base.size_px,
        pixels,
    }
}

impl MapsView {
    /// Draws the maps view of `session`'s reference.
    pub fn show(&mut self, ui: &mut egui::Ui, session: &Session) {
        show(self, ui, session);
    }
}

fn show(view: &mut MapsView, ui: &mut egui::Ui, session: &Session) {
    let maps = &session.reference.maps;
    egui::Panel::left("channels")
        .default_size(220.0)
        .show(ui, |ui| {
            ui.heading("Channels");
            ui.add(egui::TextEdit::singleline(&mut view.search).hint_text("search"));
            let needle = view.search.to_ascii_lowercase();
            egui::ScrollArea::vertical().show(ui, |ui| {
                for (k, c) in maps.channels.iter().enumerate() {
                    if !needle.is_empty() && !c.name.to_ascii_lowercase().contains(&needle) {
                        continue;
                    }
                    let label = format!(
                        "{}  ({:.2} {})",
                        c.name, session.reference.max_length[k], maps.frame.unit
                    );
                    if ui.selectable_label(view.channel == k, label).clicked() {
                        view.channel = k;
                    }
                }
            });
        });
    egui::CentralPanel::default_margins().show(ui, |ui| {
        let channel = view.channel.min(maps.channels.len().saturating_sub(1));
        let Some(current) = maps.channels.get(channel) else {
            ui.label("The reference has no channels.");
            return;
        };
        ui.horizontal(|ui| {
            ui.heading(&current.name);
            ui.separator();
            choice(
                ui,
                "colours",
                &mut view.colours,
                &[(ColourMap::Grey, "grey"), (ColourMap::Turbo, "turbo")],
            );
            ui.add(egui::Slider::new(&mut view.opacity, 0.0..=1.0).text("opacity"));
        });
        let key = (channel, view.colours, view.opacity.to_bits());
        if view.shown != Some(key) {
            view.slot.invalidate();
            view.shown = Some(key);
        }
        let (colours, opacity) = (view.colours, view.opacity);
        let texture = view.slot.texture_with(ui.ctx(), "magnitude", || {
            let image = magnitude_image(maps, channel, &session.reference.image, colours, opacity);
            colour_image_of(&image)
        });
        let size = fit(
            ui.available_size() - egui::vec2(0.0, 28.0),
            maps.frame.size_px,
        );
        let (response, at) = show_image(ui, &texture, maps.frame.size_px, size, Sense::hover());
        let readout = response.hover_pos().and_then(|q| {
            let p = at.pixel_from_screen(q);
            let [w, h] = maps.frame.size_px;
            if p.x < 0.0 || p.y < 0.0 || p.x >= w as f64 || p.y >= h as f64 {
                return None;
            }
            let (i, j) = (p.x as usize, p.y as usize);
            let k = j * w as usize + i;
            Some(if maps.covered[k] {
                let d = current.displacement.at(k);
                format!(
                    "pixel ({i}, {j}): d = ({:+.3}, {:+.3}, {:+.3}) {u}, |d| = {:.3} {u}",
                    d.x,
                    d.y,
                    d.z,
                    d.length(),
                    u = maps.frame.unit
                )
            } else {
                format!("pixel ({i}, {j}): not covered by the reference")
            })
        });
        ui.label(
            egui::RichText::new(readout.unwrap_or_else(|| {
                format!(
                    "{}×{} px, {:.3} px per {}; the vector under the cursor shows here",
                    maps.frame.size_px[0],
                    maps.frame.size_px[1],
                    maps.frame.px_per_unit(),
                    maps.frame.unit
                )
            }))
            .color(Color32::LIGHT_GRAY),
        );
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_maps_run_from_dark_to_bright_ends() {
        assert_eq!(colour_of(0.0, ColourMap::Grey), [0, 0, 0]);
        assert_eq!(colour_of(1.0, ColourMap::Grey), [255, 255, 255]);
        assert_eq!(colour_of(2.0, ColourMap::Grey), [255, 255, 255]);
        assert_eq!(colour_of(0.0, ColourMap::Turbo), [48, 18, 59]);
        assert_eq!(colour_of(1.0, ColourMap::Turbo), [122, 4, 3]);
    }
}
