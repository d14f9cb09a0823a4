//! `twinvault bench update`: the seed's §3.2–3.3 figures on synthetic scenes
//! over epochs 0 → 3 → 6 → 12. Localization per branch (Table 2, Figure 5),
//! change masks per κ and for a fixed threshold (Figure 6), the twin followed
//! epoch to epoch by local updates, and Table 3: local updates of 5, 15 and
//! 30 % of each image against a full retrain on the same epoch.

mod change;
mod data;
mod localization;
mod parent;
mod peer;
mod table3;

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use twinvault_compute::field::TrainedField;
use twinvault_compute::jobs::stored::brick_size_for;
use twinvault_compute::localize::{Branch, LocalizeConfig};
use twinvault_compute::reconstruct::{InputView, ReconstructOptions, prepare_views};
use twinvault_compute::update::{
    EvidenceConfig, UpdateConfig, UpdateView, gather_evidence, local_update,
};
use twinvault_ingest::synth::Scene;

use crate::output::Output;
use change::{ChangeRow, EvidenceCoverage, sweep};
use data::{EpochData, synthesise};
use localization::{LocalizationRow, Reference, localize_epoch};
use parent::parent_twin;
use peer::{localize_epoch_opencv, opencv_python};
use table3::{Table3Row, table3};

/// One epoch's local update in the chain 0 → 3 → 6 → 12.
#[derive(Debug, Serialize)]
pub struct ChainRow {
    pub month: u32,
    pub changed_fraction: f64,
    pub trainable_bricks: usize,
    pub total_bricks: usize,
    pub new_bytes_ratio: f64,
    pub seconds: f64,
}

#[derive(Debug, Serialize)]
pub struct SceneReport {
    pub scene: &'static str,
    pub image_size: [usize; 2],
    pub parent_seconds: f64,
    /// The parent was loaded from an earlier run's `--dir` (`--reuse-parent`).
    pub parent_reused: bool,
    pub localization: Vec<LocalizationRow>,
    pub change: Vec<ChangeRow>,
    /// Per span, how much of the changed surface the new epoch's X̂ reaches.
    pub evidence: Vec<EvidenceCoverage>,
    pub chain: Vec<ChainRow>,
    pub table3: Vec<Table3Row>,
}

/// The reconstruction every scene starts from (and the full retrain it is
/// compared with): the defaults, a quarter of the iterations with `quick`.
pub(crate) fn twin_options(roi: [[f64; 3]; 2], quick: bool) -> ReconstructOptions {
    let mut o = ReconstructOptions::default();
    o.train.bounds = roi;
    if quick {
        o.train.coarse.iterations /= 4;
        o.train.fine.iterations /= 4;
    }
    o
}

/// The local update's options at the same scale, for `twin` in the bricks it
/// is stored in.
pub(crate) fn update_options(quick: bool, twin: &TrainedField) -> UpdateConfig {
    let mut u = UpdateConfig {
        brick_size: brick_size_for(twin.field.dims()),
        ..UpdateConfig::default()
    };
    if quick {
        u.refine.stage.iterations /= 4;
    }
    u
}

/// What `twinvault bench update` runs.
pub struct UpdateBench<'a> {
    pub quick: bool,
    pub dir: Option<&'a Path>,
    pub reuse_parent: bool,
    pub scenes: &'a [Scene],
}

pub fn run(bench: &UpdateBench<'_>, out: Output) -> anyhow::Result<()> {
    let UpdateBench {
        quick,
        dir,
        reuse_parent,
        scenes,
    } = *bench;
    let tmp = tempfile::tempdir()?;
    let root = dir.unwrap_or(tmp.path());
    let (w, h) = if quick { (160, 120) } else { (320, 240) };
    let mut reports = Vec::new();
    let python = opencv_python();
    if let Err(why) = &python {
        eprintln!("bench update: the OpenCV peer is not available: {why}");
    }
    for &scene in scenes {
        eprintln!(
            "bench update: {} at {w}x{h}: synthesising 4 epochs",
            scene.name()
        );
        let (epochs, roi) = synthesise(scene, &root.join(scene.name()), w as u32, h as u32)?;
        let peer = python
            .as_ref()
            .ok()
            .map(|p| (p.as_path(), root.join(scene.name()).join("peer")));
        let keep = dir.map(|d| d.join(scene.name()).join("parent"));
        let scene_run = SceneRun {
            name: scene.name(),
            roi,
            quick,
            size: [w, h],
            keep: keep.as_deref(),
            reuse_parent,
        };
        let report = measure_scene(&scene_run, &epochs, peer)?;
        if !out.json {
            print_scene(&report);
        }
        reports.push(report);
    }
    if out.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "scenes": reports,
                "peer": match &python {
                    Ok(_) => format!("opencv-sift: {} via tools/peer/opencv_localize.py", peer::OPENCV),
                    Err(why) => format!("not available: {why}"),
                },
                "goals": {
                    "fused_mae_mm_12_months": "<= 30",
                    "recall_5cm": ">= 0.85",
                    "change_f1_kappa_2_5": ">= 0.88, adaptive above fixed",
                    "table3_5pct": "time <= 6.5 % of full, dPSNR >= -0.3 dB, new bytes <= 8 %",
                    "localize_seconds_per_image": "<= 0.6",
                }
            }))?
        );
    }
    Ok(())
}

/// One scene's settings.
struct SceneRun<'a> {
    name: &'static str,
    roi: [[f64; 3]; 2],
    quick: bool,
    size: [usize; 2],
    /// Where the parent twin is kept between runs.
    keep: Option<&'a Path>,
    reuse_parent: bool,
}

fn measure_scene(
    run: &SceneRun<'_>,
    epochs: &[EpochData],
    peer: Option<(&Path, std::path::PathBuf)>,
) -> anyhow::Result<SceneReport> {
    let SceneRun {
        name,
        roi,
        quick,
        size,
        ..
    } = *run;
    let progress = |p: twinvault_compute::field::TrainProgress| {
        if p.iteration % 200 == 1 || p.iteration == p.iterations {
            eprintln!(
                "  {} {}/{} mse {:.5}",
                p.stage, p.iteration, p.iterations, p.mse
            );
        }
    };
    eprintln!("bench update: {name}: reconstructing epoch 0");
    let kept = parent_twin(
        &epochs[0].views,
        &twin_options(roi, quick),
        run.keep,
        run.reuse_parent,
        &mut { progress },
    )?;
    let parent = kept.trained;
    let mut localization = Vec::new();
    let mut change = Vec::new();
    let mut coverage = Vec::new();
    let mut chain = Vec::new();
    let mut twin = parent.clone();
    let evidence_cfg = EvidenceConfig::default();
    for epoch in &epochs[1..] {
        eprintln!(
            "bench update: {name}: epoch month {}: localizing",
            epoch.month
        );
        let photographs = Reference::Photographs(&epochs[0].views);
        let mut fused_cameras = Vec::new();
        let with = |branch| LocalizeConfig {
            branch,
            ..LocalizeConfig::default()
        };
        for branch in [Branch::Spatial, Branch::Frequency, Branch::Fused] {
            let (row, cams) = localize_epoch(&parent, epoch, with(branch), photographs);
            if branch == Branch::Fused {
                fused_cameras = cams;
            }
            localization.push(row);
        }
        // The final pose rendered rather than warped to, and every round
        // rendered: what warping costs in pose and X̂, and saves in time, on
        // the same images.
        for warp_middle_rounds in [true, false] {
            let rendered = LocalizeConfig {
                warp_middle_rounds,
                warp_final_view: false,
                ..with(Branch::Fused)
            };
            localization.push(localize_epoch(&parent, epoch, rendered, photographs).0);
        }
        localization.push(localize_epoch(&parent, epoch, with(Branch::Fused), Reference::Render).0);
        if let Some((python, scratch)) = &peer {
            let dir = scratch.join(format!("month_{:02}", epoch.month));
            let row = localize_epoch_opencv(python, &parent, photographs, epoch, &dir)?;
            localization.push(row);
        }
        // Change and update against the twin as followed so far, at the poses found.
        let inputs: Vec<InputView> = epoch
            .views
            .iter()
            .zip(&fused_cameras)
            .zip(&epoch.priors)
            .map(|((v, found), prior)| InputView {
                camera: found.unwrap_or(*prior),
                image: v.image.clone(),
            })
            .collect();
        let views = prepare_views(&inputs, &evidence_only());
        eprintln!(
            "bench update: {name}: epoch month {}: change and local update",
            epoch.month
        );
        let evidence = gather_evidence(&twin, &views, &evidence_cfg);
        coverage.push(EvidenceCoverage::of(
            epoch.month,
            &evidence,
            &epoch.geometric_change,
        ));
        change.extend(sweep(
            epoch.month,
            &views,
            &evidence,
            &epoch.geometric_change,
            &evidence_cfg.change,
        ));
        let update_views: Vec<UpdateView> = views
            .iter()
            .zip(&evidence)
            .map(|(v, e)| UpdateView::from_evidence(v, e, evidence_cfg.min_opacity))
            .collect();
        let start = Instant::now();
        let fit = local_update(
            &twin,
            &update_views,
            &update_options(quick, &twin),
            None,
            &mut { progress },
        )?;
        let seconds = start.elapsed().as_secs_f64();
        let flagged: usize = evidence
            .iter()
            .map(|e| e.change.mask.iter().filter(|m| **m).count())
            .sum();
        let pixels: usize = evidence.iter().map(|e| e.change.mask.len()).sum();
        chain.push(ChainRow {
            month: epoch.month,
            changed_fraction: flagged as f64 / pixels.max(1) as f64,
            trainable_bricks: fit.trainable_brick_count(),
            total_bricks: fit.trainable_bricks.len(),
            new_bytes_ratio: table3::new_bytes(&twin, &fit.trained, fit.brick_size).ratio(),
            seconds,
        });
        twin = fit.trained;
    }
    let last = epochs.last().expect("four epochs");
    eprintln!("bench update: {name}: Table 3 on month {}", last.month);
    let table3 = table3(&parent, last, roi, quick)?;
    Ok(SceneReport {
        scene: name,
        image_size: size,
        parent_seconds: kept.seconds,
        parent_reused: kept.reused,
        localization,
        change,
        evidence: coverage,
        chain,
        table3,
    })
}

/// Views prepared for matching only: enhanced luminance, no stereo, no saliency.
pub(crate) fn evidence_only() -> ReconstructOptions {
    ReconstructOptions {
        saliency_sampling: false,
        stereo_depth: false,
        ..ReconstructOptions::default()
    }
}

/// Failures of one shape (the same words, other figures) with how many
/// images gave one: the first of them stands for the rest.
fn tally(failures: &[String]) -> Vec<(&str, usize)> {
    let shape = |f: &str| -> Vec<String> {
        f.split_whitespace()
            .map(|w| match w.chars().any(|c| c.is_ascii_digit()) {
                true => "#".to_string(),
                false => w.to_string(),
            })
            .collect()
    };
    let mut out: Vec<(&str, Vec<String>, usize)> = Vec::new();
    for f in failures {
        let s = shape(f);
        match out.iter_mut().find(|(_, t, _)| *t == s) {
            Some((_, _, n)) => *n += 1,
            None => out.push((f, s, 1)),
        }
    }
    out.into_iter().map(|(f, _, n)| (f, n)).collect()
}

fn print_scene(r: &SceneReport) {
    let reused = if r.parent_reused {
        " (reused from an earlier run on the same inputs)"
    } else {
        ""
    };
    println!(
        "{} ({}x{}): parent twin in {:.0} s{reused}",
        r.scene, r.image_size[0], r.image_size[1], r.parent_seconds
    );
    println!(
        "  localization (goal: fused MAE <= 30 mm at 12 months, recall@5cm >= 0.85, <= 0.6 s/image; in box: true points inside the twin's box)"
    );
    for l in &r.localization {
        println!(
            "    {:>2} months {:<15} registered {}/{}  pose {:>6.1} mm  MAE {:>7.1} mm (in box {:>6.1})  recall@5cm {:.3} (in box {:.3})  {:.2} s/image",
            l.span_months,
            l.branch,
            l.registered,
            l.images,
            l.pose_error_mm,
            l.mae_mm,
            l.mae_in_box_mm,
            l.recall_5cm,
            l.recall_5cm_in_box,
            l.seconds_per_image
        );
        for (why, count) in tally(&l.failures) {
            let eg = if count > 1 { "e.g. " } else { "" };
            println!("         {count} failed: {eg}{why}");
        }
    }
    println!(
        "  change masks against geometric ground truth (goal: F1 >= 0.88 at kappa 2.5, above fixed)"
    );
    for e in &r.evidence {
        println!(
            "    {:>2} months: X̂ on {} of {} changed pixels ({} pixels in all), median deviation {:.3} m changed, {:.3} m unchanged",
            e.span_months,
            e.changed_with_deviation,
            e.changed_pixels,
            e.pixels_with_deviation,
            e.median_deviation_changed_m,
            e.median_deviation_unchanged_m
        );
    }
    for c in &r.change {
        println!(
            "    {:>2} months {:<12} F1 {:.3}  IoU {:.3}  flagged {:.4}  true {:.4}",
            c.span_months, c.threshold, c.f1, c.iou, c.flagged_fraction, c.true_fraction
        );
    }
    println!("  twin followed by local updates");
    for c in &r.chain {
        println!(
            "    month {:>2}: changed {:.4}, {} of {} bricks re-fitted, new bytes {:.3} of the field, {:.1} s",
            c.month,
            c.changed_fraction,
            c.trainable_bricks,
            c.total_bricks,
            c.new_bytes_ratio,
            c.seconds
        );
    }
    println!("  Table 3 (goal at 5 %: time <= 6.5 % of full, dPSNR >= -0.3 dB, new bytes <= 8 %)");
    for t in &r.table3 {
        println!(
            "    {:>4.0} %, {:>2}³ bricks: {} iterations, {:.1} s ({:.3} of full), peak {:.0} MB, PSNR {:.2} dB vs full {:.2} (d {:+.2}), new bytes {:.3}",
            100.0 * t.ratio,
            t.brick_size,
            t.iterations,
            t.seconds,
            t.time_ratio,
            t.peak_mb,
            t.psnr_db,
            t.full_psnr_db,
            t.delta_psnr_db,
            t.new_bytes_ratio
        );
    }
}

#[cfg(test)]
mod tests {
    use super::tally;

    #[test]
    fn failures_that_differ_only_in_their_figures_are_counted_together() {
        let failures = [
            "only 16 of 87 matches agree on one pose, 40 needed".to_string(),
            "only 11 matches on the twin, 12 needed".to_string(),
            "only 37 of 139 matches agree on one pose, 56 needed".to_string(),
        ];
        assert_eq!(
            tally(&failures),
            [
                ("only 16 of 87 matches agree on one pose, 40 needed", 2),
                ("only 11 matches on the twin, 12 needed", 1),
            ]
        );
    }
}
