//! `twinvault bench diagnose`: the seed's Table 4 on the project's report cases
//! (`diagnose/data/report_cases`, or `--cases FILE.jsonl`): ROUGE-L, BLEU-4,
//! rating accuracy (semantic matching) and citation accuracy for the rule
//! template without retrieval, retrieval without the 3-D geometry, and the full
//! grounded chain (before and after the verifier), that chain also with MiniLM
//! cosine retrieval from LanceDB and with hybrid retrieval; the share of
//! citations the verifier confirmed as written; and report time per defect. Cracks on real
//! images (CrackForest cross-validation) are in `segment_cv`, measurement and
//! tracking on synthetic scenes in `synthetic`; `--parts` runs a subset.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use serde_json::json;
use twinvault_diagnose::knowledge::KnowledgeBase;
use twinvault_diagnose::metrics::{Table4Row, table4_row};
use twinvault_diagnose::report::{
    Diagnosis, Reference, ReportCase, builtin_cases, grounded, parse_cases, template, verify,
};
use twinvault_diagnose::retrieve::{
    Bm25Retriever, HybridRetriever, LanceRetriever, MiniLmEmbedder, Retriever, embed_knowledge,
    index_knowledge,
};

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

/// What `bench diagnose` was asked for besides its parts.
pub struct DiagnoseOptions<'a> {
    /// `--cases`: report cases as JSON Lines instead of the project's.
    pub cases: Option<&'a Path>,
    /// `--synthetic-seed`: the synthetic bridge's seed.
    pub synthetic_seed: u64,
}

/// What adds a part's keys to the report, and what prints them.
type AddKeys = fn(&DiagnoseOptions<'_>, &mut serde_json::Value) -> anyhow::Result<()>;
type Summary = fn(&serde_json::Value) -> String;

/// The parts of `bench diagnose`, in the order they run.
const PARTS: [(&str, AddKeys, Summary); 4] = [
    ("table4", |o, r| table4(o.cases, r), table4_summary),
    // Cracks on real images: the CrackForest cross-validation's keys.
    (
        "crackforest",
        |_, r| super::segment_cv::add_keys(r),
        super::segment_cv::summary,
    ),
    (
        "synthetic",
        |o, r| super::synthetic::add_keys(o.synthetic_seed, r),
        super::synthetic::summary,
    ),
    (
        "retrieval",
        |_, r| super::retrieval::run(r),
        super::retrieval::summary,
    ),
];

pub fn run(options: &DiagnoseOptions<'_>, parts: &[String], out: Output) -> anyhow::Result<()> {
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
        add_keys(options, &mut report)?;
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
    let full_run = full_chain(&cases, kb, &retriever)?;
    let mut by_retriever = vec![retriever_row(retriever.name(), &full_run, &refs)];
    by_retriever.extend(dense_rows(&cases, &refs, kb)?);
    let (full, full_t, verifiable) = full_run;
    let rows = [
        (table4_row("template_no_retrieval", &tpl, &refs), tpl_t),
        (table4_row("retrieval_no_geometry", &nogeo, &refs), nogeo_t),
        (table4_row("full_chain_before_verifier", &raw, &refs), raw_t),
        (table4_row("full_chain", &full, &refs), full_t.clone()),
    ];
    let full_row = &rows[3].0;
    let p50 = quantile_ms(&full_t, 0.5);
    let table = json!({
        "cases": cases.len(),
        "retriever": retriever.name(),
        "top_k": {"provisions": 5, "cases": 3},
        "rounds": ROUNDS,
        "rows": rows.iter().map(|(r, t)| row_json(r, t)).collect::<Vec<_>>(),
        "citations_verifiable": verifiable,
        "full_chain_by_retriever": by_retriever,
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

/// The full chain with the verifier over `cases`: its reports, their times and
/// the share of citations the verifier confirmed as written.
fn full_chain(
    cases: &[ReportCase],
    kb: &KnowledgeBase,
    retriever: &dyn Retriever,
) -> anyhow::Result<(Vec<Diagnosis>, Vec<Duration>, f64)> {
    let (mut checked, mut verified) = (0, 0);
    let (reports, times) = timed(cases, |c| {
        let mut d = grounded(&c.input, kb, retriever, true)?;
        let v = verify(&mut d, &c.input, kb);
        (checked, verified) = (
            checked + v.citations_checked,
            verified + v.citations_verified,
        );
        Ok(d)
    })?;
    Ok((reports, times, verified as f64 / checked.max(1) as f64))
}

/// The full chain's row under the name of its retriever.
fn retriever_row(
    name: &str,
    (reports, times, verifiable): &(Vec<Diagnosis>, Vec<Duration>, f64),
    refs: &[(&str, &Reference)],
) -> serde_json::Value {
    let mut v = row_json(&table4_row("full_chain", reports, refs), times);
    (v["retriever"], v["citations_verifiable"]) = (json!(name), json!(verifiable));
    v
}

/// The full chain's rows with MiniLM cosine top-k from a LanceDB table of the
/// same base (equation 20) and with that fused with BM25 by reciprocal rank;
/// when the model cannot load, one row that says why.
fn dense_rows(
    cases: &[ReportCase],
    refs: &[(&str, &Reference)],
    kb: &'static KnowledgeBase,
) -> anyhow::Result<Vec<serde_json::Value>> {
    let tmp = super::scratch_dir("twinvault-bench-table4-", None)?;
    let dense = || -> anyhow::Result<LanceRetriever> {
        let embedder = MiniLmEmbedder::builtin()?;
        let vectors = embed_knowledge(kb.docs(), &embedder)?;
        let input = "the built-in knowledge base";
        index_knowledge(tmp.path(), input, kb.docs(), &vectors)?;
        LanceRetriever::open(tmp.path(), embedder)?
            .context("the knowledge table just written is not there")
    };
    let dense = match dense() {
        Ok(d) => d,
        Err(e) => {
            return Ok(vec![
                json!({"retriever": "minilm-lance", "not_available": format!("{e:#}")}),
            ]);
        }
    };
    let dense_row = retriever_row(dense.name(), &full_chain(cases, kb, &dense)?, refs);
    let hybrid = HybridRetriever::new(vec![Box::new(Bm25Retriever::new(kb)), Box::new(dense)]);
    let hybrid_row = retriever_row(hybrid.name(), &full_chain(cases, kb, &hybrid)?, refs);
    Ok(vec![dense_row, hybrid_row])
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
    s += &format!(
        "  citations verifiable as written: {:.1} %\n  the full chain by retriever:",
        100.0 * r["citations_verifiable"].as_f64().unwrap_or(f64::NAN)
    );
    for row in r["full_chain_by_retriever"]
        .as_array()
        .into_iter()
        .flatten()
    {
        let name = row["retriever"].as_str().unwrap_or("");
        s += &match row["not_available"].as_str() {
            Some(why) => format!("\n    {name:<14} not available: {why}"),
            None => format!(
                "\n    {name:<14} rating {:5.1} %  citation {:5.1} %  verifiable {:5.1} %  p50 {:.3} ms",
                100.0 * row["rating_accuracy"].as_f64().unwrap_or(f64::NAN),
                100.0 * row["citation_accuracy"].as_f64().unwrap_or(f64::NAN),
                100.0 * row["citations_verifiable"].as_f64().unwrap_or(f64::NAN),
                row["report_ms_p50"].as_f64().unwrap_or(f64::NAN),
            ),
        };
    }
    s
}
