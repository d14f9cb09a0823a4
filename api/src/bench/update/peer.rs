//! The peer of the seed's Table 2: OpenCV (PyPI `opencv-python-headless`)
//! SIFT matching of each new image against the same reference view the
//! project's branches get at its prior (the twin's render coloured through
//! the nearest earlier photograph), `solvePnPRansac` on that view's world
//! points, then X̂ rendered from the
//! twin at the pose it found and scored exactly as the project's own branches
//! are. The matching runs in `tools/peer/opencv_localize.py` under the
//! project's venv; the package is installed there on first use.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::Context;
use twinvault_compute::field::{PinholeCamera, TrainedField};
use twinvault_compute::inputs::encode_png;
use twinvault_compute::jobs::registration::twin_view;
use twinvault_ingest::synth::npy_f32;

use super::data::EpochData;
use super::localization::{CoordScore, LocalizationRow, MIN_OPACITY, Reference};

/// The pinned wheel, installed into the project's venv when missing.
pub const OPENCV: &str = "opencv-python-headless==4.10.0.84";

fn venv_python() -> PathBuf {
    let venv = std::env::var_os("TWINVAULT_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(std::env::var_os("HOME").unwrap_or_default())
                .join(".cache/twinvault-venv")
        });
    venv.join("bin/python")
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/peer/opencv_localize.py")
}

/// The venv's Python with OpenCV importable, installing the wheel if needed;
/// `Err` says why the peer is not available.
pub fn opencv_python() -> Result<PathBuf, String> {
    let python = venv_python();
    let imports = |p: &Path| {
        Command::new(p)
            .args(["-c", "import cv2"])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if imports(&python) {
        return Ok(python);
    }
    eprintln!("bench update: installing {OPENCV} into the project's venv for the peer");
    let installed = Command::new(&python)
        .args(["-m", "pip", "install", "--quiet", OPENCV])
        .status();
    match installed {
        Ok(s) if s.success() && imports(&python) => Ok(python),
        Ok(s) => Err(format!(
            "pip install {OPENCV} with {} failed ({s})",
            python.display()
        )),
        Err(e) => Err(format!(
            "{} cannot run ({e}): run `bash tools/setup.sh`",
            python.display()
        )),
    }
}

/// Localizes `epoch` with the OpenCV peer against `twin` seen as `reference`
/// shows it, using `scratch` for the files it exchanges with the script.
pub fn localize_epoch_opencv(
    python: &Path,
    twin: &TrainedField,
    reference: Reference<'_>,
    epoch: &EpochData,
    scratch: &Path,
) -> anyhow::Result<LocalizationRow> {
    std::fs::create_dir_all(scratch)?;
    let mut images = Vec::new();
    for (i, (view, prior)) in epoch.views.iter().zip(&epoch.priors).enumerate() {
        let reference = reference.view(twin, prior);
        let (image, render, coords) = (
            scratch.join(format!("{i}_new.png")),
            scratch.join(format!("{i}_twin.png")),
            scratch.join(format!("{i}_twin_coords.npy")),
        );
        std::fs::write(&image, encode_png(&view.image).map_err(anyhow::Error::msg)?)?;
        std::fs::write(
            &render,
            encode_png(&reference.image).map_err(anyhow::Error::msg)?,
        )?;
        let flat: Vec<f32> = reference
            .coords
            .iter()
            .flat_map(|c| c.unwrap_or([f32::NAN; 3]))
            .collect();
        std::fs::write(&coords, npy_f32(&flat, reference.coords.len(), 3))?;
        images.push(serde_json::json!({
            "name": i.to_string(), "image": image, "reference": render, "coords": coords,
            "fx": prior.fx, "fy": prior.fy, "cx": prior.cx, "cy": prior.cy,
            "prior_c2w": prior.c2w,
        }));
    }
    let job = scratch.join("job.json");
    let out = scratch.join("result.json");
    std::fs::write(
        &job,
        serde_json::to_vec(&serde_json::json!({"detector": "sift", "images": images}))?,
    )?;
    let start = Instant::now();
    let status = Command::new(python)
        .arg(script())
        .args([&job, &out])
        .status()
        .with_context(|| format!("running {}", script().display()))?;
    let seconds = start.elapsed().as_secs_f64();
    anyhow::ensure!(status.success(), "{} failed: {status}", script().display());
    let result: serde_json::Value = serde_json::from_slice(&std::fs::read(&out)?)
        .with_context(|| format!("{}: not JSON", out.display()))?;
    let found = result["images"]
        .as_array()
        .with_context(|| format!("{}: no images list", out.display()))?;
    anyhow::ensure!(
        found.len() == epoch.views.len(),
        "{}: one result per image expected",
        out.display()
    );
    let mut score = CoordScore::new(&twin.field);
    let truths = epoch.views.iter().zip(&epoch.coords);
    for ((r, prior), (view, truth)) in found.iter().zip(&epoch.priors).zip(truths) {
        match serde_json::from_value::<[[f64; 4]; 4]>(r["c2w"].clone()) {
            Ok(c2w) => {
                let camera = PinholeCamera { c2w, ..*prior };
                let coords = twin_view(twin, &camera, MIN_OPACITY).coords;
                score.add(Ok((&camera, &coords)), &view.camera, truth);
            }
            Err(_) => score.add(
                Err(r["failure"].as_str().unwrap_or("no pose").to_string()),
                &view.camera,
                truth,
            ),
        }
    }
    Ok(score.row(epoch.month, "opencv-sift".into(), seconds))
}
