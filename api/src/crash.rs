//! The crash test: a child process commits versions in a loop and is SIGKILLed at
//! a random moment; then the store must pass `fsck` and hold every commit the child
//! reported done. The child prints `ready` once its store is open and
//! `committed <id>` only after `commit` returned, i.e. after the sled flush.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use twinvault_schema::ObjectId;
use twinvault_schema::record::{AssetKind, FieldConfig, TwinVersion};
use twinvault_store::bricks::write_grid;
use twinvault_store::{NewVersion, Store, StoreError};

use crate::demo_data::deck_field;

const ASSET: &str = "crash-bridge";

/// The child's loop: commit forever, reporting each durable commit on stdout.
pub fn child(dir: &Path, seed: u64) -> anyhow::Result<()> {
    let store = match Store::open(dir) {
        Ok(s) => s,
        Err(StoreError::NotAStore { .. }) => Store::init(dir)?,
        Err(e) => return Err(e.into()),
    };
    if store.asset(ASSET).is_err() {
        store.create_asset(ASSET, AssetKind::Bridge, "crash test", "crash")?;
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut grid = deck_field(32, seed);
    let stdout = std::io::stdout();
    writeln!(stdout.lock(), "ready")?;
    loop {
        // Damage a few voxels so each version writes a few new bricks.
        for _ in 0..rng.gen_range(1..4) {
            let (x, y, z) = (
                rng.gen_range(0..32),
                rng.gen_range(0..32),
                rng.gen_range(0..32),
            );
            grid.voxel_mut(x, y, z)[0] += 1.0;
        }
        let (field, _) = write_grid(store.objects(), &grid, 8, FieldConfig::default())?;
        let parent = store.get_ref(ASSET, twinvault_store::RefKind::Branch, "main")?;
        let valid_time = parent.map_or(Ok(0), |p| store.version(&p).map(|v| v.valid_time + 1))?;
        let committed = store.commit(NewVersion {
            asset: ASSET,
            version: TwinVersion {
                parents: parent.map(|p| p.to_ref()).into_iter().collect(),
                field: Some(field.to_ref()),
                valid_time,
                author: "crash".into(),
                message: format!("seed {seed} step {valid_time}"),
                ..Default::default()
            },
            branch: Some("main"),
            defects: None,
            actor: "crash",
        })?;
        let mut out = stdout.lock();
        writeln!(out, "committed {}", committed.id)?;
        out.flush()?;
    }
}

/// What the rounds of killing found.
#[derive(Debug, Clone, Serialize)]
pub struct CrashReport {
    pub rounds: usize,
    pub commits_reported: usize,
    pub commits_missing: usize,
    pub fsck_failures: usize,
    pub problems: Vec<String>,
}

impl CrashReport {
    pub fn passed(&self) -> bool {
        self.commits_missing == 0 && self.fsck_failures == 0 && self.problems.is_empty()
    }
}

/// Runs `rounds` kill rounds of `exe __crash-child` on a store in `dir`.
pub fn run_rounds(
    exe: &Path,
    dir: &Path,
    rounds: usize,
    seed: u64,
    mut progress: impl FnMut(usize),
) -> anyhow::Result<CrashReport> {
    let store_dir: PathBuf = dir.join("crash-store");
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut report = CrashReport {
        rounds,
        commits_reported: 0,
        commits_missing: 0,
        fsck_failures: 0,
        problems: vec![],
    };
    let mut reported: Vec<ObjectId> = Vec::new();
    for round in 0..rounds {
        let mut child = Command::new(exe)
            .args(["--store"])
            .arg(&store_dir)
            .args([
                "__crash-child",
                "--seed",
                &(seed + round as u64).to_string(),
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("starting {}", exe.display()))?;
        let stdout = child.stdout.take().context("child stdout")?;
        let (ready_tx, ready_rx) = mpsc::channel();
        let reader = std::thread::spawn(move || {
            let mut ids = Vec::new();
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if line == "ready" {
                    let _ = ready_tx.send(());
                } else if let Some(id) = line.strip_prefix("committed ") {
                    ids.extend(id.parse::<ObjectId>().ok());
                }
            }
            ids
        });
        // Kill at a random moment: a quarter of the rounds during open, the
        // rest once the store is open (mid-commit or between commits), so a
        // slow or loaded machine still kills commits in flight.
        let delay = Duration::from_millis(rng.gen_range(20..250));
        let from = if rng.gen_bool(0.25) {
            Instant::now()
        } else {
            wait_until_ready(&mut child, &ready_rx)?
        };
        sleep_watching(&mut child, from + delay)?;
        child.kill()?;
        child.wait()?;
        let ids = reader
            .join()
            .map_err(|_| anyhow::anyhow!("reader thread panicked"))?;
        report.commits_reported += ids.len();

        let store = match Store::open(&store_dir) {
            // Killed before its first `init` finished: nothing committed, nothing to check.
            Err(StoreError::NotAStore { .. }) if reported.is_empty() && ids.is_empty() => {
                progress(round + 1);
                continue;
            }
            opened => opened?,
        };
        let fsck = store.fsck()?;
        if !fsck.is_clean() {
            report.fsck_failures += 1;
            report
                .problems
                .extend(fsck.problems.iter().map(|p| format!("round {round}: {p}")));
        }
        // This round's commits in full now; every earlier one again at the end.
        let last_round = round + 1 == rounds;
        let to_check = if last_round {
            reported.iter().chain(&ids).copied().collect()
        } else {
            ids.clone()
        };
        for id in to_check {
            if store.version(&id).is_err() {
                report.commits_missing += 1;
                report
                    .problems
                    .push(format!("round {round}: reported commit {id} is missing"));
            }
        }
        reported.extend(ids);
        drop(store);
        progress(round + 1);
    }
    Ok(report)
}

/// The moment the child said it had opened its store.
fn wait_until_ready(child: &mut Child, ready: &mpsc::Receiver<()>) -> anyhow::Result<Instant> {
    let give_up = Instant::now() + Duration::from_secs(60);
    while Instant::now() < give_up {
        if ready.recv_timeout(Duration::from_millis(2)).is_ok() {
            return Ok(Instant::now());
        }
        check_running(child)?;
    }
    bail!("crash child did not open its store within 60 s");
}

/// Sleeps until `deadline`, failing if the child exits by itself meanwhile.
fn sleep_watching(child: &mut Child, deadline: Instant) -> anyhow::Result<()> {
    while Instant::now() < deadline {
        check_running(child)?;
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}

fn check_running(child: &mut Child) -> anyhow::Result<()> {
    if let Some(status) = child.try_wait()? {
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            std::io::Read::read_to_string(&mut e, &mut err)?;
        }
        bail!("crash child exited by itself ({status}): {}", err.trim());
    }
    Ok(())
}
