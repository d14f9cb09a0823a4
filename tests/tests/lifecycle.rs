//! Golden end-to-end run of the demo lifecycle through schema, store and api:
//! same inputs give the same version hashes, the same diff, the same as-of answer
//! and the same exported row counts, run after run and machine after machine.

use twinvault_store::Store;
use twinvault_tests::assert_golden;

#[test]
fn demo_lifecycle_matches_golden() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path().join("store")).unwrap();
    let summary = twinvault_api::demo::build(&store).unwrap();
    assert!(summary.fsck_clean);
    let tables = store.export_parquet(&dir.path().join("parquet")).unwrap();
    let rows: serde_json::Map<String, serde_json::Value> = tables
        .iter()
        .map(|t| (t.table.clone(), t.rows.into()))
        .collect();
    let golden = serde_json::json!({
        "versions": summary.versions,
        "log": summary.log,
        "diff_as_built_to_main": summary.diff_first_last,
        "as_of_2027_05_01": summary.as_of_2027_05_01,
        "crack_track": summary.crack_track,
        "objects": summary.fsck_objects,
        "audit_entries": summary.audit_entries,
        "exported_rows": rows,
    });
    assert_golden("demo_lifecycle", &golden);
}

#[test]
fn a_second_store_gets_the_same_hashes() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let sa = twinvault_api::demo::build(&Store::init(a.path()).unwrap()).unwrap();
    let sb = twinvault_api::demo::build(&Store::init(b.path()).unwrap()).unwrap();
    let ids = |s: &twinvault_api::demo::DemoSummary| {
        s.versions.iter().map(|v| v.id.clone()).collect::<Vec<_>>()
    };
    assert_eq!(ids(&sa), ids(&sb));
}
