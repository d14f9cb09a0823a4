//! Jobs on loopback: a real reconstruction followed through its progress stream
//! to a stored version, a long one cancelled mid-training that ends cancelled
//! with nothing stored, verify jobs, and listing pages.

mod server_support;

use server_support::jobs::{final_state, ingest_tiny_epoch, reconstruct, verify, watch_to_end};
use server_support::{OWN, authed, fixture};
use tonic::Code;
use twinvault_schema::api::jobs_client::JobsClient;
use twinvault_schema::api::*;
use twinvault_schema::record::JobState;
use twinvault_store::{RefKind, Role};

#[tokio::test]
async fn a_reconstruction_streams_its_progress_and_stores_a_version() {
    let f = fixture(None).await;
    ingest_tiny_epoch(&f, "bridge-n");
    let token = f.token(OWN, Role::Concessionaire);
    let mut jobs = JobsClient::new(f.channel().await);
    let submitted = jobs
        .submit_job(authed(reconstruct("bridge-n", 0.05), token))
        .await
        .unwrap()
        .into_inner();
    let seen = watch_to_end(f.channel().await, token, &submitted.id)
        .await
        .unwrap();
    let last = seen.last().unwrap();
    assert_eq!(last.state(), JobState::Succeeded, "{seen:#?}");
    assert_eq!((last.stage.as_str(), last.fraction), ("done", 1.0));
    let stages: Vec<&str> = seen.iter().map(|p| p.stage.as_str()).collect();
    for stage in ["coarse", "fine"] {
        assert!(stages.contains(&stage), "no {stage} progress: {stages:?}");
    }
    assert!(
        seen.windows(2).all(|w| w[0].fraction <= w[1].fraction),
        "progress went back: {seen:#?}"
    );
    assert!(seen.iter().any(|p| p.message.contains("mse")), "{seen:#?}");

    let got = jobs
        .get_job(authed(
            GetJobRequest {
                job_id: submitted.id.clone(),
            },
            token,
        ))
        .await
        .unwrap()
        .into_inner();
    let job = got.job.unwrap();
    assert_eq!(job.state(), JobState::Succeeded);
    assert!(job.finished_at >= job.submitted_at);
    let head = f
        .store
        .get_ref("bridge-n", RefKind::Branch, "main")
        .unwrap();
    assert_eq!(job.output_version, head.map(|h| h.to_ref()));
    let actor = format!("token:{}/concessionaire", token.split('_').nth(1).unwrap());
    assert_eq!(job.submitted_by, actor);
    assert_eq!(f.store.version(&head.unwrap()).unwrap().author, actor);
    let actions: Vec<String> = f.audit_by(&actor).into_iter().map(|a| a.0).collect();
    for action in ["job.submit", "job.running", "job.succeeded"] {
        assert!(actions.iter().any(|a| a == action), "{action}: {actions:?}");
    }
    f.store.verify_audit_chain().unwrap();
}

#[tokio::test]
async fn a_cancelled_job_stops_mid_training_ends_cancelled_and_stores_nothing() {
    let f = fixture(None).await;
    ingest_tiny_epoch(&f, "bridge-n");
    let token = f.token(OWN, Role::Concessionaire);
    let head = f
        .store
        .get_ref("bridge-n", RefKind::Branch, "main")
        .unwrap();
    let mut jobs = JobsClient::new(f.channel().await);
    // Far more iterations than the test could wait for.
    let submitted = jobs
        .submit_job(authed(reconstruct("bridge-n", 50.0), token))
        .await
        .unwrap()
        .into_inner();
    let mut stream = jobs
        .watch_job(authed(
            WatchJobRequest {
                job_id: submitted.id.clone(),
            },
            token,
        ))
        .await
        .unwrap()
        .into_inner();
    let mut seen = Vec::new();
    while let Some(p) = stream.message().await.unwrap() {
        let training = p.stage == "coarse" && p.fraction > 0.05;
        seen.push(p);
        if training {
            break;
        }
    }
    let started = std::time::Instant::now();
    jobs.cancel_job(authed(
        CancelJobRequest {
            job_id: submitted.id.clone(),
        },
        token,
    ))
    .await
    .unwrap();
    while let Some(p) = stream.message().await.unwrap() {
        seen.push(p);
    }
    assert_eq!(
        seen.last().unwrap().state(),
        JobState::Cancelled,
        "{seen:#?}"
    );
    assert!(started.elapsed().as_secs() < 10, "{:?}", started.elapsed());
    let id = hex::decode(&submitted.id).unwrap();
    assert_eq!(f.store.job(&id).unwrap().state(), JobState::Cancelled);
    assert_eq!(
        f.store
            .get_ref("bridge-n", RefKind::Branch, "main")
            .unwrap(),
        head
    );
    let actor = format!("token:{}/concessionaire", token.split('_').nth(1).unwrap());
    let actions: Vec<String> = f.audit_by(&actor).into_iter().map(|a| a.0).collect();
    assert!(actions.contains(&"job.cancel".into()), "{actions:?}");
    assert!(actions.contains(&"job.cancelled".into()), "{actions:?}");
    // A job that has ended cannot be cancelled again.
    let again = jobs
        .cancel_job(authed(
            CancelJobRequest {
                job_id: submitted.id,
            },
            token,
        ))
        .await
        .unwrap_err();
    assert_eq!(again.code(), Code::FailedPrecondition, "{again:?}");
}

#[tokio::test]
async fn verify_jobs_succeed_and_list_in_pages() {
    let f = fixture(None).await;
    let token = f.token(OWN, Role::Concessionaire);
    let mut jobs = JobsClient::new(f.channel().await);
    let mut ids = Vec::new();
    for _ in 0..3 {
        let info = jobs
            .submit_job(authed(verify("bridge-n"), token))
            .await
            .unwrap()
            .into_inner();
        assert_eq!(info.asset, "bridge-n");
        ids.push(info.id);
    }
    for id in &ids {
        let state = final_state(f.channel().await, token, id).await;
        assert_eq!(state, JobState::Succeeded);
    }
    // An auditor reads them, two to a page, in submission order.
    let reader = f.token(OWN, Role::Auditor);
    let mut listed = Vec::new();
    let mut page_token = String::new();
    loop {
        let page = jobs
            .list_jobs(authed(
                ListJobsRequest {
                    asset: "bridge-n".into(),
                    page_size: 2,
                    page_token,
                },
                reader,
            ))
            .await
            .unwrap()
            .into_inner();
        assert!(page.jobs.len() <= 2);
        listed.extend(page.jobs.into_iter().map(|j| j.id));
        if page.next_page_token.is_empty() {
            break;
        }
        page_token = page.next_page_token;
    }
    assert_eq!(listed, ids);
    let other = jobs
        .list_jobs(authed(
            ListJobsRequest {
                asset: "culvert-n".into(),
                ..Default::default()
            },
            reader,
        ))
        .await
        .unwrap()
        .into_inner();
    assert!(other.jobs.is_empty());
}
