//! The CLI surface through the real binary: commands, `--json`, and one-line
//! errors with a non-zero exit for bad input, leaving the store unchanged.

use std::path::Path;
use std::process::Command;

mod cli_support;
use cli_support::{ok_json, twinvault};
use twinvault_diagnose::retrieve::{KnowledgeTable, lance_dir};

fn fails_with(store: &Path, args: &[&str], needle: &str) {
    let out = twinvault(store, args);
    assert!(!out.status.success(), "{args:?} succeeded");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        err.trim().lines().count(),
        1,
        "{args:?}: not one line: {err}"
    );
    assert!(err.contains(needle), "{args:?}: {err:?} lacks {needle:?}");
}

#[test]
fn demo_then_history_commands() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_twinvault"))
        .args(["--json", "demo", "--quick", "--out"])
        .arg(dir.path().join("demo"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let demo: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(dir.path().join("demo/demo-report.html").exists());
    assert!(dir.path().join("demo/parquet/versions.parquet").exists());
    let store = dir.path().join("demo/store");
    let versions = demo["summary"]["versions"].as_array().unwrap();
    assert_eq!(versions.len(), 3);
    // The pipeline's bridge: a reconstructed version, then one diagnosis per epoch
    // whose defects are the store's tracks.
    let pipeline = &demo["pipeline"];
    let diagnoses = pipeline["diagnoses"].as_array().unwrap();
    assert_eq!(diagnoses.len(), 4);
    // Each later epoch that registered added an update between them.
    let updates = pipeline["updates"].as_array().unwrap();
    let registered = updates
        .iter()
        .filter(|u| u.as_str().unwrap().contains(" -> version "))
        .count();
    assert!(registered >= 1, "{updates:?}");
    let river_log = ok_json(&store, &["log", "--asset", "river-bridge"]);
    assert_eq!(river_log.as_array().unwrap().len(), 1 + registered + 4);
    assert_eq!(river_log[0]["id"], diagnoses[3]["version"]);
    let river_tracks = ok_json(&store, &["defects", "--asset", "river-bridge"]);
    let max_track = diagnoses
        .iter()
        .flat_map(|d| d["defects"].as_array().unwrap())
        .map(|d| d["track_id"].as_u64().unwrap())
        .max()
        .unwrap();
    assert_eq!(river_tracks.as_array().unwrap().len() as u64, max_track);
    assert!(
        dir.path()
            .join("demo/diagnosis/diagnosis-2028-01-15.md")
            .exists()
    );
    // The pipeline's bridge under the same contract: one compliance row per track.
    let river_report: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.path().join("demo/compliance-river-bridge/report.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(river_report["asset"], "river-bridge");
    assert_eq!(
        river_report["defects"].as_array().unwrap().len() as u64,
        max_track
    );

    let log = ok_json(&store, &["log", "--asset", "demo-bridge"]);
    assert_eq!(log.as_array().unwrap().len(), 3);
    assert_eq!(log[0]["id"], versions[2]["id"]);

    let shown = ok_json(
        &store,
        &["show", "--asset", "demo-bridge", "--as-of", "2027-05-01"],
    );
    assert_eq!(shown["id"], versions[1]["id"]);
    let diff = ok_json(
        &store,
        &["diff", "--asset", "demo-bridge", "as-built", "main"],
    );
    assert_eq!(diff["defects_added"], serde_json::json!([3]));
    assert!(!diff["changed_bricks"].as_array().unwrap().is_empty());

    let track = ok_json(
        &store,
        &["defects", "--asset", "demo-bridge", "--track", "1"],
    );
    assert_eq!(track["measurements"].as_array().unwrap().len(), 3);
    let fsck = ok_json(&store, &["fsck"]);
    assert_eq!(fsck["problems"], serde_json::json!([]));
    let gc = ok_json(&store, &["gc", "--dry-run", "--grace-secs", "0"]);
    assert_eq!(
        gc["freed"],
        serde_json::json!([]),
        "demo objects are all reachable"
    );
    // The demo again into the same folder replaces its own previous run.
    let again = Command::new(env!("CARGO_BIN_EXE_twinvault"))
        .args(["--json", "demo", "--quick", "--out"])
        .arg(dir.path().join("demo"))
        .output()
        .unwrap();
    assert!(again.status.success());
    let again: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(
        again["summary"]["versions"], demo["summary"]["versions"],
        "same inputs, same version hashes"
    );
}

#[test]
fn bad_input_is_one_clear_line_and_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let not_a_store = dir.path().join("plain");
    std::fs::create_dir_all(&not_a_store).unwrap();
    fails_with(&not_a_store, &["asset", "list"], "not a twinvault store");

    let store = dir.path().join("store");
    assert!(twinvault(&store, &["init"]).status.success());
    fails_with(&store, &["init"], "already exists");
    assert!(
        twinvault(&store, &["asset", "create", "b1", "--kind", "bridge"])
            .status
            .success()
    );
    fails_with(
        &store,
        &["asset", "create", "b1", "--kind", "bridge"],
        "already exists",
    );
    fails_with(
        &store,
        &["asset", "create", "Bad Name", "--kind", "bridge"],
        "asset name",
    );
    fails_with(&store, &["log", "--asset", "b1"], "does not resolve");
    fails_with(
        &store,
        &["tag", "--asset", "b1", "v1", "--rev", "0123456789abcdef"],
        "does not resolve",
    );
    fails_with(&store, &["show", "--asset", "nope"], "does not exist");
    let before = ok_json(&store, &["fsck"]);
    assert_eq!(
        before["audit_entries"], 1,
        "only the asset creation was recorded"
    );
}

#[test]
fn tags_are_permanent() {
    let dir = tempfile::tempdir().unwrap();
    let demo = dir.path().join("demo");
    let out = Command::new(env!("CARGO_BIN_EXE_twinvault"))
        .args(["demo", "--quick", "--out"])
        .arg(&demo)
        .output()
        .unwrap();
    assert!(out.status.success());
    let store = demo.join("store");
    fails_with(
        &store,
        &["tag", "--asset", "demo-bridge", "as-built", "--rev", "main"],
        "already exists",
    );
    let shown = ok_json(&store, &["show", "--asset", "demo-bridge", "tags/as-built"]);
    assert_eq!(shown["valid_time"], "2027-01-15T00:00:00Z");
    let named = ok_json(
        &store,
        &[
            "tag",
            "--asset",
            "demo-bridge",
            "--named",
            "accepted",
            "--rev",
            "as-built",
        ],
    );
    assert_eq!(named["target"], shown["id"], "named versions move");

    // The demo's mesh out as GLB and in again as another asset's reference mesh.
    let glb = dir.path().join("deck.glb");
    let glb = glb.to_str().unwrap();
    let exported = ok_json(
        &store,
        &["export", "mesh", "--asset", "demo-bridge", "--out", glb],
    );
    assert!(exported["triangles"].as_u64().unwrap() > 0);
    assert!(
        twinvault(&store, &["asset", "create", "copy", "--kind", "bridge"])
            .status
            .success()
    );
    let args = [
        "ingest",
        "mesh",
        "--asset",
        "copy",
        "--date",
        "2027-08-01",
        glb,
    ];
    let ingested = ok_json(&store, &args);
    assert_eq!(ingested["triangles"], exported["triangles"]);
}

#[test]
fn ingest_epoch_and_knowledge() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("store");
    assert!(twinvault(&store, &["init"]).status.success());
    assert!(
        twinvault(&store, &["asset", "create", "lego", "--kind", "other"])
            .status
            .success()
    );
    let lego =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/lego/transforms_train.json");
    let lego = lego.to_str().unwrap();
    let epoch = ok_json(
        &store,
        &[
            "ingest",
            "epoch",
            "--asset",
            "lego",
            "--date",
            "2026-03-01",
            lego,
        ],
    );
    assert_eq!(epoch["frames"], 8);
    fails_with(
        &store,
        &[
            "ingest",
            "epoch",
            "--asset",
            "lego",
            "--date",
            "2026-03-01",
            lego,
        ],
        "already has an epoch",
    );
    fails_with(
        &store,
        &[
            "ingest",
            "epoch",
            "--asset",
            "lego",
            "--date",
            "2026-13-01",
            lego,
        ],
        "date",
    );

    let kb = dir.path().join("kb");
    std::fs::create_dir_all(&kb).unwrap();
    std::fs::write(
        kb.join("mbei.md"),
        "---\nid: mbei-1080-cs3\nstandard: AASHTO MBEI 2019\nclause: \"1080\"\napplies_to: [spalling]\n\
thresholds:\n  - {quantity: depth_mm, comparator: \">\", value: 25, unit: mm, condition_state: 3}\n---\n\
A spall deeper than 25 mm is condition state 3.\n",
    )
    .unwrap();
    std::fs::write(kb.join("cases.jsonl"), "{\"id\":\"case-1\",\"kind\":\"case\",\"standard\":\"expert\",\"clause\":\"-\",\"text\":\"Spall near a drain.\"}\n").unwrap();
    let out = ok_json(&store, &["ingest", "kb", kb.to_str().unwrap()]);
    assert_eq!(
        (out["documents"].clone(), out["new"].clone()),
        (2.into(), 2.into())
    );
    // The documents and their vectors also went to the store's LanceDB table.
    let lance = lance_dir(&store);
    let table = KnowledgeTable::open(&lance)
        .unwrap()
        .expect("a LanceDB table");
    assert_eq!(
        (out["lance_rows"].clone(), table.len().unwrap()),
        (2.into(), 2)
    );
    let version = table.version().unwrap();
    std::fs::write(kb.join("bad.jsonl"), "{\"id\":\"case-2\",\"kind\":\"rumour\",\"standard\":\"x\",\"clause\":\"-\",\"text\":\"t\"}\n").unwrap();
    fails_with(
        &store,
        &["ingest", "kb", kb.to_str().unwrap()],
        "bad.jsonl: line 1: kind",
    );
    let table = KnowledgeTable::open(&lance).unwrap().unwrap();
    assert_eq!(
        (table.len().unwrap(), table.version().unwrap()),
        (2, version)
    );
    assert_eq!(
        ok_json(&store, &["fsck"])["problems"],
        serde_json::json!([])
    );
}
