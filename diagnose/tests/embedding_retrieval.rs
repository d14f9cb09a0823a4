//! The embedding retriever end to end: all-MiniLM-L6-v2 (int8 ONNX) run from Rust
//! matches the Python export's embeddings, ranks by meaning, and its recall@5 on
//! the report cases is measured beside BM25's and the hybrid's.
//!
//! These tests need ONNX Runtime (`bash tools/setup.sh` installs it, or set
//! `ORT_DYLIB_PATH`); without it they fail with that instruction.

use std::collections::HashSet;
use std::sync::OnceLock;

use serde::Deserialize;
use twinvault_diagnose::knowledge::KnowledgeBase;
use twinvault_diagnose::report::{builtin_cases, fused_query};
use twinvault_diagnose::retrieve::{
    Bm25Retriever, EmbeddingRetriever, HybridRetriever, Query, Retriever, cosine,
};

/// One embedder and index per test binary: loading and embedding the base takes seconds.
fn retriever() -> &'static EmbeddingRetriever {
    static R: OnceLock<EmbeddingRetriever> = OnceLock::new();
    R.get_or_init(|| EmbeddingRetriever::builtin().unwrap_or_else(|e| panic!("{e}")))
}

#[derive(Deserialize)]
struct Reference {
    sentences: Vec<String>,
    reference: Vec<Vec<f32>>,
    fp32_onnx: Vec<Vec<f32>>,
    int8_onnx: Vec<Vec<f32>>,
}

#[test]
fn rust_embeddings_match_the_python_export() {
    let fixture: Reference =
        serde_json::from_str(include_str!("fixtures/minilm_reference.json")).unwrap();
    let texts: Vec<&str> = fixture.sentences.iter().map(String::as_str).collect();
    let ours = retriever().embedder().embed(&texts).unwrap();
    for (i, v) in ours.iter().enumerate() {
        let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
        let (int8, fp32, torch) = (
            cosine(v, &fixture.int8_onnx[i]),
            cosine(v, &fixture.fp32_onnx[i]),
            cosine(v, &fixture.reference[i]),
        );
        println!("sentence {i}: cosine to python int8 {int8:.5}, fp32 {fp32:.5}, torch {torch:.5}");
        assert_eq!(v.len(), 384);
        assert!((norm - 1.0).abs() < 1e-4, "norm {norm}");
        // ONNX Runtime's int8 kernels differ by CPU: on an AVX2-only EPYC the
        // fixture's int8 vectors (exported elsewhere) are matched at 0.986–0.990,
        // by Python's onnxruntime there as by this crate, so the bound is 0.98.
        assert!(
            int8 >= 0.98,
            "sentence {i}: cosine {int8} to the Python int8 output"
        );
        assert!(
            torch >= 0.95,
            "sentence {i}: cosine {torch} to the fp32 PyTorch reference"
        );
    }
}

fn tagged(kb: &KnowledgeBase, id: &str, class: &str) -> bool {
    let tag = format!("class:{class}");
    kb.get(id).is_some_and(|d| d.applies_to.contains(&tag))
}

#[test]
fn a_crack_query_ranks_crack_provisions_above_spalling_ones() {
    let kb = KnowledgeBase::builtin();
    let hits = retriever()
        .search(&Query {
            text: "crack 0.3 mm wide across the web of a reinforced concrete girder".into(),
            kind: Some("provision".into()),
            k: 200,
        })
        .unwrap();
    let rank_of = |want: &str, not: &str| {
        hits.iter()
            .position(|h| tagged(kb, &h.id, want) && !tagged(kb, &h.id, not))
            .unwrap_or(usize::MAX)
    };
    let (crack, spalling) = (rank_of("crack", "spalling"), rank_of("spalling", "crack"));
    println!("best crack-only provision at rank {crack}, best spalling-only at rank {spalling}");
    assert!(crack < spalling, "{hits:?}");
    assert!(
        hits[..3].iter().all(|h| tagged(kb, &h.id, "crack")),
        "top 3 should all apply to cracks: {:?}",
        &hits[..3]
    );
    assert!(hits.windows(2).all(|w| w[0].score >= w[1].score));
}

/// Mean recall@5 of the reference citations that are provisions, over the report cases.
fn recall_at_5(retriever: &dyn Retriever) -> (f64, usize) {
    let kb = KnowledgeBase::builtin();
    let mut recalls = Vec::new();
    for case in builtin_cases() {
        let wanted: HashSet<&str> = case
            .reference
            .citations
            .iter()
            .map(String::as_str)
            .filter(|id| kb.get(id).is_some_and(|d| d.kind == "provision"))
            .collect();
        if wanted.is_empty() {
            continue;
        }
        let query = Query {
            text: fused_query(&case.input, true),
            kind: Some("provision".into()),
            k: 5,
        };
        let hits = retriever.search(&query).unwrap();
        let found = hits
            .iter()
            .filter(|h| wanted.contains(h.id.as_str()))
            .count();
        recalls.push(found as f64 / wanted.len() as f64);
    }
    (
        recalls.iter().sum::<f64>() / recalls.len() as f64,
        recalls.len(),
    )
}

#[test]
fn recall_at_5_on_the_report_cases() {
    let kb = KnowledgeBase::builtin();
    let (bm25, n) = recall_at_5(&Bm25Retriever::new(kb));
    let (embedding, _) = recall_at_5(retriever());
    let hybrid = HybridRetriever::new(vec![
        Box::new(Bm25Retriever::new(kb)),
        Box::new(EmbeddingRetriever::builtin().unwrap()),
    ]);
    let (fused, _) = recall_at_5(&hybrid);
    println!(
        "recall@5 over {n} report cases: bm25 {bm25:.3}, minilm cosine {embedding:.3}, hybrid rrf {fused:.3}"
    );
    // Floors a little under the measured values, to catch a regression, not to flatter.
    assert!(bm25 >= FLOOR_BM25, "bm25 recall@5 {bm25}");
    assert!(
        embedding >= FLOOR_EMBEDDING,
        "embedding recall@5 {embedding}"
    );
    assert!(fused >= FLOOR_HYBRID, "hybrid recall@5 {fused}");
}

// Measured: bm25 0.969, minilm cosine 0.728, hybrid rrf 0.857 (112 cases). The
// knowledge texts and the fused query share their wording, which favours BM25.
const FLOOR_BM25: f64 = 0.95;
const FLOOR_EMBEDDING: f64 = 0.70;
const FLOOR_HYBRID: f64 = 0.83;
