//! Planar multi-part OpenEXR through the `exr` crate's block API: parts
//! written line by line from the caller's own data and read back line by
//! line into the caller's own buffers, with no image of planes in between.
//!
//! The crate's image API first gathers every channel into a plane of its own
//! and then copies each sample into the file's lines one at a time; for maps
//! of 258 channels that is two copies of ~160 MB and most of the time of a
//! `build-maps`. Here the caller fills a line of each channel, blocks are
//! gathered, compressed and decompressed in parallel in bounded batches, and
//! what comes back is handed to the callers' buffers (one task per group of
//! channels, so that each buffer has a single writer).
//!
//! Written parts are scan lines in increasing order; read parts may be scan
//! lines or tiles of any compression the crate reads, their first
//! resolution level only.

use std::io::{Cursor, Seek, Write};

use exr::block::{self, chunk::Chunk, writer::ChunksWriter, BlockIndex, UncompressedBlock};
use exr::meta::attribute::{ChannelDescription, IntegerBounds, LineOrder, SampleType};
use exr::meta::header::{Header, ImageAttributes, LayerAttributes};
use exr::meta::{BlockDescription, MetaData};
use exr::prelude::{Compression, SmallVec, Vec2};
use half::f16;
use half::slice::{HalfBitsSliceExt, HalfFloatSliceExt};
use rayon::prelude::*;

/// Blocks gathered, compressed or decompressed at once: bounds the memory of
/// a batch to this many lines of a part (~20 MB for 258 channels 338 wide).
const BATCH_BLOCKS: usize = 64;

/// How one channel of a part fills a line `y` (from the part's top) of the
/// part's width: every sample of it (the buffer holds the last line's).
pub(crate) enum Fill<'a> {
    /// Float samples, stored as the channel's [`SampleType::F16`] or
    /// [`SampleType::F32`].
    Float(LineFill<'a, f32>),
    /// Unsigned samples, stored as [`SampleType::U32`].
    Uint(LineFill<'a, u32>),
}

/// Fills line `y` of a channel.
pub(crate) type LineFill<'a, T> = Box<dyn Fn(usize, &mut [T]) + Sync + 'a>;

/// A channel to write.
pub(crate) struct ChannelOut<'a> {
    /// Its name.
    pub name: String,
    /// How it is stored (`Fill::Uint` needs U32, `Fill::Float` F16 or F32).
    pub sample_type: SampleType,
    /// Its lines.
    pub fill: Fill<'a>,
}

/// A part to write: its own attributes (name, position of its data window),
/// its size in pixels and its channels, in any order.
pub(crate) struct PartOut<'a> {
    /// The part's own attributes; `layer_position` places its data window.
    pub attributes: LayerAttributes,
    /// Width and height of its data window.
    pub size: (usize, usize),
    /// Its channels.
    pub channels: Vec<ChannelOut<'a>>,
}

/// A batch of blocks (index in its header, block) and their chunks.
type Compressed<'b> = (&'b [(usize, BlockIndex)], Vec<Chunk>);

/// Writes `parts` (the first is the file's first part) as scan lines with
/// `compression`, the display window `display_size` from the origin.
pub(crate) fn write_parts(
    out: impl Write + Seek + Send,
    display_size: (usize, usize),
    mut parts: Vec<PartOut<'_>>,
    compression: Compression,
) -> exr::error::UnitResult {
    for part in &mut parts {
        // OpenEXR stores a part's channels sorted by name.
        part.channels
            .sort_by(|a, b| a.name.as_bytes().cmp(b.name.as_bytes()));
    }
    let display = IntegerBounds::from_dimensions(display_size);
    let headers: SmallVec<[Header; 3]> = parts
        .iter()
        .map(|part| {
            let channels: SmallVec<[ChannelDescription; 5]> = part
                .channels
                .iter()
                .map(|c| ChannelDescription::named(c.name.as_str(), c.sample_type))
                .collect();
            Header::new(
                part.attributes.layer_name.clone().unwrap_or_default(),
                part.size,
                channels,
            )
            .with_encoding(
                compression,
                BlockDescription::ScanLines,
                LineOrder::Increasing,
            )
            .with_attributes(part.attributes.clone())
            .with_shared_attributes(ImageAttributes::new(display))
        })
        .collect();
    block::write(out, headers, true, |meta, writer| {
        let blocks: Vec<(usize, BlockIndex)> =
            block::enumerate_ordered_header_block_indices(&meta.headers).collect();
        let compress = |batch: &[(usize, BlockIndex)]| -> exr::error::Result<Vec<Chunk>> {
            batch
                .par_iter()
                .map(|(_, index)| {
                    let data = gather_block(&parts[index.layer], index);
                    let header = &meta.headers[index.layer];
                    if compression == Compression::RLE && cfg!(target_endian = "little") {
                        rle_chunk(header, index, &data)
                    } else {
                        UncompressedBlock {
                            index: *index,
                            data,
                        }
                        .compress_to_chunk(&meta.headers)
                    }
                })
                .collect()
        };
        // Each batch is written while the next is compressed.
        let mut pending: Option<Compressed<'_>> = None;
        for batch in blocks.chunks(BATCH_BLOCKS).map(Some).chain([None]) {
            let mut write_pending = |pending: Option<Compressed<'_>>| {
                for ((index_in_header, _), chunk) in
                    pending.into_iter().flat_map(|(b, c)| b.iter().zip(c))
                {
                    writer.write_chunk(*index_in_header, chunk)?;
                }
                exr::error::UnitResult::Ok(())
            };
            let (written, compressed) = rayon::join(
                || write_pending(pending.take()),
                || batch.map(|b| compress(b).map(|c| (b, c))).transpose(),
            );
            written?;
            pending = compressed?;
        }
        Ok(())
    })
}

/// A scan-line block compressed with OpenEXR's RLE, as the crate's own
/// encoder does it (bytes split into two halves by parity, each byte the
/// difference to the one before plus 128, then runs of a repeated byte as
/// `n - 1, byte` and other bytes as `-n, bytes…`), but with runs found a
/// word at a time: the maps' lines are mostly runs (zeros), and the crate's
/// byte-by-byte encoder was two thirds of `build-maps`' writing. The block
/// is stored raw where that is not smaller, as OpenEXR prescribes.
/// `data_le`: the block's bytes, little-endian.
fn rle_chunk(header: &Header, index: &BlockIndex, data_le: &[u8]) -> exr::error::Result<Chunk> {
    let compressed = rle_compress(data_le);
    let y = i32::try_from(index.pixel_position.1)
        .map_err(|_| exr::error::Error::Invalid("block position".into()))?;
    Ok(Chunk {
        layer_index: index.layer,
        compressed_block: exr::block::chunk::CompressedBlock::ScanLine(
            exr::block::chunk::CompressedScanLineBlock {
                y_coordinate: y + header.own_attributes.layer_position.1,
                compressed_pixels_le: if compressed.len() < data_le.len() {
                    compressed
                } else {
                    data_le.to_vec()
                },
            },
        ),
    })
}

/// Bytes 0, 2, 4 and 6 of a little-endian word, in that order.
fn gather_even(word: u64) -> u32 {
    let x = word & 0x00FF_00FF_00FF_00FF;
    let x = (x | (x >> 8)) & 0x0000_FFFF_0000_FFFF;
    ((x | (x >> 16)) & 0xFFFF_FFFF) as u32
}

/// OpenEXR's RLE of `data` (see [`rle_chunk`]).
pub(crate) fn rle_compress(data: &[u8]) -> Vec<u8> {
    const MIN_RUN: usize = 3;
    const MAX_RUN: usize = 128;
    const MAX_LITERAL: usize = 127;
    let n = data.len();
    // Split by parity, 8 pairs at a time in two words.
    let half = n.div_ceil(2);
    let mut t = vec![0u8; n];
    {
        let (even, odd) = t.split_at_mut(half);
        let pairs = n / 2;
        let whole = pairs / 8 * 8;
        for ((e, o), p) in even[..whole]
            .chunks_exact_mut(8)
            .zip(odd[..whole].chunks_exact_mut(8))
            .zip(data[..2 * whole].chunks_exact(16))
        {
            let word = |k: usize| u64::from_le_bytes(p[k..k + 8].try_into().unwrap_or([0; 8]));
            let (w0, w1) = (word(0), word(8));
            let low = u64::from(gather_even(w0)) | u64::from(gather_even(w1)) << 32;
            let high = u64::from(gather_even(w0 >> 8)) | u64::from(gather_even(w1 >> 8)) << 32;
            e.copy_from_slice(&low.to_le_bytes());
            o.copy_from_slice(&high.to_le_bytes());
        }
        for k in whole..pairs {
            even[k] = data[2 * k];
            odd[k] = data[2 * k + 1];
        }
        if n % 2 == 1 {
            even[half - 1] = data[n - 1];
        }
    }
    // Each byte the difference to the one before, plus 128.
    let mut u = vec![0u8; n];
    if let Some(&first) = t.first() {
        u[0] = first;
        for ((d, &b), &a) in u[1..].iter_mut().zip(&t[1..]).zip(&t[..n - 1]) {
            *d = b.wrapping_sub(a).wrapping_add(128);
        }
    }
    drop(t);
    // The length of the run of equal bytes at `start`, at most MAX_RUN.
    let run_at = |start: usize| -> usize {
        let value = u[start];
        let end = (start + MAX_RUN).min(n);
        let mut at = start + 1;
        let splat = u64::from_ne_bytes([value; 8]);
        while at + 8 <= end {
            let word = u64::from_ne_bytes(u[at..at + 8].try_into().unwrap_or([0; 8]));
            let differ = word ^ splat;
            if differ != 0 {
                // Bytes are in memory order in a little-endian word.
                at += if cfg!(target_endian = "little") {
                    differ.trailing_zeros() as usize / 8
                } else {
                    differ.leading_zeros() as usize / 8
                };
                return at - start;
            }
            at += 8;
        }
        while at < end && u[at] == value {
            at += 1;
        }
        at - start
    };
    // Where the next MIN_RUN equal bytes start, from `from`, before `limit`
    // (or `limit`): 16 places at a time.
    let triple_from = |from: usize, limit: usize| -> usize {
        let mut at = from;
        while at + 18 <= n && at + 16 <= limit {
            let a = &u[at..at + 18];
            let mut mask = 0u32;
            for k in 0..16 {
                mask |= u32::from(a[k] == a[k + 1] && a[k + 1] == a[k + 2]) << k;
            }
            if mask != 0 {
                return at + mask.trailing_zeros() as usize;
            }
            at += 16;
        }
        while at < limit {
            if at + 2 < n && u[at] == u[at + 1] && u[at] == u[at + 2] {
                return at;
            }
            at += 1;
        }
        limit
    };
    let mut out = Vec::with_capacity(n / 4 + 16);
    let mut start = 0;
    while start < n {
        let run = run_at(start);
        if run >= MIN_RUN {
            out.push((run - 1) as u8);
            out.push(u[start]);
            start += run;
            continue;
        }
        // A literal up to the next run of MIN_RUN equal bytes.
        let limit = (start + MAX_LITERAL).min(n);
        let end = triple_from(start + run, limit).max(start + 1);
        out.push((-((end - start) as i32)) as u8);
        out.extend_from_slice(&u[start..end]);
        start = end;
    }
    out
}

/// The native-endian bytes of one block: for each of its lines, each
/// channel's line in turn.
fn gather_block(part: &PartOut<'_>, index: &BlockIndex) -> Vec<u8> {
    let width = part.size.0;
    let line_bytes: usize = part
        .channels
        .iter()
        .map(|c| c.sample_type.bytes_per_sample() * width)
        .sum();
    let mut data = Vec::with_capacity(line_bytes * index.pixel_size.1);
    let mut floats = vec![0f32; width];
    let mut halves = vec![f16::ZERO; width];
    let mut uints = vec![0u32; width];
    let first = index.pixel_position.1;
    for y in first..first + index.pixel_size.1 {
        for channel in &part.channels {
            match &channel.fill {
                Fill::Float(fill) => {
                    fill(y, &mut floats);
                    if channel.sample_type == SampleType::F16 {
                        halves.convert_from_f32_slice(&floats);
                        data.extend_from_slice(bytemuck::cast_slice(halves.reinterpret_cast()));
                    } else {
                        data.extend_from_slice(bytemuck::cast_slice(&floats));
                    }
                }
                Fill::Uint(fill) => {
                    fill(y, &mut uints);
                    data.extend_from_slice(bytemuck::cast_slice(&uints));
                }
            }
        }
    }
    data
}

/// One channel's samples on one line of a block, as stored.
#[derive(Clone, Copy)]
pub(crate) struct LineIn<'a> {
    sample_type: SampleType,
    bytes: &'a [u8],
}

impl LineIn<'_> {
    /// How many samples.
    pub(crate) fn len(self) -> usize {
        self.bytes.len() / self.sample_type.bytes_per_sample()
    }

    /// Whether every sample is stored as zero bits (+0.0, or 0).
    pub(crate) fn is_zero(self) -> bool {
        let (head, words, tail) = bytemuck::pod_align_to::<u8, u64>(self.bytes);
        head.iter().all(|&b| b == 0)
            && words.iter().all(|&w| w == 0)
            && tail.iter().all(|&b| b == 0)
    }

    /// The samples as f32 (unsigned ones converted), into `out[..len]`.
    pub(crate) fn to_f32(self, out: &mut [f32]) {
        let out = &mut out[..self.len()];
        match self.sample_type {
            SampleType::F16 => match bytemuck::try_cast_slice::<u8, u16>(self.bytes) {
                // Aligned (as blocks are): the whole line at once, F16C
                // where the processor has it.
                Ok(bits) => bits.reinterpret_cast::<f16>().convert_to_f32_slice(out),
                Err(_) => {
                    for (o, b) in out.iter_mut().zip(self.bytes.chunks_exact(2)) {
                        *o = f16::from_ne_bytes([b[0], b[1]]).to_f32();
                    }
                }
            },
            SampleType::F32 => {
                for (o, b) in out.iter_mut().zip(self.bytes.chunks_exact(4)) {
                    *o = f32::from_ne_bytes([b[0], b[1], b[2], b[3]]);
                }
            }
            SampleType::U32 => {
                for (o, b) in out.iter_mut().zip(self.bytes.chunks_exact(4)) {
                    *o = u32::from_ne_bytes([b[0], b[1], b[2], b[3]]) as f32;
                }
            }
        }
    }

    /// The samples as u32 into `out[..len]`, or `false` where they are not
    /// stored as unsigned.
    pub(crate) fn to_u32(self, out: &mut [u32]) -> bool {
        if self.sample_type != SampleType::U32 {
            return false;
        }
        for (o, b) in out.iter_mut().zip(self.bytes.chunks_exact(4)) {
            *o = u32::from_ne_bytes([b[0], b[1], b[2], b[3]]);
        }
        true
    }
}

/// Where some channels of a part go: `sink(x, y, lines)` gets, for a run of
/// the part's pixels starting at `(x, y)` (from the data window's top left),
/// the samples of each of `channels` (indices into the part's channel list),
/// in that order. One group is fed by one task at a time.
pub(crate) struct Group<'a> {
    /// The channels, as indices into the part's header's channel list.
    pub channels: Vec<usize>,
    /// Takes their lines.
    pub sink: LineSink<'a>,
}

/// Takes the lines of a group's channels at `(x, y)`.
pub(crate) type LineSink<'a> = Box<dyn FnMut(usize, usize, &[LineIn<'_>]) + Send + 'a>;

/// The headers of a file, read without its pixels.
pub(crate) fn read_meta(bytes: &[u8]) -> exr::error::Result<MetaData> {
    Ok(block::read(Cursor::new(bytes), false)?.into_meta_data())
}

/// Reads part `part` of the file in `bytes` (first resolution level) into
/// `groups`. Channels that are subsampled are refused.
pub(crate) fn read_part(
    bytes: &[u8],
    part: usize,
    groups: &mut [Group<'_>],
) -> exr::error::UnitResult {
    let reader = block::read(Cursor::new(bytes), false)?;
    let meta = reader.meta_data().clone();
    let header = meta
        .headers
        .get(part)
        .ok_or_else(|| exr::error::Error::Invalid("part index".into()))?;
    let channels = &header.channels.list;
    if channels.iter().any(|c| c.sampling != Vec2(1, 1)) {
        return Err(exr::error::Error::NotSupported(
            "subsampled channels".into(),
        ));
    }
    if groups
        .iter()
        .any(|g| g.channels.iter().any(|&c| c >= channels.len()))
    {
        return Err(exr::error::Error::Invalid("channel index".into()));
    }
    // Where each channel's line starts within a line of a block, per
    // sample of the block's width.
    let offsets: Vec<usize> = channels
        .iter()
        .scan(0, |at, c| {
            let start = *at;
            *at += c.sample_type.bytes_per_sample();
            Some(start)
        })
        .collect();
    let mut chunks = reader
        .filter_chunks(false, |_, _, index| {
            index.layer == part && index.level == Vec2(0, 0)
        })?
        .peekable();
    while chunks.peek().is_some() {
        let batch: Vec<Chunk> = chunks
            .by_ref()
            .take(BATCH_BLOCKS)
            .collect::<exr::error::Result<_>>()?;
        let blocks: Vec<UncompressedBlock> = batch
            .into_par_iter()
            .map(|chunk| UncompressedBlock::decompress_chunk(chunk, &meta, false))
            .collect::<exr::error::Result<_>>()?;
        for b in &blocks {
            let (x, y) = (b.index.pixel_position.0, b.index.pixel_position.1);
            let (w, h) = (b.index.pixel_size.0, b.index.pixel_size.1);
            if x + w > header.layer_size.0
                || y + h > header.layer_size.1
                || b.data.len() != w * h * header.channels.bytes_per_pixel
            {
                return Err(exr::error::Error::Invalid("block outside its part".into()));
            }
        }
        groups.par_iter_mut().for_each(|group| {
            let mut lines = Vec::with_capacity(group.channels.len());
            for b in &blocks {
                let (x, y) = (b.index.pixel_position.0, b.index.pixel_position.1);
                let (w, h) = (b.index.pixel_size.0, b.index.pixel_size.1);
                let line_bytes = w * header.channels.bytes_per_pixel;
                for row in 0..h {
                    let line = &b.data[row * line_bytes..(row + 1) * line_bytes];
                    lines.clear();
                    lines.extend(group.channels.iter().map(|&c| {
                        let sample_type = channels[c].sample_type;
                        let start = offsets[c] * w;
                        LineIn {
                            sample_type,
                            bytes: &line[start..start + sample_type.bytes_per_sample() * w],
                        }
                    }));
                    (group.sink)(x, y + row, &lines);
                }
            }
        });
    }
    Ok(())
}

/// The index of the channel named `name` in `header`'s list.
pub(crate) fn channel_index(header: &Header, name: &str) -> Option<usize> {
    header.channels.list.iter().position(|c| c.name == *name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use exr::prelude::{read, AnyChannels, FlatSamples, Layer, ReadChannels, ReadLayers};
    use proptest::prelude::*;

    /// A one-part file of one u32 channel `width` wide holding `values`
    /// line after line, written with `compression`, and what the `exr`
    /// crate's own image reader makes of it.
    fn round_trip(values: &[u32], width: usize, compression: Compression) -> Vec<u32> {
        let height = values.len() / width;
        let part = PartOut {
            attributes: LayerAttributes::named("p"),
            size: (width, height),
            channels: vec![ChannelOut {
                name: "v".into(),
                sample_type: SampleType::U32,
                fill: Fill::Uint(Box::new(move |y, line: &mut [u32]| {
                    line.copy_from_slice(&values[y * width..(y + 1) * width]);
                })),
            }],
        };
        let mut bytes = Cursor::new(Vec::new());
        write_parts(&mut bytes, (width, height), vec![part], compression).expect("write");
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(Cursor::new(bytes.into_inner()))
            .expect("the exr crate reads it");
        let layer: Layer<AnyChannels<FlatSamples>> = image.layer_data;
        match &layer.channel_data.list[0].sample_data {
            FlatSamples::U32(v) => v.clone(),
            other => panic!("{other:?}"),
        }
    }

    /// Lines made of runs: a value repeated 1–300 times, values from a
    /// small set (long runs of equal bytes) or any (literals).
    fn runs() -> impl Strategy<Value = Vec<u32>> {
        prop::collection::vec(
            (
                prop_oneof![Just(0u32), Just(0x3c00_3c00), any::<u32>(), 0u32..4],
                1usize..300,
            ),
            1..40,
        )
        .prop_map(|runs| {
            runs.into_iter()
                .flat_map(|(v, n)| std::iter::repeat_n(v, n))
                .collect()
        })
    }

    proptest! {
        #[test]
        fn our_rle_is_read_back_exactly_by_the_exr_crate(values in runs(), width in 1usize..70) {
            let mut values = values;
            let height = values.len().div_ceil(width);
            values.resize(width * height, 7);
            prop_assert_eq!(round_trip(&values, width, Compression::RLE), values);
        }
    }

    #[test]
    fn rle_runs_and_literals_at_their_limits_read_back() {
        // Runs of 127, 128, 129 and 1000 bytes, literals of 126–128 and
        // alternating bytes with no run at all.
        for n in [1usize, 2, 3, 127, 128, 129, 1000] {
            let values = vec![0u32; n];
            assert_eq!(round_trip(&values, n, Compression::RLE), values, "{n}");
        }
        let literal: Vec<u32> = (0..300u32).map(|i| i.wrapping_mul(2_654_435_761)).collect();
        for n in [126usize, 127, 128, 300] {
            assert_eq!(
                round_trip(&literal[..n], n, Compression::RLE),
                literal[..n].to_vec(),
                "{n}"
            );
        }
        // Data that RLE cannot make smaller is stored raw.
        let raw = rle_compress(&[1, 2, 3, 4]);
        assert!(raw.len() >= 4, "{raw:?}");
    }
}
