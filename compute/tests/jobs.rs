//! The jobs on a tiny store of their own: a few noise images around a box,
//! trained for a handful of iterations, so each test is quick in a debug build.

use twinvault_schema::camera::{Matrix4, pose_record};
use twinvault_schema::record::{AssetKind, Epoch, Image, Intrinsics, TwinVersion};
use twinvault_schema::{Mesh, ObjectId};
use twinvault_store::tiles::write_mesh;
use twinvault_store::{NewVersion, Store};

use twinvault_compute::ComputeError;
use twinvault_compute::field::{Background, TrainError, TrainedField, VoxelField, settings_for};
use twinvault_compute::freq::ImageF32;
use twinvault_compute::inputs::encode_png;
use twinvault_compute::jobs::epoch::{reference_bounds, spread};
use twinvault_compute::jobs::*;
use twinvault_compute::reconstruct::ReconstructOptions;
use twinvault_store::bricks::DEFAULT_BRICK_SIZE;

const SIZE: (u32, u32) = (24, 18);
const BOX: [[f64; 3]; 2] = [[-1.0; 3], [1.0; 3]];

/// Camera at `eye` looking at the origin, +Z up (OpenCV axes).
fn look_at(eye: [f64; 3]) -> Matrix4 {
    let norm = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|x| x / n)
    };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let f = norm(eye.map(|x| -x));
    let r = norm(cross(f, [0.0, 0.0, 1.0]));
    let d = cross(f, r);
    std::array::from_fn(|i| match i {
        3 => [0.0, 0.0, 0.0, 1.0],
        _ => [r[i], d[i], f[i], eye[i]],
    })
}

/// A store with asset `b` and an epoch on 2025-01-01 of `n` images made by `pixel`.
fn fixture(n: usize, pixel: impl Fn(usize, usize, usize) -> f32) -> (tempfile::TempDir, Store) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path()).unwrap();
    store
        .create_asset("b", AssetKind::Bridge, "B", "test")
        .unwrap();
    let (w, h) = SIZE;
    let mut images = Vec::new();
    for v in 0..n {
        let mut img = ImageF32::filled(w as usize, h as usize, 3, 0.0);
        for (k, px) in img.data.iter_mut().enumerate() {
            *px = pixel(v, k / 3, k % 3);
        }
        let blob = store.objects().put(&encode_png(&img).unwrap()).unwrap();
        let a = v as f64 * 0.6;
        let record = Image {
            blob: Some(blob.to_ref()),
            file_name: format!("f{v}.png"),
            intrinsics: Some(Intrinsics {
                width: w,
                height: h,
                fx: 20.0,
                fy: 20.0,
                cx: 12.0,
                cy: 9.0,
                ..Default::default()
            }),
            pose_prior: Some(pose_record(&look_at([4.0 * a.cos(), 4.0 * a.sin(), 1.0]))),
            ..Default::default()
        };
        images.push(store.objects().put_record(&record).unwrap().to_ref());
    }
    let epoch = Epoch {
        date: "2025-01-01".into(),
        images,
        ..Default::default()
    };
    store.add_epoch("b", &epoch, "test").unwrap();
    (dir, store)
}

/// Deterministic noise: a textured scene.
fn noise(v: usize, p: usize, c: usize) -> f32 {
    let x = ((v * 7919 + p * 104_729 + c * 31) % 1000) as f32;
    (x * 0.618).fract()
}

fn tiny_options() -> ReconstructOptions {
    let mut o = ReconstructOptions::default();
    o.train.coarse.voxel_size = 0.5;
    o.train.fine.voxel_size = 0.25;
    for s in [&mut o.train.coarse, &mut o.train.fine] {
        s.iterations = 4;
        s.rays_per_batch = 128;
    }
    o
}

fn job(bounds: Option<[[f64; 3]; 2]>) -> ReconstructJob<'static> {
    ReconstructJob {
        asset: "b",
        epoch: "2025-01-01",
        views: None,
        options: tiny_options(),
        bounds,
        actor: "test",
        cancel: None,
    }
}

#[test]
fn spread_takes_first_and_last() {
    assert_eq!(spread(9, 3), vec![0, 4, 8]);
    assert_eq!(spread(3, 2), vec![0, 2]);
    assert_eq!(spread(5, 1), vec![2]);
}

#[test]
fn stored_field_reads_back_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path()).unwrap();
    let mut field = VoxelField::empty([19, 5, 17], [-1.0, 0.5, 2.0], 0.1, 1e-4);
    for (i, v) in field.grid.data.iter_mut().enumerate() {
        *v = (i as f32 * 0.37).sin() * 3.0;
    }
    let mut background = Background::new(8, 4);
    for (i, v) in background.data.iter_mut().enumerate() {
        *v = (i as f32).cos();
    }
    let settings = settings_for(&field, &twinvault_compute::field::TrainConfig::default());
    let trained = TrainedField {
        field,
        background,
        settings,
        final_mse: 0.0,
        plane_points: 0,
        line_points: 0,
        occupied_fraction: 0.0,
    };
    let id = write_field(store.objects(), &trained, DEFAULT_BRICK_SIZE).unwrap();
    let back = read_field(store.objects(), &id).unwrap();
    assert_eq!(back.field, trained.field);
    assert_eq!(
        back.field.density_shift.to_bits(),
        trained.field.density_shift.to_bits()
    );
    assert_eq!(back.background, trained.background);
    assert_eq!(back.settings, trained.settings);
}

#[test]
fn bounds_come_from_the_reference_mesh_or_are_asked_for() {
    let (_dir, store) = fixture(2, noise);
    assert_eq!(reference_bounds(&store, "b", 0.05).unwrap(), None);
    let err = run_reconstruct(&store, &job(None), &mut |_| {}).unwrap_err();
    assert!(matches!(err, ComputeError::NoBounds(_)), "{err}");
    assert!(err.to_string().contains("--bounds"), "{err}");
    let (tree, _) = write_mesh(store.objects(), &Mesh::plane(2, 2.0, 0.5), 2.0).unwrap();
    let version = TwinVersion {
        mesh: Some(tree.to_ref()),
        ..Default::default()
    };
    let new = NewVersion {
        asset: "b",
        version,
        branch: Some("main"),
        defects: None,
        actor: "test",
    };
    store.commit(new).unwrap();
    let [lo, hi] = reference_bounds(&store, "b", 0.05).unwrap().unwrap();
    assert!(lo.iter().zip(hi).all(|(l, h)| l < &h), "{lo:?} {hi:?}");
    assert!(
        hi[0] - lo[0] > 2.0,
        "the margin grows the box: {lo:?} {hi:?}"
    );
}

#[test]
fn same_inputs_give_the_same_version_and_a_replay_creates_nothing() {
    let (_a, first) = fixture(3, noise);
    let (_b, second) = fixture(3, noise);
    let one = run_reconstruct(&first, &job(Some(BOX)), &mut |_| {}).unwrap();
    let two = run_reconstruct(&second, &job(Some(BOX)), &mut |_| {}).unwrap();
    assert!(one.created && two.created);
    assert_eq!(one.version, two.version);
    let again = run_reconstruct(&first, &job(Some(BOX)), &mut |_| {}).unwrap();
    assert_eq!(
        (again.version.as_str(), again.created),
        (one.version.as_str(), false)
    );
    assert_eq!(first.version_ids("b").unwrap().len(), 1);

    let id: ObjectId = one.version.parse().unwrap();
    let v = first.version(&id).unwrap();
    let job_spec = v.job.unwrap();
    assert_eq!(job_spec.inputs.len(), 1 + 3, "epoch and three images");
    assert!(
        job_spec
            .parameters
            .iter()
            .any(|p| p.name == "train" && p.value.contains("seed"))
    );
    let (_, field) = load_version_field(&first, "b", "main").unwrap();
    assert!(field.field.grid.data.iter().all(|x| x.is_finite()));
}

#[test]
fn cameras_that_miss_the_bounds_fail_and_store_nothing() {
    let (_dir, store) = fixture(2, noise);
    let before = store.objects().stats().objects();
    let far = [[100.0; 3], [101.0; 3]];
    let err = run_reconstruct(&store, &job(Some(far)), &mut |_| {}).unwrap_err();
    assert!(
        matches!(
            &err,
            ComputeError::Train {
                source: TrainError::NoRayHitsBounds,
                ..
            }
        ),
        "{err}"
    );
    assert!(store.version_ids("b").unwrap().is_empty());
    assert_eq!(store.objects().stats().objects(), before);
}

#[test]
fn a_cancel_set_mid_training_stops_the_job_and_stores_nothing() {
    let (_dir, store) = fixture(2, noise);
    let before = store.objects().stats().objects();
    let cancel = std::sync::atomic::AtomicBool::new(false);
    let mut long = job(Some(BOX));
    long.options.train.coarse.iterations = 100_000;
    long.cancel = Some(&cancel);
    let mut reports = 0;
    let err = run_reconstruct(&store, &long, &mut |p| {
        reports += 1;
        // Set from the progress sink, as a server's cancel would be meanwhile.
        if p.iteration > 50 {
            cancel.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    })
    .unwrap_err();
    assert!(matches!(err, ComputeError::Cancelled), "{err}");
    assert!(reports < 10, "{reports} reports: it ran on");
    assert!(store.version_ids("b").unwrap().is_empty());
    assert_eq!(store.objects().stats().objects(), before);
}

#[test]
fn textureless_images_finish_without_non_finite_values() {
    let (_dir, store) = fixture(2, |_, _, _| 0.5);
    match run_reconstruct(&store, &job(Some(BOX)), &mut |_| {}) {
        Ok(report) => {
            let (_, f) = load_version_field(&store, "b", &report.version).unwrap();
            assert!(
                f.field
                    .grid
                    .data
                    .iter()
                    .chain(&f.background.data)
                    .all(|x| x.is_finite())
            );
            assert!(report.metrics.iter().all(|m| m.value.is_finite()));
        }
        Err(e) => {
            // A refusal must say why and leave no version behind.
            assert!(!e.to_string().is_empty());
            assert!(store.version_ids("b").unwrap().is_empty());
        }
    }
}
