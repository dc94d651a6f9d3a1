//! Anchor files:
//! `{"format":"movemap-anchors","version":1,"space":"model","unit":"cm","points":{"eye_l.00":[x,y],…}}`
//! with `space` `model` (x, y in the mesh's units, frontal view) or `image`
//! (pixels, with `"size_px":[w,h]`).

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use movemap_core::align::anchors::{AnchorSet, AnchorSpace};
use movemap_core::glam::{DMat3, DVec2, DVec3, Vec3};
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

/// The frame model-space anchors were placed in when the head was turned
/// (`"head_from_model"` in the file): `head = rotation · (model − centre) +
/// centre`, where the head faces +z with y up. Files without it are in the
/// model's own frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, Deserialize)]
pub struct HeadFromModel {
    /// Rows of a proper rotation.
    pub rotation: [[f64; 3]; 3],
    /// The point turned about, model units.
    pub centre: [f64; 3],
}

impl HeadFromModel {
    /// The record of `head = rotation · (model − centre) + centre`.
    pub fn new(rotation: DMat3, centre: DVec3) -> HeadFromModel {
        HeadFromModel {
            rotation: rotation.transpose().to_cols_array_2d(),
            centre: centre.to_array(),
        }
    }

    /// The rotation as a matrix.
    pub fn rotation(&self) -> DMat3 {
        DMat3::from_cols_array_2d(&self.rotation).transpose()
    }

    /// The point turned about.
    pub fn centre(&self) -> DVec3 {
        DVec3::from_array(self.centre)
    }

    /// A model point in the head's frame.
    pub fn head_from_model_point(&self, p: Vec3) -> Vec3 {
        let c = self.centre();
        (self.rotation() * (p.as_dvec3() - c) + c).as_vec3()
    }

    /// A point of the head's frame in the model's.
    pub fn model_from_head_point(&self, p: Vec3) -> Vec3 {
        let c = self.centre();
        (self.rotation().transpose() * (p.as_dvec3() - c) + c).as_vec3()
    }

    /// A movement in the head's frame, in the model's.
    pub fn model_from_head_vector(&self, v: Vec3) -> Vec3 {
        (self.rotation().transpose() * v.as_dvec3()).as_vec3()
    }

    /// The same turn for the model in other units (its centre × `scale`).
    pub fn scaled(&self, scale: f64) -> HeadFromModel {
        HeadFromModel {
            centre: self.centre.map(|v| v * scale),
            ..*self
        }
    }
}

#[derive(Deserialize)]
struct HeadField {
    #[serde(default)]
    head_from_model: Option<HeadFromModel>,
}

/// The head frame of an anchor file's bytes, if it records one; errors name
/// the file when it is not a proper rotation with finite numbers.
pub fn parse_head_from_model(bytes: &[u8], path: &Path) -> FormatResult<Option<HeadFromModel>> {
    let field: HeadField = serde_json::from_slice(bytes)
        .map_err(|e| FormatError::line(path, e.line(), e.to_string()))?;
    let Some(head) = field.head_from_model else {
        return Ok(None);
    };
    let r = head.rotation;
    let finite = r
        .iter()
        .flatten()
        .chain(&head.centre)
        .all(|v| v.is_finite());
    // Rows orthonormal and right-handed, to a thousandth.
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let orthonormal = (0..3)
        .all(|i| (0..3).all(|j| (dot(r[i], r[j]) - if i == j { 1.0 } else { 0.0 }).abs() < 1e-3));
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    if !finite || !orthonormal || det < 0.0 {
        return Err(FormatError::item(
            path,
            "head_from_model",
            "not a rotation (rows orthonormal, determinant +1, finite numbers)",
        ));
    }
    Ok(Some(head))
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

/// Writes an anchor file atomically, with the head frame its model-space
/// anchors were placed in (none: the model's own).
pub fn write_anchors_in_head(
    path: &Path,
    set: &AnchorSet,
    head: Option<&HeadFromModel>,
) -> FormatResult<()> {
    let Some(head) = head else {
        return write_anchors(path, set);
    };
    let mut value: Value = serde_json::from_str(&anchors_to_json(set))
        .map_err(|e| FormatError::item(path, "anchors", e.to_string()))?;
    value["head_from_model"] = json!(head);
    let text = serde_json::to_string_pretty(&value).unwrap_or_default() + "\n";
    crate::write_bytes_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> FormatResult<AnchorSet> {
        parse_anchors(text.as_bytes(), Path::new("a.json"))
    }

    #[test]
    fn a_head_frame_round_trips_and_a_forged_one_is_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("a.json");
        let set = AnchorSet {
            space: AnchorSpace::Model,
            unit: crate::LengthUnit::Centimetre,
            points: [("nose.00".to_string(), glam::DVec2::new(1.0, 2.0))].into(),
        };
        let (c, s) = (0.6f64, 0.8f64);
        let head = HeadFromModel {
            rotation: [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
            centre: [1.0, 2.0, 3.0],
        };
        write_anchors_in_head(&path, &set, Some(&head)).expect("write");
        let bytes = std::fs::read(&path).expect("read");
        assert_eq!(parse_anchors(&bytes, &path).expect("anchors"), set);
        assert_eq!(
            parse_head_from_model(&bytes, &path).expect("head"),
            Some(head)
        );
        let plain = anchors_to_json(&set);
        assert_eq!(
            parse_head_from_model(plain.as_bytes(), &path).expect("none"),
            None
        );
        let text = String::from_utf8(bytes).expect("utf8");
        for forged in [text.replace("0.6", "0.7"), text.replace("-0.8", "0.8")] {
            let e = parse_head_from_model(forged.as_bytes(), &path).expect_err("not a rotation");
            assert!(e.to_string().contains("head_from_model"), "{e}");
        }
    }

    #[test]
    fn a_head_frame_record_holds_the_rotations_rows() {
        // 30° about x: row 1 is (0, cos, −sin).
        let rotation = DMat3::from_rotation_x(30f64.to_radians());
        let head = HeadFromModel::new(rotation, DVec3::new(1.0, 2.0, 3.0));
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        assert_eq!(head.rotation[1], [0.0, c, -s]);
        assert_eq!(head.rotation(), rotation);
        assert_eq!(head.centre(), DVec3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn a_head_frame_turns_points_there_and_back() {
        // 180° about y about (1, 2, 3): a VRM 0.x avatar's turn.
        let head = HeadFromModel {
            rotation: [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]],
            centre: [1.0, 2.0, 3.0],
        };
        let p = Vec3::new(1.5, 2.0, 2.0);
        let there = head.head_from_model_point(p);
        assert!(
            (there - Vec3::new(0.5, 2.0, 4.0)).length() < 1e-6,
            "{there}"
        );
        assert!((head.model_from_head_point(there) - p).length() < 1e-6);
        assert_eq!(
            head.model_from_head_vector(Vec3::new(1.0, 2.0, 3.0)),
            Vec3::new(-1.0, 2.0, -3.0)
        );
        // In metres for anchors in centimetres: the centre scales, the turn not.
        let metres = head.scaled(0.01);
        assert_eq!(metres.rotation, head.rotation);
        assert_eq!(metres.centre, [0.01, 0.02, 0.03]);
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
