//! `twinvault diagnose --asset A --epoch D`: the diagnosis chain over the store.
//! An epoch's images are segmented (the backend `--segmenter` names, classical
//! by default), each mask measured in
//! 3-D with the pixel→world map, the defects associated with the asset's
//! tracks, rated and reported (retrieval over the store's knowledge base by
//! BM25, MiniLM cosine from LanceDB or both, as `--retriever` says; verifier
//! on); the epoch's DefectSet, each defect's report inside its measurement, is
//! committed as a new version on main, and the report written as Markdown and
//! HTML.

mod association;
mod frames;
mod records;

use std::path::{Path, PathBuf};

use serde::Serialize;
use twinvault_diagnose::DefectClass;
use twinvault_diagnose::quantify::edges::edge_distance_sq;
use twinvault_diagnose::quantify::{DefectMeasurement, Frame, quantify_mask};
use twinvault_diagnose::report::{ImagePart, ReportBackend, diagnose, to_html, to_markdown};
use twinvault_diagnose::segment::{Backend, segmenter};
use twinvault_diagnose::track::{Observation, merge_views};
use twinvault_store::Store;

use crate::knowledge::{self, KnowledgeBackend, store_knowledge};

pub use association::months;
pub use frames::{EpochFrame, load_frames, scene_components};

/// Pixels of context around a defect in the crop a chat model is sent.
const CHAT_CROP_MARGIN: usize = 24;

/// What the report says of the segmentation `backend` ran.
pub fn segmentation_note(backend: Backend) -> &'static str {
    match backend {
        Backend::Classical => "classical backend (ridge filter + hysteresis, depth cues)",
        Backend::Onnx => {
            "onnx backend (crack U-Net of diagnose/models/crack on ONNX Runtime; spalls from depth cues)"
        }
    }
}

/// One diagnosis run.
#[derive(Debug, Clone, Copy)]
pub struct DiagnoseRequest<'a> {
    pub asset: &'a str,
    pub epoch: &'a str,
    /// The synth epoch folder whose `gt/depth` gives pixel→world coordinates.
    pub ground_truth: Option<&'a Path>,
    pub backend: &'a ReportBackend,
    /// The segmentation backend the masks come from.
    pub segmenter: Backend,
    /// The retriever that finds the provisions and cases each report cites.
    pub knowledge: KnowledgeBackend,
    /// Where `diagnosis-DATE.md` and `.html` go.
    pub out: &'a Path,
    pub actor: &'a str,
}

/// One diagnosed defect, as printed.
#[derive(Debug, Clone, Serialize)]
pub struct DiagnosedDefect {
    pub track_id: u64,
    pub class: DefectClass,
    pub component: String,
    pub state: twinvault_diagnose::track::TrackState,
    pub condition_state: String,
    pub length_mm: f64,
    pub max_width_mm: f64,
    pub depth_mm: f64,
    pub area_m2: f64,
    pub deadline_days: Option<u32>,
    pub citations: Vec<String>,
    pub source_image: String,
}

/// What a diagnosis run did.
#[derive(Debug, Clone, Serialize)]
pub struct DiagnoseReport {
    pub asset: String,
    pub epoch: String,
    /// The segmentation backend, as `--segmenter` names it.
    pub segmenter: &'static str,
    pub segmentation: &'static str,
    pub report_backend: &'static str,
    /// The retriever's name (`bm25`, `minilm-lance`, `hybrid-rrf`).
    pub retriever: &'static str,
    pub frames: usize,
    /// Masks measured on a component (before views of one defect were merged).
    pub detections: usize,
    /// Detections whose world position lies on no known component.
    pub off_components: usize,
    pub defects: Vec<DiagnosedDefect>,
    pub version: String,
    pub created: bool,
    pub markdown: PathBuf,
    pub html: PathBuf,
}

/// Progress: a stage's name, steps done and total.
pub type Progress<'a> = &'a mut dyn FnMut(&str, usize, usize);

/// Segments and measures every frame: the on-component measurements with the
/// frame they came from, and how many lay on no component.
fn measure_frames(
    backend: Backend,
    frames: &[EpochFrame],
    components: &[twinvault_diagnose::quantify::NamedBox],
    progress: Progress<'_>,
) -> anyhow::Result<(Vec<(DefectMeasurement, usize)>, usize)> {
    // The error already names what is missing (the runtime library or the model file).
    let seg =
        segmenter(backend).map_err(|e| anyhow::anyhow!("--segmenter {}: {e}", backend.name()))?;
    let (mut measured, mut off) = (Vec::new(), 0);
    for (i, f) in frames.iter().enumerate() {
        progress("segmenting and measuring", i, frames.len());
        let masks = seg.segment_classes(&f.image)?;
        let frame = Frame {
            camera: &f.camera,
            map: &f.map,
            image: Some(&f.image),
        };
        let near = edge_distance_sq(&f.map);
        for (mask, class) in [
            (&masks.crack, DefectClass::Crack),
            (&masks.spalling, DefectClass::Spalling),
        ] {
            for m in quantify_mask(mask, class, frame, &near, components) {
                if m.component.is_some() {
                    measured.push((m, i));
                } else {
                    off += 1;
                }
            }
        }
    }
    progress("segmenting and measuring", frames.len(), frames.len());
    Ok((measured, off))
}

/// The view whose values a merged observation kept: seen whole, most pixels
/// (the rank `merge_views` uses; the first of equals, as it keeps).
fn best_view(measured: &[(DefectMeasurement, usize)], into: &[usize], j: usize) -> usize {
    let rank = |m: &DefectMeasurement| (!m.touches_border, m.pixels);
    let mut best: Option<usize> = None;
    for (i, _) in into.iter().enumerate().filter(|(_, t)| **t == j) {
        if best.is_none_or(|b| rank(&measured[i].0) > rank(&measured[b].0)) {
            best = Some(i);
        }
    }
    best.expect("every merged observation has a view")
}

/// Runs the chain on one epoch and commits its defects as a version on main.
pub fn diagnose_epoch(
    store: &Store,
    req: &DiagnoseRequest<'_>,
    progress: Progress<'_>,
) -> anyhow::Result<DiagnoseReport> {
    let asset = store.asset(req.asset)?;
    // Before the frames: a retriever that cannot load stops the job at once.
    let kb = store_knowledge(store)?;
    let retriever = knowledge::retriever(store, &kb, req.knowledge)?;
    progress("loading the epoch", 0, 1);
    let frames = load_frames(store, req.asset, req.epoch, req.ground_truth)?;
    let components = scene_components(req.ground_truth)?;
    let (measured, off_components) = measure_frames(req.segmenter, &frames, &components, progress)?;
    let observations: Vec<Observation> = measured.iter().map(|(m, _)| m.into()).collect();
    let (merged, into) = merge_views(&observations);
    let assigned = association::associate(&store.tracks(req.asset)?, &merged, req.epoch)?;

    let mut diagnosed = Vec::with_capacity(merged.len());
    for (j, a) in assigned.iter().enumerate() {
        progress("rating and reporting", j, merged.len());
        let (m, frame) = &measured[best_view(&measured, &into, j)];
        let input = records::defect_input(&asset, a.track_id, m, &frames[*frame].file_name);
        // A chat model sees the defect's crop of its best view; the grounded one needs no image.
        let image = match req.backend {
            ReportBackend::Chat(_) => Some(ImagePart::png_crop(
                &frames[*frame].image,
                m.pixel_box,
                CHAT_CROP_MARGIN,
            )?),
            ReportBackend::Grounded => None,
        };
        let report = diagnose(&input, req.backend, &kb, retriever.as_ref(), image.as_ref())?;
        diagnosed.push(records::Diagnosed {
            assigned: a.clone(),
            measurement: m.clone(),
            source_image: frames[*frame].file_name.clone(),
            report,
        });
    }
    diagnosed.sort_by_key(|d| d.assigned.track_id);
    progress("committing", 0, 1);
    let reports: Vec<_> = diagnosed.iter().map(|d| d.report.clone()).collect();
    let (markdown, html) = output_paths(req.out, req.epoch);
    let written = write_reports(req, &markdown, &html, &reports)?;
    let committed = records::commit(store, req, &diagnosed);
    let committed = match committed {
        Ok(c) => c,
        Err(e) => {
            // Nothing half-written: the report goes with the version or not at all.
            for tmp in &written {
                let _ = std::fs::remove_file(tmp);
            }
            return Err(e);
        }
    };
    for (tmp, path) in written.iter().zip([&markdown, &html]) {
        std::fs::rename(tmp, path)?;
    }
    Ok(DiagnoseReport {
        asset: req.asset.to_string(),
        epoch: req.epoch.to_string(),
        segmenter: req.segmenter.name(),
        segmentation: segmentation_note(req.segmenter),
        retriever: req.knowledge.name(),
        report_backend: match req.backend {
            ReportBackend::Grounded => "grounded",
            ReportBackend::Chat(_) => "chat",
        },
        frames: frames.len(),
        detections: measured.len(),
        off_components,
        defects: diagnosed.iter().map(records::summary).collect(),
        version: committed.id.to_hex(),
        created: committed.created,
        markdown,
        html,
    })
}

fn output_paths(dir: &Path, date: &str) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("diagnosis-{date}.md")),
        dir.join(format!("diagnosis-{date}.html")),
    )
}

/// Writes both renderings beside their final names; returns the temporary files.
fn write_reports(
    req: &DiagnoseRequest<'_>,
    markdown: &Path,
    html: &Path,
    reports: &[twinvault_diagnose::report::Diagnosis],
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(req.out)
        .map_err(|e| anyhow::anyhow!("--out {}: {e}", req.out.display()))?;
    let heading = format!(
        "# Defect diagnosis: {} at {}\n\nSegmentation: {}. {} defects.\n",
        req.asset,
        req.epoch,
        segmentation_note(req.segmenter),
        reports.len()
    );
    let md = to_markdown(reports).replacen("# Defect diagnosis\n", &heading, 1);
    let mut tmps = Vec::new();
    for (path, text) in [(markdown, md), (html, to_html(reports))] {
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        std::fs::write(&tmp, text).map_err(|e| anyhow::anyhow!("{}: {e}", tmp.display()))?;
        tmps.push(tmp);
    }
    Ok(tmps)
}
