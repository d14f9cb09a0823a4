//! `bench diagnose`'s synthetic scenes: a 4-epoch bridge (months 0, 3, 6, 12)
//! written by `twinvault_ingest::synth` into a scratch folder, each epoch's
//! frames measured with the ground-truth depth, from the ground-truth instance
//! masks (quantification alone) and from each segmentation backend; crack
//! length and width errors, spall depth errors and track correctness against
//! `gt/defects.json`, by `twinvault_diagnose::synthetic`.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use rayon::prelude::*;
use serde_json::{Value, json};
use twinvault_diagnose::DefectClass;
use twinvault_diagnose::quantify::{Frame, NamedBox, PinholeCamera, WorldMap};
use twinvault_diagnose::segment::{Backend, Segmenter, segmenter};
use twinvault_diagnose::synthetic::{
    Detection, ScoredEpoch, TruthDefect, TruthFrame, best_views, detect_segmented, detect_truth,
    measurement_errors, track_score,
};
use twinvault_ingest::synth::{DefectsFile, Scene, SynthConfig, epoch_dir_name, write_scene};

/// The goals for synthetic scenes.
const GOAL_LENGTH_PCT: f64 = 5.0;
const GOAL_WIDTH_MM: f64 = 0.1;
const GOAL_DEPTH_MM: f64 = 5.0;
const MONTHS: [u32; 4] = [0, 3, 6, 12];
/// Route views per epoch; the close-ups (one per defect site) follow them.
const VIEWS: usize = 5;
/// The close-ups' pixel footprint on the surface, mm.
const CLOSEUP_FOOTPRINT_MM: f64 = 0.4;

/// One frame with what it is scored against.
struct SceneFrame {
    camera: PinholeCamera,
    map: WorldMap,
    instances: Vec<u32>,
    image: image::RgbImage,
    closeup: bool,
}

struct SceneEpoch {
    months: u32,
    truth: Vec<TruthDefect>,
    frames: Vec<SceneFrame>,
}

fn read_epoch(dir: &Path, months: u32) -> anyhow::Result<SceneEpoch> {
    let path = dir.join("gt/defects.json");
    let text = std::fs::read_to_string(&path).with_context(|| path.display().to_string())?;
    let file: DefectsFile =
        serde_json::from_str(&text).with_context(|| path.display().to_string())?;
    let truth = file.defects.iter().map(TruthDefect::from).collect();
    let set = twinvault_ingest::cameras::transforms::read(&dir.join("transforms.json"))?;
    let mut frames = Vec::with_capacity(set.frames.len());
    for (i, f) in set.frames.iter().enumerate() {
        let stem = f.file_name.trim_end_matches(".png");
        let camera =
            PinholeCamera::from_intrinsics(&f.intrinsics, f.reference_pose.unwrap_or(f.pose));
        let depth_path = dir.join("gt/depth").join(format!("{stem}.npy"));
        let bytes = std::fs::read(&depth_path).with_context(|| depth_path.display().to_string())?;
        let (_, _, depth) = twinvault_ingest::synth::read_npy_f32(&bytes)
            .map_err(|e| anyhow::anyhow!("{}: {e}", depth_path.display()))?;
        let map = WorldMap::from_depth(&depth, &camera)?;
        let inst_path = dir.join("gt/instances").join(format!("{stem}.png"));
        let instances = image::open(&inst_path)
            .with_context(|| inst_path.display().to_string())?
            .into_luma16();
        frames.push(SceneFrame {
            camera,
            map,
            instances: instances.as_raw().iter().map(|&v| u32::from(v)).collect(),
            image: image::open(&f.image_path)
                .with_context(|| f.image_path.display().to_string())?
                .to_rgb8(),
            closeup: i >= VIEWS,
        });
    }
    Ok(SceneEpoch {
        months,
        truth,
        frames,
    })
}

/// Every epoch scored from ground-truth masks (`seg` none) or from `seg`'s.
/// The segmenters have no exposed-bar class, so their truth leaves bars out.
fn score(
    scene: &[SceneEpoch],
    boxes: &[NamedBox],
    seg: Option<&dyn Segmenter>,
) -> anyhow::Result<Vec<ScoredEpoch>> {
    let mut out = Vec::with_capacity(scene.len());
    for e in scene {
        // Frames in parallel (each segmenter is single-threaded), in frame order.
        let per_frame = (e.frames.par_iter().enumerate())
            .map(|(index, f)| {
                let tf = TruthFrame {
                    frame: Frame {
                        camera: &f.camera,
                        map: &f.map,
                        image: Some(&f.image),
                    },
                    instances: &f.instances,
                    index,
                    closeup: f.closeup,
                };
                Ok(match seg {
                    None => detect_truth(tf, &e.truth, boxes),
                    Some(s) => detect_segmented(tf, &e.truth, &s.segment_classes(&f.image)?, boxes),
                })
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let detections = per_frame.into_iter().flatten().collect();
        let truth = match seg {
            None => e.truth.clone(),
            Some(_) => e
                .truth
                .iter()
                .filter(|t| t.class != DefectClass::ExposedRebar)
                .cloned()
                .collect(),
        };
        out.push(ScoredEpoch {
            months: f64::from(e.months),
            truth,
            detections,
        });
    }
    Ok(out)
}

/// One source's keys: the worst errors, tracks, goals met and its time.
fn source_keys(epochs: &[ScoredEpoch], seconds: f64) -> Value {
    let e = measurement_errors(epochs);
    let t = track_score(epochs);
    // Detections on a component that lie on no defect: where each is, and how
    // many by the kind of frame.
    let false_detections: Vec<(f64, &Detection)> = (epochs.iter())
        .flat_map(|ep| ep.detections.iter().map(move |d| (ep.months, d)))
        .filter(|(_, d)| d.truth_id == 0 && d.measurement.component.is_some())
        .collect();
    let false_on = |closeup: bool| {
        (false_detections.iter())
            .filter(|(_, d)| d.closeup == closeup)
            .count()
    };
    let false_list: Vec<Value> = (false_detections.iter())
        .map(|(months, d)| {
            let m = &d.measurement;
            json!({
                "months": months, "frame": d.frame, "closeup": d.closeup,
                "class": m.class, "component": m.component, "length_mm": m.length_mm,
                "pixel_box": m.pixel_box,
            })
        })
        .collect();
    let best: Vec<Value> = (epochs.iter())
        .flat_map(|ep| {
            best_views(ep)
                .into_iter()
                .map(move |(t, d)| (ep.months, t, d))
        })
        .map(|(months, t, d)| {
            let m = d.map(|d| &d.measurement);
            json!({
                "months": months, "id": t.id, "class": t.class,
                "length_mm": m.map(|m| m.length_mm), "truth_length_mm": t.length_mm,
                "max_width_mm": m.map(|m| m.max_width_mm), "truth_max_width_mm": t.max_width_mm,
                "depth_mm": m.map(|m| m.depth_mm), "truth_depth_mm": t.depth_mm,
                "closeup": d.map(|d| d.closeup),
            })
        })
        .collect();
    json!({
        "false_detections_route": false_on(false),
        "false_detections_closeup": false_on(true),
        "false_detections": false_list,
        "best_views": best,
        "crack_length_error_pct_max": e.crack_length_error_pct_max,
        "crack_width_error_mm_max_closeups": e.crack_width_error_mm_max_closeups,
        "crack_width_error_mm_max": e.crack_width_error_mm_max,
        "crack_mean_width_error_mm_max": e.crack_mean_width_error_mm_max,
        "spall_depth_error_mm_max": e.spall_depth_error_mm_max,
        "cracks_scored": e.cracks,
        "closeup_cracks_scored": e.closeup_cracks,
        "spalls_scored": e.spalls,
        "missed": e.missed.len(),
        "misplaced": e.misplaced.len(),
        "tracks_correct": t.correct,
        "tracks_total": t.total,
        "spurious_tracks": t.spurious_tracks,
        "track_outcomes": t.outcomes,
        "met": {
            "crack_length": e.cracks > 0 && e.crack_length_error_pct_max <= GOAL_LENGTH_PCT,
            "crack_width_closeups": e.closeup_cracks > 0 && e.crack_width_error_mm_max_closeups <= GOAL_WIDTH_MM,
            "spall_depth": e.spalls > 0 && e.spall_depth_error_mm_max <= GOAL_DEPTH_MM,
            "tracks": t.total > 0 && t.correct == t.total && t.spurious_tracks == 0,
        },
        "seconds": seconds,
    })
}

/// Adds `report["synthetic"]`: the scene (the bridge of `seed`), the goals, and
/// per source its keys (a backend that cannot load says why it is not available).
pub fn add_keys(seed: u64, report: &mut Value) -> anyhow::Result<()> {
    let started = Instant::now();
    let tmp = super::scratch_dir("twinvault-bench-synth-", None)?;
    let config = SynthConfig {
        scene: Scene::Bridge,
        seed,
        views: VIEWS,
        // One close-up per defect site: the spall, then cracks 1, 2, 3.
        closeups: 4,
        epochs: MONTHS.to_vec(),
        width: 320,
        height: 240,
        // Inspection close-ups: a 0.2 mm crack tip covers a tenth of a pixel.
        closeup_footprint_mm: Some(CLOSEUP_FOOTPRINT_MM),
        ..SynthConfig::default()
    };
    write_scene(&config, tmp.path(), &mut |_| {})?;
    let scene = MONTHS
        .iter()
        .map(|&m| read_epoch(&tmp.path().join(epoch_dir_name(m)), m))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let boxes: Vec<NamedBox> = Scene::Bridge
        .component_boxes()
        .into_iter()
        .map(|(name, min, max)| NamedBox { name, min, max })
        .collect();
    let synth_seconds = started.elapsed().as_secs_f64();
    let mut sources = serde_json::Map::new();
    let t = Instant::now();
    let gt = score(&scene, &boxes, None)?;
    sources.insert(
        "ground_truth_masks".into(),
        source_keys(&gt, t.elapsed().as_secs_f64()),
    );
    for backend in [Backend::Classical, Backend::Onnx] {
        let value = match segmenter(backend) {
            Ok(seg) => {
                let t = Instant::now();
                let scored = score(&scene, &boxes, Some(seg.as_ref()))?;
                source_keys(&scored, t.elapsed().as_secs_f64())
            }
            Err(e) => json!(format!("not available: {e}")),
        };
        sources.insert(backend.name().into(), value);
    }
    report["synthetic"] = json!({
        "scene": "bridge", "seed": config.seed, "epochs": MONTHS,
        "frames_per_epoch": config.views + config.closeups,
        "width": config.width, "height": config.height,
        "goals": {
            "crack_length_error_pct_max": GOAL_LENGTH_PCT,
            "crack_width_error_mm_max_closeups": GOAL_WIDTH_MM,
            "spall_depth_error_mm_max": GOAL_DEPTH_MM,
            "tracks": "every defect one track, all epochs, the state its truth implies",
        },
        "synth_seconds": synth_seconds,
        "sources": sources,
    });
    Ok(())
}

/// The synthetic figures as text, each next to its goal.
pub fn summary(r: &Value) -> String {
    let s = &r["synthetic"];
    let mut out = format!(
        "\nSynthetic bridge (seed {}), epochs {} (goals: length ≤ {GOAL_LENGTH_PCT} %, close-up width ≤ {GOAL_WIDTH_MM} mm, spall depth ≤ {GOAL_DEPTH_MM} mm, every track correct):",
        s["seed"], s["epochs"]
    );
    for (name, v) in s["sources"].as_object().into_iter().flatten() {
        if let Some(why) = v.as_str() {
            out += &format!("\n  {name:<19} {why}");
            continue;
        }
        let num = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
        out += &format!(
            "\n  {name:<19} length {:.2} % ({} cracks)  close-up width {:.3} mm ({} cracks; all views {:.3} mm)  spall depth {:.2} mm ({} spalls)  tracks {}/{} correct, {} spurious  missed {}",
            num("crack_length_error_pct_max"),
            v["cracks_scored"],
            num("crack_width_error_mm_max_closeups"),
            v["closeup_cracks_scored"],
            num("crack_width_error_mm_max"),
            num("spall_depth_error_mm_max"),
            v["spalls_scored"],
            v["tracks_correct"],
            v["tracks_total"],
            v["spurious_tracks"],
            v["missed"],
        );
    }
    out
}
