//! `bench diagnose`'s cracks on real images: 5-fold cross-validation on the 70
//! CrackForest training images, with the folds of the crack models' manifest
//! (sorted index mod 5). Fold k's images are scored by the ONNX model that was
//! trained without them (its threshold chosen on its own training images) and by
//! the classical backend; precision, recall and F1 at the usual 2-pixel
//! tolerance, per fold and pooled over all folds' pixel counts.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use serde_json::{Value, json};
use twinvault_diagnose::raster::to_bool;
use twinvault_diagnose::segment::eval::Counts;
use twinvault_diagnose::segment::{ClassicalSegmenter, CrackManifest, OnnxSegmenter, read_rgb};

/// The CrackForest protocol's tolerance (pixels).
const TOLERANCE_PX: f32 = 2.0;
/// The goal for the ONNX backend's pooled F1.
const GOAL_ONNX_F1: f64 = 0.85;

/// `TWINVAULT_CRACKFOREST`, else the data set beside the repository.
fn data_dir() -> PathBuf {
    std::env::var_os("TWINVAULT_CRACKFOREST").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/crackforest/train"),
        PathBuf::from,
    )
}

/// One fold's counts for both backends, and the ONNX model's time per image.
struct Fold {
    images: usize,
    onnx: Counts,
    classical: Counts,
    onnx_ms: f64,
    classical_ms: f64,
}

fn score_fold(dir: &Path, names: &[String], onnx: &OnnxSegmenter) -> anyhow::Result<Fold> {
    let classical = ClassicalSegmenter {
        cracks_only: true,
        ..Default::default()
    };
    let mut fold = Fold {
        images: names.len(),
        onnx: Counts::default(),
        classical: Counts::default(),
        onnx_ms: 0.0,
        classical_ms: 0.0,
    };
    for name in names {
        let rgb = read_rgb(&dir.join("images").join(format!("{name}.jpg")))?;
        let mask_path = dir.join("masks").join(format!("{name}.png"));
        let gt = to_bool(
            &image::open(&mask_path)
                .with_context(|| mask_path.display().to_string())?
                .to_luma8(),
        );
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        let t = Instant::now();
        let by_model = onnx.cracks(&rgb)?;
        fold.onnx_ms += t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let by_filter = classical.cracks(&rgb);
        fold.classical_ms += t.elapsed().as_secs_f64() * 1e3;
        fold.onnx = fold.onnx + Counts::of(&by_model, &gt, w, h, TOLERANCE_PX);
        fold.classical = fold.classical + Counts::of(&by_filter, &gt, w, h, TOLERANCE_PX);
    }
    let n = names.len().max(1) as f64;
    (fold.onnx_ms, fold.classical_ms) = (fold.onnx_ms / n, fold.classical_ms / n);
    Ok(fold)
}

/// Adds the `crackforest_cv_*` keys to `report` (or `crackforest_cv_skipped`
/// with the reason when the data set is not on this machine).
pub fn add_keys(report: &mut Value) -> anyhow::Result<()> {
    let dir = data_dir();
    if !dir.join("images").is_dir() {
        report["crackforest_cv_skipped"] =
            json!(format!("no CrackForest images in {}", dir.display()));
        return Ok(());
    }
    let manifest = CrackManifest::builtin()?;
    let mut folds = Vec::new();
    for k in manifest.fold_numbers() {
        let file = manifest
            .fold_model(k)
            .with_context(|| format!("the crack manifest has no model holding out fold {k}"))?;
        let mut onnx = OnnxSegmenter::load(&manifest, file)?;
        onnx.cracks_only = true;
        folds.push((
            k,
            onnx.threshold(),
            score_fold(&dir, manifest.fold_images(k), &onnx)?,
        ));
    }
    anyhow::ensure!(!folds.is_empty(), "the crack manifest lists no folds");
    let pooled =
        |pick: fn(&Fold) -> Counts| folds.iter().fold(Counts::default(), |a, f| a + pick(&f.2));
    let per_fold = |score: fn(&Fold) -> f64| folds.iter().map(|f| score(&f.2)).collect::<Vec<_>>();
    let (onnx, classical) = (pooled(|f| f.onnx), pooled(|f| f.classical));
    let entries = [
        ("crackforest_cv_folds", json!(folds.len())),
        (
            "crackforest_cv_images_per_fold",
            json!(per_fold(|f| f.images as f64)),
        ),
        ("crackforest_cv_tolerance_px", json!(TOLERANCE_PX)),
        (
            "crackforest_cv_onnx_thresholds",
            json!(
                folds
                    .iter()
                    .map(|f| format!("{}", f.1).parse::<f64>().unwrap_or(f64::NAN))
                    .collect::<Vec<_>>()
            ),
        ),
        ("crackforest_cv_onnx_precision", json!(onnx.precision())),
        ("crackforest_cv_onnx_recall", json!(onnx.recall())),
        ("crackforest_cv_onnx_f1", json!(onnx.f1())),
        (
            "crackforest_cv_classical_precision",
            json!(classical.precision()),
        ),
        ("crackforest_cv_classical_recall", json!(classical.recall())),
        ("crackforest_cv_classical_f1", json!(classical.f1())),
        (
            "crackforest_cv_onnx_precision_per_fold",
            json!(per_fold(|f| f.onnx.precision())),
        ),
        (
            "crackforest_cv_onnx_recall_per_fold",
            json!(per_fold(|f| f.onnx.recall())),
        ),
        (
            "crackforest_cv_onnx_f1_per_fold",
            json!(per_fold(|f| f.onnx.f1())),
        ),
        (
            "crackforest_cv_classical_precision_per_fold",
            json!(per_fold(|f| f.classical.precision())),
        ),
        (
            "crackforest_cv_classical_recall_per_fold",
            json!(per_fold(|f| f.classical.recall())),
        ),
        (
            "crackforest_cv_classical_f1_per_fold",
            json!(per_fold(|f| f.classical.f1())),
        ),
        (
            "crackforest_cv_onnx_ms_per_image_per_fold",
            json!(per_fold(|f| f.onnx_ms)),
        ),
        (
            "crackforest_cv_classical_ms_per_image_per_fold",
            json!(per_fold(|f| f.classical_ms)),
        ),
        ("crackforest_cv_goal_onnx_f1", json!(GOAL_ONNX_F1)),
        (
            "crackforest_cv_onnx_f1_met",
            json!(onnx.f1() >= GOAL_ONNX_F1),
        ),
    ];
    for (key, value) in entries {
        report[key] = value;
    }
    Ok(())
}

/// The text lines of the keys [`add_keys`] wrote.
pub fn summary(r: &Value) -> String {
    if let Some(why) = r["crackforest_cv_skipped"].as_str() {
        return format!("\nCrackForest cross-validation skipped: {why}");
    }
    let num = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
    let list = |k: &str| {
        r[k].as_array()
            .into_iter()
            .flatten()
            .map(|v| format!("{:.3}", v.as_f64().unwrap_or(f64::NAN)))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut s = format!(
        "\nCrackForest {}-fold cross-validation (tolerance {} px), pooled over folds:\n",
        r["crackforest_cv_folds"], r["crackforest_cv_tolerance_px"]
    );
    for b in ["onnx", "classical"] {
        s += &format!(
            "  {b:<9} precision {:.3}  recall {:.3}  F1 {:.3}  (F1 per fold {})\n",
            num(&format!("crackforest_cv_{b}_precision")),
            num(&format!("crackforest_cv_{b}_recall")),
            num(&format!("crackforest_cv_{b}_f1")),
            list(&format!("crackforest_cv_{b}_f1_per_fold")),
        );
    }
    s + &format!(
        "  goal onnx F1 >= {}: {}",
        num("crackforest_cv_goal_onnx_f1"),
        if r["crackforest_cv_onnx_f1_met"] == true {
            "met"
        } else {
            "not met"
        }
    )
}
