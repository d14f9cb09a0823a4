//! The demo's pipeline stages on a synthetic bridge of their own: synthesise
//! four epochs, ingest them, reconstruct the first, update the twin with each
//! later one (an epoch the coarse demo twin cannot register is said and
//! skipped), diagnose every epoch, and export the twin as GLB. Each stage says
//! on stderr what it did.

use std::path::{Path, PathBuf};

use serde::Serialize;
use twinvault_compute::ComputeError;
use twinvault_compute::jobs::{
    ReconstructJob, UpdateJob, UpdateOptions, run_reconstruct, run_update,
};
use twinvault_compute::reconstruct::ReconstructOptions;
use twinvault_diagnose::report::ReportBackend;
use twinvault_ingest::epoch::ingest_epoch;
use twinvault_ingest::synth::{Scene, SynthConfig, epoch_dir_name, write_scene};
use twinvault_schema::ObjectId;
use twinvault_schema::record::{AssetKind, Component, ComponentKind};
use twinvault_store::Store;

use crate::diagnosis::{DiagnoseReport, DiagnoseRequest, diagnose_epoch};

pub const PIPELINE_ASSET: &str = "river-bridge";
const ACTOR: &str = "concessionaire";
/// The synthetic epochs' months and the inspection dates they stand for.
const EPOCHS: [(u32, &str); 4] = [
    (0, "2027-01-15"),
    (3, "2027-04-15"),
    (6, "2027-07-15"),
    (12, "2028-01-15"),
];
/// The bridge and some air around it, metres (`twinvault reconstruct --bounds`).
const BOUNDS: [[f64; 3]; 2] = [[-11.5, -8.0, -1.0], [11.5, 8.0, 7.0]];

/// What the pipeline stages did.
#[derive(Debug, Clone, Serialize)]
pub struct PipelineSummary {
    pub asset: String,
    pub synth: PathBuf,
    pub reconstructed_version: String,
    pub reconstruct_seconds: f64,
    /// Per later epoch: what its update did, or why it was not registered.
    pub updates: Vec<String>,
    pub diagnoses: Vec<DiagnoseReport>,
    /// None when the reconstruction found no surface (too coarse a field).
    pub glb: Option<PathBuf>,
    pub glb_triangles: usize,
}

/// The close-ups' pixel footprint on the surface, mm: `bench diagnose`'s, and
/// coarser for the quick run (a test's seconds).
const CLOSEUP_FOOTPRINT_MM: f64 = 0.4;
const QUICK_CLOSEUP_FOOTPRINT_MM: f64 = 0.6;

fn synth_config(quick: bool) -> SynthConfig {
    let (width, height, views, closeups) = if quick {
        (96, 72, 3, 1)
    } else {
        (200, 150, 5, 2)
    };
    SynthConfig {
        scene: Scene::Bridge,
        seed: 1,
        views,
        closeups,
        epochs: EPOCHS.iter().map(|e| e.0).collect(),
        width,
        height,
        point_spacing: 0.2,
        // Close-ups at an inspection camera's footprint: the route views'
        // pixels are centimetres, and no segmenter tells a crack from an edge there.
        closeup_footprint_mm: Some(if quick {
            QUICK_CLOSEUP_FOOTPRINT_MM
        } else {
            CLOSEUP_FOOTPRINT_MM
        }),
    }
}

/// Reduced training: the demo's budget is minutes on two cores, a test's seconds.
fn reconstruct_options(quick: bool) -> anyhow::Result<ReconstructOptions> {
    let mut o = ReconstructOptions::default();
    let (scale, rays, coarse, fine) = if quick {
        (0.02, 256, 0.8, 0.5)
    } else {
        (0.15, 1024, 0.4, 0.25)
    };
    o.scale_iterations(scale).map_err(anyhow::Error::msg)?;
    o.set_rays_per_batch(rays).map_err(anyhow::Error::msg)?;
    o.train.coarse.voxel_size = coarse;
    o.train.fine.voxel_size = fine;
    Ok(o)
}

/// The update of one later epoch, with the demo's reduced fit.
fn update_job(date: &'static str, quick: bool) -> UpdateJob<'static> {
    let mut options = UpdateOptions::default();
    let stage = &mut options.update.refine.stage;
    (stage.iterations, stage.rays_per_batch) = if quick { (5, 256) } else { (60, 1024) };
    UpdateJob {
        asset: PIPELINE_ASSET,
        epoch: date,
        views: None,
        options,
        actor: ACTOR,
        cancel: None,
    }
}

/// The synthetic bridge's components as the asset records them (AASHTO elements).
fn components() -> Vec<Component> {
    let element = |id: &str| match id {
        "deck" => "12",
        "pier_cap" => "234",
        id if id.starts_with("abutment") => "215",
        _ => "110",
    };
    Scene::Bridge
        .component_boxes()
        .into_iter()
        .map(|(id, min, max)| Component {
            element_code: element(&id).into(),
            kind: ComponentKind::Planar as i32,
            material: "reinforced concrete".into(),
            replacement_cost: "250000".into(),
            currency: "EUR".into(),
            name: id.replace('_', " "),
            // The box's largest face: the surface an inspection sees.
            quantity_m2: {
                let d: Vec<f64> = (0..3).map(|k| max[k] - min[k]).collect();
                (d[0] * d[1]).max(d[0] * d[2]).max(d[1] * d[2])
            },
            id,
        })
        .collect()
}

/// Runs the stages into `store`, writing files under `dir`.
pub fn run_pipeline(
    store: &Store,
    dir: &Path,
    quick: bool,
    say: &mut dyn FnMut(String),
) -> anyhow::Result<PipelineSummary> {
    let synth = dir.join("synth");
    let config = synth_config(quick);
    let s = write_scene(&config, &synth, &mut |_| {})?;
    say(format!(
        "stage synth: bridge, {} epochs of {} images at {}x{} -> {}",
        s.epochs.len(),
        config.views + config.closeups,
        config.width,
        config.height,
        synth.display()
    ));
    let mut asset = store.create_asset(
        PIPELINE_ASSET,
        AssetKind::Bridge,
        "River bridge (synthetic)",
        ACTOR,
    )?;
    asset.components = components();
    store.update_asset(&asset, ACTOR)?;
    for (month, date) in EPOCHS {
        let r = ingest_epoch(
            store,
            PIPELINE_ASSET,
            date,
            &synth.join(epoch_dir_name(month)),
            ACTOR,
            &mut |_, _| {},
        )?;
        say(format!(
            "stage ingest: epoch {date}: {} frames, {} new images",
            r.frames, r.new_images
        ));
    }
    let job = ReconstructJob {
        asset: PIPELINE_ASSET,
        epoch: EPOCHS[0].1,
        views: None,
        options: reconstruct_options(quick)?,
        bounds: Some(BOUNDS),
        actor: ACTOR,
        cancel: None,
    };
    let rec = run_reconstruct(store, &job, &mut |_| {})?;
    say(format!(
        "stage reconstruct: epoch {} from {} views, {} voxels, {:.1} s -> version {}",
        rec.epoch,
        rec.images.len(),
        rec.voxels.map(|d| d.to_string()).join("x"),
        rec.seconds,
        &rec.version[..12]
    ));
    let mut updates = Vec::new();
    for (_, date) in &EPOCHS[1..] {
        let line = match run_update(store, &update_job(date, quick), &mut |_| {}) {
            Ok(u) => format!(
                "epoch {date}: {} of {} images registered, {:.2} % of pixels changed, {} of {} bricks re-fitted, {} mesh tiles rewritten, {:.1} s -> version {}",
                u.images.len(),
                u.images.len() + u.unregistered.len(),
                100.0 * u.changed_fraction.iter().sum::<f64>()
                    / u.changed_fraction.len().max(1) as f64,
                u.trainable_bricks,
                u.total_bricks,
                u.changed_tiles,
                u.seconds,
                &u.version[..12]
            ),
            // A coarse demo twin may not register every epoch: said, and the next tried.
            Err(e @ ComputeError::NotRegistered { .. }) => {
                let why = std::error::Error::source(&e)
                    .map(|s| s.to_string())
                    .unwrap_or_default();
                format!("epoch {date}: {e}: {why}")
            }
            Err(e) => return Err(e.into()),
        };
        say(format!("stage update: {line}"));
        updates.push(line);
    }
    let backend = ReportBackend::Grounded;
    let reports = dir.join("diagnosis");
    let mut diagnoses = Vec::new();
    for (month, date) in EPOCHS {
        let gt = synth.join(epoch_dir_name(month));
        let req = DiagnoseRequest {
            asset: PIPELINE_ASSET,
            epoch: date,
            ground_truth: Some(&gt),
            backend: &backend,
            segmenter: twinvault_diagnose::segment::Backend::Classical,
            knowledge: crate::knowledge::KnowledgeBackend::Bm25,
            out: &reports,
            actor: ACTOR,
        };
        let d = diagnose_epoch(store, &req, &mut |_, _, _| {})?;
        say(format!(
            "stage diagnose: epoch {date}: {} defects ({} new) -> {}",
            d.defects.len(),
            d.defects
                .iter()
                .filter(|x| x.state == twinvault_diagnose::track::TrackState::New)
                .count(),
            d.html.display()
        ));
        diagnoses.push(d);
    }
    let glb = export_glb(store, &dir.join("twin.glb"))?;
    let glb_triangles = glb.as_ref().map_or(0, |g| g.1);
    let glb = glb.map(|g| g.0);
    match &glb {
        Some(path) => say(format!(
            "stage twin: {glb_triangles} triangles -> {}",
            path.display()
        )),
        None => say("stage twin: the reconstruction found no surface; no GLB written".into()),
    }
    Ok(PipelineSummary {
        asset: PIPELINE_ASSET.into(),
        synth,
        reconstructed_version: rec.version,
        reconstruct_seconds: rec.seconds,
        updates,
        diagnoses,
        glb,
        glb_triangles,
    })
}

/// Main's mesh as GLB (what `twinvault export mesh` writes); None without one.
fn export_glb(store: &Store, path: &Path) -> anyhow::Result<Option<(PathBuf, usize)>> {
    let id = store.resolve(PIPELINE_ASSET, "main")?;
    let v = store.version(&id)?;
    let Some(tree) = ObjectId::from_ref(v.mesh.as_ref())? else {
        return Ok(None);
    };
    let mesh = twinvault_store::tiles::read_mesh(store.objects(), &tree)?;
    twinvault_ingest::geometry::glb::write_glb(&mesh, path)?;
    Ok(Some((path.to_path_buf(), mesh.triangles.len())))
}
