//! `twinvault bench diagnose`: the seed's Table 4 on the project's report cases
//! (`diagnose/data/report_cases`, or `--cases FILE.jsonl`): ROUGE-L, BLEU-4,
//! rating accuracy (semantic matching) and citation accuracy for the rule
//! template without retrieval, retrieval without the 3-D geometry, and the full
//! grounded chain (before and after the verifier); the share of citations the
//! verifier confirmed as written; and report time per defect. Cracks on real
//! images (CrackForest cross-validation) are in `segment_cv`, measurement and
//! tracking on synthetic scenes in `synthetic`; `--parts` runs a subset.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use serde_json::json;
use twinvault_diagnose::knowledge::KnowledgeBase;
use twinvault_diagnose::metrics::{Table4Row, table4_row};
use twinvault_diagnose::report::{
    Diagnosis, ReportCase, builtin_cases, grounded, parse_cases, template, verify,
};
use twinvault_diagnose::retrieve::{Bm25Retriever, Retriever};

use super::quantile_ms;
use crate::output::Output;

/// Timing rounds over the cases (the texts are the same each round).
const ROUNDS: usize = 5;

/// Runs `write` on every case `ROUNDS` times; the reports of the last round and every time.
fn timed(
    cases: &[ReportCase],
    mut write: impl FnMut(&ReportCase) -> anyhow::Result<Diagnosis>,
) -> anyhow::Result<(Vec<Diagnosis>, Vec<Duration>)> {
    let mut times = Vec::with_capacity(cases.len() * ROUNDS);
    let mut reports = Vec::new();
    for _ in 0..ROUNDS {
        reports.clear();
        for c in cases {
            let t = Instant::now();
            reports.push(write(c)?);
            times.push(t.elapsed());
        }
    }
    Ok((reports, times))
}

fn row_json(row: &Table4Row, times: &[Duration]) -> serde_json::Value {
    let mut v = serde_json::to_value(row).unwrap_or_default();
    v["report_ms_p50"] = json!(quantile_ms(times, 0.5));
    v["report_ms_p99"] = json!(quantile_ms(times, 0.99));
    v
}

/// What adds a part's keys to the report (given `--cases`), and what prints them.
type AddKeys = fn(Option<&Path>, &mut serde_json::Value) -> anyhow::Result<()>;
type Summary = fn(&serde_json::Value) -> String;

/// The parts of `bench diagnose`, in the order they run.
const PARTS: [(&str, AddKeys, Summary); 4] = [
    ("table4", table4, table4_summary),
    // Cracks on real images: the CrackForest cross-validation's keys.
    (
        "crackforest",
        |_, r| super::segment_cv::add_keys(r),
        super::segment_cv::summary,
    ),
    (
        "synthetic",
        |_, r| super::synthetic::add_keys(r),
        super::synthetic::summary,
    ),
    (
        "retrieval",
        |_, r| super::retrieval::run(r),
        super::retrieval::summary,
    ),
];

pub fn run(cases_file: Option<&Path>, parts: &[String], out: Output) -> anyhow::Result<()> {
    if let Some(unknown) = parts
        .iter()
        .find(|p| !PARTS.iter().any(|(name, ..)| name == p))
    {
        let names: Vec<&str> = PARTS.iter().map(|(name, ..)| *name).collect();
        anyhow::bail!(
            "--parts: unknown part {unknown:?}; the parts are {}",
            names.join(", ")
        );
    }
    let wanted: Vec<_> = PARTS
        .iter()
        .filter(|(name, ..)| parts.iter().any(|p| p == name))
        .collect();
    let mut report = json!({ "parts": wanted.iter().map(|(name, ..)| name).collect::<Vec<_>>() });
    for (_, add_keys, _) in &wanted {
        add_keys(cases_file, &mut report)?;
    }
    out.emit(&report, |r| {
        wanted.iter().map(|(_, _, summary)| summary(r)).collect()
    })
}

/// Table 4's keys: the rows, verifiability, goals and `met`.
fn table4(cases_file: Option<&Path>, report: &mut serde_json::Value) -> anyhow::Result<()> {
    let cases: Vec<ReportCase> = match cases_file {
        Some(p) => {
            let name = p.display().to_string();
            parse_cases(
                &std::fs::read_to_string(p).with_context(|| name.clone())?,
                &name,
            )?
        }
        None => builtin_cases().to_vec(),
    };
    anyhow::ensure!(!cases.is_empty(), "no report cases");
    let kb = KnowledgeBase::builtin();
    let retriever = Bm25Retriever::new(kb);
    let refs: Vec<(&str, _)> = cases
        .iter()
        .map(|c| (c.input.defect.class.as_str(), &c.reference))
        .collect();

    let (tpl, tpl_t) = timed(&cases, |c| Ok(template(&c.input)))?;
    let (nogeo, nogeo_t) = timed(&cases, |c| Ok(grounded(&c.input, kb, &retriever, false)?))?;
    let (raw, raw_t) = timed(&cases, |c| Ok(grounded(&c.input, kb, &retriever, true)?))?;
    let (mut checked, mut verified) = (0, 0);
    let (full, full_t) = timed(&cases, |c| {
        let mut d = grounded(&c.input, kb, &retriever, true)?;
        let v = verify(&mut d, &c.input, kb);
        (checked, verified) = (
            checked + v.citations_checked,
            verified + v.citations_verified,
        );
        Ok(d)
    })?;
    let rows = [
        (table4_row("template_no_retrieval", &tpl, &refs), tpl_t),
        (table4_row("retrieval_no_geometry", &nogeo, &refs), nogeo_t),
        (table4_row("full_chain_before_verifier", &raw, &refs), raw_t),
        (table4_row("full_chain", &full, &refs), full_t.clone()),
    ];
    let full_row = &rows[3].0;
    let verifiable = verified as f64 / checked.max(1) as f64;
    let p50 = quantile_ms(&full_t, 0.5);
    let table = json!({
        "cases": cases.len(),
        "retriever": retriever.name(),
        "top_k": {"provisions": 5, "cases": 3},
        "rounds": ROUNDS,
        "rows": rows.iter().map(|(r, t)| row_json(r, t)).collect::<Vec<_>>(),
        "citations_verifiable": verifiable,
        "rating_accuracy_rule": "same defect class, condition state and rectification deadline as the reference",
        "citation_accuracy_rule": "cited set of knowledge-base ids equals the reference set",
        "goals": {"rating_accuracy": 0.95, "citation_accuracy": 0.95, "citations_verifiable": 1.0, "report_ms_p50": 50.0},
        "met": {
            "rating_accuracy": full_row.rating_accuracy >= 0.95,
            "citation_accuracy": full_row.citation_accuracy >= 0.95,
            "citations_verifiable": verifiable >= 1.0,
            "report_ms": p50 <= 50.0,
        },
    });
    for (key, value) in table.as_object().into_iter().flatten() {
        report[key] = value.clone();
    }
    Ok(())
}

fn table4_summary(r: &serde_json::Value) -> String {
    let mut s = format!(
        "Table 4 on {} report cases (retriever {}):\n",
        r["cases"],
        r["retriever"].as_str().unwrap_or("")
    );
    for row in r["rows"].as_array().into_iter().flatten() {
        s += &format!(
            "  {:<28} ROUGE-L {:5.1}  BLEU-4 {:5.1}  rating {:5.1} %  citation {:5.1} %  p50 {:.3} ms\n",
            row["method"].as_str().unwrap_or(""),
            row["rouge_l"].as_f64().unwrap_or(f64::NAN),
            row["bleu_4"].as_f64().unwrap_or(f64::NAN),
            100.0 * row["rating_accuracy"].as_f64().unwrap_or(f64::NAN),
            100.0 * row["citation_accuracy"].as_f64().unwrap_or(f64::NAN),
            row["report_ms_p50"].as_f64().unwrap_or(f64::NAN),
        );
    }
    s + &format!(
        "  citations verifiable as written: {:.1} %",
        100.0 * r["citations_verifiable"].as_f64().unwrap_or(f64::NAN)
    )
}
