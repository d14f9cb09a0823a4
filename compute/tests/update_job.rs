//! The update job on a tiny synthetic bridge: epoch 0 reconstructed, epoch 12
//! (a spall deepened, cracks grown) followed by a local update that shares
//! the parent's untouched bricks, stores its masks, and is replayable.

use std::sync::atomic::AtomicBool;

use twinvault_compute::ComputeError;
use twinvault_compute::jobs::*;
use twinvault_compute::reconstruct::ReconstructOptions;
use twinvault_ingest::epoch::ingest_epoch;
use twinvault_ingest::synth::{Scene, SynthConfig, epoch_dir_name, write_scene};
use twinvault_schema::ObjectId;
use twinvault_schema::record::{AssetKind, FieldTree};
use twinvault_store::bricks::changed_bricks;
use twinvault_store::{RefKind, Store};

const BOUNDS: [[f64; 3]; 2] = [[-11.5, -8.0, -1.0], [11.5, 8.0, 7.0]];
const DATES: [(u32, &str); 2] = [(0, "2027-01-15"), (12, "2028-01-15")];

fn reconstructed_store() -> (tempfile::TempDir, Store) {
    let dir = tempfile::tempdir().unwrap();
    let config = SynthConfig {
        scene: Scene::Bridge,
        seed: 1,
        views: 3,
        closeups: 1,
        epochs: DATES.iter().map(|d| d.0).collect(),
        width: 96,
        height: 72,
        point_spacing: 0.3,
    };
    let synth = dir.path().join("synth");
    write_scene(&config, &synth, &mut |_| {}).unwrap();
    let store = Store::init(dir.path().join("store")).unwrap();
    store
        .create_asset("br", AssetKind::Bridge, "Bridge", "test")
        .unwrap();
    for (month, date) in DATES {
        let path = synth.join(epoch_dir_name(month));
        ingest_epoch(&store, "br", date, &path, "test", &mut |_, _| {}).unwrap();
    }
    let mut o = ReconstructOptions::default();
    o.scale_iterations(0.02).unwrap();
    o.set_rays_per_batch(256).unwrap();
    o.train.coarse.voxel_size = 0.8;
    o.train.fine.voxel_size = 0.4;
    let job = ReconstructJob {
        asset: "br",
        epoch: DATES[0].1,
        views: None,
        options: o,
        bounds: Some(BOUNDS),
        actor: "test",
        cancel: None,
    };
    run_reconstruct(&store, &job, &mut |_| {}).unwrap();
    (dir, store)
}

fn update_job(cancel: Option<&AtomicBool>) -> UpdateJob<'_> {
    let mut options = UpdateOptions::default();
    options.update.refine.stage.iterations = 10;
    options.update.refine.stage.rays_per_batch = 256;
    // A coarse twin: look further around its surface.
    options.evidence.sweep_band_m = 0.8;
    UpdateJob {
        asset: "br",
        epoch: DATES[1].1,
        views: None,
        options,
        actor: "test",
        cancel,
    }
}

fn tree(store: &Store, hex: &str) -> FieldTree {
    let id = hex.parse::<ObjectId>().unwrap();
    store.objects().get_record(&id).unwrap()
}

#[test]
fn an_update_commits_a_child_that_shares_untouched_bricks_and_replays_to_itself() {
    let (_dir, store) = reconstructed_store();
    let parent = store
        .get_ref("br", RefKind::Branch, "main")
        .unwrap()
        .unwrap();
    let r = run_update(&store, &update_job(None), &mut |_| {}).unwrap();
    assert!(r.created);
    assert_eq!(r.parent, parent.to_hex());
    let id = r.version.parse::<ObjectId>().unwrap();
    let v = store.version(&id).unwrap();
    assert_eq!(v.parents, vec![parent.to_ref()]);
    assert_eq!(v.job.as_ref().unwrap().kind, "update");
    assert_eq!(v.change_masks.len(), r.images.len());
    for m in &v.change_masks {
        let png = store
            .objects()
            .get(&ObjectId::from_ref(Some(m)).unwrap().unwrap())
            .unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
    // Only re-fitted bricks may differ from the parent's.
    let parent_field = store.version(&parent).unwrap().field;
    let parent_tree = ObjectId::from_ref(parent_field.as_ref()).unwrap().unwrap();
    let old = tree(&store, &parent_tree.to_hex());
    let new = tree(&store, &r.field_tree);
    let changed = changed_bricks(&old, &new).unwrap();
    assert_eq!(changed.len(), r.new_bricks);
    assert!(r.new_bricks <= r.trainable_bricks && r.trainable_bricks < r.total_bricks);
    eprintln!(
        "changed {:?}, bricks {} trainable / {} new / {} total, tiles changed {}",
        r.changed_fraction, r.trainable_bricks, r.new_bricks, r.total_bricks, r.changed_tiles
    );

    let again = run_update(&store, &update_job(None), &mut |_| {}).unwrap();
    assert!(!again.created);
    assert_eq!(again.version, r.version);
    assert_eq!(store.log("br", "main", usize::MAX).unwrap().len(), 2);
}

#[test]
fn a_cancelled_update_stores_nothing_and_a_store_without_twin_is_refused() {
    let (_dir, store) = reconstructed_store();
    let head = store.get_ref("br", RefKind::Branch, "main").unwrap();
    let cancel = AtomicBool::new(true);
    let err = run_update(&store, &update_job(Some(&cancel)), &mut |_| {}).unwrap_err();
    assert!(matches!(err, ComputeError::Cancelled), "{err}");
    assert_eq!(store.get_ref("br", RefKind::Branch, "main").unwrap(), head);

    let empty = tempfile::tempdir().unwrap();
    let bare = Store::init(empty.path()).unwrap();
    bare.create_asset("br", AssetKind::Bridge, "Bridge", "test")
        .unwrap();
    let err = run_update(&bare, &update_job(None), &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("no version on main"), "{err}");
}
