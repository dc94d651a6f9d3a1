//! Wavefront OBJ: reader and writer.
//!
//! Read: `v`, `vt`, `vn`, `f` (all of `v`, `v/vt`, `v//vn`, `v/vt/vn`, negative
//! indices, triangles, quads and n-gons), `g`/`o` groups, `usemtl` materials,
//! comments, CRLF line ends. Other statements (`mtllib`, `s`, `l`, `p`, …) are
//! ignored. Vertex order is the order of the `v` lines, whatever the groups.
//! The unit is read from a `# movemap: unit=cm` comment, as written by
//! [`write_obj`]; without it the unit is unknown.
//!
//! # Limitations
//! When only some faces give texture coordinates (or normals), that attribute
//! is dropped for the whole mesh. Line continuations (`\` at the end of a line)
//! are not supported.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use movemap_core::glam::{Vec2, Vec3};
use movemap_core::{CornerAttribute, FaceLabels, LengthUnit, Mesh, MeshParts};

use crate::error::quoted;
use crate::{FormatError, FormatResult};

const NONE: u32 = u32::MAX;

/// Labels assigned face by face, with names in order of first use.
#[derive(Default)]
struct LabelBuilder {
    names: Vec<String>,
    index_of: HashMap<String, u32>,
    current: u32,
    of_face: Vec<u32>,
    seen: bool,
}

impl LabelBuilder {
    fn set(&mut self, name: &str) {
        self.seen = true;
        let next = self.names.len() as u32;
        let index = *self.index_of.entry(name.to_string()).or_insert(next);
        if index == next {
            self.names.push(name.to_string());
        }
        self.current = index;
    }

    fn push_face(&mut self) {
        self.of_face
            .push(if self.seen { self.current } else { NONE });
    }

    /// Faces before the first label get the name `default`, as in the OBJ spec.
    fn finish(mut self) -> FaceLabels {
        if !self.seen {
            return FaceLabels::default();
        }
        if self.of_face.contains(&NONE) {
            let next = self.names.len() as u32;
            let default = *self.index_of.entry("default".into()).or_insert(next);
            if default == next {
                self.names.push("default".into());
            }
            for label in &mut self.of_face {
                if *label == NONE {
                    *label = default;
                }
            }
        }
        FaceLabels {
            names: self.names,
            of_face: self.of_face,
        }
    }
}

fn parse_f32(token: &[u8], path: &Path, line: usize, what: &str) -> FormatResult<f32> {
    // Straight from the bytes (no UTF-8 check first), correctly rounded as
    // `str::parse` is.
    let value: f32 = lexical_core::parse(token).map_err(|_| {
        FormatError::line(
            path,
            line,
            format!("{what}: {} is not a number", quoted(token)),
        )
    })?;
    if !value.is_finite() {
        return Err(FormatError::line(
            path,
            line,
            format!("{what}: {} is not finite", quoted(token)),
        ));
    }
    Ok(value)
}

fn parse_floats<'a>(
    tokens: impl Iterator<Item = &'a [u8]>,
    out: &mut [f32],
    min: usize,
    path: &Path,
    line: usize,
    what: &str,
) -> FormatResult<()> {
    let mut n = 0;
    for token in tokens {
        if n == out.len() {
            break;
        }
        out[n] = parse_f32(token, path, line, what)?;
        n += 1;
    }
    if n < min {
        return Err(FormatError::line(
            path,
            line,
            format!("{what} needs {min} numbers, found {n}"),
        ));
    }
    Ok(())
}

/// Resolves a 1-based or negative OBJ index against `count` items so far.
/// Positive indices may point forward (checked once the file is read).
fn resolve_index(
    token: &[u8],
    count: usize,
    path: &Path,
    line: usize,
    what: &str,
) -> FormatResult<u32> {
    let value: i64 = lexical_core::parse(token).map_err(|_| {
        FormatError::line(
            path,
            line,
            format!("{what} index {} is not an integer", quoted(token)),
        )
    })?;
    if value > 0 && value <= u32::MAX as i64 {
        Ok((value - 1) as u32)
    } else if value < 0 && value.unsigned_abs() as usize <= count {
        Ok((count as i64 + value) as u32)
    } else if value == 0 {
        Err(FormatError::line(
            path,
            line,
            format!("{what} index 0: OBJ indices start at 1"),
        ))
    } else {
        Err(FormatError::line(
            path,
            line,
            format!("{what} index {value} is out of range ({count} defined so far)"),
        ))
    }
}

fn tokens(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|b| b.is_ascii_whitespace())
        .filter(|t| !t.is_empty())
}

fn trim(bytes: &[u8]) -> &[u8] {
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    let end = bytes
        .iter()
        .rposition(|b| !b.is_ascii_whitespace())
        .map_or(start, |e| e + 1);
    &bytes[start..end.max(start)]
}

fn unit_from_comment(comment: &[u8]) -> Option<LengthUnit> {
    let text = std::str::from_utf8(comment).ok()?;
    let rest = text.trim_start_matches('#').trim();
    let rest = rest.strip_prefix("movemap:")?;
    rest.split_whitespace()
        .find_map(|kv| kv.strip_prefix("unit="))
        .and_then(|u| u.parse().ok())
}

/// Where an index that pointed forward was first seen, to check it at the end.
struct MaxIndex {
    value: u32,
    line: usize,
}

impl MaxIndex {
    fn note(&mut self, value: u32, line: usize) {
        if value != NONE && (self.value == NONE || value > self.value) {
            self.value = value;
            self.line = line;
        }
    }

    fn check(&self, count: usize, path: &Path, what: &str) -> FormatResult<()> {
        if self.value != NONE && self.value as usize >= count {
            return Err(FormatError::line(
                path,
                self.line,
                format!(
                    "{what} index {} is out of range: the file defines {count}",
                    self.value as u64 + 1
                ),
            ));
        }
        Ok(())
    }
}

/// Reads an OBJ file's bytes. `path` is only used in error messages.
pub fn read_obj(bytes: &[u8], path: &Path) -> FormatResult<Mesh> {
    // A rough guess from the file size; the vectors grow as needed, so a
    // small file can never make this allocate much.
    let guess = bytes.len() / 64;
    let mut positions: Vec<Vec3> = Vec::with_capacity(guess);
    let mut uvs: Vec<Vec2> = Vec::new();
    let mut normals: Vec<Vec3> = Vec::new();
    let mut face_offsets: Vec<u32> = vec![0];
    let mut corner_positions: Vec<u32> = Vec::with_capacity(guess * 2);
    let mut corner_uvs: Vec<u32> = Vec::with_capacity(guess * 2);
    let mut corner_normals: Vec<u32> = Vec::with_capacity(guess * 2);
    let (mut with_uv, mut with_normal) = (0usize, 0usize);
    let mut groups = LabelBuilder::default();
    let mut materials = LabelBuilder::default();
    let mut unit = LengthUnit::Unknown;
    let mut max = [
        MaxIndex {
            value: NONE,
            line: 0,
        },
        MaxIndex {
            value: NONE,
            line: 0,
        },
        MaxIndex {
            value: NONE,
            line: 0,
        },
    ];

    for (line_index, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let line_no = line_index + 1;
        let line = trim(raw);
        if line.is_empty() {
            continue;
        }
        if line[0] == b'#' {
            if let Some(u) = unit_from_comment(line) {
                unit = u;
            }
            continue;
        }
        // A `#` after the data starts a comment, as in `f 1 2 3 # tip`.
        let line = match line.iter().position(|&b| b == b'#') {
            Some(hash) => trim(&line[..hash]),
            None => line,
        };
        let mut parts = tokens(line);
        let Some(keyword) = parts.next() else {
            continue;
        };
        match keyword {
            b"v" => {
                let mut xyz = [0.0f32; 3];
                parse_floats(parts, &mut xyz, 3, path, line_no, "vertex")?;
                positions.push(Vec3::from_array(xyz));
            }
            b"vt" => {
                let mut uv = [0.0f32; 2];
                parse_floats(parts, &mut uv, 1, path, line_no, "texture coordinate")?;
                uvs.push(Vec2::from_array(uv));
            }
            b"vn" => {
                let mut n = [0.0f32; 3];
                parse_floats(parts, &mut n, 3, path, line_no, "normal")?;
                normals.push(Vec3::from_array(n));
            }
            b"f" => {
                let start = corner_positions.len();
                for corner in parts {
                    let mut fields = corner.split(|&b| b == b'/');
                    let p = fields.next().unwrap_or_default();
                    let t = fields.next().filter(|t| !t.is_empty());
                    let n = fields.next().filter(|n| !n.is_empty());
                    if fields.next().is_some() {
                        return Err(FormatError::line(
                            path,
                            line_no,
                            format!("face corner {} has more than three fields", quoted(corner)),
                        ));
                    }
                    let p = resolve_index(p, positions.len(), path, line_no, "vertex")?;
                    max[0].note(p, line_no);
                    corner_positions.push(p);
                    let t = match t {
                        Some(t) => {
                            let t = resolve_index(t, uvs.len(), path, line_no, "texture")?;
                            max[1].note(t, line_no);
                            with_uv += 1;
                            t
                        }
                        None => NONE,
                    };
                    corner_uvs.push(t);
                    let n = match n {
                        Some(n) => {
                            let n = resolve_index(n, normals.len(), path, line_no, "normal")?;
                            max[2].note(n, line_no);
                            with_normal += 1;
                            n
                        }
                        None => NONE,
                    };
                    corner_normals.push(n);
                }
                let corners = corner_positions.len() - start;
                if corners < 3 {
                    return Err(FormatError::line(
                        path,
                        line_no,
                        format!("face has {corners} corners; a face needs at least 3"),
                    ));
                }
                face_offsets.push(corner_positions.len() as u32);
                groups.push_face();
                materials.push_face();
            }
            b"g" | b"o" => {
                let name = std::str::from_utf8(trim(&line[keyword.len()..]))
                    .map_err(|_| FormatError::line(path, line_no, "group name is not UTF-8"))?;
                groups.set(if name.is_empty() { "default" } else { name });
            }
            b"usemtl" => {
                let name = std::str::from_utf8(trim(&line[keyword.len()..]))
                    .map_err(|_| FormatError::line(path, line_no, "material name is not UTF-8"))?;
                materials.set(name);
            }
            _ => {}
        }
    }
    max[0].check(positions.len(), path, "vertex")?;
    max[1].check(uvs.len(), path, "texture")?;
    max[2].check(normals.len(), path, "normal")?;
    let corner_count = corner_positions.len();
    if corner_count > u32::MAX as usize {
        return Err(FormatError::line(path, 0, "more than 2^32 face corners"));
    }
    let uvs = (with_uv == corner_count && corner_count > 0).then_some(CornerAttribute {
        values: uvs,
        indices: corner_uvs,
    });
    let normals = (with_normal == corner_count && corner_count > 0).then_some(CornerAttribute {
        values: normals,
        indices: corner_normals,
    });
    Mesh::new(MeshParts {
        positions,
        face_offsets,
        corner_positions,
        uvs,
        normals,
        groups: groups.finish(),
        materials: materials.finish(),
        unit,
        morph_targets: Vec::new(),
    })
    .map_err(|e| FormatError::mesh(path, e))
}

/// A name as it can stand on one OBJ line: control characters and `#`
/// (which would start a comment) become `_`.
fn one_line(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_control() || c == '#' { '_' } else { c })
        .collect()
}

/// Writes `mesh` as OBJ text with `positions` in place of the mesh's own
/// (e.g. a posed or morphed shape of the same topology).
///
/// Floats are written in the shortest form that reads back to the same
/// `f32`, so a round trip is bit-exact. `g` and `usemtl` lines are written
/// where a face's group or material changes.
///
/// # Panics
/// Never on a valid mesh; `positions` shorter than the mesh is an error.
pub fn write_obj_with_positions(
    mesh: &Mesh,
    positions: &[Vec3],
    out: &mut dyn Write,
    path: &Path,
) -> FormatResult<()> {
    FormatError::check_positions(mesh, positions, path)?;
    let io = |e| FormatError::io(path, e);
    let mut text = String::with_capacity(mesh.vertex_count() * 32 + mesh.corner_count() * 12);
    use std::fmt::Write as _;
    let _ = writeln!(text, "# written by movemap {}", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(text, "# movemap: unit={}", mesh.unit());
    for p in positions {
        let _ = writeln!(text, "v {} {} {}", p.x, p.y, p.z);
    }
    if let Some(uvs) = mesh.uvs() {
        for t in &uvs.values {
            let _ = writeln!(text, "vt {} {}", t.x, t.y);
        }
    }
    if let Some(normals) = mesh.normals() {
        for n in &normals.values {
            let _ = writeln!(text, "vn {} {} {}", n.x, n.y, n.z);
        }
    }
    let (uv_indices, normal_indices) = (
        mesh.uvs().map(|a| &a.indices),
        mesh.normals().map(|a| &a.indices),
    );
    let corners = mesh.corner_positions();
    let (mut group, mut material) = (NONE, NONE);
    for (face, w) in mesh.face_offsets().windows(2).enumerate() {
        if let Some(&g) = mesh.groups().of_face.get(face) {
            if g != group {
                group = g;
                let _ = writeln!(text, "g {}", one_line(&mesh.groups().names[g as usize]));
            }
        }
        if let Some(&m) = mesh.materials().of_face.get(face) {
            if m != material {
                material = m;
                let _ = writeln!(
                    text,
                    "usemtl {}",
                    one_line(&mesh.materials().names[m as usize])
                );
            }
        }
        text.push('f');
        for c in w[0] as usize..w[1] as usize {
            let _ = write!(text, " {}", corners[c] + 1);
            match (uv_indices, normal_indices) {
                (Some(t), Some(n)) => {
                    let _ = write!(text, "/{}/{}", t[c] + 1, n[c] + 1);
                }
                (Some(t), None) => {
                    let _ = write!(text, "/{}", t[c] + 1);
                }
                (None, Some(n)) => {
                    let _ = write!(text, "//{}", n[c] + 1);
                }
                (None, None) => {}
            }
        }
        text.push('\n');
        if text.len() > 1 << 20 {
            out.write_all(text.as_bytes()).map_err(io)?;
            text.clear();
        }
    }
    out.write_all(text.as_bytes()).map_err(io)?;
    Ok(())
}

/// Writes `mesh` as OBJ text (its base shape; morph targets are not stored).
pub fn write_obj(mesh: &Mesh, out: &mut dyn Write, path: &Path) -> FormatResult<()> {
    write_obj_with_positions(mesh, mesh.positions(), out, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> FormatResult<Mesh> {
        read_obj(text.as_bytes(), Path::new("test.obj"))
    }

    proptest::proptest! {
        /// The numbers read are those `str::parse` gives, bit for bit,
        /// however they are written.
        #[test]
        fn numbers_parse_as_std_does(bits in proptest::prelude::any::<u32>(), digits in 0usize..12) {
            let x = f32::from_bits(bits);
            proptest::prop_assume!(x.is_finite());
            for text in [
                format!("{x}"),
                format!("{x:e}"),
                format!("{x:.digits$}"),
                format!("{:.digits$}", f64::from(x) * 1.000_000_1),
                format!("{x:E}"),
            ] {
                let ours = parse_f32(text.as_bytes(), Path::new("t.obj"), 1, "vertex").ok();
                let std: Option<f32> = text.parse().ok().filter(|v: &f32| v.is_finite());
                proptest::prop_assert_eq!(ours.map(f32::to_bits), std.map(f32::to_bits), "{}", text);
            }
        }
    }

    #[test]
    fn written_forms_of_numbers_read_as_std_reads_them() {
        for text in [
            "1",
            "-1",
            "+1.5",
            ".5",
            "5.",
            "1e5",
            "1E-5",
            "-0",
            "0.000001",
            "3.4028235e38",
            "1e39",
            "1e-50",
            "inf",
            "-inf",
            "NaN",
            "infinity",
            "1e",
            "e5",
            "--1",
            "1.2.3",
            "0x10",
            "1,5",
            "",
            "1 ",
        ] {
            let ours = parse_f32(text.as_bytes(), Path::new("t.obj"), 1, "vertex").ok();
            let std: Option<f32> = text.parse().ok().filter(|v: &f32| v.is_finite());
            assert_eq!(ours.map(f32::to_bits), std.map(f32::to_bits), "{text:?}");
        }
        for text in ["1", "-3", "+2", "0", "12345678901", "1.0", "x", "", "-"] {
            let ours = lexical_core::parse::<i64>(text.as_bytes()).ok();
            assert_eq!(ours, text.parse::<i64>().ok(), "{text:?}");
        }
    }

    #[test]
    fn all_corner_forms_and_negative_indices() {
        let mesh = read(
            "# c\r\nv 0 0 0\r\nv 1 0 0\r\nv 1 1 0\r\nv 0 1 0\r\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
             vn 0 0 1\ng a b\nusemtl skin\nf 1/1/1 2/2/1 3/3/1 4/4/1\nf -4/-4/-1 -2/-2/-1 -1/-1/-1\n",
        )
        .expect("valid");
        assert_eq!(mesh.vertex_count(), 4);
        assert_eq!(mesh.face_count(), 2);
        assert_eq!(mesh.face(1), Some(&[0, 2, 3][..]));
        assert_eq!(mesh.uvs().expect("uvs").indices[4..], [0, 2, 3]);
        assert_eq!(mesh.normals().expect("normals").indices, vec![0; 7]);
        assert_eq!(mesh.groups().names, vec!["a b".to_string()]);
        assert_eq!(mesh.materials().name_of_face(1), Some("skin"));
    }

    #[test]
    fn faces_before_first_group_are_default() {
        let mesh = read("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\ng top\nf 1//1 2//1 3//1\nvn 0 0 1\n")
            .expect("valid");
        assert_eq!(
            mesh.groups().names,
            vec!["top".to_string(), "default".into()]
        );
        assert_eq!(mesh.groups().of_face, vec![1, 0]);
        // normals only on some faces: dropped
        assert!(mesh.normals().is_none());
    }

    #[test]
    fn errors_name_the_line() {
        let cases = [
            ("v 0 0\n", 1, "needs 3 numbers"),
            ("v 0 0 0\nv 0 x 0\n", 2, "not a number"),
            ("v 0 0 nan\n", 1, "not finite"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 0\n", 5, "start at 1"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", 4, "out of range"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", 4, "out of range"),
            ("v 0 0 0\nv 1 0 0\nf 1 2\n", 3, "at least 3"),
            (
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1/1/1 2 3\n",
                4,
                "three fields",
            ),
            (
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/4 2/4 3/4\nvt 0 0\n",
                4,
                "texture index 4",
            ),
        ];
        for (text, line, needle) in cases {
            match read(text) {
                Err(FormatError::Line {
                    line: l, message, ..
                }) => {
                    assert_eq!(l, line, "{text:?}: {message}");
                    assert!(message.contains(needle), "{text:?}: {message}");
                }
                other => panic!("{text:?}: expected a line error, got {other:?}"),
            }
        }
    }

    #[test]
    fn trailing_comments_are_ignored() {
        let mesh =
            read("v 0 0 0 # origin\nv 1 0 0\nv 0 1 0\nf 1 2 3 # the only face\n").expect("valid");
        assert_eq!(mesh.face(0), Some(&[0, 1, 2][..]));
    }

    #[test]
    fn write_then_read_is_exact() {
        let text = "v 0.1 -2.48251 11.8387\nv 1e-30 3.4028235e38 -0\nv 7 8 9\nvt 0.25 0.5\n\
                    g g1\nusemtl m1\nf 1/1 2/1 3/1\n";
        let mesh = read(text).expect("valid");
        let mut out = Vec::new();
        write_obj(&mesh, &mut out, Path::new("t.obj")).expect("write");
        let back = read_obj(&out, Path::new("t.obj")).expect("read back");
        assert_eq!(back, mesh);
        assert_eq!(back.positions()[1].z.to_bits(), (-0.0f32).to_bits());
    }
}
