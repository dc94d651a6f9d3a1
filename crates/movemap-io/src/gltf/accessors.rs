//! Accessor data read with checked arithmetic against each view and buffer,
//! sparse substitution included (the `gltf` crate's reader can panic on
//! crafted input).

use std::path::Path;

use ::gltf::accessor::{DataType, Dimensions};
use movemap_core::glam::Vec3;

use super::buffers::Buffers;
use crate::{FormatError, FormatResult};

/// The bytes of a buffer view, checked against its buffer.
pub(super) fn view_bytes<'b>(
    view: &::gltf::buffer::View,
    buffers: &'b Buffers,
    path: &Path,
) -> FormatResult<&'b [u8]> {
    let item = format!("bufferViews[{}]", view.index());
    let buffer = buffers
        .0
        .get(view.buffer().index())
        .ok_or_else(|| FormatError::item(path, &item, "buffer is missing"))?;
    let end = view.offset().checked_add(view.length());
    end.and_then(|end| buffer.get(view.offset()..end))
        .ok_or_else(|| {
            FormatError::item(
                path,
                &item,
                format!(
                    "bytes {}..{} lie outside its buffer of {} bytes",
                    view.offset(),
                    view.offset() as u128 + view.length() as u128,
                    buffer.len()
                ),
            )
        })
}

pub(super) fn component(bytes: &[u8], ty: DataType, normalized: bool) -> f64 {
    let raw = match ty {
        DataType::I8 => bytes[0] as i8 as f64,
        DataType::U8 => bytes[0] as f64,
        DataType::I16 => i16::from_le_bytes([bytes[0], bytes[1]]) as f64,
        DataType::U16 => u16::from_le_bytes([bytes[0], bytes[1]]) as f64,
        DataType::U32 => u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64,
        DataType::F32 => f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64,
    };
    if !normalized {
        return raw;
    }
    match ty {
        DataType::I8 => (raw / 127.0).max(-1.0),
        DataType::U8 => raw / 255.0,
        DataType::I16 => (raw / 32767.0).max(-1.0),
        DataType::U16 => raw / 65535.0,
        _ => raw,
    }
}

/// Reads `count × dims` components from `bytes` starting at `offset` with `stride`.
#[allow(clippy::too_many_arguments)]
pub(super) fn read_strided(
    bytes: &[u8],
    offset: usize,
    stride: Option<usize>,
    count: usize,
    dims: usize,
    ty: DataType,
    normalized: bool,
    item: &str,
    path: &Path,
    out: &mut Vec<f64>,
) -> FormatResult<()> {
    let size = ty.size();
    let element = size * dims;
    let stride = stride.unwrap_or(element);
    if stride < element {
        return Err(FormatError::item(
            path,
            item,
            format!("byte stride {stride} is smaller than an element ({element} bytes)"),
        ));
    }
    if count == 0 {
        return Ok(());
    }
    let end = stride
        .checked_mul(count - 1)
        .and_then(|s| s.checked_add(element))
        .and_then(|s| s.checked_add(offset));
    if end.is_none_or(|end| end > bytes.len()) {
        return Err(FormatError::item(
            path,
            item,
            format!(
                "{count} elements of {element} bytes (stride {stride}) from offset {offset} do not fit in its buffer view of {} bytes",
                bytes.len()
            ),
        ));
    }
    out.reserve(count * dims);
    for i in 0..count {
        let start = offset + i * stride;
        for d in 0..dims {
            let at = start + d * size;
            out.push(component(&bytes[at..at + size], ty, normalized));
        }
    }
    Ok(())
}

/// Reads an accessor as `f64` components (exact for every glTF component
/// type), applying sparse substitution. `max_count` caps accessors without a
/// buffer view, whose size the file's bytes do not bound.
pub(super) fn read_accessor(
    accessor: &::gltf::Accessor,
    buffers: &Buffers,
    dims_wanted: &[usize],
    max_count: usize,
    path: &Path,
) -> FormatResult<(Vec<f64>, usize)> {
    let item = format!("accessors[{}]", accessor.index());
    let dims = accessor.dimensions().multiplicity();
    // Matrices: only float MAT4 (a skin's inverse bind matrices), whose
    // columns have no padding; MAT2/MAT3 of small components do.
    let matrix_ok =
        accessor.dimensions() == Dimensions::Mat4 && accessor.data_type() == DataType::F32;
    if !dims_wanted.contains(&dims)
        || (matches!(
            accessor.dimensions(),
            Dimensions::Mat2 | Dimensions::Mat3 | Dimensions::Mat4
        ) && !matrix_ok)
    {
        return Err(FormatError::item(
            path,
            &item,
            format!(
                "has {:?} elements; expected {dims_wanted:?} components",
                accessor.dimensions()
            ),
        ));
    }
    let count = accessor.count();
    let ty = accessor.data_type();
    let normalized = accessor.normalized();
    let mut values = Vec::new();
    match accessor.view() {
        Some(view) => {
            let bytes = view_bytes(&view, buffers, path)?;
            read_strided(
                bytes,
                accessor.offset(),
                view.stride(),
                count,
                dims,
                ty,
                normalized,
                &item,
                path,
                &mut values,
            )?;
        }
        None => {
            if count > max_count {
                return Err(FormatError::item(
                    path,
                    &item,
                    format!("has no buffer view and {count} elements, more than the {max_count} allowed here"),
                ));
            }
            values.resize(count * dims, 0.0);
        }
    }
    if let Some(sparse) = accessor.sparse() {
        let n = sparse.count();
        if n > count {
            return Err(FormatError::item(
                path,
                format!("{item}.sparse"),
                format!("replaces {n} elements of an accessor of {count}"),
            ));
        }
        let indices = sparse.indices();
        let index_type = match indices.index_type() {
            ::gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            ::gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            ::gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        let mut index_values = Vec::new();
        read_strided(
            view_bytes(&indices.view(), buffers, path)?,
            indices.offset(),
            None,
            n,
            1,
            index_type,
            false,
            &format!("{item}.sparse.indices"),
            path,
            &mut index_values,
        )?;
        let sparse_values_view = sparse.values().view();
        let mut sparse_values = Vec::new();
        read_strided(
            view_bytes(&sparse_values_view, buffers, path)?,
            sparse.values().offset(),
            None,
            n,
            dims,
            ty,
            normalized,
            &format!("{item}.sparse.values"),
            path,
            &mut sparse_values,
        )?;
        for (k, &index) in index_values.iter().enumerate() {
            let index = index as usize;
            if index >= count {
                return Err(FormatError::item(
                    path,
                    format!("{item}.sparse.indices"),
                    format!("index {index} is out of range ({count} elements)"),
                ));
            }
            values[index * dims..(index + 1) * dims]
                .copy_from_slice(&sparse_values[k * dims..(k + 1) * dims]);
        }
    }
    Ok((values, dims))
}

pub(super) fn to_vec3s(values: &[f64]) -> Vec<Vec3> {
    values
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
        .collect()
}
