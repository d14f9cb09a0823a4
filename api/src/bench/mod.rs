//! `twinvault bench …`: each benchmark prints what it measured next to the baseline
//! it was compared with in the same run, as medians and ratios (these machines are
//! noisy).

mod api;
mod diagnose;
#[cfg(feature = "gpu")]
mod gpu;
mod history;
mod latency;
mod reconstruct;
mod retrieval;
mod segment_cv;
mod store;
mod store_write;
mod synthetic;
mod update;

use std::path::Path;
use std::time::Duration;

use crate::cli::BenchCommand;
use crate::output::Output;

pub fn run(cmd: &BenchCommand, out: Output) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Store {
            quick,
            dir,
            tracks,
            crash_rounds,
        } => store::run(*quick, dir.as_deref(), *tracks, *crash_rounds, out),
        BenchCommand::Reconstruct {
            quick,
            dir,
            scenes,
            views,
            methods,
            iterations_scale,
        } => {
            let scenes = scenes
                .iter()
                .map(|s| {
                    s.parse::<reconstruct::TableScene>()
                        .map_err(|e| anyhow::anyhow!("--scenes: {e}"))
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            let methods = methods
                .iter()
                .map(|m| reconstruct::Method::parse(m))
                .collect::<Result<Vec<_>, _>>()?;
            let table = reconstruct::Table {
                quick: *quick,
                iterations_scale: *iterations_scale,
                scenes,
                view_counts: views.clone(),
                methods,
            };
            reconstruct::run(&table, dir.as_deref(), out)
        }
        BenchCommand::Update {
            quick,
            dir,
            scenes,
            reuse_parent,
        } => {
            let scenes = scenes
                .iter()
                .map(|s| {
                    s.parse()
                        .map_err(|e: String| anyhow::anyhow!("--scenes: {e}"))
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            let bench = update::UpdateBench {
                quick: *quick,
                dir: dir.as_deref(),
                reuse_parent: *reuse_parent,
                scenes: &scenes,
            };
            update::run(&bench, out)
        }
        BenchCommand::Diagnose {
            cases,
            parts,
            synthetic_seed,
        } => diagnose::run(
            &diagnose::DiagnoseOptions {
                cases: cases.as_deref(),
                synthetic_seed: *synthetic_seed,
            },
            parts,
            out,
        ),
        BenchCommand::Api {
            seconds,
            clients,
            connections,
            years,
            tracks,
            dir,
        } => {
            let load = api::ApiLoad {
                seconds: *seconds,
                clients: *clients,
                connections: *connections,
                years: *years,
                tracks: *tracks,
            };
            api::run(load, dir.as_deref(), out)
        }
        BenchCommand::Gpu { size, rays, reps } => gpu_bench(*size, *rays, *reps, out),
    }
}

#[cfg(feature = "gpu")]
fn gpu_bench(size: usize, rays: usize, reps: usize, out: Output) -> anyhow::Result<()> {
    gpu::run(size, rays, reps, out)
}

#[cfg(not(feature = "gpu"))]
fn gpu_bench(_size: usize, _rays: usize, _reps: usize, _out: Output) -> anyhow::Result<()> {
    anyhow::bail!(
        "this twinvault was built without the GPU path: build with `--features twinvault-api/gpu` (tools/bench.sh gpu does)"
    )
}

/// A scratch folder under `dir` (made if missing), else under the system's
/// temporary folder; removed when dropped.
pub(crate) fn scratch_dir(prefix: &str, dir: Option<&Path>) -> std::io::Result<tempfile::TempDir> {
    let parent = match dir {
        Some(d) => {
            std::fs::create_dir_all(d)?;
            d.to_path_buf()
        }
        None => std::env::temp_dir(),
    };
    tempfile::Builder::new().prefix(prefix).tempdir_in(parent)
}

/// The `q`-quantile (0..=1) of `samples`, in milliseconds; nearest-rank.
pub(crate) fn quantile_ms(samples: &[Duration], q: f64) -> f64 {
    if samples.is_empty() {
        return f64::NAN;
    }
    let mut sorted = samples.to_vec();
    sorted.sort();
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1].as_secs_f64() * 1e3
}

/// Resets the kernel's peak-RSS mark (Linux; a no-op elsewhere).
pub(crate) fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// The peak resident set since the last reset, MB (NaN where unknown).
pub(crate) fn peak_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

pub(crate) fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    match values.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => values[n / 2],
        n => 0.5 * (values[n / 2 - 1] + values[n / 2]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_quantiles() {
        let samples: Vec<Duration> = (1..=100).map(Duration::from_millis).collect();
        assert_eq!(quantile_ms(&samples, 0.99), 99.0);
        assert_eq!(quantile_ms(&samples, 0.5), 50.0);
        assert_eq!(median(&mut [3.0, 1.0, 2.0, 10.0]), 2.5);
    }
}
