//! Epoch ingest end to end: the lego set (Blender form), a transforms.json round
//! trip through the store, a COLMAP model this test writes, and the bad-input
//! matrix, each refused with the file and field named and the store unchanged.

use std::collections::BTreeSet;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use serde_json::json;
use twinvault_ingest::cameras::{read_camera_set, transforms};
use twinvault_ingest::epoch::epoch_frames;
use twinvault_ingest::ingest_epoch;
use twinvault_schema::ObjectId;
use twinvault_schema::camera::opencv_to_opengl;
use twinvault_schema::record::AssetKind;
use twinvault_store::Store;

const ASSET: &str = "culvert-2";

fn store(dir: &Path) -> Store {
    let store = Store::init(dir.join("store")).unwrap();
    store
        .create_asset(ASSET, AssetKind::Culvert, "Culvert 2", "test")
        .unwrap();
    store
}

fn png(width: u32, height: u32, seed: u8) -> Vec<u8> {
    let img = image::RgbImage::from_fn(width, height, |x, y| {
        image::Rgb([x as u8 ^ seed, y as u8, seed])
    });
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

fn jpeg(width: u32, height: u32) -> Vec<u8> {
    let img = image::RgbImage::from_fn(width, height, |x, y| {
        image::Rgb([x as u8 * 3, y as u8 * 5, 90])
    });
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Jpeg).unwrap();
    out.into_inner()
}

/// A camera 3 m out from the origin at angle 0.4·i, looking back at it (OpenGL axes).
fn gl_pose(i: usize) -> serde_json::Value {
    let (s, c) = (i as f64 * 0.4).sin_cos();
    // Columns: right, up, back (the camera looks along −back).
    json!([
        [-s, 0.0, c, 3.0 * c],
        [c, 0.0, s, 3.0 * s],
        [0.0, 1.0, 0.0, 1.5],
        [0.0, 0.0, 0.0, 1.0]
    ])
}

/// A nerfstudio folder of `n` 32×24 PNGs with shared intrinsics.
fn transforms_folder(dir: &Path, n: usize) -> PathBuf {
    let root = dir.join("epoch");
    std::fs::create_dir_all(root.join("images")).unwrap();
    let frames: Vec<_> = (0..n)
        .map(|i| {
            std::fs::write(root.join(format!("images/f{i}.png")), png(32, 24, i as u8)).unwrap();
            json!({ "file_path": format!("images/f{i}.png"), "transform_matrix": gl_pose(i) })
        })
        .collect();
    let doc = json!({ "camera_model": "OPENCV", "w": 32, "h": 24, "fl_x": 30.0, "fl_y": 31.0,
        "cx": 16.0, "cy": 12.0, "k1": 0.01, "k2": -0.002, "p1": 0.0001, "p2": 0.0, "frames": frames });
    write_json(&root.join("transforms.json"), &doc);
    root
}

fn write_json(path: &Path, doc: &serde_json::Value) {
    std::fs::write(path, serde_json::to_string_pretty(doc).unwrap()).unwrap();
}

fn edit_json(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut doc);
    write_json(path, &doc);
}

fn replace_in(path: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains(from));
    std::fs::write(path, text.replacen(from, to, 1)).unwrap();
}

fn no_progress() -> impl FnMut(usize, usize) {
    |_, _| {}
}

#[test]
fn lego_blender_form_ingests() {
    let lego =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/lego/transforms_train.json");
    let dir = tempfile::tempdir().unwrap();
    let store = store(dir.path());
    let report = ingest_epoch(
        &store,
        ASSET,
        "2026-05-01",
        &lego,
        "test",
        &mut no_progress(),
    )
    .unwrap();
    assert_eq!((report.frames, report.new_images), (8, 8));
    let frames = epoch_frames(&store, ASSET, "2026-05-01").unwrap();
    assert_eq!(frames[0].file_name, "r_26.png");
    let k = frames[0].intrinsics;
    let expected_f = 0.5 * 400.0 / (0.5 * 0.691_111_207_008_361_8_f64).tan();
    assert_eq!((k.width, k.height), (400, 400));
    assert!(
        (k.fx - expected_f).abs() < 1e-6 && (k.cx - 200.0).abs() < 1e-12,
        "{k:?}"
    );
    // Back in the OpenGL convention the pose is the file's transform_matrix.
    let gl = opencv_to_opengl(&frames[0].pose);
    assert!((gl[0][3] - 0.877_047_657_966_613_8).abs() < 1e-12);
    assert!((gl[2][1] - 0.984_153_091_907_501_2).abs() < 1e-12);
    assert!(store.fsck().unwrap().is_clean());
}

#[test]
fn transforms_json_round_trips_through_the_store() {
    let dir = tempfile::tempdir().unwrap();
    let store = store(dir.path());
    let folder = transforms_folder(dir.path(), 3);
    let before = read_camera_set(&folder).unwrap();
    ingest_epoch(
        &store,
        ASSET,
        "2027-01-01",
        &folder,
        "test",
        &mut no_progress(),
    )
    .unwrap();
    let stored = epoch_frames(&store, ASSET, "2027-01-01").unwrap();
    // Write the stored frames out beside the images and read them again.
    let out = folder.join("transforms_out.json");
    transforms::write(&stored, &out, false).unwrap();
    let again = transforms::read(&out).unwrap();
    assert_eq!(again.frames.len(), 3);
    for ((a, b), s) in before.frames.iter().zip(&again.frames).zip(&stored) {
        assert_eq!(a.file_name, b.file_name);
        assert_eq!(
            a.pose, b.pose,
            "poses survive the store and the OpenGL round trip"
        );
        assert_eq!(a.intrinsics, b.intrinsics);
        assert_eq!(s.intrinsics, a.intrinsics);
    }
    // The same bytes again are the same objects: a second asset's epoch adds none.
    store
        .create_asset("twin", AssetKind::Culvert, "twin", "test")
        .unwrap();
    let r = ingest_epoch(
        &store,
        "twin",
        "2027-01-01",
        &folder,
        "test",
        &mut no_progress(),
    )
    .unwrap();
    assert_eq!(r.new_images, 0);
}

#[test]
fn prior_file_supplies_the_prior_and_keeps_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let folder = transforms_folder(dir.path(), 2);
    std::fs::copy(
        folder.join("transforms.json"),
        folder.join("transforms_prior.json"),
    )
    .unwrap();
    edit_json(&folder.join("transforms_prior.json"), |d| {
        d["frames"][1]["transform_matrix"][0][3] = json!(3.2)
    });
    let set = read_camera_set(&folder).unwrap();
    let f = &set.frames[1];
    assert!((f.pose[0][3] - 3.2).abs() < 1e-12, "prior pose used");
    let reference = f.reference_pose.unwrap();
    assert!(
        (reference[0][3] - 3.0 * 0.4f64.cos()).abs() < 1e-12,
        "main pose kept"
    );
}

/// A COLMAP text model of two cameras and two images, written here.
#[test]
fn colmap_text_model_ingests() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("colmap");
    std::fs::create_dir_all(root.join("sparse/0")).unwrap();
    std::fs::create_dir_all(root.join("images")).unwrap();
    std::fs::write(root.join("images/a.png"), png(40, 30, 1)).unwrap();
    std::fs::write(root.join("images/b.jpg"), jpeg(40, 30)).unwrap();
    std::fs::write(
        root.join("sparse/0/cameras.txt"),
        "# Camera list\n1 PINHOLE 40 30 35.0 36.0 20.0 15.0\n\
         2 OPENCV 40 30 35 35 20 15 0.1 0.01 0.001 0.002\n",
    )
    .unwrap();
    let h = std::f64::consts::FRAC_1_SQRT_2;
    std::fs::write(
        root.join("sparse/0/images.txt"),
        format!(
            "# Image list\n1 1 0 0 0 0 0 2 1 a.png\n10.0 12.0 -1\n2 {h} 0 0 {h} 1 2 3 2 b.jpg\n\n"
        ),
    )
    .unwrap();
    std::fs::write(
        root.join("sparse/0/points3D.txt"),
        "1 0.5 0.25 4.0 200 100 50 0.3 1 0\n2 1 1 5 1 2 3 0.1\n",
    )
    .unwrap();
    let set = read_camera_set(&root).unwrap();
    assert_eq!(set.format, "colmap-text");
    assert_eq!(set.frames.len(), 2);
    // Identity rotation, t = (0, 0, 2): the camera sits at (0, 0, −2).
    let p = set.frames[0].pose;
    assert_eq!([p[0][3], p[1][3], p[2][3]], [0.0, 0.0, -2.0]);
    let k = set.frames[1].intrinsics;
    assert_eq!((k.fx, k.k1, k.p2), (35.0, 0.1, 0.002));
    let points = set.points.unwrap();
    assert_eq!(points.len(), 2);
    assert_eq!(points.colors[0], [200, 100, 50]);

    let store = store(dir.path());
    let r = ingest_epoch(
        &store,
        ASSET,
        "2027-02-01",
        &root,
        "test",
        &mut no_progress(),
    )
    .unwrap();
    assert_eq!(
        (r.frames, r.sparse_points, r.format.as_str()),
        (2, 2, "colmap-text")
    );

    replace_in(&root.join("sparse/0/cameras.txt"), "PINHOLE", "FOV");
    let err = read_camera_set(&root).unwrap_err().to_string();
    assert!(
        err.contains("cameras.txt") && err.contains("unknown camera model"),
        "{err}"
    );
}

/// Every object id, epoch and audit entry of the store, to compare around a refusal.
fn listing(store: &Store) -> (BTreeSet<ObjectId>, usize, u64) {
    let objects = store
        .objects()
        .backend()
        .list()
        .unwrap()
        .into_iter()
        .collect();
    let epochs = store.epochs(ASSET).unwrap().len();
    (objects, epochs, store.verify_audit_chain().unwrap())
}

/// Ingests a folder after `spoil` broke it: the error names `file` and `field`,
/// and the store (which already holds an epoch) is as it was.
fn refused(spoil: impl FnOnce(&Path), file: &str, field: &str) {
    let dir = tempfile::tempdir().unwrap();
    let store = store(dir.path());
    let seed = transforms_folder(&dir.path().join("seed"), 2);
    ingest_epoch(
        &store,
        ASSET,
        "2026-01-01",
        &seed,
        "test",
        &mut no_progress(),
    )
    .unwrap();
    let folder = transforms_folder(dir.path(), 4);
    spoil(&folder);
    let before = listing(&store);
    let err = ingest_epoch(
        &store,
        ASSET,
        "2027-03-01",
        &folder,
        "test",
        &mut no_progress(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains(file) && err.contains(field),
        "{err:?} should name {file:?} and {field:?}"
    );
    assert_eq!(listing(&store), before, "{err}: the store changed");
    assert!(store.fsck().unwrap().is_clean());
}

#[test]
fn bad_input_matrix() {
    let json = |f: &Path| f.join("transforms.json");
    // The last frame is the bad one, so earlier good frames prove all-or-nothing.
    refused(
        |f| std::fs::remove_file(f.join("images/f3.png")).unwrap(),
        "transforms.json",
        "frames[3].file_path",
    );
    refused(
        |f| {
            let p = f.join("images/f3.png");
            let bytes = std::fs::read(&p).unwrap();
            std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        },
        "f3.png",
        "image",
    );
    refused(
        |f| {
            let bytes = jpeg(32, 24);
            std::fs::write(f.join("images/f3.jpg"), &bytes[..bytes.len() - 64]).unwrap();
            edit_json(&json(f), |d| {
                d["frames"][3]["file_path"] = json!("images/f3.jpg")
            });
        },
        "f3.jpg",
        "truncated",
    );
    refused(
        |f| std::fs::write(f.join("images/f3.png"), png(64, 48, 3)).unwrap(),
        "f3.png",
        "image size",
    );
    // Python's json module writes non-finite numbers as bare words.
    refused(
        |f| replace_in(&json(f), "1.5", "NaN"),
        "frames[0].transform_matrix",
        "NaN",
    );
    refused(
        |f| replace_in(&json(f), "1.5", "-Infinity"),
        "frames[0].transform_matrix",
        "infinity",
    );
    refused(
        |f| {
            edit_json(&json(f), |d| {
                d["frames"][3]["transform_matrix"][0][0] = json!(1.3)
            })
        },
        "frames[3].transform_matrix",
        "orthonormal",
    );
    refused(
        |f| edit_json(&json(f), |d| d["camera_model"] = json!("OPENCV_FISHEYE")),
        "transforms.json",
        "camera_model",
    );
    refused(
        |f| edit_json(&json(f), |d| d["frames"] = json!([])),
        "transforms.json",
        "frames",
    );
}

#[test]
fn an_epoch_date_is_ingested_once() {
    let dir = tempfile::tempdir().unwrap();
    let store = store(dir.path());
    let folder = transforms_folder(dir.path(), 1);
    ingest_epoch(
        &store,
        ASSET,
        "2027-01-01",
        &folder,
        "test",
        &mut no_progress(),
    )
    .unwrap();
    let before = listing(&store);
    let err = ingest_epoch(
        &store,
        ASSET,
        "2027-01-01",
        &folder,
        "test",
        &mut no_progress(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("already has an epoch on 2027-01-01"), "{err}");
    assert_eq!(listing(&store), before);
}
