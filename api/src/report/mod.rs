//! Writes a compliance report folder — report.html (inline SVG charts),
//! report.json and Parquet tables — whole or not at all.

mod html;
mod html_tables;
pub mod svg;
mod tables;

use std::path::{Path, PathBuf};

use anyhow::Context;
use twinvault_diagnose::compliance::ComplianceReport;

/// What a written report folder holds.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WrittenReport {
    pub dir: PathBuf,
    pub html: PathBuf,
    pub json: PathBuf,
    pub parquet: Vec<PathBuf>,
}

/// Writes `report` into `dir`: built in a sibling temporary folder, then renamed
/// into place, so a failure leaves no half-written report. A previous report in
/// `dir` (a folder holding report.json) or an empty `dir` is replaced; any other
/// existing `dir` is refused.
pub fn write(dir: &Path, report: &ComplianceReport) -> anyhow::Result<WrittenReport> {
    if dir.exists() {
        let empty = std::fs::read_dir(dir)
            .with_context(|| dir.display().to_string())?
            .next()
            .is_none();
        anyhow::ensure!(
            empty || dir.join("report.json").is_file(),
            "{}: exists and is not a compliance report folder; choose another --out",
            dir.display()
        );
    }
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).with_context(|| parent.display().to_string())?;
    let tmp = tempfile::Builder::new()
        .prefix(".compliance-")
        .tempdir_in(&parent)
        .with_context(|| parent.display().to_string())?;
    let json = serde_json::to_string_pretty(report)?;
    std::fs::write(tmp.path().join("report.json"), json).context("report.json")?;
    std::fs::write(tmp.path().join("report.html"), html::page(report)).context("report.html")?;
    let tables = tables::write_all(tmp.path(), report)?;
    if dir.exists() {
        std::fs::remove_dir_all(dir).with_context(|| dir.display().to_string())?;
    }
    let built = tmp.keep();
    std::fs::rename(&built, dir)
        .with_context(|| format!("{} -> {}", built.display(), dir.display()))?;
    Ok(WrittenReport {
        dir: dir.to_path_buf(),
        html: dir.join("report.html"),
        json: dir.join("report.json"),
        parquet: tables.iter().map(|t| dir.join(t)).collect(),
    })
}
