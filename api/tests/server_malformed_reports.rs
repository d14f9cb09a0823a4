//! Malformed knowledge and report requests on loopback (k out of range, empty
//! query, unknown asset, bad date, unknown class or material): each answered
//! with the right code and a message naming the field, while nothing is stored.

mod server_support;

use server_support::reports::{girder_crack, search, seed};
use server_support::{OWN, authed, fixture};
use tonic::Code;
use twinvault_schema::api::knowledge_client::KnowledgeClient;
use twinvault_schema::api::reports_client::ReportsClient;
use twinvault_schema::api::*;
use twinvault_schema::record::DefectClass;
use twinvault_store::Role;

#[tokio::test]
async fn malformed_report_and_search_requests_get_the_right_code() {
    let f = fixture(None).await;
    seed(&f);
    let token = f.token(OWN, Role::Authority);
    let audit_before = f.store.audit_entries(0, 10_000).unwrap().len();
    let ch = f.channel().await;
    let (mut knowledge, mut reports) = (KnowledgeClient::new(ch.clone()), ReportsClient::new(ch));
    let compliance = |asset: &str, from: &str, to: &str| ComplianceRequest {
        asset: asset.into(),
        from: from.into(),
        to: to.into(),
        ..Default::default()
    };
    let diagnosis = |class: i32, material: &str| DiagnosisRequest {
        class,
        material: material.into(),
        ..girder_crack()
    };
    let efflorescence = DefectClass::Efflorescence as i32;
    let cases: Vec<(&str, Result<(), tonic::Status>, Code, &str)> = vec![
        (
            "k = 0",
            knowledge
                .search(authed(search("crack", 0), token))
                .await
                .map(drop),
            Code::InvalidArgument,
            "k",
        ),
        (
            "k = 51",
            knowledge
                .search(authed(search("crack", 51), token))
                .await
                .map(drop),
            Code::InvalidArgument,
            "k",
        ),
        (
            "empty query",
            knowledge
                .search(authed(search("  the ", 5), token))
                .await
                .map(drop),
            Code::InvalidArgument,
            "query",
        ),
        (
            "unknown search class",
            knowledge
                .search(authed(
                    SearchRequest {
                        class: 99,
                        ..search("crack", 5)
                    },
                    token,
                ))
                .await
                .map(drop),
            Code::InvalidArgument,
            "class",
        ),
        (
            "bad kind",
            knowledge
                .search(authed(
                    SearchRequest {
                        kind: "rule".into(),
                        ..search("crack", 5)
                    },
                    token,
                ))
                .await
                .map(drop),
            Code::InvalidArgument,
            "kind",
        ),
        (
            "unknown asset",
            reports
                .compliance(authed(compliance("nope", "", ""), token))
                .await
                .map(drop),
            Code::NotFound,
            "nope",
        ),
        (
            "bad date",
            reports
                .compliance(authed(compliance("culvert-n", "2027-13-01", ""), token))
                .await
                .map(drop),
            Code::InvalidArgument,
            "from",
        ),
        (
            "to before from",
            reports
                .compliance(authed(
                    compliance("culvert-n", "2027-03-01", "2027-01-01"),
                    token,
                ))
                .await
                .map(drop),
            Code::InvalidArgument,
            "before",
        ),
        (
            "no asset",
            reports
                .compliance(authed(compliance("", "", ""), token))
                .await
                .map(drop),
            Code::InvalidArgument,
            "asset",
        ),
        (
            "unknown class",
            reports
                .diagnosis(authed(diagnosis(99, "steel"), token))
                .await
                .map(drop),
            Code::InvalidArgument,
            "class",
        ),
        (
            "class a case cannot take",
            reports
                .diagnosis(authed(diagnosis(efflorescence, "steel"), token))
                .await
                .map(drop),
            Code::InvalidArgument,
            "class",
        ),
        (
            "no class",
            reports
                .diagnosis(authed(diagnosis(0, "steel"), token))
                .await
                .map(drop),
            Code::InvalidArgument,
            "class",
        ),
        (
            "unknown material",
            reports
                .diagnosis(authed(
                    diagnosis(DefectClass::Crack as i32, "timber"),
                    token,
                ))
                .await
                .map(drop),
            Code::InvalidArgument,
            "material",
        ),
        (
            "negative width",
            reports
                .diagnosis(authed(
                    DiagnosisRequest {
                        width_mm: Some(-1.0),
                        ..girder_crack()
                    },
                    token,
                ))
                .await
                .map(drop),
            Code::InvalidArgument,
            "width_mm",
        ),
    ];
    for (what, got, code, names) in cases {
        let status = got.expect_err(what);
        assert_eq!(status.code(), code, "{what}: {status:?}");
        assert!(status.message().contains(names), "{what}: {status:?}");
    }
    // An asset whose concession has no requirements stored is a precondition.
    let bare = fixture(None).await;
    let status = ReportsClient::new(bare.channel().await)
        .compliance(authed(
            compliance("bridge-n", "", ""),
            bare.token(OWN, Role::Auditor),
        ))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::FailedPrecondition, "{status:?}");
    assert_eq!(
        f.store.audit_entries(0, 10_000).unwrap().len(),
        audit_before
    );
}
