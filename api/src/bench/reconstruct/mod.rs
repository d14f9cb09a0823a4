//! `twinvault bench reconstruct`: the seed's Table 1 on synthetic scenes —
//! Chamfer, F1 and held-out PSNR at 2, 3 and 5 views for the full method,
//! each ablation and the COLMAP peer — with the wall time and peak memory —
//! and held-out PSNR on the real `lego` at 8 views.

mod colmap;
mod lego;
mod scene;
mod score;

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use twinvault_compute::freq::ImageF32;
use twinvault_compute::inputs::encode_png;
use twinvault_compute::metrics::{psnr, sample_mesh_surface};
use twinvault_compute::reconstruct::{
    InputView, ReconstructOptions, RenderedView, reconstruct, render_view,
};
use twinvault_ingest::synth::Scene;

use crate::output::Output;
use scene::{BenchScene, synthesise, training_subset};
use score::{median_depth_error, score_geometry, stereo_accuracy};

/// The colour TV weight of the `colour-tv` row: the best F1@10cm of 0.03,
/// 0.1, 0.3, 1 and 10 on the full-size 5-view bridge.
pub const COLOUR_TV: f32 = 0.3;

/// One method of the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    Full,
    NoFreq,
    NoGeo,
    UniformSampling,
    /// The full method with total variation on the voxel colours
    /// (`TrainConfig::tv_colour`, off by default): not one of the seed's rows.
    ColourTv,
    /// The peer: COLMAP's points triangulated with the known poses.
    Colmap,
}

impl Method {
    pub const ALL: [Method; 6] = [
        Method::Full,
        Method::NoFreq,
        Method::NoGeo,
        Method::UniformSampling,
        Method::ColourTv,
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
            Method::ColourTv => o.train.tv_colour = COLOUR_TV,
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
                    "--methods: unknown method {s:?} (full, no-freq, no-geo, uniform-sampling, colour-tv, colmap)"
                )
            })
    }

    fn name(self) -> &'static str {
        match self {
            Method::Full => "full",
            Method::NoFreq => "no-freq",
            Method::NoGeo => "no-geo",
            Method::UniformSampling => "uniform-sampling",
            Method::ColourTv => "colour-tv",
            Method::Colmap => "colmap",
        }
    }

    fn label(self) -> &'static str {
        match self {
            Method::Full => "full method",
            Method::NoFreq => "without frequency enhancement",
            Method::NoGeo => "without geometric constraints",
            Method::UniformSampling => "with uniform sampling",
            Method::ColourTv => "full, with colour TV 0.3",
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

/// A scene of the table: synthetic, with its true geometry, or the real lego.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableScene {
    Synthetic(Scene),
    Lego,
}

impl std::str::FromStr for TableScene {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "lego" {
            return Ok(Self::Lego);
        }
        s.parse()
            .map(Self::Synthetic)
            .map_err(|e: String| format!("{e}, or lego (../shared/data/lego)"))
    }
}

/// What one run of the table measures.
#[derive(Clone, Debug)]
pub struct Table {
    /// 160×120 images (lego: halved) and a quarter of the iterations.
    pub quick: bool,
    /// Multiplies the project's training iterations.
    pub iterations_scale: f64,
    pub scenes: Vec<TableScene>,
    pub view_counts: Vec<usize>,
    pub methods: Vec<Method>,
}

/// Runs the table: each scene at each view count (lego: at its 8 views,
/// without the peer), for each method.
pub fn run(table: &Table, dir: Option<&Path>, out: Output) -> anyhow::Result<()> {
    let Table {
        quick,
        scenes,
        view_counts,
        methods,
        ..
    } = table;
    let quick = *quick;
    let tmp = tempfile::tempdir()?;
    let root = dir.unwrap_or(tmp.path());
    let (w, h) = if quick { (160, 120) } else { (320, 240) };
    let peer = methods.contains(&Method::Colmap).then(colmap::colmap);
    let mut rows = Vec::new();
    let mut not_available = Vec::new();
    let emit = |row: Row, rows: &mut Vec<Row>| {
        if !out.json {
            print_row(&row);
        }
        rows.push(row);
    };
    for &scene in scenes.iter() {
        let scene = match scene {
            TableScene::Synthetic(s) => s,
            TableScene::Lego => {
                let data = lego::load(&lego::data_dir(), quick)?;
                for &m in methods.iter() {
                    if m == Method::Colmap {
                        not_available.push(
                            "lego: COLMAP not scored (the data set has no true surface)".into(),
                        );
                        continue;
                    }
                    let artefacts = root.join(format!("lego-{}", m.name()));
                    emit(lego::measure(&data, m, table, &artefacts)?, &mut rows);
                }
                continue;
            }
        };
        let data = synthesise(scene, &root.join(scene.name()), w, h)?;
        for &n in view_counts.iter() {
            for &m in methods.iter() {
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
                    _ => measure(&data, n, m, table, &artefacts)?,
                };
                emit(row, &mut rows);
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

fn print_row(row: &Row) {
    // What a row does not have (the peer renders no views, lego has no true
    // surface) prints as a dash.
    let or_dash = |v: f64, digits: usize| {
        if v.is_finite() {
            format!("{v:.digits$}")
        } else {
            "–".to_string()
        }
    };
    println!(
        "{:<7} {:<30} {} views  chamfer {} m  F1@10cm {} (P {}, R {} of at most {}/{} seen by 1/2 views)  F1@5cm {}  PSNR {} dB  depth err {}  stereo {} matches, err {}  ({:.0} s, peak {} MB)",
        row.scene,
        row.method.label(),
        row.views,
        or_dash(row.chamfer_m, 3),
        or_dash(row.f1_10cm, 3),
        or_dash(row.precision_10cm, 3),
        or_dash(row.recall_10cm, 3),
        or_dash(row.observed_by_one_training_view, 3),
        or_dash(row.observed_by_two_training_views, 3),
        or_dash(row.f1_5cm, 3),
        or_dash(row.psnr_db, 2),
        or_dash(row.depth_rel_error, 3),
        row.stereo_matches,
        or_dash(row.stereo_rel_error, 3),
        row.seconds,
        or_dash(row.peak_mb, 0)
    );
}

/// A trained cell: the reconstruction, its cost and its held-out PSNR.
pub(super) struct TrainedCell {
    recon: twinvault_compute::reconstruct::Reconstruction,
    seconds: f64,
    peak_mb: f64,
    psnr_db: f64,
}

/// Trains `method` on `train` inside `roi` (the background fixed at a known
/// `background`, or learned from grey when `None`) and renders `held_out`
/// (the training views when empty) for PSNR; the mesh (GLB) and each
/// held-out view (`held_out_K.png`: the render, the real view and the
/// rendered opacity, where grey is fog) are written under `artefacts`.
pub(super) fn train_cell(
    train: &[InputView],
    held_out: &[&InputView],
    (roi, background): ([[f64; 3]; 2], Option<[f32; 3]>),
    method: Method,
    table: &Table,
    artefacts: &Path,
) -> anyhow::Result<TrainedCell> {
    let mut options = method
        .options()
        .ok_or_else(|| anyhow::anyhow!("{} is not one of the project's methods", method.name()))?;
    options.train.bounds = roi;
    options.train.background_init = background;
    options.train.background_fixed = background.is_some();
    if table.quick {
        options.train.coarse.iterations /= 4;
        options.train.fine.iterations /= 4;
    }
    options
        .scale_iterations(table.iterations_scale)
        .map_err(|e| anyhow::anyhow!("--iterations-scale: {e}"))?;
    super::reset_peak();
    let start = Instant::now();
    let recon = reconstruct(train, &options, None, &mut |p| {
        if p.iteration % 100 == 1 || p.iteration == p.iterations {
            eprintln!(
                "  {} {}/{} mse {:.5}",
                p.stage, p.iteration, p.iterations, p.mse
            );
        }
    })?;
    let seconds = start.elapsed().as_secs_f64();
    let peak_mb = super::peak_mb();
    let scored: Vec<&InputView> = if held_out.is_empty() {
        train.iter().collect()
    } else {
        held_out.to_vec()
    };
    let renders: Vec<RenderedView> = scored
        .iter()
        .map(|v| render_view(&recon.trained, &v.camera))
        .collect();
    let psnrs: Vec<f64> = renders
        .iter()
        .zip(&scored)
        .map(|(r, v)| psnr(&r.image, &v.image))
        .collect();
    std::fs::create_dir_all(artefacts)?;
    if !recon.mesh.triangles.is_empty() {
        twinvault_ingest::geometry::glb::write_glb(&recon.mesh, &artefacts.join("mesh.glb"))?;
    }
    for (k, (r, v)) in renders.iter().zip(&scored).enumerate() {
        let opacity = grey_rgb(r.image.width, r.image.height, &r.opacity);
        let panels = side_by_side(&[&r.image, &v.image, &opacity]);
        std::fs::write(
            artefacts.join(format!("held_out_{k}.png")),
            encode_png(&panels).map_err(anyhow::Error::msg)?,
        )?;
    }
    Ok(TrainedCell {
        psnr_db: psnrs.iter().sum::<f64>() / psnrs.len().max(1) as f64,
        recon,
        seconds,
        peak_mb,
    })
}

/// Trains one cell of a synthetic scene and scores it against the truth.
fn measure(
    data: &BenchScene,
    n: usize,
    method: Method,
    table: &Table,
    artefacts: &Path,
) -> anyhow::Result<Row> {
    let train_idx = training_subset(data.views.len(), n);
    let train: Vec<InputView> = train_idx.iter().map(|&i| data.views[i].clone()).collect();
    let held_out_idx: Vec<usize> = (0..data.views.len())
        .filter(|i| !train_idx.contains(i))
        .collect();
    let held_out: Vec<&InputView> = held_out_idx.iter().map(|&i| &data.views[i]).collect();
    let cell = train_cell(
        &train,
        &held_out,
        (data.roi, None),
        method,
        table,
        artefacts,
    )?;
    // Held-out views, or the training views when none is left out.
    let eval_idx = if held_out_idx.is_empty() {
        &train_idx
    } else {
        &held_out_idx
    };
    let depth_error = median_depth_error(data, &cell.recon.trained, eval_idx);
    let (stereo_matches, stereo_rel_error) =
        stereo_accuracy(data, &train_idx, &cell.recon.stereo_depths);
    let samples = sample_mesh_surface(&cell.recon.mesh, 0.025, 0);
    Ok(Row {
        psnr_db: cell.psnr_db,
        depth_rel_error: depth_error,
        stereo_matches,
        stereo_rel_error,
        seconds: cell.seconds,
        peak_mb: cell.peak_mb,
        mesh_triangles: cell.recon.mesh.triangles.len(),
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

/// `images` left to right, each at its own width.
fn side_by_side(images: &[&ImageF32]) -> ImageF32 {
    let width = images.iter().map(|i| i.width).sum();
    let height = images.iter().map(|i| i.height).max().unwrap_or(0);
    let mut out = ImageF32::filled(width, height, 3, 0.0);
    let mut x0 = 0;
    for img in images {
        for y in 0..img.height {
            for x in 0..img.width {
                for c in 0..3 {
                    let i = out.index(x0 + x, y, c);
                    out.data[i] = img.data[img.index(x, y, c)];
                }
            }
        }
        x0 += img.width;
    }
    out
}

/// A row-major map in [0, 1] as a grey RGB image.
fn grey_rgb(width: usize, height: usize, values: &[f32]) -> ImageF32 {
    let mut out = ImageF32::filled(width, height, 3, 0.0);
    for (px, v) in out.data.chunks_exact_mut(3).zip(values) {
        px.fill(v.clamp(0.0, 1.0));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panels_sit_left_to_right_and_opacity_is_grey() {
        let red = ImageF32 {
            width: 2,
            height: 1,
            channels: 3,
            data: vec![1.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        };
        let opacity = grey_rgb(1, 2, &[0.25, 1.5]);
        let out = side_by_side(&[&red, &opacity]);
        assert_eq!((out.width, out.height), (3, 2));
        assert_eq!(
            &out.data[out.index(1, 0, 0)..out.index(2, 0, 0)],
            [1.0, 0.0, 0.0]
        );
        assert_eq!(&out.data[out.index(2, 0, 0)..][..3], [0.25; 3]);
        // Opacity clamps to white; below the shorter panel stays black.
        assert_eq!(&out.data[out.index(2, 1, 0)..][..3], [1.0; 3]);
        assert_eq!(&out.data[out.index(0, 1, 0)..][..3], [0.0; 3]);
    }
}
