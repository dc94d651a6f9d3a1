//! Movement maps as one OpenEXR file.
//!
//! The first part, in OpenEXR's layer convention: channels `<name>.X`,
//! `<name>.Y`, `<name>.Z` per map channel (displacement in model units;
//! half or full float, see [`Precision`]), plus `mask` (float32, 1 where the
//! neutral surface covers the pixel, else 0) and `depth` (float32, model z
//! of the neutral front surface, 0 where uncovered), and, in files from
//! `movemap build-maps`, `lines` (half, 1 on and beside the lines where the
//! maps jump, found with the header's `lines` guard and jump, so that a rig
//! need not look for them). A string
//! attribute `movemap` holds JSON:
//! `{"version":1,"pixel_from_model":[[a,b,c],[d,e,f]],"unit":"cm","size_px":[w,h],"channels":[…],"source":…}`
//! with pixel = A·(x, y, 1) (pixel space: origin top-left, y down, centres
//! at +0.5). Row 0 of the image is the top row. Compression: RLE scan
//! lines. Files are written and read a batch of lines at a time through the
//! `exr` crate's block API (`exr_parts`), never as a whole image in memory;
//! readers take any sample type, scan lines or tiles and any compression
//! the crate reads.
//! The display window is the whole map; the data window is the box of the
//! pixels where anything is not zero (readers place it in the frame, zero
//! outside, as OpenEXR prescribes; files with a full data window read the
//! same).
//!
//! Optionally two more parts carry the reference's own mesh for the 3D
//! surface lookup, laid out so that Blender 5.0 opens the file (it crashes
//! on a multi-part file whose later part is wider or taller than part 0, or
//! has a channel named `A` in a layer of its own): `reference` holds the
//! vertices in reading order, W to a row, W × H to a page, W and H no larger
//! than part 0's window; channels `p<page>.r<row>.X|Y|Z` (float32), row 0
//! the neutral positions, row 1 + c channel c's per-vertex displacements.
//! `triangles` holds the triangles the same way, channels
//! `p<page>.c0|c1|c2` (the corners' vertices, uint32). Each has a
//! string attribute `movemapLayout`, `{"layout":2,"count":N,"rows":R}`; the
//! pixels past the N-th are zero. Files of the first layout (no attribute:
//! `reference` N wide and R tall with channels `X`, `Y`, `Z`; `triangles`
//! one row with `A`, `B`, `C`) are still read. Readers that only know the
//! maps read the first part.

use std::io::Cursor;
use std::path::Path;

use exr::meta::attribute::SampleType;
use exr::meta::MetaData;
use exr::prelude::*;
use movemap_core::glam::Vec3;
use movemap_core::maps::{VectorTiles, TILE_PX};
use movemap_core::rig::{LinePixels, ReferenceMesh};
use movemap_core::{LengthUnit, MapChannel, MapFrame, MovementMaps};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::exr_parts::{self, ChannelOut, Fill, Group, LineIn, PartOut};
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
    /// What the `lines` channel was found with, where the file has one
    /// (the pixels where the maps jump, [`movemap_core::rig::LinePixels`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lines: Option<LinesHeader>,
}

/// How the line pixels stored in a maps file were found.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct LinesHeader {
    /// The guard's width, pixels.
    pub guard_px: u32,
    /// The jump, as a share of a channel's largest displacement.
    pub jump: f32,
}

/// The channel of line pixels (1 on a line, else 0).
const LINES_CHANNEL: &str = "lines";

impl MapsHeader {
    /// Whether these maps were warped onto a target by `movemap align`
    /// (`source.kind` = `"warped"`, or, in files of earlier versions, a
    /// `source.reference_maps`): they live in a target's frame and cannot
    /// serve as a reference's maps.
    pub fn is_warped(&self) -> bool {
        self.source.get("kind").and_then(|k| k.as_str()) == Some("warped")
            || self.source.get("reference_maps").is_some()
    }
}

/// Reads maps that must be a reference's own (from `movemap build-maps`),
/// refusing maps warped onto a target by `movemap align`.
pub fn read_reference_maps_exr(path: &Path) -> FormatResult<(MovementMaps, MapsHeader)> {
    let (maps, header) = read_maps_exr(path)?;
    refuse_warped(&header, path)?;
    Ok((maps, header))
}

/// [`read_reference_maps_exr`] with the reference's own mesh where the
/// file has it ([`read_maps_exr_with_reference`]), decoding the file once.
pub fn read_reference_maps_exr_with_mesh(
    path: &Path,
) -> FormatResult<(MovementMaps, MapsHeader, Option<ReferenceMesh>)> {
    let (maps, header, mesh) = read_maps_exr_with_reference(path)?;
    refuse_warped(&header, path)?;
    Ok((maps, header, mesh))
}

fn refuse_warped(header: &MapsHeader, path: &Path) -> FormatResult<()> {
    if header.is_warped() {
        return Err(FormatError::item(
            path,
            "header",
            "these maps are warped onto a target (made by `movemap align`); give the reference's maps from `movemap build-maps`",
        ));
    }
    Ok(())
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

/// How the displacement channels of a maps file are stored.
///
/// `Half` (the default) stores each component as a 16-bit float: a relative
/// error of at most 2⁻¹¹ (0.049 %) of the component (below 6.1·10⁻⁵ model
/// units, an absolute error of at most 3·10⁻⁸), half the bytes to write and
/// read. `Float` stores them exactly. The mask, the depth and the
/// reference's parts are always 32-bit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    /// 16-bit float displacements.
    #[default]
    Half,
    /// 32-bit float displacements, exact.
    Float,
}

impl Precision {
    fn sample_type(self) -> SampleType {
        match self {
            Precision::Half => SampleType::F16,
            Precision::Float => SampleType::F32,
        }
    }
}

/// Encodes maps as OpenEXR bytes (displacements in half precision, see
/// [`Precision`]). `source` goes into the header's `source`.
pub fn encode_maps_exr(
    maps: &MovementMaps,
    source: serde_json::Value,
    path: &Path,
) -> FormatResult<Vec<u8>> {
    encode_maps_exr_with(maps, None, source, Precision::default(), path)
}

/// [`encode_maps_exr`] with, optionally, the reference's own mesh in two
/// more parts (see the module docs).
pub fn encode_maps_exr_with_reference(
    maps: &MovementMaps,
    reference: Option<&ReferenceMesh>,
    source: serde_json::Value,
    path: &Path,
) -> FormatResult<Vec<u8>> {
    encode_maps_exr_with(maps, reference, source, Precision::default(), path)
}

/// [`encode_maps_exr_with_reference`] with the displacements stored at
/// `precision`.
pub fn encode_maps_exr_with(
    maps: &MovementMaps,
    reference: Option<&ReferenceMesh>,
    source: serde_json::Value,
    precision: Precision,
    path: &Path,
) -> FormatResult<Vec<u8>> {
    check_for_writing(maps, reference, path)?;
    let mut bytes = Cursor::new(Vec::new());
    write_maps_to(&mut bytes, maps, reference, source, precision, path)?;
    Ok(bytes.into_inner())
}

/// RLE scan lines: lossless, read by every OpenEXR reader, and the fastest
/// of the crate's codecs to write and read (measured on 86 ICT channels:
/// RLE 166 ms to write and 60 ms to read for 28 MB at half precision;
/// ZIP 500 / 81 ms for 18 MB; PIZ 330 / 290 ms; uncompressed 105 / 68 ms
/// for 82 MB).
const COMPRESSION: Compression = Compression::RLE;

/// What a scan of the maps finds: the smallest rectangle `(x, y, width,
/// height)` holding every pixel where the mask, the depth or any channel is
/// not zero (one pixel at the origin where nothing is), and the largest
/// magnitude of a displacement component.
struct Scan {
    window: (usize, usize, usize, usize),
    largest: f32,
}

/// Columns `first..last + 1` and rows set in a plane, as `(x0, y0, x1, y1)`.
type Bounds = (usize, usize, usize, usize);

const NO_BOUNDS: Bounds = (usize::MAX, usize::MAX, 0, 0);

fn union(a: Bounds, b: Bounds) -> Bounds {
    (a.0.min(b.0), a.1.min(b.1), a.2.max(b.2), a.3.max(b.3))
}

/// The bounds of the pixels set in a plane of rows `w` wide, scanned row by
/// row for its first and last pixel set.
fn bounds_of<T>(values: &[T], w: usize, set: impl Fn(&T) -> bool) -> Bounds {
    let mut b = NO_BOUNDS;
    for (y, row) in values.chunks(w).enumerate() {
        if let Some(first) = row.iter().position(&set) {
            let last = row.iter().rposition(&set).unwrap_or(first);
            b = union(b, (first, y, last + 1, y + 1));
        }
    }
    b
}

/// The bounds of a channel's moving pixels and the bits of its largest
/// component magnitude (the bits of a finite non-negative float order as
/// the float does), over its stored tiles only.
fn scan_channel(displacement: &VectorTiles) -> (Bounds, u32) {
    let mut b = NO_BOUNDS;
    let mut largest = 0u32;
    for ([x0, y0], tile) in displacement.moving_tiles() {
        for (k, v) in tile.iter().enumerate() {
            let bits: [u32; 3] = bytemuck::cast(*v);
            let m = bits.iter().fold(0u32, |m, &v| m.max(v & 0x7fff_ffff));
            if m != 0 {
                largest = largest.max(m);
                let (x, y) = (x0 + k % TILE_PX, y0 + k / TILE_PX);
                b = union(b, (x, y, x + 1, y + 1));
            }
        }
    }
    (b, largest)
}

fn scan(maps: &MovementMaps, lines: Option<&LinePixels>) -> Scan {
    let w = (maps.frame.size_px[0] as usize).max(1);
    let (channels, largest) = maps
        .channels
        .par_iter()
        .map(|c| scan_channel(&c.displacement))
        .reduce(|| (NO_BOUNDS, 0), |a, b| (union(a.0, b.0), a.1.max(b.1)));
    let mut b = union(
        channels,
        union(
            bounds_of(&maps.covered, w, |c| *c),
            bounds_of(&maps.depth, w, |d| *d != 0.0),
        ),
    );
    if let Some(lines) = lines {
        b = union(b, bounds_of(&lines.pixels, w, |on| *on));
    }
    Scan {
        window: if b.2 <= b.0 {
            (0, 0, 1, 1)
        } else {
            (b.0, b.1, b.2 - b.0, b.3 - b.1)
        },
        largest: f32::from_bits(largest),
    }
}

/// The attribute of the reference's parts that says how they are laid out.
const LAYOUT_ATTRIBUTE: &str = "movemapLayout";

/// How a part holding `count` items (vertices, triangles) is laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
struct PartLayout {
    /// 2: items in reading order, `width` to a row, a page of
    /// `width × height` per channel set.
    layout: u32,
    /// Items held.
    count: usize,
    /// Rows of vectors per item (reference: 1 + channels; triangles: 1).
    rows: usize,
}

/// Width, height and pages of a part holding `count` items no wider than
/// `width_px` and no taller than `height_px`.
fn tiling(count: usize, width_px: usize, height_px: usize) -> (usize, usize, usize) {
    let w = width_px.min(count).max(1);
    let h = count.div_ceil(w).clamp(1, height_px.max(1));
    (w, h, count.div_ceil(w * h).max(1))
}

/// Part 0's window grown to the whole frame where a reference of
/// `largest` items would need more than one page in the window itself
/// (tiny maps, or maps that are almost all zero).
fn window_for_reference(
    window: (usize, usize, usize, usize),
    size_px: [u32; 2],
    largest: usize,
) -> (usize, usize, usize, usize) {
    let (_, _, ww, wh) = window;
    if ww * wh >= largest {
        window
    } else {
        (0, 0, size_px[0] as usize, size_px[1] as usize)
    }
}

/// The values of a tiled part, by item, row and the index of the name.
enum TiledValues<'a> {
    Float(&'a (dyn Fn(usize, usize, usize) -> f32 + Sync)),
    Uint(&'a (dyn Fn(usize, usize, usize) -> u32 + Sync)),
}

/// A part of `count` items in the tiled layout: the value of (item, row,
/// k) for the k-th of `names` (one per row set, `p<page>.r<row>.<name>` or,
/// with one row, `p<page>.<name>`), zero past the last item.
fn tiled_part<'a>(
    part_name: &str,
    count: usize,
    rows: usize,
    names: &[&str],
    window: (usize, usize),
    values: TiledValues<'a>,
) -> PartOut<'a> {
    let (w, h, pages) = tiling(count, window.0, window.1);
    let cap = w * h;
    let mut channels = Vec::with_capacity(pages * rows * names.len());
    for page in 0..pages {
        for row in 0..rows {
            for (k, name) in names.iter().enumerate() {
                let name = if rows == 1 {
                    format!("p{page}.{name}")
                } else {
                    format!("p{page}.r{row}.{name}")
                };
                // Items of line y of this page.
                let items = move |y: usize| {
                    let first = page * cap + y * w;
                    first..(first + w).min(count.max(first))
                };
                let (sample_type, fill) = match values {
                    TiledValues::Float(value) => (
                        SampleType::F32,
                        Fill::Float(Box::new(move |y, line: &mut [f32]| {
                            line.fill(0.0);
                            for (o, item) in line.iter_mut().zip(items(y)) {
                                *o = value(item, row, k);
                            }
                        })),
                    ),
                    TiledValues::Uint(value) => (
                        SampleType::U32,
                        Fill::Uint(Box::new(move |y, line: &mut [u32]| {
                            line.fill(0);
                            for (o, item) in line.iter_mut().zip(items(y)) {
                                *o = value(item, row, k);
                            }
                        })),
                    ),
                };
                channels.push(ChannelOut {
                    name,
                    sample_type,
                    fill,
                });
            }
        }
    }
    let mut attributes = LayerAttributes::named(part_name);
    let layout = PartLayout {
        layout: 2,
        count,
        rows,
    };
    attributes.other.insert(
        Text::from(LAYOUT_ATTRIBUTE),
        AttributeValue::Text(Text::new_or_panic(ascii_json(&layout))),
    );
    PartOut {
        attributes,
        size: (w, h),
        channels,
    }
}

/// `precision`, or `Float` where a displacement component of magnitude
/// `largest` is beyond what half precision holds (65504 model units).
fn precision_for(largest: f32, precision: Precision) -> Precision {
    if largest.is_nan() || largest > f32::from(half::f16::MAX) {
        Precision::Float
    } else {
        precision
    }
}

/// Checks maps (and the reference) before anything is written.
fn check_for_writing(
    maps: &MovementMaps,
    reference: Option<&ReferenceMesh>,
    path: &Path,
) -> FormatResult<()> {
    let pixels = maps.frame.pixel_count();
    for channel in &maps.channels {
        check_channel_name(&channel.name, path)?;
        if channel.displacement.size_px() != maps.frame.size_px {
            return Err(FormatError::item(
                path,
                format!("channel {:?}", channel.name),
                "wrong pixel count",
            ));
        }
    }
    if maps.covered.len() != pixels || maps.depth.len() != pixels {
        return Err(FormatError::item(path, "mask", "wrong pixel count"));
    }
    if let Some(reference) = reference {
        let n = reference.positions().len();
        if n == 0 || reference.triangles().is_empty() {
            return Err(FormatError::item(path, "reference", "an empty mesh"));
        }
        if reference.deltas().len() != maps.channels.len()
            || reference.deltas().iter().any(|d| d.len() != n)
        {
            return Err(FormatError::item(
                path,
                "reference",
                "needs one displacement per vertex for every channel",
            ));
        }
    }
    Ok(())
}

/// Writes the maps file (see the module docs) to `out`; the maps and the
/// reference passed [`check_for_writing`].
fn write_maps_to(
    out: impl std::io::Write + std::io::Seek + Send,
    maps: &MovementMaps,
    reference: Option<&ReferenceMesh>,
    source: serde_json::Value,
    precision: Precision,
    path: &Path,
) -> FormatResult<()> {
    // Line pixels found on these maps' frame go with them.
    let lines = maps
        .lines
        .as_deref()
        .filter(|l| l.pixels.len() == maps.covered.len());
    let scan = scan(maps, lines);
    let precision = precision_for(scan.largest, precision);
    let [w, h] = maps.frame.size_px.map(|v| v as usize);
    let header = MapsHeader {
        version: 1,
        pixel_from_model: maps.frame.pixel_from_model,
        unit: maps.frame.unit.symbol().to_string(),
        size_px: maps.frame.size_px,
        channels: maps.channels.iter().map(|c| c.name.clone()).collect(),
        source,
        lines: lines.map(|l| LinesHeader {
            guard_px: l.guard_px,
            jump: l.jump,
        }),
    };
    // The data window: the pixels where anything is not zero (the face; a
    // reader places the window in the full frame, the display window).
    let mut window = scan.window;
    if let Some(reference) = reference {
        let largest = reference.positions().len().max(reference.triangles().len());
        window = window_for_reference(window, maps.frame.size_px, largest);
    }
    let (x0, y0, ww, wh) = window;
    // The reference's vector rows: positions, then each channel's deltas.
    let rows: Vec<&[Vec3]> = reference
        .iter()
        .flat_map(|r| std::iter::once(r.positions()).chain(r.deltas().iter().map(Vec::as_slice)))
        .collect();
    let vector = |v: usize, row: usize, k: usize| rows[row][v][k];
    let corner = |t: usize, _row: usize, k: usize| reference.map_or(0, |r| r.triangles()[t][k]);
    // The frame's pixels of line y of the window.
    let span = move |y: usize| (y0 + y) * w + x0..(y0 + y) * w + x0 + ww;
    let mut channels: Vec<ChannelOut<'_>> = Vec::with_capacity(maps.channels.len() * 3 + 2);
    for channel in &maps.channels {
        for (k, axis) in ["X", "Y", "Z"].into_iter().enumerate() {
            let d = &channel.displacement;
            channels.push(ChannelOut {
                name: format!("{}.{axis}", channel.name),
                sample_type: precision.sample_type(),
                fill: Fill::Float(Box::new(move |y, line: &mut [f32]| {
                    let line = &mut line[..ww];
                    match k {
                        0 => d.row_map_into(y0 + y, x0, line, |v| v.x),
                        1 => d.row_map_into(y0 + y, x0, line, |v| v.y),
                        _ => d.row_map_into(y0 + y, x0, line, |v| v.z),
                    }
                })),
            });
        }
    }
    channels.push(ChannelOut {
        name: "mask".into(),
        sample_type: SampleType::F32,
        fill: Fill::Float(Box::new(move |y, line: &mut [f32]| {
            for (o, &c) in line.iter_mut().zip(&maps.covered[span(y)]) {
                *o = f32::from(u8::from(c));
            }
        })),
    });
    channels.push(ChannelOut {
        name: "depth".into(),
        sample_type: SampleType::F32,
        fill: Fill::Float(Box::new(move |y, line: &mut [f32]| {
            line.copy_from_slice(&maps.depth[span(y)]);
        })),
    });
    if let Some(lines) = lines {
        channels.push(ChannelOut {
            name: LINES_CHANNEL.into(),
            sample_type: SampleType::F16,
            fill: Fill::Float(Box::new(move |y, line: &mut [f32]| {
                for (o, &on) in line.iter_mut().zip(&lines.pixels[span(y)]) {
                    *o = f32::from(u8::from(on));
                }
            })),
        });
    }
    let mut attributes = LayerAttributes::named("movemap");
    attributes.other.insert(
        Text::from(HEADER_ATTRIBUTE),
        AttributeValue::Text(Text::new_or_panic(ascii_json(&header))),
    );
    attributes.layer_position = Vec2(x0 as i32, y0 as i32);
    let mut parts = vec![PartOut {
        attributes,
        size: (ww, wh),
        channels,
    }];
    if let Some(reference) = reference {
        parts.push(tiled_part(
            "reference",
            reference.positions().len(),
            rows.len(),
            &["X", "Y", "Z"],
            (ww, wh),
            TiledValues::Float(&vector),
        ));
        parts.push(tiled_part(
            "triangles",
            reference.triangles().len(),
            1,
            &["c0", "c1", "c2"],
            (ww, wh),
            TiledValues::Uint(&corner),
        ));
    }
    exr_parts::write_parts(out, (w, h), parts, COMPRESSION)
        .map_err(|e| FormatError::item(path, "OpenEXR", e.to_string()))
}

/// Writes maps and the reference's own mesh (see the module docs),
/// atomically, displacements in half precision.
pub fn write_maps_exr_with_reference(
    path: &Path,
    maps: &MovementMaps,
    reference: &ReferenceMesh,
    source: serde_json::Value,
) -> FormatResult<()> {
    write_maps_exr_with(path, maps, Some(reference), source, Precision::default())
}

/// Writes maps, and the reference's own mesh where given, atomically,
/// displacements at `precision`. The file is written as it is encoded (no
/// copy of it in memory).
pub fn write_maps_exr_with(
    path: &Path,
    maps: &MovementMaps,
    reference: Option<&ReferenceMesh>,
    source: serde_json::Value,
    precision: Precision,
) -> FormatResult<()> {
    check_for_writing(maps, reference, path)?;
    let mut file = crate::atomic::AtomicFile::create(path)?;
    write_maps_to(file.out(), maps, reference, source, precision, path)?;
    file.commit()
}

/// The reference mesh stored in a maps file, if it has one.
pub fn read_maps_reference(path: &Path) -> FormatResult<Option<ReferenceMesh>> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    decode_maps_reference(&bytes, path)
}

/// [`read_maps_reference`] from bytes; `path` names the file in errors.
pub fn decode_maps_reference(bytes: &[u8], path: &Path) -> FormatResult<Option<ReferenceMesh>> {
    let meta = meta_of(bytes, path)?;
    reference_in(bytes, &meta, path)
}

/// Reads maps and, where the file has it, the reference's own mesh (see
/// the module docs), decoding the file once.
pub fn read_maps_exr_with_reference(
    path: &Path,
) -> FormatResult<(MovementMaps, MapsHeader, Option<ReferenceMesh>)> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    decode_maps_exr_with_reference(&bytes, path)
}

/// [`read_maps_exr_with_reference`] from bytes; `path` names the file in
/// errors.
pub fn decode_maps_exr_with_reference(
    bytes: &[u8],
    path: &Path,
) -> FormatResult<(MovementMaps, MapsHeader, Option<ReferenceMesh>)> {
    let meta = meta_of(bytes, path)?;
    let (maps, header) = maps_in(bytes, &meta, None, path)?;
    let reference = reference_in(bytes, &meta, path)?;
    Ok((maps, header, reference))
}

/// The headers of the file's parts.
fn meta_of(bytes: &[u8], path: &Path) -> FormatResult<MetaData> {
    let meta = exr_parts::read_meta(bytes).map_err(|e| exr_error(path, e))?;
    if meta.headers.is_empty() {
        return Err(FormatError::item(path, "OpenEXR", "no parts"));
    }
    Ok(meta)
}

fn exr_error(path: &Path, error: exr::error::Error) -> FormatError {
    FormatError::item(path, "OpenEXR", error.to_string())
}

/// The most samples a part of the reference may hold (1 GiB of f32): a
/// header claiming more is refused before anything is allocated.
const MAX_REFERENCE_SAMPLES: usize = 1 << 28;

/// A part's channel, as read.
enum Plane {
    /// Float samples (half ones converted).
    F32(Vec<f32>),
    /// Unsigned samples.
    U32(Vec<u32>),
}

/// A part of the file read whole: its header and its channels by name.
struct PartPlanes<'m> {
    header: &'m exr::meta::header::Header,
    planes: Vec<(String, Plane)>,
}

impl PartPlanes<'_> {
    fn size(&self) -> (usize, usize) {
        (self.header.layer_size.0, self.header.layer_size.1)
    }

    fn plane(&self, name: &str) -> Option<&Plane> {
        self.planes.iter().find(|(n, _)| n == name).map(|(_, p)| p)
    }
}

/// The part named `name`, every channel read into a plane.
fn named_part<'m>(
    bytes: &[u8],
    meta: &'m MetaData,
    name: &str,
    path: &Path,
) -> FormatResult<Option<PartPlanes<'m>>> {
    let Some(index) = meta.headers.iter().position(|h| {
        h.own_attributes
            .layer_name
            .as_ref()
            .is_some_and(|n| n == name)
    }) else {
        return Ok(None);
    };
    let header = &meta.headers[index];
    let (w, h) = (header.layer_size.0, header.layer_size.1);
    let channels = &header.channels.list;
    let samples = w.checked_mul(h).and_then(|a| a.checked_mul(channels.len()));
    if samples.is_none_or(|s| s > MAX_REFERENCE_SAMPLES) {
        return Err(FormatError::item(
            path,
            name,
            format!(
                "{w}×{h} with {} channels: more than the {MAX_REFERENCE_SAMPLES} samples a reference part may hold",
                channels.len()
            ),
        ));
    }
    let mut planes: Vec<(String, Plane)> = channels
        .iter()
        .map(|c| {
            let plane = if c.sample_type == SampleType::U32 {
                Plane::U32(vec![0; w * h])
            } else {
                Plane::F32(vec![0.0; w * h])
            };
            (c.name.to_string(), plane)
        })
        .collect();
    let mut groups: Vec<Group<'_>> = planes
        .iter_mut()
        .enumerate()
        .map(|(c, (_, plane))| Group {
            channels: vec![c],
            sink: Box::new(move |x, y, lines: &[LineIn<'_>]| {
                let start = y * w + x;
                let n = lines[0].len();
                match plane {
                    Plane::F32(values) => lines[0].to_f32(&mut values[start..start + n]),
                    Plane::U32(values) => {
                        lines[0].to_u32(&mut values[start..start + n]);
                    }
                }
            }),
        })
        .collect();
    exr_parts::read_part(bytes, index, &mut groups).map_err(|e| exr_error(path, e))?;
    drop(groups);
    Ok(Some(PartPlanes { header, planes }))
}

/// The floats of a plane, converted where they are unsigned.
fn floats(plane: &Plane) -> std::borrow::Cow<'_, [f32]> {
    match plane {
        Plane::F32(values) => std::borrow::Cow::Borrowed(values),
        Plane::U32(values) => std::borrow::Cow::Owned(values.iter().map(|&v| v as f32).collect()),
    }
}

/// The layout a part of the reference says it has, or `None` for the
/// first layout (no attribute).
fn layout_of(part: &PartPlanes<'_>, name: &str, path: &Path) -> FormatResult<Option<PartLayout>> {
    let bad =
        |message: String| FormatError::item(path, format!("{name} {LAYOUT_ATTRIBUTE}"), message);
    let Some(value) = part
        .header
        .own_attributes
        .other
        .get(&Text::from(LAYOUT_ATTRIBUTE))
    else {
        return Ok(None);
    };
    let AttributeValue::Text(text) = value else {
        return Err(bad("is not text".into()));
    };
    let layout: PartLayout =
        serde_json::from_str(&text.to_string()).map_err(|e| bad(e.to_string()))?;
    if layout.layout != 2 || layout.rows == 0 || layout.count == 0 {
        return Err(bad(format!(
            "layout {}, {} rows of {} items: expected layout 2 with at least one row and item",
            layout.layout, layout.rows, layout.count
        )));
    }
    Ok(Some(layout))
}

/// The columns of a tiled part (see the module docs): for every row and
/// every name, the `layout.count` values in item order, gathered from the
/// pages. Every channel must be there and hold a page; the values are
/// allocated only once they are known to be in the file.
fn tiled_columns<'a, T: Copy + 'a>(
    part: &'a PartPlanes<'_>,
    layout: &PartLayout,
    names: &[&str],
    path: &Path,
    part_name: &str,
    samples: impl Fn(&'a Plane) -> Option<std::borrow::Cow<'a, [T]>>,
) -> FormatResult<Vec<Vec<T>>>
where
    [T]: ToOwned<Owned = Vec<T>>,
{
    let bad = |item: String, message: String| FormatError::item(path, item, message);
    let (w, h) = part.size();
    let cap = w * h;
    let pages = layout.count.div_ceil(cap.max(1));
    let mut columns = Vec::new();
    for row in 0..layout.rows {
        for name in names {
            let mut page_data = Vec::new();
            for page in 0..pages {
                let channel = if layout.rows == 1 {
                    format!("p{page}.{name}")
                } else {
                    format!("p{page}.r{row}.{name}")
                };
                let found = part.plane(&channel).ok_or_else(|| {
                    bad(format!("{part_name} channel {channel}"), "missing".into())
                })?;
                let values = samples(found).ok_or_else(|| {
                    bad(
                        format!("{part_name} channel {channel}"),
                        "has the wrong sample type".into(),
                    )
                })?;
                page_data.push(values);
            }
            columns.push(page_data);
        }
    }
    Ok(columns
        .into_iter()
        .map(|pages| {
            pages
                .iter()
                .flat_map(|p| p.iter().copied())
                .take(layout.count)
                .collect()
        })
        .collect())
}

fn reference_in(bytes: &[u8], meta: &MetaData, path: &Path) -> FormatResult<Option<ReferenceMesh>> {
    let bad = |item: &str, message: String| FormatError::item(path, item, message);
    let has = |name: &str| {
        meta.headers.iter().any(|h| {
            h.own_attributes
                .layer_name
                .as_ref()
                .is_some_and(|n| n == name)
        })
    };
    if !has("reference") || !has("triangles") {
        return Ok(None);
    }
    let header = header_in(
        &meta.headers[0].own_attributes,
        &meta.headers[0].shared_attributes,
        path,
    )?;
    let (Some(reference), Some(triangles)) = (
        named_part(bytes, meta, "reference", path)?,
        named_part(bytes, meta, "triangles", path)?,
    ) else {
        return Ok(None);
    };
    fn channel<'p>(
        part: &'p PartPlanes<'_>,
        name: &str,
        part_name: &str,
        path: &Path,
    ) -> FormatResult<&'p Plane> {
        part.plane(name).ok_or_else(|| {
            FormatError::item(path, format!("{part_name} channel {name}"), "missing")
        })
    }
    let (vectors, n) = match layout_of(&reference, "reference", path)? {
        Some(layout) => {
            let rows = tiled_columns(
                &reference,
                &layout,
                &["X", "Y", "Z"],
                path,
                "reference",
                |c| Some(floats(c)),
            )?;
            let mut vectors = Vec::with_capacity(layout.count * layout.rows);
            for row in rows.chunks_exact(3) {
                vectors
                    .extend((0..layout.count).map(|v| Vec3::new(row[0][v], row[1][v], row[2][v])));
            }
            (vectors, layout.count)
        }
        None => {
            // The first layout: N wide, one row per vector set.
            let (n, rows) = reference.size();
            let [x, y, z] =
                ["X", "Y", "Z"].map(|a| channel(&reference, a, "reference", path).map(floats));
            let (x, y, z) = (x?, y?, z?);
            let vectors: Vec<Vec3> = x
                .iter()
                .zip(y.iter())
                .zip(z.iter())
                .map(|((&x, &y), &z)| Vec3::new(x, y, z))
                .collect();
            if rows < 1 || vectors.len() != n * rows {
                return Err(bad(
                    "reference",
                    format!("{} values for {n}×{rows}", vectors.len()),
                ));
            }
            (vectors, n)
        }
    };
    fn uints(plane: &Plane) -> Option<&[u32]> {
        match plane {
            Plane::U32(v) => Some(v.as_slice()),
            Plane::F32(_) => None,
        }
    }
    let triangles: Vec<[u32; 3]> = match layout_of(&triangles, "triangles", path)? {
        Some(layout) => {
            if layout.rows != 1 {
                return Err(bad(
                    "triangles",
                    format!("{} rows, expected 1", layout.rows),
                ));
            }
            let corners = tiled_columns(
                &triangles,
                &layout,
                &["c0", "c1", "c2"],
                path,
                "triangles",
                |c| uints(c).map(std::borrow::Cow::Borrowed),
            )?;
            (0..layout.count)
                .map(|t| [corners[0][t], corners[1][t], corners[2][t]])
                .collect()
        }
        None => {
            let corners = ["A", "B", "C"].map(|a| {
                channel(&triangles, a, "triangles", path).and_then(|c| {
                    uints(c).ok_or_else(|| bad("triangles", "corners must be uint32".into()))
                })
            });
            let [a, b, c] = corners;
            let (a, b, c) = (a?, b?, c?);
            a.iter()
                .zip(b)
                .zip(c)
                .map(|((&a, &b), &c)| [a, b, c])
                .collect()
        }
    };
    let mut chunks = vectors.chunks_exact(n).map(<[Vec3]>::to_vec);
    let positions = chunks.next().unwrap_or_default();
    ReferenceMesh::new(positions, triangles, header.channels, chunks.collect())
        .map(Some)
        .map_err(|e| bad("reference", e.to_string()))
}

/// Writes maps to an OpenEXR file, atomically, displacements in half
/// precision.
pub fn write_maps_exr(
    path: &Path,
    maps: &MovementMaps,
    source: serde_json::Value,
) -> FormatResult<()> {
    write_maps_exr_with(path, maps, None, source, Precision::default())
}

/// Reads maps written by [`write_maps_exr`] (or any EXR with the same
/// channels and header), with the header. Only the first part is decoded.
pub fn read_maps_exr(path: &Path) -> FormatResult<(MovementMaps, MapsHeader)> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    decode_maps_exr(&bytes, path)
}

/// The JSON header of a maps file, from its first part's attributes (or the
/// file's).
fn header_in(
    layer: &LayerAttributes,
    image: &ImageAttributes,
    path: &Path,
) -> FormatResult<MapsHeader> {
    let bad = |item: &str, message: String| FormatError::item(path, item, message);
    let header_text = layer
        .other
        .get(&Text::from(HEADER_ATTRIBUTE))
        .or_else(|| image.other.get(&Text::from(HEADER_ATTRIBUTE)));
    let Some(AttributeValue::Text(text)) = header_text else {
        return Err(bad(
            "header",
            format!("no `{HEADER_ATTRIBUTE}` string attribute: not a movemap maps file"),
        ));
    };
    serde_json::from_str(&text.to_string()).map_err(|e| {
        bad(
            "header",
            format!("`{HEADER_ATTRIBUTE}` is not valid JSON: {e}"),
        )
    })
}

/// [`read_maps_exr`] from bytes; `path` names the file in errors.
pub fn decode_maps_exr(bytes: &[u8], path: &Path) -> FormatResult<(MovementMaps, MapsHeader)> {
    let meta = meta_of(bytes, path)?;
    maps_in(bytes, &meta, None, path)
}

/// [`read_maps_exr`] of only the channels named in `only` (the others are
/// not decoded), in the file's order; the header still lists every channel.
/// A name the file does not have is an error that lists those it has.
/// A file without stored line pixels (from before they were stored) is
/// read whole: the lines a rig finds belong to all of its channels.
pub fn read_maps_exr_channels(
    path: &Path,
    only: &[String],
) -> FormatResult<(MovementMaps, MapsHeader)> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    let meta = meta_of(&bytes, path)?;
    maps_in(&bytes, &meta, Some(only), path)
}

/// [`read_reference_maps_exr`] of only the channels named in `only`
/// ([`read_maps_exr_channels`]).
pub fn read_reference_maps_exr_channels(
    path: &Path,
    only: &[String],
) -> FormatResult<(MovementMaps, MapsHeader)> {
    let (maps, header) = read_maps_exr_channels(path, only)?;
    refuse_warped(&header, path)?;
    Ok((maps, header))
}

/// A channel of 0/1 flags (mask, lines) read into `out`, a flag set where
/// the sample is above one half; `at(x, y)` is where a run of the part's
/// pixels starts in `out`, runs at most `width` long.
fn flag_group<'a>(
    channel: usize,
    out: &'a mut [bool],
    width: usize,
    at: impl Fn(usize, usize) -> usize + Send + 'a,
) -> Group<'a> {
    let mut line = vec![0.0f32; width];
    Group {
        channels: vec![channel],
        sink: Box::new(move |x, y, lines: &[LineIn<'_>]| {
            let n = lines[0].len();
            lines[0].to_f32(&mut line);
            let start = at(x, y);
            for (flag, &v) in out[start..start + n].iter_mut().zip(&line) {
                *flag = v > 0.5;
            }
        }),
    }
}

/// The maps in a file's first part: its data window placed in the frame
/// (zero outside it), decoded straight into the maps, every channel by a
/// task of its own.
fn maps_in(
    bytes: &[u8],
    meta: &MetaData,
    only: Option<&[String]>,
    path: &Path,
) -> FormatResult<(MovementMaps, MapsHeader)> {
    let bad = |item: &str, message: String| FormatError::item(path, item, message);
    let part = &meta.headers[0];
    let header = header_in(&part.own_attributes, &part.shared_attributes, path)?;
    // The frame is allocated whole whatever the data window holds: bounded
    // before anything is.
    movemap_core::check_size_px(header.size_px).map_err(|e| bad("header", e))?;
    let [w, h] = header.size_px.map(|v| v as usize);
    // Each channel is allocated whole: one per name.
    let mut seen = std::collections::HashSet::new();
    if let Some(twice) = header.channels.iter().find(|n| !seen.insert(n.as_str())) {
        return Err(bad("header", format!("channel {twice:?} is listed twice")));
    }
    let (ww, wh) = (part.layer_size.0, part.layer_size.1);
    let position = part.own_attributes.layer_position;
    let display = part.shared_attributes.display_window;
    let (x0, y0) = (
        i64::from(position.0) - i64::from(display.position.0),
        i64::from(position.1) - i64::from(display.position.1),
    );
    if [display.size.0, display.size.1] != [w, h]
        || x0 < 0
        || y0 < 0
        || x0 as usize + ww > w
        || y0 as usize + wh > h
    {
        return Err(bad(
            "header",
            format!(
                "size_px {:?} but the image is {}×{} with data {ww}×{wh} at ({x0}, {y0})",
                header.size_px, display.size.0, display.size.1
            ),
        ));
    }
    let (x0, y0) = (x0 as usize, y0 as usize);
    let find = |name: &str| {
        exr_parts::channel_index(part, name)
            .ok_or_else(|| bad(&format!("channel {name}"), "missing".into()))
    };
    let mask = find("mask")?;
    let depth_channel = find("depth")?;
    // The channels decoded: all, or those asked for (in the file's order).
    if let Some(only) = only {
        if let Some(missing) = only.iter().find(|n| !header.channels.contains(n)) {
            return Err(bad(
                "channels",
                format!(
                    "no channel {missing:?} (it has {})",
                    header.channels.join(", ")
                ),
            ));
        }
    }
    // Without stored line pixels every channel is decoded all the same: a
    // rig finds the lines over all of them, whatever it picks.
    let has_lines =
        header.lines.is_some() && exr_parts::channel_index(part, LINES_CHANNEL).is_some();
    let only = only.filter(|_| has_lines);
    let wanted: Vec<&String> = header
        .channels
        .iter()
        .filter(|n| only.is_none_or(|only| only.contains(n)))
        .collect();
    let axes: Vec<Vec<usize>> = wanted
        .iter()
        .map(|name| {
            ["X", "Y", "Z"]
                .iter()
                .map(|axis| find(&format!("{name}.{axis}")))
                .collect()
        })
        .collect::<FormatResult<_>>()?;
    // Stored line pixels, where the header says what they were found with.
    let lines_channel = header
        .lines
        .and_then(|_| exr_parts::channel_index(part, LINES_CHANNEL));
    let mut line_pixels = vec![false; if lines_channel.is_some() { w * h } else { 0 }];
    let mut covered = vec![false; w * h];
    let mut depth = vec![0.0f32; w * h];
    // Stored by tiles: a tile is stored where the file's pixels move.
    let mut displacements: Vec<VectorTiles> = wanted
        .iter()
        .map(|_| VectorTiles::zeros(header.size_px))
        .collect();
    // Where a run of the window's pixels lies in the frame.
    let at = move |x: usize, y: usize| (y0 + y) * w + x0 + x;
    let mut groups: Vec<Group<'_>> = Vec::with_capacity(displacements.len() + 2);
    groups.push(flag_group(mask, &mut covered, ww, at));
    if let Some(channel) = lines_channel {
        groups.push(flag_group(channel, &mut line_pixels, ww, at));
    }
    let depth_out = &mut depth;
    groups.push(Group {
        channels: vec![depth_channel],
        sink: Box::new(move |x, y, lines: &[LineIn<'_>]| {
            let start = at(x, y);
            lines[0].to_f32(&mut depth_out[start..start + lines[0].len()]);
        }),
    });
    for (displacement, axes) in displacements.iter_mut().zip(axes) {
        let mut xyz = vec![0.0f32; 3 * ww];
        let mut vectors = vec![Vec3::ZERO; ww];
        groups.push(Group {
            channels: axes,
            sink: Box::new(move |x, y, lines: &[LineIn<'_>]| {
                // A run that does not move stores nothing, unconverted.
                if lines.iter().all(|l| l.is_zero()) {
                    return;
                }
                let n = lines[0].len();
                let (xs, rest) = xyz.split_at_mut(ww);
                let (ys, zs) = rest.split_at_mut(ww);
                lines[0].to_f32(xs);
                lines[1].to_f32(ys);
                lines[2].to_f32(zs);
                for (k, d) in vectors[..n].iter_mut().enumerate() {
                    *d = Vec3::new(xs[k], ys[k], zs[k]);
                }
                displacement.set_row(y0 + y, x0 + x, &vectors[..n]);
            }),
        });
    }
    exr_parts::read_part(bytes, 0, &mut groups).map_err(|e| exr_error(path, e))?;
    drop(groups);
    let channels = wanted
        .iter()
        .zip(displacements)
        .map(|(name, displacement)| MapChannel {
            name: (*name).clone(),
            displacement,
        })
        .collect();
    let unit: LengthUnit = header
        .unit
        .parse()
        .map_err(|e: movemap_core::ParseLengthUnitError| bad("header", e.to_string()))?;
    let lines = match (header.lines, lines_channel) {
        (Some(found), Some(_)) => Some(std::sync::Arc::new(LinePixels {
            guard_px: found.guard_px,
            jump: found.jump,
            pixels: line_pixels,
        })),
        _ => None,
    };
    let maps = MovementMaps {
        lines,
        frame: MapFrame {
            size_px: header.size_px,
            pixel_from_model: header.pixel_from_model,
            unit,
        },
        covered,
        depth,
        channels,
    };
    Ok((maps, header))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_maps() -> MovementMaps {
        let frame = MapFrame::fit_frontal(
            movemap_core::glam::Vec2::splat(-1.0),
            movemap_core::glam::Vec2::splat(1.0),
            16,
            0.05,
            LengthUnit::Centimetre,
        );
        let n = frame.pixel_count();
        MovementMaps {
            lines: None,
            frame,
            covered: (0..n).map(|i| i % 3 != 0).collect(),
            depth: (0..n).map(|i| i as f32 * 0.01).collect(),
            channels: vec![
                MapChannel {
                    name: "jawOpen".into(),
                    displacement: VectorTiles::from_dense(
                        frame.size_px,
                        &(0..n)
                            .map(|i| Vec3::new(i as f32, -0.5, 1e-7))
                            .collect::<Vec<_>>(),
                    ),
                },
                MapChannel {
                    name: "AU12".into(),
                    displacement: VectorTiles::uniform(frame.size_px, Vec3::new(0.25, 0.5, -0.75)),
                },
            ],
        }
    }

    type FirstPart = Image<Layer<AnyChannels<FlatSamples>>>;
    type AllParts = Image<SmallVec<[Layer<AnyChannels<FlatSamples>>; 2]>>;

    /// The first part of an encoded maps file, as the `exr` crate's image
    /// API reads it (an independent reader of what is written).
    fn first_part(bytes: &[u8]) -> FirstPart {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
            .expect("exr")
    }

    /// Every part of an encoded file, as the image API reads it.
    fn read_all_parts(bytes: &[u8], _path: &Path) -> exr::error::Result<AllParts> {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .all_layers()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
    }

    /// The encoding of files of earlier versions: RLE scan lines.
    fn encoding() -> Encoding {
        Encoding {
            compression: Compression::RLE,
            blocks: Blocks::ScanLines,
            line_order: LineOrder::Increasing,
        }
    }

    /// Maps (and a reference) encoded exactly, displacements in f32.
    fn encode_exact(
        maps: &MovementMaps,
        reference: Option<&ReferenceMesh>,
        source: serde_json::Value,
    ) -> FormatResult<Vec<u8>> {
        encode_maps_exr_with(
            maps,
            reference,
            source,
            Precision::Float,
            Path::new("m.exr"),
        )
    }

    /// Maps where nothing moves or is covered.
    fn clear(maps: &mut MovementMaps) {
        for channel in &mut maps.channels {
            channel.displacement = VectorTiles::zeros(maps.frame.size_px);
        }
        maps.covered.fill(false);
        maps.depth.fill(0.0);
    }

    #[test]
    fn exr_round_trip_is_exact() {
        let maps = sample_maps();
        let source = serde_json::json!({"mesh": "café.glb"});
        let bytes = encode_exact(&maps, None, source.clone()).expect("encode");
        let (back, header) = decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode");
        assert_eq!(back, maps);
        assert_eq!(header.source, source);
        assert_eq!(header.channels, ["jawOpen", "AU12"]);
    }

    #[test]
    fn half_precision_holds_each_component_within_its_bound() {
        let mut maps = sample_maps();
        maps.channels[1]
            .displacement
            .set_at(7, Vec3::new(3.0e-6, -1234.5678, 0.1));
        let bytes =
            encode_maps_exr(&maps, serde_json::Value::Null, Path::new("m.exr")).expect("encode");
        let exact = encode_exact(&maps, None, serde_json::Value::Null).expect("encode");
        assert!(
            bytes.len() < exact.len(),
            "{} vs {}",
            bytes.len(),
            exact.len()
        );
        let (back, _) = decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode");
        assert_eq!(
            (back.covered.clone(), back.depth.clone()),
            (maps.covered.clone(), maps.depth.clone())
        );
        let mut worst = 0.0f32;
        for (a, b) in maps.channels.iter().zip(&back.channels) {
            for (u, v) in a
                .displacement
                .to_dense()
                .iter()
                .zip(&b.displacement.to_dense())
            {
                for k in 0..3 {
                    let bound = u[k].abs() * 2f32.powi(-11) + 3.0e-8;
                    assert!((u[k] - v[k]).abs() <= bound, "{} vs {}", u[k], v[k]);
                    worst = worst.max((u[k] - v[k]).abs() / u[k].abs().max(1e-3));
                }
            }
        }
        assert!(
            worst > 0.0,
            "half precision changed nothing: not stored as half"
        );
        // Beyond half precision's range the file is written in f32, exact.
        maps.channels[0]
            .displacement
            .set_at(3, Vec3::new(1.0e5, 0.0, 0.0));
        let bytes =
            encode_maps_exr(&maps, serde_json::Value::Null, Path::new("m.exr")).expect("encode");
        let (back, _) = decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode");
        assert_eq!(back, maps);
    }

    #[test]
    fn line_pixels_round_trip_with_what_they_were_found_with() {
        let mut maps = sample_maps();
        let mut pixels = vec![false; maps.covered.len()];
        for p in [17, 18, 200, 255] {
            pixels[p] = true;
        }
        maps.lines = Some(std::sync::Arc::new(LinePixels {
            guard_px: 2,
            jump: 0.25,
            pixels,
        }));
        let bytes = encode_exact(&maps, None, serde_json::Value::Null).expect("encode");
        let (back, header) = decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode");
        assert_eq!(
            header.lines,
            Some(LinesHeader {
                guard_px: 2,
                jump: 0.25
            })
        );
        assert_eq!(back.lines, maps.lines);
        // Lines alone widen the data window: all else zero, the window
        // still holds them.
        clear(&mut maps);
        let bytes = encode_exact(&maps, None, serde_json::Value::Null).expect("encode");
        let (back, _) = decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode");
        assert_eq!(back.lines, maps.lines);
        // Maps without lines read back without.
        maps.lines = None;
        let bytes = encode_exact(&maps, None, serde_json::Value::Null).expect("encode");
        let (back, header) = decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode");
        assert_eq!((back.lines, header.lines), (None, None));
    }

    #[test]
    fn reference_mesh_round_trips_in_extra_parts() {
        let maps = sample_maps();
        let reference = ReferenceMesh::new(
            vec![
                Vec3::new(0.0, 1.0, 2.0),
                Vec3::new(-1.5, 0.25, 3.0),
                Vec3::new(7.0, 8.0, 9.0),
            ],
            vec![[0, 1, 2], [2, 1, 0]],
            maps.channels.iter().map(|c| c.name.clone()).collect(),
            maps.channels
                .iter()
                .enumerate()
                .map(|(c, _)| {
                    vec![
                        Vec3::splat(c as f32 + 0.5),
                        Vec3::ZERO,
                        Vec3::new(1e-7, -3.0, 4.5),
                    ]
                })
                .collect(),
        )
        .expect("valid");
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("m.exr");
        write_maps_exr_with(
            &path,
            &maps,
            Some(&reference),
            serde_json::json!({}),
            Precision::Float,
        )
        .expect("write");
        let (back, _) = read_maps_exr(&path).expect("maps still read");
        assert_eq!(back, maps);
        assert_eq!(read_maps_reference(&path).expect("read"), Some(reference));
        let plain = dir.path().join("p.exr");
        write_maps_exr_with(&plain, &maps, None, serde_json::json!({}), Precision::Float)
            .expect("write");
        assert_eq!(read_maps_reference(&plain).expect("read"), None);
    }

    /// A reference of `n` vertices and `t` triangles over the sample maps'
    /// channels, with values that tell every vertex and row apart.
    fn numbered_reference(maps: &MovementMaps, n: usize, t: usize) -> ReferenceMesh {
        let at = |v: usize, row: usize| Vec3::new(v as f32, row as f32, -(v as f32) * 0.5);
        ReferenceMesh::new(
            (0..n).map(|v| at(v, 0)).collect(),
            (0..t)
                .map(|k| [k % n, (k + 1) % n, (k + 2) % n].map(|v| v as u32))
                .collect(),
            maps.channels.iter().map(|c| c.name.clone()).collect(),
            (0..maps.channels.len())
                .map(|c| (0..n).map(|v| at(v, c + 1)).collect())
                .collect(),
        )
        .expect("valid")
    }

    /// Width and height of every part of an encoded file.
    fn part_sizes(bytes: &[u8]) -> Vec<(String, (usize, usize))> {
        read_all_parts(bytes, Path::new("m.exr"))
            .expect("parts")
            .layer_data
            .iter()
            .map(|l| {
                let name = l.attributes.layer_name.as_ref().map(|n| n.to_string());
                (name.unwrap_or_default(), (l.size.0, l.size.1))
            })
            .collect()
    }

    #[test]
    fn the_reference_parts_are_never_wider_or_taller_than_the_maps_part() {
        // 16×16 maps: the mesh fits the first part's window in one page,
        // needs the window grown to the frame, or needs pages.
        for (n, t) in [(3, 2), (40, 90), (200, 1000), (1000, 700)] {
            let maps = sample_maps();
            let reference = numbered_reference(&maps, n, t);
            let bytes =
                encode_exact(&maps, Some(&reference), serde_json::json!({})).expect("encode");
            let sizes = part_sizes(&bytes);
            assert_eq!(sizes.len(), 3);
            let (w0, h0) = sizes[0].1;
            for (name, (w, h)) in &sizes[1..] {
                assert!(
                    *w <= w0 && *h <= h0,
                    "{n}, {t}: {name} {w}×{h} over {w0}×{h0}"
                );
            }
            let (back, _, mesh) =
                decode_maps_exr_with_reference(&bytes, Path::new("m.exr")).expect("decode");
            assert_eq!(back, maps, "{n}, {t}");
            assert_eq!(mesh, Some(reference), "{n}, {t}");
        }
    }

    #[test]
    fn files_of_the_first_reference_layout_still_read() {
        // The first layout, written as it was: `reference` N wide with one
        // row per vector set, `triangles` one row.
        let maps = sample_maps();
        let reference = numbered_reference(&maps, 5, 4);
        let plain = encode_exact(&maps, None, serde_json::json!({})).expect("encode");
        let mut image = read_all_parts(&plain, Path::new("m.exr")).expect("parts");
        let rows: Vec<&[Vec3]> = std::iter::once(reference.positions())
            .chain(reference.deltas().iter().map(Vec::as_slice))
            .collect();
        let axis = |k: usize| -> Vec<f32> {
            rows.iter()
                .flat_map(|r| r.iter().map(move |v| v[k]))
                .collect()
        };
        let channels = ["X", "Y", "Z"]
            .iter()
            .enumerate()
            .map(|(k, name)| AnyChannel::new(*name, FlatSamples::F32(axis(k))))
            .collect();
        image.layer_data.push(Layer::new(
            (5, rows.len()),
            LayerAttributes::named("reference"),
            encoding(),
            AnyChannels::sort(channels),
        ));
        let corner =
            |k: usize| -> Vec<u32> { reference.triangles().iter().map(|t| t[k]).collect() };
        let channels = ["A", "B", "C"]
            .iter()
            .enumerate()
            .map(|(k, name)| AnyChannel::new(*name, FlatSamples::U32(corner(k))))
            .collect();
        image.layer_data.push(Layer::new(
            (4, 1),
            LayerAttributes::named("triangles"),
            encoding(),
            AnyChannels::sort(channels),
        ));
        let mut bytes = Cursor::new(Vec::new());
        image.write().to_buffered(&mut bytes).expect("write");
        let (_, _, mesh) =
            decode_maps_exr_with_reference(bytes.get_ref(), Path::new("m.exr")).expect("decode");
        assert_eq!(mesh, Some(reference));
    }

    #[test]
    fn a_tiled_reference_that_claims_more_than_it_holds_is_refused() {
        let maps = sample_maps();
        let reference = numbered_reference(&maps, 40, 30);
        let bytes = encode_exact(&maps, Some(&reference), serde_json::json!({})).expect("encode");
        for (layout, expected) in [
            (r#"{"layout":2,"count":1000000000000,"rows":3}"#, "missing"),
            (r#"{"layout":2,"count":40,"rows":9}"#, "missing"),
            (r#"{"layout":3,"count":40,"rows":3}"#, "expected layout 2"),
            (r#"{"layout":2,"count":40}"#, "rows"),
        ] {
            let mut image = read_all_parts(&bytes, Path::new("m.exr")).expect("parts");
            image.layer_data[1].attributes.other.insert(
                Text::from(LAYOUT_ATTRIBUTE),
                AttributeValue::Text(Text::new_or_panic(layout)),
            );
            let mut out = Cursor::new(Vec::new());
            image.write().to_buffered(&mut out).expect("write");
            let error = decode_maps_exr_with_reference(out.get_ref(), Path::new("m.exr"))
                .expect_err(layout);
            assert!(error.to_string().contains(expected), "{layout}: {error}");
        }
    }

    #[test]
    fn data_window_holds_what_is_not_zero_and_round_trips() {
        let mut maps = sample_maps();
        let [w, _] = maps.frame.size_px;
        let inside = |i: usize| {
            let (x, y) = (i % w as usize, i / w as usize);
            (3..9).contains(&x) && (5..7).contains(&y)
        };
        for (i, c) in maps.covered.iter_mut().enumerate() {
            *c = inside(i) && i % 2 == 0;
        }
        for (i, d) in maps.depth.iter_mut().enumerate() {
            *d = if inside(i) { -2.5 } else { 0.0 };
        }
        for channel in &mut maps.channels {
            let mut dense = channel.displacement.to_dense();
            for (i, d) in dense.iter_mut().enumerate() {
                if !inside(i) {
                    *d = Vec3::ZERO;
                }
            }
            channel.displacement = VectorTiles::from_dense(maps.frame.size_px, &dense);
        }
        // One moving pixel outside the mask widens the window.
        maps.channels[1]
            .displacement
            .set_at(10 * w as usize + 12, Vec3::new(0.0, 0.0, 1e-30));
        let bytes = encode_exact(&maps, None, serde_json::Value::Null).expect("encode");
        let image = first_part(&bytes);
        assert_eq!(image.layer_data.attributes.layer_position, Vec2(3, 5));
        assert_eq!(image.layer_data.size, Vec2(10, 6));
        assert_eq!(image.attributes.display_window.size, Vec2(16, 16));
        let (back, _) = decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode");
        assert_eq!(back, maps);
        // Nothing but zeros: a one-pixel window.
        clear(&mut maps);
        let bytes = encode_exact(&maps, None, serde_json::Value::Null).expect("encode");
        let (back, _) = decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode");
        assert_eq!(back, maps);
    }

    #[test]
    fn a_frame_beyond_the_size_bound_is_refused_before_it_is_allocated() {
        // A one-pixel data window in a frame of 100000² (a file of a few
        // hundred bytes that would decode to terabytes).
        let mut maps = sample_maps();
        clear(&mut maps);
        let bytes = encode_exact(&maps, None, serde_json::Value::Null).expect("encode");
        let mut image = first_part(&bytes);
        let Some(AttributeValue::Text(text)) = image
            .layer_data
            .attributes
            .other
            .get(&Text::from(HEADER_ATTRIBUTE))
        else {
            panic!("no header");
        };
        let header = text.to_string().replace("[16,16]", "[100000,100000]");
        image.layer_data.attributes.other.insert(
            Text::from(HEADER_ATTRIBUTE),
            AttributeValue::Text(Text::new_or_panic(header)),
        );
        image.attributes.display_window =
            IntegerBounds::from_dimensions((100_000usize, 100_000usize));
        let mut crafted = Cursor::new(Vec::new());
        image.write().to_buffered(&mut crafted).expect("write");
        let err = decode_maps_exr(crafted.get_ref(), Path::new("m.exr")).expect_err("too large");
        assert!(err.to_string().contains("out of range"), "{err}");
    }

    #[test]
    fn maps_rewritten_by_another_tool_as_tiles_with_zip_still_read() {
        // What an OpenEXR tool may make of a maps file: the same channels
        // and attributes, stored as 8×8 tiles with ZIP, the mask as half.
        let maps = sample_maps();
        let bytes = encode_exact(&maps, None, serde_json::json!({"k": 1})).expect("encode");
        let mut image = first_part(&bytes);
        image.layer_data.encoding = Encoding {
            compression: Compression::ZIP16,
            blocks: Blocks::Tiles(Vec2(8, 8)),
            line_order: LineOrder::Increasing,
        };
        for channel in image.layer_data.channel_data.list.iter_mut() {
            if channel.name == *"mask" {
                let half: Vec<half::f16> = channel
                    .sample_data
                    .values_as_f32()
                    .map(half::f16::from_f32)
                    .collect();
                channel.sample_data = FlatSamples::F16(half);
            }
        }
        let mut rewritten = Cursor::new(Vec::new());
        image.write().to_buffered(&mut rewritten).expect("write");
        let (back, header) =
            decode_maps_exr(rewritten.get_ref(), Path::new("m.exr")).expect("decode");
        assert_eq!(back, maps);
        assert_eq!(header.source, serde_json::json!({"k": 1}));
    }

    #[test]
    fn only_the_channels_asked_for_are_read() {
        let mut maps = sample_maps();
        // Without stored lines the file is read whole.
        let dir = tempfile::tempdir().expect("tempdir");
        let plain = dir.path().join("plain.exr");
        write_maps_exr_with(
            &plain,
            &maps,
            None,
            serde_json::Value::Null,
            Precision::Float,
        )
        .expect("write");
        let (all, _) = read_maps_exr_channels(&plain, &["AU12".to_string()]).expect("read");
        assert_eq!(all.channels, maps.channels);
        maps.lines = Some(std::sync::Arc::new(LinePixels {
            guard_px: 1,
            jump: 0.6,
            pixels: vec![false; maps.covered.len()],
        }));
        let path = dir.path().join("m.exr");
        write_maps_exr_with(
            &path,
            &maps,
            None,
            serde_json::Value::Null,
            Precision::Float,
        )
        .expect("write");
        let (some, header) = read_maps_exr_channels(&path, &["AU12".to_string()]).expect("read");
        assert_eq!(header.channels, ["jawOpen", "AU12"]);
        assert_eq!(some.channels, maps.channels[1..]);
        assert_eq!((&some.covered, &some.depth), (&maps.covered, &maps.depth));
        let err = read_maps_exr_channels(&path, &["AU99".to_string()]).expect_err("missing");
        assert!(err.to_string().contains("it has jawOpen, AU12"), "{err}");
    }

    #[test]
    fn a_header_naming_a_channel_twice_is_refused() {
        let maps = sample_maps();
        let bytes = encode_exact(&maps, None, serde_json::Value::Null).expect("encode");
        let mut image = first_part(&bytes);
        let Some(AttributeValue::Text(text)) = image
            .layer_data
            .attributes
            .other
            .get(&Text::from(HEADER_ATTRIBUTE))
        else {
            panic!("no header");
        };
        let header = text
            .to_string()
            .replace(r#"["jawOpen","AU12"]"#, r#"["jawOpen","AU12","AU12"]"#);
        image.layer_data.attributes.other.insert(
            Text::from(HEADER_ATTRIBUTE),
            AttributeValue::Text(Text::new_or_panic(header)),
        );
        let mut crafted = Cursor::new(Vec::new());
        image.write().to_buffered(&mut crafted).expect("write");
        let err = decode_maps_exr(crafted.get_ref(), Path::new("m.exr")).expect_err("twice");
        assert!(err.to_string().contains("listed twice"), "{err}");
    }

    #[test]
    fn bad_channel_names_are_refused() {
        let mut maps = sample_maps();
        maps.channels[0].name = "jaw.open".into();
        let err = encode_exact(&maps, None, serde_json::Value::Null).expect_err("dot");
        assert!(err.to_string().contains("without '.'"), "{err}");
    }

    #[test]
    fn exr_without_header_is_refused() {
        let bytes = encode_exact(&sample_maps(), None, serde_json::Value::Null).expect("encode");
        let err =
            decode_maps_exr(&bytes[..bytes.len() / 2], Path::new("m.exr")).expect_err("truncated");
        assert!(err.to_string().starts_with("m.exr: OpenEXR"), "{err}");
    }
}
