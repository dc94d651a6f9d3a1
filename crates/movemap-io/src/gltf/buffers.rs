//! The buffers of a document: the GLB's BIN chunk, `data:` URIs, or files
//! inside the glTF file's own folder (URIs checked after resolving links;
//! absolute paths, `..` and URLs refused).

use std::path::{Component, Path};

use crate::{FormatError, FormatResult};

/// Decoded buffers of a document.
pub(super) struct Buffers(pub(super) Vec<Vec<u8>>);

pub(super) fn percent_decode(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

pub(super) fn decode_data_uri(uri: &str) -> Option<Vec<u8>> {
    use base64::Engine as _;
    let rest = uri.strip_prefix("data:")?;
    let (header, data) = rest.split_once(',')?;
    if !header.ends_with(";base64") {
        return None;
    }
    base64::engine::general_purpose::STANDARD.decode(data).ok()
}

pub(super) fn load_external(
    uri: &str,
    item: &str,
    path: &Path,
    base_dir: Option<&Path>,
) -> FormatResult<Vec<u8>> {
    let refuse = |why: &str| FormatError::item(path, item, format!("URI {uri:?} {why}"));
    let Some(base_dir) = base_dir else {
        return Err(refuse("is an external file, which is not allowed here"));
    };
    let decoded =
        percent_decode(uri).ok_or_else(|| refuse("is not valid percent-encoded UTF-8"))?;
    if decoded.contains(':') || decoded.starts_with('/') || decoded.starts_with('\\') {
        return Err(refuse(
            "is absolute or a URL; only files beside the glTF file can be read",
        ));
    }
    let relative = Path::new(&decoded);
    if relative
        .components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
        || decoded.contains('\\')
    {
        return Err(refuse("leaves the folder of the glTF file"));
    }
    let full = base_dir.join(relative);
    let (Ok(canonical), Ok(canonical_base)) = (full.canonicalize(), base_dir.canonicalize()) else {
        return Err(refuse("names a file that cannot be found"));
    };
    if !canonical.starts_with(&canonical_base) {
        return Err(refuse(
            "leaves the folder of the glTF file (through a link)",
        ));
    }
    std::fs::read(&canonical).map_err(|e| FormatError::io(&canonical, e))
}

pub(super) fn load_buffers(
    document: &::gltf::Document,
    raw: &serde_json::Value,
    blob: Option<Vec<u8>>,
    path: &Path,
    base_dir: Option<&Path>,
) -> FormatResult<Buffers> {
    let mut blob = blob;
    let mut out = Vec::new();
    for buffer in document.buffers() {
        let item = format!("buffers[{}]", buffer.index());
        if super::meshopt::is_fallback(raw, buffer.index()) {
            // Filled below from the compressed views.
            out.push(super::meshopt::fallback_buffer(raw, buffer.index(), path)?);
            continue;
        }
        let data = match buffer.source() {
            ::gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                FormatError::item(path, &item, "refers to a GLB BIN chunk that is missing")
            })?,
            ::gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => decode_data_uri(uri)
                .ok_or_else(|| FormatError::item(path, &item, "data URI is not base64 data"))?,
            ::gltf::buffer::Source::Uri(uri) => load_external(uri, &item, path, base_dir)?,
        };
        if data.len() < buffer.length() {
            return Err(FormatError::item(
                path,
                &item,
                format!(
                    "declares {} bytes but holds {}",
                    buffer.length(),
                    data.len()
                ),
            ));
        }
        out.push(data);
    }
    super::meshopt::decode_views(raw, &mut out, path)?;
    Ok(Buffers(out))
}
