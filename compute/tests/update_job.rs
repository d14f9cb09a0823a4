//! The update job on an analytic wall: the twin on `main` is flat, the new
//! epoch shows its middle pushed back 20 cm, from priors a little off. The job
//! registers, finds the dent, re-fits only its bricks and stores its masks;
//! a prior 2 m off or a cancel stores nothing.

use std::sync::atomic::AtomicBool;

use twinvault_compute::ComputeError;
use twinvault_compute::jobs::*;
use twinvault_schema::ObjectId;
use twinvault_schema::record::{AssetKind, ChangeMask, FieldTree};
use twinvault_store::RefKind;
use twinvault_store::Store;
use twinvault_store::bricks::changed_bricks;
use twinvault_store::tiles::read_mesh;

mod wall;
use wall::{
    WALL_BRICK, another_wall, store_with_a_stray_frame, store_with_epoch_of, store_with_new_epoch,
    store_with_photographed_twin, true_cameras, update_job,
};

fn tree(store: &Store, hex: &str) -> FieldTree {
    let id = hex.parse::<ObjectId>().unwrap();
    store.objects().get_record(&id).unwrap()
}

#[test]
fn an_update_commits_a_child_that_shares_untouched_bricks_and_replays_to_itself() {
    let (_dir, store) = store_with_new_epoch(0.05, 0.2);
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
    for (m, name) in v.change_masks.iter().zip(&r.images) {
        let id = ObjectId::from_ref(Some(m)).unwrap().unwrap();
        let mask: ChangeMask = store.objects().get_record(&id).unwrap();
        assert_eq!(
            (&mask.image_file, mask.width, mask.height),
            (name, 160, 120)
        );
        let png = ObjectId::from_ref(mask.png.as_ref()).unwrap().unwrap();
        assert_eq!(&store.objects().get(&png).unwrap()[1..4], b"PNG");
    }
    assert!(store.fsck().unwrap().is_clean());
    // Registration is kept per image, in the masks' order, near the truth.
    assert_eq!(v.registrations.len(), v.change_masks.len());
    let epoch = store.epoch("br", wall::DATE).unwrap().1;
    let found = RegisteredVersion::load(&store, "br", VersionChoice::Epoch(wall::DATE)).unwrap();
    assert_eq!(found.id, id);
    let cameras = found.cameras().unwrap();
    let priors = found.priors().unwrap();
    for (k, (reg, truth)) in v.registrations.iter().zip(true_cameras()).enumerate() {
        assert_eq!(reg.file_name, format!("frame_{k:03}.png"));
        assert_eq!(reg.image.as_ref(), Some(&epoch.images[k]));
        assert!(reg.inliers > 0 && reg.matches >= reg.inliers, "{reg:?}");
        assert!(reg.reprojection_rms_px.is_finite() && reg.model_rms_m.is_finite());
        assert!(reg.mean_confidence > 0.0 && reg.coords_min_opacity > 0.0);
        let off = |c2w: &[[f64; 4]; 4]| {
            (0..3)
                .map(|i| (c2w[i][3] - truth.c2w[i][3]).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        eprintln!(
            "{}: refined {:.4} m from the truth, {} of {} inliers, {:.2} px",
            reg.file_name,
            off(&cameras[k].c2w),
            reg.inliers,
            reg.matches,
            reg.reprojection_rms_px
        );
        // The priors are 5 cm off sideways; the refined poses much nearer.
        assert!(
            (off(&priors[k]) - 0.05).abs() < 1e-9,
            "prior {:?}",
            priors[k]
        );
        assert!(off(&cameras[k].c2w) < 0.02, "refined {:?}", cameras[k].c2w);
        assert_eq!((cameras[k].width, cameras[k].fx), (truth.width, truth.fx));
    }
    let err =
        RegisteredVersion::load(&store, "br", VersionChoice::Rev(&parent.to_hex())).unwrap_err();
    assert!(err.to_string().contains("no image registrations"), "{err}");
    // X̂ regenerated at the refined poses lies on the parent's flat face.
    let coords = found.scene_coordinates(&store, &mut |_, _| {}).unwrap();
    for view in &coords {
        let z: Vec<f32> = view.coords.iter().flatten().map(|p| p[2]).collect();
        assert!(
            z.len() > view.coords.len() / 2,
            "{} of {}",
            z.len(),
            view.coords.len()
        );
        assert!(
            z.iter().all(|z| (z - 1.5).abs() < 0.1),
            "{:?}",
            z.iter().copied().reduce(f32::max)
        );
    }
    eprintln!(
        "changed {:?}, bricks {} trainable / {} new / {} total, tiles changed {}",
        r.changed_fraction, r.trainable_bricks, r.new_bricks, r.total_bricks, r.changed_tiles
    );
    // Only re-fitted bricks may differ from the parent's.
    let parent_field = store.version(&parent).unwrap().field;
    let parent_tree = ObjectId::from_ref(parent_field.as_ref()).unwrap().unwrap();
    let old = tree(&store, &parent_tree.to_hex());
    let new = tree(&store, &r.field_tree);
    // In the parent's brick size, not the one reconstructions write now.
    let b = WALL_BRICK as u32;
    assert_eq!((old.brick_size, new.brick_size), (b, b));
    let changed = changed_bricks(&old, &new).unwrap();
    assert_eq!(changed.len(), r.new_bricks);
    assert!(r.new_bricks > 0 && r.new_bricks <= r.trainable_bricks);
    assert!(
        r.trainable_bricks <= 4,
        "{} of {}",
        r.trainable_bricks,
        r.total_bricks
    );
    // The dent covers about 5 % of each image; the masks find it and little else.
    assert!(
        r.changed_fraction
            .iter()
            .all(|&f| (0.01..0.15).contains(&f)),
        "{:?}",
        r.changed_fraction
    );
    let metric = |name: &str| r.metrics.iter().find(|m| m.name == name).unwrap().value;
    eprintln!(
        "seam gap {:.4} m, normal jump {:.2}°, uncovered {:.3} m²",
        metric("seam_gap_max"),
        metric("seam_normal_jump"),
        metric("seam_uncovered")
    );
    assert!(r.changed_tiles > 0 && metric("seam_gap_max") < 0.02);
    // The fused surface follows the dent: its face is 20 cm further back.
    let mesh_id = r.mesh_tree.as_ref().unwrap().parse::<ObjectId>().unwrap();
    let mesh = read_mesh(store.objects(), &mesh_id).unwrap();
    let mut dent_face: Vec<f32> = mesh
        .positions
        .iter()
        .filter(|p| (2.2..2.6).contains(&p[0]) && (2.2..2.6).contains(&p[1]))
        .map(|p| p[2])
        .collect();
    assert!(!dent_face.is_empty());
    dent_face.sort_by(f32::total_cmp);
    let median = dent_face[dent_face.len() / 2];
    eprintln!(
        "dent face: median z {median:.3} m over {} vertices (truth 1.7, parent 1.5)",
        dent_face.len()
    );
    assert!((median - 1.7).abs() < 0.05, "dent face at {median} m");

    let again = run_update(&store, &update_job(None), &mut |_| {}).unwrap();
    assert!(!again.created);
    assert_eq!(again.version, r.version);
    assert_eq!(store.log("br", "main", usize::MAX).unwrap().len(), 2);
}

#[test]
fn a_prior_two_metres_off_is_not_registered_and_nothing_is_stored() {
    let (_dir, store) = store_with_new_epoch(2.0, 0.2);
    let head = store.get_ref("br", RefKind::Branch, "main").unwrap();
    let err = run_update(&store, &update_job(None), &mut |_| {}).unwrap_err();
    assert!(matches!(err, ComputeError::NotRegistered { .. }), "{err}");
    let text = format!("{err}: {}", std::error::Error::source(&err).unwrap());
    assert!(
        text.contains("frame_0") && text.contains("needed"),
        "{text}"
    );
    assert_eq!(store.get_ref("br", RefKind::Branch, "main").unwrap(), head);
}

#[test]
fn an_epoch_of_another_structure_is_not_registered_and_nothing_is_stored() {
    let (_dir, store) = store_with_epoch_of(0.05, &another_wall());
    let head = store.get_ref("br", RefKind::Branch, "main").unwrap();
    let err = run_update(&store, &update_job(None), &mut |_| {}).unwrap_err();
    assert!(matches!(err, ComputeError::NotRegistered { .. }), "{err}");
    let text = format!("{err}: {}", std::error::Error::source(&err).unwrap());
    assert!(text.contains("needed"), "{text}");
    assert_eq!(store.get_ref("br", RefKind::Branch, "main").unwrap(), head);
    assert_eq!(store.log("br", "main", usize::MAX).unwrap().len(), 1);
}

#[test]
fn a_frame_that_does_not_register_is_left_out_and_named() {
    let (_dir, store) = store_with_a_stray_frame(0.05);
    let r = run_update(&store, &update_job(None), &mut |_| {}).expect("two of three register");
    assert_eq!(r.images, ["frame_000.png", "frame_001.png"]);
    assert_eq!(r.unregistered.len(), 1);
    assert!(
        r.unregistered[0].starts_with("frame_002.png: ") && r.unregistered[0].contains("needed"),
        "{:?}",
        r.unregistered
    );
    let version = store.version(&r.version.parse().unwrap()).unwrap();
    assert_eq!(
        (version.registrations.len(), version.change_masks.len()),
        (2, 2)
    );
    // Two of three is the least that may go ahead (half, rounded up).
    let mut strict = update_job(None);
    strict.options.min_registered_share = 1.0;
    let (_dir, store) = store_with_a_stray_frame(0.05);
    let err = run_update(&store, &strict, &mut |_| {}).unwrap_err();
    assert!(
        err.to_string().contains("2 of 3 images registered"),
        "{err}"
    );
}

#[test]
fn a_twin_with_no_colour_registers_through_the_photographs_it_was_made_from() {
    let (_dir, store) = store_with_photographed_twin(0.1);
    let mut render_only = update_job(None);
    render_only.options.photographs = None;
    let err = run_update(&store, &render_only, &mut |_| {}).unwrap_err();
    assert!(matches!(err, ComputeError::NotRegistered { .. }), "{err}");
    let r = run_update(&store, &update_job(None), &mut |_| {}).expect("registers");
    // The next epoch registers against the same survey-posed photographs (the
    // stations 6 cm off the cameras), not this update's registered images.
    let head = store.version(&r.version.parse().unwrap()).unwrap();
    let photos = epoch::reference_photographs(&store, &head).unwrap();
    assert_eq!(photos.len(), 3);
    for (p, t) in photos.iter().zip(true_cameras()) {
        assert!((p.camera.centre()[0] - t.centre()[0] - 0.06).abs() < 1e-9);
    }
    let version = RegisteredVersion::load(&store, "br", VersionChoice::Rev("main")).unwrap();
    let found = version.cameras().unwrap();
    assert_eq!(found.len(), 3);
    for (f, t) in found.iter().zip(true_cameras()) {
        let (a, b) = (f.centre(), t.centre());
        let error = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
        println!(
            "{:.1} mm from the true centre, the prior 100 mm",
            error * 1e3
        );
        // The bound the textured twin's registration meets (see above).
        assert!(error < 0.02, "{error} m off");
    }
}

#[test]
fn a_cancelled_update_stores_nothing_and_a_store_without_twin_is_refused() {
    let (_dir, store) = store_with_new_epoch(0.05, 0.2);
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
