//! The classical crack segmenter on every CrackForest image here, scored with
//! the usual 2-pixel tolerance.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use twinvault_diagnose::raster::to_bool;
use twinvault_diagnose::segment::eval::Counts;
use twinvault_diagnose::segment::{ClassicalSegmenter, read_rgb};

fn data() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/crackforest/train");
    dir.is_dir().then_some(dir)
}

#[test]
fn classical_cracks_on_crackforest_clear_the_floor() {
    let Some(dir) = data() else {
        // The data set sits beside the repository on project machines only.
        eprintln!("crackforest not found beside the repository; skipped");
        return;
    };
    let seg = ClassicalSegmenter {
        cracks_only: true,
        ..Default::default()
    };
    let images = twinvault_diagnose::segment::image_files(&dir.join("images")).unwrap();
    assert!(images.len() >= 60, "expected the 70 training images");
    let counts: Vec<Counts> = images
        .par_iter()
        .map(|img| {
            let stem = img.file_stem().unwrap().to_str().unwrap();
            let rgb = read_rgb(img).unwrap();
            let gt = image::open(dir.join("masks").join(format!("{stem}.png")))
                .unwrap()
                .to_luma8();
            let (w, h) = (rgb.width() as usize, rgb.height() as usize);
            assert_eq!(gt.dimensions(), rgb.dimensions(), "{stem}");
            Counts::of(&seg.cracks(&rgb), &to_bool(&gt), w, h, 2.0)
        })
        .collect();
    let total = counts.iter().fold(Counts::default(), |a, &c| a + c);
    let mean_f1 = counts.iter().map(Counts::f1).sum::<f64>() / counts.len() as f64;
    println!(
        "crackforest classical ({} images, tolerance 2 px): precision {:.3} recall {:.3} F1 {:.3} (mean per-image F1 {:.3})",
        counts.len(),
        total.precision(),
        total.recall(),
        total.f1(),
        mean_f1
    );
    assert!(
        total.f1() >= F1_FLOOR,
        "F1 {:.3} under {F1_FLOOR}",
        total.f1()
    );
}

/// Below the measured pooled F1 (0.759 when the defaults were set); a regression trips it.
const F1_FLOOR: f64 = 0.65;
