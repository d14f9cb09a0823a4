//! A benchmark scene: a synthetic epoch written by `twinvault synth`, read back
//! as the algorithms see it (images and true poses) with its ground truth.

use std::path::Path;

use anyhow::Context;
use twinvault_compute::field::PinholeCamera;
use twinvault_compute::inputs::{camera, decode_rgb};
use twinvault_compute::reconstruct::InputView;
use twinvault_ingest::synth::{Scene, SynthConfig, read_npy_f32, write_scene};

/// Route views synthesised per scene; training subsets are drawn from them and
/// the rest are held out for PSNR.
pub const ROUTE_VIEWS: usize = 9;

#[derive(Debug)]
pub struct BenchScene {
    pub name: &'static str,
    pub views: Vec<InputView>,
    /// Ground-truth z-depth of each view, metres, 0 where nothing was hit.
    pub depths: Vec<Vec<f32>>,
    /// Surface samples of the true geometry on every 0.5 m cell some route
    /// view saw, and the cells around them (what `twinvault synth` writes).
    pub gt_points: Vec<[f64; 3]>,
    /// Of those, the samples some route view sees unoccluded: the observed
    /// surface that completeness is measured against, as DTU's observation
    /// mask does, since no method can recover a surface no image shows.
    pub gt_observed: Vec<[f64; 3]>,
    /// The box the ground truth covers: the reconstruction bounds.
    pub roi: [[f64; 3]; 2],
}

/// Writes the scene's first epoch under `dir` and reads it back.
pub fn synthesise(scene: Scene, dir: &Path, width: u32, height: u32) -> anyhow::Result<BenchScene> {
    let config = SynthConfig {
        scene,
        seed: 0,
        views: ROUTE_VIEWS,
        closeups: 0,
        epochs: vec![0],
        width,
        height,
        point_spacing: 0.025,
        closeup_footprint_mm: None,
    };
    let summary = write_scene(&config, dir, &mut |_| {})?;
    let epoch = dir.join(&summary.epochs[0].dir);
    let set = twinvault_ingest::cameras::transforms::read(&epoch.join("transforms.json"))?;
    let mut views = Vec::with_capacity(set.frames.len());
    let mut depths = Vec::with_capacity(set.frames.len());
    for f in &set.frames {
        let bytes = std::fs::read(&f.image_path)
            .with_context(|| format!("reading {}", f.image_path.display()))?;
        let image =
            decode_rgb(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", f.image_path.display()))?;
        let mut k = f.intrinsics;
        k.width = image.width as u32;
        k.height = image.height as u32;
        // The main file holds the true poses; a prior beside it is the GPS guess.
        let pose = f.reference_pose.unwrap_or(f.pose);
        let camera = camera(&k, &pose).map_err(|e| anyhow::anyhow!("{}: {e}", f.field))?;
        views.push(InputView { camera, image });
        let stem = f.file_name.trim_end_matches(".png");
        let npy = epoch.join("gt/depth").join(format!("{stem}.npy"));
        let bytes = std::fs::read(&npy).with_context(|| format!("reading {}", npy.display()))?;
        let (_, _, depth) =
            read_npy_f32(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", npy.display()))?;
        depths.push(depth);
    }
    let cloud = twinvault_ingest::geometry::ply::read_ply_points(&epoch.join("gt/points.ply"))?;
    let roi = read_roi(&dir.join("scene.json"))?;
    let all: Vec<usize> = (0..views.len()).collect();
    let gt_observed = cloud
        .positions
        .iter()
        .filter(|p| views_seeing(&views, &depths, &all, **p) > 0)
        .copied()
        .collect();
    Ok(BenchScene {
        name: scene.name(),
        views,
        depths,
        gt_points: cloud.positions,
        gt_observed,
        roi,
    })
}

/// How many of the views `among` see `p` unoccluded: it projects inside the
/// image and its z-depth matches the true depth of that pixel (2 cm, or 1 %).
pub fn views_seeing(
    views: &[InputView],
    depths: &[Vec<f32>],
    among: &[usize],
    p: [f64; 3],
) -> usize {
    among
        .iter()
        .filter(|&&i| {
            views[i].camera.pixel_of(p).is_some_and(|(pixel, z)| {
                let d = f64::from(depths[i][pixel]);
                d > 0.0 && (z - d).abs() < 0.02f64.max(0.01 * d)
            })
        })
        .count()
}

fn read_roi(path: &Path) -> anyhow::Result<[[f64; 3]; 2]> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let doc: serde_json::Value = serde_json::from_str(&text)?;
    serde_json::from_value(doc["points_roi"].clone())
        .with_context(|| format!("{}: points_roi", path.display()))
}

/// Evenly spread indices of `n` training views among `total`.
pub fn training_subset(total: usize, n: usize) -> Vec<usize> {
    if n <= 1 {
        return vec![total / 2];
    }
    (0..n)
        .map(|i| (i * (total - 1) + (n - 1) / 2) / (n - 1))
        .collect()
}

/// Whether `p` lies in some camera's view, in front of it.
pub fn in_some_frustum(cameras: &[PinholeCamera], p: [f64; 3]) -> bool {
    cameras.iter().any(|c| c.pixel_of(p).is_some())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_subsets_spread_over_the_route() {
        assert_eq!(training_subset(9, 5), vec![0, 2, 4, 6, 8]);
        assert_eq!(training_subset(9, 3), vec![0, 4, 8]);
        assert_eq!(training_subset(9, 2), vec![0, 8]);
    }
}
