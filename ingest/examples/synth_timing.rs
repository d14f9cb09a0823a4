//! Wall time of `twinvault synth` for the must-show configuration: a 4-epoch
//! bridge (months 0, 3, 6, 12) at 320×240, 5 route views + 2 close-ups per epoch.
//!
//! `cargo run --profile demo -p twinvault-ingest --example synth_timing [-- OUT_DIR [tunnel]]`

use std::time::Instant;

use twinvault_ingest::synth::{Scene, SynthConfig, write_scene};

fn main() {
    let mut args = std::env::args().skip(1);
    let out = args
        .next()
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("twinvault-synth-timing"));
    let scene = match args.next().as_deref() {
        Some("tunnel") => Scene::Tunnel,
        _ => Scene::Bridge,
    };
    let config = SynthConfig {
        scene,
        seed: 1,
        ..SynthConfig::default()
    };
    let threads = rayon::current_num_threads();
    let start = Instant::now();
    let summary = write_scene(&config, &out, &mut |_| {}).expect("synth failed");
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{{\"scene\": \"{}\", \"width\": {}, \"height\": {}, \"epochs\": {}, \"frames_per_epoch\": {}, \"images\": {}, \"points\": {}, \"bytes\": {}, \"threads\": {}, \"wall_s\": {:.3}, \"out\": {:?}}}",
        scene.name(),
        config.width,
        config.height,
        summary.epochs.len(),
        summary.epochs[0].frames,
        summary.images,
        summary.points,
        summary.bytes_written,
        threads,
        secs,
        out.display().to_string(),
    );
}
