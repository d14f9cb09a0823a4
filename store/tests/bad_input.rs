//! Bad input and damaged stores: each is a clear error and changes nothing.

use std::fs;
use std::path::{Path, PathBuf};

use ed25519_dalek::SigningKey;
use prost::Message;
use twinvault_schema::record::{
    AssetKind, Defect, DefectSet, FieldConfig, Party, Record, RecordKind, TwinVersion,
};
use twinvault_schema::{Grid, ObjectId, SCHEMA_VERSION};
use twinvault_store::{NewVersion, RefKind, Store, StoreError, bricks};

const SLUG: &str = "culvert-7";

fn object_path(store: &Store, id: &ObjectId) -> PathBuf {
    PathBuf::from(store.objects().backend().location(Some(id)))
}

fn commit(store: &Store, parent: Option<ObjectId>, n: usize) -> ObjectId {
    let mut grid = Grid::zeros([16, 16, 16], 1, [0.0; 3], 0.5);
    grid.voxel_mut(n % 16, 3, 9)[0] = n as f32 + 1.0;
    let (field, _) = bricks::write_grid(store.objects(), &grid, 8, FieldConfig::default()).unwrap();
    let defects = DefectSet {
        epoch_date: format!("20{:02}-06-01", 30 + n),
        defects: vec![Defect {
            track_id: 1,
            ..Default::default()
        }],
    };
    store
        .commit(NewVersion {
            asset: SLUG,
            version: TwinVersion {
                parents: parent.iter().map(ObjectId::to_ref).collect(),
                field: Some(field.to_ref()),
                valid_time: 1_900_000_000 + n as i64,
                ..Default::default()
            },
            branch: Some("main"),
            defects: Some(defects),
            actor: "inspector",
        })
        .unwrap()
        .id
}

/// A store with one asset and two versions on `main`.
fn small_store() -> (tempfile::TempDir, Store, [ObjectId; 2]) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path().join("store")).unwrap();
    store
        .create_asset(SLUG, AssetKind::Culvert, "Culvert 7", "authority")
        .unwrap();
    let v1 = commit(&store, None, 1);
    let v2 = commit(&store, Some(v1), 2);
    (dir, store, [v1, v2])
}

fn fsck_clean(store: &Store) {
    let report = store.fsck().unwrap();
    assert!(report.is_clean(), "{:?}", report.problems);
}

fn assert_empty_dir(path: &Path) {
    assert_eq!(
        fs::read_dir(path).unwrap().count(),
        0,
        "{} was written to",
        path.display()
    );
}

#[test]
fn open_refuses_what_is_not_a_store() {
    let dir = tempfile::tempdir().unwrap();
    let err = Store::open(dir.path()).unwrap_err();
    assert!(
        matches!(err, StoreError::NotAStore { ref path, .. } if path == dir.path()),
        "{err}"
    );
    assert!(
        err.to_string().contains(&dir.path().display().to_string()),
        "{err}"
    );
    assert_empty_dir(dir.path());

    let missing = dir.path().join("nowhere");
    let err = Store::open(&missing).unwrap_err();
    assert!(matches!(err, StoreError::NotAStore { .. }), "{err}");
    assert!(
        err.to_string().contains(&missing.display().to_string()),
        "{err}"
    );
    assert!(!missing.exists());
}

#[test]
fn older_formats_are_upgraded_and_newer_ones_refused() {
    let (_dir, store, [_, v2]) = small_store();
    let root = store.root().to_path_buf();
    drop(store);
    let marker = root.join("twinvault.store");
    let set_format = |format: u32| {
        let mut m: serde_json::Value = serde_json::from_slice(&fs::read(&marker).unwrap()).unwrap();
        m["format"] = format.into();
        fs::write(&marker, m.to_string()).unwrap();
    };
    let format = || -> u64 {
        serde_json::from_slice::<serde_json::Value>(&fs::read(&marker).unwrap()).unwrap()["format"]
            .as_u64()
            .unwrap()
    };
    set_format(1);
    let store = Store::open(&root).unwrap();
    assert_eq!(format(), u64::from(twinvault_store::STORE_FORMAT));
    assert_eq!(store.resolve(SLUG, "main").unwrap(), v2);
    drop(store);

    set_format(twinvault_store::STORE_FORMAT + 1);
    let before = fs::read(&marker).unwrap();
    let err = Store::open(&root).unwrap_err();
    assert!(matches!(err, StoreError::FutureFormat { .. }), "{err}");
    assert_eq!(fs::read(&marker).unwrap(), before);
}

#[test]
fn init_refuses_an_existing_store() {
    let (_dir, store, [_, v2]) = small_store();
    let marker = fs::read(store.root().join("twinvault.store")).unwrap();
    let err = Store::init(store.root()).unwrap_err();
    assert!(
        matches!(err, StoreError::AlreadyExists { ref path } if path == store.root()),
        "{err}"
    );
    assert_eq!(
        fs::read(store.root().join("twinvault.store")).unwrap(),
        marker
    );
    assert_eq!(store.resolve(SLUG, "main").unwrap(), v2);
    fsck_clean(&store);
}

#[test]
fn truncated_object_is_corrupt() {
    let (_dir, store, [v1, v2]) = small_store();
    let field = ObjectId::from_ref(store.version(&v2).unwrap().field.as_ref())
        .unwrap()
        .unwrap();
    let path = object_path(&store, &field);
    let len = fs::metadata(&path).unwrap().len();
    fs::OpenOptions::new()
        .write(true)
        .open(&path)
        .unwrap()
        .set_len(len / 2)
        .unwrap();
    match bricks::read_grid(store.objects(), &field).unwrap_err() {
        StoreError::Corrupt {
            id, ref location, ..
        } => {
            assert_eq!(id, field);
            assert!(location.contains(&field.to_hex()), "{location}");
        }
        e => panic!("expected Corrupt, got {e}"),
    }
    let problems = store.fsck().unwrap().problems;
    assert!(
        problems.iter().any(|p| p.contains(&field.to_hex())),
        "{problems:?}"
    );
    assert!(store.diff(SLUG, &v1.to_hex(), &v2.to_hex()).is_err());
    // The version record itself (in the index) is untouched and still reads.
    assert_eq!(store.version(&v2).unwrap().parents.len(), 1);
}

#[test]
fn one_flipped_bit_in_any_object_is_found() {
    let (_dir, store, _) = small_store();
    fsck_clean(&store);
    let ids = store.objects().backend().list().unwrap();
    assert!(ids.len() >= 2 * 3 + 2, "{} objects", ids.len());
    for id in ids {
        let path = object_path(&store, &id);
        let original = fs::read(&path).unwrap();
        let mut flipped = original.clone();
        flipped[original.len() / 2] ^= 1;
        fs::write(&path, &flipped).unwrap();
        assert!(
            store.objects().get(&id).is_err(),
            "{id}: flipped bit read back"
        );
        let problems = store.fsck().unwrap().problems;
        assert!(
            problems.iter().any(|p| p.contains(&id.to_hex())),
            "{id}: {problems:?}"
        );
        fs::write(&path, &original).unwrap();
        assert!(store.objects().get(&id).is_ok(), "{id}");
    }
    fsck_clean(&store);
}

#[test]
fn record_of_a_future_schema_is_refused() {
    let (_dir, store, _) = small_store();
    let bytes = Record {
        schema_version: SCHEMA_VERSION + 1,
        kind: RecordKind::TwinVersion as i32,
        body: TwinVersion::default().encode_to_vec(),
    }
    .encode_to_vec();
    let id = store.objects().put(&bytes).unwrap();
    assert_eq!(
        store.objects().get(&id).unwrap(),
        bytes,
        "the bytes themselves are intact"
    );
    let err = store.objects().get_record::<TwinVersion>(&id).unwrap_err();
    assert!(
        matches!(err, StoreError::Record { id: ref e, .. } if *e == id),
        "{err}"
    );
    assert!(err.to_string().contains("newer"), "{err}");
    assert!(err.to_string().contains(&id.to_hex()), "{err}");
}

#[test]
fn refs_to_nothing_are_refused() {
    let (_dir, store, [_, v2]) = small_store();
    let refs = store.refs(SLUG).unwrap();
    let audit = store.verify_audit_chain().unwrap();
    for kind in [RefKind::Tag, RefKind::Name] {
        let err = store
            .set_ref(SLUG, kind, "t", "deadbeefdeadbeef", "authority")
            .unwrap_err();
        assert!(matches!(err, StoreError::UnknownRev { .. }), "{err}");
    }
    let err = store.resolve(SLUG, "no-such-name").unwrap_err();
    assert!(
        matches!(err, StoreError::UnknownRev { ref name, .. } if name == "no-such-name"),
        "{err}"
    );
    assert!(matches!(
        store.resolve("no-such-asset", "main"),
        Err(StoreError::UnknownAsset(_))
    ));
    let err = store
        .set_ref(SLUG, RefKind::Branch, "side", "main", "authority")
        .unwrap_err();
    assert!(matches!(err, StoreError::InvalidInput { .. }), "{err}");
    let err = store
        .set_ref(SLUG, RefKind::Tag, "a/b", "main", "authority")
        .unwrap_err();
    assert!(matches!(err, StoreError::InvalidInput { .. }), "{err}");
    let err = store
        .delete_ref(SLUG, RefKind::Tag, "t", "authority")
        .unwrap_err();
    assert!(matches!(err, StoreError::InvalidInput { .. }), "{err}");
    let err = store
        .delete_ref(SLUG, RefKind::Name, "t", "authority")
        .unwrap_err();
    assert!(matches!(err, StoreError::UnknownRev { .. }), "{err}");
    assert_eq!(store.refs(SLUG).unwrap(), refs);
    assert_eq!(store.verify_audit_chain().unwrap(), audit);
    assert_eq!(store.resolve(SLUG, "main").unwrap(), v2);
}

#[test]
fn tags_never_move() {
    let (_dir, store, [v1, v2]) = small_store();
    store
        .set_ref(SLUG, RefKind::Tag, "handover", &v1.to_hex(), "authority")
        .unwrap();
    let audit = store.verify_audit_chain().unwrap();
    for rev in [v2.to_hex(), v1.to_hex()] {
        match store
            .set_ref(SLUG, RefKind::Tag, "handover", &rev, "authority")
            .unwrap_err()
        {
            StoreError::TagExists { name, target, .. } => {
                assert_eq!((name.as_str(), target), ("handover", v1))
            }
            e => panic!("expected TagExists, got {e}"),
        }
    }
    assert_eq!(store.resolve(SLUG, "tags/handover").unwrap(), v1);
    assert_eq!(store.verify_audit_chain().unwrap(), audit);
    // A named version, unlike a tag, moves.
    store
        .set_ref(SLUG, RefKind::Name, "accepted", &v1.to_hex(), "authority")
        .unwrap();
    store
        .set_ref(SLUG, RefKind::Name, "accepted", &v2.to_hex(), "authority")
        .unwrap();
    assert_eq!(store.resolve(SLUG, "names/accepted").unwrap(), v2);
}

#[test]
fn audit_chain_grows_one_entry_per_change() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path()).unwrap();
    assert_eq!(store.verify_audit_chain().unwrap(), 0);
    store
        .create_asset(SLUG, AssetKind::Culvert, "Culvert 7", "authority")
        .unwrap();
    assert_eq!(store.verify_audit_chain().unwrap(), 1);
    assert!(matches!(
        store.create_asset(SLUG, AssetKind::Culvert, "again", "authority"),
        Err(StoreError::AssetExists(_))
    ));
    assert_eq!(store.verify_audit_chain().unwrap(), 1);
    let v1 = commit(&store, None, 1);
    assert_eq!(store.verify_audit_chain().unwrap(), 2);
    let v2 = commit(&store, Some(v1), 2);
    assert_eq!(store.verify_audit_chain().unwrap(), 3);
    assert_eq!(
        commit(&store, Some(v1), 2),
        v2,
        "an identical commit is not recorded again"
    );
    assert_eq!(store.verify_audit_chain().unwrap(), 3);
    store
        .set_ref(SLUG, RefKind::Tag, "t1", "main", "authority")
        .unwrap();
    assert_eq!(store.verify_audit_chain().unwrap(), 4);
    let entries = store.audit_entries(0, 100).unwrap();
    let actions: Vec<&str> = entries.iter().map(|(e, _)| e.action.as_str()).collect();
    assert_eq!(
        actions,
        [
            "asset.create",
            "version.commit",
            "version.commit",
            "ref.set"
        ]
    );
    assert!(
        entries
            .windows(2)
            .all(|w| w[1].0.prev_hash == w[0].1.as_bytes().to_vec())
    );
    drop(store);
    // The chain survives reopening.
    assert_eq!(
        Store::open(dir.path())
            .unwrap()
            .verify_audit_chain()
            .unwrap(),
        4
    );
}

#[test]
fn signatures_verify_and_foreign_keys_are_refused() {
    let (_dir, store, [v1, v2]) = small_store();
    let key = SigningKey::from_bytes(&[7u8; 32]);
    let other = SigningKey::from_bytes(&[8u8; 32]);
    let party = |public_key: Vec<u8>| Party {
        name: "auditor".into(),
        role: "auditor".into(),
        public_key,
    };
    let err = store
        .register_party(&party(vec![1; 31]), "authority")
        .unwrap_err();
    assert!(matches!(err, StoreError::InvalidInput { .. }), "{err}");
    let err = store.sign_version(&v2, "auditor", &key).unwrap_err();
    assert!(
        matches!(err, StoreError::BadSignature { .. }),
        "unregistered: {err}"
    );
    store
        .register_party(&party(key.verifying_key().to_bytes().to_vec()), "authority")
        .unwrap();

    // A registered party keeps its key: a second key would unverify its signatures.
    let err = store
        .register_party(
            &party(other.verifying_key().to_bytes().to_vec()),
            "authority",
        )
        .unwrap_err();
    assert!(err.to_string().contains("another key"), "{err}");
    store
        .register_party(&party(key.verifying_key().to_bytes().to_vec()), "authority")
        .unwrap();

    assert!(store.verify_signature(&v2).unwrap().is_none());
    let sig = store.sign_version(&v2, "auditor", &key).unwrap();
    let verified = store.verify_signature(&v2).unwrap().unwrap();
    assert_eq!(verified, sig);
    assert_eq!(verified.party, "auditor");

    let audit = store.verify_audit_chain().unwrap();
    match store.sign_version(&v1, "auditor", &other).unwrap_err() {
        StoreError::BadSignature { version, party, .. } => {
            assert_eq!((version, party.as_str()), (v1, "auditor"))
        }
        e => panic!("expected BadSignature, got {e}"),
    }
    assert!(store.verify_signature(&v1).unwrap().is_none());
    assert_eq!(store.verify_audit_chain().unwrap(), audit);
    let ghost = ObjectId::of(b"no such version");
    assert!(matches!(
        store.sign_version(&ghost, "auditor", &key),
        Err(StoreError::MissingObject(_))
    ));

    let report = store.fsck().unwrap();
    assert!(report.is_clean(), "{:?}", report.problems);
    assert_eq!(report.signatures_verified, 1);
    assert_eq!(store.version(&v2).unwrap().valid_time, 1_900_000_002);
}
