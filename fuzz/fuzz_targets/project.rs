//! Fuzz target: project files (`*.movemap.json`) must parse or give an
//! error, never panic. Anchor-file names inside are looked up in an empty
//! folder.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let folder = std::env::temp_dir().join("movemap-fuzz-project");
    let _ = movemap_io::project_json::Project::parse(data, &folder.join("fuzz.movemap.json"));
});
