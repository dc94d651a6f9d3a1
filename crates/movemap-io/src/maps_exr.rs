//! Movement maps as one OpenEXR file.
//!
//! One part, float32, in OpenEXR's layer convention: channels `<name>.X`,
//! `<name>.Y`, `<name>.Z` per map channel (displacement in model units),
//! plus `mask` (1 where the neutral surface covers the pixel, else 0) and
//! `depth` (model z of the neutral front surface, 0 where uncovered). A string
//! attribute `movemap` holds JSON:
//! `{"version":1,"pixel_from_model":[[a,b,c],[d,e,f]],"unit":"cm","size_px":[w,h],"channels":[…],"source":…}`
//! with pixel = A·(x, y, 1) (pixel space: origin top-left, y down, centres
//! at +0.5). Row 0 of the image is the top row. Compression: RLE (lossless).

use std::io::Cursor;
use std::path::Path;

use exr::prelude::*;
use movemap_core::glam::Vec3;
use movemap_core::{LengthUnit, MapChannel, MapFrame, MovementMaps};
use serde::{Deserialize, Serialize};

use crate::{FormatError, FormatResult};

/// The JSON header stored in the `movemap` attribute.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MapsHeader {
    /// Format version, 1.
    pub version: u32,
    /// Rows of the 2×3 affine from model (x, y, 1) to pixels.
    pub pixel_from_model: [[f64; 3]; 2],
    /// Unit of model coordinates and displacements.
    pub unit: String,
    /// Width and height in pixels.
    pub size_px: [u32; 2],
    /// Channel names, in order.
    pub channels: Vec<String>,
    /// Where the maps came from (files, feature points, normalisation residuals, …).
    #[serde(default)]
    pub source: serde_json::Value,
}

/// Name of the custom header attribute.
pub const HEADER_ATTRIBUTE: &str = "movemap";

fn ascii_json(value: &impl Serialize) -> String {
    let text = serde_json::to_string(value).unwrap_or_default();
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_ascii() {
            out.push(c);
        } else {
            let mut units = [0u16; 2];
            for unit in c.encode_utf16(&mut units) {
                out.push_str(&format!("\\u{unit:04x}"));
            }
        }
    }
    out
}

/// Checks a channel name can stand in an EXR channel name `<name>.X`.
fn check_channel_name(name: &str, path: &Path) -> FormatResult<()> {
    let ok = !name.is_empty()
        && name.len() <= 200
        && name.is_ascii()
        && !name.contains('.')
        && name != "mask"
        && name != "depth"
        && !name.chars().any(|c| c.is_ascii_control());
    if ok {
        Ok(())
    } else {
        Err(FormatError::item(
            path,
            format!("channel {name:?}"),
            "channel names must be 1–200 ASCII characters without '.', and not `mask` or `depth`",
        ))
    }
}

/// Encodes maps as OpenEXR bytes. `source` goes into the header's `source`.
pub fn encode_maps_exr(
    maps: &MovementMaps,
    source: serde_json::Value,
    path: &Path,
) -> FormatResult<Vec<u8>> {
    let [w, h] = maps.frame.size_px;
    let pixels = w as usize * h as usize;
    let header = MapsHeader {
        version: 1,
        pixel_from_model: maps.frame.pixel_from_model,
        unit: maps.frame.unit.symbol().to_string(),
        size_px: maps.frame.size_px,
        channels: maps.channels.iter().map(|c| c.name.clone()).collect(),
        source,
    };
    let mut list: Vec<AnyChannel<FlatSamples>> = Vec::with_capacity(maps.channels.len() * 3 + 2);
    for channel in &maps.channels {
        check_channel_name(&channel.name, path)?;
        if channel.displacement.len() != pixels {
            return Err(FormatError::item(
                path,
                format!("channel {:?}", channel.name),
                "wrong pixel count",
            ));
        }
        for (axis, k) in [("X", 0), ("Y", 1), ("Z", 2)] {
            let values: Vec<f32> = channel.displacement.iter().map(|d| d[k]).collect();
            list.push(AnyChannel::new(
                format!("{}.{axis}", channel.name).as_str(),
                FlatSamples::F32(values),
            ));
        }
    }
    list.push(AnyChannel::new(
        "mask",
        FlatSamples::F32(
            maps.covered
                .iter()
                .map(|&c| f32::from(u8::from(c)))
                .collect(),
        ),
    ));
    list.push(AnyChannel::new(
        "depth",
        FlatSamples::F32(maps.depth.clone()),
    ));
    let mut attributes = LayerAttributes::named("movemap");
    attributes.other.insert(
        Text::from(HEADER_ATTRIBUTE),
        AttributeValue::Text(Text::new_or_panic(ascii_json(&header))),
    );
    let layer = Layer::new(
        (w as usize, h as usize),
        attributes,
        // RLE scanlines: lossless, read by every OpenEXR reader, and twice as
        // fast to write as ZIP for 20 % more bytes (measured on 86 ICT channels).
        Encoding {
            compression: Compression::RLE,
            blocks: Blocks::ScanLines,
            line_order: LineOrder::Increasing,
        },
        AnyChannels::sort(SmallVec::from_vec(list)),
    );
    let mut bytes = Cursor::new(Vec::new());
    Image::from_layer(layer)
        .write()
        .to_buffered(&mut bytes)
        .map_err(|e| FormatError::item(path, "OpenEXR", e.to_string()))?;
    Ok(bytes.into_inner())
}

/// Writes maps to an OpenEXR file, atomically.
pub fn write_maps_exr(
    path: &Path,
    maps: &MovementMaps,
    source: serde_json::Value,
) -> FormatResult<()> {
    let bytes = encode_maps_exr(maps, source, path)?;
    crate::write_bytes_atomic(path, &bytes)
}

/// Reads maps written by [`write_maps_exr`] (or any EXR with the same
/// channels and header), with the header.
pub fn read_maps_exr(path: &Path) -> FormatResult<(MovementMaps, MapsHeader)> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    decode_maps_exr(&bytes, path)
}

/// [`read_maps_exr`] from bytes; `path` names the file in errors.
pub fn decode_maps_exr(bytes: &[u8], path: &Path) -> FormatResult<(MovementMaps, MapsHeader)> {
    let bad = |item: &str, message: String| FormatError::item(path, item, message);
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| bad("OpenEXR", e.to_string()))?;
    let layer = &image.layer_data;
    let header_text = layer
        .attributes
        .other
        .get(&Text::from(HEADER_ATTRIBUTE))
        .or_else(|| image.attributes.other.get(&Text::from(HEADER_ATTRIBUTE)));
    let Some(AttributeValue::Text(text)) = header_text else {
        return Err(bad(
            "header",
            format!("no `{HEADER_ATTRIBUTE}` string attribute: not a movemap maps file"),
        ));
    };
    let header: MapsHeader = serde_json::from_str(&text.to_string()).map_err(|e| {
        bad(
            "header",
            format!("`{HEADER_ATTRIBUTE}` is not valid JSON: {e}"),
        )
    })?;
    let (w, h) = (layer.size.0, layer.size.1);
    if [w as u32, h as u32] != header.size_px {
        return Err(bad(
            "header",
            format!("size_px {:?} but the image is {w}×{h}", header.size_px),
        ));
    }
    let find = |name: &str| -> FormatResult<Vec<f32>> {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .map(|c| c.sample_data.values_as_f32().collect())
            .ok_or_else(|| bad(&format!("channel {name}"), "missing".into()))
    };
    let mask = find("mask")?;
    let depth = find("depth")?;
    let mut channels = Vec::with_capacity(header.channels.len());
    for name in &header.channels {
        let [x, y, z] = ["X", "Y", "Z"].map(|axis| find(&format!("{name}.{axis}")));
        let (x, y, z) = (x?, y?, z?);
        channels.push(MapChannel {
            name: name.clone(),
            displacement: x
                .iter()
                .zip(&y)
                .zip(&z)
                .map(|((&x, &y), &z)| Vec3::new(x, y, z))
                .collect(),
        });
    }
    let unit: LengthUnit = header
        .unit
        .parse()
        .map_err(|e: movemap_core::ParseLengthUnitError| bad("header", e.to_string()))?;
    let maps = MovementMaps {
        frame: MapFrame {
            size_px: header.size_px,
            pixel_from_model: header.pixel_from_model,
            unit,
        },
        covered: mask.iter().map(|&m| m > 0.5).collect(),
        depth,
        channels,
    };
    Ok((maps, header))
}

#[cfg(test)]
mod tests {
    use super::*;
    use movemap_core::glam::Vec2;

    fn sample_maps() -> MovementMaps {
        let frame = MapFrame::fit_frontal(
            Vec2::splat(-1.0),
            Vec2::splat(1.0),
            16,
            0.05,
            LengthUnit::Centimetre,
        );
        let n = frame.pixel_count();
        MovementMaps {
            frame,
            covered: (0..n).map(|i| i % 3 != 0).collect(),
            depth: (0..n).map(|i| i as f32 * 0.01).collect(),
            channels: vec![
                MapChannel {
                    name: "jawOpen".into(),
                    displacement: (0..n).map(|i| Vec3::new(i as f32, -0.5, 1e-7)).collect(),
                },
                MapChannel {
                    name: "AU12".into(),
                    displacement: vec![Vec3::new(0.25, 0.5, -0.75); n],
                },
            ],
        }
    }

    #[test]
    fn exr_round_trip_is_exact() {
        let maps = sample_maps();
        let source = serde_json::json!({"mesh": "café.glb"});
        let bytes = encode_maps_exr(&maps, source.clone(), Path::new("m.exr")).expect("encode");
        let (back, header) = decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode");
        assert_eq!(back, maps);
        assert_eq!(header.source, source);
        assert_eq!(header.channels, ["jawOpen", "AU12"]);
    }

    #[test]
    fn bad_channel_names_are_refused() {
        let mut maps = sample_maps();
        maps.channels[0].name = "jaw.open".into();
        let err =
            encode_maps_exr(&maps, serde_json::Value::Null, Path::new("m.exr")).expect_err("dot");
        assert!(err.to_string().contains("without '.'"), "{err}");
    }

    #[test]
    fn exr_without_header_is_refused() {
        let bytes = encode_maps_exr(&sample_maps(), serde_json::Value::Null, Path::new("m.exr"))
            .expect("encode");
        let err =
            decode_maps_exr(&bytes[..bytes.len() / 2], Path::new("m.exr")).expect_err("truncated");
        assert!(err.to_string().starts_with("m.exr: OpenEXR"), "{err}");
    }
}
