//! Fuzz target: the glTF/GLB reader must return a mesh or an error, never
//! panic. External buffer files are refused (no base folder), so the target
//! reads nothing from disk.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = movemap_io::gltf::read_gltf(data, std::path::Path::new("fuzz.glb"), None);
});
