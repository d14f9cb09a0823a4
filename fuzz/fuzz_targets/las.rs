//! Any bytes given to the LAS reader are refused or read, never a panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use twinvault_ingest::geometry::las;

fuzz_target!(|data: &[u8]| {
    let _ = las::read_las_bytes(data, Path::new("fuzz.las"));
});
