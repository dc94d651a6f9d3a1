//! Stanford PLY: reader (ASCII, binary little- and big-endian) and writer.
//!
//! Read: element `vertex` with `x y z` (any numeric type) and optionally
//! `nx ny nz` and texture coordinates (`u v`, `s t` or `texture_u texture_v`);
//! element `face` with a list `vertex_indices` (or `vertex_index`) and
//! optionally a list `texcoord` of per-corner `u v` pairs. Every other
//! property and element is read past and ignored. The unit is read from a
//! `comment movemap unit=cm` line, as written by [`write_ply`].
//!
//! A count declared in the header is checked against the bytes left in the
//! file before anything is allocated for it.

use std::io::Write;
use std::path::Path;

use movemap_core::glam::{Vec2, Vec3};
use movemap_core::{CornerAttribute, LengthUnit, Mesh, MeshParts};

use crate::error::quoted;
use crate::{FormatError, FormatResult};

/// How a PLY body is encoded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PlyEncoding {
    /// Text.
    Ascii,
    /// Binary, little-endian (the common choice, and the default).
    #[default]
    BinaryLittleEndian,
    /// Binary, big-endian.
    BinaryBigEndian,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }
}

#[derive(Clone, Debug)]
enum PropertyKind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Clone, Debug)]
struct Property {
    name: String,
    kind: PropertyKind,
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
    line: usize,
}

impl Element {
    /// The fewest bytes one item can take in the body.
    fn min_item_size(&self, encoding: PlyEncoding) -> usize {
        self.properties
            .iter()
            .map(|p| match (encoding, &p.kind) {
                // a digit and a separator
                (PlyEncoding::Ascii, _) => 2,
                (_, PropertyKind::Scalar(s)) => s.size(),
                (_, PropertyKind::List { count, .. }) => count.size(),
            })
            .sum::<usize>()
            .max(1)
    }

    fn find(&self, names: &[&str]) -> Option<usize> {
        names
            .iter()
            .find_map(|n| self.properties.iter().position(|p| p.name == *n))
    }
}

struct Header {
    encoding: PlyEncoding,
    elements: Vec<Element>,
    unit: LengthUnit,
    body_start: usize,
    body_first_line: usize,
}

const MAX_HEADER_BYTES: usize = 1 << 20;

fn parse_header(bytes: &[u8], path: &Path) -> FormatResult<Header> {
    let search = &bytes[..bytes.len().min(MAX_HEADER_BYTES)];
    let mut offset = 0;
    let mut line_no = 0;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut unit = LengthUnit::Unknown;
    loop {
        line_no += 1;
        let Some(len) = search[offset..].iter().position(|&b| b == b'\n') else {
            return Err(FormatError::line(
                path,
                line_no,
                if bytes.len() > MAX_HEADER_BYTES {
                    "PLY header longer than 1 MiB or without end_header"
                } else {
                    "PLY header ends without end_header"
                },
            ));
        };
        let raw = &search[offset..offset + len];
        offset += len + 1;
        let text = std::str::from_utf8(raw)
            .map_err(|_| FormatError::line(path, line_no, "PLY header line is not UTF-8"))?
            .trim();
        let words: Vec<&str> = text.split_whitespace().collect();
        if line_no == 1 {
            if text != "ply" {
                return Err(FormatError::line(
                    path,
                    1,
                    "not a PLY file: first line must be `ply`",
                ));
            }
            continue;
        }
        match words.first().copied() {
            None => {}
            Some("format") => {
                encoding = Some(match words.get(1..) {
                    Some(["ascii", "1.0"]) => PlyEncoding::Ascii,
                    Some(["binary_little_endian", "1.0"]) => PlyEncoding::BinaryLittleEndian,
                    Some(["binary_big_endian", "1.0"]) => PlyEncoding::BinaryBigEndian,
                    _ => {
                        return Err(FormatError::line(
                            path,
                            line_no,
                            format!("unsupported PLY format line {text:?}"),
                        ))
                    }
                });
            }
            Some("comment") if words.get(1) == Some(&"movemap") => {
                if let Some(u) = words
                    .iter()
                    .find_map(|w| w.strip_prefix("unit="))
                    .and_then(|u| u.parse().ok())
                {
                    unit = u;
                }
            }
            Some("comment" | "obj_info") => {}
            Some("element") => {
                let (Some(name), Some(count), None) = (words.get(1), words.get(2), words.get(3))
                else {
                    return Err(FormatError::line(
                        path,
                        line_no,
                        "expected `element NAME COUNT`",
                    ));
                };
                let count: usize = count.parse().map_err(|_| {
                    FormatError::line(
                        path,
                        line_no,
                        format!("element count {count:?} is not a whole number"),
                    )
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                    line: line_no,
                });
            }
            Some("property") => {
                let Some(element) = elements.last_mut() else {
                    return Err(FormatError::line(
                        path,
                        line_no,
                        "property before any element",
                    ));
                };
                let bad_type = |t: &str| {
                    FormatError::line(path, line_no, format!("unknown PLY property type {t:?}"))
                };
                let property = match words.get(1..) {
                    Some(["list", count, item, name]) => {
                        let count_type = Scalar::parse(count).ok_or_else(|| bad_type(count))?;
                        if !count_type.is_integer() {
                            return Err(FormatError::line(path, line_no, "list count type must be an integer type"));
                        }
                        Property {
                            name: name.to_string(),
                            kind: PropertyKind::List {
                                count: count_type,
                                item: Scalar::parse(item).ok_or_else(|| bad_type(item))?,
                            },
                        }
                    }
                    Some([ty, name]) => Property {
                        name: name.to_string(),
                        kind: PropertyKind::Scalar(Scalar::parse(ty).ok_or_else(|| bad_type(ty))?),
                    },
                    _ => {
                        return Err(FormatError::line(
                            path,
                            line_no,
                            "expected `property TYPE NAME` or `property list COUNT_TYPE ITEM_TYPE NAME`",
                        ))
                    }
                };
                element.properties.push(property);
            }
            Some("end_header") => break,
            Some(other) => {
                return Err(FormatError::line(
                    path,
                    line_no,
                    format!("unknown PLY header keyword {other:?}"),
                ))
            }
        }
    }
    let Some(encoding) = encoding else {
        return Err(FormatError::line(
            path,
            line_no,
            "PLY header has no `format` line",
        ));
    };
    Ok(Header {
        encoding,
        elements,
        unit,
        body_start: offset,
        body_first_line: line_no + 1,
    })
}

/// Reads values from a PLY body, ASCII or binary.
trait BodyReader {
    fn scalar(&mut self, ty: Scalar) -> FormatResult<f64>;
    /// Called after each item (ASCII items end at a line end).
    fn end_item(&mut self) -> FormatResult<()>;
    fn remaining(&self) -> usize;
    fn error(&self, message: String) -> FormatError;
}

struct BinaryReader<'a> {
    bytes: &'a [u8],
    offset: usize,
    big_endian: bool,
    path: &'a Path,
}

impl BodyReader for BinaryReader<'_> {
    fn scalar(&mut self, ty: Scalar) -> FormatResult<f64> {
        let size = ty.size();
        let Some(raw) = self.bytes.get(self.offset..self.offset + size) else {
            return Err(self.error("file ends in the middle of the PLY body".into()));
        };
        let mut b = [0u8; 8];
        b[..size].copy_from_slice(raw);
        if self.big_endian {
            b[..size].reverse();
        }
        self.offset += size;
        Ok(match ty {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(b),
        })
    }

    fn end_item(&mut self) -> FormatResult<()> {
        Ok(())
    }

    fn remaining(&self) -> usize {
        self.bytes.len().saturating_sub(self.offset)
    }

    fn error(&self, message: String) -> FormatError {
        FormatError::byte(self.path, self.offset, message)
    }
}

struct AsciiReader<'a> {
    bytes: &'a [u8],
    offset: usize,
    line: usize,
    path: &'a Path,
}

impl AsciiReader<'_> {
    fn skip_blank(&mut self, cross_lines: bool) {
        while let Some(&b) = self.bytes.get(self.offset) {
            if b == b'\n' {
                if !cross_lines {
                    return;
                }
                self.line += 1;
            } else if !b.is_ascii_whitespace() {
                return;
            }
            self.offset += 1;
        }
    }
}

impl BodyReader for AsciiReader<'_> {
    fn scalar(&mut self, ty: Scalar) -> FormatResult<f64> {
        self.skip_blank(false);
        let start = self.offset;
        while self
            .bytes
            .get(self.offset)
            .is_some_and(|b| !b.is_ascii_whitespace())
        {
            self.offset += 1;
        }
        let token = &self.bytes[start..self.offset];
        if token.is_empty() {
            return Err(self.error("line ends before all properties of the item".into()));
        }
        // Straight from the bytes, correctly rounded as `str::parse` is.
        let value: f64 = lexical_core::parse(token)
            .map_err(|_| self.error(format!("{} is not a number", quoted(token))))?;
        if ty.is_integer() && value.fract() != 0.0 {
            return Err(self.error(format!("{} is not an integer", quoted(token))));
        }
        Ok(value)
    }

    fn end_item(&mut self) -> FormatResult<()> {
        self.skip_blank(false);
        match self.bytes.get(self.offset) {
            None => Ok(()),
            Some(b'\n') => {
                self.offset += 1;
                self.line += 1;
                Ok(())
            }
            Some(_) => {
                Err(self.error("more values on the line than the element has properties".into()))
            }
        }
    }

    fn remaining(&self) -> usize {
        self.bytes.len().saturating_sub(self.offset)
    }

    fn error(&self, message: String) -> FormatError {
        FormatError::line(self.path, self.line, message)
    }
}

/// Reads a PLY file's bytes. `path` is only used in error messages.
pub fn read_ply(bytes: &[u8], path: &Path) -> FormatResult<Mesh> {
    let header = parse_header(bytes, path)?;
    match header.encoding {
        PlyEncoding::Ascii => {
            let mut reader = AsciiReader {
                bytes,
                offset: header.body_start,
                line: header.body_first_line,
                path,
            };
            read_body(&header, &mut reader, path)
        }
        encoding => {
            let mut reader = BinaryReader {
                bytes,
                offset: header.body_start,
                big_endian: encoding == PlyEncoding::BinaryBigEndian,
                path,
            };
            read_body(&header, &mut reader, path)
        }
    }
}

fn to_index(value: f64, vertex_limit: usize, reader: &dyn BodyReader) -> FormatResult<u32> {
    if value < 0.0 || value >= vertex_limit as f64 || value > u32::MAX as f64 {
        return Err(reader.error(format!("vertex index {value} is out of range")));
    }
    Ok(value as u32)
}

fn read_body(header: &Header, reader: &mut dyn BodyReader, path: &Path) -> FormatResult<Mesh> {
    let mut positions: Vec<Vec3> = Vec::new();
    let mut normals: Vec<Vec3> = Vec::new();
    let mut vertex_uvs: Vec<Vec2> = Vec::new();
    let mut face_offsets = vec![0u32];
    let mut corner_positions: Vec<u32> = Vec::new();
    let mut corner_uvs: Vec<Vec2> = Vec::new();
    let mut faces_with_texcoord = 0usize;
    let mut vertex_count_declared = None;
    let mut have_faces = false;
    for element in &header.elements {
        let capacity_bound = reader.remaining() / element.min_item_size(header.encoding);
        if element.count > capacity_bound {
            return Err(FormatError::line(
                path,
                element.line,
                format!(
                    "element {:?} declares {} items but the rest of the file can hold at most {}",
                    element.name, element.count, capacity_bound
                ),
            ));
        }
        let is_vertex = element.name == "vertex" && vertex_count_declared.is_none();
        let is_face = element.name == "face" && !have_faces;
        let xyz = [
            element.find(&["x"]),
            element.find(&["y"]),
            element.find(&["z"]),
        ];
        let nxyz = [
            element.find(&["nx"]),
            element.find(&["ny"]),
            element.find(&["nz"]),
        ];
        let uv = [
            element.find(&["u", "s", "texture_u", "texture_s"]),
            element.find(&["v", "t", "texture_v", "texture_t"]),
        ];
        let indices_property = element.find(&["vertex_indices", "vertex_index"]);
        let texcoord_property = element.find(&["texcoord"]);
        if is_vertex {
            if xyz.iter().any(Option::is_none) {
                return Err(FormatError::line(
                    path,
                    element.line,
                    "element vertex has no x, y and z properties",
                ));
            }
            vertex_count_declared = Some(element.count);
            positions.reserve(element.count);
        }
        if is_face {
            if indices_property.is_none() {
                return Err(FormatError::line(
                    path,
                    element.line,
                    "element face has no vertex_indices list",
                ));
            }
            have_faces = true;
        }
        let has_normals = is_vertex && nxyz.iter().all(Option::is_some);
        let has_uvs = is_vertex && uv.iter().all(Option::is_some);
        let mut scalars = vec![0.0f64; element.properties.len()];
        let vertex_limit = vertex_count_declared.unwrap_or(0);
        for _ in 0..element.count {
            let mut texcoord_found = false;
            let face_start = corner_positions.len();
            for (pi, property) in element.properties.iter().enumerate() {
                match property.kind {
                    PropertyKind::Scalar(ty) => scalars[pi] = reader.scalar(ty)?,
                    PropertyKind::List { count, item } => {
                        let n = reader.scalar(count)?;
                        if n < 0.0 {
                            return Err(reader.error(format!("negative list length {n}")));
                        }
                        let n = n as usize;
                        let min_size = match header.encoding {
                            PlyEncoding::Ascii => 2,
                            _ => item.size(),
                        };
                        if n > reader.remaining() / min_size {
                            return Err(reader.error(format!(
                                "list {:?} declares {n} items but the rest of the file cannot hold them",
                                property.name
                            )));
                        }
                        if is_face && Some(pi) == indices_property {
                            for _ in 0..n {
                                let v = reader.scalar(item)?;
                                corner_positions.push(to_index(v, vertex_limit, reader)?);
                            }
                        } else if is_face && Some(pi) == texcoord_property {
                            let mut values = Vec::with_capacity(n);
                            for _ in 0..n {
                                values.push(reader.scalar(item)? as f32);
                            }
                            if !n.is_multiple_of(2) {
                                return Err(reader.error("texcoord list has an odd length".into()));
                            }
                            corner_uvs.extend(values.chunks(2).map(|c| Vec2::new(c[0], c[1])));
                            texcoord_found = true;
                        } else {
                            for _ in 0..n {
                                reader.scalar(item)?;
                            }
                        }
                    }
                }
            }
            reader.end_item()?;
            if is_vertex {
                let get = |i: Option<usize>| i.map_or(0.0, |i| scalars[i] as f32);
                let p = Vec3::new(get(xyz[0]), get(xyz[1]), get(xyz[2]));
                if !p.is_finite() {
                    return Err(reader.error(format!("vertex {} is not finite", positions.len())));
                }
                positions.push(p);
                if has_normals {
                    normals.push(Vec3::new(get(nxyz[0]), get(nxyz[1]), get(nxyz[2])));
                }
                if has_uvs {
                    vertex_uvs.push(Vec2::new(get(uv[0]), get(uv[1])));
                }
            }
            if is_face {
                let corners = corner_positions.len() - face_start;
                if corners < 3 {
                    return Err(reader.error(format!(
                        "face {} has {corners} corners; a face needs at least 3",
                        face_offsets.len() - 1
                    )));
                }
                if texcoord_found {
                    if corner_uvs.len() != corner_positions.len() {
                        return Err(
                            reader.error("texcoord list length does not match the face".into())
                        );
                    }
                    faces_with_texcoord += 1;
                }
                face_offsets.push(corner_positions.len() as u32);
            }
        }
    }
    let face_count = face_offsets.len() - 1;
    let uvs = if face_count > 0 && faces_with_texcoord == face_count {
        Some(CornerAttribute {
            values: corner_uvs,
            indices: (0..corner_positions.len() as u32).collect(),
        })
    } else if !vertex_uvs.is_empty() {
        Some(CornerAttribute::per_vertex(vertex_uvs, &corner_positions))
    } else {
        None
    };
    let normals =
        (!normals.is_empty()).then(|| CornerAttribute::per_vertex(normals, &corner_positions));
    Mesh::new(MeshParts {
        positions,
        face_offsets,
        corner_positions,
        uvs,
        normals,
        unit: header.unit,
        ..Default::default()
    })
    .map_err(|e| FormatError::mesh(path, e))
}

/// The value of each vertex when every corner of that vertex has the same
/// value, else `None` (the attribute has seams and must stay per corner).
/// Vertices no face uses get `T::default()`.
fn per_vertex<T: Copy + PartialEq + Default>(
    attr: &CornerAttribute<T>,
    corner_positions: &[u32],
    vertex_count: usize,
) -> Option<Vec<T>> {
    let mut out: Vec<Option<T>> = vec![None; vertex_count];
    for (c, &v) in corner_positions.iter().enumerate() {
        let value = attr.values[attr.indices[c] as usize];
        match &mut out[v as usize] {
            Some(existing) if *existing != value => return None,
            slot => *slot = Some(value),
        }
    }
    Some(out.into_iter().map(Option::unwrap_or_default).collect())
}

/// Writes `mesh` as PLY with `positions` in place of the mesh's own.
///
/// Normals are written per vertex when the mesh has one normal per vertex;
/// texture coordinates per vertex (`s`, `t`) when they have no seams, else as
/// a per-face `texcoord` list (the MeshLab convention).
pub fn write_ply_with_positions(
    mesh: &Mesh,
    positions: &[Vec3],
    encoding: PlyEncoding,
    out: &mut dyn Write,
    path: &Path,
) -> FormatResult<()> {
    FormatError::check_positions(mesh, positions, path)?;
    let corners = mesh.corner_positions();
    let n = mesh.vertex_count();
    let normals = mesh.normals().and_then(|a| per_vertex(a, corners, n));
    let vertex_uvs = mesh.uvs().and_then(|a| per_vertex(a, corners, n));
    let corner_uvs = if vertex_uvs.is_none() {
        mesh.uvs()
    } else {
        None
    };
    let max_face = mesh.faces().map(<[u32]>::len).max().unwrap_or(3);
    let (count_type, count_size) = if max_face <= u8::MAX as usize {
        ("uchar", 1)
    } else {
        ("uint", 4)
    };
    let mut h = String::new();
    use std::fmt::Write as _;
    let _ = writeln!(h, "ply");
    let _ = writeln!(
        h,
        "format {} 1.0",
        match encoding {
            PlyEncoding::Ascii => "ascii",
            PlyEncoding::BinaryLittleEndian => "binary_little_endian",
            PlyEncoding::BinaryBigEndian => "binary_big_endian",
        }
    );
    let _ = writeln!(
        h,
        "comment written by movemap {}",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(h, "comment movemap unit={}", mesh.unit());
    let _ = writeln!(h, "element vertex {n}");
    for p in ["x", "y", "z"] {
        let _ = writeln!(h, "property float {p}");
    }
    if normals.is_some() {
        for p in ["nx", "ny", "nz"] {
            let _ = writeln!(h, "property float {p}");
        }
    }
    if vertex_uvs.is_some() {
        for p in ["s", "t"] {
            let _ = writeln!(h, "property float {p}");
        }
    }
    let _ = writeln!(h, "element face {}", mesh.face_count());
    let _ = writeln!(h, "property list {count_type} uint vertex_indices");
    if corner_uvs.is_some() {
        let _ = writeln!(h, "property list {count_type} float texcoord");
    }
    let _ = writeln!(h, "end_header");
    let io = |e| FormatError::io(path, e);
    out.write_all(h.as_bytes()).map_err(io)?;

    let mut body: Vec<u8> = Vec::with_capacity(n * 32 + mesh.corner_count() * 8);
    let big = encoding == PlyEncoding::BinaryBigEndian;
    let put_f32 = |body: &mut Vec<u8>, v: f32| {
        body.extend_from_slice(&if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        })
    };
    let put_u32 = |body: &mut Vec<u8>, v: u32| {
        body.extend_from_slice(&if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        })
    };
    let put_count = |body: &mut Vec<u8>, v: usize| {
        if count_size == 1 {
            body.push(v as u8);
        } else {
            put_u32(body, v as u32);
        }
    };
    for (i, p) in positions.iter().enumerate() {
        let mut values: Vec<f32> = vec![p.x, p.y, p.z];
        if let Some(nv) = &normals {
            values.extend_from_slice(&nv[i].to_array());
        }
        if let Some(uv) = &vertex_uvs {
            values.extend_from_slice(&uv[i].to_array());
        }
        if encoding == PlyEncoding::Ascii {
            let line: Vec<String> = values.iter().map(f32::to_string).collect();
            body.extend_from_slice(line.join(" ").as_bytes());
            body.push(b'\n');
        } else {
            for v in values {
                put_f32(&mut body, v);
            }
        }
    }
    for w in mesh.face_offsets().windows(2) {
        let range = w[0] as usize..w[1] as usize;
        let face = &corners[range.clone()];
        if encoding == PlyEncoding::Ascii {
            let mut line = face.len().to_string();
            for v in face {
                line.push(' ');
                line.push_str(&v.to_string());
            }
            if let Some(uvs) = corner_uvs {
                line.push_str(&format!(" {}", face.len() * 2));
                for c in range {
                    let t = uvs.values[uvs.indices[c] as usize];
                    line.push_str(&format!(" {} {}", t.x, t.y));
                }
            }
            body.extend_from_slice(line.as_bytes());
            body.push(b'\n');
        } else {
            put_count(&mut body, face.len());
            for &v in face {
                put_u32(&mut body, v);
            }
            if let Some(uvs) = corner_uvs {
                put_count(&mut body, face.len() * 2);
                for c in range {
                    let t = uvs.values[uvs.indices[c] as usize];
                    put_f32(&mut body, t.x);
                    put_f32(&mut body, t.y);
                }
            }
        }
        if body.len() > 1 << 20 {
            out.write_all(&body).map_err(io)?;
            body.clear();
        }
    }
    out.write_all(&body).map_err(io)?;
    Ok(())
}

/// Writes `mesh` as PLY (its base shape; morph targets are not stored).
pub fn write_ply(
    mesh: &Mesh,
    encoding: PlyEncoding,
    out: &mut dyn Write,
    path: &Path,
) -> FormatResult<()> {
    write_ply_with_positions(mesh, mesh.positions(), encoding, out, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASCII: &str = "ply\nformat ascii 1.0\ncomment movemap unit=mm\nelement vertex 4\n\
        property float x\nproperty float y\nproperty float z\nproperty uchar red\n\
        element face 1\nproperty list uchar int vertex_indices\nproperty int flags\n\
        element edge 1\nproperty int a\nproperty int b\nend_header\n\
        0 0 0 255\n1 0 0 0\n1 1 0 0\n0 1 0 0\n4 0 1 2 3 7\n0 1\n";

    fn read(bytes: &[u8]) -> FormatResult<Mesh> {
        read_ply(bytes, Path::new("t.ply"))
    }

    #[test]
    fn ascii_with_extra_properties_and_elements() {
        let mesh = read(ASCII.as_bytes()).expect("valid");
        assert_eq!(mesh.vertex_count(), 4);
        assert_eq!(mesh.face(0), Some(&[0, 1, 2, 3][..]));
        assert_eq!(mesh.unit(), LengthUnit::Millimetre);
    }

    #[test]
    fn every_encoding_round_trips() {
        let mesh = read(ASCII.as_bytes()).expect("valid");
        for encoding in [
            PlyEncoding::Ascii,
            PlyEncoding::BinaryLittleEndian,
            PlyEncoding::BinaryBigEndian,
        ] {
            let mut out = Vec::new();
            write_ply(&mesh, encoding, &mut out, Path::new("t.ply")).expect("write");
            assert_eq!(read(&out).expect("read back"), mesh, "{encoding:?}");
        }
    }

    #[test]
    fn seamed_uvs_use_texcoord_lists() {
        let mut parts = read(ASCII.as_bytes()).expect("valid").into_parts();
        parts.face_offsets = vec![0, 3, 6];
        parts.corner_positions = vec![0, 1, 2, 0, 2, 3];
        parts.uvs = Some(CornerAttribute {
            values: (0..6).map(|i| Vec2::new(i as f32, 0.5)).collect(),
            indices: (0..6).collect(),
        });
        let mesh = Mesh::new(parts).expect("valid");
        for encoding in [PlyEncoding::Ascii, PlyEncoding::BinaryBigEndian] {
            let mut out = Vec::new();
            write_ply(&mesh, encoding, &mut out, Path::new("t.ply")).expect("write");
            assert_eq!(read(&out).expect("read back"), mesh);
        }
    }

    #[test]
    fn huge_counts_are_refused_before_allocating() {
        let text = "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n\
                    property float x\nproperty float y\nproperty float z\nend_header\n";
        let err = read(text.as_bytes()).expect_err("too many");
        assert!(err.to_string().contains("at most 0"), "{err}");
        let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
            property float y\nproperty float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n"
            .to_vec();
        bytes.extend(std::iter::repeat_n(0u8, 36));
        bytes.extend_from_slice(&u32::MAX.to_le_bytes());
        let err = read(&bytes).expect_err("list too long");
        assert!(err.to_string().contains("cannot hold"), "{err}");
    }

    #[test]
    fn errors_name_line_or_byte() {
        let truncated = &ASCII.as_bytes()[..ASCII.len() - 12];
        let err = read(truncated).expect_err("truncated");
        assert!(matches!(err, FormatError::Line { .. }), "{err}");
        let bad_index = ASCII.replace("4 0 1 2 3 7", "4 0 1 2 9 7");
        let err = read(bad_index.as_bytes()).expect_err("bad index");
        assert!(
            err.to_string().contains("t.ply:20: vertex index 9"),
            "{err}"
        );
        let mut out = Vec::new();
        let mesh = read(ASCII.as_bytes()).expect("valid");
        write_ply(
            &mesh,
            PlyEncoding::BinaryLittleEndian,
            &mut out,
            Path::new("t.ply"),
        )
        .expect("write");
        out.truncate(out.len() - 3);
        let err = read(&out).expect_err("truncated binary");
        assert!(matches!(err, FormatError::Byte { .. }), "{err}");
        assert!(read(b"plx\n").is_err());
    }
}
