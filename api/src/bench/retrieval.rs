//! `twinvault bench diagnose`'s retrieval figures: the LanceDB knowledge table at
//! 10 000 entries — the 118 real MiniLM vectors plus seeded synthetic blends of
//! them — searched top-5 by cosine through its IVF_FLAT index and by exact flat
//! scan, with the report cases' fused queries. Recall@5 is the ANN top-5's share
//! of the exact top-5; latencies are per search, the query already embedded.

use std::time::{Duration, Instant};

use anyhow::Context;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use twinvault_diagnose::knowledge::KnowledgeBase;
use twinvault_diagnose::report::{builtin_cases, fused_query};
use twinvault_diagnose::retrieve::{
    ANN_SEARCH, AnnParams, KnowledgeTable, MiniLmEmbedder, SearchMode, embed_knowledge, lance_dir,
    normalise,
};
use twinvault_schema::record::KnowledgeDoc;

use super::quantile_ms;

/// Entries in the benchmark table, real ones included.
const ENTRIES: usize = 10_000;
/// The top-k compared.
const K: usize = 5;
/// The recall@5 the ANN index must reach against exact search.
const RECALL_GOAL: f64 = 0.99;
/// Per-dimension noise added to a blend: about half a MiniLM coordinate's spread.
const NOISE: f32 = 0.025;
/// IVF partitions probed, cheapest first; the retriever's `ANN_SEARCH` among them.
const NPROBES: [usize; 5] = [2, 4, 8, 12, 20];

/// `n` synthetic entries: two real vectors blended with a seeded weight, plus
/// noise, normalised; each named after its first parent so kinds keep their mix.
fn synthetic(real: &[(KnowledgeDoc, Vec<f32>)], n: usize) -> Vec<(KnowledgeDoc, Vec<f32>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x1a9ce);
    (0..n)
        .map(|i| {
            let (a, b) = (
                &real[rng.gen_range(0..real.len())],
                &real[rng.gen_range(0..real.len())],
            );
            let w: f32 = rng.gen_range(0.5..1.0);
            let v = a.1.iter().zip(&b.1).map(|(x, y)| {
                w * x + (1.0 - w) * y + NOISE * rng.gen_range(-1.0f32..1.0) * 3f32.sqrt()
            });
            let doc = KnowledgeDoc {
                id: format!("synthetic-{i:05}"),
                kind: a.0.kind.clone(),
                standard: "synthetic".into(),
                clause: "-".into(),
                title: a.0.title.clone(),
                text: format!("Synthetic blend of {} and {}.", a.0.id, b.0.id),
                ..KnowledgeDoc::default()
            };
            (doc, normalise(v.collect()))
        })
        .collect()
}

fn ids(hits: &[twinvault_diagnose::retrieve::Hit]) -> Vec<&str> {
    hits.iter().map(|h| h.id.as_str()).collect()
}

/// Each query's top-k under `mode`, and the time of each search.
fn searches(
    table: &KnowledgeTable,
    queries: &[Vec<f32>],
    mode: SearchMode,
) -> anyhow::Result<(Vec<Vec<String>>, Vec<Duration>)> {
    let (mut tops, mut times) = (Vec::new(), Vec::new());
    for q in queries {
        let t = Instant::now();
        let hits = table.search(q, K, None, mode)?;
        times.push(t.elapsed());
        tops.push(ids(&hits).into_iter().map(str::to_string).collect());
    }
    Ok((tops, times))
}

fn recall(exact: &[Vec<String>], ann: &[Vec<String>]) -> f64 {
    let found: usize = exact
        .iter()
        .zip(ann)
        .map(|(e, a)| a.iter().filter(|id| e.contains(id)).count())
        .sum();
    found as f64 / (K * exact.len()).max(1) as f64
}

/// Builds the 10 000-entry table in a scratch folder, measures exact and ANN
/// search over it, and adds the `lance_*` keys to `report`.
pub(crate) fn run(report: &mut serde_json::Value) -> anyhow::Result<()> {
    let kb = KnowledgeBase::builtin();
    let embedder = MiniLmEmbedder::builtin()?;
    let real: Vec<(KnowledgeDoc, Vec<f32>)> = kb
        .docs()
        .iter()
        .cloned()
        .zip(embed_knowledge(kb.docs(), &embedder)?)
        .collect();
    let mut entries = synthetic(&real, ENTRIES - real.len());
    entries.extend(real);
    let texts: Vec<String> = builtin_cases()
        .iter()
        .map(|c| fused_query(&c.input, true))
        .collect();
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    let queries = embedder.embed(&refs)?;

    let scratch = super::scratch_dir("twinvault-bench-lance", None).context("scratch folder")?;
    let table = KnowledgeTable::open_or_create(&lance_dir(scratch.path()))?;
    let (docs, vectors): (Vec<KnowledgeDoc>, Vec<Vec<f32>>) = entries.into_iter().unzip();
    let t = Instant::now();
    table.upsert("bench entries", &docs, &vectors)?;
    let upsert_s = t.elapsed().as_secs_f64();
    let params = AnnParams::for_rows(table.len()?);
    let t = Instant::now();
    table.build_ann_index(params)?;
    let index_s = t.elapsed().as_secs_f64();

    let (exact, exact_t) = searches(&table, &queries, SearchMode::Exact)?;
    let mut grid = Vec::new();
    for nprobes in NPROBES {
        let mode = SearchMode::Ann { nprobes };
        let (ann, ann_t) = searches(&table, &queries, mode)?;
        let r = recall(&exact, &ann);
        let row = json!({
            "nprobes": nprobes, "recall_at_5": r,
            "query_p50_ms": quantile_ms(&ann_t, 0.5), "query_p99_ms": quantile_ms(&ann_t, 0.99),
            "default": mode == ANN_SEARCH,
        });
        grid.push(row);
    }
    // The headline is what `LanceRetriever` searches with; the grid shows the trade-off.
    let chosen = grid
        .iter()
        .find(|row| row["default"] == true)
        .cloned()
        .context("the retriever's ANN settings are among NPROBES")?;
    let recall_at_5 = chosen["recall_at_5"].as_f64().unwrap_or(f64::NAN);
    report["lance_entries"] = json!(table.len()?);
    report["lance_queries"] = json!(queries.len());
    report["lance_index"] = json!({"type": "IVF_FLAT", "distance": "cosine",
        "partitions": params.partitions});
    report["lance_upsert_s"] = json!(upsert_s);
    report["lance_index_build_s"] = json!(index_s);
    report["lance_nprobes"] = chosen["nprobes"].clone();
    report["lance_recall_at_5"] = json!(recall_at_5);
    report["lance_query_p50_ms"] = chosen["query_p50_ms"].clone();
    report["lance_query_p99_ms"] = chosen["query_p99_ms"].clone();
    report["lance_exact_query_p50_ms"] = json!(quantile_ms(&exact_t, 0.5));
    report["lance_exact_query_p99_ms"] = json!(quantile_ms(&exact_t, 0.99));
    report["lance_settings"] = json!(grid);
    report["goals"]["lance_recall_at_5"] = json!(RECALL_GOAL);
    report["met"]["lance_recall_at_5"] = json!(recall_at_5 >= RECALL_GOAL);
    Ok(())
}

/// One line of text for the retrieval figures in `report`.
pub(crate) fn summary(report: &serde_json::Value) -> String {
    let f = |key: &str| report[key].as_f64().unwrap_or(f64::NAN);
    format!(
        "\n  LanceDB, {} entries: recall@5 {:.3} (IVF_FLAT, nprobes {}), query p50 {:.2} ms, exact p50 {:.2} ms",
        report["lance_entries"],
        f("lance_recall_at_5"),
        report["lance_nprobes"],
        f("lance_query_p50_ms"),
        f("lance_exact_query_p50_ms"),
    )
}
