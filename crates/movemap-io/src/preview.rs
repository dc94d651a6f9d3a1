//! Preview images of movement maps: an 8-bit grayscale image of each
//! channel's displacement length (as in the paper's Fig. 4), and a contact
//! sheet of all channels.

use std::path::Path;

use image::{GrayImage, ImageFormat, Luma};
use movemap_core::MovementMaps;
use serde_json::json;

use crate::{FormatError, FormatResult};

/// The grayscale image of channel `channel`: 0 where uncovered or still,
/// 255 at `full_scale` (model units) or more.
pub fn magnitude_image(maps: &MovementMaps, channel: usize, full_scale: f32) -> GrayImage {
    let [w, h] = maps.frame.size_px;
    let scale = if full_scale > 0.0 {
        255.0 / full_scale
    } else {
        0.0
    };
    let Some(channel) = maps.channels.get(channel) else {
        return GrayImage::new(w, h);
    };
    GrayImage::from_fn(w, h, |x, y| {
        let length = channel.displacement.get(x as usize, y as usize).length();
        Luma([(length * scale).round().clamp(0.0, 255.0) as u8])
    })
}

/// A grid of all channels' magnitude images, each scaled to its own maximum
/// and shrunk to `tile_px` (box filter), `columns` per row, in channel order.
pub fn contact_sheet(maps: &MovementMaps, tile_px: u32, columns: u32) -> GrayImage {
    let count = maps.channels.len() as u32;
    let columns = columns.clamp(1, count.max(1));
    let rows = count.div_ceil(columns).max(1);
    let gap = 2;
    let mut sheet = GrayImage::from_pixel(
        columns * (tile_px + gap) + gap,
        rows * (tile_px + gap) + gap,
        Luma([40]),
    );
    for c in 0..count {
        let image = magnitude_image(maps, c as usize, maps.max_length(c as usize));
        let tile = image::imageops::resize(
            &image,
            tile_px,
            tile_px,
            image::imageops::FilterType::Triangle,
        );
        let (x, y) = (
            gap + (c % columns) * (tile_px + gap),
            gap + (c / columns) * (tile_px + gap),
        );
        image::imageops::replace(&mut sheet, &tile, x as i64, y as i64);
    }
    sheet
}

fn save(image: &GrayImage, path: &Path, format: ImageFormat) -> FormatResult<()> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, format)
        .map_err(|e| FormatError::item(path, "image", e.to_string()))?;
    crate::write_bytes_atomic(path, bytes.get_ref())
}

/// Writes, into `dir`, per channel `<name>.png` and `<name>.bmp` (each
/// scaled to the channel's own maximum length), `previews.json` stating each
/// scale, and `contact_sheet.png` with `contact_sheet.json` (tile order).
/// Returns the paths written.
pub fn write_previews(maps: &MovementMaps, dir: &Path) -> FormatResult<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| FormatError::io(dir, e))?;
    let unit = maps.frame.unit.symbol();
    let mut written = Vec::new();
    let mut entries = Vec::new();
    for (c, channel) in maps.channels.iter().enumerate() {
        let max = maps.max_length(c);
        let image = magnitude_image(maps, c, max);
        for (ext, format) in [("png", ImageFormat::Png), ("bmp", ImageFormat::Bmp)] {
            let path = dir.join(format!("{}.{ext}", channel.name));
            save(&image, &path, format)?;
            written.push(path);
        }
        entries.push(json!({
            "channel": channel.name,
            "png": format!("{}.png", channel.name),
            "bmp": format!("{}.bmp", channel.name),
            "max_length": max,
            "unit": unit,
            "gray_255_is": max,
            "gray_per_unit": if max > 0.0 { 255.0 / max } else { 0.0 },
        }));
    }
    let sidecar = dir.join("previews.json");
    crate::write_json_atomic(
        &sidecar,
        &json!({
            "what": "8-bit images of each channel's displacement length; 0 = no movement, 255 = max_length",
            "channels": entries,
        }),
    )?;
    written.push(sidecar);
    let columns = 10;
    let sheet_path = dir.join("contact_sheet.png");
    save(
        &contact_sheet(maps, 128, columns),
        &sheet_path,
        ImageFormat::Png,
    )?;
    written.push(sheet_path);
    let sheet_json = dir.join("contact_sheet.json");
    let names: Vec<&str> = maps.channels.iter().map(|c| c.name.as_str()).collect();
    crate::write_json_atomic(
        &sheet_json,
        &json!({
            "tile_px": 128, "columns": columns, "gap_px": 2,
            "order": "row by row from the top-left; each tile scaled to its channel's own maximum",
            "channels": names,
        }),
    )?;
    written.push(sheet_json);
    Ok(written)
}
