//! Malformed requests on loopback (unknown asset, bad date, bad page token, bad
//! names): each answered with the right status and a message naming the field,
//! while nothing is stored.

mod server_support;

use server_support::{OWN, authed, fixture};
use tonic::Code;
use twinvault_schema::api::assets_client::AssetsClient;
use twinvault_schema::api::history_client::HistoryClient;
use twinvault_schema::api::*;
use twinvault_store::Role;

#[tokio::test]
async fn malformed_requests_name_the_field_get_the_right_code_and_store_nothing() {
    let f = fixture(None).await;
    let (reader, authority) = (f.token(OWN, Role::Auditor), f.token(OWN, Role::Authority));
    let before = (
        f.store.audit_entries(0, 10_000).unwrap().len(),
        f.store.assets().unwrap().len(),
    );
    let ch = f.channel().await;
    let (mut assets, mut history) = (AssetsClient::new(ch.clone()), HistoryClient::new(ch));
    let as_of = |asset: &str, time: &str| AsOfRequest {
        asset: asset.into(),
        time: time.into(),
    };
    let track = |asset: &str, track_id| TrackHistoryRequest {
        asset: asset.into(),
        track_id,
    };
    let diff = |from: &str| DiffRequest {
        asset: "bridge-n".into(),
        from: from.into(),
        to: "main".into(),
    };
    let bad_token = |t: &str| ListAssetsRequest {
        page_size: 1,
        page_token: t.into(),
    };
    let log_token = LogRequest {
        asset: "bridge-n".into(),
        page_token: "7a7a".into(),
        ..Default::default()
    };
    let create = |slug: &str, kind| CreateAssetRequest {
        slug: slug.into(),
        kind,
        name: String::new(),
    };
    let tag = TagVersionRequest {
        asset: "bridge-n".into(),
        name: "a b".into(),
        ..Default::default()
    };
    let results: Vec<(&str, Result<(), tonic::Status>, Code, &str)> = vec![
        (
            "unknown asset",
            assets
                .get_asset(authed(
                    GetAssetRequest {
                        slug: "nope".into(),
                    },
                    reader,
                ))
                .await
                .map(drop),
            Code::NotFound,
            "nope",
        ),
        (
            "empty slug",
            assets
                .get_asset(authed(GetAssetRequest::default(), reader))
                .await
                .map(drop),
            Code::InvalidArgument,
            "slug",
        ),
        (
            "bad date",
            history
                .as_of(authed(as_of("bridge-n", "2027-13-45"), reader))
                .await
                .map(drop),
            Code::InvalidArgument,
            "time",
        ),
        (
            "no date",
            history
                .as_of(authed(as_of("bridge-n", ""), reader))
                .await
                .map(drop),
            Code::InvalidArgument,
            "time",
        ),
        (
            "as-of unknown asset",
            history
                .as_of(authed(as_of("nope", "2027-01-01"), reader))
                .await
                .map(drop),
            Code::NotFound,
            "nope",
        ),
        (
            "unknown track",
            history
                .track_history(authed(track("bridge-n", 99), reader))
                .await
                .map(drop),
            Code::NotFound,
            "99",
        ),
        (
            "unknown rev",
            history
                .diff(authed(diff("no-such-tag"), reader))
                .await
                .map(drop),
            Code::NotFound,
            "no-such-tag",
        ),
        (
            "bad page token",
            assets
                .list_assets(authed(bad_token("zz"), reader))
                .await
                .map(drop),
            Code::InvalidArgument,
            "page_token",
        ),
        (
            "foreign log token",
            history.log(authed(log_token, reader)).await.map(drop),
            Code::InvalidArgument,
            "page_token",
        ),
        (
            "bad slug",
            assets
                .create_asset(authed(create("Bad Slug", 1), authority))
                .await
                .map(drop),
            Code::InvalidArgument,
            "asset name",
        ),
        (
            "no kind",
            assets
                .create_asset(authed(create("fine", 0), authority))
                .await
                .map(drop),
            Code::InvalidArgument,
            "kind",
        ),
        (
            "taken slug",
            assets
                .create_asset(authed(create("bridge-n", 1), authority))
                .await
                .map(drop),
            Code::AlreadyExists,
            "bridge-n",
        ),
        (
            "bad tag name",
            history.tag_version(authed(tag, authority)).await.map(drop),
            Code::InvalidArgument,
            "ref name",
        ),
    ];
    for (what, got, code, field) in results {
        let err = got.expect_err(what);
        assert_eq!(err.code(), code, "{what}: {err:?}");
        assert!(
            err.message().contains(field),
            "{what}: {:?} lacks {field:?}",
            err.message()
        );
    }
    let after = (
        f.store.audit_entries(0, 10_000).unwrap().len(),
        f.store.assets().unwrap().len(),
    );
    assert_eq!(after, before, "a refused request wrote something");
}
