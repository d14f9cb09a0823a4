//! Knowledge documents: stored once by id, refused when an id would change
//! meaning, kept by GC, checked by fsck.

use std::time::Duration;

use twinvault_schema::record::{KnowledgeDoc, Threshold};
use twinvault_store::{GcPolicy, Store};

fn doc(id: &str, text: &str) -> KnowledgeDoc {
    KnowledgeDoc {
        id: id.into(),
        kind: "provision".into(),
        standard: "EN 1992-1-1".into(),
        clause: "7.3.1 Table 7.1N".into(),
        applies_to: vec!["crack".into()],
        thresholds: vec![Threshold {
            quantity: "max_width_mm".into(),
            comparator: ">".into(),
            value: 0.3,
            unit: "mm".into(),
            condition_state: 0,
        }],
        text: text.into(),
        title: String::new(),
    }
}

#[test]
fn documents_are_immutable_by_id() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path()).unwrap();
    let docs = [
        doc("en1992-w-xc2", "Limit 0.3 mm in XC2-XC4."),
        doc("en1992-w-x0", "Limit 0.4 mm in X0/XC1."),
    ];
    assert_eq!(store.put_knowledge(&docs, "kb").unwrap(), 2);
    assert_eq!(
        store.put_knowledge(&docs[..1], "kb").unwrap(),
        0,
        "same content is a no-op"
    );
    let audit = store.verify_audit_chain().unwrap();
    let err = store
        .put_knowledge(
            &[doc("en1992-w-x0", "Limit changed."), doc("new", "x")],
            "kb",
        )
        .unwrap_err();
    assert!(err.to_string().contains("new id"), "{err}");
    assert_eq!(
        store.knowledge_ids().unwrap(),
        ["en1992-w-x0", "en1992-w-xc2"],
        "nothing of the refused batch stored"
    );
    assert_eq!(store.verify_audit_chain().unwrap(), audit);
    assert_eq!(
        store.knowledge_doc("en1992-w-xc2").unwrap().unwrap(),
        docs[0]
    );

    let policy = GcPolicy {
        grace: Duration::ZERO,
        keep_unreferenced_versions: Duration::ZERO,
        dry_run: false,
    };
    let report = store.gc(policy, "test").unwrap();
    assert!(
        report.freed.is_empty(),
        "knowledge documents are roots: {:?}",
        report.freed
    );
    assert!(store.knowledge_doc("en1992-w-x0").unwrap().is_some());
    let fsck = store.fsck().unwrap();
    assert!(fsck.is_clean() && fsck.objects_reachable == 2, "{fsck:?}");
}
