//! Ingesting an inspection epoch: every image and camera is read and checked
//! first, and only then is anything written, so a bad file anywhere leaves the
//! store exactly as it was.

use std::path::Path;

use serde::Serialize;
use twinvault_schema::ObjectId;
use twinvault_schema::camera::pose_record;
use twinvault_schema::record::{Epoch, Image};
use twinvault_store::Store;

use crate::cameras::{CameraFrame, read_camera_set};
use crate::geometry::checks::read_file;
use crate::images::{ImageInfo, inspect_image};
use crate::{IngestError, Result};

/// What `ingest_epoch` did.
#[derive(Debug, Clone, Serialize)]
pub struct EpochReport {
    pub asset: String,
    pub date: String,
    pub epoch_id: String,
    pub format: String,
    pub frames: usize,
    /// Image files not already in the store (the same bytes are one object).
    pub new_images: usize,
    pub image_bytes: u64,
    pub sparse_points: usize,
}

/// Progress through an ingest: `done` of `total` steps (each image is checked,
/// then written).
pub type Progress<'a> = &'a mut dyn FnMut(usize, usize);

struct Checked {
    frame: CameraFrame,
    info: ImageInfo,
    id: ObjectId,
}

/// Ingests the camera model at `path` (a `transforms.json` file or folder, or a
/// COLMAP text folder) as the epoch of `asset` on `date`.
pub fn ingest_epoch(
    store: &Store,
    asset: &str,
    date: &str,
    path: &Path,
    actor: &str,
    progress: Progress<'_>,
) -> Result<EpochReport> {
    store.asset(asset)?;
    twinvault_schema::time::parse_date(date)
        .map_err(|e| IngestError::invalid(Path::new("--date"), "date", e.to_string()))?;
    if store.epoch(asset, date).is_ok() {
        return Err(IngestError::invalid(
            path,
            "--date",
            format!("asset {asset:?} already has an epoch on {date}; epochs are immutable"),
        ));
    }
    let set = read_camera_set(path)?;
    let total = 2 * set.frames.len();
    let mut checked = Vec::with_capacity(set.frames.len());
    for (i, mut frame) in set.frames.into_iter().enumerate() {
        let bytes = read_file(&frame.image_path)?;
        let info = inspect_image(&frame.image_path, &bytes)?;
        frame.complete(info.width, info.height)?;
        checked.push(Checked {
            id: ObjectId::of(&bytes),
            frame,
            info,
        });
        progress(i + 1, total);
    }

    // Everything is valid: write. Images are read again rather than held, so an
    // epoch of thousands of photographs does not have to fit in memory.
    let mut images = Vec::with_capacity(checked.len());
    let (mut new_images, mut image_bytes) = (0, 0);
    for (i, c) in checked.iter().enumerate() {
        let bytes = read_file(&c.frame.image_path)?;
        if ObjectId::of(&bytes) != c.id {
            return Err(IngestError::invalid(
                &c.frame.image_path,
                "image",
                "changed while being ingested",
            ));
        }
        if !store.objects().contains(&c.id)? {
            new_images += 1;
        }
        image_bytes += bytes.len() as u64;
        store.objects().put(&bytes)?;
        let record = Image {
            blob: Some(c.id.to_ref()),
            file_name: c.frame.file_name.clone(),
            intrinsics: Some(c.frame.intrinsics),
            pose_prior: Some(pose_record(&c.frame.pose)),
            reference_pose: c.frame.reference_pose.as_ref().map(pose_record),
            captured_at: c.info.captured_at.unwrap_or(0),
            media_type: c.info.media_type.to_string(),
            ..Default::default()
        };
        images.push(store.objects().put_record(&record)?.to_ref());
        progress(checked.len() + i + 1, total);
    }
    let epoch = Epoch {
        date: date.to_string(),
        images,
        source: set.format.to_string(),
        ..Default::default()
    };
    let id = store.add_epoch(asset, &epoch, actor)?;
    Ok(EpochReport {
        asset: asset.to_string(),
        date: date.to_string(),
        epoch_id: id.to_hex(),
        format: set.format.to_string(),
        frames: checked.len(),
        new_images,
        image_bytes,
        sparse_points: set.points.as_ref().map_or(0, |p| p.len()),
    })
}

/// The frames of a stored epoch, as a camera set describes them (the image path
/// is the stored file name), for writing `transforms.json` back out.
pub fn epoch_frames(store: &Store, asset: &str, date: &str) -> Result<Vec<CameraFrame>> {
    let (_, epoch) = store.epoch(asset, date)?;
    let mut frames = Vec::with_capacity(epoch.images.len());
    for (i, r) in epoch.images.iter().enumerate() {
        let id = ObjectId::from_slice(&r.hash).map_err(twinvault_store::StoreError::from)?;
        let image: Image = store.objects().get_record(&id)?;
        let field = format!("epoch {date} image {i}");
        let pose = |p: Option<&twinvault_schema::record::Pose>| {
            p.and_then(twinvault_schema::camera::pose_matrix)
        };
        frames.push(CameraFrame {
            image_path: image.file_name.clone().into(),
            file_name: image.file_name.clone(),
            intrinsics: image.intrinsics.unwrap_or_default(),
            angle_x: None,
            angle_y: None,
            pose: pose(image.pose_prior.as_ref()).ok_or_else(|| {
                IngestError::invalid(Path::new(asset), &field, "has no pose prior")
            })?,
            reference_pose: pose(image.reference_pose.as_ref()),
            described_in: asset.into(),
            field,
        });
    }
    Ok(frames)
}
