//! `twinvault segment` (masks for a folder of images), `twinvault diagnose` (the
//! chain over an ingested epoch), `twinvault report diagnosis --case` (one
//! measured defect rated against the provision table), and `report compliance`,
//! which `report` hands on.

use anyhow::Context;
use twinvault_diagnose::rate::{Case, rate};
use twinvault_diagnose::report::ReportBackend;
use twinvault_diagnose::segment::{Backend, segment_dir, segmenter};

use twinvault_store::Store;

use super::report::{ComplianceRequest, compliance};
use crate::cli::{DiagnoseArgs, ReportCommand, SegmentArgs};
use crate::diagnosis::{DiagnoseReport, DiagnoseRequest, diagnose_epoch};
use crate::output::Output;
use crate::progress::progress_bar;

/// The report backend: `--report-backend` (`chat` = the OpenAI-compatible
/// endpoint) over `TWINVAULT_REPORT_BACKEND`, the rest from the environment.
pub(crate) fn report_backend(flag: Option<&str>) -> anyhow::Result<ReportBackend> {
    let chosen = match flag {
        None => None,
        Some("grounded") => Some("grounded"),
        Some("chat" | "openai") => Some("openai"),
        Some(other) => anyhow::bail!("--report-backend: {other:?} is not grounded or chat"),
    };
    Ok(ReportBackend::from_lookup(|key| match (key, chosen) {
        ("TWINVAULT_REPORT_BACKEND", Some(c)) => Some(c.to_string()),
        _ => std::env::var(key).ok(),
    })?)
}

pub(crate) fn diagnose(
    store: &Store,
    args: &DiagnoseArgs,
    actor: &str,
    out: Output,
) -> anyhow::Result<()> {
    let backend = report_backend(args.report_backend.as_deref())?;
    let segmenter: Backend = args.segmenter.parse().map_err(|_| {
        anyhow::anyhow!(
            "--segmenter: {:?} is not a segmenter (expected classical or onnx)",
            args.segmenter
        )
    })?;
    let req = DiagnoseRequest {
        asset: &args.asset,
        epoch: &args.epoch,
        ground_truth: args.ground_truth.as_deref(),
        backend: &backend,
        segmenter,
        knowledge: args.retriever.into(),
        out: &args.out,
        actor,
    };
    let bar = progress_bar(0, "diagnosing");
    let report = diagnose_epoch(store, &req, &mut |stage, done, total| {
        bar.set_message(stage.to_string());
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    out.emit(&report?, diagnosis_text)
}

/// The command's text output: what was found, per defect, and where to look.
pub(crate) fn diagnosis_text(r: &DiagnoseReport) -> String {
    let mut t = format!(
        "diagnosed epoch {} of {}: {} frames, {} detections on components ({} off), {} defects\n  segmentation: {}\n  report: {} backend, {} retrieval, verified\n",
        r.epoch,
        r.asset,
        r.frames,
        r.detections,
        r.off_components,
        r.defects.len(),
        r.segmentation,
        r.report_backend,
        r.retriever
    );
    for d in &r.defects {
        t.push_str(&format!(
            "  track {:>3}  {:<9} {:<14} {:<8} {}  {:7.1} mm long  {:.2} mm wide  {:.1} mm deep  deadline {}\n",
            d.track_id,
            d.class.as_str(),
            d.component,
            format!("{:?}", d.state).to_lowercase(),
            d.condition_state,
            d.length_mm,
            d.max_width_mm,
            d.depth_mm,
            d.deadline_days.map_or("none".into(), |d| format!("{d} days"))
        ));
    }
    t.push_str(&format!(
        "  version {} on main{}\n  {}\n  {}",
        &r.version[..12],
        if r.created {
            ""
        } else {
            " (already committed)"
        },
        r.markdown.display(),
        r.html.display()
    ));
    t
}

pub(crate) fn segment(args: &SegmentArgs, out: Output) -> anyhow::Result<()> {
    let backend: Backend = args.backend.parse()?;
    let seg = segmenter(backend)?;
    let bar = progress_bar(0, "segmenting");
    let written = segment_dir(seg.as_ref(), &args.images, &args.out, &mut |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    out.emit(
        &serde_json::json!({ "backend": seg.name(), "masks": written, "out": args.out }),
        |_| {
            format!(
                "{} masks ({} backend) -> {}",
                written.len(),
                seg.name(),
                args.out.display()
            )
        },
    )
}

/// `open` opens the store, for the reports that read it.
pub(crate) fn report(
    cmd: &ReportCommand,
    open: impl FnOnce() -> anyhow::Result<Store>,
    out: Output,
) -> anyhow::Result<()> {
    match cmd {
        ReportCommand::Diagnosis { case } => {
            let name = case.display().to_string();
            let text = std::fs::read_to_string(case).with_context(|| name.clone())?;
            let parsed = Case::from_json(&text, &name)?;
            let rating = rate(&parsed, &[]).with_context(|| name.clone())?;
            // Always JSON: scripts and the verifier read it.
            println!("{}", serde_json::to_string_pretty(&rating)?);
            Ok(())
        }
        ReportCommand::Compliance {
            asset,
            from,
            to,
            concession,
            out: dir,
        } => {
            let req = ComplianceRequest {
                asset,
                concession: concession.as_deref(),
                from: from.as_deref(),
                to: to.as_deref(),
            };
            compliance(&open()?, &req, dir, out)
        }
    }
}
