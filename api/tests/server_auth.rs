//! The auth matrix on loopback: each role × each read and write RPC × an asset of
//! the token's own concession and of another, and tokens that are missing,
//! malformed, unknown, expired or revoked.

mod server_support;

use server_support::matrix::check_cell;
use server_support::upload::{chunks, file};
use server_support::{Fixture, OTHER, OWN, authed, fixture};
use tonic::{Code, Status};
use twinvault_schema::api::assets_client::AssetsClient;
use twinvault_schema::api::epochs_client::EpochsClient;
use twinvault_schema::api::history_client::HistoryClient;
use twinvault_schema::api::*;
use twinvault_store::Role;

#[derive(Debug, Clone, Copy)]
enum Rpc {
    GetAsset,
    Log,
    AsOf,
    Diff,
    TrackHistory,
    TagVersion,
    UploadImages,
    UploadStatus,
}

const OK: Code = Code::Ok;
const DENIED: Code = Code::PermissionDenied;
// Another concession's asset answers as a missing one would.
const HIDDEN: Code = Code::NotFound;

/// rpc, then the expected code per role (authority, concessionaire, auditor) on
/// an asset of the token's own concession, then on one of another.
const MATRIX: [(Rpc, [Code; 3], [Code; 3]); 8] = [
    (Rpc::GetAsset, [OK, OK, OK], [HIDDEN, HIDDEN, HIDDEN]),
    (Rpc::Log, [OK, OK, OK], [HIDDEN, HIDDEN, HIDDEN]),
    (Rpc::AsOf, [OK, OK, OK], [HIDDEN, HIDDEN, HIDDEN]),
    (Rpc::Diff, [OK, OK, OK], [HIDDEN, HIDDEN, HIDDEN]),
    (Rpc::TrackHistory, [OK, OK, OK], [HIDDEN, HIDDEN, HIDDEN]),
    (
        Rpc::TagVersion,
        [OK, DENIED, DENIED],
        [HIDDEN, DENIED, DENIED],
    ),
    (
        Rpc::UploadImages,
        [DENIED, OK, DENIED],
        [DENIED, HIDDEN, DENIED],
    ),
    (
        Rpc::UploadStatus,
        [DENIED, OK, DENIED],
        [DENIED, HIDDEN, DENIED],
    ),
];

async fn call(f: &Fixture, rpc: Rpc, token: &str, asset: &str, n: u8) -> Result<(), Status> {
    let ch = f.channel().await;
    let a = asset.to_string();
    match rpc {
        Rpc::GetAsset => AssetsClient::new(ch)
            .get_asset(authed(GetAssetRequest { slug: a }, token))
            .await
            .map(drop),
        Rpc::Log => HistoryClient::new(ch)
            .log(authed(
                LogRequest {
                    asset: a,
                    ..Default::default()
                },
                token,
            ))
            .await
            .map(drop),
        Rpc::AsOf => HistoryClient::new(ch)
            .as_of(authed(
                AsOfRequest {
                    asset: a,
                    time: "2028-01-01".into(),
                },
                token,
            ))
            .await
            .map(drop),
        Rpc::Diff => HistoryClient::new(ch)
            .diff(authed(
                DiffRequest {
                    asset: a,
                    from: "main".into(),
                    to: "main".into(),
                },
                token,
            ))
            .await
            .map(drop),
        Rpc::TrackHistory => HistoryClient::new(ch)
            .track_history(authed(
                TrackHistoryRequest {
                    asset: a,
                    track_id: 7,
                },
                token,
            ))
            .await
            .map(drop),
        Rpc::TagVersion => HistoryClient::new(ch)
            .tag_version(authed(
                TagVersionRequest {
                    asset: a,
                    name: format!("t{n}"),
                    ..Default::default()
                },
                token,
            ))
            .await
            .map(drop),
        Rpc::UploadImages => {
            let stream = tokio_stream::iter(chunks(asset, "a.jpg", &file(n, 3000), 1024));
            EpochsClient::new(ch)
                .upload_images(authed(stream, token))
                .await
                .map(drop)
        }
        Rpc::UploadStatus => {
            let hash = blake3::hash(&file(n, 3000)).to_hex().to_string();
            EpochsClient::new(ch)
                .upload_status(authed(
                    UploadStatusRequest {
                        asset: a,
                        file_hash: hash,
                    },
                    token,
                ))
                .await
                .map(drop)
        }
    }
}

#[tokio::test]
async fn each_role_reaches_what_the_matrix_says_and_nothing_of_another_concession() {
    let f = fixture(None).await;
    let roles = [Role::Authority, Role::Concessionaire, Role::Auditor];
    let mut n = 0u8;
    for (rpc, own, other) in MATRIX {
        for (target, asset, expected) in [(OWN, "bridge-n", own), (OTHER, "bridge-s", other)] {
            for (role, want) in roles.iter().zip(expected) {
                n += 1;
                let token = f.token(OWN, *role);
                let what = format!("{rpc:?} as {role} on {target}'s {asset}");
                let is_write = matches!(rpc, Rpc::TagVersion | Rpc::UploadImages);
                let call = call(&f, rpc, token, asset, n);
                check_cell(&f, what, (*role, token), want, is_write, call).await;
            }
        }
    }
    // Listing shows only the token's own concession, whatever the role.
    for role in roles {
        let listed = AssetsClient::new(f.channel().await)
            .list_assets(authed(ListAssetsRequest::default(), f.token(OTHER, role)))
            .await
            .unwrap()
            .into_inner();
        let slugs: Vec<String> = listed.assets.into_iter().map(|a| a.slug).collect();
        assert_eq!(slugs, ["bridge-s"], "{role}");
    }
    // Registering an asset is the authority's alone.
    for (role, want) in roles.iter().zip([OK, DENIED, DENIED]) {
        let request = CreateAssetRequest {
            slug: format!("new-{role}"),
            kind: 1,
            name: String::new(),
        };
        let got = AssetsClient::new(f.channel().await)
            .create_asset(authed(request, f.token(OWN, *role)))
            .await;
        assert_eq!(
            got.as_ref().err().map_or(Code::Ok, |s| s.code()),
            want,
            "{role}: {got:?}"
        );
        assert_eq!(f.store.asset(&format!("new-{role}")).is_ok(), want == OK);
    }
    f.store.verify_audit_chain().unwrap();
}

#[tokio::test]
async fn missing_unknown_expired_and_revoked_tokens_are_unauthenticated() {
    let f = fixture(None).await;
    let now = chrono::Utc::now().timestamp();
    let (_, expiring) = f
        .store
        .create_token(OWN, Role::Auditor, Some(now + 1), "t")
        .unwrap();
    let (revoked, revoked_secret) = f.store.create_token(OWN, Role::Auditor, None, "t").unwrap();
    f.store.revoke_token(&revoked.id, "t").unwrap();
    let valid = f.token(OWN, Role::Auditor).to_string();
    let forged = format!("{}{}", &valid[..valid.len() - 4], "0000");
    tokio::time::sleep(std::time::Duration::from_millis(2100)).await;
    let get = || GetAssetRequest {
        slug: "bridge-n".into(),
    };
    let mut client = AssetsClient::new(f.channel().await);
    let missing = client.get_asset(get()).await.unwrap_err();
    assert_eq!(missing.code(), Code::Unauthenticated);
    let mut basic = tonic::Request::new(get());
    basic
        .metadata_mut()
        .insert("authorization", "Basic abc".parse().unwrap());
    assert_eq!(
        client.get_asset(basic).await.unwrap_err().code(),
        Code::Unauthenticated
    );
    for (what, token) in [
        ("junk", "junk"),
        ("forged", forged.as_str()),
        ("expired", &expiring),
        ("revoked", &revoked_secret),
    ] {
        let status = client.get_asset(authed(get(), token)).await.unwrap_err();
        assert_eq!(status.code(), Code::Unauthenticated, "{what}: {status:?}");
        if what == "expired" || what == "revoked" {
            assert!(status.message().contains(what), "{status:?}");
        }
    }
    // The same call with a live token works, so the refusals above are the token's.
    client.get_asset(authed(get(), &valid)).await.unwrap();
}
