//! Any bytes given to the PLY readers are refused or read, never a panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use twinvault_ingest::geometry::ply;

fuzz_target!(|data: &[u8]| {
    let name = Path::new("fuzz.ply");
    let _ = ply::read_ply_mesh_bytes(data, name);
    let _ = ply::read_ply_points_bytes(data, name);
});
