//! `twinvault export poses|coords|masks` through the real binary, on a version
//! that `update` made from the analytic wall of the compute crate's update
//! tests (committed through the library: a CLI update would train far longer).

use std::path::Path;

mod cli_support;
use cli_support::{ok_json, twinvault};

#[path = "../../compute/tests/wall/mod.rs"]
mod wall;

use twinvault_compute::jobs::{RegisteredVersion, VersionChoice, run_update};
use twinvault_ingest::cameras::transforms;
use twinvault_ingest::synth::read_npy_f32_shaped;
use twinvault_store::{RefKind, Store};

const ASSET: &str = "br";

/// A store whose `main` is the update of the wall's new epoch; its id.
fn updated_store() -> (tempfile::TempDir, String) {
    let (dir, store) = wall::store_with_new_epoch(0.05, 0.2);
    let report = run_update(&store, &wall::update_job(None), &mut |_| {}).unwrap();
    assert!(report.created);
    (dir, report.version)
}

fn fails(store: &Path, args: &[&str], needle: &str) {
    let out = twinvault(store, args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(stderr.contains(needle), "{args:?}: {stderr}");
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `export KIND --asset ASSET PICK… --out OUT`.
fn export_args<'a>(kind: &'a str, asset: &'a str, pick: &[&'a str], out: &'a str) -> Vec<&'a str> {
    let mut args = vec!["export", kind, "--asset", asset];
    args.extend_from_slice(pick);
    args.extend(["--out", out]);
    args
}

/// Versions and refs of the asset: what an export must leave as it was.
fn history(store: &Path) -> (Vec<String>, Vec<String>) {
    let store = Store::open(store).unwrap();
    let ids = store.version_ids(ASSET).unwrap();
    let refs = store.refs(ASSET).unwrap();
    (
        ids.iter().map(|i| i.to_hex()).collect(),
        refs.iter().map(|r| format!("{r:?}")).collect(),
    )
}

#[test]
fn poses_coords_and_masks_of_an_update_are_written_per_image() {
    let (dir, version) = updated_store();
    let store = dir.path();
    let before = history(store);
    let (cameras, masks, scene, parent) = {
        let opened = Store::open(store).unwrap();
        let reg = RegisteredVersion::load(&opened, ASSET, VersionChoice::Rev("main")).unwrap();
        let scene = reg.scene_coordinates(&opened, &mut |_, _| {}).unwrap();
        let parent = reg.version.parents[0].hash.clone();
        (
            reg.cameras().unwrap(),
            reg.masks(&opened).unwrap(),
            scene,
            parent,
        )
    };
    let names = ["frame_000", "frame_001", "frame_002"];
    let out = tempfile::tempdir().unwrap();

    // Poses: a transforms.json the project's reader takes back, same order.
    let json = out.path().join("poses/transforms.json");
    let report = ok_json(store, &export_args("poses", ASSET, &[], s(&json)));
    assert_eq!(report["version"], version.as_str());
    let set = transforms::read(&json).unwrap();
    assert_eq!(set.frames.len(), names.len());
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(doc["twinvault"]["version"], version.as_str());
    for (k, (frame, camera)) in set.frames.iter().zip(&cameras).enumerate() {
        assert_eq!(frame.file_name, format!("{}.png", names[k]));
        // JSON keeps the pose to the last digits (serde_json parses within an ulp).
        let worst = (0..16)
            .map(|i| (frame.pose[i / 4][i % 4] - camera.c2w[i / 4][i % 4]).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-12, "{:?} vs {:?}", frame.pose, camera.c2w);
        assert_eq!(
            (frame.intrinsics.width, frame.intrinsics.fx),
            (camera.width as u32, camera.fx)
        );
        let extra = &doc["frames"][k];
        assert!(extra["registration"]["inliers"].as_u64().unwrap() > 0);
        let prior = extra["prior_transform_matrix"].as_array().unwrap();
        // The prior is 5 cm off sideways of the truth; OpenGL axes keep the centre.
        let prior_x = prior[0][3].as_f64().unwrap();
        let truth_x = wall::true_cameras()[k].c2w[0][3];
        assert!((prior_x - truth_x - 0.05).abs() < 1e-9, "{prior_x}");
    }

    // Coords: H×W×3 float32 per image, finite where the twin is, NaN elsewhere.
    let coords = out.path().join("coords");
    let report = ok_json(
        store,
        &export_args("coords", ASSET, &["--epoch", wall::DATE], s(&coords)),
    );
    assert_eq!(report["version"], version.as_str());
    for (k, name) in names.iter().enumerate() {
        let bytes = std::fs::read(coords.join(format!("{name}.npy"))).unwrap();
        let (shape, xyz) = read_npy_f32_shaped(&bytes).unwrap();
        assert_eq!(shape, vec![120, 160, 3]);
        let points: Vec<&[f32]> = xyz.chunks_exact(3).collect();
        assert!(
            points
                .iter()
                .all(|p| p.iter().all(|v| v.is_finite()) || p.iter().all(|v| v.is_nan()))
        );
        let seen: Vec<&&[f32]> = points.iter().filter(|p| p[0].is_finite()).collect();
        assert!(
            seen.len() > points.len() / 2,
            "{} of {}",
            seen.len(),
            points.len()
        );
        // The parent twin is the flat wall at z = 1.5 m, seen from the refined pose.
        assert!(seen.iter().all(|p| (p[2] - 1.5).abs() < 0.1));
        let covered = report["covered_fraction"][k].as_f64().unwrap();
        assert!((covered - seen.len() as f64 / points.len() as f64).abs() < 1e-12);
        // Exactly what the library renders at the registered camera.
        let expected: Vec<f32> = scene[k]
            .coords
            .iter()
            .flat_map(|p| p.unwrap_or([f32::NAN; 3]))
            .collect();
        assert!(
            xyz.iter()
                .zip(&expected)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        let png = image::open(coords.join(format!("{name}.png"))).unwrap();
        assert_eq!((png.width(), png.height()), (160, 120));
    }

    // Masks: the stored PNGs, named after their images, decodable.
    let mask_dir = out.path().join("masks");
    ok_json(
        store,
        &export_args("masks", ASSET, &["--version", &version], s(&mask_dir)),
    );
    for (name, stored) in names.iter().zip(&masks) {
        let path = mask_dir.join(format!("{name}.png"));
        assert_eq!(&std::fs::read(&path).unwrap(), stored);
        let grey = image::open(&path).unwrap().to_luma8();
        assert_eq!(grey.dimensions(), (160, 120));
        assert!(
            grey.pixels().any(|p| p.0[0] == 255),
            "{name}: nothing changed"
        );
    }

    // Bad input: a version update did not make, an unknown asset, version or
    // epoch, and an --out that cannot be created; the store stays as it was.
    let parent = hex::encode(parent);
    fails(
        store,
        &export_args("masks", ASSET, &["--version", &parent], s(&mask_dir)),
        "no image registrations",
    );
    fails(store, &export_args("poses", "nope", &[], s(&json)), "nope");
    fails(
        store,
        &export_args("coords", ASSET, &["--version", "v9"], s(&coords)),
        "v9",
    );
    fails(
        store,
        &export_args("coords", ASSET, &["--epoch", "2031-01-01"], s(&coords)),
        "2031-01-01",
    );
    let blocked = out.path().join("a-file");
    std::fs::write(&blocked, b"x").unwrap();
    fails(
        store,
        &export_args("masks", ASSET, &[], s(&blocked.join("masks"))),
        "cannot create",
    );
    assert_eq!(history(store), before);
    let main = Store::open(store)
        .unwrap()
        .get_ref(ASSET, RefKind::Branch, "main")
        .unwrap()
        .unwrap();
    assert_eq!(main.to_hex(), version);
    ok_json(store, &["fsck"]);
}
