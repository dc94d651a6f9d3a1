//! Fuzz target: ARKit weight files (Live Link Face CSV, CSV, JSON) and live
//! datagrams (Live Link Face, VMC/OSC) must parse or give an error, never
//! panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use movemap_io::arkit_weights::{read_weights, WeightScale};
use movemap_io::live::{parse_live_link, parse_osc};

fuzz_target!(|data: &[u8]| {
    let _ = read_weights(data, Path::new("fuzz.csv"), None, None, WeightScale::Auto);
    let _ = parse_live_link(data);
    let _ = parse_osc(data, &mut |_, _| {});
});
