//! The auth matrix of Trends and the Jobs service on loopback: each role × each
//! read and write RPC × an asset (or job) of the token's own concession and of
//! another.

mod server_support;

use server_support::jobs::{final_state, verify, watch_to_end};
use server_support::matrix::check_cell;
use server_support::{Fixture, OTHER, OWN, ROLES, authed, fixture};
use tonic::{Code, Status};
use twinvault_schema::api::history_client::HistoryClient;
use twinvault_schema::api::jobs_client::JobsClient;
use twinvault_schema::api::*;
use twinvault_schema::record::JobSpec;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Rpc {
    Trends,
    SubmitJob,
    GetJob,
    ListJobs,
    WatchJob,
    CancelJob,
}

const OK: Code = Code::Ok;
const DENIED: Code = Code::PermissionDenied;
// Another concession's asset or job answers as a missing one would.
const HIDDEN: Code = Code::NotFound;

/// rpc, then the expected code per role (authority, concessionaire, auditor) on
/// the token's own concession, then on another.
const MATRIX: [(Rpc, [Code; 3], [Code; 3]); 6] = [
    (Rpc::Trends, [OK, OK, OK], [HIDDEN, HIDDEN, HIDDEN]),
    (
        Rpc::SubmitJob,
        [DENIED, OK, DENIED],
        [DENIED, HIDDEN, DENIED],
    ),
    (Rpc::GetJob, [OK, OK, OK], [HIDDEN, HIDDEN, HIDDEN]),
    (Rpc::ListJobs, [OK, OK, OK], [HIDDEN, HIDDEN, HIDDEN]),
    (Rpc::WatchJob, [OK, OK, OK], [HIDDEN, HIDDEN, HIDDEN]),
    (
        Rpc::CancelJob,
        [DENIED, OK, DENIED],
        [DENIED, HIDDEN, DENIED],
    ),
];

/// A queued job of `asset`, recorded directly (no server runs it), as hex.
fn queued_job(f: &Fixture, asset: &str) -> String {
    let spec = JobSpec {
        kind: "verify".into(),
        ..Default::default()
    };
    hex::encode(f.store.submit_job(asset, spec, "setup").unwrap().id)
}

async fn call(f: &Fixture, rpc: Rpc, token: &str, asset: &str, job: String) -> Result<(), Status> {
    let ch = f.channel().await;
    let mut jobs = JobsClient::new(ch.clone());
    let a = asset.to_string();
    match rpc {
        Rpc::Trends => HistoryClient::new(ch)
            .trends(authed(
                TrendsRequest {
                    asset: a,
                    ..Default::default()
                },
                token,
            ))
            .await
            .map(drop),
        Rpc::SubmitJob => {
            let info = jobs.submit_job(authed(verify(asset), token)).await?;
            // Its run writes too: let it end before the chain is compared.
            final_state(ch, token, &info.into_inner().id).await;
            Ok(())
        }
        Rpc::GetJob => jobs
            .get_job(authed(GetJobRequest { job_id: job }, token))
            .await
            .map(drop),
        Rpc::ListJobs => jobs
            .list_jobs(authed(
                ListJobsRequest {
                    asset: a,
                    ..Default::default()
                },
                token,
            ))
            .await
            .map(drop),
        Rpc::WatchJob => watch_to_end(ch, token, &job).await.map(drop),
        Rpc::CancelJob => jobs
            .cancel_job(authed(CancelJobRequest { job_id: job }, token))
            .await
            .map(drop),
    }
}

#[tokio::test]
async fn trends_and_jobs_follow_the_role_matrix_and_hide_other_concessions() {
    let f = fixture(None).await;
    for (rpc, own, other) in MATRIX {
        for (target, asset, expected) in [(OWN, "bridge-n", own), (OTHER, "bridge-s", other)] {
            for (role, want) in ROLES.iter().zip(expected) {
                // A fresh job each time, so that a cancel always finds one running.
                let job = queued_job(&f, asset);
                let token = f.token(OWN, *role);
                let what = format!("{rpc:?} as {role} on {target}'s {asset}");
                let is_write = matches!(rpc, Rpc::SubmitJob | Rpc::CancelJob);
                let call = call(&f, rpc, token, asset, job);
                check_cell(&f, what, (*role, token), want, is_write, call).await;
            }
        }
    }
    f.store.verify_audit_chain().unwrap();
}
