//! `twinvault bench store`: object write cost against raw writes, commit latency,
//! history queries on 30 years against 1 year of history, the bytes of a local
//! update, and the crash test.

use std::path::Path;

use rand::SeedableRng;
use rand::rngs::StdRng;
use serde_json::json;
use twinvault_schema::record::{AssetKind, FieldConfig};
use twinvault_store::Store;
use twinvault_store::bricks::write_grid;

use super::history::{History, Mix, commit_field, commit_latency, interleaved_queries};
use super::store_write::{raw_append_syncs, write_ratio};
use super::{median, quantile_ms};
use crate::demo_data::{deck_field, smooth_noise};
use crate::output::Output;
use crate::progress::progress_bar;

const ASSET: &str = "bench-bridge";

struct Sizes {
    live_tracks: u64,
    crash_rounds: usize,
    write_objects: usize,
    commit_samples: usize,
    query_samples: usize,
}

pub(super) fn run(
    quick: bool,
    dir: Option<&Path>,
    tracks: Option<u64>,
    crash_rounds: Option<usize>,
    out: Output,
) -> anyhow::Result<()> {
    let sizes = if quick {
        Sizes {
            live_tracks: 1000,
            crash_rounds: 20,
            write_objects: 64,
            commit_samples: 100,
            query_samples: 2000,
        }
    } else {
        Sizes {
            live_tracks: 10_000,
            crash_rounds: 200,
            write_objects: 256,
            commit_samples: 500,
            query_samples: 10_000,
        }
    };
    let sizes = Sizes {
        live_tracks: tracks.unwrap_or(sizes.live_tracks),
        crash_rounds: crash_rounds.unwrap_or(sizes.crash_rounds),
        ..sizes
    };
    let scratch = super::scratch_dir("twinvault-bench-", dir)?;
    let root = scratch.path();

    let write = write_ratio(&root.join("write"), sizes.write_objects)?;
    let mut one_year = History::build(&root.join("history-1y"), 1, sizes.live_tracks)?;
    let mut thirty = History::build(&root.join("history-30y"), 30, sizes.live_tracks)?;
    let commits = commit_latency(&thirty, sizes.commit_samples)?;
    // Growth with unrelated history on the same recent queries in both stores;
    // absolute latencies over the whole history (the harder mix: most of the
    // 30-year store is read from disk into sled's cache). Each mix on the stores
    // opened afresh.
    let mut mix_times = Vec::new();
    for mix in [Mix::Recent, Mix::Uniform] {
        (one_year, thirty) = (one_year.reopened()?, thirty.reopened()?);
        mix_times.push(interleaved_queries(
            &[&one_year, &thirty],
            sizes.query_samples,
            mix,
        )?);
    }
    let (recent, uniform) = (&mix_times[0], &mix_times[1]);
    let (u1, u30, r1, r30) = (&uniform[0], &uniform[1], &recent[0], &recent[1]);
    let raw_syncs = raw_append_syncs(&root.join("raw-sync"), sizes.commit_samples)?;
    let p99 = |d: &[std::time::Duration]| quantile_ms(d, 0.99);
    let mut epoch_ms: Vec<f64> = thirty
        .epoch_commits
        .iter()
        .map(|d| d.as_secs_f64() * 1e3)
        .collect();
    let local = local_update(&root.join("local"))?;
    let exe = std::env::current_exe()?;
    let bar = progress_bar(sizes.crash_rounds as u64, "crash rounds (SIGKILL)");
    let crash = crate::crash::run_rounds(&exe, &root.join("crash"), sizes.crash_rounds, 7, |n| {
        bar.set_position(n as u64)
    })?;
    bar.finish_and_clear();

    let growth = |a: &[std::time::Duration], b: &[std::time::Duration]| p99(a) / p99(b);
    let track_growth = growth(&r30.track_history, &r1.track_history);
    let as_of_growth = growth(&r30.as_of, &r1.as_of);
    let track_growth_uniform = growth(&u30.track_history, &u1.track_history);
    let as_of_growth_uniform = growth(&u30.as_of, &u1.as_of);
    let report = json!({
        "write_ratio_vs_raw": write.ratio,
        "write_ratio_vs_raw_parallel": write.ratio_vs_parallel,
        "write_raw_mb_s": write.raw_mb_s,
        "write_objects_mb_s": write.objects_mb_s,
        "write_object_bytes": 65_536,
        "write_compression_ratio": write.compression,
        "commit_p99_ms": p99(&commits.commit),
        "commit_median_ms": quantile_ms(&commits.commit, 0.5),
        "raw_append_sync_p99_ms": p99(&raw_syncs),
        "raw_append_sync_median_ms": quantile_ms(&raw_syncs, 0.5),
        "commit_with_bricks_p99_ms": p99(&commits.with_bricks),
        "commit_with_bricks_median_ms": quantile_ms(&commits.with_bricks, 0.5),
        "epoch_defects_commit_median_ms": median(&mut epoch_ms),
        "track_history_p99_ms": p99(&u30.track_history),
        "track_history_median_ms": quantile_ms(&u30.track_history, 0.5),
        "as_of_p99_ms": p99(&u30.as_of),
        "as_of_median_ms": quantile_ms(&u30.as_of, 0.5),
        "history_growth_ratio": track_growth.max(as_of_growth),
        "track_history_growth_ratio": track_growth,
        "track_history_p99_ms_recent": p99(&r30.track_history),
        "track_history_p99_ms_recent_1y": p99(&r1.track_history),
        "track_history_median_ms_recent": quantile_ms(&r30.track_history, 0.5),
        "track_history_median_ms_recent_1y": quantile_ms(&r1.track_history, 0.5),
        "as_of_growth_ratio": as_of_growth,
        "as_of_p99_ms_recent": p99(&r30.as_of),
        "as_of_p99_ms_recent_1y": p99(&r1.as_of),
        "as_of_median_ms_recent": quantile_ms(&r30.as_of, 0.5),
        "as_of_median_ms_recent_1y": quantile_ms(&r1.as_of, 0.5),
        "history_growth_ratio_uniform": track_growth_uniform.max(as_of_growth_uniform),
        "track_history_p99_ms_uniform_1y": p99(&u1.track_history),
        "as_of_p99_ms_uniform_1y": p99(&u1.as_of),
        "history": {
            "years": 30,
            "epochs": thirty.epochs,
            "live_tracks_per_epoch": sizes.live_tracks,
            "tracks_total": thirty.tracks_total(),
            "measurements": thirty.epochs as u64 * thirty.live,
            "build_s": thirty.build_s,
            "query_samples": sizes.query_samples,
            "recent_queries": "tracks first seen 4 epochs before the end, dates of the last year: the same data in both stores",
            "uniform_queries": "any track seen four times, any date",
            "commit_samples": sizes.commit_samples,
        },
        "local_update_bytes_fraction": local.fraction,
        "local_update_changed_bricks": local.changed,
        "local_update_total_bricks": local.total,
        "local_update_new_objects": local.new_objects,
        "crash_rounds": crash.rounds,
        "crash_commits_reported": crash.commits_reported,
        "crash_commits_missing": crash.commits_missing,
        "crash_fsck_failures": crash.fsck_failures,
        "crash_passed": crash.passed(),
        "quick": quick,
        "goals": {
            "write_ratio_vs_raw": ">= 0.7", "commit_p99_ms": "<= 1", "track_history_p99_ms": "<= 1",
            "as_of_p99_ms": "<= 1", "history_growth_ratio": "<= 1.5", "local_update_bytes_fraction": "<= 0.08",
        },
    });
    out.emit(&report, |r| {
        let mut text = String::from("twinvault bench store\n");
        for (key, value) in r.as_object().into_iter().flatten() {
            if !value.is_object() {
                text.push_str(&format!("  {key:<32} {value}\n"));
            }
        }
        text
    })?;
    if !crash.passed() {
        anyhow::bail!("crash test failed: {}", crash.problems.join("; "));
    }
    Ok(())
}

struct LocalUpdate {
    fraction: f64,
    changed: usize,
    total: usize,
    new_objects: u64,
}

/// A 128³ field (density + 3 colour channels, 16³ bricks) and a version that
/// changes 5 % of its bricks: bytes of the new objects over the full field's.
fn local_update(dir: &Path) -> anyhow::Result<LocalUpdate> {
    let store = Store::init(dir)?;
    store.create_asset(ASSET, AssetKind::Bridge, "benchmark bridge", "bench")?;
    let mut grid = deck_field(128, 5);
    let b = 16;
    let stats = store.objects().stats();
    let (tree, full_tree) = write_grid(store.objects(), &grid, b, FieldConfig::default())?;
    let full_bytes = stats.stored_bytes();
    let base = commit_field(&store, None, tree, 0)?;
    let total = full_tree.bricks.len();
    let changed = (total as f64 * 0.05).ceil() as usize;
    let mut rng = StdRng::seed_from_u64(11);
    let mut picked = rand::seq::index::sample(&mut rng, total, changed).into_vec();
    picked.sort_unstable();
    let per_axis = 128 / b;
    for &i in &picked {
        let (bx, by, bz) = (
            i % per_axis,
            (i / per_axis) % per_axis,
            i / (per_axis * per_axis),
        );
        for z in bz * b..(bz + 1) * b {
            for y in by * b..(by + 1) * b {
                for x in bx * b..(bx + 1) * b {
                    let v = grid.voxel_mut(x, y, z);
                    v[0] = v[0] * 0.5 + smooth_noise(x, y, z, 3, 99);
                }
            }
        }
    }
    let (before_bytes, before_objects) = (stats.stored_bytes(), stats.objects());
    let (tree, _) = write_grid(store.objects(), &grid, b, FieldConfig::default())?;
    commit_field(&store, Some(base.id), tree, 86_400)?;
    let diff = store.diff(ASSET, &base.id.to_hex(), "main")?;
    anyhow::ensure!(
        diff.changed_bricks.as_ref().map(Vec::len) == Some(changed),
        "diff reports {:?} changed bricks, {changed} were changed",
        diff.changed_bricks.map(|b| b.len())
    );
    Ok(LocalUpdate {
        fraction: (stats.stored_bytes() - before_bytes) as f64 / full_bytes as f64,
        changed,
        total,
        new_objects: stats.objects() - before_objects,
    })
}
