//! The update benchmark's scenes: a synthetic asset over four epochs, each
//! read back as the algorithms see it (images, true and prior cameras) with
//! its ground truth (coordinates per pixel, geometric change).

use std::path::Path;

use anyhow::Context;
use twinvault_compute::field::PinholeCamera;
use twinvault_compute::inputs::{camera, decode_rgb};
use twinvault_compute::reconstruct::InputView;
use twinvault_ingest::cameras::transforms;
use twinvault_ingest::synth::{Scene, SynthConfig, read_npy_f32, write_scene};

/// The months of the seed's spans: 0 → 3 → 6 → 12.
pub const MONTHS: [u32; 4] = [0, 3, 6, 12];

/// A surface that moved by more than this between epochs is changed, metres.
pub const CHANGE_MIN_M: f32 = 0.01;

/// One epoch of a scene.
#[derive(Debug)]
pub struct EpochData {
    pub month: u32,
    /// Images with their true cameras.
    pub views: Vec<InputView>,
    /// The GPS/IMU-like priors of the same frames.
    pub priors: Vec<PinholeCamera>,
    /// Row-major true world point per pixel (`None`: no surface).
    pub coords: Vec<Vec<Option<[f32; 3]>>>,
    /// Row-major: the surface moved since the first epoch (empty for it).
    pub geometric_change: Vec<Vec<bool>>,
}

/// Writes `scene` at `width × height` under `dir` and reads every epoch back.
pub fn synthesise(
    scene: Scene,
    dir: &Path,
    width: u32,
    height: u32,
) -> anyhow::Result<(Vec<EpochData>, [[f64; 3]; 2])> {
    let config = SynthConfig {
        scene,
        seed: 0,
        views: 6,
        closeups: 2,
        epochs: MONTHS.to_vec(),
        width,
        height,
        point_spacing: 0.05,
        closeup_footprint_mm: None,
    };
    let summary = write_scene(&config, dir, &mut |_| {})?;
    let mut epochs = Vec::new();
    for (month, e) in MONTHS.iter().zip(&summary.epochs) {
        epochs.push(read_epoch(*month, &dir.join(&e.dir))?);
    }
    let text = std::fs::read_to_string(dir.join("scene.json"))?;
    let doc: serde_json::Value = serde_json::from_str(&text)?;
    let roi =
        serde_json::from_value(doc["points_roi"].clone()).context("scene.json: points_roi")?;
    Ok((epochs, roi))
}

fn npy(path: &Path) -> anyhow::Result<Vec<f32>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let (_, _, v) = read_npy_f32(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(v)
}

fn read_epoch(month: u32, dir: &Path) -> anyhow::Result<EpochData> {
    // With a prior file beside it, each frame's pose is the prior and its
    // reference pose the truth.
    let set = transforms::read(&dir.join("transforms.json"))?;
    let mut out = EpochData {
        month,
        views: Vec::new(),
        priors: Vec::new(),
        coords: Vec::new(),
        geometric_change: Vec::new(),
    };
    for f in &set.frames {
        let image = decode_rgb(&std::fs::read(&f.image_path)?)
            .map_err(|e| anyhow::anyhow!("{}: {e}", f.image_path.display()))?;
        let mut k = f.intrinsics;
        (k.width, k.height) = (image.width as u32, image.height as u32);
        let cam = camera(&k, &f.reference_pose.unwrap_or(f.pose)).map_err(anyhow::Error::msg)?;
        let prior_cam = camera(&k, &f.pose).map_err(anyhow::Error::msg)?;
        let stem = f.file_name.trim_end_matches(".png");
        let depth = npy(&dir.join("gt/depth").join(format!("{stem}.npy")))?;
        out.coords.push(unproject(&cam, &depth));
        let reference = dir.join("gt/reference_depth").join(format!("{stem}.npy"));
        if reference.exists() {
            let r = npy(&reference)?;
            out.geometric_change.push(
                depth
                    .iter()
                    .zip(&r)
                    .map(|(&a, &b)| a > 0.0 && b > 0.0 && (a - b).abs() > CHANGE_MIN_M)
                    .collect(),
            );
        }
        out.views.push(InputView { camera: cam, image });
        out.priors.push(prior_cam);
    }
    Ok(out)
}

/// World points of a z-depth map (0 = nothing hit).
fn unproject(cam: &PinholeCamera, depth: &[f32]) -> Vec<Option<[f32; 3]>> {
    let f = cam.forward();
    depth
        .iter()
        .enumerate()
        .map(|(p, &z)| {
            (z > 0.0).then(|| {
                let r = cam.ray(p % cam.width, p / cam.width);
                let along = f64::from(r.dir[0]) * f[0]
                    + f64::from(r.dir[1]) * f[1]
                    + f64::from(r.dir[2]) * f[2];
                let t = z / along as f32;
                std::array::from_fn(|k| r.origin[k] + t * r.dir[k])
            })
        })
        .collect()
}
