//! The LanceDB knowledge table on a real folder: documents come back with their
//! metadata and vectors, a reopened folder finds its table, bad vectors are
//! refused with nothing written, and the table's exact cosine top-5 equals the
//! in-memory retriever's on the real knowledge base and report-case queries.
//!
//! The last test needs ONNX Runtime (`bash tools/setup.sh`, or `ORT_DYLIB_PATH`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use twinvault_diagnose::knowledge::KnowledgeBase;
use twinvault_diagnose::report::{builtin_cases, fused_query};
use twinvault_diagnose::retrieve::{
    EMBEDDING_DIM, EmbeddingRetriever, KnowledgeTable, LanceRetriever, MiniLmEmbedder, Query,
    Retriever, SearchMode, embed_knowledge, index_knowledge, lance_dir, normalise,
};
use twinvault_schema::record::KnowledgeDoc;

/// Seeded unit vectors, one per document: round trips need no model.
fn unit_vectors(n: usize, seed: u64) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            normalise(
                (0..EMBEDDING_DIM)
                    .map(|_| rng.gen_range(-1.0..1.0))
                    .collect(),
            )
        })
        .collect()
}

fn builtin_docs() -> Vec<KnowledgeDoc> {
    KnowledgeBase::builtin().docs().to_vec()
}

#[test]
fn documents_round_trip_with_their_metadata_and_upserts_replace_by_id() {
    let store = tempfile::tempdir().unwrap();
    let dir = lance_dir(store.path());
    let docs = builtin_docs();
    let vectors = unit_vectors(docs.len(), 1);
    let written = index_knowledge(&dir, "kb", &docs, &vectors).unwrap();
    assert_eq!((written.rows, written.ann_index), (docs.len(), None));
    assert!(dir.join("knowledge.lance").is_dir(), "{}", dir.display());

    let table = KnowledgeTable::open(&dir).unwrap().expect("the table");
    let mut want: Vec<(KnowledgeDoc, Vec<f32>)> = docs.iter().cloned().zip(vectors).collect();
    want.sort_by(|a, b| a.0.id.cmp(&b.0.id));
    let got = table.documents().unwrap();
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        assert_eq!(g, w, "{}", w.0.id);
    }
    assert!(got.iter().any(|(d, _)| !d.thresholds.is_empty()));
    assert!(got.iter().any(|(d, _)| d.kind == "case"));

    // The same id again replaces its row in one new version; nothing is duplicated.
    let mut revised = want[0].0.clone();
    revised.text = "Revised text.".into();
    let before = table.version().unwrap();
    let version = table
        .upsert("revision", &[revised.clone()], &unit_vectors(1, 2))
        .unwrap();
    assert_eq!(version, before + 1);
    assert_eq!(table.len().unwrap(), docs.len());
    let first = table.documents().unwrap().remove(0).0;
    assert_eq!(first, revised);
}

#[test]
fn reopening_the_folder_finds_the_table() {
    let store = tempfile::tempdir().unwrap();
    let dir = lance_dir(store.path());
    assert!(KnowledgeTable::open(&dir).unwrap().is_none());
    let docs = builtin_docs();
    let vectors = unit_vectors(docs.len(), 3);
    let version = {
        let table = KnowledgeTable::open_or_create(&dir).unwrap();
        table.upsert("kb", &docs, &vectors).unwrap()
    };
    let table = KnowledgeTable::open(&dir).unwrap().expect("reopened");
    assert_eq!(table.version().unwrap(), version);
    assert_eq!(table.len().unwrap(), docs.len());
    // The exact search finds a stored vector as its own nearest row.
    let hits = table
        .search(&vectors[7], 5, None, SearchMode::Exact)
        .unwrap();
    assert_eq!(hits[0].id, docs[7].id);
    assert!((hits[0].score - 1.0).abs() < 1e-5, "{hits:?}");
    assert!(hits.windows(2).all(|w| w[0].score >= w[1].score));
    let cases = table
        .search(&vectors[7], 200, Some("case"), SearchMode::Exact)
        .unwrap();
    let kb = KnowledgeBase::builtin();
    assert_eq!(cases.len(), kb.of_kind("case").count());
    assert!(cases.iter().all(|h| kb.get(&h.id).unwrap().kind == "case"));
}

#[test]
fn a_bad_vector_dimension_is_refused_and_nothing_is_written() {
    let store = tempfile::tempdir().unwrap();
    let dir = lance_dir(store.path());
    let docs = builtin_docs();
    let mut vectors = unit_vectors(docs.len(), 4);
    vectors[5].truncate(128);
    let err = index_knowledge(&dir, "provisions.jsonl", &docs, &vectors).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("provisions.jsonl"), "{msg}");
    assert!(
        msg.contains(&format!("vector of {:?}", docs[5].id)),
        "{msg}"
    );
    assert!(msg.contains("has 128 values; the index holds 384"), "{msg}");
    assert!(
        KnowledgeTable::open(&dir).unwrap().is_none(),
        "no table made"
    );

    // Into an existing table: refused before the commit, the version stays.
    vectors[5] = unit_vectors(1, 5).remove(0);
    let table = KnowledgeTable::open_or_create(&dir).unwrap();
    let version = table.upsert("kb", &docs, &vectors).unwrap();
    vectors[9][3] = f32::NAN;
    let err = table.upsert("kb", &docs, &vectors).unwrap_err();
    assert!(err.to_string().contains("value 3 is not finite"), "{err}");
    let err = table
        .search(&[0.5; 12], 5, None, SearchMode::Exact)
        .unwrap_err();
    assert!(err.to_string().contains("has 12 values"), "{err}");
    assert_eq!(table.version().unwrap(), version);
    assert_eq!(table.len().unwrap(), docs.len());
}

#[test]
fn lance_top5_equals_the_in_memory_exact_top5_on_the_knowledge_base() {
    let kb = KnowledgeBase::builtin();
    let embedder = MiniLmEmbedder::builtin().unwrap_or_else(|e| panic!("{e}"));
    let vectors = embed_knowledge(kb.docs(), &embedder).unwrap();
    let store = tempfile::tempdir().unwrap();
    let dir = lance_dir(store.path());
    index_knowledge(&dir, "builtin knowledge", kb.docs(), &vectors).unwrap();
    let lance = LanceRetriever::open(&dir, embedder)
        .unwrap()
        .expect("table");
    assert_eq!(lance.mode(), SearchMode::Exact);
    let memory = EmbeddingRetriever::new(kb, MiniLmEmbedder::builtin().unwrap()).unwrap();
    let (mut compared, mut near_ties) = (0, 0);
    for case in builtin_cases() {
        for kind in [Some("provision"), None] {
            let query = Query {
                text: fused_query(&case.input, true),
                kind: kind.map(str::to_string),
                k: 5,
            };
            let (got, want) = (
                lance.search(&query).unwrap(),
                memory.search(&query).unwrap(),
            );
            assert_eq!(got.len(), 5);
            for (g, w) in got.iter().zip(&want) {
                assert!((g.score - w.score).abs() < 1e-4, "{g:?} vs {w:?}");
                // Ids may swap only where two cosines agree to float rounding.
                if g.id != w.id {
                    assert!((g.score - w.score).abs() < 1e-5, "{got:?} vs {want:?}");
                    near_ties += 1;
                }
            }
            compared += 1;
        }
    }
    println!("{compared} top-5 lists compared, {near_ties} near-tie swaps");
    assert_eq!(compared, 2 * builtin_cases().len());
    // Over the table's stored vectors, the in-memory retriever ranks identically.
    let stored = EmbeddingRetriever::from_table(lance.table(), MiniLmEmbedder::builtin().unwrap());
    let query = Query {
        text: "crack 0.3 mm wide in a reinforced concrete girder".into(),
        kind: None,
        k: 5,
    };
    let ids = |hits: Vec<twinvault_diagnose::retrieve::Hit>| -> Vec<String> {
        hits.into_iter().map(|h| h.id).collect()
    };
    assert_eq!(
        ids(stored.unwrap().search(&query).unwrap()),
        ids(lance.search(&query).unwrap())
    );
}

#[test]
fn an_ann_index_probing_every_partition_finds_the_exact_top5() {
    let store = tempfile::tempdir().unwrap();
    let dir = lance_dir(store.path());
    let base = builtin_docs();
    // 600 rows: enough for LanceDB to train two IVF partitions from its sample.
    let docs: Vec<KnowledgeDoc> = (0..600)
        .map(|i| KnowledgeDoc {
            id: format!("row-{i:04}"),
            ..base[i % base.len()].clone()
        })
        .collect();
    let vectors = unit_vectors(docs.len(), 6);
    let table = KnowledgeTable::open_or_create(&dir).unwrap();
    table.upsert("rows", &docs, &vectors).unwrap();
    assert!(!table.has_ann_index().unwrap());
    let params = twinvault_diagnose::retrieve::AnnParams::for_rows(docs.len());
    assert_eq!(params.partitions, 2);
    table.build_ann_index(params).unwrap();
    assert!(table.has_ann_index().unwrap());
    for q in unit_vectors(5, 7) {
        let exact = table.search(&q, 5, None, SearchMode::Exact).unwrap();
        let ann = table
            .search(&q, 5, None, SearchMode::Ann { nprobes: 2 })
            .unwrap();
        let ids = |h: &[twinvault_diagnose::retrieve::Hit]| -> Vec<String> {
            h.iter().map(|h| h.id.clone()).collect()
        };
        assert_eq!(ids(&ann), ids(&exact));
    }
}
