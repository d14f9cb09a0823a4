//! `twinvault segment` (masks for a folder of images) and `twinvault report
//! diagnosis --case` (one measured defect rated against the provision table), and
//! `report compliance`, which `report` hands on.

use anyhow::Context;
use twinvault_diagnose::rate::{Case, rate};
use twinvault_diagnose::segment::{Backend, segment_dir, segmenter};

use twinvault_store::Store;

use super::report::{ComplianceRequest, compliance};
use crate::cli::{ReportCommand, SegmentArgs};
use crate::output::Output;
use crate::progress::progress_bar;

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
