//! `twinvault export poses|coords|masks`: what `update` registered per image,
//! as files named after each image. Reads the store, never writes it.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;
use serde_json::{Map, json};
use twinvault_compute::freq::ImageF32;
use twinvault_compute::inputs::encode_png;
use twinvault_compute::jobs::{RegisteredVersion, VersionChoice};
use twinvault_compute::localize::ReferenceView;
use twinvault_ingest::cameras::transforms::{frame_json, write_document};
use twinvault_ingest::synth::npy_f32_shaped;
use twinvault_schema::ObjectId;
use twinvault_schema::camera::opencv_to_opengl;
use twinvault_schema::record::{Image, ImageRegistration};
use twinvault_store::Store;

use crate::cli::RegisteredExportArgs;
use crate::output::Output;
use crate::progress::progress_bar;

/// What an export wrote.
#[derive(Debug, Serialize)]
struct ExportReport {
    version: String,
    out: PathBuf,
    files: Vec<PathBuf>,
    /// coords only: per image, the share of pixels where the twin shows a surface.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    covered_fraction: Vec<f64>,
}

fn load(store: &Store, args: &RegisteredExportArgs) -> anyhow::Result<RegisteredVersion> {
    let choice = match (&args.epoch, &args.version) {
        (Some(date), _) => VersionChoice::Epoch(date),
        (None, rev) => VersionChoice::Rev(rev.as_deref().unwrap_or("main")),
    };
    Ok(RegisteredVersion::load(store, &args.asset, choice)?)
}

fn create_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("--out: cannot create {}", dir.display()))
}

fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// The stored image name, refused when it is not a plain file name (it
/// names files written into --out).
fn file_name(r: &ImageRegistration) -> anyhow::Result<&str> {
    let name = r.file_name.as_str();
    let plain = Path::new(name).file_name().is_some_and(|n| n == name);
    anyhow::ensure!(
        plain,
        "registration of image {name:?}: its file name is not a plain file name"
    );
    Ok(name)
}

/// The file in `dir` named after `r`'s image, extension replaced by `ext`.
fn named(dir: &Path, r: &ImageRegistration, ext: &str) -> anyhow::Result<PathBuf> {
    Ok(dir.join(Path::new(file_name(r)?).with_extension(ext)))
}

fn summary(what: &str) -> impl FnOnce(&ExportReport) -> String + '_ {
    move |r| {
        format!(
            "{} {what} of {} -> {}",
            r.files.len(),
            &r.version[..12],
            r.out.display()
        )
    }
}

pub(crate) fn poses(store: &Store, args: &RegisteredExportArgs, out: Output) -> anyhow::Result<()> {
    let reg = load(store, args)?;
    let cameras = reg.cameras()?;
    let priors = reg.priors()?;
    let dir = args
        .out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let images = dir.join("images");
    create_dir(&images)?;
    let mut frames = Vec::new();
    let mut files = Vec::new();
    for ((r, camera), prior) in reg.version.registrations.iter().zip(&cameras).zip(&priors) {
        let name = file_name(r)?;
        // The reader looks each image up beside the JSON: the files go with it.
        let record = ObjectId::from_ref(r.image.as_ref())?
            .ok_or_else(|| anyhow::anyhow!("registration of {name} names no image"))?;
        let image: Image = store.objects().get_record(&record)?;
        let blob = ObjectId::from_ref(image.blob.as_ref())?
            .ok_or_else(|| anyhow::anyhow!("image {name} has no file"))?;
        let path = images.join(name);
        write(&path, &store.objects().get(&blob)?)?;
        files.push(path);
        let k = r.intrinsics.unwrap_or_default();
        let mut frame = frame_json(name, &k, &camera.c2w);
        frame.insert(
            "prior_transform_matrix".into(),
            json!(opencv_to_opengl(prior)),
        );
        frame.insert(
            "registration".into(),
            json!({
                "matches": r.matches,
                "inliers": r.inliers,
                "reprojection_rms_px": r.reprojection_rms_px,
                "model_rms_m": r.model_rms_m,
                "iterations": r.iterations,
                "mean_confidence": r.mean_confidence,
            }),
        );
        frames.push(frame);
    }
    let mut document = Map::new();
    document.insert(
        "twinvault".into(),
        json!({ "asset": reg.asset, "version": reg.id.to_hex() }),
    );
    write_document(&args.out, frames, document)?;
    files.insert(0, args.out.clone());
    let report = ExportReport {
        version: reg.id.to_hex(),
        out: args.out.clone(),
        files,
        covered_fraction: Vec::new(),
    };
    out.emit(&report, |r| {
        format!(
            "refined poses of {} images of {} -> {} (images in {})",
            r.files.len() - 1,
            &r.version[..12],
            r.out.display(),
            images.display()
        )
    })
}

pub(crate) fn coords(
    store: &Store,
    args: &RegisteredExportArgs,
    out: Output,
) -> anyhow::Result<()> {
    let reg = load(store, args)?;
    create_dir(&args.out)?;
    let n = reg.version.registrations.len();
    let bar = progress_bar(n as u64, "rendering X̂ from the parent twin");
    let views = reg.scene_coordinates(store, &mut |done, _| bar.set_position(done as u64));
    bar.finish_and_clear();
    let mut report = ExportReport {
        version: reg.id.to_hex(),
        out: args.out.clone(),
        files: Vec::new(),
        covered_fraction: Vec::new(),
    };
    for (r, view) in reg.version.registrations.iter().zip(&views?) {
        let (w, h) = (view.camera.width, view.camera.height);
        let xyz: Vec<f32> = view
            .coords
            .iter()
            .flat_map(|p| p.unwrap_or([f32::NAN; 3]))
            .collect();
        let npy = named(&args.out, r, "npy")?;
        write(&npy, &npy_f32_shaped(&xyz, &[h, w, 3]))?;
        let png = named(&args.out, r, "png")?;
        write(
            &png,
            &encode_png(&false_colour(view)).map_err(anyhow::Error::msg)?,
        )?;
        let covered = view.coords.iter().filter(|p| p.is_some()).count();
        report
            .covered_fraction
            .push(covered as f64 / (w * h).max(1) as f64);
        report.files.extend([npy, png]);
    }
    out.emit(&report, summary("X̂ files (.npy and .png)"))
}

/// X, Y and Z as red, green and blue, each stretched over the image's own
/// range so that the surface's layout shows; black where the twin shows nothing.
fn false_colour(view: &ReferenceView) -> ImageF32 {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in view.coords.iter().flatten() {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let data = view
        .coords
        .iter()
        .flat_map(|p| match p {
            Some(p) => std::array::from_fn(|k| (p[k] - lo[k]) / (hi[k] - lo[k]).max(1e-6)),
            None => [0.0; 3],
        })
        .collect();
    ImageF32 {
        width: view.camera.width,
        height: view.camera.height,
        channels: 3,
        data,
    }
}

pub(crate) fn masks(store: &Store, args: &RegisteredExportArgs, out: Output) -> anyhow::Result<()> {
    let reg = load(store, args)?;
    let masks = reg.masks(store)?;
    create_dir(&args.out)?;
    let mut report = ExportReport {
        version: reg.id.to_hex(),
        out: args.out.clone(),
        files: Vec::new(),
        covered_fraction: Vec::new(),
    };
    for (r, png) in reg.version.registrations.iter().zip(&masks) {
        let path = named(&args.out, r, "png")?;
        write(&path, png)?;
        report.files.push(path);
    }
    out.emit(&report, summary("change masks"))
}
