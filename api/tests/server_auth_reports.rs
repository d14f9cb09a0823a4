//! The auth matrix of the knowledge and report RPCs on loopback: each role × each
//! RPC × its own concession and another. Search and Diagnosis name no asset, so
//! "another" is a token of the other concession; Compliance of another
//! concession's asset answers as a missing asset would. None of them writes.

mod server_support;

use server_support::matrix::check_cell;
use server_support::reports::seed;
use server_support::{Fixture, OTHER, OWN, ROLES, authed, fixture};
use tonic::{Code, Status};
use twinvault_schema::api::knowledge_client::KnowledgeClient;
use twinvault_schema::api::reports_client::ReportsClient;
use twinvault_schema::api::*;
use twinvault_schema::record::DefectClass;

#[derive(Debug, Clone, Copy)]
enum Rpc {
    Search,
    Compliance,
    Diagnosis,
}

const OK: Code = Code::Ok;
const HIDDEN: Code = Code::NotFound;

/// rpc, then the expected code per role (authority, concessionaire, auditor) on
/// the token's own concession, then on another.
const MATRIX: [(Rpc, [Code; 3], [Code; 3]); 3] = [
    (Rpc::Search, [OK, OK, OK], [OK, OK, OK]),
    (Rpc::Compliance, [OK, OK, OK], [HIDDEN, HIDDEN, HIDDEN]),
    (Rpc::Diagnosis, [OK, OK, OK], [OK, OK, OK]),
];

async fn call(f: &Fixture, rpc: Rpc, token: &str, asset: &str) -> Result<(), Status> {
    let ch = f.channel().await;
    match rpc {
        Rpc::Search => KnowledgeClient::new(ch)
            .search(authed(
                SearchRequest {
                    query: "crack width deck".into(),
                    k: 3,
                    ..Default::default()
                },
                token,
            ))
            .await
            .map(drop),
        Rpc::Compliance => ReportsClient::new(ch)
            .compliance(authed(
                ComplianceRequest {
                    asset: asset.into(),
                    ..Default::default()
                },
                token,
            ))
            .await
            .map(drop),
        Rpc::Diagnosis => ReportsClient::new(ch)
            .diagnosis(authed(
                DiagnosisRequest {
                    class: DefectClass::Spalling as i32,
                    material: "reinforced_concrete".into(),
                    depth_mm: Some(30.0),
                    extent_mm: Some(200.0),
                    component: "deck".into(),
                    ..Default::default()
                },
                token,
            ))
            .await
            .map(drop),
    }
}

#[tokio::test]
async fn every_role_reads_knowledge_and_reports_of_its_own_concession_only() {
    let f = fixture(None).await;
    seed(&f);
    for (rpc, own, other) in MATRIX {
        // Own: the token's concession and its asset; other: the other concession's
        // token (the asset-free RPCs) or asset (Compliance).
        for (target, asset, expected) in [(OWN, "culvert-n", own), (OTHER, "bridge-s", other)] {
            for (role, want) in ROLES.iter().zip(expected) {
                let concession = match rpc {
                    Rpc::Compliance => OWN,
                    Rpc::Search | Rpc::Diagnosis => target,
                };
                let token = f.token(concession, *role);
                let what = format!("{rpc:?} as {concession} {role} on {target}'s {asset}");
                let call = call(&f, rpc, token, asset);
                check_cell(&f, what, (*role, token), want, false, call).await;
            }
        }
    }
    // Without a token nothing answers.
    let status = KnowledgeClient::new(f.channel().await)
        .search(SearchRequest {
            query: "crack".into(),
            k: 1,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated);
    f.store.verify_audit_chain().unwrap();
}
