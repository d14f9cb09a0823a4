//! The Jobs service: submit and cancel compute jobs (the concessionaire's), and
//! follow, get and list them, on the caller's assets. A job of another
//! concession answers NOT_FOUND, word for word as a missing one does.

use std::pin::Pin;

use futures::Stream;
use tokio::sync::watch;
use tonic::{Code, Request, Response, Status};
use twinvault_compute::reconstruct::{ReconstructOptions, parse_bounds};
use twinvault_schema::api::jobs_server::Jobs;
use twinvault_schema::api::{
    CancelJobRequest, GetJobRequest, JobInfo, JobProgress, ListJobsRequest, ListJobsResponse,
    SubmitJobRequest, WatchJobRequest,
};
use twinvault_schema::record::{Job, JobSpec, JobState, Parameter};
use twinvault_store::{Store, StoreError, job_is_final};

use super::Shared;
use super::auth::{Action, Caller};
use super::page;
use super::runner::{Runner, Work};
use super::status::{blocking, from_store, invalid, required};

#[derive(Debug, Clone)]
pub struct JobsService(pub(crate) Shared);

fn unknown_job(id: &[u8]) -> Status {
    from_store(StoreError::UnknownJob(hex::encode(id)))
}

fn parse_id(hex_id: &str) -> Result<Vec<u8>, Status> {
    hex::decode(required("job_id", hex_id)?).map_err(|_| invalid("job_id", "not a job id (hex)"))
}

/// Job `id` and its asset's slug, if the caller may do `action` on that asset.
fn authorised(
    store: &Store,
    caller: &Caller,
    id: &[u8],
    action: Action,
) -> Result<(Job, String), Status> {
    caller.may(action)?;
    let slug = store.job_asset(id).map_err(from_store)?;
    caller.asset(store, &slug, action).map_err(|s| {
        // Not the asset's name: the id alone must not reveal it.
        if s.code() == Code::NotFound {
            unknown_job(id)
        } else {
            s
        }
    })?;
    Ok((store.job(id).map_err(from_store)?, slug))
}

fn info(job: Job, asset: String, runner: &Runner) -> JobInfo {
    JobInfo {
        id: hex::encode(&job.id),
        progress: runner.watch(&job.id).map(|rx| rx.borrow().clone()),
        asset,
        job: Some(job),
    }
}

/// The work a request asks for, checked before anything is recorded.
fn work_of(req: &SubmitJobRequest) -> Result<Work, Status> {
    match req.kind.as_str() {
        "verify" => Ok(Work::Verify),
        "reconstruct" => {
            let p = req.reconstruct.clone().unwrap_or_default();
            let epoch = required("reconstruct.epoch", &p.epoch)?;
            twinvault_schema::time::parse_date(epoch)
                .map_err(|e| invalid("reconstruct.epoch", e))?;
            let mut options = ReconstructOptions::default();
            if p.iterations_scale != 0.0 {
                options
                    .scale_iterations(p.iterations_scale)
                    .map_err(|e| invalid("reconstruct.iterations_scale", e))?;
            }
            if p.rays_per_batch != 0 {
                options
                    .set_rays_per_batch(p.rays_per_batch as usize)
                    .map_err(|e| invalid("reconstruct.rays_per_batch", e))?;
            }
            let bounds = (!p.bounds.is_empty())
                .then(|| parse_bounds(&p.bounds))
                .transpose()
                .map_err(|e| invalid("reconstruct.bounds", e))?;
            Ok(Work::Reconstruct {
                epoch: p.epoch,
                views: (p.views != 0).then_some(p.views as usize),
                options: Box::new(options),
                bounds,
            })
        }
        "" => Err(invalid("kind", "required")),
        other => Err(invalid(
            "kind",
            format!("{other:?}: expected reconstruct or verify"),
        )),
    }
}

/// The job record's spec: the request's inputs and parameters, by name.
fn spec_of(store: &Store, req: &SubmitJobRequest) -> Result<JobSpec, Status> {
    let mut spec = JobSpec {
        kind: req.kind.clone(),
        code_version: twinvault_compute::CODE_VERSION.into(),
        ..Default::default()
    };
    if let Some(p) = &req.reconstruct {
        let (epoch, _) = store.epoch(&req.asset, &p.epoch).map_err(from_store)?;
        spec.inputs.push(epoch.to_ref());
        let bounds: Vec<String> = p.bounds.iter().map(f64::to_string).collect();
        spec.parameters = [
            ("bounds", bounds.join(",")),
            ("epoch", p.epoch.clone()),
            ("iterations_scale", p.iterations_scale.to_string()),
            ("rays_per_batch", p.rays_per_batch.to_string()),
            ("views", p.views.to_string()),
        ]
        .map(|(name, value)| Parameter {
            name: name.into(),
            value,
        })
        .to_vec();
    }
    Ok(spec)
}

/// Every change of `rx` until a final state, which ends the stream.
fn follow(rx: watch::Receiver<JobProgress>) -> impl Stream<Item = Result<JobProgress, Status>> {
    futures::stream::unfold(Some((rx, true)), |state| async move {
        let (mut rx, first) = state?;
        if !first && rx.changed().await.is_err() {
            return None;
        }
        let p = rx.borrow_and_update().clone();
        let next = (!job_is_final(p.state())).then_some((rx, false));
        Some((Ok(p), next))
    })
}

type ProgressStream = Pin<Box<dyn Stream<Item = Result<JobProgress, Status>> + Send>>;

#[tonic::async_trait]
impl Jobs for JobsService {
    async fn submit_job(
        &self,
        request: Request<SubmitJobRequest>,
    ) -> Result<Response<JobInfo>, Status> {
        let caller = Caller::of(&request)?;
        caller.may(Action::RunJobs)?;
        let req = request.into_inner();
        required("asset", &req.asset)?;
        let work = work_of(&req)?;
        let store = self.0.store.clone();
        let job = blocking(move || {
            caller.asset(&store, &req.asset, Action::RunJobs)?;
            let spec = spec_of(&store, &req)?;
            let job = store
                .submit_job(&req.asset, spec, &caller.actor())
                .map_err(from_store)?;
            Ok((job, req.asset))
        })
        .await;
        let (job, asset) = job?;
        self.0.jobs.start(job.clone(), asset.clone(), work);
        Ok(Response::new(info(job, asset, &self.0.jobs)))
    }

    async fn get_job(&self, request: Request<GetJobRequest>) -> Result<Response<JobInfo>, Status> {
        let caller = Caller::of(&request)?;
        let id = parse_id(&request.get_ref().job_id)?;
        let shared = self.0.clone();
        blocking(move || {
            let (job, asset) = authorised(&shared.store, &caller, &id, Action::Read)?;
            Ok(Response::new(info(job, asset, &shared.jobs)))
        })
        .await
    }

    async fn list_jobs(
        &self,
        request: Request<ListJobsRequest>,
    ) -> Result<Response<ListJobsResponse>, Status> {
        let caller = Caller::of(&request)?;
        let req = request.into_inner();
        required("asset", &req.asset)?;
        let size = page::size(req.page_size);
        let after = page::decode(&req.page_token)?
            .map(|c| hex::decode(c).map_err(|_| invalid("page_token", "not a token of this API")))
            .transpose()?;
        let shared = self.0.clone();
        blocking(move || {
            caller.asset(&shared.store, &req.asset, Action::Read)?;
            let mut jobs = shared
                .store
                .jobs(&req.asset, after.as_deref(), size + 1)
                .map_err(from_store)?;
            let next_page_token = if jobs.len() > size {
                jobs.truncate(size);
                page::encode(&hex::encode(&jobs[size - 1].id))
            } else {
                String::new()
            };
            let jobs = jobs
                .into_iter()
                .map(|j| info(j, req.asset.clone(), &shared.jobs))
                .collect();
            Ok(Response::new(ListJobsResponse {
                jobs,
                next_page_token,
            }))
        })
        .await
    }

    type WatchJobStream = ProgressStream;

    async fn watch_job(
        &self,
        request: Request<WatchJobRequest>,
    ) -> Result<Response<Self::WatchJobStream>, Status> {
        let caller = Caller::of(&request)?;
        let id = parse_id(&request.get_ref().job_id)?;
        let shared = self.0.clone();
        let (job, _) = blocking({
            let id = id.clone();
            move || authorised(&shared.store, &caller, &id, Action::Read)
        })
        .await?;
        if let Some(rx) = self.0.jobs.watch(&id) {
            return Ok(Response::new(Box::pin(follow(rx))));
        }
        // Not running here: its record says how it ended.
        let ended = job_is_final(job.state());
        let last = JobProgress {
            job_id: hex::encode(&job.id),
            state: job.state,
            stage: if ended { "done" } else { "unknown" }.into(),
            fraction: if ended { 1.0 } else { 0.0 },
            message: job.error,
        };
        Ok(Response::new(Box::pin(futures::stream::iter([Ok(last)]))))
    }

    async fn cancel_job(
        &self,
        request: Request<CancelJobRequest>,
    ) -> Result<Response<JobInfo>, Status> {
        let caller = Caller::of(&request)?;
        let id = parse_id(&request.get_ref().job_id)?;
        let shared = self.0.clone();
        blocking(move || {
            let (job, asset) = authorised(&shared.store, &caller, &id, Action::RunJobs)?;
            if job_is_final(job.state()) {
                return Err(from_store(StoreError::JobEnded {
                    job: hex::encode(&id),
                    state: format!("{:?}", job.state()).to_lowercase(),
                }));
            }
            let store = &shared.store;
            let hex_id = hex::encode(&id);
            store
                .record_audit(&caller.actor(), "job.cancel", &hex_id, "")
                .map_err(from_store)?;
            let job = if shared.jobs.cancel(&id) {
                job
            } else {
                // Left by an earlier process: nothing runs it, so it ends now.
                store
                    .set_job_state(&id, JobState::Cancelled, None, "", &caller.actor())
                    .map_err(from_store)?
            };
            Ok(Response::new(info(job, asset, &shared.jobs)))
        })
        .await
    }
}
