//! The reconstruction job: an epoch's images and cameras in, one new twin
//! version on `main` out, carrying the trained field (bricks), its surface
//! (tiles), the job that made it and its metrics. Same inputs and options,
//! same version hash.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::Serialize;
use twinvault_schema::record::{JobSpec, Metric, Parameter, TwinVersion};
use twinvault_schema::{Mesh, ObjectId};
use twinvault_store::tiles::write_mesh;
use twinvault_store::{NewVersion, RefKind, Store};

use super::epoch::{StartPose, load_epoch, reference_bounds};
use super::stored::{brick_size_for, write_field};
use crate::field::{TrainError, TrainProgress, TrainedField};
use crate::metrics::psnr;
use crate::reconstruct::{InputView, ReconstructOptions, reconstruct, render_view};
use crate::{CODE_VERSION, ComputeError, Result};

/// Mesh tiles are cubes of this edge, metres, as reference meshes are stored.
pub const MESH_TILE_M: f64 = 2.0;

/// Reference geometry's box is grown by this share of its largest side.
pub const BOUNDS_MARGIN: f64 = 0.05;

/// PSNR of a perfect fit is infinite; the stored metric stops here.
const MAX_PSNR_DB: f64 = 100.0;

/// One reconstruction to run.
#[derive(Clone, Debug)]
pub struct ReconstructJob<'a> {
    pub asset: &'a str,
    /// ISO 8601 date of the epoch.
    pub epoch: &'a str,
    /// How many frames, spread evenly over the epoch; all when `None`.
    pub views: Option<usize>,
    /// `train.bounds` is replaced by the bounds decided below.
    pub options: ReconstructOptions,
    /// The box to reconstruct; else the reference geometry's, grown a little.
    pub bounds: Option<[[f64; 3]; 2]>,
    pub actor: &'a str,
    /// Set by another thread to stop the job; checked between its stages and
    /// between training iterations, and nothing is stored once it is seen.
    pub cancel: Option<&'a AtomicBool>,
}

/// A stored metric, as reports print it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MetricValue {
    pub name: String,
    pub value: f64,
    pub unit: String,
}

impl From<&Metric> for MetricValue {
    fn from(m: &Metric) -> Self {
        Self {
            name: m.name.clone(),
            value: m.value,
            unit: m.unit.clone(),
        }
    }
}

/// What the job did.
#[derive(Clone, Debug, Serialize)]
pub struct JobReport {
    pub asset: String,
    pub epoch: String,
    pub version: String,
    /// False when `main` already was this very version (a replay).
    pub created: bool,
    pub field_tree: String,
    /// `None` when the field holds no surface at the extraction level.
    pub mesh_tree: Option<String>,
    pub images: Vec<String>,
    pub bounds: [[f64; 3]; 2],
    pub voxels: [usize; 3],
    pub metrics: Vec<MetricValue>,
    /// Wall time of training and scoring; reported, not stored (it would break
    /// the same-inputs-same-hash rule).
    pub seconds: f64,
}

/// Runs `job`: nothing is written unless training succeeds with a finite field.
pub fn run_reconstruct(
    store: &Store,
    job: &ReconstructJob<'_>,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<JobReport> {
    let asset = store.asset(job.asset)?;
    let epoch = load_epoch(store, job.asset, job.epoch, job.views, StartPose::Best)?;
    let bounds = match job.bounds {
        Some(b) => b,
        None => reference_bounds(store, job.asset, BOUNDS_MARGIN)?
            .ok_or_else(|| ComputeError::NoBounds(job.asset.to_string()))?,
    };
    let mut options = job.options.clone();
    options.train.bounds = bounds;
    let start = Instant::now();
    check_cancel(job.cancel)?;
    let recon =
        reconstruct(&epoch.views, &options, job.cancel, progress).map_err(
            |source| match source {
                TrainError::Cancelled => ComputeError::Cancelled,
                source => ComputeError::Train {
                    asset: job.asset.to_string(),
                    epoch: job.epoch.to_string(),
                    source,
                },
            },
        )?;
    check_finite(&recon.trained, &recon.mesh, job.epoch)?;
    let psnr_db = training_psnr(&recon.trained, &epoch.views);
    let seconds = start.elapsed().as_secs_f64();
    // The last point where stopping leaves nothing behind.
    check_cancel(job.cancel)?;

    let t = &recon.trained;
    let mesh = &recon.mesh;
    let metrics: Vec<Metric> = [
        ("line_prior_points", t.line_points as f64, ""),
        ("mesh_triangles", mesh.triangles.len() as f64, ""),
        ("mesh_vertices", mesh.positions.len() as f64, ""),
        ("occupied_fraction", t.occupied_fraction, ""),
        ("plane_prior_points", t.plane_points as f64, ""),
        ("train_mse", f64::from(t.final_mse), ""),
        ("train_psnr", psnr_db, "dB"),
        ("views", epoch.views.len() as f64, ""),
        ("voxels", t.field.grid.voxel_count() as f64, ""),
    ]
    .map(|(name, value, unit)| Metric {
        name: name.into(),
        value,
        unit: unit.into(),
    })
    .to_vec();

    let brick_size = brick_size_for(t.field.dims());
    let field_tree = write_field(store.objects(), t, brick_size)?;
    let mesh_tree = if mesh.triangles.is_empty() {
        None
    } else {
        Some(write_mesh(store.objects(), mesh, MESH_TILE_M)?.0)
    };
    let head = store.get_ref(job.asset, RefKind::Branch, "main")?;
    let head_version = head.map(|id| store.version(&id)).transpose()?;
    let inputs = std::iter::once(epoch.epoch_id)
        .chain(epoch.image_blobs.iter().copied())
        .map(|id| id.to_ref())
        .collect();
    let version = TwinVersion {
        asset_id: asset.id.clone(),
        parents: head.iter().map(ObjectId::to_ref).collect(),
        epoch: Some(epoch.epoch_id.to_ref()),
        field: Some(field_tree.to_ref()),
        mesh: mesh_tree.map(|m| m.to_ref()),
        // A survey scan stays the reference the twin is scored against.
        points: head_version.as_ref().and_then(|v| v.points.clone()),
        job: Some(JobSpec {
            kind: "reconstruct".into(),
            inputs,
            parameters: parameters(&options, job.views, brick_size),
            code_version: CODE_VERSION.into(),
            seed: options.train.seed,
        }),
        metrics: metrics.clone(),
        author: job.actor.to_string(),
        valid_time: epoch.valid_time,
        message: format!(
            "reconstruction of epoch {} from {} views",
            job.epoch,
            epoch.views.len()
        ),
        ..Default::default()
    };
    let replay = match (head, &head_version) {
        (Some(id), Some(h)) => {
            let mut same = version.clone();
            same.parents = h.parents.clone();
            (same == *h).then_some(id)
        }
        _ => None,
    };
    let (id, created) = match replay {
        Some(id) => (id, false),
        None => {
            let c = store.commit(NewVersion {
                asset: job.asset,
                version,
                branch: Some("main"),
                defects: None,
                actor: job.actor,
            })?;
            (c.id, c.created)
        }
    };
    Ok(JobReport {
        asset: job.asset.to_string(),
        epoch: job.epoch.to_string(),
        version: id.to_hex(),
        created,
        field_tree: field_tree.to_hex(),
        mesh_tree: mesh_tree.map(|m| m.to_hex()),
        images: epoch.file_names,
        bounds,
        voxels: t.field.dims(),
        metrics: metrics.iter().map(MetricValue::from).collect(),
        seconds,
    })
}

/// `Cancelled` once another thread has set `cancel`.
pub(crate) fn check_cancel(cancel: Option<&AtomicBool>) -> Result<()> {
    match cancel {
        Some(c) if c.load(Ordering::Relaxed) => Err(ComputeError::Cancelled),
        _ => Ok(()),
    }
}

/// Every option, by name, sorted: what replaying the job needs.
fn parameters(o: &ReconstructOptions, views: Option<usize>, brick_size: usize) -> Vec<Parameter> {
    let mut p: Vec<(&str, String)> = vec![
        ("brick_size", brick_size.to_string()),
        ("enhance", format!("{:?}", o.enhance)),
        ("frequency_enhancement", o.frequency_enhancement.to_string()),
        ("geometric_priors", o.geometric_priors.to_string()),
        ("mesh_tile_m", MESH_TILE_M.to_string()),
        ("saliency", format!("{:?}", o.saliency)),
        ("saliency_sampling", o.saliency_sampling.to_string()),
        ("stereo", format!("{:?}", o.stereo)),
        ("stereo_depth", o.stereo_depth.to_string()),
        ("surface_alpha", o.surface_alpha.to_string()),
        ("train", format!("{:?}", o.train)),
        ("views", views.map_or("all".into(), |n| n.to_string())),
    ];
    p.sort();
    p.into_iter()
        .map(|(name, value)| Parameter {
            name: name.into(),
            value,
        })
        .collect()
}

fn check_finite(t: &TrainedField, mesh: &Mesh, epoch: &str) -> Result<()> {
    let s = &t.settings;
    let field_ok = t
        .field
        .grid
        .data
        .iter()
        .chain(&t.background.data)
        .all(|v| v.is_finite())
        && [
            t.field.density_shift,
            s.step,
            s.near,
            s.min_transmittance,
            t.final_mse,
        ]
        .iter()
        .all(|v| v.is_finite());
    if !field_ok {
        return Err(ComputeError::NonFinite(format!(
            "the field trained on epoch {epoch}"
        )));
    }
    if !mesh
        .positions
        .iter()
        .chain(&mesh.normals)
        .flatten()
        .all(|v| v.is_finite())
    {
        return Err(ComputeError::NonFinite(format!(
            "the surface of the field trained on epoch {epoch}"
        )));
    }
    Ok(())
}

/// Mean PSNR of the field rendered from the training cameras.
fn training_psnr(t: &TrainedField, views: &[InputView]) -> f64 {
    let sum: f64 = views
        .iter()
        .map(|v| psnr(&render_view(t, &v.camera).image, &v.image).min(MAX_PSNR_DB))
        .sum();
    sum / views.len().max(1) as f64
}
