//! Fuzz target: OpenFace / Py-Feat CSV files must parse or give an error,
//! never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::path::Path::new("fuzz.csv");
    let _ = movemap_io::au_csv::read_au_csv(data, path, 30.0);
});
