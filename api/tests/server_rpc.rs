//! Every read RPC and the simple writes against a real server on loopback: results,
//! pagination, health and reflection.

mod server_support;

use server_support::{OTHER, OWN, authed, fixture};
use tonic::Code;
use twinvault_schema::api::assets_client::AssetsClient;
use twinvault_schema::api::concessions_client::ConcessionsClient;
use twinvault_schema::api::history_client::HistoryClient;
use twinvault_schema::api::*;
use twinvault_store::Role;

#[tokio::test]
async fn assets_list_paginates_within_the_concession_and_get_returns_one() {
    let f = fixture(None).await;
    let token = f.token(OWN, Role::Auditor);
    let mut client = AssetsClient::new(f.channel().await);
    let mut slugs = Vec::new();
    let mut page_token = String::new();
    for _ in 0..5 {
        let page = client
            .list_assets(authed(
                ListAssetsRequest {
                    page_size: 1,
                    page_token: page_token.clone(),
                },
                token,
            ))
            .await
            .unwrap()
            .into_inner();
        assert!(page.assets.len() <= 1);
        slugs.extend(page.assets.into_iter().map(|a| a.slug));
        page_token = page.next_page_token;
        if page_token.is_empty() {
            break;
        }
    }
    assert_eq!(slugs, ["bridge-n", "culvert-n"]);
    let all = client
        .list_assets(authed(
            ListAssetsRequest::default(),
            f.token(OTHER, Role::Auditor),
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        all.assets
            .iter()
            .map(|a| a.slug.as_str())
            .collect::<Vec<_>>(),
        ["bridge-s"]
    );
    assert!(all.next_page_token.is_empty());
    let asset = client
        .get_asset(authed(
            GetAssetRequest {
                slug: "bridge-n".into(),
            },
            token,
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        (asset.slug.as_str(), asset.concession_id.as_str()),
        ("bridge-n", OWN)
    );
}

#[tokio::test]
async fn history_log_as_of_diff_and_track_history_answer_from_the_store() {
    let f = fixture(None).await;
    let token = f.token(OWN, Role::Auditor);
    let mut client = HistoryClient::new(f.channel().await);
    let log = |page_token: String| LogRequest {
        asset: "bridge-n".into(),
        rev: String::new(),
        page_size: 2,
        page_token,
    };
    let first = client
        .log(authed(log(String::new()), token))
        .await
        .unwrap()
        .into_inner();
    let ids: Vec<&str> = first.versions.iter().map(|v| v.id.as_str()).collect();
    assert_eq!(ids, [f.versions[2].as_str(), f.versions[1].as_str()]);
    assert!(!first.next_page_token.is_empty());
    let second = client
        .log(authed(log(first.next_page_token), token))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(second.versions.len(), 1);
    assert_eq!(second.versions[0].id, f.versions[0]);
    assert!(second.next_page_token.is_empty());

    let as_of = |time: &str| AsOfRequest {
        asset: "bridge-n".into(),
        time: time.into(),
    };
    let v = client
        .as_of(authed(as_of("2027-05-01"), token))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(v.id, f.versions[1]);
    assert_eq!(v.version.unwrap().message, "epoch 2027-04-01");
    let before = client
        .as_of(authed(as_of("2026-12-31"), token))
        .await
        .unwrap_err();
    assert_eq!(before.code(), Code::NotFound, "{before:?}");

    let diff = client
        .diff(authed(
            DiffRequest {
                asset: "bridge-n".into(),
                from: f.versions[0].clone(),
                to: "main".into(),
            },
            token,
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        diff.defects,
        [DefectChange {
            track_id: 7,
            change: "changed".into()
        }]
    );

    let track = client
        .track_history(authed(
            TrackHistoryRequest {
                asset: "bridge-n".into(),
                track_id: 7,
            },
            token,
        ))
        .await
        .unwrap()
        .into_inner();
    let lengths: Vec<f64> = track.measurements.iter().map(|m| m.length_mm).collect();
    assert_eq!(lengths, [10.0, 20.0, 30.0]);
    assert_eq!(track.track.unwrap().first_seen, "2027-01-01");
}

#[tokio::test]
async fn writes_enter_the_audit_chain_as_the_calling_token() {
    let f = fixture(None).await;
    let token = f.token(OWN, Role::Authority);
    let me = ConcessionsClient::new(f.channel().await)
        .who_am_i(authed(WhoAmIRequest {}, token))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        (me.concession_id.as_str(), me.role.as_str()),
        (OWN, "authority")
    );
    let actor = format!("token:{}/authority", me.token_id);

    let asset = AssetsClient::new(f.channel().await)
        .create_asset(authed(
            CreateAssetRequest {
                slug: "tunnel-n".into(),
                kind: 2,
                name: "North tunnel".into(),
            },
            token,
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(asset.concession_id, OWN);
    assert_eq!(f.store.asset("tunnel-n").unwrap().concession_id, OWN);

    let mut history = HistoryClient::new(f.channel().await);
    let tag = |name: &str| TagVersionRequest {
        asset: "bridge-n".into(),
        name: name.into(),
        rev: f.versions[1].clone(),
        named: false,
    };
    let tagged = history
        .tag_version(authed(tag("accepted"), token))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(tagged.target, f.versions[1]);
    assert_eq!(
        f.store
            .resolve("bridge-n", "tags/accepted")
            .unwrap()
            .to_hex(),
        f.versions[1]
    );
    let again = history
        .tag_version(authed(tag("accepted"), token))
        .await
        .unwrap_err();
    assert_eq!(again.code(), Code::AlreadyExists);

    let audited = f.audit_by(&actor);
    assert!(
        audited.contains(&("asset.create".into(), "tunnel-n".into())),
        "{audited:?}"
    );
    assert!(
        audited.contains(&("ref.set".into(), "bridge-n:tags/accepted".into())),
        "{audited:?}"
    );
    f.store.verify_audit_chain().unwrap();
}

#[tokio::test]
async fn health_and_reflection_answer_without_a_token() {
    use tonic_health::pb::health_client::HealthClient;
    use tonic_reflection::pb::v1::ServerReflectionRequest;
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;

    let f = fixture(None).await;
    let health = HealthClient::new(f.channel().await)
        .check(tonic_health::pb::HealthCheckRequest {
            service: "twinvault.api.v1.History".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        health.status,
        tonic_health::pb::health_check_response::ServingStatus::Serving as i32
    );

    let request = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut answers = ServerReflectionClient::new(f.channel().await)
        .server_reflection_info(tokio_stream::iter([request]))
        .await
        .unwrap()
        .into_inner();
    let answer = answers.message().await.unwrap().unwrap();
    let Some(MessageResponse::ListServicesResponse(list)) = answer.message_response else {
        panic!("not a service list: {answer:?}");
    };
    let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
    for name in twinvault_api::server::SERVICES {
        assert!(
            names.iter().any(|n| n == name),
            "{name} missing from {names:?}"
        );
    }
}
