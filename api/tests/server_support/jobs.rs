//! Jobs for the server tests: a tiny synthetic epoch to reconstruct, requests
//! with a small iteration budget, and following a job to its end.

use tonic::Status;
use tonic::transport::Channel;
use twinvault_ingest::synth::{SynthConfig, write_scene};
use twinvault_schema::api::jobs_client::JobsClient;
use twinvault_schema::api::{JobProgress, ReconstructParams, SubmitJobRequest, WatchJobRequest};
use twinvault_schema::record::JobState;

use super::{Fixture, authed};

/// A box around the middle span that the synthetic route views all see.
pub const BOUNDS: [f64; 6] = [-4.0, -3.0, -1.0, 4.0, 3.0, 7.0];
pub const EPOCH: &str = "2027-10-01";

/// Synthesises a 64×48, 3-view bridge epoch and ingests it as `EPOCH` of `asset`.
pub fn ingest_tiny_epoch(f: &Fixture, asset: &str) {
    let data = f.dir.path().join("synth");
    let summary = write_scene(&SynthConfig::tiny_bridge(), &data, &mut |_| {}).unwrap();
    let epoch = data.join(&summary.epochs[0].dir);
    twinvault_ingest::ingest_epoch(&f.store, asset, EPOCH, &epoch, "setup", &mut |_, _| {})
        .unwrap();
}

/// A reconstruction of `EPOCH` of `asset` at `scale` times the default iterations.
pub fn reconstruct(asset: &str, scale: f64) -> SubmitJobRequest {
    SubmitJobRequest {
        asset: asset.into(),
        kind: "reconstruct".into(),
        reconstruct: Some(ReconstructParams {
            epoch: EPOCH.into(),
            bounds: BOUNDS.to_vec(),
            iterations_scale: scale,
            rays_per_batch: 256,
            ..Default::default()
        }),
    }
}

pub fn verify(asset: &str) -> SubmitJobRequest {
    SubmitJobRequest {
        asset: asset.into(),
        kind: "verify".into(),
        reconstruct: None,
    }
}

/// Every progress message of job `id` until the stream ends.
pub async fn watch_to_end(ch: Channel, token: &str, id: &str) -> Result<Vec<JobProgress>, Status> {
    let request = WatchJobRequest { job_id: id.into() };
    let mut stream = JobsClient::new(ch)
        .watch_job(authed(request, token))
        .await?
        .into_inner();
    let mut seen = Vec::new();
    while let Some(p) = stream.message().await? {
        seen.push(p);
    }
    Ok(seen)
}

/// The final state of job `id`, waiting for it.
pub async fn final_state(ch: Channel, token: &str, id: &str) -> JobState {
    let seen = watch_to_end(ch, token, id).await.unwrap();
    seen.last()
        .expect("a watch sends at least one message")
        .state()
}
