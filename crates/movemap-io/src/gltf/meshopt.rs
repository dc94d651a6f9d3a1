//! `EXT_meshopt_compression` (what gltfpack and glTF-Transform write):
//! every compressed buffer view is decoded into its fallback buffer, where
//! the view's own offset and length place the plain data, so that what
//! follows reads the document as if it were never compressed. The bitstream
//! decoders are the `meshopt-rs` crate's (a pure Rust port of
//! meshoptimizer's); sizes and strides are checked here first, as the
//! extension's specification bounds them.

use std::path::Path;

use meshopt_rs::vertex::filter::{
    decode_filter_exp, decode_filter_oct_16, decode_filter_oct_8, decode_filter_quat,
};
use serde_json::Value;

use crate::{FormatError, FormatResult};

/// The extension's name.
pub(super) const EXT_MESHOPT: &str = "EXT_meshopt_compression";

/// Largest fallback buffer made here (the file's own bytes do not bound it).
const MAX_FALLBACK_BYTES: u64 = 1 << 31;

/// Whether buffer `b` of `doc` is a fallback buffer: no data of its own, filled
/// by decoding.
pub(super) fn is_fallback(doc: &Value, b: usize) -> bool {
    doc["buffers"][b]["extensions"][EXT_MESHOPT]["fallback"] == Value::Bool(true)
}

/// A zeroed fallback buffer of buffer `b`'s declared length.
pub(super) fn fallback_buffer(doc: &Value, b: usize, path: &Path) -> FormatResult<Vec<u8>> {
    let length = doc["buffers"][b]["byteLength"].as_u64().unwrap_or(0);
    if length > MAX_FALLBACK_BYTES {
        return Err(FormatError::item(
            path,
            format!("buffers[{b}]"),
            format!("a fallback buffer of {length} bytes is more than the {MAX_FALLBACK_BYTES} read here"),
        ));
    }
    Ok(vec![0; length as usize])
}

fn field(ext: &Value, name: &str) -> Option<u64> {
    ext.get(name).and_then(Value::as_u64)
}

/// Decodes every compressed view of `doc` into `buffers`.
pub(super) fn decode_views(doc: &Value, buffers: &mut [Vec<u8>], path: &Path) -> FormatResult<()> {
    let Some(views) = doc["bufferViews"].as_array() else {
        return Ok(());
    };
    for (v, view) in views.iter().enumerate() {
        let Some(ext) = view["extensions"].get(EXT_MESHOPT) else {
            continue;
        };
        let item = format!("bufferViews[{v}].extensions.{EXT_MESHOPT}");
        let refuse = |why: String| FormatError::item(path, &item, why);
        let (Some(source), Some(length), Some(stride), Some(count)) = (
            field(ext, "buffer"),
            field(ext, "byteLength"),
            field(ext, "byteStride"),
            field(ext, "count"),
        ) else {
            return Err(refuse(
                "lacks buffer, byteLength, byteStride or count".into(),
            ));
        };
        let offset = field(ext, "byteOffset").unwrap_or(0);
        let mode = ext["mode"].as_str().unwrap_or_default();
        let filter = ext["filter"].as_str().unwrap_or("NONE");
        let size = count
            .checked_mul(stride)
            .filter(|&s| s <= MAX_FALLBACK_BYTES)
            .ok_or_else(|| refuse(format!("{count} elements of {stride} bytes are too many")))?
            as usize;
        let compressed = buffers
            .get(source as usize)
            .and_then(|b| b.get(offset as usize..offset.checked_add(length)? as usize))
            .ok_or_else(|| {
                refuse(format!(
                    "bytes {offset}+{length} lie outside buffers[{source}]"
                ))
            })?
            .to_vec();
        let decoded = match mode {
            "ATTRIBUTES" => attributes(&compressed, stride as usize, count as usize, filter)
                .map_err(|why| refuse(why.to_owned()))?,
            "TRIANGLES" | "INDICES" => indices(
                &compressed,
                stride as usize,
                count as usize,
                mode == "TRIANGLES",
            )
            .map_err(|why| refuse(why.to_owned()))?,
            other => {
                return Err(refuse(format!(
                    "mode {other:?} is not ATTRIBUTES, TRIANGLES or INDICES"
                )))
            }
        };
        let target = view["buffer"].as_u64().unwrap_or(0) as usize;
        let at = view["byteOffset"].as_u64().unwrap_or(0) as usize;
        let room = view["byteLength"].as_u64().unwrap_or(0) as usize;
        if room < size {
            return Err(refuse(format!(
                "decodes to {size} bytes, more than the view's {room}"
            )));
        }
        let dst = buffers
            .get_mut(target)
            .and_then(|b| b.get_mut(at..at.checked_add(size)?))
            .ok_or_else(|| {
                refuse(format!(
                    "its view's bytes {at}+{size} lie outside buffers[{target}]"
                ))
            })?;
        dst.copy_from_slice(&decoded);
    }
    Ok(())
}

/// A vertex stream of `count` elements of `N` bytes.
fn vertices<const N: usize>(compressed: &[u8], count: usize) -> Result<Vec<u8>, &'static str> {
    let mut out = vec![[0u8; N]; count];
    meshopt_rs::vertex::buffer::decode_vertex_buffer(&mut out, compressed)
        .map_err(|_| "is not a valid meshopt vertex stream")?;
    Ok(out.into_iter().flatten().collect())
}

macro_rules! by_stride {
    ($stride:expr, $compressed:expr, $count:expr, $($n:literal)*) => {
        match $stride {
            $($n => vertices::<$n>($compressed, $count),)*
            _ => Err("byteStride must be a multiple of 4 from 4 to 256"),
        }
    };
}

fn attributes(
    compressed: &[u8],
    stride: usize,
    count: usize,
    filter: &str,
) -> Result<Vec<u8>, &'static str> {
    let mut data = by_stride!(stride, compressed, count,
        4 8 12 16 20 24 28 32 36 40 44 48 52 56 60 64 68 72 76 80 84 88 92 96 100 104 108 112 116 120
        124 128 132 136 140 144 148 152 156 160 164 168 172 176 180 184 188 192 196 200 204 208 212
        216 220 224 228 232 236 240 244 248 252 256)?;
    let words16 = |data: &[u8]| -> Vec<[u16; 4]> {
        data.chunks_exact(8)
            .map(|c| [0, 2, 4, 6].map(|k| u16::from_le_bytes([c[k], c[k + 1]])))
            .collect()
    };
    let bytes16 = |words: &[[u16; 4]]| -> Vec<u8> {
        words
            .iter()
            .flatten()
            .flat_map(|w| w.to_le_bytes())
            .collect()
    };
    match (filter, stride) {
        ("NONE", _) => {}
        ("OCTAHEDRAL", 4) => {
            let mut q: Vec<[u8; 4]> = data
                .chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect();
            decode_filter_oct_8(&mut q);
            data = q.into_iter().flatten().collect();
        }
        ("OCTAHEDRAL", 8) => {
            let mut q = words16(&data);
            decode_filter_oct_16(&mut q);
            data = bytes16(&q);
        }
        ("QUATERNION", 8) => {
            let mut q = words16(&data);
            decode_filter_quat(&mut q);
            data = bytes16(&q);
        }
        ("EXPONENTIAL", _) => {
            let mut q: Vec<u32> = data
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            decode_filter_exp(&mut q);
            data = q.into_iter().flat_map(u32::to_le_bytes).collect();
        }
        ("OCTAHEDRAL" | "QUATERNION", _) => {
            return Err("this filter needs byteStride 4 or 8 (quaternions 8)")
        }
        _ => return Err("filter is not NONE, OCTAHEDRAL, QUATERNION or EXPONENTIAL"),
    }
    Ok(data)
}

fn indices(
    compressed: &[u8],
    stride: usize,
    count: usize,
    triangles: bool,
) -> Result<Vec<u8>, &'static str> {
    if stride != 2 && stride != 4 {
        return Err("index byteStride must be 2 or 4");
    }
    if !triangles {
        // Index sequences (lines, points) are gated behind meshopt-rs's
        // experimental feature; movemap reads triangles alone anyway.
        return Err("mode INDICES (an index sequence, for lines or points) is not decoded here; only TRIANGLES");
    }
    if !count.is_multiple_of(3) {
        return Err("TRIANGLES needs a count that is a multiple of 3");
    }
    let mut out = vec![0u32; count];
    meshopt_rs::index::buffer::decode_index_buffer(&mut out, compressed)
        .map_err(|_| "is not a valid meshopt index stream")?;
    Ok(if stride == 2 {
        out.iter().flat_map(|&i| (i as u16).to_le_bytes()).collect()
    } else {
        out.iter().flat_map(|&i| i.to_le_bytes()).collect()
    })
}
