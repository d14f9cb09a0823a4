//! `twinvault reconstruct` (train the initial twin of an epoch, with a progress
//! bar) and `twinvault render` (novel views of a version for given cameras).

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;
use twinvault_compute::field::PinholeCamera;
use twinvault_compute::inputs::{camera, encode_png};
use twinvault_compute::jobs::{
    JobReport, ReconstructJob, depth_png_mm, render_version, run_reconstruct,
};
use twinvault_compute::reconstruct::{ReconstructOptions, parse_bounds};
use twinvault_ingest::cameras::CameraFrame;
use twinvault_store::Store;

use crate::cli::{ReconstructArgs, RenderArgs};
use crate::output::Output;
use crate::progress::progress_bar;

/// The options the flags select, on top of the defaults.
fn options(args: &ReconstructArgs) -> anyhow::Result<ReconstructOptions> {
    let mut o = ReconstructOptions {
        frequency_enhancement: !args.no_freq,
        geometric_priors: !args.no_geo,
        saliency_sampling: !args.uniform_sampling,
        ..Default::default()
    };
    if let Some(seed) = args.seed {
        o.train.seed = seed;
    }
    if !(args.colour_tv.is_finite() && args.colour_tv >= 0.0) {
        anyhow::bail!("--colour-tv: {} is not a weight ≥ 0", args.colour_tv);
    }
    o.train.tv_colour = args.colour_tv;
    o.scale_iterations(args.iterations_scale)
        .map_err(|e| anyhow::anyhow!("--iterations-scale: {e}"))?;
    if let Some(rays) = args.rays_per_batch {
        o.set_rays_per_batch(rays)
            .map_err(|e| anyhow::anyhow!("--rays-per-batch: {e}"))?;
    }
    Ok(o)
}

fn bounds(args: &ReconstructArgs) -> anyhow::Result<Option<[[f64; 3]; 2]>> {
    args.bounds
        .as_deref()
        .map(parse_bounds)
        .transpose()
        .map_err(|e| anyhow::anyhow!("--bounds: {e}"))
}

pub(crate) fn reconstruct(
    store: &Store,
    args: &ReconstructArgs,
    actor: &str,
    out: Output,
) -> anyhow::Result<()> {
    let job = ReconstructJob {
        asset: &args.asset,
        epoch: &args.epoch,
        views: args.views,
        options: options(args)?,
        bounds: bounds(args)?,
        actor,
        cancel: None,
    };
    let bar = progress_bar(0, "loading the epoch");
    let report = run_reconstruct(store, &job, &mut |p| {
        bar.set_length(p.iterations as u64);
        bar.set_position(p.iteration as u64);
        bar.set_message(format!("{} mse {:.5}", p.stage, p.mse));
    });
    bar.finish_and_clear();
    out.emit(&report?, summary)
}

fn summary(r: &JobReport) -> String {
    let mut text = format!(
        "{} epoch {} of {} from {} views ({} voxels) -> {}{} in {:.1} s\n",
        if r.created {
            "reconstructed"
        } else {
            "already reconstructed"
        },
        r.epoch,
        r.asset,
        r.images.len(),
        r.voxels.map(|d| d.to_string()).join("x"),
        &r.version[..12],
        if r.mesh_tree.is_none() {
            " (no surface)"
        } else {
            ""
        },
        r.seconds
    );
    for m in &r.metrics {
        text.push_str(&format!("  {:<20} {} {}\n", m.name, m.value, m.unit));
    }
    text
}

/// What `render` wrote.
#[derive(Debug, Serialize)]
struct RenderReport {
    version: String,
    images: Vec<PathBuf>,
    depths: Vec<PathBuf>,
}

pub(crate) fn render(store: &Store, args: &RenderArgs, out: Output) -> anyhow::Result<()> {
    let path = if args.cameras.is_dir() {
        args.cameras.join("transforms.json")
    } else {
        args.cameras.clone()
    };
    let set = twinvault_ingest::cameras::transforms::read(&path)?;
    let cameras = set
        .frames
        .iter()
        .map(render_camera)
        .collect::<anyhow::Result<Vec<PinholeCamera>>>()?;
    let (id, views) = render_version(store, &args.asset, &args.version, &cameras)?;
    let depth_dir = args.out.join("depth");
    std::fs::create_dir_all(&depth_dir)
        .with_context(|| format!("creating {}", depth_dir.display()))?;
    let mut report = RenderReport {
        version: id.to_hex(),
        images: Vec::new(),
        depths: Vec::new(),
    };
    for (frame, view) in set.frames.iter().zip(&views) {
        let name = Path::new(&frame.file_name).with_extension("png");
        let image = args.out.join(&name);
        let depth = depth_dir.join(&name);
        write(
            &image,
            &encode_png(&view.image).map_err(anyhow::Error::msg)?,
        )?;
        write(&depth, &depth_png_mm(view)?)?;
        report.images.push(image);
        report.depths.push(depth);
    }
    out.emit(&report, |r| {
        format!(
            "{} views of {} -> {} (depth in mm: {})",
            r.images.len(),
            &r.version[..12],
            args.out.display(),
            depth_dir.display()
        )
    })
}

fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// The camera of a frame: the main file's pose; a size the file leaves out is
/// the image's, when the image is there.
fn render_camera(frame: &CameraFrame) -> anyhow::Result<PinholeCamera> {
    let mut frame = frame.clone();
    let where_ = format!("{} {}", frame.described_in.display(), frame.field);
    let (mut w, mut h) = (frame.intrinsics.width, frame.intrinsics.height);
    if w == 0 || h == 0 {
        let bytes = std::fs::read(&frame.image_path).with_context(|| {
            format!(
                "{where_}: no w and h given, and the image {} to take them from is unreadable",
                frame.image_path.display()
            )
        })?;
        let info = twinvault_ingest::images::inspect_image(&frame.image_path, &bytes)?;
        (w, h) = (info.width, info.height);
    }
    frame.complete(w, h)?;
    let pose = frame.reference_pose.unwrap_or(frame.pose);
    camera(&frame.intrinsics, &pose).map_err(|e| anyhow::anyhow!("{where_}: {e}"))
}
