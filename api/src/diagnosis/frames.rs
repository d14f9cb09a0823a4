//! An epoch's frames as the diagnosis measures them: the stored image, its
//! camera and the pixel→world map. Until localization exists (issue 5) the map
//! comes from the synthetic ground truth beside the epoch (`gt/depth/*.npy`).

use std::path::Path;

use anyhow::Context;
use twinvault_diagnose::quantify::{NamedBox, PinholeCamera, WorldMap};
use twinvault_schema::ObjectId;
use twinvault_schema::camera::pose_matrix;
use twinvault_schema::record::Image;
use twinvault_store::Store;

/// One frame of the epoch, ready to segment and measure.
#[derive(Debug)]
pub struct EpochFrame {
    pub file_name: String,
    pub camera: PinholeCamera,
    pub image: image::RgbImage,
    pub map: WorldMap,
}

/// The depth file of frame `file_name` under the ground-truth folder.
fn depth_path(ground_truth: &Path, file_name: &str) -> std::path::PathBuf {
    let stem = Path::new(file_name).file_stem().map_or_else(
        || file_name.to_string(),
        |s| s.to_string_lossy().into_owned(),
    );
    ground_truth.join("gt/depth").join(format!("{stem}.npy"))
}

/// Every frame of `asset`'s epoch on `date`, with world maps from the depth
/// files under `ground_truth` (a `twinvault synth` epoch folder).
pub fn load_frames(
    store: &Store,
    asset: &str,
    date: &str,
    ground_truth: Option<&Path>,
) -> anyhow::Result<Vec<EpochFrame>> {
    let (_, epoch) = store.epoch(asset, date)?;
    let Some(gt) = ground_truth else {
        anyhow::bail!(
            "epoch {date} of {asset}: no pixel→world coordinates (localization is not built yet: issue 5); \
             pass --ground-truth with the synth epoch folder that holds gt/depth/*.npy"
        );
    };
    let mut frames = Vec::with_capacity(epoch.images.len());
    for (i, r) in epoch.images.iter().enumerate() {
        let record: Image = store
            .objects()
            .get_record(&ObjectId::from_slice(&r.hash)?)?;
        let what = format!("epoch {date} image {i} ({})", record.file_name);
        let k = record.intrinsics.unwrap_or_default();
        let c2w = record
            .reference_pose
            .as_ref()
            .or(record.pose_prior.as_ref())
            .and_then(pose_matrix)
            .with_context(|| format!("{what}: has no pose"))?;
        let camera = PinholeCamera::from_intrinsics(&k, c2w);
        let blob = ObjectId::from_ref(record.blob.as_ref())?
            .with_context(|| format!("{what}: has no image blob"))?;
        let image = image::load_from_memory(&store.objects().get(&blob)?)
            .with_context(|| format!("{what}: does not decode"))?
            .to_rgb8();
        let path = depth_path(gt, &record.file_name);
        let bytes = std::fs::read(&path).with_context(|| {
            format!(
                "{what}: no pixel→world coordinates: {} cannot be read",
                path.display()
            )
        })?;
        let (_, _, depth) = twinvault_ingest::synth::read_npy_f32(&bytes)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let map = WorldMap::from_depth(&depth, &camera)
            .with_context(|| format!("{}: does not fit {what}", path.display()))?;
        frames.push(EpochFrame {
            file_name: record.file_name,
            camera,
            image,
            map,
        });
    }
    Ok(frames)
}

/// The components of the synthetic scene the ground truth belongs to, read
/// from its `scene.json` (one folder up); none when there is no such file.
pub fn scene_components(ground_truth: Option<&Path>) -> anyhow::Result<Vec<NamedBox>> {
    let Some(path) = ground_truth
        .and_then(Path::parent)
        .map(|p| p.join("scene.json"))
    else {
        return Ok(Vec::new());
    };
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(Vec::new());
    };
    let value: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not valid JSON", path.display()))?;
    let scene: twinvault_ingest::synth::Scene = value["config"]["scene"]
        .as_str()
        .unwrap_or("bridge")
        .parse()
        .map_err(|e: String| anyhow::anyhow!("{}: config.scene: {e}", path.display()))?;
    Ok(scene
        .component_boxes()
        .into_iter()
        .map(|(name, min, max)| NamedBox { name, min, max })
        .collect())
}
