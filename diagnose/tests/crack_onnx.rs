//! The ONNX crack backend end to end: the committed models match their manifest,
//! Rust's probabilities match onnxruntime-in-Python's on a probe crop (written by
//! `tools/segment/train_crack_model.py`), and a fold model finds the cracks of
//! images it was never trained on.
//!
//! These tests need ONNX Runtime (`bash tools/setup.sh` installs it, or set
//! `ORT_DYLIB_PATH`); without it they fail with that instruction.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};
use twinvault_diagnose::raster::to_bool;
use twinvault_diagnose::segment::eval::Counts;
use twinvault_diagnose::segment::{CrackManifest, OnnxSegmenter, Segmenter, read_rgb};

#[derive(Deserialize)]
struct Probe {
    x: usize,
    y: usize,
    probability: f32,
}

#[derive(Deserialize)]
struct ProbeFixture {
    width: usize,
    height: usize,
    pixels_over_0_5: usize,
    probes: Vec<Probe>,
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

#[test]
fn committed_models_match_their_manifest() {
    let manifest = CrackManifest::builtin().unwrap();
    assert!(
        manifest.models.len() >= 6,
        "five fold models and the final one"
    );
    for (file, entry) in &manifest.models {
        let bytes = std::fs::read(manifest.dir.join(file)).unwrap();
        let digest = hex::encode(Sha256::digest(&bytes));
        assert_eq!(digest, entry.sha256, "{file}");
        assert!((0.0..1.0).contains(&entry.threshold), "{file}");
    }
    for k in manifest.fold_numbers() {
        let file = manifest.fold_model(k).unwrap();
        assert!(
            !manifest.models[file].trained_on_folds.contains(&k),
            "{file} saw fold {k}"
        );
    }
}

#[test]
fn rust_probabilities_match_python_onnxruntime() {
    let fixture: ProbeFixture =
        serde_json::from_str(include_str!("fixtures/crack_probe.json")).unwrap();
    let seg = OnnxSegmenter::builtin().unwrap_or_else(|e| panic!("{e}"));
    let rgb = read_rgb(&fixtures().join("crack_probe.png")).unwrap();
    assert_eq!(
        (rgb.width() as usize, rgb.height() as usize),
        (fixture.width, fixture.height)
    );
    // The crop's sides are not multiples of 8: this also checks the padding.
    let prob = seg.probabilities(&rgb).unwrap();
    assert_eq!(prob.len(), fixture.width * fixture.height);
    let mut worst = 0.0f32;
    for p in &fixture.probes {
        let ours = prob[p.y * fixture.width + p.x];
        worst = worst.max((ours - p.probability).abs());
    }
    let over = prob.iter().filter(|&&p| p > 0.5).count();
    println!(
        "{} probes: largest difference to onnxruntime-in-Python {worst:.2e}; {over} pixels over 0.5 (Python {})",
        fixture.probes.len(),
        fixture.pixels_over_0_5
    );
    assert!(worst < 1e-4, "probability differs by {worst}");
    assert!(
        over.abs_diff(fixture.pixels_over_0_5) <= 2,
        "{over} vs {}",
        fixture.pixels_over_0_5
    );
    assert!(fixture.pixels_over_0_5 > 0, "the probe crop holds a crack");
}

#[test]
fn a_fold_model_finds_cracks_on_images_it_never_saw() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/crackforest/train");
    if !data.is_dir() {
        // The data set sits beside the repository on project machines only.
        eprintln!("crackforest not found beside the repository; skipped");
        return;
    }
    let manifest = CrackManifest::builtin().unwrap();
    let file = manifest.fold_model(0).unwrap();
    let seg = OnnxSegmenter::load(&manifest, file).unwrap_or_else(|e| panic!("{e}"));
    let mut total = Counts::default();
    for name in manifest.fold_images(0).iter().take(3) {
        let rgb = read_rgb(&data.join(format!("images/{name}.jpg"))).unwrap();
        let gt = image::open(data.join(format!("masks/{name}.png")))
            .unwrap()
            .to_luma8();
        // Through the trait, as `twinvault segment` runs it (spall cues included).
        let mask = seg.segment(&rgb).unwrap();
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        total = total + Counts::of(&to_bool(&mask), &to_bool(&gt), w, h, 2.0);
    }
    println!(
        "{file} on 3 images of its held-out fold 0: precision {:.3} recall {:.3} F1 {:.3}",
        total.precision(),
        total.recall(),
        total.f1()
    );
    assert!(
        total.f1() >= F1_FLOOR,
        "F1 {:.3} under {F1_FLOOR}",
        total.f1()
    );
}

/// Under the measured F1 of these three images (0.936), to catch a regression.
const F1_FLOOR: f64 = 0.9;
