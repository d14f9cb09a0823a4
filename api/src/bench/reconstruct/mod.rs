//! `twinvault bench reconstruct`: the seed's Table 1 on synthetic scenes —
//! Chamfer, F1 and held-out PSNR at 2, 3 and 5 views for the full method,
//! each ablation and the COLMAP peer — with the wall time and peak memory.

mod colmap;
mod scene;

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use twinvault_compute::field::PinholeCamera;
use twinvault_compute::freq::ImageF32;
use twinvault_compute::inputs::encode_png;
use twinvault_compute::metrics::{
    KdTree, chamfer_from_distances, f1_from_distances, psnr, sample_mesh_surface,
};
use twinvault_compute::reconstruct::{InputView, ReconstructOptions, reconstruct, render_view};
use twinvault_ingest::synth::Scene;

use crate::output::Output;
use scene::{BenchScene, in_some_frustum, synthesise, training_subset, views_seeing};

/// One method of the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    Full,
    NoFreq,
    NoGeo,
    UniformSampling,
    /// The peer: COLMAP's points triangulated with the known poses.
    Colmap,
}

impl Method {
    pub const ALL: [Method; 5] = [
        Method::Full,
        Method::NoFreq,
        Method::NoGeo,
        Method::UniformSampling,
        Method::Colmap,
    ];

    /// The project's reconstruction for this row (`None` for the peer).
    fn options(self) -> Option<ReconstructOptions> {
        let mut o = ReconstructOptions::default();
        match self {
            Method::Full => {}
            Method::NoFreq => o.frequency_enhancement = false,
            Method::NoGeo => o.geometric_priors = false,
            Method::UniformSampling => o.saliency_sampling = false,
            Method::Colmap => return None,
        }
        Some(o)
    }

    pub fn parse(s: &str) -> anyhow::Result<Self> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "--methods: unknown method {s:?} (full, no-freq, no-geo, uniform-sampling, colmap)"
                )
            })
    }

    fn name(self) -> &'static str {
        match self {
            Method::Full => "full",
            Method::NoFreq => "no-freq",
            Method::NoGeo => "no-geo",
            Method::UniformSampling => "uniform-sampling",
            Method::Colmap => "colmap",
        }
    }

    fn label(self) -> &'static str {
        match self {
            Method::Full => "full method",
            Method::NoFreq => "without frequency enhancement",
            Method::NoGeo => "without geometric constraints",
            Method::UniformSampling => "with uniform sampling",
            Method::Colmap => "COLMAP 3.8 (known poses)",
        }
    }
}

/// One cell group of Table 1.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub scene: &'static str,
    pub method: Method,
    pub views: usize,
    pub chamfer_m: f64,
    pub f1_10cm: f64,
    pub f1_5cm: f64,
    pub precision_10cm: f64,
    pub recall_10cm: f64,
    /// The recall a perfect reconstruction could reach: shares of the observed
    /// surface that at least one, and at least two, training views see
    /// (stereo needs two).
    pub observed_by_one_training_view: f64,
    pub observed_by_two_training_views: f64,
    /// Points scored: mesh samples every 2.5 cm, or the peer's points, inside
    /// the box and some route view.
    pub scored_points: usize,
    /// Mean over the held-out views (NaN, printed "–", for the peer).
    pub psnr_db: f64,
    /// Median |rendered − true| / true z-depth where the render is opaque.
    pub depth_rel_error: f64,
    /// Stereo depths the training views got, and the median |stereo − true| /
    /// true z-depth of those whose true point lies inside the box.
    pub stereo_matches: usize,
    pub stereo_rel_error: f64,
    pub seconds: f64,
    /// Peak resident memory of the process while this cell trained, MB.
    pub peak_mb: f64,
    pub mesh_triangles: usize,
}

/// Runs the table for `scenes`, at each of `view_counts`, for `methods`.
pub fn run(
    quick: bool,
    dir: Option<&Path>,
    scenes: &[Scene],
    view_counts: &[usize],
    methods: &[Method],
    out: Output,
) -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let root = dir.unwrap_or(tmp.path());
    let (w, h) = if quick { (160, 120) } else { (320, 240) };
    let peer = methods.contains(&Method::Colmap).then(colmap::colmap);
    let mut rows = Vec::new();
    let mut not_available = Vec::new();
    for &scene in scenes {
        let data = synthesise(scene, &root.join(scene.name()), w, h)?;
        for &n in view_counts {
            for &m in methods {
                let artefacts = root.join(format!("{}-{}-{n}views", scene.name(), m.name()));
                let row = match (m, &peer) {
                    (Method::Colmap, Some(Err(why))) => {
                        let line = format!("{} {n} views: COLMAP not available ({why})", data.name);
                        if !out.json {
                            println!("{line}");
                        }
                        not_available.push(line);
                        continue;
                    }
                    (Method::Colmap, Some(Ok(colmap))) => {
                        measure_colmap(&data, n, colmap, &artefacts)?
                    }
                    _ => measure(&data, n, m, quick, &artefacts)?,
                };
                if !out.json {
                    print_row(&row, m);
                }
                rows.push(row);
            }
        }
    }
    if out.json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({ "rows": rows, "not_available": not_available })
            )?
        );
    }
    Ok(())
}

fn print_row(row: &Row, m: Method) {
    // What a row does not have (the peer renders no views) prints as a dash.
    let or_dash = |v: f64, digits: usize| {
        if v.is_finite() {
            format!("{v:.digits$}")
        } else {
            "–".to_string()
        }
    };
    println!(
        "{:<7} {:<30} {} views  chamfer {:.3} m  F1@10cm {:.3} (P {:.3}, R {:.3} of at most {:.3}/{:.3} seen by 1/2 views)  F1@5cm {:.3}  PSNR {} dB  depth err {}  stereo {} matches, err {}  ({:.0} s, peak {} MB)",
        row.scene,
        m.label(),
        row.views,
        row.chamfer_m,
        row.f1_10cm,
        row.precision_10cm,
        row.recall_10cm,
        row.observed_by_one_training_view,
        row.observed_by_two_training_views,
        row.f1_5cm,
        or_dash(row.psnr_db, 2),
        or_dash(row.depth_rel_error, 3),
        row.stereo_matches,
        or_dash(row.stereo_rel_error, 3),
        row.seconds,
        or_dash(row.peak_mb, 0)
    );
}

/// Trains one cell and scores it; the mesh (GLB) and the first held-out view
/// (rendered beside the real one, PNG) are written under `artefacts`.
fn measure(
    data: &BenchScene,
    n: usize,
    method: Method,
    quick: bool,
    artefacts: &Path,
) -> anyhow::Result<Row> {
    let train_idx = training_subset(data.views.len(), n);
    let train: Vec<InputView> = train_idx.iter().map(|&i| data.views[i].clone()).collect();
    let mut options = method
        .options()
        .ok_or_else(|| anyhow::anyhow!("{} is not one of the project's methods", method.name()))?;
    options.train.bounds = data.roi;
    if quick {
        options.train.coarse.iterations /= 4;
        options.train.fine.iterations /= 4;
    }
    super::reset_peak();
    let start = Instant::now();
    let recon = reconstruct(&train, &options, None, &mut |p| {
        if p.iteration % 100 == 1 || p.iteration == p.iterations {
            eprintln!(
                "  {} {}/{} mse {:.5}",
                p.stage, p.iteration, p.iterations, p.mse
            );
        }
    })?;
    let seconds = start.elapsed().as_secs_f64();
    let peak_mb = super::peak_mb();
    let held_out: Vec<&InputView> = (0..data.views.len())
        .filter(|i| !train_idx.contains(i))
        .map(|i| &data.views[i])
        .collect();
    // Held-out views, or the training views when none is left out.
    let eval_idx: Vec<usize> = if held_out.is_empty() {
        train_idx.clone()
    } else {
        (0..data.views.len())
            .filter(|i| !train_idx.contains(i))
            .collect()
    };
    let depth_error = median_depth_error(data, &recon.trained, &eval_idx);
    let (stereo_matches, stereo_rel_error) =
        stereo_accuracy(data, &train_idx, &recon.stereo_depths);
    let renders: Vec<ImageF32> = held_out
        .iter()
        .map(|v| render_view(&recon.trained, &v.camera).image)
        .collect();
    let psnrs: Vec<f64> = renders
        .iter()
        .zip(&held_out)
        .map(|(r, v)| psnr(r, &v.image))
        .collect();
    std::fs::create_dir_all(artefacts)?;
    if !recon.mesh.triangles.is_empty() {
        twinvault_ingest::geometry::glb::write_glb(&recon.mesh, &artefacts.join("mesh.glb"))?;
    }
    if let (Some(r), Some(v)) = (renders.first(), held_out.first()) {
        let side = side_by_side(r, &v.image);
        std::fs::write(
            artefacts.join("held_out.png"),
            encode_png(&side).map_err(anyhow::Error::msg)?,
        )?;
    }
    let samples = sample_mesh_surface(&recon.mesh, 0.025, 0);
    Ok(Row {
        psnr_db: psnrs.iter().sum::<f64>() / psnrs.len().max(1) as f64,
        depth_rel_error: depth_error,
        stereo_matches,
        stereo_rel_error,
        seconds,
        peak_mb,
        mesh_triangles: recon.mesh.triangles.len(),
        ..score_geometry(data, &train_idx, method, &samples)
    })
}

/// COLMAP's points for one cell, scored like the mesh samples; its files
/// (images, database, sparse model as text) are kept under `artefacts`.
fn measure_colmap(
    data: &BenchScene,
    n: usize,
    colmap: &Path,
    artefacts: &Path,
) -> anyhow::Result<Row> {
    let train_idx = training_subset(data.views.len(), n);
    let train: Vec<&InputView> = train_idx.iter().map(|&i| &data.views[i]).collect();
    let start = Instant::now();
    let points = colmap::triangulate(colmap, &train, artefacts)?;
    Ok(Row {
        seconds: start.elapsed().as_secs_f64(),
        ..score_geometry(data, &train_idx, Method::Colmap, &points)
    })
}

/// Chamfer and F1 of `points` (inside the box and some route view) against
/// the truth; the rest of the row is left unmeasured (NaN, 0).
fn score_geometry(
    data: &BenchScene,
    train_idx: &[usize],
    method: Method,
    points: &[[f64; 3]],
) -> Row {
    let cameras: Vec<PinholeCamera> = data.views.iter().map(|v| v.camera).collect();
    let pred: Vec<[f64; 3]> = points
        .iter()
        .filter(|p| inside(p, &data.roi) && in_some_frustum(&cameras, **p))
        .copied()
        .collect();
    // Accuracy against the whole true surface (a correct guess at an unseen
    // face is not an error); completeness against the observed surface.
    let (pred_to_gt, gt_to_pred) = if pred.is_empty() {
        (Vec::new(), vec![f64::INFINITY; data.gt_observed.len()])
    } else {
        (
            KdTree::new(&data.gt_points).nearest_distances(&pred),
            KdTree::new(&pred).nearest_distances(&data.gt_observed),
        )
    };
    let (by_one, by_two) = training_coverage(data, train_idx);
    let f10 = f1_from_distances(&pred_to_gt, &gt_to_pred, 0.10);
    let f5 = f1_from_distances(&pred_to_gt, &gt_to_pred, 0.05);
    Row {
        scene: data.name,
        method,
        views: train_idx.len(),
        chamfer_m: chamfer_from_distances(&pred_to_gt, &gt_to_pred),
        f1_10cm: f10.f1,
        f1_5cm: f5.f1,
        precision_10cm: f10.precision,
        recall_10cm: f10.recall,
        observed_by_one_training_view: by_one,
        observed_by_two_training_views: by_two,
        scored_points: pred.len(),
        psnr_db: f64::NAN,
        depth_rel_error: f64::NAN,
        stereo_matches: 0,
        stereo_rel_error: f64::NAN,
        seconds: f64::NAN,
        peak_mb: f64::NAN,
        mesh_triangles: 0,
    }
}

/// The rendered view left, the real one right.
fn side_by_side(a: &ImageF32, b: &ImageF32) -> ImageF32 {
    let mut out = ImageF32::filled(a.width + b.width, a.height.max(b.height), 3, 0.0);
    for (img, x0) in [(a, 0), (b, a.width)] {
        for y in 0..img.height {
            for x in 0..img.width {
                for c in 0..3 {
                    let i = out.index(x0 + x, y, c);
                    out.data[i] = img.data[img.index(x, y, c)];
                }
            }
        }
    }
    out
}

fn median_depth_error(
    data: &BenchScene,
    trained: &twinvault_compute::field::TrainedField,
    views: &[usize],
) -> f64 {
    let mut errors = Vec::new();
    for &i in views {
        let cam = &data.views[i].camera;
        let r = render_view(trained, cam);
        for (p, gt) in data.depths[i].iter().enumerate() {
            if *gt <= 0.0 || r.opacity[p] < 0.5 {
                continue;
            }
            let ray = cam.ray(p % cam.width, p / cam.width);
            let cos = cam.depth_cosine(&ray);
            errors.push((f64::from(r.depth[p]) * cos - f64::from(*gt)).abs() / f64::from(*gt));
        }
    }
    if errors.is_empty() {
        f64::NAN
    } else {
        super::median(&mut errors)
    }
}

/// How many stereo depths the training views `train_idx` got, and their
/// median error against the true depth where the true point is in the box.
fn stereo_accuracy(
    data: &BenchScene,
    train_idx: &[usize],
    stereo_depths: &[Vec<(usize, f32)>],
) -> (usize, f64) {
    let mut errors = Vec::new();
    for (depths, &i) in stereo_depths.iter().zip(train_idx) {
        let cam = &data.views[i].camera;
        for &(p, distance) in depths {
            let gt = f64::from(data.depths[i][p]);
            let ray = cam.ray(p % cam.width, p / cam.width);
            let cos = cam.depth_cosine(&ray);
            let truth = twinvault_compute::field::point(&ray, (gt / cos) as f32).map(f64::from);
            if gt > 0.0 && inside(&truth, &data.roi) {
                errors.push((f64::from(distance) * cos - gt).abs() / gt);
            }
        }
    }
    let matches = stereo_depths.iter().map(Vec::len).sum();
    (matches, super::median(&mut errors))
}

/// Shares of the observed surface that at least one, and at least two, of the
/// training views see.
fn training_coverage(data: &BenchScene, train_idx: &[usize]) -> (f64, f64) {
    let counts: Vec<usize> = data
        .gt_observed
        .iter()
        .map(|p| views_seeing(&data.views, &data.depths, train_idx, *p))
        .collect();
    let share =
        |k: usize| counts.iter().filter(|&&c| c >= k).count() as f64 / counts.len().max(1) as f64;
    (share(1), share(2))
}

fn inside(p: &[f64; 3], roi: &[[f64; 3]; 2]) -> bool {
    (0..3).all(|k| p[k] >= roi[0][k] && p[k] <= roi[1][k])
}
