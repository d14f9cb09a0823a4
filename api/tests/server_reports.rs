//! Knowledge.Search, Reports.Compliance and Reports.Diagnosis on loopback with
//! their real answers checked.

mod server_support;

use server_support::reports::{
    CS3_ON, DAYS_OVERDUE, DEADLINE, DEDUCTION, EPOCHS, SPALL, TRACK, girder_crack, search, seed,
};
use server_support::{OTHER, OWN, authed, fixture};
use twinvault_api::server::KnowledgeBackend;
use twinvault_schema::api::knowledge_client::KnowledgeClient;
use twinvault_schema::api::reports_client::ReportsClient;
use twinvault_schema::api::*;
use twinvault_schema::record::DefectClass;
use twinvault_store::Role;

/// A second server on the fixture's store, started after the test's ingest (the
/// knowledge base is loaded at start), searching with `backend`.
async fn serve(
    f: &server_support::Fixture,
    backend: KnowledgeBackend,
) -> (twinvault_api::server::Running, tonic::transport::Channel) {
    let addr = "127.0.0.1:0".parse().unwrap();
    let running = twinvault_api::server::start_with(f.store.clone(), addr, None, backend)
        .await
        .unwrap();
    let channel = tonic::transport::Channel::from_shared(format!("http://{}", running.addr))
        .unwrap()
        .connect()
        .await
        .unwrap();
    (running, channel)
}

#[tokio::test]
async fn search_ranks_the_provisions_that_grade_the_defect() {
    let f = fixture(None).await;
    let mut client = KnowledgeClient::new(f.channel().await);
    let token = f.token(OTHER, Role::Auditor);
    let request = SearchRequest {
        class: DefectClass::Crack as i32,
        material: "prestressed_concrete".into(),
        component: "girder".into(),
        width_mm: Some(0.3),
        kind: "provision".into(),
        ..search("crack width", 5)
    };
    let got = client
        .search(authed(request, token))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got.retriever, "bm25");
    assert!(got.query_text.contains("prestressed concrete"), "{got:?}");
    assert!(got.query_text.contains("0.3 mm"), "{got:?}");
    assert!((1..=5).contains(&got.hits.len()), "{got:?}");
    let mbei = got.hits.iter().find(|h| h.id == "aashto-mbei-1110");
    let mbei = mbei.unwrap_or_else(|| panic!("MBEI 1110 not found: {got:?}"));
    assert_eq!(mbei.standard, "AASHTO MBEI");
    assert!(mbei.clause.contains("1110"), "{mbei:?}");
    assert!(!mbei.title.is_empty());
    assert!(
        got.hits
            .iter()
            .all(|h| h.kind == "provision" && h.score > 0.0)
    );
    assert!(got.hits.windows(2).all(|w| w[0].score >= w[1].score));
    // Without a kind, expert cases rank beside provisions; k bounds the list.
    let both = client
        .search(authed(search("spalling exposed rebar deck", 50), token))
        .await
        .unwrap()
        .into_inner();
    assert!(both.hits.iter().any(|h| h.kind == "case"), "{both:?}");
    assert!(both.hits.iter().any(|h| h.kind == "provision"), "{both:?}");
    assert!(both.hits.len() <= 50);
    let one = client
        .search(authed(search("spalling exposed rebar deck", 1), token))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(one.hits.len(), 1);
    assert_eq!(one.hits[0], both.hits[0]);
}

#[tokio::test]
async fn compliance_reports_the_overdue_crack_and_its_deduction() {
    let f = fixture(None).await;
    seed(&f);
    let mut client = ReportsClient::new(f.channel().await);
    let request = ComplianceRequest {
        asset: "culvert-n".into(),
        from: EPOCHS[0].into(),
        to: EPOCHS[1].into(),
        ..Default::default()
    };
    let got = client
        .compliance(authed(request, f.token(OWN, Role::Auditor)))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        (got.asset.as_str(), got.concession.as_str()),
        ("culvert-n", OWN)
    );
    assert_eq!((got.from.as_str(), got.to.as_str()), (EPOCHS[0], EPOCHS[1]));
    assert_eq!(got.currency, "EUR");
    assert_eq!(got.epochs, EPOCHS);
    assert_eq!(got.defects.len(), 2, "{got:?}");
    assert_eq!(got.next_page_token, "");
    let crack = &got.defects[0];
    assert_eq!(crack.track_id, TRACK);
    assert_eq!(crack.category, "crack");
    assert_eq!(crack.component, "barrel");
    assert_eq!(crack.detected, EPOCHS[0]);
    assert_eq!(crack.worst_condition_state, 3);
    assert_eq!(crack.deadline, DEADLINE);
    assert_eq!(crack.rectified_on, "");
    assert_eq!(crack.status, "overdue");
    assert_eq!(crack.days_overdue, DAYS_OVERDUE);
    assert_eq!(crack.deduction, DEDUCTION);
    let spall = &got.defects[1];
    assert_eq!(
        (spall.track_id, spall.status.as_str()),
        (SPALL, "not_contractual")
    );
    assert_eq!(got.total_deduction, DEDUCTION);
    // The widening crack reaches CS3 where its width line meets 1.27 mm.
    let c = &got.forecasts[0];
    assert_eq!((c.track_id, c.current_state, c.next_state), (TRACK, 2, 3));
    assert_eq!(
        (c.outlook.as_str(), c.measure.as_str()),
        ("predicted", "width_mm")
    );
    assert_eq!((c.threshold, c.last_value), (Some(1.27), Some(0.8)));
    assert_eq!((c.model.as_str(), c.predicted.as_str()), ("linear", CS3_ON));
    // The spall, seen once: graded, nothing to fit yet.
    let s = &got.forecasts[1];
    assert_eq!((s.track_id, s.outlook.as_str()), (SPALL, "one_epoch"));
    assert_eq!(s.predicted, "");
    // The JSON is the CLI's report.json: the same numbers, and the rest beside them.
    let json: serde_json::Value = serde_json::from_str(&got.report_json).unwrap();
    assert_eq!(json["total_deduction"], DEDUCTION);
    assert_eq!(json["defects"][0]["track_id"], TRACK);
    assert!(json["handback"].is_object(), "{json}");
    // Without a period: the concession's start to the latest epoch.
    let default = client
        .compliance(authed(
            ComplianceRequest {
                asset: "culvert-n".into(),
                ..Default::default()
            },
            f.token(OWN, Role::Concessionaire),
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        (default.from.as_str(), default.to.as_str()),
        ("2027-01-01", EPOCHS[1])
    );
    assert_eq!(default.total_deduction, DEDUCTION);
}

#[tokio::test]
async fn compliance_pages_defects_with_their_forecasts() {
    let f = fixture(None).await;
    seed(&f);
    let mut client = ReportsClient::new(f.channel().await);
    let token = f.token(OWN, Role::Authority);
    let page = |page_token: String| ComplianceRequest {
        asset: "culvert-n".into(),
        page_size: 1,
        page_token,
        ..Default::default()
    };
    let first = client
        .compliance(authed(page(String::new()), token))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(first.defects.len(), 1);
    assert_eq!(first.defects[0].track_id, TRACK);
    assert_eq!(first.forecasts.len(), 1);
    assert_eq!(first.forecasts[0].track_id, TRACK);
    assert!(!first.next_page_token.is_empty());
    assert!(!first.report_json.is_empty());
    let second = client
        .compliance(authed(page(first.next_page_token.clone()), token))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(second.defects[0].track_id, SPALL);
    assert_eq!(second.forecasts[0].track_id, SPALL);
    assert_eq!(second.next_page_token, "");
    // Totals on every page, report.json on the first only.
    assert_eq!(second.total_deduction, first.total_deduction);
    assert_eq!(second.condition, first.condition);
    assert_eq!(second.report_json, "");
    let bad = client
        .compliance(authed(page("zz".into()), token))
        .await
        .unwrap_err();
    assert_eq!(bad.code(), tonic::Code::InvalidArgument, "{bad:?}");
}

#[tokio::test]
async fn diagnosis_grades_cites_and_sets_the_deadline() {
    let f = fixture(None).await;
    let mut client = ReportsClient::new(f.channel().await);
    let got = client
        .diagnosis(authed(girder_crack(), f.token(OWN, Role::Concessionaire)))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got.condition_state, 2, "{got:?}");
    assert_eq!(got.risk, "moderate");
    let mbei = got.citations.iter().find(|c| c.id == "aashto-mbei-1130");
    let mbei = mbei.unwrap_or_else(|| panic!("MBEI 1130 not cited: {got:?}"));
    assert_eq!(mbei.standard, "AASHTO MBEI");
    assert!(mbei.clause.contains("1130"), "{mbei:?}");
    assert_eq!(got.deadline_days, Some(28));
    assert!(!got.action.is_empty());
    assert!(got.text.contains("0.3 mm"), "{}", got.text);
    assert!(got.text.contains("CS2"), "{}", got.text);
    // Retrieval found the exposure's limit; the verifier added the grading provision.
    assert!(
        got.retrieved.iter().any(|id| id == "en-1992-1-1-7.1n-xc2"),
        "{got:?}"
    );
    assert!(
        got.flags.iter().any(|f| f.contains("aashto-mbei-1130")),
        "{got:?}"
    );
}

#[tokio::test]
async fn search_reads_the_stores_ingested_knowledge_when_there_is_some() {
    let f = fixture(None).await;
    let doc = twinvault_schema::record::KnowledgeDoc {
        id: "local-crack-rule".into(),
        kind: "provision".into(),
        standard: "Owner manual".into(),
        clause: "4.2".into(),
        title: "Crack mapping on culverts".into(),
        applies_to: vec!["class:crack".into()],
        text: "Map every crack on the culvert barrel.".into(),
        ..Default::default()
    };
    f.store.put_knowledge(&[doc], "setup").unwrap();
    // The base is loaded once at start: a server started after the ingest sees it.
    let (running, channel) = serve(&f, KnowledgeBackend::default()).await;
    let got = KnowledgeClient::new(channel)
        .search(authed(
            search("crack culvert barrel", 10),
            f.token(OWN, Role::Auditor),
        ))
        .await
        .unwrap()
        .into_inner();
    let ids: Vec<&str> = got.hits.iter().map(|h| h.id.as_str()).collect();
    assert_eq!(ids, ["local-crack-rule"]);
    assert_eq!(
        (got.hits[0].standard.as_str(), got.hits[0].clause.as_str()),
        ("Owner manual", "4.2")
    );
    running.shutdown().await.unwrap();
}

#[tokio::test]
async fn search_answers_from_the_stores_lancedb_table_when_asked() {
    use twinvault_diagnose::knowledge::KnowledgeBase;
    use twinvault_diagnose::retrieve::{
        MiniLmEmbedder, embed_knowledge, index_knowledge, lance_dir,
    };
    let f = fixture(None).await;
    // What `twinvault ingest kb` writes: the documents, then their vectors in LanceDB.
    let docs = KnowledgeBase::builtin().docs();
    let vectors = embed_knowledge(docs, &MiniLmEmbedder::builtin().unwrap()).unwrap();
    f.store.put_knowledge(docs, "setup").unwrap();
    index_knowledge(&lance_dir(f.store.root()), "builtin", docs, &vectors).unwrap();
    let (running, channel) = serve(&f, KnowledgeBackend::Lance).await;
    let request = SearchRequest {
        class: DefectClass::Crack as i32,
        width_mm: Some(0.3),
        kind: "provision".into(),
        ..search("crack across the web of a reinforced concrete girder", 5)
    };
    let got = KnowledgeClient::new(channel)
        .search(authed(request, f.token(OWN, Role::Auditor)))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got.retriever, "minilm-lance");
    assert_eq!(got.hits.len(), 5, "{got:?}");
    assert!(got.hits.iter().all(|h| h.kind == "provision"));
    assert!(
        got.hits
            .iter()
            .all(|h| h.score > 0.0 && h.score <= 1.0 + 1e-6)
    );
    assert!(got.hits.windows(2).all(|w| w[0].score >= w[1].score));
    running.shutdown().await.unwrap();
}
