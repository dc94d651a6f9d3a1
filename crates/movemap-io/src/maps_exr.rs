//! Movement maps as one OpenEXR file.
//!
//! The first part, float32, in OpenEXR's layer convention: channels `<name>.X`,
//! `<name>.Y`, `<name>.Z` per map channel (displacement in model units),
//! plus `mask` (1 where the neutral surface covers the pixel, else 0) and
//! `depth` (model z of the neutral front surface, 0 where uncovered). A string
//! attribute `movemap` holds JSON:
//! `{"version":1,"pixel_from_model":[[a,b,c],[d,e,f]],"unit":"cm","size_px":[w,h],"channels":[…],"source":…}`
//! with pixel = A·(x, y, 1) (pixel space: origin top-left, y down, centres
//! at +0.5). Row 0 of the image is the top row. Compression: RLE (lossless).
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

use exr::prelude::*;
use movemap_core::glam::Vec3;
use movemap_core::rig::ReferenceMesh;
use movemap_core::{LengthUnit, MapChannel, MapFrame, MovementMaps};
use rayon::prelude::*;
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

/// Encodes maps as OpenEXR bytes. `source` goes into the header's `source`.
pub fn encode_maps_exr(
    maps: &MovementMaps,
    source: serde_json::Value,
    path: &Path,
) -> FormatResult<Vec<u8>> {
    encode_maps_exr_with_reference(maps, None, source, path)
}

fn encoding() -> Encoding {
    // RLE scanlines: lossless, read by every OpenEXR reader, and twice as
    // fast to write as ZIP for 20 % more bytes (measured on 86 ICT channels).
    Encoding {
        compression: Compression::RLE,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    }
}

/// The smallest rectangle `(x, y, width, height)` holding every pixel where
/// the mask, the depth or any channel is not zero (one pixel at the origin
/// where nothing is).
fn data_window(maps: &MovementMaps) -> (usize, usize, usize, usize) {
    let w = maps.frame.size_px[0] as usize;
    type Bounds = (usize, usize, usize, usize);
    let empty: Bounds = (usize::MAX, usize::MAX, 0, 0);
    let union = |a: Bounds, b: Bounds| (a.0.min(b.0), a.1.min(b.1), a.2.max(b.2), a.3.max(b.3));
    let bounds_of = |not_zero: &(dyn Fn(usize) -> bool + Sync)| -> Bounds {
        let mut b = empty;
        for i in 0..maps.covered.len() {
            if not_zero(i) {
                let (x, y) = (i % w, i / w);
                b = union(b, (x, y, x + 1, y + 1));
            }
        }
        b
    };
    let channels = maps
        .channels
        .par_iter()
        .map(|c| bounds_of(&|i| c.displacement[i] != Vec3::ZERO))
        .reduce(|| empty, union);
    let b = union(
        channels,
        bounds_of(&|i| maps.covered[i] || maps.depth[i] != 0.0),
    );
    if b.2 <= b.0 {
        return (0, 0, 1, 1);
    }
    (b.0, b.1, b.2 - b.0, b.3 - b.1)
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

/// A part of `count` items in the tiled layout: `value(item, row, k)` for
/// the k-th of `names` (one per row set, `p<page>.r<row>.<name>` or, with
/// one row, `p<page>.<name>`), zero past the last item.
fn tiled_part<T: Copy + Default + Send>(
    part_name: &str,
    count: usize,
    rows: usize,
    names: &[&str],
    window: (usize, usize),
    value: &(dyn Fn(usize, usize, usize) -> T + Sync),
    samples: fn(Vec<T>) -> FlatSamples,
) -> Layer<AnyChannels<FlatSamples>> {
    let (w, h, pages) = tiling(count, window.0, window.1);
    let cap = w * h;
    let jobs: Vec<(usize, usize, usize)> = (0..pages)
        .flat_map(|p| (0..rows).flat_map(move |r| (0..names.len()).map(move |k| (p, r, k))))
        .collect();
    let channels: Vec<AnyChannel<FlatSamples>> = jobs
        .par_iter()
        .map(|&(page, row, k)| {
            let values: Vec<T> = (page * cap..(page + 1) * cap)
                .map(|item| {
                    if item < count {
                        value(item, row, k)
                    } else {
                        T::default()
                    }
                })
                .collect();
            let name = if rows == 1 {
                format!("p{page}.{}", names[k])
            } else {
                format!("p{page}.r{row}.{}", names[k])
            };
            AnyChannel::new(name.as_str(), samples(values))
        })
        .collect();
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
    Layer::new(
        (w, h),
        attributes,
        encoding(),
        AnyChannels::sort(SmallVec::from_vec(channels)),
    )
}

/// [`encode_maps_exr`] with, optionally, the reference's own mesh in two
/// more parts (see the module docs).
pub fn encode_maps_exr_with_reference(
    maps: &MovementMaps,
    reference: Option<&ReferenceMesh>,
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
    for channel in &maps.channels {
        check_channel_name(&channel.name, path)?;
        if channel.displacement.len() != pixels {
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
    // The data window: the pixels where anything is not zero (the face; a
    // reader places the window in the full frame, the display window).
    let mut window = data_window(maps);
    if let Some(reference) = reference {
        let largest = reference.positions().len().max(reference.triangles().len());
        window = window_for_reference(window, maps.frame.size_px, largest);
    }
    let (x0, y0, ww, wh) = window;
    let crop = |values: &mut dyn FnMut(usize) -> f32| -> Vec<f32> {
        let mut out = Vec::with_capacity(ww * wh);
        for y in y0..y0 + wh {
            for x in x0..x0 + ww {
                out.push(values(y * w as usize + x));
            }
        }
        out
    };
    let mut planes: Vec<(String, Vec<f32>)> = maps
        .channels
        .par_iter()
        .flat_map_iter(|channel| {
            let d = &channel.displacement;
            [("X", 0), ("Y", 1), ("Z", 2)]
                .map(|(axis, k)| (format!("{}.{axis}", channel.name), crop(&mut |i| d[i][k])))
        })
        .collect();
    planes.push((
        "mask".into(),
        crop(&mut |i| f32::from(u8::from(maps.covered[i]))),
    ));
    planes.push(("depth".into(), crop(&mut |i| maps.depth[i])));
    let list: Vec<AnyChannel<FlatSamples>> = planes
        .into_iter()
        .map(|(name, values)| AnyChannel::new(name.as_str(), FlatSamples::F32(values)))
        .collect();
    let mut attributes = LayerAttributes::named("movemap");
    attributes.other.insert(
        Text::from(HEADER_ATTRIBUTE),
        AttributeValue::Text(Text::new_or_panic(ascii_json(&header))),
    );
    attributes.layer_position = Vec2(x0 as i32, y0 as i32);
    let layer = Layer::new(
        (ww, wh),
        attributes,
        encoding(),
        AnyChannels::sort(SmallVec::from_vec(list)),
    );
    let mut layers: SmallVec<[Layer<AnyChannels<FlatSamples>>; 2]> = SmallVec::new();
    layers.push(layer);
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
        let rows: Vec<&[Vec3]> = std::iter::once(reference.positions())
            .chain(reference.deltas().iter().map(Vec::as_slice))
            .collect();
        layers.push(tiled_part(
            "reference",
            n,
            rows.len(),
            &["X", "Y", "Z"],
            (ww, wh),
            &|v, row, k| rows[row][v][k],
            FlatSamples::F32,
        ));
        let triangles = reference.triangles();
        layers.push(tiled_part(
            "triangles",
            triangles.len(),
            1,
            &["c0", "c1", "c2"],
            (ww, wh),
            &|t, _, k| triangles[t][k],
            FlatSamples::U32,
        ));
    }
    let mut bytes = Cursor::new(Vec::new());
    let image = Image::from_layers(
        ImageAttributes::new(IntegerBounds::from_dimensions((w as usize, h as usize))),
        layers,
    );
    image
        .write()
        .to_buffered(&mut bytes)
        .map_err(|e| FormatError::item(path, "OpenEXR", e.to_string()))?;
    Ok(bytes.into_inner())
}

/// Writes maps and the reference's own mesh (see the module docs), atomically.
pub fn write_maps_exr_with_reference(
    path: &Path,
    maps: &MovementMaps,
    reference: &ReferenceMesh,
    source: serde_json::Value,
) -> FormatResult<()> {
    let bytes = encode_maps_exr_with_reference(maps, Some(reference), source, path)?;
    crate::write_bytes_atomic(path, &bytes)
}

/// The reference mesh stored in a maps file, if it has one.
pub fn read_maps_reference(path: &Path) -> FormatResult<Option<ReferenceMesh>> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    decode_maps_reference(&bytes, path)
}

/// [`read_maps_reference`] from bytes; `path` names the file in errors.
pub fn decode_maps_reference(bytes: &[u8], path: &Path) -> FormatResult<Option<ReferenceMesh>> {
    let image = read_all_parts(bytes, path)?;
    reference_in(&image, path)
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
    let image = read_all_parts(bytes, path)?;
    let Some(first) = image.layer_data.first() else {
        return Err(FormatError::item(path, "OpenEXR", "no parts"));
    };
    let (maps, header) = maps_in(first, &image.attributes, path)?;
    let reference = reference_in(&image, path)?;
    Ok((maps, header, reference))
}

type AllParts = Image<SmallVec<[Layer<AnyChannels<FlatSamples>>; 2]>>;

fn read_all_parts(bytes: &[u8], path: &Path) -> FormatResult<AllParts> {
    read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| FormatError::item(path, "OpenEXR", e.to_string()))
}

/// The samples of a channel as f32, borrowed where they are f32.
fn samples_f32(samples: &FlatSamples) -> std::borrow::Cow<'_, [f32]> {
    match samples {
        FlatSamples::F32(values) => std::borrow::Cow::Borrowed(values),
        other => std::borrow::Cow::Owned(other.values_as_f32().collect()),
    }
}

/// The layout a part of the reference says it has, or `None` for the
/// first layout (no attribute).
fn layout_of(
    layer: &Layer<AnyChannels<FlatSamples>>,
    part: &str,
    path: &Path,
) -> FormatResult<Option<PartLayout>> {
    let bad =
        |message: String| FormatError::item(path, format!("{part} {LAYOUT_ATTRIBUTE}"), message);
    let Some(value) = layer.attributes.other.get(&Text::from(LAYOUT_ATTRIBUTE)) else {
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
    layer: &'a Layer<AnyChannels<FlatSamples>>,
    layout: &PartLayout,
    names: &[&str],
    path: &Path,
    part: &str,
    samples: impl Fn(&'a FlatSamples) -> Option<std::borrow::Cow<'a, [T]>>,
) -> FormatResult<Vec<Vec<T>>>
where
    [T]: ToOwned<Owned = Vec<T>>,
{
    let bad = |item: String, message: String| FormatError::item(path, item, message);
    let cap = layer.size.0 * layer.size.1;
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
                let found = layer
                    .channel_data
                    .list
                    .iter()
                    .find(|c| c.name.to_string() == channel)
                    .ok_or_else(|| bad(format!("{part} channel {channel}"), "missing".into()))?;
                let values = samples(&found.sample_data).ok_or_else(|| {
                    bad(
                        format!("{part} channel {channel}"),
                        "has the wrong sample type".into(),
                    )
                })?;
                if values.len() != cap {
                    return Err(bad(
                        format!("{part} channel {channel}"),
                        format!("{} values, expected {cap}", values.len()),
                    ));
                }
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

fn reference_in(image: &AllParts, path: &Path) -> FormatResult<Option<ReferenceMesh>> {
    let bad = |item: &str, message: String| FormatError::item(path, item, message);
    let named = |name: &str| {
        image
            .layer_data
            .iter()
            .find(|l| l.attributes.layer_name.as_ref().is_some_and(|n| n == name))
    };
    let (Some(reference), Some(triangles)) = (named("reference"), named("triangles")) else {
        return Ok(None);
    };
    fn find<'a>(
        layer: &'a Layer<AnyChannels<FlatSamples>>,
        name: &str,
    ) -> Option<&'a AnyChannel<FlatSamples>> {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
    }
    let channel = |layer, name: &str, part: &str| {
        find(layer, name).ok_or_else(|| bad(&format!("{part} channel {name}"), "missing".into()))
    };
    let (vectors, n) = match layout_of(reference, "reference", path)? {
        Some(layout) => {
            let rows = tiled_columns(
                reference,
                &layout,
                &["X", "Y", "Z"],
                path,
                "reference",
                |c| Some(samples_f32(c)),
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
            let (n, rows) = (reference.size.0, reference.size.1);
            let [x, y, z] = ["X", "Y", "Z"]
                .map(|a| channel(reference, a, "reference").map(|c| samples_f32(&c.sample_data)));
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
    let triangles: Vec<[u32; 3]> = match layout_of(triangles, "triangles", path)? {
        Some(layout) => {
            if layout.rows != 1 {
                return Err(bad(
                    "triangles",
                    format!("{} rows, expected 1", layout.rows),
                ));
            }
            let corners = tiled_columns(
                triangles,
                &layout,
                &["c0", "c1", "c2"],
                path,
                "triangles",
                |c| match c {
                    FlatSamples::U32(v) => Some(std::borrow::Cow::Borrowed(v.as_slice())),
                    _ => None,
                },
            )?;
            (0..layout.count)
                .map(|t| [corners[0][t], corners[1][t], corners[2][t]])
                .collect()
        }
        None => {
            let corners = ["A", "B", "C"].map(|a| {
                channel(triangles, a, "triangles").and_then(|c| match &c.sample_data {
                    FlatSamples::U32(v) => Ok(v.as_slice()),
                    _ => Err(bad("triangles", "corners must be uint32".into())),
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
    let header = match image.layer_data.first() {
        Some(first) => header_in(&first.attributes, &image.attributes, path)?,
        None => return Err(bad("OpenEXR", "no parts".into())),
    };
    let mut chunks = vectors.chunks_exact(n).map(<[Vec3]>::to_vec);
    let positions = chunks.next().unwrap_or_default();
    ReferenceMesh::new(positions, triangles, header.channels, chunks.collect())
        .map(Some)
        .map_err(|e| bad("reference", e.to_string()))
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

type FirstPart = Image<Layer<AnyChannels<FlatSamples>>>;

/// The first part of a file (the maps), as the `exr` crate reads it.
fn read_first_part(bytes: &[u8], path: &Path) -> FormatResult<FirstPart> {
    read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| FormatError::item(path, "OpenEXR", e.to_string()))
}

/// [`read_maps_exr`] from bytes; `path` names the file in errors.
pub fn decode_maps_exr(bytes: &[u8], path: &Path) -> FormatResult<(MovementMaps, MapsHeader)> {
    let image = read_first_part(bytes, path)?;
    maps_in(&image.layer_data, &image.attributes, path)
}

/// The maps in a file's first part: its data window placed in the frame
/// (zero outside it), every plane converted in parallel.
fn maps_in(
    layer: &Layer<AnyChannels<FlatSamples>>,
    image: &ImageAttributes,
    path: &Path,
) -> FormatResult<(MovementMaps, MapsHeader)> {
    let bad = |item: &str, message: String| FormatError::item(path, item, message);
    let header = header_in(&layer.attributes, image, path)?;
    // The frame is allocated whole whatever the data window holds: bounded
    // before anything is.
    movemap_core::check_size_px(header.size_px).map_err(|e| bad("header", e))?;
    let [w, h] = header.size_px.map(|v| v as usize);
    let (ww, wh) = (layer.size.0, layer.size.1);
    let position = layer.attributes.layer_position;
    let display = image.display_window;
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
    let find = |name: &str| -> FormatResult<std::borrow::Cow<'_, [f32]>> {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .map(|c| samples_f32(&c.sample_data))
            .ok_or_else(|| bad(&format!("channel {name}"), "missing".into()))
    };
    // A plane of the window, placed in the frame.
    let place = |window: &[f32], mut put: Box<dyn FnMut(usize, f32) + '_>| {
        for (row, values) in window.chunks_exact(ww).enumerate() {
            let start = (y0 + row) * w + x0;
            for (x, &v) in values.iter().enumerate() {
                put(start + x, v);
            }
        }
    };
    let mask = find("mask")?;
    let depth_window = find("depth")?;
    let mut covered = vec![false; w * h];
    place(&mask, Box::new(|i, v| covered[i] = v > 0.5));
    let mut depth = vec![0.0f32; w * h];
    place(&depth_window, Box::new(|i, v| depth[i] = v));
    let planes: Vec<[std::borrow::Cow<'_, [f32]>; 3]> = header
        .channels
        .iter()
        .map(|name| {
            let [x, y, z] = ["X", "Y", "Z"].map(|axis| find(&format!("{name}.{axis}")));
            Ok([x?, y?, z?])
        })
        .collect::<FormatResult<_>>()?;
    let channels = header
        .channels
        .par_iter()
        .zip(&planes)
        .map(|(name, [x, y, z])| {
            let mut displacement = vec![Vec3::ZERO; w * h];
            for (row, ((x, y), z)) in x
                .chunks_exact(ww)
                .zip(y.chunks_exact(ww))
                .zip(z.chunks_exact(ww))
                .enumerate()
            {
                let start = (y0 + row) * w + x0;
                for (k, d) in displacement[start..start + ww].iter_mut().enumerate() {
                    *d = Vec3::new(x[k], y[k], z[k]);
                }
            }
            MapChannel {
                name: name.clone(),
                displacement,
            }
        })
        .collect();
    let unit: LengthUnit = header
        .unit
        .parse()
        .map_err(|e: movemap_core::ParseLengthUnitError| bad("header", e.to_string()))?;
    let maps = MovementMaps {
        lines: None,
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
                    displacement: (0..n).map(|i| Vec3::new(i as f32, -0.5, 1e-7)).collect(),
                },
                MapChannel {
                    name: "AU12".into(),
                    displacement: vec![Vec3::new(0.25, 0.5, -0.75); n],
                },
            ],
        }
    }

    /// The first part of an encoded maps file, as the `exr` crate reads it.
    fn first_part(bytes: &[u8]) -> FirstPart {
        read_first_part(bytes, Path::new("test.exr")).expect("exr")
    }

    /// Maps where nothing moves or is covered.
    fn clear(maps: &mut MovementMaps) {
        for channel in &mut maps.channels {
            channel.displacement.fill(Vec3::ZERO);
        }
        maps.covered.fill(false);
        maps.depth.fill(0.0);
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
        write_maps_exr_with_reference(&path, &maps, &reference, serde_json::json!({}))
            .expect("write");
        let (back, _) = read_maps_exr(&path).expect("maps still read");
        assert_eq!(back, maps);
        assert_eq!(read_maps_reference(&path).expect("read"), Some(reference));
        let plain = dir.path().join("p.exr");
        write_maps_exr(&plain, &maps, serde_json::json!({})).expect("write");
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
            let bytes = encode_maps_exr_with_reference(
                &maps,
                Some(&reference),
                serde_json::json!({}),
                Path::new("m.exr"),
            )
            .expect("encode");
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
        let plain =
            encode_maps_exr(&maps, serde_json::json!({}), Path::new("m.exr")).expect("encode");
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
        let bytes = encode_maps_exr_with_reference(
            &maps,
            Some(&reference),
            serde_json::json!({}),
            Path::new("m.exr"),
        )
        .expect("encode");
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
            for (i, d) in channel.displacement.iter_mut().enumerate() {
                if !inside(i) {
                    *d = Vec3::ZERO;
                }
            }
        }
        // One moving pixel outside the mask widens the window.
        maps.channels[1].displacement[10 * w as usize + 12] = Vec3::new(0.0, 0.0, 1e-30);
        let bytes =
            encode_maps_exr(&maps, serde_json::Value::Null, Path::new("m.exr")).expect("encode");
        let image = first_part(&bytes);
        assert_eq!(image.layer_data.attributes.layer_position, Vec2(3, 5));
        assert_eq!(image.layer_data.size, Vec2(10, 6));
        assert_eq!(image.attributes.display_window.size, Vec2(16, 16));
        let (back, _) = decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode");
        assert_eq!(back, maps);
        // Nothing but zeros: a one-pixel window.
        clear(&mut maps);
        let bytes =
            encode_maps_exr(&maps, serde_json::Value::Null, Path::new("m.exr")).expect("encode");
        let (back, _) = decode_maps_exr(&bytes, Path::new("m.exr")).expect("decode");
        assert_eq!(back, maps);
    }

    #[test]
    fn a_frame_beyond_the_size_bound_is_refused_before_it_is_allocated() {
        // A one-pixel data window in a frame of 100000² (a file of a few
        // hundred bytes that would decode to terabytes).
        let mut maps = sample_maps();
        clear(&mut maps);
        let bytes =
            encode_maps_exr(&maps, serde_json::Value::Null, Path::new("m.exr")).expect("encode");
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
