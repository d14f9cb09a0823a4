//! `bench store`'s disk measurements: object writes against raw writes of the
//! same bytes, and the raw append-and-fsync floor under a commit.

use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use twinvault_store::Objects;
use twinvault_store::backend::LocalBackend;

use super::median;
use crate::demo_data::smooth_noise;
use crate::progress::progress_bar;

pub(super) struct WriteResult {
    pub ratio: f64,
    /// Against raw writes spread over as many threads as the object writer uses.
    pub ratio_vs_parallel: f64,
    pub raw_mb_s: f64,
    pub objects_mb_s: f64,
    pub compression: f64,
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

/// The disk's own floor under a commit: append a version-sized record to one
/// file and fsync it, `samples` times.
pub(super) fn raw_append_syncs(dir: &Path, samples: usize) -> anyhow::Result<Vec<Duration>> {
    std::fs::create_dir_all(dir)?;
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join("log"))?;
    let record = [0x5au8; 600];
    (0..samples)
        .map(|_| {
            let t0 = Instant::now();
            file.write_all(&record)?;
            file.sync_all()?;
            Ok(t0.elapsed())
        })
        .collect()
}

/// Seconds to write and fsync each payload as its own file, on `threads` threads.
fn raw_writes(dir: &Path, payloads: &[Vec<u8>], threads: usize) -> anyhow::Result<f64> {
    std::fs::create_dir_all(dir)?;
    let write = |(i, p): (usize, &Vec<u8>)| -> std::io::Result<()> {
        let mut f = File::create(dir.join(i.to_string()))?;
        f.write_all(p)?;
        f.sync_all()
    };
    let start = Instant::now();
    let chunk = payloads.len().div_ceil(threads);
    std::thread::scope(|scope| {
        let handles: Vec<_> = payloads
            .chunks(chunk)
            .enumerate()
            .map(|(c, part)| {
                scope.spawn(move || {
                    part.iter()
                        .enumerate()
                        .try_for_each(|(i, p)| write((c * chunk + i, p)))
                })
            })
            .collect();
        handles.into_iter().try_for_each(|h| {
            h.join()
                .map_err(|_| std::io::Error::other("a raw writer thread panicked"))?
        })
    })?;
    Ok(start.elapsed().as_secs_f64())
}

/// Object writes (hash, compress, temp file, fsync, rename, directory fsync) over
/// raw write + fsync of the same bytes; alternating rounds, median ratio.
pub(super) fn write_ratio(dir: &Path, count: usize) -> anyhow::Result<WriteResult> {
    std::fs::create_dir_all(dir)?;
    let objects = Objects::new(Arc::new(LocalBackend::open(dir.join("objects"))?));
    let bar = progress_bar(5, "object writes vs raw");
    let (mut ratios, mut raw_rates, mut obj_rates) = (vec![], vec![], vec![]);
    let mut parallel_ratios = vec![];
    let mut compression = 0.0;
    for round in 0..5u64 {
        let payloads: Vec<Vec<u8>> = (0..count as u64)
            .map(|i| brick_payload(round * 1_000_003 + i))
            .collect();
        let bytes: usize = payloads.iter().map(Vec::len).sum();
        let raw = raw_writes(&dir.join(format!("raw-{round}")), &payloads, 1)?;
        let raw_parallel = raw_writes(&dir.join(format!("raw-par-{round}")), &payloads, 4)?;
        let stored_before = objects.stats().stored_bytes();
        let start = Instant::now();
        // A version's bricks are written as one batch; 32 is a small local update.
        for chunk in payloads.chunks(32) {
            objects.put_many(chunk.iter().map(Vec::as_slice))?;
        }
        let obj = start.elapsed().as_secs_f64();
        compression = bytes as f64 / (objects.stats().stored_bytes() - stored_before) as f64;
        ratios.push(raw / obj);
        parallel_ratios.push(raw_parallel / obj);
        raw_rates.push(bytes as f64 / raw / 1e6);
        obj_rates.push(bytes as f64 / obj / 1e6);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(WriteResult {
        ratio: median(&mut ratios),
        ratio_vs_parallel: median(&mut parallel_ratios),
        raw_mb_s: median(&mut raw_rates),
        objects_mb_s: median(&mut obj_rates),
        compression,
    })
}
