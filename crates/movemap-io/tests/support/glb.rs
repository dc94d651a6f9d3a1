//! A GLB's chunks read and its JSON edited in place, for tests of both crates
//! (the command line's include this file by path).
#![allow(dead_code)]

/// The JSON chunk (parsed) and the BIN chunk of a GLB.
pub fn glb_chunks(bytes: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
    let json = serde_json::from_slice(&bytes[20..20 + json_len]).expect("JSON chunk");
    (json, bytes[20 + json_len + 8..].to_vec())
}

/// The GLB with its JSON chunk changed by `edit`, the BIN chunk as it was.
pub fn edit_glb_json(bytes: &[u8], edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
    let mut document: serde_json::Value =
        serde_json::from_slice(&bytes[20..20 + json_len]).expect("JSON chunk");
    edit(&mut document);
    let mut json = serde_json::to_vec(&document).expect("json");
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let bin = &bytes[20 + json_len..];
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((12 + 8 + json.len() + bin.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(bin);
    out
}
