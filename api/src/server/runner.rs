//! The job runner: jobs run one at a time on a blocking thread, each with a
//! cancel flag it checks between stages and training iterations, and a watch
//! channel its progress is published on; the store's job record follows every
//! state change, under the submitter's identity.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use tokio::sync::{Semaphore, watch};
use twinvault_compute::jobs::{ReconstructJob, run_reconstruct};
use twinvault_compute::reconstruct::ReconstructOptions;
use twinvault_compute::{ComputeError, field::TrainProgress};
use twinvault_schema::ObjectId;
use twinvault_schema::api::JobProgress;
use twinvault_schema::record::{Job, JobState};
use twinvault_store::Store;

/// Shares of a reconstruction's progress before and during training.
const LOAD_SHARE: f64 = 0.05;
const TRAIN_SHARE: f64 = 0.9;

/// What a job does, checked and parsed from its request.
#[derive(Debug, Clone)]
pub(crate) enum Work {
    Reconstruct {
        epoch: String,
        views: Option<usize>,
        options: Box<ReconstructOptions>,
        bounds: Option<[[f64; 3]; 2]>,
    },
    /// Re-read and hash-check every object of the asset's versions.
    Verify,
}

enum Outcome {
    Succeeded(Option<ObjectId>, String),
    Failed(String),
    Cancelled,
}

/// One job as it runs: what it is, and its cancel flag and progress channel.
struct Task<'a> {
    job: &'a Job,
    asset: &'a str,
    work: &'a Work,
    cancel: &'a AtomicBool,
    tx: &'a watch::Sender<JobProgress>,
}

#[derive(Debug, Clone)]
struct Live {
    cancel: Arc<AtomicBool>,
    progress: watch::Receiver<JobProgress>,
}

/// The jobs this server runs.
#[derive(Debug)]
pub(crate) struct Runner {
    store: Store,
    live: Mutex<HashMap<Vec<u8>, Live>>,
    /// One job at a time: each already uses every core.
    slots: Arc<Semaphore>,
}

fn progress(
    job: &Job,
    state: JobState,
    stage: &str,
    fraction: f64,
    message: String,
) -> JobProgress {
    JobProgress {
        job_id: hex::encode(&job.id),
        state: state as i32,
        stage: stage.to_string(),
        fraction,
        message,
    }
}

impl Runner {
    pub fn new(store: Store) -> Arc<Self> {
        Arc::new(Self {
            store,
            live: Mutex::default(),
            slots: Arc::new(Semaphore::new(1)),
        })
    }

    fn live(&self) -> std::sync::MutexGuard<'_, HashMap<Vec<u8>, Live>> {
        // Entries are inserted and removed whole; a poisoned map is still sound.
        self.live.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Queues `job` (just submitted, on `asset`) to run `work`.
    pub fn start(self: &Arc<Self>, job: Job, asset: String, work: Work) {
        let queued = progress(&job, JobState::Queued, "queued", 0.0, String::new());
        let (tx, rx) = watch::channel(queued);
        let cancel = Arc::new(AtomicBool::new(false));
        self.live().insert(
            job.id.clone(),
            Live {
                cancel: cancel.clone(),
                progress: rx,
            },
        );
        let runner = self.clone();
        tokio::spawn(async move {
            let permit = runner.slots.clone().acquire_owned().await;
            let blocking = runner.clone();
            let id = job.id.clone();
            let joined = tokio::task::spawn_blocking(move || {
                let _permit = permit;
                blocking.run(&Task {
                    job: &job,
                    asset: &asset,
                    work: &work,
                    cancel: &cancel,
                    tx: &tx,
                });
            })
            .await;
            if let Err(e) = joined {
                tracing::error!("job {}: worker ended: {e}", hex::encode(&id));
            }
            runner.live().remove(&id);
        });
    }

    /// Asks live job `id` to stop; false when this server is not running it.
    pub fn cancel(&self, id: &[u8]) -> bool {
        match self.live().get(id) {
            Some(live) => {
                live.cancel.store(true, Ordering::Relaxed);
                true
            }
            None => false,
        }
    }

    /// Progress of live job `id`, to follow.
    pub fn watch(&self, id: &[u8]) -> Option<watch::Receiver<JobProgress>> {
        self.live().get(id).map(|l| l.progress.clone())
    }

    /// Runs `job` to its end and records how it ended.
    fn run(&self, task: &Task<'_>) {
        let Task {
            job, cancel, tx, ..
        } = *task;
        let id = job.id.as_slice();
        let actor = job.submitted_by.as_str();
        let outcome = if cancel.load(Ordering::Relaxed) {
            Outcome::Cancelled
        } else {
            match self
                .store
                .set_job_state(id, JobState::Running, None, "", actor)
            {
                Ok(_) => self.execute(task),
                Err(e) => Outcome::Failed(e.to_string()),
            }
        };
        let (state, output, message) = match outcome {
            Outcome::Succeeded(output, message) => (JobState::Succeeded, output, message),
            Outcome::Failed(error) => (JobState::Failed, None, error),
            Outcome::Cancelled => (JobState::Cancelled, None, "cancelled".to_string()),
        };
        let error = if state == JobState::Failed {
            message.as_str()
        } else {
            ""
        };
        let (state, message) = match self.store.set_job_state(id, state, output, error, actor) {
            Ok(_) => (state, message),
            Err(e) => {
                tracing::error!("job {}: recording its end: {e}", hex::encode(id));
                (JobState::Failed, e.to_string())
            }
        };
        tx.send_replace(progress(job, state, "done", 1.0, message));
    }

    fn execute(&self, task: &Task<'_>) -> Outcome {
        let Task {
            job,
            asset,
            work,
            cancel,
            tx,
        } = *task;
        let running = |stage: &str, fraction: f64, message: String| {
            tx.send_replace(progress(job, JobState::Running, stage, fraction, message));
        };
        match work {
            Work::Verify => {
                running(
                    "verifying",
                    0.0,
                    format!("re-reading every object of {asset}"),
                );
                match self.store.verify_asset(asset, cancel) {
                    Ok(None) => Outcome::Cancelled,
                    Ok(Some(check)) if check.problems.is_empty() => Outcome::Succeeded(
                        None,
                        format!(
                            "{} objects of {} versions verified",
                            check.objects_verified, check.versions
                        ),
                    ),
                    Ok(Some(check)) => Outcome::Failed(format!(
                        "{} problems, first: {}",
                        check.problems.len(),
                        check.problems[0]
                    )),
                    Err(e) => Outcome::Failed(e.to_string()),
                }
            }
            Work::Reconstruct {
                epoch,
                views,
                options,
                bounds,
            } => {
                running("loading", 0.0, format!("loading epoch {epoch}"));
                let (coarse, fine) = (
                    options.train.coarse.iterations,
                    options.train.fine.iterations,
                );
                let total = (coarse + fine).max(1) as f64;
                let mut sink = |p: TrainProgress| {
                    let done = if p.stage == "fine" {
                        coarse + p.iteration
                    } else {
                        p.iteration
                    };
                    let message = format!(
                        "iteration {}/{} mse {:.5}",
                        p.iteration, p.iterations, p.mse
                    );
                    let fraction = LOAD_SHARE + TRAIN_SHARE * done as f64 / total;
                    if p.stage == "fine" && p.iteration == p.iterations {
                        running("storing", fraction, message);
                    } else {
                        running(p.stage, fraction, message);
                    }
                };
                let recon = ReconstructJob {
                    asset,
                    epoch,
                    views: *views,
                    options: (**options).clone(),
                    bounds: *bounds,
                    actor: &job.submitted_by,
                    cancel: Some(cancel),
                };
                match run_reconstruct(&self.store, &recon, &mut sink) {
                    Ok(report) => Outcome::Succeeded(
                        report.version.parse::<ObjectId>().ok(),
                        format!("version {}", report.version),
                    ),
                    Err(ComputeError::Cancelled) => Outcome::Cancelled,
                    Err(e) => Outcome::Failed(error_chain(&e)),
                }
            }
        }
    }
}

/// An error and its causes on one line, as the job record keeps it.
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}
