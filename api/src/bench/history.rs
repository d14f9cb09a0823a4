//! Synthetic lifecycle histories for `bench store`, and the queries and commits
//! timed on them. Queries on the 1-year and the 30-year store are interleaved so
//! that machine noise falls on both alike.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use twinvault_schema::ObjectId;
use twinvault_schema::record::{
    AssetKind, Defect, DefectClass, DefectSet, FieldConfig, Measurement, TwinVersion,
};
use twinvault_schema::time::{date_to_unix, format_unix, parse_date};
use twinvault_store::bricks::write_grid;
use twinvault_store::{Committed, NewVersion, RefKind, Store};

use crate::demo_data::deck_field;
use crate::progress::progress_bar;

const ASSET: &str = "bench-bridge";
const DAY: i64 = 86_400;
const EPOCH_DAYS: i64 = 91;

/// `years` × 4 epochs on `main`. Epoch `e` observes tracks `e·stride ..
/// e·stride + live` (stride = live / 4), so every defect lives four epochs: the
/// tracks queried are as long on 1 year as on 30, and only unrelated history grows.
pub(super) struct History {
    pub store: Store,
    pub epochs: usize,
    pub live: u64,
    pub stride: u64,
    pub base: i64,
    pub build_s: f64,
    pub epoch_commits: Vec<Duration>,
}

fn birth_epoch(t: u64, live: u64, stride: u64) -> u64 {
    if t < live { 0 } else { (t - live) / stride + 1 }
}

fn measurement(track: u64, age: u64) -> Measurement {
    Measurement {
        track_id: track,
        length_mm: 100.0 + 12.5 * age as f64 + (track % 97) as f64,
        max_width_mm: 0.1 + 0.05 * age as f64,
        mean_width_mm: 0.08 + 0.03 * age as f64,
        condition_state: 1 + (age as u32 / 2).min(3),
        ..Default::default()
    }
}

impl History {
    pub fn build(dir: &Path, years: usize, live: u64) -> anyhow::Result<Self> {
        let store = Store::init(dir)?;
        store.create_asset(ASSET, AssetKind::Bridge, "benchmark bridge", "bench")?;
        let stride = (live / 4).max(1);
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
        let mut epoch_commits = Vec::with_capacity(epochs);
        let mut parent: Option<ObjectId> = None;
        for e in 0..epochs as u64 {
            let valid_time = base + e as i64 * EPOCH_DAYS * DAY;
            let date = format_unix(valid_time)[..10].to_string();
            let defects = (e * stride..e * stride + live)
                .map(|t| Defect {
                    track_id: t,
                    class: DefectClass::Crack as i32,
                    component_id: format!("girder-{}", t % 12),
                    measurement: Some(measurement(t, e - birth_epoch(t, live, stride))),
                    ..Default::default()
                })
                .collect();
            let t0 = Instant::now();
            let committed = store.commit(NewVersion {
                asset: ASSET,
                version: TwinVersion {
                    parents: parent.iter().map(ObjectId::to_ref).collect(),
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
        Ok(Self {
            store,
            epochs,
            live,
            stride,
            base,
            build_s: start.elapsed().as_secs_f64(),
            epoch_commits,
        })
    }

    /// The same history in a store opened afresh, as a server opens it: what the
    /// build or an earlier query mix left in sled's cache does not fall on the
    /// next mix. (A scan of all 300 000 tracks of the 30-year store scrambles the
    /// order of sled's LRU list; the queries after it pay cache misses in that
    /// list until it settles, a cost the 1-year store barely has.)
    pub fn reopened(self) -> anyhow::Result<Self> {
        let root = self.store.root().to_path_buf();
        drop(self.store);
        Ok(Self {
            store: Store::open(&root).with_context(|| format!("reopening {}", root.display()))?,
            ..self
        })
    }

    pub fn tracks_total(&self) -> u64 {
        (self.epochs as u64 - 1) * self.stride + self.live
    }

    fn span(&self) -> i64 {
        self.epochs as i64 * EPOCH_DAYS * DAY
    }

    /// Tracks observed four times, from which queries draw.
    fn queried_tracks(&self, mix: Mix) -> std::ops::Range<u64> {
        let four_times = 3 * self.stride..self.epochs as u64 * self.stride;
        match mix {
            Mix::Uniform => four_times,
            // Born at epoch E-4, so seen in each of the last four epochs.
            Mix::Recent => {
                let end = four_times.end;
                end - self.stride..end
            }
        }
    }

    fn queried_times(&self, mix: Mix) -> std::ops::Range<i64> {
        let end = self.base + self.span();
        match mix {
            Mix::Uniform => self.base..end,
            Mix::Recent => end - 4 * EPOCH_DAYS * DAY..end,
        }
    }

    fn time_track_history(&self, rng: &mut StdRng, mix: Mix) -> anyhow::Result<Duration> {
        let track = rng.gen_range(self.queried_tracks(mix));
        let t0 = Instant::now();
        let (_, measurements) = self.store.track_history(ASSET, track)?;
        let elapsed = t0.elapsed();
        anyhow::ensure!(
            measurements.len() == 4,
            "track {track}: {} measurements",
            measurements.len()
        );
        Ok(elapsed)
    }

    fn time_as_of(&self, rng: &mut StdRng, mix: Mix) -> anyhow::Result<Duration> {
        let when = rng.gen_range(self.queried_times(mix));
        let t0 = Instant::now();
        let found = self.store.as_of(ASSET, when)?;
        let elapsed = t0.elapsed();
        anyhow::ensure!(
            found.is_some_and(|(_, v)| v.valid_time <= when),
            "as_of({when}) is wrong"
        );
        Ok(elapsed)
    }
}

/// Which tracks and times the queries ask about.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Mix {
    /// The last year's defects and dates: the same 2 500 tracks' worth of data in
    /// the 1-year and the 30-year store, so everything else in the 30-year store
    /// is unrelated history; this isolates what that history costs.
    Recent,
    /// Any track and date of the whole history: the queried data itself grows 30×
    /// (and outgrows the CPU caches), on top of the unrelated history.
    Uniform,
}

#[derive(Default)]
pub(super) struct QueryTimes {
    pub track_history: Vec<Duration>,
    pub as_of: Vec<Duration>,
}

/// `samples` of each query on each history, round-robin after a warm-up, so
/// machine noise falls on every history alike.
pub(super) fn interleaved_queries(
    histories: &[&History],
    samples: usize,
    mix: Mix,
) -> anyhow::Result<Vec<QueryTimes>> {
    let mut rngs: Vec<StdRng> = (0..histories.len())
        .map(|i| StdRng::seed_from_u64(i as u64))
        .collect();
    for (h, rng) in histories.iter().zip(&mut rngs) {
        for _ in 0..samples.min(1000) {
            h.time_track_history(rng, mix)?;
            h.time_as_of(rng, mix)?;
        }
    }
    let mut times: Vec<QueryTimes> = histories.iter().map(|_| QueryTimes::default()).collect();
    for _ in 0..samples {
        for ((h, rng), t) in histories.iter().zip(&mut rngs).zip(&mut times) {
            t.track_history.push(h.time_track_history(rng, mix)?);
            t.as_of.push(h.time_as_of(rng, mix)?);
        }
    }
    Ok(times)
}

#[derive(Default)]
pub(super) struct CommitTimes {
    /// `Store::commit` alone: the version record, refs, timeline, audit, one flush.
    pub commit: Vec<Duration>,
    /// Writing the changed bricks and tree as well.
    pub with_bricks: Vec<Duration>,
}

/// `samples` local updates on `main`, each changing one voxel of a 32³ field.
pub(super) fn commit_latency(h: &History, samples: usize) -> anyhow::Result<CommitTimes> {
    let mut rng = StdRng::seed_from_u64(17);
    let mut grid = deck_field(32, 2);
    let mut times = CommitTimes::default();
    let bar = progress_bar(samples as u64, "version commits");
    for i in 0..samples {
        let t0 = Instant::now();
        grid.voxel_mut(
            rng.gen_range(0..32),
            rng.gen_range(0..32),
            rng.gen_range(0..32),
        )[0] += 1.0;
        let (tree, _) = write_grid(h.store.objects(), &grid, 8, FieldConfig::default())?;
        let head = h
            .store
            .get_ref(ASSET, RefKind::Branch, "main")?
            .context("main")?;
        let t1 = Instant::now();
        let valid_time = h.base + h.span() + i as i64 * DAY;
        let committed = commit_field(&h.store, Some(head), tree, valid_time)?;
        times.commit.push(t1.elapsed());
        times.with_bricks.push(t0.elapsed());
        anyhow::ensure!(committed.created, "commit {i} was not new");
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(times)
}

/// Commits a version on `main` of the bench asset that changes only its field.
pub(super) fn commit_field(
    store: &Store,
    parent: Option<ObjectId>,
    field: ObjectId,
    valid_time: i64,
) -> anyhow::Result<Committed> {
    Ok(store.commit(NewVersion {
        asset: ASSET,
        version: TwinVersion {
            parents: parent.iter().map(ObjectId::to_ref).collect(),
            field: Some(field.to_ref()),
            valid_time,
            author: "bench".into(),
            message: "local update".into(),
            ..Default::default()
        },
        branch: Some("main"),
        defects: None,
        actor: "bench",
    })?)
}
