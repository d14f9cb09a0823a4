//! `twinvault segment` and `twinvault report diagnosis --case` through the real binary.

use std::path::Path;
use std::process::{Command, Output};

fn twinvault(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_twinvault"))
        .arg("--store")
        .arg(dir.join("store"))
        .args(args)
        .output()
        .unwrap()
}

fn one_line_error(out: &Output) -> String {
    assert!(!out.status.success(), "succeeded");
    let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
    assert_eq!(err.lines().count(), 1, "not one line: {err}");
    err
}

#[test]
fn report_diagnosis_rates_a_case_and_names_bad_fields() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.json");
    std::fs::write(
        &case,
        r#"{"class":"crack","material":"reinforced_concrete","element":110,"width_mm":0.45,"length_mm":600}"#,
    )
    .unwrap();
    let out = twinvault(
        dir.path(),
        &["report", "diagnosis", "--case", case.to_str().unwrap()],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["condition_state"], "CS2");
    assert_eq!(v["citations"][0]["standard"], "AASHTO MBEI");
    assert_eq!(v["citations"][0]["clause"], "Defect 1130");
    assert_eq!(v["deadline_days"], 28);
    assert!(v["action"].as_str().is_some_and(|a| !a.is_empty()));

    std::fs::write(
        &case,
        r#"{"class":"crack","material":"reinforced_concrete","width_mm":"x"}"#,
    )
    .unwrap();
    let err = one_line_error(&twinvault(
        dir.path(),
        &["report", "diagnosis", "--case", case.to_str().unwrap()],
    ));
    assert!(
        err.contains("case.json") && err.contains("width_mm"),
        "{err}"
    );
    std::fs::write(&case, r#"{"class":"blister","material":"steel"}"#).unwrap();
    let err = one_line_error(&twinvault(
        dir.path(),
        &["report", "diagnosis", "--case", case.to_str().unwrap()],
    ));
    assert!(
        err.contains("case.json") && err.contains("class") && err.contains("blister"),
        "{err}"
    );
}

#[test]
fn segment_writes_one_mask_per_image_with_either_backend() {
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("images");
    std::fs::create_dir_all(&images).unwrap();
    let mut img = image::RgbImage::from_pixel(96, 64, image::Rgb([150, 148, 140]));
    // A crack wanders (a straight line would be a formwork joint).
    let crack_y = |x: u32| (20.0 + x as f32 / 4.0 + 4.0 * (x as f32 / 9.0).sin()).round() as u32;
    for x in 10..86 {
        img.put_pixel(x, crack_y(x), image::Rgb([60, 60, 58]));
    }
    img.save(images.join("a.png")).unwrap();
    image::RgbImage::from_pixel(96, 64, image::Rgb([150, 148, 140]))
        .save(images.join("b.jpg"))
        .unwrap();
    let masks = dir.path().join("masks");
    let (i, m) = (images.to_str().unwrap(), masks.to_str().unwrap());
    let out = twinvault(dir.path(), &["segment", "--images", i, "--out", m]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let a = image::open(masks.join("a.png")).unwrap().to_luma8();
    assert_eq!(
        a.get_pixel(48, crack_y(48))[0],
        255,
        "the drawn crack is in the mask"
    );
    let b = image::open(masks.join("b.png")).unwrap().to_luma8();
    assert!(
        b.pixels().all(|p| p[0] == 0),
        "a blank image has an empty mask"
    );
    let onnx = dir.path().join("onnx");
    let out = twinvault(
        dir.path(),
        &[
            "segment",
            "--images",
            i,
            "--out",
            onnx.to_str().unwrap(),
            "--backend",
            "onnx",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let b = image::open(onnx.join("b.png")).unwrap().to_luma8();
    assert_eq!(b.dimensions(), (96, 64));
}

#[test]
fn segment_onnx_names_the_missing_model_file() {
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("images");
    std::fs::create_dir_all(&images).unwrap();
    image::RgbImage::from_pixel(40, 30, image::Rgb([150, 148, 140]))
        .save(images.join("a.png"))
        .unwrap();
    // A model folder with the manifest but not the model it lists.
    let models = dir.path().join("models");
    std::fs::create_dir_all(&models).unwrap();
    std::fs::copy(
        Path::new(twinvault_diagnose::segment::MODEL_DIR).join("MANIFEST.json"),
        models.join("MANIFEST.json"),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_twinvault"))
        .arg("--store")
        .arg(dir.path().join("store"))
        .args(["segment", "--images", images.to_str().unwrap(), "--out"])
        .arg(dir.path().join("masks"))
        .args(["--backend", "onnx"])
        .env("TWINVAULT_CRACK_MODEL_DIR", &models)
        .output()
        .unwrap();
    let err = one_line_error(&out);
    let missing = models.join(twinvault_diagnose::segment::FINAL_MODEL);
    assert!(
        err.contains(&missing.display().to_string()) && err.contains("train_crack_model.py"),
        "{err}"
    );
}
