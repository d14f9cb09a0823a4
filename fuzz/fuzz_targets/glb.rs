//! Any bytes given to the glTF/GLB reader are refused or read, never a panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use twinvault_ingest::geometry::glb;

fuzz_target!(|data: &[u8]| {
    let _ = glb::read_gltf_bytes(data, Path::new("fuzz.glb"));
});
