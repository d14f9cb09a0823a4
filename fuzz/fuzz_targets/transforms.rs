//! Any text given to the `transforms.json` reader is refused or read, never a panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use twinvault_ingest::cameras::transforms;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        // A folder that does not exist: every frame is checked, then its image is missing.
        let _ = transforms::read_str(text, Path::new("/nonexistent-twinvault-fuzz/transforms.json"));
    }
});
