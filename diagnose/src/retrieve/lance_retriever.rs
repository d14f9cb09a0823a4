//! Dense retrieval from the LanceDB knowledge table: the fused query is embedded
//! with MiniLM and the table answers its cosine top-k — exact (flat) while the
//! table has no ANN index, through the index once `index_knowledge` built one.
//! `embed_knowledge` and `index_knowledge` are the write side: embed, check, upsert.

use std::path::Path;

use twinvault_schema::record::KnowledgeDoc;

use super::embed::MiniLmEmbedder;
use super::lance_index::{AnnParams, KnowledgeTable, SearchMode};
use super::lance_rows::to_batch;
use super::vector::entry_text;
use super::{Hit, Query, Retriever};
use crate::Result;

/// Rows from which `index_knowledge` builds an ANN index: below it a flat scan
/// of 384 floats a row answers in well under a millisecond per thousand rows.
pub const ANN_MIN_ROWS: usize = 5_000;
/// IVF partitions an ANN search scans, of the 39 a 10 000-row table has: the
/// setting `twinvault bench diagnose` reports (`lance_settings` shows the others).
pub const ANN_NPROBES: usize = 12;

/// The default ANN search settings.
pub const ANN_SEARCH: SearchMode = SearchMode::Ann {
    nprobes: ANN_NPROBES,
};

/// Cosine top-k from a LanceDB knowledge table.
#[derive(Debug)]
pub struct LanceRetriever {
    embedder: MiniLmEmbedder,
    table: KnowledgeTable,
    mode: SearchMode,
}

impl LanceRetriever {
    /// Over `table`: through its ANN index if it has one, else exact.
    pub fn new(table: KnowledgeTable, embedder: MiniLmEmbedder) -> Result<Self> {
        let mode = if table.has_ann_index()? {
            ANN_SEARCH
        } else {
            SearchMode::Exact
        };
        Ok(LanceRetriever {
            embedder,
            table,
            mode,
        })
    }

    /// Over the knowledge table in the LanceDB folder `dir`; `None` when it has none.
    pub fn open(dir: &Path, embedder: MiniLmEmbedder) -> Result<Option<Self>> {
        KnowledgeTable::open(dir)?
            .map(|t| Self::new(t, embedder))
            .transpose()
    }

    /// The same retriever searching with `mode`.
    pub fn with_mode(self, mode: SearchMode) -> Self {
        LanceRetriever { mode, ..self }
    }

    pub fn table(&self) -> &KnowledgeTable {
        &self.table
    }

    pub fn mode(&self) -> SearchMode {
        self.mode
    }
}

impl Retriever for LanceRetriever {
    fn name(&self) -> &'static str {
        "minilm-lance"
    }

    fn search(&self, query: &Query) -> Result<Vec<Hit>> {
        let q = self.embedder.embed_one(&query.text)?;
        self.table
            .search(&q, query.k, query.kind.as_deref(), self.mode)
    }
}

/// What `index_knowledge` wrote.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct IndexedKnowledge {
    /// Rows in the table after the write.
    pub rows: usize,
    /// The table version the write committed.
    pub version: u64,
    /// The ANN index built, when the table reached `ANN_MIN_ROWS`.
    pub ann_index: Option<AnnParams>,
}

/// The vectors of `docs`, in order: each embedded from its `entry_text`.
pub fn embed_knowledge(docs: &[KnowledgeDoc], embedder: &MiniLmEmbedder) -> Result<Vec<Vec<f32>>> {
    let texts: Vec<String> = docs.iter().map(entry_text).collect();
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    embedder.embed(&refs)
}

/// Upserts `docs` with their `vectors` into the knowledge table in the LanceDB
/// folder `dir` (`input` names their source in errors), then builds the ANN
/// index once the table reaches `ANN_MIN_ROWS`. Every vector is checked before
/// anything is written, the table created or the one commit made.
pub fn index_knowledge(
    dir: &Path,
    input: &str,
    docs: &[KnowledgeDoc],
    vectors: &[Vec<f32>],
) -> Result<IndexedKnowledge> {
    to_batch(input, docs, vectors)?;
    let table = KnowledgeTable::open_or_create(dir)?;
    let version = table.upsert(input, docs, vectors)?;
    let rows = table.len()?;
    let ann_index = if rows >= ANN_MIN_ROWS {
        let params = AnnParams::for_rows(rows);
        table.build_ann_index(params)?;
        Some(params)
    } else {
        None
    };
    Ok(IndexedKnowledge {
        rows,
        version,
        ann_index,
    })
}
