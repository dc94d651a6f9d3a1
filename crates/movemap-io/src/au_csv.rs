//! Action Unit intensities over time from face-analysis CSV files.
//!
//! - **OpenFace** (`FeatureExtraction`, 1.x and 2.x layouts): `timestamp`,
//!   `confidence`, `success` and intensities `AUxx_r` on 0–5 (scaled to
//!   0–1); `, ` or `,` separators (every field is trimmed).
//! - **Py-Feat** (`Fex` CSV): `frame` and `AUxx` columns on 0–1; no time
//!   column, so frames are timed by a frame rate.
//!
//! Column order does not matter; other columns are ignored. Errors name the
//! file, the line and the column.

use std::path::Path;

use crate::{FormatError, FormatResult};

/// Which tool wrote the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AuCsvLayout {
    /// OpenFace: `timestamp`, `confidence`, `success`, `AUxx_r` (0–5).
    OpenFace,
    /// Py-Feat: `frame`, `AUxx` (0–1).
    PyFeat,
}

/// AU intensities per frame.
#[derive(Clone, Debug, PartialEq)]
pub struct AuTrack {
    /// The layout found.
    pub layout: AuCsvLayout,
    /// AU names as `AU<number>` without leading zeros (`AU1`, `AU12`).
    pub aus: Vec<String>,
    /// Time of each frame, seconds.
    pub times_s: Vec<f64>,
    /// Per frame, one intensity per AU, 0–1.
    pub intensities: Vec<Vec<f32>>,
    /// Per frame, the tracker's confidence (1 where the file has none).
    pub confidence: Vec<f32>,
    /// Per frame, whether the tracker found a face (`success`; true where the file has none).
    pub success: Vec<bool>,
}

/// Splits one CSV record: `,` separators, fields trimmed, `"…"` quoting with `""` escapes.
pub(crate) fn split_record(line: &str) -> Vec<String> {
    let mut fields = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(std::mem::take(&mut field).trim().to_string()),
            _ => field.push(c),
        }
    }
    fields.push(field.trim().to_string());
    fields
}

/// `AU01_r` → `AU1` (OpenFace) or `AU01` → `AU1` (Py-Feat).
fn au_name(column: &str, layout: AuCsvLayout) -> Option<String> {
    let rest = column.strip_prefix("AU")?;
    let digits = match layout {
        AuCsvLayout::OpenFace => rest.strip_suffix("_r")?,
        AuCsvLayout::PyFeat => rest,
    };
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some(format!("AU{}", digits.parse::<u32>().ok()?))
}

/// Reads an OpenFace or Py-Feat CSV. Py-Feat frames are timed at
/// `frame / fps` seconds.
pub fn read_au_csv(bytes: &[u8], path: &Path, fps: f64) -> FormatResult<AuTrack> {
    let text = std::str::from_utf8(bytes)
        .map_err(|e| FormatError::item(path, "file", format!("not UTF-8 text: {e}")))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(FormatError::item(
            path,
            "file",
            "empty; expected a CSV header",
        ));
    };
    let header: Vec<String> = split_record(header.trim_start_matches('\u{feff}'));
    let find = |name: &str| header.iter().position(|h| h == name);
    let layout = if header
        .iter()
        .any(|h| au_name(h, AuCsvLayout::OpenFace).is_some())
    {
        AuCsvLayout::OpenFace
    } else if header
        .iter()
        .any(|h| au_name(h, AuCsvLayout::PyFeat).is_some())
    {
        AuCsvLayout::PyFeat
    } else {
        return Err(FormatError::Line {
            path: path.to_path_buf(),
            line: 1,
            message: "no AU intensity columns (OpenFace AUxx_r or Py-Feat AUxx)".into(),
        });
    };
    let au_columns: Vec<(usize, String)> = header
        .iter()
        .enumerate()
        .filter_map(|(k, h)| au_name(h, layout).map(|n| (k, n)))
        .collect();
    let (time_column, frame_column) = (find("timestamp"), find("frame"));
    if layout == AuCsvLayout::OpenFace && time_column.is_none() {
        return Err(FormatError::Line {
            path: path.to_path_buf(),
            line: 1,
            message: "OpenFace CSV without a timestamp column".into(),
        });
    }
    if layout == AuCsvLayout::PyFeat && !(fps.is_finite() && fps > 0.0) {
        return Err(FormatError::item(
            path,
            "fps",
            format!("{fps} is not a frame rate"),
        ));
    }
    let (confidence_column, success_column) = (find("confidence"), find("success"));
    let scale = match layout {
        AuCsvLayout::OpenFace => 1.0 / 5.0,
        AuCsvLayout::PyFeat => 1.0,
    };
    let mut track = AuTrack {
        layout,
        aus: au_columns.iter().map(|(_, n)| n.clone()).collect(),
        times_s: Vec::new(),
        intensities: Vec::new(),
        confidence: Vec::new(),
        success: Vec::new(),
    };
    for (index, line) in lines {
        let line_no = index + 1;
        let fields = split_record(line);
        let number = |column: usize| -> FormatResult<f64> {
            let field = fields.get(column).ok_or_else(|| FormatError::Line {
                path: path.to_path_buf(),
                line: line_no,
                message: format!(
                    "{} fields, but column {:?} is number {}",
                    fields.len(),
                    header[column],
                    column + 1
                ),
            })?;
            field
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| FormatError::Line {
                    path: path.to_path_buf(),
                    line: line_no,
                    message: format!("column {:?}: {field:?} is not a number", header[column]),
                })
        };
        let time = match (layout, time_column, frame_column) {
            (AuCsvLayout::OpenFace, Some(t), _) => number(t)?,
            (_, _, Some(f)) => number(f)? / fps,
            _ => track.times_s.len() as f64 / fps,
        };
        if let Some(&last) = track.times_s.last() {
            if time <= last {
                return Err(FormatError::Line {
                    path: path.to_path_buf(),
                    line: line_no,
                    message: format!("time {time} s does not increase (previous frame {last} s)"),
                });
            }
        }
        let intensities = au_columns
            .iter()
            .map(|(k, _)| number(*k).map(|v| (v * scale).clamp(0.0, 1.0) as f32))
            .collect::<FormatResult<Vec<f32>>>()?;
        track.times_s.push(time);
        track.intensities.push(intensities);
        track.confidence.push(match confidence_column {
            Some(c) => number(c)? as f32,
            None => 1.0,
        });
        track.success.push(match success_column {
            Some(c) => number(c)? != 0.0,
            None => true,
        });
    }
    if track.times_s.is_empty() {
        return Err(FormatError::item(path, "file", "a header but no frames"));
    }
    Ok(track)
}

impl AuTrack {
    /// The intensities with every frame that has no face (`success` 0) or a
    /// confidence below `min_confidence` holding the last good frame (leading
    /// bad frames hold the first good one), and how many frames were held;
    /// `None` when no frame is good.
    pub fn held_intensities(&self, min_confidence: f32) -> Option<(Vec<Vec<f32>>, usize)> {
        let good: Vec<bool> = self
            .success
            .iter()
            .zip(&self.confidence)
            .map(|(s, c)| *s && *c >= min_confidence)
            .collect();
        let first = good.iter().position(|g| *g)?;
        let mut held = Vec::with_capacity(good.len());
        let mut last = &self.intensities[first];
        for (row, g) in self.intensities.iter().zip(&good) {
            if *g {
                last = row;
            }
            held.push(last.clone());
        }
        Some((held, good.iter().filter(|g| !**g).count()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_separators_and_quotes() {
        let a = read_au_csv(
            b"frame, timestamp, confidence, success, AU01_r, AU12_r, AU12_c\n1, 0, 0.9, 1, 2.5, 5\n2, 0.04, 0.2, 0, 0, 1\n",
            Path::new("a.csv"),
            30.0,
        );
        // Row 1 has only 6 fields but AU12_c (7th) is not read: fine.
        let a = a.expect("openface");
        assert_eq!(a.layout, AuCsvLayout::OpenFace);
        assert_eq!(a.aus, ["AU1", "AU12"]);
        assert_eq!(a.intensities[0], vec![0.5, 1.0]);
        assert_eq!(a.success, vec![true, false]);
        let b = read_au_csv(
            b"frame,AU01,AU43,input\n0,0.25,1,\"a, b.jpg\"\n3,0.5,0,x\n",
            Path::new("b.csv"),
            30.0,
        )
        .expect("py-feat");
        assert_eq!(b.layout, AuCsvLayout::PyFeat);
        assert_eq!(b.aus, ["AU1", "AU43"]);
        assert_eq!(b.times_s, vec![0.0, 0.1]);
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = read_au_csv(b"frame,timestamp\n1,0\n", Path::new("x.csv"), 30.0)
            .expect_err("must fail");
        assert!(e.to_string().contains("no AU intensity columns"), "{e}");
        let e = read_au_csv(
            b"timestamp,AU01_r\n0,1\n0.1,abc\n",
            Path::new("x.csv"),
            30.0,
        )
        .expect_err("must fail");
        assert!(
            e.to_string().contains("x.csv:3") && e.to_string().contains("AU01_r"),
            "{e}"
        );
        let e = read_au_csv(
            b"timestamp,AU01_r\n0.1,1\n0.1,1\n",
            Path::new("x.csv"),
            30.0,
        )
        .expect_err("must fail");
        assert!(e.to_string().contains("does not increase"), "{e}");
        let e = read_au_csv(b"", Path::new("x.csv"), 30.0).expect_err("must fail");
        assert!(e.to_string().contains("empty"), "{e}");
    }
}
