//! ARKit blendshape weights over time, from the files people record.
//!
//! - **Live Link Face CSV** (Epic's iPhone app): `Timecode,BlendShapeCount,`
//!   then the 52 shapes in UpperCamel (`EyeBlinkLeft` … `TongueOut`), then
//!   `HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,…,RightEyeRoll`. The timecode is
//!   `HH:MM:SS:FF` with an optional fractional frame (`00:00:01:07.512`);
//!   frames are timed at the rate given, else the rate the frame numbers
//!   show (the smallest of 24, 25, 30, 48, 50, 60, 120 above every frame
//!   number). Angles are Live Link's −1…1 for −180°…180°.
//! - **CSV** of weights (MediaPipe Face Landmarker blendshapes written out,
//!   or any tool's): one row per frame, one column per shape in any
//!   spelling [`movemap_core::arkit::parse_shape_name`] reads (`_neutral`
//!   dropped), and a time column: `timestamp_ms`/`time_ms` (ms),
//!   `timestamp`/`time`/`time_s`/`t` (s), or `frame` (timed by the rate);
//!   without one, rows are frames at the rate.
//! - **JSON** (MediaPipe's result per frame): an array of records (or
//!   `{"frames": [...]}`), each with a time (`timestamp_ms`, or `timestamp`
//!   / `time` in seconds) and its blendshapes: `{name: score}`, a list of
//!   `{"category_name"|"categoryName", "score"}`, or MediaPipe's list of
//!   faces (`face_blendshapes` / `faceBlendshapes`, each a list of
//!   categories or `{"categories": [...]}`; the first face is read, a frame
//!   with none holds the last).
//!
//! Weights on 0–100 are found (any above 1.5) or declared, and scaled to
//! 0–1. A missing or NaN value holds the last good one of its column (the
//! first good one before it); rows out of time order are sorted, and a row
//! at the time of the one before replaces it. Errors name the file, the
//! line (or record) and the column.

use std::path::Path;

use movemap_core::arkit::{parse_shape_name, ShapeName};
use serde_json::Value;

use crate::au_csv::split_record;
use crate::{FormatError, FormatResult};

/// Which kind of file the weights came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightsFormat {
    /// Live Link Face's CSV.
    LiveLinkCsv,
    /// A CSV of shape columns and a time column.
    Csv,
    /// MediaPipe-style JSON records.
    Json,
}

/// The scale the file's weights are on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightScale {
    /// Found from the values: 0–100 where any is above 1.5.
    Auto,
    /// 0–1.
    Unit,
    /// 0–100.
    Percent,
}

/// Where the frame times came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameTiming {
    /// A time column or field in the file.
    FromFile,
    /// Frame numbers (or rows) at the rate given.
    GivenRate(f64),
    /// Live Link timecodes at the rate their frame numbers show.
    InferredRate(f64),
}

/// Largest number of frames and of columns read.
pub const MAX_FRAMES: usize = 10_000_000;
/// Largest number of columns (or categories per record) read.
pub const MAX_COLUMNS: usize = 4096;

/// ARKit weights over time.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightTrack {
    /// The kind of file.
    pub format: WeightsFormat,
    /// The shape columns, as the file spells them (`_neutral` left out).
    pub names: Vec<String>,
    /// Time of each frame, seconds from the first.
    pub times_s: Vec<f64>,
    /// Per frame, one weight per name, 0–1 (finite).
    pub weights: Vec<Vec<f32>>,
    /// Per frame, the head's yaw, pitch and roll in degrees, where the file
    /// has them (Live Link).
    pub head_deg: Option<Vec<[f32; 3]>>,
    /// Per frame, each eye's yaw and pitch in degrees (left, right), where
    /// the file has them (Live Link).
    pub eyes_deg: Option<Vec<[[f32; 2]; 2]>>,
    /// Whether the weights were on 0–100.
    pub percent: bool,
    /// How frames were timed.
    pub timing: FrameTiming,
    /// Values that were missing or NaN and hold their column's last good one.
    pub held: usize,
    /// Whether rows were out of time order (and sorted).
    pub sorted: bool,
    /// Rows dropped for sharing the time of the next one.
    pub duplicates: usize,
    /// Columns that are neither shapes nor a known time, count or angle.
    pub ignored: Vec<String>,
}

/// Reads `bytes` (from `path`) as `format`, or the format its contents
/// show: JSON where it starts with `[` or `{`, Live Link where the header
/// has `Timecode` and `BlendShapeCount`, else CSV. `fps` times frame
/// numbers (required for none of the formats: CSV rows default to 30,
/// Live Link to its inferred rate).
pub fn read_weights(
    bytes: &[u8],
    path: &Path,
    format: Option<WeightsFormat>,
    fps: Option<f64>,
    scale: WeightScale,
) -> FormatResult<WeightTrack> {
    if let Some(fps) = fps {
        if !(fps.is_finite() && fps > 0.0 && fps <= 10_000.0) {
            return Err(FormatError::item(
                path,
                "fps",
                format!("{fps} is not a frame rate"),
            ));
        }
    }
    let text = std::str::from_utf8(bytes)
        .map_err(|e| FormatError::item(path, "file", format!("not UTF-8 text: {e}")))?;
    let text = text.trim_start_matches('\u{feff}');
    let format = format.unwrap_or_else(|| detect(text));
    let raw = match format {
        WeightsFormat::Json => read_json(text, path, fps)?,
        WeightsFormat::LiveLinkCsv | WeightsFormat::Csv => read_csv(text, path, format, fps)?,
    };
    finish(raw, path, scale)
}

fn detect(text: &str) -> WeightsFormat {
    let start = text.trim_start();
    if start.starts_with('[') || start.starts_with('{') {
        return WeightsFormat::Json;
    }
    let header = start.lines().next().unwrap_or("");
    let fields = split_record(header);
    let has = |n: &str| fields.iter().any(|f| f.eq_ignore_ascii_case(n));
    if has("Timecode") && has("BlendShapeCount") {
        WeightsFormat::LiveLinkCsv
    } else {
        WeightsFormat::Csv
    }
}

/// Rows as read, before holding, sorting and scaling.
struct Raw {
    format: WeightsFormat,
    names: Vec<String>,
    /// Per row: its time, its source line or record (for messages), the weights.
    rows: Vec<(f64, usize, Vec<f32>)>,
    head: Option<Vec<[f32; 3]>>,
    eyes: Option<Vec<[[f32; 2]; 2]>>,
    timing: FrameTiming,
    ignored: Vec<String>,
}

const TIME_COLUMNS: [(&str, f64); 8] = [
    ("timestamp_ms", 1e-3),
    ("time_ms", 1e-3),
    ("timestamp_us", 1e-6),
    ("timestamp", 1.0),
    ("time", 1.0),
    ("time_s", 1.0),
    ("seconds", 1.0),
    ("t", 1.0),
];

const LIVE_LINK_ANGLES: [&str; 9] = [
    "HeadYaw",
    "HeadPitch",
    "HeadRoll",
    "LeftEyeYaw",
    "LeftEyePitch",
    "LeftEyeRoll",
    "RightEyeYaw",
    "RightEyePitch",
    "RightEyeRoll",
];

/// `HH:MM:SS:FF[.fff]` (or `;` before the frames) → (seconds, frame).
fn timecode(field: &str) -> Option<(f64, f64)> {
    let parts: Vec<&str> = field.split([':', ';']).collect();
    let [h, m, s, f] = parts.as_slice() else {
        return None;
    };
    let int = |x: &str| x.trim().parse::<u32>().ok().map(f64::from);
    let (h, m, s) = (int(h)?, int(m)?, int(s)?);
    let f: f64 = f
        .trim()
        .parse()
        .ok()
        .filter(|f: &f64| f.is_finite() && *f >= 0.0)?;
    (m < 60.0 && s < 60.0 && f < 1000.0).then_some((h * 3600.0 + m * 60.0 + s, f))
}

const STANDARD_RATES: [f64; 7] = [24.0, 25.0, 30.0, 48.0, 50.0, 60.0, 120.0];

fn read_csv(text: &str, path: &Path, format: WeightsFormat, fps: Option<f64>) -> FormatResult<Raw> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((header_index, header)) = lines.next() else {
        return Err(FormatError::item(
            path,
            "file",
            "empty; expected a CSV header",
        ));
    };
    let header = split_record(header);
    let header_line = header_index + 1;
    if header.len() > MAX_COLUMNS {
        return Err(FormatError::line(
            path,
            header_line,
            format!("{} columns (at most {MAX_COLUMNS})", header.len()),
        ));
    }
    let live_link = format == WeightsFormat::LiveLinkCsv;
    let find = |name: &str| header.iter().position(|h| h.eq_ignore_ascii_case(name));
    let mut shapes: Vec<(usize, String)> = Vec::new();
    let mut ignored = Vec::new();
    let time_column = if live_link {
        Some((
            find("Timecode").ok_or_else(|| {
                FormatError::line(path, header_line, "Live Link CSV without a Timecode column")
            })?,
            0.0,
        ))
    } else {
        TIME_COLUMNS
            .iter()
            .find_map(|(name, unit)| find(name).map(|c| (c, *unit)))
    };
    let frame_column = if live_link { None } else { find("frame") };
    let angle_columns: Vec<Option<usize>> = LIVE_LINK_ANGLES.iter().map(|n| find(n)).collect();
    for (k, h) in header.iter().enumerate() {
        match parse_shape_name(h) {
            Some(ShapeName::Shape(_)) => {
                if let Some((_, first)) = shapes
                    .iter()
                    .find(|(_, n)| parse_shape_name(n) == parse_shape_name(h))
                {
                    return Err(FormatError::line(
                        path,
                        header_line,
                        format!("columns {first:?} and {h:?} are the same shape"),
                    ));
                }
                shapes.push((k, h.clone()));
            }
            Some(ShapeName::Neutral) => {}
            None => {
                let known = Some(k) == time_column.map(|(c, _)| c)
                    || Some(k) == frame_column
                    || h.eq_ignore_ascii_case("BlendShapeCount")
                    || angle_columns.contains(&Some(k));
                if !known && !h.is_empty() {
                    ignored.push(h.clone());
                }
            }
        }
    }
    if shapes.is_empty() {
        return Err(FormatError::line(
            path,
            header_line,
            "no blendshape columns (ARKit names such as eyeBlinkLeft, EyeBlinkLeft or eyeBlink_L)",
        ));
    }
    let angles = live_link && angle_columns.iter().all(Option::is_some);
    let mut rows: Vec<(f64, usize, Vec<f32>)> = Vec::new();
    let mut frames: Vec<(f64, f64)> = Vec::new();
    let mut head = Vec::new();
    let mut eyes = Vec::new();
    for (index, line) in lines {
        let line_no = index + 1;
        if rows.len() >= MAX_FRAMES {
            return Err(FormatError::line(
                path,
                line_no,
                format!("more than {MAX_FRAMES} frames"),
            ));
        }
        let fields: Vec<String> = split_record(line);
        let field = |c: usize| fields.get(c).map(|f| f.trim()).unwrap_or("");
        let not_a = |c: usize, what: &str| {
            FormatError::line(
                path,
                line_no,
                format!("column {:?}: {:?} is not a {what}", header[c], field(c)),
            )
        };
        // A weight or angle: empty, missing or NaN is a gap (held).
        let value = |c: usize| -> FormatResult<f32> {
            let f = field(c);
            if f.is_empty() || f.eq_ignore_ascii_case("nan") {
                return Ok(f32::NAN);
            }
            let v: Option<f32> = f.parse().ok();
            v.filter(|v| v.is_finite())
                .ok_or_else(|| not_a(c, "number"))
        };
        // Times in f64: milliseconds since an epoch do not fit an f32.
        let time_value = |c: usize, what: &str| -> FormatResult<f64> {
            let v: Option<f64> = field(c).parse().ok();
            v.filter(|v| v.is_finite()).ok_or_else(|| not_a(c, what))
        };
        let time = match (time_column, frame_column) {
            (Some((c, _)), _) if live_link => {
                let (s, f) = timecode(field(c)).ok_or_else(|| {
                    FormatError::line(
                        path,
                        line_no,
                        format!(
                            "Timecode {:?} is not HH:MM:SS:FF (optionally FF.fff)",
                            field(c)
                        ),
                    )
                })?;
                frames.push((s, f));
                f64::NAN // timed below, once the rate is known
            }
            (Some((c, unit)), _) => time_value(c, "time")? * unit,
            (None, Some(c)) => time_value(c, "frame number")? / fps.unwrap_or(30.0),
            (None, None) => rows.len() as f64 / fps.unwrap_or(30.0),
        };
        let weights = shapes
            .iter()
            .map(|(c, _)| value(*c))
            .collect::<FormatResult<Vec<f32>>>()?;
        if angles {
            let a: Vec<f32> = angle_columns
                .iter()
                .flatten()
                .map(|c| value(*c).map(|v| v * 180.0))
                .collect::<FormatResult<_>>()?;
            head.push([a[0], a[1], a[2]]);
            eyes.push([[a[3], a[4]], [a[6], a[7]]]);
        }
        rows.push((time, line_no, weights));
    }
    let timing = if live_link {
        let rate = match fps {
            Some(fps) => FrameTiming::GivenRate(fps),
            None => {
                let top = frames.iter().map(|(_, f)| f.floor()).fold(0.0, f64::max);
                let rate = STANDARD_RATES
                    .iter()
                    .copied()
                    .find(|r| *r > top)
                    .ok_or_else(|| {
                        FormatError::item(
                            path,
                            "Timecode",
                            format!("frame number {top} is beyond 120 fps: give --fps"),
                        )
                    })?;
                FrameTiming::InferredRate(rate)
            }
        };
        let (FrameTiming::GivenRate(r) | FrameTiming::InferredRate(r)) = rate else {
            unreachable!()
        };
        for ((t, _, _), (s, f)) in rows.iter_mut().zip(&frames) {
            *t = s + f / r;
        }
        rate
    } else if time_column.is_some() {
        FrameTiming::FromFile
    } else {
        FrameTiming::GivenRate(fps.unwrap_or(30.0))
    };
    Ok(Raw {
        format,
        names: shapes.into_iter().map(|(_, n)| n).collect(),
        rows,
        head: angles.then_some(head),
        eyes: angles.then_some(eyes),
        timing,
        ignored,
    })
}

/// The blendshapes of one JSON record: name → score pairs (first face).
fn record_shapes(value: &Value) -> Option<Vec<(String, f64)>> {
    let obj = value.as_object()?;
    let shapes = [
        "blendshapes",
        "face_blendshapes",
        "faceBlendshapes",
        "categories",
    ]
    .iter()
    .find_map(|k| obj.get(*k))?;
    fn categories(list: &[Value]) -> Option<Vec<(String, f64)>> {
        list.iter()
            .map(|c| {
                let c = c.as_object()?;
                let name = ["category_name", "categoryName", "name"]
                    .iter()
                    .find_map(|k| c.get(*k)?.as_str())?;
                let score = ["score", "value", "weight"]
                    .iter()
                    .find_map(|k| c.get(*k))
                    .map_or(Some(f64::NAN), |v| {
                        v.as_f64().or(v.is_null().then_some(f64::NAN))
                    })?;
                Some((name.to_string(), score))
            })
            .collect()
    }
    match shapes {
        Value::Object(map) => map
            .iter()
            .map(|(k, v)| Some((k.clone(), v.as_f64().or(v.is_null().then_some(f64::NAN))?)))
            .collect(),
        Value::Array(list) => match list.first() {
            // No face in this frame.
            None => Some(Vec::new()),
            // A list of faces, each a list of categories or {categories: [...]}.
            Some(Value::Array(face)) => categories(face),
            Some(Value::Object(o)) if o.contains_key("categories") => {
                categories(o.get("categories")?.as_array()?)
            }
            Some(_) => categories(list),
        },
        _ => None,
    }
}

fn read_json(text: &str, path: &Path, fps: Option<f64>) -> FormatResult<Raw> {
    let document: Value = serde_json::from_str(text).map_err(|e| FormatError::Line {
        path: path.to_path_buf(),
        line: e.line(),
        message: format!("not JSON: {e}"),
    })?;
    let records = match &document {
        Value::Array(list) => list,
        Value::Object(o) => o.get("frames").and_then(Value::as_array).ok_or_else(|| {
            FormatError::item(
                path,
                "document",
                "expected an array of frames or {\"frames\": [...]}",
            )
        })?,
        _ => {
            return Err(FormatError::item(
                path,
                "document",
                "expected an array of frames or {\"frames\": [...]}",
            ))
        }
    };
    if records.len() > MAX_FRAMES {
        return Err(FormatError::item(
            path,
            "frames",
            format!("{} frames (at most {MAX_FRAMES})", records.len()),
        ));
    }
    let mut names: Vec<String> = Vec::new();
    let mut ignored: Vec<String> = Vec::new();
    let mut rows = Vec::with_capacity(records.len());
    let mut from_file = true;
    for (k, record) in records.iter().enumerate() {
        let item = format!("frames[{k}]");
        let shapes = record_shapes(record).ok_or_else(|| {
            FormatError::item(
                path,
                &item,
                "no blendshapes (expected \"blendshapes\" or \"face_blendshapes\": names with scores)",
            )
        })?;
        if shapes.len() > MAX_COLUMNS {
            return Err(FormatError::item(
                path,
                &item,
                format!("{} categories (at most {MAX_COLUMNS})", shapes.len()),
            ));
        }
        let obj = record.as_object();
        let time = TIME_COLUMNS
            .iter()
            .find_map(|(name, unit)| Some(obj?.get(*name)?.as_f64()? * unit));
        let time = match time {
            Some(t) if t.is_finite() => t,
            Some(_) => return Err(FormatError::item(path, &item, "time is not a number")),
            None => {
                from_file = false;
                k as f64 / fps.unwrap_or(30.0)
            }
        };
        let mut weights = vec![f32::NAN; names.len()];
        for (name, score) in shapes {
            match parse_shape_name(&name) {
                Some(ShapeName::Shape(key)) => {
                    let column = match names
                        .iter()
                        .position(|n| parse_shape_name(n) == Some(ShapeName::Shape(key)))
                    {
                        Some(c) => c,
                        None => {
                            if names.len() >= MAX_COLUMNS {
                                return Err(FormatError::item(path, &item, "too many shapes"));
                            }
                            names.push(name.clone());
                            weights.push(f32::NAN);
                            names.len() - 1
                        }
                    };
                    weights[column] = score as f32;
                }
                Some(ShapeName::Neutral) => {}
                None => {
                    if !ignored.contains(&name) && ignored.len() < MAX_COLUMNS {
                        ignored.push(name);
                    }
                }
            }
        }
        rows.push((time, k, weights));
    }
    if names.is_empty() {
        return Err(FormatError::item(
            path,
            "frames",
            "no blendshapes named as ARKit's (eyeBlinkLeft, EyeBlinkLeft or eyeBlink_L)",
        ));
    }
    // Records before a shape first appeared lack it: a gap.
    for (_, _, w) in &mut rows {
        w.resize(names.len(), f32::NAN);
    }
    Ok(Raw {
        format: WeightsFormat::Json,
        names,
        rows,
        head: None,
        eyes: None,
        timing: if from_file {
            FrameTiming::FromFile
        } else {
            FrameTiming::GivenRate(fps.unwrap_or(30.0))
        },
        ignored,
    })
}

/// Sorts by time, drops rows that share a time, holds gaps, scales.
fn finish(raw: Raw, path: &Path, scale: WeightScale) -> FormatResult<WeightTrack> {
    let Raw {
        format,
        names,
        rows,
        head,
        eyes,
        timing,
        ignored,
    } = raw;
    if rows.is_empty() {
        return Err(FormatError::item(path, "file", "a header but no frames"));
    }
    let mut order: Vec<usize> = (0..rows.len()).collect();
    let sorted = rows.windows(2).any(|w| w[1].0 < w[0].0);
    if sorted {
        order.sort_by(|a, b| rows[*a].0.total_cmp(&rows[*b].0));
    }
    // Of rows at one time, the last in the file is kept.
    let mut kept: Vec<usize> = Vec::with_capacity(order.len());
    for k in order {
        match kept.last() {
            Some(&last) if rows[last].0 == rows[k].0 => {
                *kept.last_mut().expect("not empty") = k.max(last);
            }
            _ => kept.push(k),
        }
    }
    let duplicates = rows.len() - kept.len();
    let max = rows
        .iter()
        .flat_map(|(_, _, w)| w.iter())
        .filter(|v| v.is_finite())
        .fold(f32::NEG_INFINITY, |m, v| m.max(*v));
    let percent = match scale {
        WeightScale::Percent => true,
        WeightScale::Unit => false,
        WeightScale::Auto => max > 1.5,
    };
    let limit = if percent { 100.0 } else { 1.0 };
    // A weight far outside the scale is an error in the file, not a gap.
    let tolerance = 0.5 * limit;
    for (_, line, w) in &rows {
        if let Some((c, v)) = w
            .iter()
            .enumerate()
            .find(|(_, v)| v.is_finite() && (**v < -tolerance || **v > limit + tolerance))
        {
            let message = format!(
                "{:?} is {v}, outside 0–{limit} (give the scale if the file is on another)",
                names[c]
            );
            return Err(match format {
                WeightsFormat::Json => FormatError::item(path, format!("frames[{line}]"), message),
                _ => FormatError::line(path, *line, message),
            });
        }
    }
    let scaled = |v: f32| (v / limit).clamp(0.0, 1.0);
    let mut held = 0usize;
    let width = names.len();
    let first_good: Vec<f32> = (0..width)
        .map(|c| {
            kept.iter()
                .map(|k| rows[*k].2[c])
                .find(|v| v.is_finite())
                .map_or(0.0, scaled)
        })
        .collect();
    let mut last = first_good;
    let mut weights = Vec::with_capacity(kept.len());
    for k in &kept {
        let row: Vec<f32> = rows[*k]
            .2
            .iter()
            .zip(last.iter_mut())
            .map(|(v, last)| {
                if v.is_finite() {
                    *last = scaled(*v);
                } else {
                    held += 1;
                }
                *last
            })
            .collect();
        weights.push(row);
    }
    let t0 = rows[kept[0]].0;
    let times_s: Vec<f64> = kept.iter().map(|k| rows[*k].0 - t0).collect();
    let hold_angles = |values: Vec<f32>| -> Vec<f32> {
        let first = values
            .iter()
            .copied()
            .find(|v| v.is_finite())
            .unwrap_or(0.0);
        let mut last = first;
        values
            .into_iter()
            .map(|v| {
                if v.is_finite() {
                    last = v;
                }
                last
            })
            .collect()
    };
    let head_deg = head.map(|head| {
        let columns: Vec<Vec<f32>> = (0..3)
            .map(|a| hold_angles(kept.iter().map(|k| head[*k][a]).collect()))
            .collect();
        (0..kept.len())
            .map(|i| [columns[0][i], columns[1][i], columns[2][i]])
            .collect()
    });
    let eyes_deg = eyes.map(|eyes| {
        let columns: Vec<Vec<f32>> = (0..4)
            .map(|a| hold_angles(kept.iter().map(|k| eyes[*k][a / 2][a % 2]).collect()))
            .collect();
        (0..kept.len())
            .map(|i| {
                [
                    [columns[0][i], columns[1][i]],
                    [columns[2][i], columns[3][i]],
                ]
            })
            .collect()
    });
    Ok(WeightTrack {
        format,
        names,
        times_s,
        weights,
        head_deg,
        eyes_deg,
        percent,
        timing,
        held,
        sorted,
        duplicates,
        ignored,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> FormatResult<WeightTrack> {
        read_weights(
            text.as_bytes(),
            Path::new("t.csv"),
            None,
            None,
            WeightScale::Auto,
        )
    }

    #[test]
    fn live_link_timecodes_angles_and_rate() {
        let t = read(
            "Timecode,BlendShapeCount,EyeBlinkLeft,JawOpen,HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,RightEyePitch,RightEyeRoll\n\
             00:00:01:58.500,61,0.1,0.5,0.05,0,-0.1,0.1,0,0,0.1,0,0\n\
             00:00:01:59.001,61,0.2,0.4,0.05,0,-0.1,0.1,0,0,0.1,0,0\n\
             00:00:02:00.000,61,0.3,0.3,0.05,0,-0.1,0.1,0,0,0.1,0,0\n",
        )
        .expect("live link");
        assert_eq!(t.format, WeightsFormat::LiveLinkCsv);
        assert_eq!(t.names, ["EyeBlinkLeft", "JawOpen"]);
        // Frame 59 is the highest: 60 fps.
        assert_eq!(t.timing, FrameTiming::InferredRate(60.0));
        let want = [0.0, 0.501 / 60.0, 1.5 / 60.0];
        for (t, w) in t.times_s.iter().zip(want) {
            assert!((t - w).abs() < 1e-9, "{t} {w}");
        }
        assert_eq!(t.head_deg.as_ref().map(|h| h[0]), Some([9.0, 0.0, -18.0]));
        assert_eq!(t.eyes_deg.as_ref().map(|e| e[2][1][0]), Some(18.0));
        assert_eq!(t.weights[2], vec![0.3, 0.3]);
    }

    #[test]
    fn gaps_held_percent_found_rows_sorted_and_duplicates_dropped() {
        let t = read(
            "timestamp_ms,_neutral,mouthSmileLeft,eyeBlink_R,confidence\n\
             66,0,50,NaN,1\n\
             0,0,,10,1\n\
             33,0,20,20,1\n\
             33,0,40,30,1\n",
        )
        .expect("csv");
        assert_eq!(t.format, WeightsFormat::Csv);
        assert_eq!(t.names, ["mouthSmileLeft", "eyeBlink_R"]);
        assert!(t.percent && t.sorted);
        assert_eq!(t.duplicates, 1);
        assert_eq!(t.ignored, ["confidence"]);
        for (t, want) in t.times_s.iter().zip([0.0, 0.033, 0.066]) {
            assert!((t - want).abs() < 1e-12, "{t} {want}");
        }
        // Row 0 has no smile: the first good one (0.4 of the kept row at 33 ms).
        assert_eq!(
            t.weights,
            vec![vec![0.4, 0.1], vec![0.4, 0.3], vec![0.5, 0.3]]
        );
        assert_eq!(t.held, 2);
    }

    #[test]
    fn mediapipe_json_records() {
        let json = r#"[
          {"timestamp_ms": 0, "face_blendshapes": [[
              {"index": 0, "score": 0.9, "category_name": "_neutral"},
              {"index": 9, "score": 0.25, "category_name": "eyeBlinkLeft"}]]},
          {"timestamp_ms": 40, "face_blendshapes": []},
          {"timestamp_ms": 80, "faceBlendshapes": [{"categories": [
              {"categoryName": "eyeBlinkLeft", "score": 0.75},
              {"categoryName": "jawOpen", "score": 0.5}]}]},
          {"timestamp_ms": 120, "blendshapes": {"jawOpen": 0.125, "browInnerUp": 1}}
        ]"#;
        let t = read_weights(
            json.as_bytes(),
            Path::new("m.json"),
            None,
            None,
            WeightScale::Auto,
        )
        .expect("json");
        assert_eq!(t.format, WeightsFormat::Json);
        assert_eq!(t.names, ["eyeBlinkLeft", "jawOpen", "browInnerUp"]);
        for (t, want) in t.times_s.iter().zip([0.0, 0.04, 0.08, 0.12]) {
            assert!((t - want).abs() < 1e-12, "{t} {want}");
        }
        assert_eq!(t.weights[1], vec![0.25, 0.5, 1.0]);
        assert_eq!(t.weights[3], vec![0.75, 0.125, 1.0]);
    }

    #[test]
    fn errors_name_the_file_line_and_column() {
        let e = read("timestamp,foo\n0,1\n").expect_err("no shapes");
        assert!(
            e.to_string().contains("t.csv:1: no blendshape columns"),
            "{e}"
        );
        let e = read("time,jawOpen\n0,0.5\n0.1,abc\n").expect_err("text");
        assert!(e.to_string().contains("t.csv:3: column \"jawOpen\""), "{e}");
        let e = read("time,jawOpen\n0,0.5\n0.1,300\n").expect_err("scale");
        assert!(
            e.to_string()
                .contains("t.csv:3: \"jawOpen\" is 300, outside 0–100"),
            "{e}"
        );
        let e = read("Timecode,BlendShapeCount,JawOpen\n00:00:xx:01,61,0\n").expect_err("tc");
        assert!(e.to_string().contains("t.csv:2: Timecode"), "{e}");
        let e = read("time,jawOpen,JawOpen\n0,0,0\n").expect_err("twice");
        assert!(e.to_string().contains("same shape"), "{e}");
        let e = read("time,jawOpen\n").expect_err("no rows");
        assert!(e.to_string().contains("no frames"), "{e}");
        let e = read_weights(
            b"[1, 2]",
            Path::new("m.json"),
            None,
            None,
            WeightScale::Auto,
        )
        .expect_err("json");
        assert!(
            e.to_string().contains("m.json: frames[0]: no blendshapes"),
            "{e}"
        );
        let e = read_weights(
            b"time,jawOpen\n0,1\n",
            Path::new("x.csv"),
            None,
            Some(0.0),
            WeightScale::Auto,
        )
        .expect_err("fps");
        assert!(e.to_string().contains("fps"), "{e}");
    }
}
