//! Fuzz target: the PLY reader must return a mesh or an error, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = movemap_io::ply::read_ply(data, std::path::Path::new("fuzz.ply"));
});
