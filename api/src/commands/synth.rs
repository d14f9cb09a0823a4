//! `twinvault synth`: the project's synthetic inspection data, with a progress bar.

use std::time::Instant;

use twinvault_ingest::synth::{Scene, SynthConfig, write_scene};

use crate::cli::SynthArgs;
use crate::output::Output;
use crate::progress::progress_bar;

pub(crate) fn run(args: &SynthArgs, out: Output) -> anyhow::Result<()> {
    let scene: Scene = args
        .scene
        .parse()
        .map_err(|e: String| anyhow::anyhow!("--scene: {e}"))?;
    let config = SynthConfig {
        scene,
        seed: args.seed,
        views: args.views,
        closeups: args.closeups,
        epochs: args.epochs.clone(),
        width: args.width,
        height: args.height,
        closeup_footprint_mm: args.closeup_footprint_mm,
        ..SynthConfig::default()
    };
    let bar = progress_bar(0, "rendering");
    let start = Instant::now();
    let summary = write_scene(&config, &args.out, &mut |p| {
        bar.set_length(p.images_total as u64);
        bar.set_position(p.images_done as u64);
    })?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    out.emit(
        &serde_json::json!({ "summary": summary, "wall_s": seconds }),
        |_| {
            format!(
                "{} {}: {} epochs, {} images, {} ground-truth points in {:.1} s -> {}",
                scene.name(),
                args.seed,
                summary.epochs.len(),
                summary.images,
                summary.points,
                seconds,
                args.out.display()
            )
        },
    )
}
