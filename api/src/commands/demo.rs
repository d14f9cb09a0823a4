//! `twinvault demo`: builds the demo history, prints what an auditor would ask of
//! it, runs the pipeline stages on a synthetic bridge (synth, ingest, reconstruct,
//! diagnose, GLB twin), and writes an HTML report, the Parquet history tables and
//! the compliance report under the demo concession beside the store.

use std::fmt::Write as _;
use std::path::Path;

use twinvault_diagnose::compliance::Status;
use twinvault_store::Store;

use super::report::{ComplianceRequest, create_concession, write_compliance};
use crate::demo::{ASSET, DemoSummary, build, clear_previous};
use crate::demo_pipeline::{PIPELINE_ASSET, PipelineSummary, run_pipeline};
use crate::output::Output;

/// The demo's contract: deadlines, deductions, floors and handback as data.
const CONCESSION: &str = include_str!("../demo_concession.json");

pub(crate) fn run(dir: &Path, quick: bool, out: Output) -> anyhow::Result<()> {
    clear_previous(dir)?;
    let store_dir = dir.join("store");
    let store = Store::init(&store_dir)?;
    let summary = build(&store)?;
    eprintln!(
        "stage history: {} versions of {ASSET}",
        summary.versions.len()
    );
    // Progress on stderr, so that --json keeps stdout to one object.
    let pipeline = run_pipeline(&store, dir, quick, &mut |line| eprintln!("{line}"))?;
    let tables = store.export_parquet(&dir.join("parquet"))?;
    let report = dir.join("demo-report.html");
    std::fs::write(&report, html(&summary))?;
    let concession_file = dir.join("concession.json");
    std::fs::write(&concession_file, CONCESSION)?;
    let concession = create_concession(&store, &concession_file, "authority")?;
    let id = concession.split('@').next().unwrap_or_default();
    store.set_asset_concession(ASSET, id, "authority")?;
    let request = ComplianceRequest {
        asset: ASSET,
        ..Default::default()
    };
    let (compliance, written) = write_compliance(&store, &request, &dir.join("compliance"))?;
    // The pipeline's asset under the same contract: its defects come from diagnose.
    store.set_asset_concession(PIPELINE_ASSET, id, "authority")?;
    let pipeline_request = ComplianceRequest {
        asset: PIPELINE_ASSET,
        ..Default::default()
    };
    let (pipeline_compliance, pipeline_written) = write_compliance(
        &store,
        &pipeline_request,
        &dir.join(format!("compliance-{PIPELINE_ASSET}")),
    )?;
    let value = serde_json::json!({
        "summary": summary,
        "pipeline": pipeline,
        "store": store_dir,
        "report": report,
        "parquet": tables,
        "concession": concession,
        "compliance": written,
        "total_deduction": compliance.total_deduction,
        "pipeline_compliance": pipeline_written,
        "pipeline_total_deduction": pipeline_compliance.total_deduction,
    });
    out.emit(&value, |_| {
        format!(
            "{}{}concession {concession}: deductions {:.2} {}, {} floor breaches\ncompliance report: {}\n{PIPELINE_ASSET} compliance: deductions {:.2} {}, {} defects overdue -> {}\n",
            text(&summary, &store_dir, &report),
            pipeline_text(&pipeline),
            compliance.total_deduction,
            compliance.currency,
            compliance.floor_breaches,
            written.html.display(),
            pipeline_compliance.total_deduction,
            pipeline_compliance.currency,
            pipeline_compliance
                .defects
                .iter()
                .filter(|d| d.status == Status::Overdue)
                .count(),
            pipeline_written.html.display()
        )
    })?;
    anyhow::ensure!(summary.fsck_clean, "fsck of the demo store found problems");
    Ok(())
}

/// Where the pipeline stages left their results.
fn pipeline_text(p: &PipelineSummary) -> String {
    let mut t = format!(
        "\n{}: reconstructed {} ({:.1} s); update per epoch skipped (issue 5)\n",
        p.asset,
        &p.reconstructed_version[..12],
        p.reconstruct_seconds
    );
    for d in &p.diagnoses {
        let _ = writeln!(
            t,
            "  diagnosis {}: {} defects, version {} -> {}",
            d.epoch,
            d.defects.len(),
            &d.version[..12],
            d.html.display()
        );
    }
    match &p.glb {
        Some(glb) => writeln!(t, "twin (GLB): {}", glb.display()),
        None => writeln!(t, "twin (GLB): none, the reconstruction found no surface"),
    }
    .ok();
    t
}

fn text(s: &DemoSummary, store: &Path, report: &Path) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "demo store: {}\n\nlog of main (newest first):",
        store.display()
    );
    for id in &s.log {
        let v = s.versions.iter().find(|v| &v.id == id);
        let _ = writeln!(
            t,
            "  {}  {}  {}",
            &id[..12],
            v.map_or("", |v| &v.epoch),
            v.map_or("", |v| &v.message)
        );
    }
    let d = &s.diff_first_last;
    let bricks = d.changed_bricks.as_ref().map_or(0, Vec::len);
    let _ = writeln!(
        t,
        "\ndiff as-built..main: {bricks} of {} field bricks, {} mesh tiles, defects +{:?} -{:?} ~{:?}",
        d.total_bricks,
        d.changed_tiles.len(),
        d.defects_added,
        d.defects_removed,
        d.defects_changed
    );
    let _ = writeln!(t, "as of 2027-05-01: {}", &s.as_of_2027_05_01[..12]);
    let _ = writeln!(t, "crack track 1:");
    for (date, length, width) in &s.crack_track {
        let _ = writeln!(t, "  {date}  {length:6.1} mm long  {width:.2} mm wide");
    }
    let _ = writeln!(
        t,
        "fsck: {} ({} objects, {} audit entries)\nreport: {}",
        if s.fsck_clean { "clean" } else { "PROBLEMS" },
        s.fsck_objects,
        s.audit_entries,
        report.display()
    );
    t
}

/// A single self-contained page: the version log, the diff and the crack's growth.
fn html(s: &DemoSummary) -> String {
    let (w, h, pad) = (420.0, 180.0, 30.0);
    let max_len = s.crack_track.iter().map(|c| c.1).fold(1.0, f64::max);
    let n = s.crack_track.len().max(2) as f64 - 1.0;
    let points: Vec<(f64, f64)> = s
        .crack_track
        .iter()
        .enumerate()
        .map(|(i, c)| {
            (
                pad + i as f64 / n * (w - 2.0 * pad),
                h - pad - c.1 / max_len * (h - 2.0 * pad),
            )
        })
        .collect();
    let mut svg = format!("<svg xmlns='http://www.w3.org/2000/svg' width='{w}' height='{h}'>");
    let _ = write!(
        svg,
        "<line x1='{pad}' y1='{}' x2='{}' y2='{}' stroke='#444'/>",
        h - pad,
        w - pad,
        h - pad
    );
    let path: Vec<String> = points
        .iter()
        .map(|(x, y)| format!("{x:.1},{y:.1}"))
        .collect();
    let _ = write!(
        svg,
        "<polyline fill='none' stroke='#c0392b' stroke-width='2' points='{}'/>",
        path.join(" ")
    );
    for ((x, y), c) in points.iter().zip(&s.crack_track) {
        let _ = write!(
            svg,
            "<circle cx='{x:.1}' cy='{y:.1}' r='3' fill='#c0392b'/><text x='{x:.1}' y='{:.1}' font-size='10' text-anchor='middle'>{} · {:.0} mm</text>",
            y - 8.0,
            c.0,
            c.1
        );
    }
    svg.push_str("</svg>");
    let mut rows = String::new();
    for v in s.versions.iter().rev() {
        let _ = write!(
            rows,
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td></tr>",
            &v.id[..12],
            v.epoch,
            v.message
        );
    }
    let d = &s.diff_first_last;
    format!(
        "<!doctype html><html><head><meta charset='utf-8'><title>twinvault demo</title>\
         <style>body{{font-family:sans-serif;max-width:48em;margin:2em auto}}td{{padding:0 1em 0 0}}</style></head><body>\
         <h1>demo-bridge: lifecycle record</h1><h2>Versions on main</h2><table>{rows}</table>\
         <h2>as-built → main</h2><p>{} of {} field bricks and {} mesh tiles changed; defects added {:?}, removed {:?}, changed {:?}.</p>\
         <h2>Crack track 1: length over epochs</h2>{svg}\
         <p>fsck: {} · {} objects · {} audit entries</p></body></html>",
        d.changed_bricks.as_ref().map_or(0, Vec::len),
        d.total_bricks,
        d.changed_tiles.len(),
        d.defects_added,
        d.defects_removed,
        d.defects_changed,
        if s.fsck_clean { "clean" } else { "problems" },
        s.fsck_objects,
        s.audit_entries
    )
}
