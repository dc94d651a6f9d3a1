//! Frame sidecars (`front.png.json`) and reading a frame from a maps file.

use std::path::Path;

use movemap_core::{LengthUnit, MapFrame};
use serde_json::{json, Value};

use crate::anchors_json::HeadFromModel;
use crate::{FormatError, FormatResult};

/// Writes the frame of a frontal image beside it, in the form of the maps'
/// header: `{"version":1,"pixel_from_model":[[a,b,c],[d,e,f]],"unit":"cm","size_px":[w,h],"source":…}`.
pub fn write_frame_json(path: &Path, frame: &MapFrame, source: Value) -> FormatResult<()> {
    write_frame_json_in_head(path, frame, None, source)
}

/// [`write_frame_json`] of a frame over a turned head's frame: the file also
/// records `head_from_model` (as anchor files do), so that a render in this
/// frame turns the model first.
pub fn write_frame_json_in_head(
    path: &Path,
    frame: &MapFrame,
    head: Option<&HeadFromModel>,
    source: Value,
) -> FormatResult<()> {
    let mut value = json!({
        "version": 1,
        "pixel_from_model": frame.pixel_from_model,
        "unit": frame.unit.symbol(),
        "size_px": frame.size_px,
        "source": source,
    });
    if let Some(head) = head {
        value["head_from_model"] = json!(head);
    }
    crate::write_json_atomic(path, &value)
}

fn frame_from_value(value: &Value, path: &Path) -> FormatResult<MapFrame> {
    let bad = |what: &str| FormatError::item(path, what, format!("missing or malformed `{what}`"));
    let pixel_from_model: [[f64; 3]; 2] = serde_json::from_value(value["pixel_from_model"].clone())
        .map_err(|_| bad("pixel_from_model"))?;
    let size_px: [u32; 2] =
        serde_json::from_value(value["size_px"].clone()).map_err(|_| bad("size_px"))?;
    let unit: LengthUnit = value["unit"]
        .as_str()
        .ok_or_else(|| bad("unit"))?
        .parse()
        .map_err(|e: movemap_core::ParseLengthUnitError| {
            FormatError::item(path, "unit", e.to_string())
        })?;
    movemap_core::check_size_px(size_px).map_err(|e| FormatError::item(path, "size_px", e))?;
    if pixel_from_model.iter().flatten().any(|v| !v.is_finite()) {
        return Err(FormatError::item(
            path,
            "frame",
            "size_px must be positive and pixel_from_model finite",
        ));
    }
    let frame = MapFrame {
        size_px,
        pixel_from_model,
        unit,
    };
    if frame
        .model_from_pixel_point(movemap_core::glam::Vec2::ZERO)
        .is_none()
    {
        return Err(FormatError::item(path, "pixel_from_model", "is singular"));
    }
    Ok(frame)
}

/// Reads a frame from a sidecar JSON, or from the header of a maps `.exr`.
pub fn read_frame(path: &Path) -> FormatResult<MapFrame> {
    read_frame_in_head(path).map(|(frame, _)| frame)
}

/// [`read_frame`], with the turned head's frame the file records, if any
/// (checked as a rotation).
pub fn read_frame_in_head(path: &Path) -> FormatResult<(MapFrame, Option<HeadFromModel>)> {
    let is_exr = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let value: Value = if is_exr {
        let meta = exr::meta::MetaData::read_from_file(path, false)
            .map_err(|e| FormatError::item(path, "OpenEXR", e.to_string()))?;
        let text = meta
            .headers
            .iter()
            .find_map(|h| {
                match h
                    .own_attributes
                    .other
                    .get(&exr::meta::attribute::Text::from(
                        crate::maps_exr::HEADER_ATTRIBUTE,
                    )) {
                    Some(exr::meta::attribute::AttributeValue::Text(t)) => Some(t.to_string()),
                    _ => None,
                }
            })
            .ok_or_else(|| {
                FormatError::item(
                    path,
                    "header",
                    "no `movemap` attribute: not a movemap maps file",
                )
            })?;
        serde_json::from_str(&text).map_err(|e| FormatError::item(path, "header", e.to_string()))?
    } else {
        let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
        serde_json::from_str(&text).map_err(|e| FormatError::line(path, e.line(), e.to_string()))?
    };
    let head = match value.get("head_from_model") {
        Some(head) => {
            let bytes = serde_json::to_vec(&json!({ "head_from_model": head }))
                .map_err(|e| FormatError::item(path, "head_from_model", e.to_string()))?;
            crate::anchors_json::parse_head_from_model(&bytes, path)?
        }
        None => None,
    };
    Ok((frame_from_value(&value, path)?, head))
}
