//! What a job reads from the store: an epoch's images and cameras, and the box
//! to reconstruct, taken from the asset's reference geometry when not given.

use twinvault_schema::ObjectId;
use twinvault_schema::camera::pose_matrix;
use twinvault_schema::record::{Epoch, Image, MeshTree, PointSet, TwinVersion, Vec3};
use twinvault_store::{RefKind, Store};

use crate::freq::ImageF32;
use crate::inputs::{camera, decode_rgb};
use crate::reconstruct::InputView;
use crate::{ComputeError, Result};

/// The frames of an epoch a job trains on.
#[derive(Debug)]
pub struct EpochViews {
    pub epoch_id: ObjectId,
    /// Unix seconds of the epoch's date: the version's valid time.
    pub valid_time: i64,
    /// The chosen frames' Image records, in frame order.
    pub image_records: Vec<ObjectId>,
    /// Content hashes of the chosen image files, in frame order.
    pub image_blobs: Vec<ObjectId>,
    pub file_names: Vec<String>,
    pub views: Vec<InputView>,
}

/// Which of an image's poses a job starts from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartPose {
    /// The survey-grade reference pose where one was given, else the prior:
    /// the best camera known, what a reconstruction trains on.
    Best,
    /// The GPS/IMU-like prior: what localization must refine, never the
    /// reference it is scored against.
    Prior,
}

/// Indices of `n` frames spread evenly over `total`, first and last included.
pub fn spread(total: usize, n: usize) -> Vec<usize> {
    if n <= 1 {
        return vec![total / 2];
    }
    (0..n)
        .map(|i| (i * (total - 1) + (n - 1) / 2) / (n - 1))
        .collect()
}

/// Loads `views` frames (all when `None`) of `asset`'s epoch on `date`, each
/// at the pose `start` picks.
pub fn load_epoch(
    store: &Store,
    asset: &str,
    date: &str,
    views: Option<usize>,
    start: StartPose,
) -> Result<EpochViews> {
    let (epoch_id, epoch) = store.epoch(asset, date)?;
    let valid_time =
        twinvault_schema::time::date_to_unix(twinvault_schema::time::parse_date(date)?);
    let total = epoch.images.len();
    if total == 0 {
        return Err(ComputeError::invalid(
            format!("epoch {date} of {asset:?}"),
            "has no images",
        ));
    }
    let chosen = match views {
        None => (0..total).collect(),
        Some(n) if n == 0 || n > total => {
            return Err(ComputeError::invalid(
                "--views",
                format!("{n} views asked of epoch {date}, which has {total} frames"),
            ));
        }
        Some(n) => spread(total, n),
    };
    let mut out = EpochViews {
        epoch_id,
        valid_time,
        image_records: Vec::new(),
        image_blobs: Vec::new(),
        file_names: Vec::new(),
        views: Vec::new(),
    };
    for i in chosen {
        let what = format!("epoch {date} image {i}");
        let id = ObjectId::from_slice(&epoch.images[i].hash)?;
        let (image, blob, decoded) = decode_image(store, &id, &what)?;
        let bad = |field: &str, reason: String| {
            ComputeError::invalid(format!("{what} ({}) {field}", image.file_name), reason)
        };
        let k = image.intrinsics.unwrap_or_default();
        let reference = image
            .reference_pose
            .as_ref()
            .filter(|_| start == StartPose::Best);
        let pose = reference
            .or(image.pose_prior.as_ref())
            .or(image.reference_pose.as_ref())
            .and_then(pose_matrix)
            .ok_or_else(|| bad("pose", "has neither a reference pose nor a prior".into()))?;
        let camera = camera(&k, &pose).map_err(|e| bad("camera", e))?;
        out.image_records.push(id);
        out.image_blobs.push(blob);
        out.file_names.push(image.file_name.clone());
        out.views.push(InputView {
            camera,
            image: decoded,
        });
    }
    Ok(out)
}

/// Image record `id`, the hash of its file and its pixels, checked against
/// its intrinsics; errors name `what`.
fn decode_image(store: &Store, id: &ObjectId, what: &str) -> Result<(Image, ObjectId, ImageF32)> {
    let image: Image = store.objects().get_record(id)?;
    let blob = ObjectId::from_ref(image.blob.as_ref())?
        .ok_or_else(|| ComputeError::invalid(what, "has no image file"))?;
    let bad = |field: &str, reason: String| {
        ComputeError::invalid(format!("{what} ({}) {field}", image.file_name), reason)
    };
    let decoded = decode_rgb(&store.objects().get(&blob)?).map_err(|e| bad("file", e))?;
    let k = image.intrinsics.unwrap_or_default();
    if (k.width as usize, k.height as usize) != (decoded.width, decoded.height) {
        return Err(bad(
            "intrinsics",
            format!(
                "{}x{} but the file is {}x{}",
                k.width, k.height, decoded.width, decoded.height
            ),
        ));
    }
    Ok((image, blob, decoded))
}

/// The photographs a later epoch registers against: the frames with a
/// survey-grade reference pose of the epoch that `version`'s lineage was
/// reconstructed from. Updates are followed back to it, since registering
/// against an update's own registered images would carry each epoch's pose
/// error into the next, and over a concession's decades the errors add up.
/// Empty when the lineage starts from no epoch (an imported twin).
pub fn reference_photographs(store: &Store, version: &TwinVersion) -> Result<Vec<InputView>> {
    let mut root = version.clone();
    while !root.registrations.is_empty() {
        let Some(parent) = ObjectId::from_ref(root.parents.first())? else {
            return Ok(Vec::new());
        };
        root = store.version(&parent)?;
    }
    let mut out = Vec::new();
    let Some(epoch_id) = ObjectId::from_ref(root.epoch.as_ref())? else {
        return Ok(out);
    };
    let epoch: Epoch = store.objects().get_record(&epoch_id)?;
    for (i, r) in epoch.images.iter().enumerate() {
        let what = format!("epoch {} image {i}", epoch.date);
        let (image, _, decoded) = decode_image(store, &ObjectId::from_slice(&r.hash)?, &what)?;
        let Some(pose) = image.reference_pose.as_ref().and_then(pose_matrix) else {
            continue;
        };
        let k = image.intrinsics.unwrap_or_default();
        let camera = camera(&k, &pose).map_err(|e| ComputeError::invalid(&what, e))?;
        out.push(InputView {
            camera,
            image: decoded,
        });
    }
    Ok(out)
}

/// The box of the newest reference geometry on `main` (a version no job made,
/// holding a mesh or a point cloud), grown by `margin` of its largest side.
pub fn reference_bounds(store: &Store, asset: &str, margin: f64) -> Result<Option<[[f64; 3]; 2]>> {
    if store.get_ref(asset, RefKind::Branch, "main")?.is_none() {
        return Ok(None);
    }
    for (_, v) in store.log(asset, "main", usize::MAX)? {
        if v.job.is_some() {
            continue;
        }
        let boxed = if let Some(mesh) = ObjectId::from_ref(v.mesh.as_ref())? {
            let tree: MeshTree = store.objects().get_record(&mesh)?;
            tree.bounds.and_then(|b| Some([xyz(b.min?), xyz(b.max?)]))
        } else if let Some(points) = ObjectId::from_ref(v.points.as_ref())? {
            let set: PointSet = store.objects().get_record(&points)?;
            point_box(&set.positions)
        } else {
            None
        };
        let Some([lo, hi]) =
            boxed.filter(|[lo, hi]| (0..3).all(|k| lo[k].is_finite() && hi[k] >= lo[k]))
        else {
            continue;
        };
        // The margin also gives a flat reference (a deck plane) some thickness.
        let pad = margin * (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
        if pad > 0.0 {
            return Ok(Some([lo.map(|v| v - pad), hi.map(|v| v + pad)]));
        }
    }
    Ok(None)
}

fn xyz(v: Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn point_box(positions: &[f64]) -> Option<[[f64; 3]; 2]> {
    let mut b = [[f64::INFINITY; 3], [f64::NEG_INFINITY; 3]];
    for p in positions.chunks_exact(3) {
        for k in 0..3 {
            b[0][k] = b[0][k].min(p[k]);
            b[1][k] = b[1][k].max(p[k]);
        }
    }
    (!positions.is_empty()).then_some(b)
}
