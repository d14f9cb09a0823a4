//! `twinvault bench store`: object write cost against raw writes, commit latency,
//! history queries on 30 years against 1 year of history, the bytes of a local
//! update, and the crash test.

use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde_json::json;
use twinvault_schema::record::{
    AssetKind, Defect, DefectClass, DefectSet, FieldConfig, Measurement, TwinVersion,
};
use twinvault_schema::time::{date_to_unix, parse_date};
use twinvault_store::backend::LocalBackend;
use twinvault_store::bricks::write_grid;
use twinvault_store::{NewVersion, Objects, RefKind, Store};

use super::{median, progress_bar, quantile_ms};
use crate::demo_data::{deck_field, smooth_noise};
use crate::output::Output;

const ASSET: &str = "bench-bridge";
const DAY: i64 = 86_400;

struct Sizes {
    live_tracks: u64,
    crash_rounds: usize,
    write_objects: usize,
    commit_samples: usize,
    query_samples: usize,
}

pub(super) fn run(quick: bool, dir: Option<&Path>, out: Output) -> anyhow::Result<()> {
    let sizes = if quick {
        Sizes {
            live_tracks: 1000,
            crash_rounds: 20,
            write_objects: 64,
            commit_samples: 50,
            query_samples: 500,
        }
    } else {
        Sizes {
            live_tracks: 10_000,
            crash_rounds: 200,
            write_objects: 256,
            commit_samples: 200,
            query_samples: 2000,
        }
    };
    let scratch = tempfile::Builder::new()
        .prefix("twinvault-bench-")
        .tempdir_in(match dir {
            Some(d) => {
                std::fs::create_dir_all(d)?;
                d.to_path_buf()
            }
            None => std::env::temp_dir(),
        })?;
    let root = scratch.path();

    let write = write_ratio(&root.join("write"), sizes.write_objects)?;
    let one_year = history_queries(&root.join("history-1y"), 1, &sizes, false)?;
    let thirty = history_queries(&root.join("history-30y"), 30, &sizes, true)?;
    let local = local_update(&root.join("local"))?;
    let exe = std::env::current_exe()?;
    let bar = progress_bar(sizes.crash_rounds as u64, "crash rounds (SIGKILL)");
    let crash = crate::crash::run_rounds(&exe, &root.join("crash"), sizes.crash_rounds, 7, |n| {
        bar.set_position(n as u64)
    })?;
    bar.finish_and_clear();

    let track_growth = thirty.track_p99_ms / one_year.track_p99_ms;
    let as_of_growth = thirty.as_of_p99_ms / one_year.as_of_p99_ms;
    let report = json!({
        "write_ratio_vs_raw": write.ratio,
        "write_raw_mb_s": write.raw_mb_s,
        "write_objects_mb_s": write.objects_mb_s,
        "write_object_bytes": 65_536,
        "write_compression_ratio": write.compression,
        "commit_p99_ms": thirty.commit_p99_ms,
        "commit_median_ms": thirty.commit_median_ms,
        "commit_with_bricks_p99_ms": thirty.commit_with_bricks_p99_ms,
        "epoch_defects_commit_median_ms": thirty.epoch_commit_median_ms,
        "track_history_p99_ms": thirty.track_p99_ms,
        "track_history_p99_ms_1y": one_year.track_p99_ms,
        "as_of_p99_ms": thirty.as_of_p99_ms,
        "as_of_p99_ms_1y": one_year.as_of_p99_ms,
        "history_growth_ratio": track_growth.max(as_of_growth),
        "track_history_growth_ratio": track_growth,
        "as_of_growth_ratio": as_of_growth,
        "history": {
            "years": 30,
            "epochs": thirty.epochs,
            "live_tracks_per_epoch": sizes.live_tracks,
            "tracks_total": thirty.tracks_total,
            "measurements": thirty.measurements,
            "build_s": thirty.build_s,
            "query_samples": sizes.query_samples,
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

struct WriteResult {
    ratio: f64,
    raw_mb_s: f64,
    objects_mb_s: f64,
    compression: f64,
}

/// Brick-like payloads: smooth floats with texture, as field bricks are.
fn brick_payload(seed: u64) -> Vec<u8> {
    (0..16_384usize)
        .flat_map(|i| {
            let v = smooth_noise(i % 16, (i / 16) % 16, i / 256, 4, seed) * 20.0;
            v.to_le_bytes()
        })
        .collect()
}

/// Object writes (hash, compress, temp file, fsync, rename, directory fsync) over
/// raw write + fsync of the same bytes; alternating rounds, median ratio.
fn write_ratio(dir: &Path, count: usize) -> anyhow::Result<WriteResult> {
    std::fs::create_dir_all(dir)?;
    let objects = Objects::new(Arc::new(LocalBackend::open(dir.join("objects"))?));
    let bar = progress_bar(5, "object writes vs raw");
    let (mut ratios, mut raw_rates, mut obj_rates) = (vec![], vec![], vec![]);
    let mut compression = 0.0;
    for round in 0..5u64 {
        let payloads: Vec<Vec<u8>> = (0..count as u64)
            .map(|i| brick_payload(round * 1_000_003 + i))
            .collect();
        let bytes: usize = payloads.iter().map(Vec::len).sum();
        let raw_dir = dir.join(format!("raw-{round}"));
        std::fs::create_dir_all(&raw_dir)?;
        let start = Instant::now();
        for (i, p) in payloads.iter().enumerate() {
            let mut f = File::create(raw_dir.join(i.to_string()))?;
            f.write_all(p)?;
            f.sync_all()?;
        }
        let raw = start.elapsed().as_secs_f64();
        let stored_before = objects.stats().stored_bytes();
        let start = Instant::now();
        // A version's bricks are written as one batch; 32 is a small local update.
        for chunk in payloads.chunks(32) {
            objects.put_many(chunk.iter().map(Vec::as_slice))?;
        }
        let obj = start.elapsed().as_secs_f64();
        compression = bytes as f64 / (objects.stats().stored_bytes() - stored_before) as f64;
        ratios.push(raw / obj);
        raw_rates.push(bytes as f64 / raw / 1e6);
        obj_rates.push(bytes as f64 / obj / 1e6);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(WriteResult {
        ratio: median(&mut ratios),
        raw_mb_s: median(&mut raw_rates),
        objects_mb_s: median(&mut obj_rates),
        compression,
    })
}

struct HistoryResult {
    epochs: usize,
    tracks_total: u64,
    measurements: u64,
    build_s: f64,
    epoch_commit_median_ms: f64,
    track_p99_ms: f64,
    as_of_p99_ms: f64,
    commit_p99_ms: f64,
    commit_median_ms: f64,
    commit_with_bricks_p99_ms: f64,
}

fn measurement(track: u64, age: u64, date: &str) -> Measurement {
    Measurement {
        track_id: track,
        epoch_date: date.to_string(),
        length_mm: 100.0 + 12.5 * age as f64 + (track % 97) as f64,
        max_width_mm: 0.1 + 0.05 * age as f64,
        mean_width_mm: 0.08 + 0.03 * age as f64,
        condition_state: 1 + (age as u32 / 2).min(3),
        ..Default::default()
    }
}

/// The first epoch that observes track `t` when epoch `e` observes tracks
/// `e·stride .. e·stride + live`.
fn birth_epoch(t: u64, live: u64, stride: u64) -> u64 {
    if t < live { 0 } else { (t - live) / stride + 1 }
}

/// `years` × 4 epochs; each epoch observes `live_tracks` defects, each defect lives
/// four epochs, so the tracks queried have the same length on 1 and 30 years and
/// only the unrelated history grows.
fn history_queries(
    dir: &Path,
    years: usize,
    sizes: &Sizes,
    with_commits: bool,
) -> anyhow::Result<HistoryResult> {
    let store = Store::init(dir)?;
    store.create_asset(ASSET, AssetKind::Bridge, "benchmark bridge", "bench")?;
    let live = sizes.live_tracks;
    let stride = live / 4;
    let epochs = years * 4;
    let base = date_to_unix(parse_date("2027-01-01")?);
    let (field, _) = write_grid(
        store.objects(),
        &deck_field(32, 1),
        8,
        FieldConfig::default(),
    )?;
    let bar = progress_bar(epochs as u64, &format!("{years}-year history"));
    let start = Instant::now();
    let mut epoch_commits = Vec::new();
    let mut parent = None;
    for e in 0..epochs as u64 {
        let valid_time = base + e as i64 * 91 * DAY;
        let date = twinvault_schema::time::format_unix(valid_time)[..10].to_string();
        let first = e * stride;
        let defects = (first..first + live)
            .map(|t| Defect {
                track_id: t,
                class: DefectClass::Crack as i32,
                component_id: format!("girder-{}", t % 12),
                measurement: Some(measurement(t, e - birth_epoch(t, live, stride), &date)),
                ..Default::default()
            })
            .collect();
        let t0 = Instant::now();
        let committed = store.commit(NewVersion {
            asset: ASSET,
            version: TwinVersion {
                parents: parent
                    .iter()
                    .map(twinvault_schema::ObjectId::to_ref)
                    .collect(),
                field: Some(field.to_ref()),
                valid_time,
                author: "bench".into(),
                message: format!("epoch {date}"),
                ..Default::default()
            },
            branch: Some("main"),
            defects: Some(DefectSet {
                epoch_date: date,
                defects,
            }),
            actor: "bench",
        })?;
        epoch_commits.push(t0.elapsed());
        parent = Some(committed.id);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let build_s = start.elapsed().as_secs_f64();
    let tracks_total = (epochs as u64 - 1) * stride + live;

    let mut rng = StdRng::seed_from_u64(years as u64);
    let full_lo = 3 * stride;
    let full_hi = epochs as u64 * stride;
    let mut track_times = Vec::with_capacity(sizes.query_samples);
    let mut as_of_times = Vec::with_capacity(sizes.query_samples);
    for _ in 0..sizes.query_samples {
        let track = rng.gen_range(full_lo..full_hi);
        let t0 = Instant::now();
        let (_, measurements) = store.track_history(ASSET, track)?;
        track_times.push(t0.elapsed());
        anyhow::ensure!(
            measurements.len() == 4,
            "track {track} has {} measurements",
            measurements.len()
        );
        let when = base + rng.gen_range(0..epochs as i64 * 91 * DAY);
        let t0 = Instant::now();
        let found = store.as_of(ASSET, when)?;
        as_of_times.push(t0.elapsed());
        anyhow::ensure!(
            found.is_some_and(|(_, v)| v.valid_time <= when),
            "as_of({when}) wrong"
        );
    }

    let (mut commit_times, mut with_bricks) = (Vec::new(), Vec::new());
    if with_commits {
        let mut grid = deck_field(32, 2);
        let bar = progress_bar(sizes.commit_samples as u64, "version commits");
        for i in 0..sizes.commit_samples {
            let t0 = Instant::now();
            grid.voxel_mut(
                rng.gen_range(0..32),
                rng.gen_range(0..32),
                rng.gen_range(0..32),
            )[0] += 1.0;
            let (tree, _) = write_grid(store.objects(), &grid, 8, FieldConfig::default())?;
            let t1 = Instant::now();
            let head = store
                .get_ref(ASSET, RefKind::Branch, "main")?
                .context("main")?;
            let committed = store.commit(NewVersion {
                asset: ASSET,
                version: TwinVersion {
                    parents: vec![head.to_ref()],
                    field: Some(tree.to_ref()),
                    valid_time: base + (epochs as i64 * 91 + i as i64) * DAY,
                    author: "bench".into(),
                    message: format!("local update {i}"),
                    ..Default::default()
                },
                branch: Some("main"),
                defects: None,
                actor: "bench",
            })?;
            commit_times.push(t1.elapsed());
            with_bricks.push(t0.elapsed());
            anyhow::ensure!(committed.created, "commit {i} was not new");
            bar.inc(1);
        }
        bar.finish_and_clear();
    }
    let mut epoch_ms: Vec<f64> = epoch_commits
        .iter()
        .map(|d| d.as_secs_f64() * 1e3)
        .collect();
    Ok(HistoryResult {
        epochs,
        tracks_total,
        measurements: epochs as u64 * live,
        build_s,
        epoch_commit_median_ms: median(&mut epoch_ms),
        track_p99_ms: quantile_ms(&track_times, 0.99),
        as_of_p99_ms: quantile_ms(&as_of_times, 0.99),
        commit_p99_ms: quantile_ms(&commit_times, 0.99),
        commit_median_ms: quantile_ms(&commit_times, 0.5),
        commit_with_bricks_p99_ms: quantile_ms(&with_bricks, 0.99),
    })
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
    let base = store.commit(NewVersion {
        asset: ASSET,
        version: TwinVersion {
            field: Some(tree.to_ref()),
            author: "bench".into(),
            ..Default::default()
        },
        branch: Some("main"),
        defects: None,
        actor: "bench",
    })?;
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
    store.commit(NewVersion {
        asset: ASSET,
        version: TwinVersion {
            parents: vec![base.id.to_ref()],
            field: Some(tree.to_ref()),
            valid_time: DAY,
            author: "bench".into(),
            ..Default::default()
        },
        branch: Some("main"),
        defects: None,
        actor: "bench",
    })?;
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
