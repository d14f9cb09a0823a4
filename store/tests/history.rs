//! History over a chain of versions on `main`: log, as-of, diff, defect tracks,
//! revisions and refs, commit refusals, and the Parquet export.

use std::fs::File;

use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use twinvault_schema::record::{
    AssetKind, Defect, DefectClass, DefectSet, FieldConfig, Measurement, Metric, TwinVersion,
};
use twinvault_schema::{Grid, Mesh, ObjectId};
use twinvault_store::{NewVersion, RefEntry, RefKind, Store, StoreError, bricks, tiles};

const SLUG: &str = "river-bridge";
const T1: i64 = 1_800_000_000;
const STEP: i64 = 10_000;

/// A store holding four versions on `main`, oldest first.
struct Fixture {
    _dir: tempfile::TempDir,
    store: Store,
    v: Vec<ObjectId>,
    /// The `NewVersion` record of the newest version, to commit it again.
    last: TwinVersion,
    last_defects: DefectSet,
}

fn base_grid() -> Grid {
    let mut g = Grid::zeros([32, 32, 32], 2, [0.0, 0.0, 0.0], 0.1);
    for (i, v) in g.data.iter_mut().enumerate() {
        *v = (i % 97) as f32 * 0.25;
    }
    g
}

/// A flat plate of `n` x `n` unit quads on z = 0.
fn plate(n: usize) -> Mesh {
    let mut mesh = Mesh::default();
    for y in 0..=n {
        for x in 0..=n {
            mesh.positions.push([x as f32, y as f32, 0.0]);
        }
    }
    let v = |x: usize, y: usize| (y * (n + 1) + x) as u32;
    for y in 0..n {
        for x in 0..n {
            mesh.triangles.push([v(x, y), v(x + 1, y), v(x + 1, y + 1)]);
            mesh.triangles.push([v(x, y), v(x + 1, y + 1), v(x, y + 1)]);
        }
    }
    mesh
}

fn defect(track: u64, length_mm: f64, condition: u32, image: &str) -> Defect {
    Defect {
        track_id: track,
        class: DefectClass::Crack as i32,
        component_id: "deck".into(),
        measurement: Some(Measurement {
            length_mm,
            max_width_mm: 0.3,
            condition_state: condition,
            ..Default::default()
        }),
        mask: None,
        source_image: image.into(),
    }
}

fn set(date: &str, defects: Vec<Defect>) -> DefectSet {
    let defects = defects
        .into_iter()
        .map(|mut d| {
            // Diff ignores where and when a defect was photographed.
            if let Some(m) = d.measurement.as_mut() {
                m.epoch_date = date.into();
            }
            d
        })
        .collect();
    DefectSet {
        epoch_date: date.into(),
        defects,
    }
}

fn version(parent: Option<ObjectId>, n: i64, field: ObjectId, mesh: ObjectId) -> TwinVersion {
    TwinVersion {
        parents: parent.iter().map(ObjectId::to_ref).collect(),
        field: Some(field.to_ref()),
        mesh: Some(mesh.to_ref()),
        valid_time: T1 + n * STEP,
        author: "pipeline".into(),
        message: format!("version {}", n + 1),
        metrics: vec![Metric {
            name: "psnr".into(),
            value: 30.0 + n as f64,
            unit: "dB".into(),
        }],
        ..Default::default()
    }
}

fn commit(store: &Store, version: TwinVersion, defects: DefectSet) -> ObjectId {
    let c = store
        .commit(NewVersion {
            asset: SLUG,
            version,
            branch: Some("main"),
            defects: Some(defects),
            actor: "pipeline",
        })
        .unwrap();
    assert!(c.created);
    c.id
}

fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path()).unwrap();
    store.create_asset(SLUG, AssetKind::Bridge, "River bridge", "authority").unwrap();
    let objects = store.objects();
    let cfg = FieldConfig::default;
    let mask = objects.put(b"a mask png").unwrap();

    let mut grid = base_grid();
    let (f1, _) = bricks::write_grid(objects, &grid, 8, cfg()).unwrap();
    let mut mesh = plate(8);
    let (m1, _) = tiles::write_mesh(objects, &mesh, 2.0).unwrap();
    let d1 = set("2027-04-01", vec![defect(1, 120.0, 2, "a.jpg"), defect(2, 40.0, 1, "a.jpg")]);
    let v1 = commit(&store, version(None, 0, f1, m1), d1);

    // Bricks 0 and 1; mesh tile (0, 0, 0); track 1 grows, track 3 appears, track 2
    // is photographed again (other image, mask and date) but measures the same.
    grid.voxel_mut(0, 0, 0)[0] += 1.0;
    grid.voxel_mut(9, 0, 0)[1] -= 1.0;
    let (f2, _) = bricks::write_grid(objects, &grid, 8, cfg()).unwrap();
    mesh.positions[10][2] = 0.1;
    let (m2, _) = tiles::write_mesh(objects, &mesh, 2.0).unwrap();
    let mut again = defect(2, 40.0, 1, "b.jpg");
    again.mask = Some(mask.to_ref());
    let d2 = set("2028-04-01", vec![defect(1, 150.0, 2, "b.jpg"), again, defect(3, 5.0, 1, "b.jpg")]);
    let v2 = commit(&store, version(Some(v1), 1, f2, m2), d2);

    // Bricks 57 (8, 16, 24) and 63 (31, 31, 31); same mesh; track 1 is repaired.
    grid.voxel_mut(8, 16, 24)[0] = -3.0;
    grid.voxel_mut(31, 31, 31)[1] = 7.0;
    let (f3, _) = bricks::write_grid(objects, &grid, 8, cfg()).unwrap();
    let d3 = set("2029-04-01", vec![defect(2, 40.0, 1, "c.jpg"), defect(3, 5.0, 1, "c.jpg")]);
    let v3 = commit(&store, version(Some(v2), 2, f3, m2), d3);

    // Same field and mesh; track 2 worsens.
    let d4 = set("2030-04-01", vec![defect(2, 40.0, 3, "d.jpg"), defect(3, 5.0, 1, "d.jpg")]);
    let last = version(Some(v3), 3, f3, m2);
    let v4 = commit(&store, last.clone(), d4.clone());
    Fixture {
        _dir: dir,
        store,
        v: vec![v1, v2, v3, v4],
        last,
        last_defects: d4,
    }
}

#[test]
fn log_lists_ancestry_newest_first() {
    let f = fixture();
    let log = f.store.log(SLUG, "main", 100).unwrap();
    let ids: Vec<ObjectId> = log.iter().map(|(id, _)| *id).collect();
    let newest_first: Vec<ObjectId> = f.v.iter().rev().copied().collect();
    assert_eq!(ids, newest_first);
    assert!(log.windows(2).all(|w| w[0].1.valid_time > w[1].1.valid_time));
    assert_eq!(log[0].1.message, "version 4");
    assert_eq!(f.store.log(SLUG, "main", 2).unwrap().len(), 2);
    let from_second = f.store.log(SLUG, &f.v[1].to_hex(), 100).unwrap();
    assert_eq!(from_second.iter().map(|(id, _)| *id).collect::<Vec<_>>(), vec![f.v[1], f.v[0]]);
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
    assert_eq!((d.defects_added, d.defects_removed, d.defects_changed), (vec![3], vec![], vec![1]));

    let d = f.store.diff(SLUG, &hex(1), &hex(2)).unwrap();
    assert_eq!(d.changed_bricks, Some(vec![57, 63]));
    assert!(!d.mesh_changed);
    assert!(d.changed_tiles.is_empty());
    assert_eq!((d.defects_added, d.defects_removed, d.defects_changed), (vec![], vec![1], vec![]));

    let d = f.store.diff(SLUG, &hex(2), "main").unwrap();
    assert_eq!(d.changed_bricks, Some(vec![]));
    assert!(!d.field_changed && !d.mesh_changed);
    assert_eq!((d.defects_added, d.defects_removed, d.defects_changed), (vec![], vec![], vec![2]));

    let d = f.store.diff(SLUG, "main", &hex(0)).unwrap();
    assert_eq!((d.from, d.to), (hex(3), hex(0)));
    assert_eq!(d.changed_bricks, Some(vec![0, 1, 57, 63]));
    assert_eq!(d.changed_tiles, vec![[0, 0, 0]]);
    assert_eq!((d.defects_added, d.defects_removed, d.defects_changed), (vec![1], vec![3], vec![2]));

    let d = f.store.diff(SLUG, "main", "main").unwrap();
    assert_eq!(d.changed_bricks, Some(vec![]));
    assert!(d.defects_added.is_empty() && d.defects_removed.is_empty() && d.defects_changed.is_empty());
}

#[test]
fn track_history_is_in_epoch_order() {
    let f = fixture();
    let (track, ms) = f.store.track_history(SLUG, 1).unwrap();
    assert_eq!((track.first_seen.as_str(), track.last_seen.as_str()), ("2027-04-01", "2028-04-01"));
    let got: Vec<(&str, f64)> = ms.iter().map(|m| (m.epoch_date.as_str(), m.length_mm)).collect();
    assert_eq!(got, vec![("2027-04-01", 120.0), ("2028-04-01", 150.0)]);
    assert!(ms.iter().all(|m| m.track_id == 1));

    let (track, ms) = f.store.track_history(SLUG, 2).unwrap();
    assert_eq!((track.first_seen.as_str(), track.last_seen.as_str()), ("2027-04-01", "2030-04-01"));
    let states: Vec<(&str, u32)> = ms.iter().map(|m| (m.epoch_date.as_str(), m.condition_state)).collect();
    assert_eq!(
        states,
        vec![("2027-04-01", 1), ("2028-04-01", 1), ("2029-04-01", 1), ("2030-04-01", 3)]
    );
    assert_eq!(f.store.track_history(SLUG, 3).unwrap().1.len(), 3);
    assert_eq!(f.store.tracks(SLUG).unwrap().iter().map(|t| t.id).collect::<Vec<_>>(), vec![1, 2, 3]);
    let err = f.store.track_history(SLUG, 99).unwrap_err();
    assert!(matches!(err, StoreError::UnknownRev { what: "defect track", .. }), "{err}");
}

#[test]
fn revisions_resolve_and_refs_list() {
    let f = fixture();
    let s = &f.store;
    s.set_ref(SLUG, RefKind::Tag, "as-built", &f.v[0].to_hex(), "authority").unwrap();
    s.set_ref(SLUG, RefKind::Name, "accepted", &f.v[1].to_hex()[..8], "authority").unwrap();
    assert_eq!(s.resolve(SLUG, "main").unwrap(), f.v[3]);
    assert_eq!(s.resolve(SLUG, "heads/main").unwrap(), f.v[3]);
    assert_eq!(s.resolve(SLUG, "as-built").unwrap(), f.v[0]);
    assert_eq!(s.resolve(SLUG, "tags/as-built").unwrap(), f.v[0]);
    assert_eq!(s.resolve(SLUG, "accepted").unwrap(), f.v[1]);
    assert_eq!(s.resolve(SLUG, "names/accepted").unwrap(), f.v[1]);
    assert_eq!(s.resolve(SLUG, &f.v[2].to_hex()).unwrap(), f.v[2]);
    assert_eq!(s.resolve(SLUG, &f.v[2].to_hex().to_uppercase()).unwrap(), f.v[2]);
    assert_eq!(s.resolve(SLUG, &f.v[3].to_hex()[..8]).unwrap(), f.v[3]);
    for bad in ["tags/accepted", "names/as-built", "heads/as-built", "nope", "abc"] {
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
        StoreError::StaleRef { name, expected, actual, .. } => {
            assert_eq!((name.as_str(), expected, actual), ("main", f.v[1].to_hex(), f.v[3].to_hex()));
        }
        e => panic!("expected StaleRef, got {e}"),
    }
    unchanged("stale parent");
    let rootless = TwinVersion { valid_time: T1 + 9 * STEP, ..Default::default() };
    assert!(matches!(try_commit(rootless), Err(StoreError::StaleRef { .. })));
    unchanged("no parent");

    let ghost = ObjectId::of(b"no such version");
    let orphan = TwinVersion {
        parents: vec![ghost.to_ref()],
        valid_time: T1 + 9 * STEP,
        ..Default::default()
    };
    match try_commit(orphan).unwrap_err() {
        StoreError::UnknownRev { what, name, .. } => assert_eq!((what, name), ("parent version", ghost.to_hex())),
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
        StoreError::DanglingReference { what, target, .. } => assert_eq!((what, target), ("field tree", missing)),
        e => panic!("expected DanglingReference, got {e}"),
    }
    unchanged("dangling field");
    assert!(s.fsck().unwrap().is_clean());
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
        assert_eq!(builder.metadata().file_metadata().num_rows() as usize, want, "{name}");
        let schema = twinvault_schema::arrow::table_schema(name).unwrap();
        assert_eq!(builder.schema().fields(), schema.fields(), "{name}");
        let read: usize = builder.build().unwrap().map(|b| b.unwrap().num_rows()).sum();
        assert_eq!(read, want, "{name}");
    }
}
