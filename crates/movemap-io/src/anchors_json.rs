//! Anchor files:
//! `{"format":"movemap-anchors","version":1,"space":"model","unit":"cm","points":{"eye_l.00":[x,y],…}}`
//! with `space` `model` (x, y in the mesh's units, frontal view) or `image`
//! (pixels, with `"size_px":[w,h]`).

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use movemap_core::align::anchors::{AnchorSet, AnchorSpace};
use movemap_core::glam::DVec2;
use movemap_core::LengthUnit;
use serde::de::{MapAccess, Visitor};
use serde::{Deserialize, Deserializer};
use serde_json::{json, Value};

use crate::{FormatError, FormatResult};

/// The `points` object, in file order, duplicates kept (to report them).
struct OrderedPoints(Vec<(String, Vec<f64>)>);

impl<'de> Deserialize<'de> for OrderedPoints {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct PointsVisitor;
        impl<'de> Visitor<'de> for PointsVisitor {
            type Value = OrderedPoints;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object of name: [x, y]")
            }
            fn visit_map<M: MapAccess<'de>>(self, mut map: M) -> Result<OrderedPoints, M::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = map.next_entry::<String, Vec<f64>>()? {
                    out.push((k, v));
                }
                Ok(OrderedPoints(out))
            }
        }
        deserializer.deserialize_map(PointsVisitor)
    }
}

#[derive(Deserialize)]
struct AnchorFile {
    format: String,
    version: u32,
    space: String,
    #[serde(default)]
    unit: Option<String>,
    #[serde(default)]
    size_px: Option<[u32; 2]>,
    points: OrderedPoints,
}

/// Parses an anchor file's bytes; errors name the line or the anchor.
pub fn parse_anchors(bytes: &[u8], path: &Path) -> FormatResult<AnchorSet> {
    let file: AnchorFile = serde_json::from_slice(bytes)
        .map_err(|e| FormatError::line(path, e.line(), e.to_string()))?;
    if file.format != "movemap-anchors" {
        return Err(FormatError::item(
            path,
            "format",
            format!("{:?}, expected \"movemap-anchors\"", file.format),
        ));
    }
    if file.version != 1 {
        return Err(FormatError::item(
            path,
            "version",
            format!("{} is not supported (1 is)", file.version),
        ));
    }
    let space = match (file.space.as_str(), file.size_px) {
        ("model", _) => AnchorSpace::Model,
        ("image", Some(size_px)) if size_px[0] > 0 && size_px[1] > 0 => {
            AnchorSpace::Image { size_px }
        }
        ("image", _) => {
            return Err(FormatError::item(
                path,
                "size_px",
                "image-space anchors need \"size_px\": [w, h]",
            ))
        }
        (other, _) => {
            return Err(FormatError::item(
                path,
                "space",
                format!("{other:?}; expected \"model\" or \"image\""),
            ))
        }
    };
    let unit: LengthUnit = match file.unit.as_deref() {
        None => LengthUnit::Unknown,
        Some(u) => u.parse().map_err(|e: movemap_core::ParseLengthUnitError| {
            FormatError::item(path, "unit", e.to_string())
        })?,
    };
    let mut points = BTreeMap::new();
    for (name, xy) in file.points.0 {
        let item = format!("points.{name}");
        if name.is_empty() {
            return Err(FormatError::item(
                path,
                item,
                "anchor names must not be empty",
            ));
        }
        let [x, y] = xy[..] else {
            return Err(FormatError::item(
                path,
                item,
                format!("expected [x, y], found {} numbers", xy.len()),
            ));
        };
        // Finite and within ±10⁶ (model units or pixels): a coordinate of
        // 1e300 would become an infinite pixel in any frame.
        if !(x.is_finite() && y.is_finite() && x.abs() <= 1e6 && y.abs() <= 1e6) {
            return Err(FormatError::item(
                path,
                item,
                format!("[{x:e}, {y:e}] is not finite or beyond ±10⁶"),
            ));
        }
        if points.insert(name.clone(), DVec2::new(x, y)).is_some() {
            return Err(FormatError::item(path, item, "is given twice"));
        }
    }
    let set = AnchorSet {
        space,
        unit,
        points,
    };
    set.validate()
        .map_err(|e| FormatError::item(path, "points", e.to_string()))?;
    Ok(set)
}

/// Reads an anchor file.
pub fn read_anchors(path: &Path) -> FormatResult<AnchorSet> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    parse_anchors(&bytes, path)
}

/// The JSON text of an anchor set (points sorted by name).
pub fn anchors_to_json(set: &AnchorSet) -> String {
    let mut value = json!({
        "format": "movemap-anchors",
        "version": 1,
        "space": match set.space { AnchorSpace::Model => "model", AnchorSpace::Image { .. } => "image" },
        "unit": set.unit.symbol(),
        "points": set.points.iter().map(|(n, p)| (n.clone(), json!([p.x, p.y]))).collect::<serde_json::Map<String, Value>>(),
    });
    if let AnchorSpace::Image { size_px } = set.space {
        value["size_px"] = json!(size_px);
    }
    serde_json::to_string_pretty(&value).unwrap_or_default() + "\n"
}

/// Writes an anchor file atomically.
pub fn write_anchors(path: &Path, set: &AnchorSet) -> FormatResult<()> {
    crate::write_bytes_atomic(path, anchors_to_json(set).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> FormatResult<AnchorSet> {
        parse_anchors(text.as_bytes(), Path::new("a.json"))
    }

    #[test]
    fn round_trip_and_errors() {
        let text = r#"{"format":"movemap-anchors","version":1,"space":"image","size_px":[512,512],
            "points":{"eye_l.00":[10.5,20],"nose.01":[256,300],"my_mole":[100,100]}}"#;
        let set = parse(text).expect("valid");
        assert_eq!(set.points.len(), 3);
        assert_eq!(parse(&anchors_to_json(&set)).expect("round trip"), set);
        let cases = [
            (
                text.replace("\"nose.01\"", "\"eye_l.00\""),
                "points.eye_l.00: is given twice",
            ),
            (
                text.replace("[256,300]", "[256,900]"),
                "outside the 512×512 image",
            ),
            (text.replace("[256,300]", "[256]"), "expected [x, y]"),
            (
                text.replace(",\"size_px\":[512,512]", ""),
                "need \"size_px\"",
            ),
            (
                text.replace("movemap-anchors", "anchors"),
                "expected \"movemap-anchors\"",
            ),
            (
                text.replace("\"image\"", "\"world\""),
                "expected \"model\" or \"image\"",
            ),
            ("{\"format\": ".to_string(), "a.json:1:"),
        ];
        for (bad, needle) in cases {
            let err = parse(&bad).expect_err(needle);
            assert!(err.to_string().contains(needle), "{needle}: {err}");
        }
    }
}
