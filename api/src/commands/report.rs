//! `twinvault concession create|list` and `twinvault report compliance`: the
//! concession's requirements into the store, and the compliance report out of it.

use std::path::Path;

use anyhow::Context;
use twinvault_diagnose::compliance::spec::ConcessionSpec;
use twinvault_diagnose::compliance::{
    ComplianceInput, ComplianceOptions, ComplianceReport, evaluate,
};
use twinvault_store::Store;

use crate::output::Output;
use crate::report::{self, WrittenReport};

/// Parses, checks and stores the concession in `file`.
pub fn create_concession(store: &Store, file: &Path, actor: &str) -> anyhow::Result<String> {
    let name = file.display().to_string();
    let text = std::fs::read_to_string(file).with_context(|| name.clone())?;
    let concession = ConcessionSpec::from_json(&text, &name)?;
    let hash = store.put_concession(&concession, actor)?;
    Ok(format!("{}@{}", concession.id, &hash.to_hex()[..12]))
}

pub(crate) fn concession_create(
    store: &Store,
    file: &Path,
    actor: &str,
    out: Output,
) -> anyhow::Result<()> {
    let stored = create_concession(store, file, actor)?;
    out.emit(&serde_json::json!({ "concession": stored }), |_| {
        format!("stored concession {stored}")
    })
}

pub(crate) fn concession_list(store: &Store, out: Output) -> anyhow::Result<()> {
    let list: Vec<serde_json::Value> = store
        .concessions()?
        .iter()
        .map(|c| {
            serde_json::json!({
                "id": c.id, "start_date": c.start_date, "end_date": c.end_date,
                "defect_requirements": c.defect_requirements.len(),
                "condition_floors": c.condition_floors.len(),
                "handback": c.handback.len(),
            })
        })
        .collect();
    out.emit(&list, |l| {
        l.iter()
            .map(|c| {
                let field = |k: &str| c[k].as_str().unwrap_or_default().to_string();
                format!(
                    "{} {} .. {}\n",
                    field("id"),
                    field("start_date"),
                    field("end_date")
                )
            })
            .collect()
    })
}

/// The period and concession of a compliance report; `None` takes the default.
#[derive(Debug, Clone, Default)]
pub struct ComplianceRequest<'a> {
    pub asset: &'a str,
    pub concession: Option<&'a str>,
    pub from: Option<&'a str>,
    pub to: Option<&'a str>,
}

/// Loads what the evaluation reads, evaluates it and writes the report folder `dir`.
pub fn write_compliance(
    store: &Store,
    req: &ComplianceRequest<'_>,
    dir: &Path,
) -> anyhow::Result<(ComplianceReport, WrittenReport)> {
    let result = evaluate_compliance(store, req)?;
    let written = report::write(dir, &result)?;
    Ok((result, written))
}

/// Loads what the evaluation reads and evaluates it; store and diagnose errors
/// stay downcastable, so the server can map them to status codes.
pub fn evaluate_compliance(
    store: &Store,
    req: &ComplianceRequest<'_>,
) -> anyhow::Result<ComplianceReport> {
    let asset = store.asset(req.asset)?;
    let id = match req.concession {
        Some(id) => id.to_string(),
        None if !asset.concession_id.is_empty() => asset.concession_id.clone(),
        None => anyhow::bail!(
            "asset {}: no concession assigned; pass --concession or run `twinvault concession assign`",
            req.asset
        ),
    };
    let concession = store.concession(&id)?;
    let tracks = store.tracks(req.asset)?;
    let epochs: Vec<String> = store
        .epochs(req.asset)?
        .into_iter()
        .map(|(d, _)| d)
        .collect();
    let to = match req.to {
        Some(to) => to.to_string(),
        None => epochs
            .iter()
            .max()
            .cloned()
            .with_context(|| format!("asset {}: no epochs yet; pass --to", req.asset))?,
    };
    let from = req.from.unwrap_or(&concession.start_date).to_string();
    let input = ComplianceInput {
        asset: req.asset,
        concession: &concession,
        components: &asset.components,
        tracks: &tracks,
        epochs: &epochs,
        from: &from,
        to: &to,
    };
    Ok(evaluate(&input, &ComplianceOptions::default())?)
}

pub(crate) fn compliance(
    store: &Store,
    req: &ComplianceRequest<'_>,
    dir: &Path,
    out: Output,
) -> anyhow::Result<()> {
    let (r, written) = write_compliance(store, req, dir)?;
    let value = serde_json::json!({ "written": written, "total_deduction": r.total_deduction,
        "defects": r.defects.len(), "floor_breaches": r.floor_breaches });
    out.emit(&value, |_| {
        format!(
            "compliance of {} ({} – {}): {} defects, deduction {:.2} {}, {} floor breaches\nreport: {}",
            r.asset,
            r.from,
            r.to,
            r.defects.len(),
            r.total_deduction,
            r.currency,
            r.floor_breaches,
            written.html.display()
        )
    })
}
