//! The update job: a new epoch's images against the twin on `main` → change
//! masks → the field re-fitted where they say the structure changed → its
//! surface → one new version whose field and mesh trees share every untouched
//! brick and tile with the parent, and what registration found per image
//! (in the order of the change masks). Same inputs and options, same version
//! hash.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde::Serialize;
use twinvault_schema::record::MeshTree;
use twinvault_schema::record::{ChangeMask, FieldTree, JobSpec, Metric, Parameter, TwinVersion};
use twinvault_schema::{Mesh, ObjectId};
use twinvault_store::bricks::changed_bricks;
use twinvault_store::tiles::{changed_tiles, read_mesh, write_mesh};
use twinvault_store::{NewVersion, RefKind, Store};

use super::epoch::{EpochViews, StartPose, load_epoch, reference_photographs};
use super::reconstruct::{MESH_TILE_M, MetricValue, check_cancel};
use super::registration::{photographed_twin_view, registration_record, twin_view};
use super::stored::{read_field, stored_brick_size, write_field};
use crate::field::{TrainError, TrainProgress};
use crate::freq::EnhanceConfig;
use crate::fusion::{FusionConfig, fuse};
use crate::inputs::encode_mask_png;
use crate::localize::{LocalizeConfig, PhotographChoice, localize};
use crate::reconstruct::{InputView, ReconstructOptions, prepare_views, surface};
use crate::update::{EvidenceConfig, UpdateConfig, UpdateView, gather_evidence, local_update};
use crate::{CODE_VERSION, ComputeError, Result};

/// Everything the update depends on.
#[derive(Clone, Debug, PartialEq)]
pub struct UpdateOptions {
    pub localize: LocalizeConfig,
    /// The update goes ahead with the images that registered when they are
    /// at least this share of the epoch's (one frame blurred or occluded
    /// does not hold back the rest); else it fails on the first that did not.
    pub min_registered_share: f64,
    /// Register each image against the twin coloured through the nearest of
    /// the photographs the parent was made from (`None`: its render alone,
    /// which fails where the field is still fog).
    pub photographs: Option<PhotographChoice>,
    pub fusion: FusionConfig,
    pub enhance: EnhanceConfig,
    pub evidence: EvidenceConfig,
    pub update: UpdateConfig,
    /// Opacity over one voxel at which the surface is extracted.
    pub surface_alpha: f32,
}

impl Default for UpdateOptions {
    fn default() -> Self {
        Self {
            localize: LocalizeConfig::default(),
            min_registered_share: 0.5,
            photographs: Some(PhotographChoice::default()),
            fusion: FusionConfig::default(),
            enhance: EnhanceConfig::default(),
            evidence: EvidenceConfig::default(),
            update: UpdateConfig::default(),
            surface_alpha: 0.5,
        }
    }
}

/// One update to run.
#[derive(Clone, Debug)]
pub struct UpdateJob<'a> {
    pub asset: &'a str,
    /// ISO 8601 date of the new epoch.
    pub epoch: &'a str,
    /// How many frames, spread evenly over the epoch; all when `None`.
    pub views: Option<usize>,
    pub options: UpdateOptions,
    pub actor: &'a str,
    /// Set by another thread to stop the job; nothing is stored once it is seen.
    pub cancel: Option<&'a AtomicBool>,
}

/// What the job did.
#[derive(Clone, Debug, Serialize)]
pub struct UpdateReport {
    pub asset: String,
    pub epoch: String,
    pub parent: String,
    pub version: String,
    /// False when `main` already was this very version (a replay).
    pub created: bool,
    pub field_tree: String,
    pub mesh_tree: Option<String>,
    /// The registered images, in the order of the masks.
    pub images: Vec<String>,
    /// The images that did not register, each with the figure that failed;
    /// the update used the others.
    pub unregistered: Vec<String>,
    /// Per registered image: the share of its pixels the change mask holds.
    pub changed_fraction: Vec<f64>,
    pub trainable_bricks: usize,
    pub total_bricks: usize,
    /// Bricks whose bytes differ from the parent's: the new brick objects.
    pub new_bricks: usize,
    /// Mesh tiles that differ from the parent's.
    pub changed_tiles: usize,
    pub metrics: Vec<MetricValue>,
    /// Wall time; reported, not stored.
    pub seconds: f64,
}

/// Runs `job`; nothing is written unless every stage succeeds.
pub fn run_update(
    store: &Store,
    job: &UpdateJob<'_>,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<UpdateReport> {
    let asset = store.asset(job.asset)?;
    let head = store
        .get_ref(job.asset, RefKind::Branch, "main")?
        .ok_or_else(|| {
            ComputeError::invalid(
                format!("asset {:?}", job.asset),
                "has no version on main to update",
            )
        })?;
    let parent_version = store.version(&head)?;
    let no_twin = || {
        ComputeError::invalid(
            format!("version {} of {:?}", head.short(), job.asset),
            "has no field: reconstruct an epoch before updating",
        )
    };
    let parent_tree = ObjectId::from_ref(parent_version.field.as_ref())?.ok_or_else(no_twin)?;
    let parent = read_field(store.objects(), &parent_tree)?;
    let epoch = load_epoch(store, job.asset, job.epoch, job.views, StartPose::Prior)?;
    // Trainable bricks must be the stored ones, whatever size the parent's
    // tree was written in, for the child to share every untouched brick.
    let mut options = job.options.clone();
    options.update.brick_size = stored_brick_size(store.objects(), &parent_tree)?;
    let o = &options;
    let images: Vec<_> = epoch.image_blobs.iter().map(|id| id.to_ref()).collect();
    if let Some(report) = replay(&parent_version, &head, &epoch, &images, o, job)? {
        return Ok(report);
    }
    let start = Instant::now();
    check_cancel(job.cancel)?;

    let prep = ReconstructOptions {
        enhance: o.enhance,
        saliency_sampling: false,
        stereo_depth: false,
        ..ReconstructOptions::default()
    };
    let photographs = match o.photographs {
        Some(_) => reference_photographs(store, &parent_version)?,
        None => Vec::new(),
    };
    let mut inputs = Vec::with_capacity(epoch.views.len());
    let mut names = Vec::with_capacity(epoch.views.len());
    let mut registrations = Vec::with_capacity(epoch.views.len());
    let mut failures = Vec::new();
    let frames = epoch.file_names.iter().zip(&epoch.image_records);
    for (i, (view, (name, record))) in epoch.views.iter().zip(frames).enumerate() {
        progress(TrainProgress {
            stage: "localize",
            iteration: i,
            iterations: epoch.views.len(),
            mse: 0.0,
        });
        check_cancel(job.cancel)?;
        let twin = |camera: &crate::field::PinholeCamera| match &o.photographs {
            Some(choice) => photographed_twin_view(
                &parent,
                &photographs,
                choice,
                camera,
                o.evidence.min_opacity,
            ),
            None => twin_view(&parent, camera, o.evidence.min_opacity),
        };
        let found = match localize(&view.image, &view.camera, &twin, &o.localize) {
            Ok(found) => found,
            Err(source) => {
                failures.push((name.clone(), source));
                continue;
            }
        };
        registrations.push(registration_record(
            record,
            name,
            &view.camera,
            &found,
            o.evidence.min_opacity,
        ));
        names.push(name.clone());
        inputs.push(InputView {
            camera: found.camera,
            image: view.image.clone(),
        });
    }
    let needed = ((o.min_registered_share * epoch.views.len() as f64).ceil() as usize).max(1);
    if inputs.len() < needed {
        let (image, source) = failures.swap_remove(0);
        return Err(ComputeError::NotRegistered {
            epoch: job.epoch.to_string(),
            image,
            registered: inputs.len(),
            images: epoch.views.len(),
            source,
        });
    }
    let views = prepare_views(&inputs, &prep);
    progress(TrainProgress {
        stage: "evidence",
        iteration: 0,
        iterations: views.len(),
        mse: 0.0,
    });
    let evidence = gather_evidence(&parent, &views, &o.evidence);
    check_cancel(job.cancel)?;
    let update_views: Vec<UpdateView> = views
        .iter()
        .zip(&evidence)
        .map(|(v, e)| UpdateView::from_evidence(v, e, o.evidence.min_opacity))
        .collect();
    let fit = local_update(&parent, &update_views, &o.update, job.cancel, progress).map_err(
        |source| match source {
            TrainError::Cancelled => ComputeError::Cancelled,
            source => ComputeError::Update {
                asset: job.asset.to_string(),
                epoch: job.epoch.to_string(),
                source,
            },
        },
    )?;
    let updated = surface(&fit.trained.field, o.surface_alpha);
    check_finite(&updated, job.epoch)?;
    let parent_mesh = ObjectId::from_ref(parent_version.mesh.as_ref())?
        .map(|id| read_mesh(store.objects(), &id))
        .transpose()?;
    // Screened Poisson stitches the re-fitted surface into the parent's, so
    // only the tiles the change touched are rewritten.
    let (mesh, seam) = match &parent_mesh {
        Some(old) => {
            let mut cfg = o.fusion.clone();
            cfg.poisson.voxel_size = cfg
                .poisson
                .voxel_size
                .max(0.5 * f64::from(fit.trained.field.voxel_size()));
            let fused = fuse(old, &updated, &fit.trainable_boxes(), &cfg)?;
            let seam = [
                fused.seam_gap_max_m,
                fused.seam_normal_jump_deg,
                fused.uncovered_m2,
            ];
            (fused.mesh, Some(seam))
        }
        None => (updated, None),
    };
    let seconds = start.elapsed().as_secs_f64();
    check_cancel(job.cancel)?;

    let field_tree = write_field(store.objects(), &fit.trained, o.update.brick_size)?;
    let (old_tree, new_tree): (FieldTree, FieldTree) = (
        store.objects().get_record(&parent_tree)?,
        store.objects().get_record(&field_tree)?,
    );
    let new_bricks =
        changed_bricks(&old_tree, &new_tree).map_or(new_tree.bricks.len(), |c| c.len());
    let mesh_tree = if mesh.triangles.is_empty() {
        None
    } else {
        Some(write_mesh(store.objects(), &mesh, MESH_TILE_M)?)
    };
    let parent_tiles: Option<MeshTree> = ObjectId::from_ref(parent_version.mesh.as_ref())?
        .map(|id| store.objects().get_record(&id))
        .transpose()?;
    let tiles_changed = match (&parent_tiles, &mesh_tree) {
        (Some(a), Some((_, b))) => changed_tiles(a, b).len(),
        (None, Some((_, b))) => b.tiles.len(),
        (Some(a), None) => a.tiles.len(),
        (None, None) => 0,
    };
    let mut masks = Vec::with_capacity(evidence.len());
    let mut changed_fraction = Vec::with_capacity(evidence.len());
    for ((v, e), name) in views.iter().zip(&evidence).zip(&names) {
        let c = &v.camera;
        let png = encode_mask_png(&e.change.mask, c.width, c.height)
            .map_err(|r| ComputeError::invalid("change mask", r))?;
        // The record the schema and fsck expect, naming its image; the PNG beside it.
        let record = ChangeMask {
            image_file: name.clone(),
            width: c.width as u32,
            height: c.height as u32,
            png: Some(store.objects().put(&png)?.to_ref()),
        };
        masks.push(store.objects().put_record(&record)?);
        let set = e.change.mask.iter().filter(|m| **m).count();
        changed_fraction.push(set as f64 / e.change.mask.len().max(1) as f64);
    }
    let mean_changed = changed_fraction.iter().sum::<f64>() / changed_fraction.len().max(1) as f64;
    let matches: usize = evidence.iter().map(|e| e.matches.len()).sum();
    let inliers: u32 = registrations.iter().map(|r| r.inliers).sum();
    let rms = registrations
        .iter()
        .map(|r| r.reprojection_rms_px)
        .fold(0.0, f64::max);
    let metrics: Vec<Metric> = [
        ("carved_voxels", fit.carved_voxels as f64, ""),
        ("changed_fraction", mean_changed, ""),
        ("local_iterations", fit.iterations as f64, ""),
        ("local_mse", f64::from(fit.trained.final_mse), ""),
        ("localize_inliers", f64::from(inliers), ""),
        ("localize_max_rms", rms, "px"),
        ("matches", matches as f64, ""),
        ("mesh_tiles_changed", tiles_changed as f64, ""),
        ("new_bricks", new_bricks as f64, ""),
        ("seam_gap_max", seam.map_or(0.0, |s| s[0]), "m"),
        ("seam_normal_jump", seam.map_or(0.0, |s| s[1]), "deg"),
        ("seam_uncovered", seam.map_or(0.0, |s| s[2]), "m2"),
        ("total_bricks", new_tree.bricks.len() as f64, ""),
        ("trainable_bricks", fit.trainable_brick_count() as f64, ""),
        ("unregistered_images", failures.len() as f64, ""),
        ("views", views.len() as f64, ""),
        ("window_rays", fit.window_rays as f64, ""),
    ]
    .map(|(name, value, unit)| Metric {
        name: name.into(),
        value,
        unit: unit.into(),
    })
    .to_vec();
    let inputs = [head.to_ref(), epoch.epoch_id.to_ref()]
        .into_iter()
        .chain(images)
        .collect();
    let version = TwinVersion {
        asset_id: asset.id.clone(),
        parents: vec![head.to_ref()],
        epoch: Some(epoch.epoch_id.to_ref()),
        field: Some(field_tree.to_ref()),
        mesh: mesh_tree.as_ref().map(|(id, _)| id.to_ref()),
        change_masks: masks.iter().map(ObjectId::to_ref).collect(),
        registrations,
        points: parent_version.points.clone(),
        job: Some(JobSpec {
            kind: "update".into(),
            inputs,
            parameters: parameters(o, job.views),
            code_version: CODE_VERSION.into(),
            seed: o.update.refine.seed,
        }),
        metrics: metrics.clone(),
        author: job.actor.to_string(),
        valid_time: epoch.valid_time,
        message: format!(
            "update with epoch {}: {} of {} bricks re-fitted",
            job.epoch,
            fit.trainable_brick_count(),
            new_tree.bricks.len()
        ),
        ..Default::default()
    };
    let c = store.commit(NewVersion {
        asset: job.asset,
        version,
        branch: Some("main"),
        defects: None,
        actor: job.actor,
    })?;
    Ok(UpdateReport {
        asset: job.asset.to_string(),
        epoch: job.epoch.to_string(),
        parent: head.to_hex(),
        version: c.id.to_hex(),
        created: c.created,
        field_tree: field_tree.to_hex(),
        mesh_tree: mesh_tree.map(|(m, _)| m.to_hex()),
        images: names,
        unregistered: failures
            .iter()
            .map(|(name, why)| format!("{name}: {why}"))
            .collect(),
        changed_fraction,
        trainable_bricks: fit.trainable_brick_count(),
        total_bricks: new_tree.bricks.len(),
        new_bricks,
        changed_tiles: tiles_changed,
        metrics: metrics.iter().map(MetricValue::from).collect(),
        seconds,
    })
}

/// When `main` already is this epoch's update with these options and images,
/// running it again would re-fit the twin to what it already holds: the
/// existing version is reported instead.
fn replay(
    head_version: &TwinVersion,
    head: &ObjectId,
    epoch: &EpochViews,
    images: &[twinvault_schema::record::ObjectRef],
    o: &UpdateOptions,
    job: &UpdateJob<'_>,
) -> Result<Option<UpdateReport>> {
    let Some(spec) = head_version.job.as_ref() else {
        return Ok(None);
    };
    let same = spec.kind == "update"
        && head_version.epoch == Some(epoch.epoch_id.to_ref())
        && spec.parameters == parameters(o, job.views)
        && spec.inputs.get(2..) == Some(images);
    if !same {
        return Ok(None);
    }
    let registered: Vec<String> = head_version
        .registrations
        .iter()
        .map(|r| r.file_name.clone())
        .collect();
    let metric = |name: &str| {
        head_version
            .metrics
            .iter()
            .find(|m| m.name == name)
            .map_or(0, |m| m.value as usize)
    };
    let hex = |r: &Option<twinvault_schema::record::ObjectRef>| -> Result<Option<String>> {
        Ok(ObjectId::from_ref(r.as_ref())?.map(|id| id.to_hex()))
    };
    Ok(Some(UpdateReport {
        asset: job.asset.to_string(),
        epoch: job.epoch.to_string(),
        parent: hex(&head_version.parents.first().cloned())?.unwrap_or_default(),
        version: head.to_hex(),
        created: false,
        field_tree: hex(&head_version.field)?.unwrap_or_default(),
        mesh_tree: hex(&head_version.mesh)?,
        images: registered.clone(),
        unregistered: epoch
            .file_names
            .iter()
            .filter(|n| !registered.contains(n))
            .map(|n| format!("{n}: not registered"))
            .collect(),
        changed_fraction: Vec::new(),
        trainable_bricks: metric("trainable_bricks"),
        total_bricks: metric("total_bricks"),
        new_bricks: metric("new_bricks"),
        changed_tiles: metric("mesh_tiles_changed"),
        metrics: head_version.metrics.iter().map(MetricValue::from).collect(),
        seconds: 0.0,
    }))
}

fn check_finite(mesh: &Mesh, epoch: &str) -> Result<()> {
    if mesh
        .positions
        .iter()
        .chain(&mesh.normals)
        .flatten()
        .all(|v| v.is_finite())
    {
        Ok(())
    } else {
        Err(ComputeError::NonFinite(format!(
            "the surface updated with epoch {epoch}"
        )))
    }
}

/// Every option, by name, sorted: what replaying the job needs.
fn parameters(o: &UpdateOptions, views: Option<usize>) -> Vec<Parameter> {
    let mut p: Vec<(&str, String)> = vec![
        ("brick_size", o.update.brick_size.to_string()),
        ("enhance", format!("{:?}", o.enhance)),
        ("evidence", format!("{:?}", o.evidence)),
        ("fusion", format!("{:?}", o.fusion)),
        ("localize", format!("{:?}", o.localize)),
        ("mesh_tile_m", MESH_TILE_M.to_string()),
        ("min_registered_share", o.min_registered_share.to_string()),
        ("photographs", format!("{:?}", o.photographs)),
        ("surface_alpha", o.surface_alpha.to_string()),
        ("update", format!("{:?}", o.update)),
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
