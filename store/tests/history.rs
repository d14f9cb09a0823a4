//! History over a chain of versions on `main`: log, as-of, diff, defect tracks,
//! revisions and refs, commit refusals, and the Parquet export.

#[path = "history/fixture.rs"]
mod fixture;

use std::fs::File;

use fixture::{SLUG, STEP, T1, fixture};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use twinvault_schema::ObjectId;
use twinvault_schema::record::TwinVersion;
use twinvault_store::{NewVersion, RefEntry, RefKind, StoreError};

#[test]
fn log_lists_ancestry_newest_first() {
    let f = fixture();
    let log = f.store.log(SLUG, "main", 100).unwrap();
    let ids: Vec<ObjectId> = log.iter().map(|(id, _)| *id).collect();
    let newest_first: Vec<ObjectId> = f.v.iter().rev().copied().collect();
    assert_eq!(ids, newest_first);
    assert!(
        log.windows(2)
            .all(|w| w[0].1.valid_time > w[1].1.valid_time)
    );
    assert_eq!(log[0].1.message, "version 4");
    assert_eq!(f.store.log(SLUG, "main", 2).unwrap().len(), 2);
    let from_second = f.store.log(SLUG, &f.v[1].to_hex(), 100).unwrap();
    assert_eq!(
        from_second.iter().map(|(id, _)| *id).collect::<Vec<_>>(),
        vec![f.v[1], f.v[0]]
    );
}

#[test]
fn as_of_picks_the_version_valid_at_a_time() {
    let f = fixture();
    let at = |t: i64| f.store.as_of(SLUG, t).unwrap().map(|(id, _)| id);
    assert_eq!(at(T1 - 1), None);
    assert_eq!(at(T1), Some(f.v[0]));
    assert_eq!(at(T1 + STEP / 2), Some(f.v[0]));
    assert_eq!(at(T1 + STEP), Some(f.v[1]));
    assert_eq!(at(T1 + 2 * STEP + 1), Some(f.v[2]));
    assert_eq!(at(T1 + 3 * STEP + 1), Some(f.v[3]));
    assert_eq!(at(T1 + 1_000 * STEP), Some(f.v[3]));
    let (_, v) = f.store.as_of(SLUG, T1 + STEP + 5).unwrap().unwrap();
    assert_eq!(v.message, "version 2");
}

#[test]
fn diff_names_changed_bricks_tiles_and_defects() {
    let f = fixture();
    let hex = |i: usize| f.v[i].to_hex();
    let d = f.store.diff(SLUG, &hex(0), &hex(1)).unwrap();
    assert_eq!(d.changed_bricks, Some(vec![0, 1]));
    assert_eq!(d.total_bricks, 64);
    assert!(d.field_changed && d.mesh_changed);
    assert_eq!(d.changed_tiles, vec![[0, 0, 0]]);
    assert_eq!(
        (d.defects_added, d.defects_removed, d.defects_changed),
        (vec![3], vec![], vec![1])
    );

    let d = f.store.diff(SLUG, &hex(1), &hex(2)).unwrap();
    assert_eq!(d.changed_bricks, Some(vec![57, 63]));
    assert!(!d.mesh_changed);
    assert!(d.changed_tiles.is_empty());
    assert_eq!(
        (d.defects_added, d.defects_removed, d.defects_changed),
        (vec![], vec![1], vec![])
    );

    let d = f.store.diff(SLUG, &hex(2), "main").unwrap();
    assert_eq!(d.changed_bricks, Some(vec![]));
    assert!(!d.field_changed && !d.mesh_changed);
    assert_eq!(
        (d.defects_added, d.defects_removed, d.defects_changed),
        (vec![], vec![], vec![2])
    );

    let d = f.store.diff(SLUG, "main", &hex(0)).unwrap();
    assert_eq!((d.from, d.to), (hex(3), hex(0)));
    assert_eq!(d.changed_bricks, Some(vec![0, 1, 57, 63]));
    assert_eq!(d.changed_tiles, vec![[0, 0, 0]]);
    assert_eq!(
        (d.defects_added, d.defects_removed, d.defects_changed),
        (vec![1], vec![3], vec![2])
    );

    let d = f.store.diff(SLUG, "main", "main").unwrap();
    assert_eq!(d.changed_bricks, Some(vec![]));
    assert!(
        d.defects_added.is_empty() && d.defects_removed.is_empty() && d.defects_changed.is_empty()
    );
}

#[test]
fn track_history_is_in_epoch_order() {
    let f = fixture();
    let (track, ms) = f.store.track_history(SLUG, 1).unwrap();
    assert_eq!(
        (track.first_seen.as_str(), track.last_seen.as_str()),
        ("2027-04-01", "2028-04-01")
    );
    let got: Vec<(&str, f64)> = ms
        .iter()
        .map(|m| (m.epoch_date.as_str(), m.length_mm))
        .collect();
    assert_eq!(got, vec![("2027-04-01", 120.0), ("2028-04-01", 150.0)]);
    assert!(ms.iter().all(|m| m.track_id == 1));

    let (track, ms) = f.store.track_history(SLUG, 2).unwrap();
    assert_eq!(
        (track.first_seen.as_str(), track.last_seen.as_str()),
        ("2027-04-01", "2030-04-01")
    );
    let states: Vec<(&str, u32)> = ms
        .iter()
        .map(|m| (m.epoch_date.as_str(), m.condition_state))
        .collect();
    assert_eq!(
        states,
        vec![
            ("2027-04-01", 1),
            ("2028-04-01", 1),
            ("2029-04-01", 1),
            ("2030-04-01", 3)
        ]
    );
    assert_eq!(f.store.track_history(SLUG, 3).unwrap().1.len(), 3);
    assert_eq!(
        f.store
            .tracks(SLUG)
            .unwrap()
            .iter()
            .map(|t| t.id)
            .collect::<Vec<_>>(),
        vec![1, 2, 3]
    );
    let err = f.store.track_history(SLUG, 99).unwrap_err();
    assert!(
        matches!(
            err,
            StoreError::UnknownRev {
                what: "defect track",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn revisions_resolve_and_refs_list() {
    let f = fixture();
    let s = &f.store;
    s.set_ref(
        SLUG,
        RefKind::Tag,
        "as-built",
        &f.v[0].to_hex(),
        "authority",
    )
    .unwrap();
    s.set_ref(
        SLUG,
        RefKind::Name,
        "accepted",
        &f.v[1].to_hex()[..8],
        "authority",
    )
    .unwrap();
    assert_eq!(s.resolve(SLUG, "main").unwrap(), f.v[3]);
    assert_eq!(s.resolve(SLUG, "heads/main").unwrap(), f.v[3]);
    assert_eq!(s.resolve(SLUG, "as-built").unwrap(), f.v[0]);
    assert_eq!(s.resolve(SLUG, "tags/as-built").unwrap(), f.v[0]);
    assert_eq!(s.resolve(SLUG, "accepted").unwrap(), f.v[1]);
    assert_eq!(s.resolve(SLUG, "names/accepted").unwrap(), f.v[1]);
    assert_eq!(s.resolve(SLUG, &f.v[2].to_hex()).unwrap(), f.v[2]);
    assert_eq!(
        s.resolve(SLUG, &f.v[2].to_hex().to_uppercase()).unwrap(),
        f.v[2]
    );
    assert_eq!(s.resolve(SLUG, &f.v[3].to_hex()[..8]).unwrap(), f.v[3]);
    for bad in [
        "tags/accepted",
        "names/as-built",
        "heads/as-built",
        "nope",
        "abc",
    ] {
        let err = s.resolve(SLUG, bad).unwrap_err();
        assert!(matches!(err, StoreError::UnknownRev { .. }), "{bad}: {err}");
    }
    let entry = |kind, name: &str, i: usize| RefEntry {
        kind,
        name: name.into(),
        target: f.v[i].to_hex(),
    };
    assert_eq!(
        s.refs(SLUG).unwrap(),
        vec![
            entry(RefKind::Branch, "main", 3),
            entry(RefKind::Name, "accepted", 1),
            entry(RefKind::Tag, "as-built", 0),
        ]
    );
}

#[test]
fn refused_commits_change_nothing() {
    let f = fixture();
    let s = &f.store;
    let audit = s.verify_audit_chain().unwrap();
    let mut ids = s.version_ids(SLUG).unwrap();
    ids.sort();
    let unchanged = |what: &str| {
        let mut now = s.version_ids(SLUG).unwrap();
        now.sort();
        assert_eq!(now, ids, "{what}: versions");
        assert_eq!(s.verify_audit_chain().unwrap(), audit, "{what}: audit");
        assert_eq!(s.resolve(SLUG, "main").unwrap(), f.v[3], "{what}: main");
    };
    let try_commit = |version: TwinVersion| {
        s.commit(NewVersion {
            asset: SLUG,
            version,
            branch: Some("main"),
            defects: None,
            actor: "pipeline",
        })
    };

    let again = s
        .commit(NewVersion {
            asset: SLUG,
            version: f.last.clone(),
            branch: Some("main"),
            defects: Some(f.last_defects.clone()),
            actor: "pipeline",
        })
        .unwrap();
    assert_eq!((again.id, again.created), (f.v[3], false));
    unchanged("identical version");

    let field = |i: usize| s.version(&f.v[i]).unwrap().field.unwrap();
    let stale = TwinVersion {
        parents: vec![f.v[1].to_ref()],
        field: Some(field(1)),
        valid_time: T1 + 9 * STEP,
        ..Default::default()
    };
    match try_commit(stale).unwrap_err() {
        StoreError::StaleRef {
            name,
            expected,
            actual,
            ..
        } => {
            assert_eq!(
                (name.as_str(), expected, actual),
                ("main", f.v[1].to_hex(), f.v[3].to_hex())
            );
        }
        e => panic!("expected StaleRef, got {e}"),
    }
    unchanged("stale parent");
    let rootless = TwinVersion {
        valid_time: T1 + 9 * STEP,
        ..Default::default()
    };
    assert!(matches!(
        try_commit(rootless),
        Err(StoreError::StaleRef { .. })
    ));
    unchanged("no parent");

    let ghost = ObjectId::of(b"no such version");
    let orphan = TwinVersion {
        parents: vec![ghost.to_ref()],
        valid_time: T1 + 9 * STEP,
        ..Default::default()
    };
    match try_commit(orphan).unwrap_err() {
        StoreError::UnknownRev { what, name, .. } => {
            assert_eq!((what, name), ("parent version", ghost.to_hex()))
        }
        e => panic!("expected UnknownRev, got {e}"),
    }
    unchanged("unknown parent");

    let missing = ObjectId::of(b"no such field tree");
    let dangling = TwinVersion {
        parents: vec![f.v[3].to_ref()],
        field: Some(missing.to_ref()),
        valid_time: T1 + 9 * STEP,
        ..Default::default()
    };
    match try_commit(dangling).unwrap_err() {
        StoreError::DanglingReference { what, target, .. } => {
            assert_eq!((what, target), ("field tree", missing))
        }
        e => panic!("expected DanglingReference, got {e}"),
    }
    unchanged("dangling field");
    assert!(s.fsck().unwrap().is_clean());
}

#[test]
fn a_new_branch_forks_from_any_version() {
    let f = fixture();
    let s = &f.store;
    let field = s.version(&f.v[1]).unwrap().field;
    let draft = |parent: ObjectId, n: i64| {
        s.commit(NewVersion {
            asset: SLUG,
            version: TwinVersion {
                parents: vec![parent.to_ref()],
                field: field.clone(),
                valid_time: T1 + n * STEP,
                ..Default::default()
            },
            branch: Some("draft"),
            defects: None,
            actor: "engineer",
        })
    };
    let d1 = draft(f.v[1], 20).unwrap().id;
    assert_eq!(s.resolve(SLUG, "heads/draft").unwrap(), d1);
    let ids: Vec<ObjectId> = s
        .log(SLUG, "draft", 10)
        .unwrap()
        .iter()
        .map(|(id, _)| *id)
        .collect();
    assert_eq!(ids, vec![d1, f.v[1], f.v[0]]);
    // Once it exists, the branch moves only from its own head.
    let err = draft(f.v[1], 21).unwrap_err();
    assert!(
        matches!(err, StoreError::StaleRef { ref name, .. } if name == "draft"),
        "{err}"
    );
    let d2 = draft(d1, 21).unwrap().id;
    assert_eq!(s.resolve(SLUG, "draft").unwrap(), d2);
    // Only `main` is on the timeline, and it did not move.
    assert_eq!(s.as_of(SLUG, T1 + 100 * STEP).unwrap().unwrap().0, f.v[3]);
    assert_eq!(s.resolve(SLUG, "main").unwrap(), f.v[3]);
}

#[test]
fn parquet_export_has_every_table_and_row() {
    let f = fixture();
    let out = tempfile::tempdir().unwrap();
    let tables = f.store.export_parquet(out.path()).unwrap();
    let names: Vec<&str> = tables.iter().map(|t| t.table.as_str()).collect();
    assert_eq!(names, twinvault_schema::arrow::TABLES);
    let mut files: Vec<String> = std::fs::read_dir(out.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut expected: Vec<String> = names.iter().map(|n| format!("{n}.parquet")).collect();
    expected.sort();
    assert_eq!(files, expected, "six files and no leftovers");

    let rows = |name: &str| tables.iter().find(|t| t.table == name).unwrap().rows;
    let defects_committed = 2 + 3 + 2 + 2;
    assert_eq!(rows("versions"), f.v.len());
    assert_eq!(rows("measurements"), defects_committed);
    assert_eq!(rows("defects"), defects_committed);
    assert_eq!((rows("epochs"), rows("jobs")), (0, 0));
    assert_eq!(rows("audit") as u64, f.store.verify_audit_chain().unwrap());

    for (name, want) in [("versions", f.v.len()), ("measurements", defects_committed)] {
        let file = File::open(out.path().join(format!("{name}.parquet"))).unwrap();
        let builder = ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
        assert_eq!(
            builder.metadata().file_metadata().num_rows() as usize,
            want,
            "{name}"
        );
        let schema = twinvault_schema::arrow::table_schema(name).unwrap();
        assert_eq!(builder.schema().fields(), schema.fields(), "{name}");
        let read: usize = builder
            .build()
            .unwrap()
            .map(|b| b.unwrap().num_rows())
            .sum();
        assert_eq!(read, want, "{name}");
    }
}
