//! Fuzz target: the maps reader (the maps and the reference mesh in the
//! extra parts) must return maps or an error, never panic or loop.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::path::Path::new("fuzz.exr");
    let _ = movemap_io::maps_exr::decode_maps_exr(data, path);
    let _ = movemap_io::maps_exr::decode_maps_reference(data, path);
});
