//! Fuzz target: the OBJ reader must return a mesh or an error, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = movemap_io::obj::read_obj(data, std::path::Path::new("fuzz.obj"));
});
