//! Malformed trend and job requests on loopback (unknown asset, bad date, bad
//! class, bad page token, unknown kind, bad bounds, unknown or foreign job,
//! another concession's token): each answered with the right code and a message
//! naming the field, while nothing is stored.

mod server_support;

use server_support::jobs::reconstruct;
use server_support::{OTHER, OWN, authed, fixture};
use tonic::Code;
use twinvault_schema::api::history_client::HistoryClient;
use twinvault_schema::api::jobs_client::JobsClient;
use twinvault_schema::api::*;
use twinvault_schema::record::JobSpec;
use twinvault_store::Role;

/// A reconstruction of `bridge-n` with these parameters.
fn reconstruct_with(epoch: &str, bounds: Vec<f64>) -> SubmitJobRequest {
    SubmitJobRequest {
        reconstruct: Some(ReconstructParams {
            epoch: epoch.into(),
            bounds,
            ..Default::default()
        }),
        ..reconstruct("bridge-n", 1.0)
    }
}

fn trends_of(asset: &str) -> TrendsRequest {
    TrendsRequest {
        asset: asset.into(),
        ..Default::default()
    }
}

#[tokio::test]
async fn malformed_trend_and_job_requests_get_the_right_code_and_store_nothing() {
    let f = fixture(None).await;
    let (reader, worker) = (
        f.token(OWN, Role::Auditor),
        f.token(OWN, Role::Concessionaire),
    );
    let spec = JobSpec {
        kind: "verify".into(),
        ..Default::default()
    };
    let foreign = hex::encode(f.store.submit_job("bridge-s", spec, "setup").unwrap().id);
    let before = f.store.audit_entries(0, 10_000).unwrap().len();
    let ch = f.channel().await;
    let (mut history, mut jobs) = (HistoryClient::new(ch.clone()), JobsClient::new(ch));
    let trends = |r: TrendsRequest| authed(r, reader);
    let cases: Vec<(&str, Result<(), tonic::Status>, Code, &str)> = vec![
        (
            "unknown asset",
            history.trends(trends(trends_of("nope"))).await.map(drop),
            Code::NotFound,
            "nope",
        ),
        (
            "bad date",
            history
                .trends(trends(TrendsRequest {
                    from: "2027-13-01".into(),
                    ..trends_of("bridge-n")
                }))
                .await
                .map(drop),
            Code::InvalidArgument,
            "from",
        ),
        (
            "bad class",
            history
                .trends(trends(TrendsRequest {
                    class: 99,
                    ..trends_of("bridge-n")
                }))
                .await
                .map(drop),
            Code::InvalidArgument,
            "class",
        ),
        (
            "bad page token",
            history
                .trends(trends(TrendsRequest {
                    page_token: "7a7a".into(),
                    ..trends_of("bridge-n")
                }))
                .await
                .map(drop),
            Code::InvalidArgument,
            "page_token",
        ),
        (
            "submit on unknown asset",
            jobs.submit_job(authed(reconstruct("nope", 1.0), worker))
                .await
                .map(drop),
            Code::NotFound,
            "nope",
        ),
        (
            "bad epoch date",
            jobs.submit_job(authed(reconstruct_with("2027-02-30", vec![]), worker))
                .await
                .map(drop),
            Code::InvalidArgument,
            "reconstruct.epoch",
        ),
        (
            "epoch not ingested",
            jobs.submit_job(authed(reconstruct("bridge-n", 1.0), worker))
                .await
                .map(drop),
            Code::NotFound,
            "epoch",
        ),
        (
            "bad bounds",
            jobs.submit_job(authed(
                reconstruct_with("2027-10-01", vec![1.0, 2.0, 3.0]),
                worker,
            ))
            .await
            .map(drop),
            Code::InvalidArgument,
            "reconstruct.bounds",
        ),
        (
            "unknown kind",
            jobs.submit_job(authed(
                SubmitJobRequest {
                    kind: "paint".into(),
                    ..reconstruct("bridge-n", 1.0)
                },
                worker,
            ))
            .await
            .map(drop),
            Code::InvalidArgument,
            "kind",
        ),
        (
            "foreign token",
            jobs.submit_job(authed(
                reconstruct("bridge-n", 1.0),
                f.token(OTHER, Role::Concessionaire),
            ))
            .await
            .map(drop),
            Code::NotFound,
            "bridge-n",
        ),
        (
            "malformed job id",
            jobs.get_job(authed(
                GetJobRequest {
                    job_id: "xyz".into(),
                },
                reader,
            ))
            .await
            .map(drop),
            Code::InvalidArgument,
            "job_id",
        ),
        (
            "unknown job",
            jobs.get_job(authed(
                GetJobRequest {
                    job_id: "00".repeat(28),
                },
                reader,
            ))
            .await
            .map(drop),
            Code::NotFound,
            "does not exist",
        ),
        (
            "foreign job",
            jobs.get_job(authed(
                GetJobRequest {
                    job_id: foreign.clone(),
                },
                reader,
            ))
            .await
            .map(drop),
            Code::NotFound,
            "does not exist",
        ),
        (
            "cancel foreign job",
            jobs.cancel_job(authed(
                CancelJobRequest {
                    job_id: foreign.clone(),
                },
                worker,
            ))
            .await
            .map(drop),
            Code::NotFound,
            "does not exist",
        ),
    ];
    for (what, got, code, names) in cases {
        let status = got.expect_err(what);
        assert_eq!(status.code(), code, "{what}: {status:?}");
        assert!(status.message().contains(names), "{what}: {status:?}");
        // Another concession's job is answered word for word as a missing one.
        assert!(!status.message().contains("bridge-s"), "{what}: {status:?}");
    }
    assert_eq!(f.store.audit_entries(0, 10_000).unwrap().len(), before);
    assert_eq!(f.store.jobs("bridge-n", None, 100).unwrap().len(), 0);
}
