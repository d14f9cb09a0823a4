//! `twinvault update`: follow a new epoch with a local update of the twin on
//! `main`, with a progress bar and a summary of what it re-fitted.

use twinvault_compute::jobs::{UpdateJob, UpdateOptions, UpdateReport, run_update};
use twinvault_store::Store;

use crate::cli::UpdateArgs;
use crate::output::Output;
use crate::progress::progress_bar;

fn options(args: &UpdateArgs) -> anyhow::Result<UpdateOptions> {
    let mut o = UpdateOptions::default();
    if !(args.kappa.is_finite() && args.kappa > 0.0) {
        anyhow::bail!("--kappa: {} is not a positive number", args.kappa);
    }
    o.evidence.change.kappa = args.kappa;
    if let Some(seed) = args.seed {
        o.update.refine.seed = seed;
    }
    let f = args.iterations_scale;
    if !(f.is_finite() && f > 0.0) {
        anyhow::bail!("--iterations-scale: {f} is not a positive number");
    }
    let stage = &mut o.update.refine.stage;
    stage.iterations = ((stage.iterations as f64 * f).round() as usize).max(1);
    Ok(o)
}

pub(crate) fn update(
    store: &Store,
    args: &UpdateArgs,
    actor: &str,
    out: Output,
) -> anyhow::Result<()> {
    let job = UpdateJob {
        asset: &args.asset,
        epoch: &args.epoch,
        views: args.views,
        options: options(args)?,
        actor,
        cancel: None,
    };
    let bar = progress_bar(0, "loading the twin and the epoch");
    let report = run_update(store, &job, &mut |p| {
        bar.set_length(p.iterations as u64);
        bar.set_position(p.iteration as u64);
        bar.set_message(match p.stage {
            "evidence" => "matching the new epoch against the twin".to_string(),
            stage => format!("{stage} fit mse {:.5}", p.mse),
        });
    });
    bar.finish_and_clear();
    out.emit(&report?, summary)
}

fn summary(r: &UpdateReport) -> String {
    if !r.created {
        return format!(
            "already updated {} with epoch {}: version {} (parent {}), nothing stored\n",
            r.asset,
            r.epoch,
            &r.version[..12],
            &r.parent[..r.parent.len().min(12)]
        );
    }
    let mean = r.changed_fraction.iter().sum::<f64>() / r.changed_fraction.len().max(1) as f64;
    let mut text = format!(
        "{} {} with epoch {} -> {} (parent {}) in {:.1} s\n  changed pixels {:.2} % over {} images; {} of {} bricks re-fitted, {} new; {} mesh tiles changed\n",
        if r.created {
            "updated"
        } else {
            "already updated"
        },
        r.asset,
        r.epoch,
        &r.version[..12],
        &r.parent[..r.parent.len().min(12)],
        r.seconds,
        100.0 * mean,
        r.changed_fraction.len(),
        r.trainable_bricks,
        r.total_bricks,
        r.new_bricks,
        r.changed_tiles,
    );
    for why in &r.unregistered {
        text.push_str(&format!("  left out, not registered: {why}\n"));
    }
    for m in &r.metrics {
        text.push_str(&format!("  {:<20} {} {}\n", m.name, m.value, m.unit));
    }
    text
}
