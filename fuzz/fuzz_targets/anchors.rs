//! Fuzz target: anchor files and anchor templates must parse or give an
//! error, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::path::Path::new("fuzz.json");
    let _ = movemap_io::anchors_json::parse_anchors(data, path);
    let mesh = movemap_io::obj::read_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\n", path);
    if let Ok(mesh) = mesh {
        let _ = movemap_io::template_json::anchors_from_template(&mesh, data, path);
    }
});
