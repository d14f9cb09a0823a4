//! `twinvault reconstruct`, `render` and `export mesh` through the real binary
//! on a tiny synthetic epoch (64×48, 3 views) with a small iteration budget.

use std::path::{Path, PathBuf};
use std::process::Output;

mod cli_support;
use cli_support::{ok_json, twinvault};

use twinvault_compute::jobs::epoch::{StartPose, load_epoch};
use twinvault_compute::jobs::load_version_field;
use twinvault_compute::metrics::psnr;
use twinvault_compute::reconstruct::render_view;
use twinvault_ingest::synth::{SynthConfig, write_scene};
use twinvault_store::Store;

const ASSET: &str = "br";
const DATE: &str = "2025-01-01";
/// A box around the middle span that the three route views all see.
const BOUNDS: &str = "--bounds=-4,-3,-1,4,3,7";

/// A store holding asset `br` and the synthetic bridge's first epoch; returns
/// the store and the epoch folder.
fn setup(dir: &Path) -> (PathBuf, PathBuf) {
    let summary = write_scene(&SynthConfig::tiny_bridge(), &dir.join("data"), &mut |_| {}).unwrap();
    let epoch = dir.join("data").join(&summary.epochs[0].dir);
    let store = dir.join("store");
    ok_json(&store, &["init"]);
    ok_json(&store, &["asset", "create", ASSET, "--kind", "bridge"]);
    ingest(&store, DATE, &epoch);
    (store, epoch)
}

fn ingest(store: &Path, date: &str, epoch: &Path) {
    let path = epoch.to_str().unwrap();
    ok_json(
        store,
        &["ingest", "epoch", "--asset", ASSET, "--date", date, path],
    );
}

fn reconstruct(store: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["reconstruct", "--asset", ASSET];
    args.extend_from_slice(extra);
    twinvault(store, &args)
}

fn version_count(store: &Path) -> usize {
    Store::open(store)
        .unwrap()
        .version_ids(ASSET)
        .unwrap()
        .len()
}

fn metric(report: &serde_json::Value, name: &str) -> f64 {
    let m = report["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == name);
    m.unwrap_or_else(|| panic!("no metric {name}"))["value"]
        .as_f64()
        .unwrap()
}

#[test]
fn reconstruct_then_render_and_export_the_version() {
    let dir = tempfile::tempdir().unwrap();
    let (store, epoch) = setup(dir.path());
    let args = [
        "--json",
        "reconstruct",
        "--asset",
        ASSET,
        "--epoch",
        DATE,
        BOUNDS,
    ];
    let report = ok_json(
        &store,
        &[
            &args[1..],
            &["--iterations-scale", "0.2", "--rays-per-batch", "2048"],
        ]
        .concat(),
    );
    assert_eq!(report["created"], true);
    assert!(report["mesh_tree"].is_string(), "no surface: {report}");
    assert!(metric(&report, "mesh_triangles") > 0.0);
    assert!(
        report["metrics"]
            .as_array()
            .unwrap()
            .iter()
            .all(|m| m["value"].as_f64().is_some_and(f64::is_finite))
    );
    let version = report["version"].as_str().unwrap().to_string();

    // The stored field renders the training views exactly as the job scored them.
    let set = twinvault_ingest::cameras::transforms::read(&epoch.join("transforms.json")).unwrap();
    {
        let opened = Store::open(&store).unwrap();
        let (id, field) = load_version_field(&opened, ASSET, "main").unwrap();
        assert_eq!(id.to_hex(), version);
        let dims: Vec<u64> = report["voxels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert_eq!(field.field.dims().map(|d| d as u64).to_vec(), dims);
        // The same views the job trained on, as it loads them.
        let views = load_epoch(&opened, ASSET, DATE, None, StartPose::Best)
            .unwrap()
            .views;
        let sum: f64 = views
            .iter()
            .map(|v| psnr(&render_view(&field, &v.camera).image, &v.image).min(100.0))
            .sum();
        // To the last bit but one: serde_json's default float parsing can
        // read the printed value an ulp off.
        let (ours, job) = (sum / views.len() as f64, metric(&report, "train_psnr"));
        assert!(
            (ours - job).abs() <= 1e-12 * job.abs(),
            "{ours} against {job}"
        );
    }

    let out = dir.path().join("renders");
    let cams = epoch.join("transforms.json");
    let rendered = ok_json(
        &store,
        &[
            "render",
            "--asset",
            ASSET,
            "--cameras",
            cams.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(rendered["version"], version.as_str());
    for f in &set.frames {
        let name = Path::new(&f.file_name).with_extension("png");
        let rgb = image::open(out.join(&name)).unwrap();
        assert_eq!((rgb.width(), rgb.height()), (64, 48));
        let depth = image::open(out.join("depth").join(&name)).unwrap();
        assert_eq!(depth.color(), image::ColorType::L16, "depth is 16-bit");
    }

    let glb = dir.path().join("mesh.glb");
    let exported = ok_json(
        &store,
        &[
            "export",
            "mesh",
            "--asset",
            ASSET,
            "--out",
            glb.to_str().unwrap(),
        ],
    );
    assert_eq!(exported["version"], version.as_str());
    assert_eq!(&std::fs::read(&glb).unwrap()[..4], b"glTF");
    assert!(twinvault(&store, &["fsck"]).status.success());
}

#[test]
fn a_two_view_reconstruction_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _) = setup(dir.path());
    let out = reconstruct(
        &store,
        &[
            "--json",
            "--epoch",
            DATE,
            "--views",
            "2",
            BOUNDS,
            "--iterations-scale",
            "0.05",
            "--rays-per-batch",
            "512",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(metric(&report, "views"), 2.0);
    assert_eq!(
        report["images"],
        serde_json::json!(["frame_000.png", "frame_002.png"])
    );
}

#[test]
fn textureless_images_finish_or_fail_with_a_reason_and_never_store_nan() {
    let dir = tempfile::tempdir().unwrap();
    let (store, epoch) = setup(dir.path());
    // The same cameras over flat grey images.
    let flat = dir.path().join("flat");
    std::fs::create_dir_all(flat.join("images")).unwrap();
    std::fs::copy(epoch.join("transforms.json"), flat.join("transforms.json")).unwrap();
    for i in 0..3 {
        let grey = image::RgbImage::from_pixel(64, 48, image::Rgb([128, 128, 128]));
        grey.save(flat.join(format!("images/frame_{i:03}.png")))
            .unwrap();
    }
    ingest(&store, "2025-02-01", &flat);
    let out = reconstruct(
        &store,
        &[
            "--epoch",
            "2025-02-01",
            BOUNDS,
            "--iterations-scale",
            "0.05",
            "--rays-per-batch",
            "512",
        ],
    );
    if out.status.success() {
        let opened = Store::open(&store).unwrap();
        let (_, f) = load_version_field(&opened, ASSET, "main").unwrap();
        assert!(
            f.field
                .grid
                .data
                .iter()
                .chain(&f.background.data)
                .all(|v| v.is_finite())
        );
        assert!(f.field.density_shift.is_finite());
    } else {
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.trim_end()
                .lines()
                .last()
                .is_some_and(|l| l.starts_with("error: ")),
            "{err}"
        );
        assert_eq!(version_count(&store), 0);
    }
}

#[test]
fn cameras_that_do_not_see_the_bounds_fail_and_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _) = setup(dir.path());
    let out = reconstruct(
        &store,
        &["--epoch", DATE, "--bounds", "500,500,500,501,501,501"],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("no training ray crosses the reconstruction bounds"),
        "{err}"
    );
    assert_eq!(version_count(&store), 0);

    let out = reconstruct(&store, &["--epoch", DATE]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("give --bounds"));
    let out = reconstruct(&store, &["--epoch", DATE, "--bounds", "1,2,3"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("6 expected"));
    assert_eq!(version_count(&store), 0);
}
