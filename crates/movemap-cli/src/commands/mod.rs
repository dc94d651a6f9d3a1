//! One module per subcommand.

pub mod align;
pub mod anchors;
pub mod animate;
pub mod build_maps;
pub mod convert;
pub mod demo;
pub mod detect;
pub mod gui;
pub mod info;
pub mod pack_reference;
pub mod pose;
pub mod render;
pub mod rig;
pub mod rig_asset;

use std::io::Write as _;

/// Writes `text` to standard output; a closed pipe (`movemap info … | head`)
/// is not an error.
pub fn print_stdout(text: &str) -> anyhow::Result<()> {
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

/// The frame sidecar of an image: `front.png` → `front.png.json`.
pub fn sidecar_path(image: &std::path::Path) -> std::path::PathBuf {
    let mut name = image.as_os_str().to_owned();
    name.push(".json");
    std::path::PathBuf::from(name)
}

/// Saves an RGB image (format by extension), atomically.
pub fn save_rgb(
    path: &std::path::Path,
    image: &movemap_core::render::RgbImage,
) -> anyhow::Result<()> {
    let [w, h] = image.size_px;
    let buffer = image::RgbImage::from_raw(w, h, image.pixels.iter().flatten().copied().collect())
        .ok_or_else(|| anyhow::anyhow!("image buffer of the wrong size"))?;
    let format = image::ImageFormat::from_path(path).map_err(|_| {
        anyhow::anyhow!(
            "{}: unknown image format (use .png or .bmp)",
            path.display()
        )
    })?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    buffer.write_to(&mut bytes, format)?;
    movemap_io::write_bytes_atomic(path, bytes.get_ref())?;
    Ok(())
}

/// Loads an image as RGB.
pub fn load_rgb(path: &std::path::Path) -> anyhow::Result<movemap_core::render::RgbImage> {
    use anyhow::Context as _;
    let image = image::open(path)
        .with_context(|| format!("cannot read image {}", path.display()))?
        .to_rgb8();
    Ok(movemap_core::render::RgbImage {
        size_px: [image.width(), image.height()],
        pixels: image.pixels().map(|p| p.0).collect(),
    })
}
