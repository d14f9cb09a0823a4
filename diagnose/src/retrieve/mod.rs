//! Retrieval of knowledge entries for a defect (seed §3.4): a query fusing the
//! defect class, component, location and measured geometry, answered with the
//! top-k entries. `Bm25Retriever` is the exact lexical backend;
//! `EmbeddingRetriever` is equation 20's cosine over all-MiniLM-L6-v2 sentence
//! embeddings (ONNX Runtime, exact search in memory): it embeds `Query::text`
//! and reports the cosine as `Hit::score`. `LanceRetriever` answers the same
//! from the store's LanceDB table (`KnowledgeTable`: documents, metadata and
//! vectors; exact flat search, or IVF_FLAT once large), which `index_knowledge`
//! fills. `HybridRetriever` fuses rankings by reciprocal rank.

mod bm25;
mod embed;
mod hybrid;
mod lance_index;
mod lance_retriever;
mod lance_rows;
mod lance_runtime;
mod vector;

pub use crate::onnx_runtime::{ONNXRUNTIME_WHEEL, library_in_venv, library_path};
pub use bm25::Bm25Retriever;
pub use embed::{MAX_TOKENS, MODEL_DIR, MiniLmEmbedder, cosine, normalise};
pub use hybrid::{HybridRetriever, RRF_K, reciprocal_rank_fusion};
pub use lance_index::{
    AnnParams, KNOWLEDGE_TABLE, KnowledgeTable, LANCE_DIR, SearchMode, lance_dir,
};
pub use lance_retriever::{
    ANN_MIN_ROWS, ANN_NPROBES, ANN_SEARCH, IndexedKnowledge, LanceRetriever, embed_knowledge,
    index_knowledge,
};
pub use lance_rows::{EMBEDDING_DIM, knowledge_schema};
pub use vector::{EmbeddingRetriever, entry_text};

use crate::Result;

/// What to look for.
#[derive(Clone, Debug, PartialEq)]
pub struct Query {
    /// The fused query text (what an embedding backend embeds).
    pub text: String,
    /// Only entries of this kind ("provision" or "case"); `None` for all.
    pub kind: Option<String>,
    /// How many entries to return at most.
    pub k: usize,
}

/// One retrieved entry, best first.
#[derive(Clone, Debug, PartialEq)]
pub struct Hit {
    /// The knowledge document's id.
    pub id: String,
    /// Backend-specific relevance (BM25 score, or cosine similarity); higher is better.
    pub score: f64,
}

/// A retrieval backend over a knowledge base.
pub trait Retriever: Send + Sync + std::fmt::Debug {
    /// The backend's name, for reports and benchmarks.
    fn name(&self) -> &'static str;
    /// The top `query.k` entries, best first; ties broken by id for determinism.
    fn search(&self, query: &Query) -> Result<Vec<Hit>>;
}

/// Words too common in the knowledge texts to tell entries apart.
const STOP_WORDS: [&str; 24] = [
    "a", "an", "and", "are", "as", "at", "be", "by", "for", "from", "in", "is", "it", "its", "of",
    "on", "or", "so", "than", "that", "the", "this", "to", "with",
];

/// Lower-case terms: runs of letters and digits, a `.` kept between digits
/// (`0.30`, `7.1n`), stop words dropped.
pub fn terms(text: &str) -> Vec<String> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut word = String::new();
    for (i, &c) in chars.iter().enumerate() {
        let inner_dot = c == '.'
            && i > 0
            && chars[i - 1].is_ascii_digit()
            && chars.get(i + 1).is_some_and(|n| n.is_alphanumeric());
        if c.is_alphanumeric() || inner_dot {
            word.extend(c.to_lowercase());
        } else if !word.is_empty() {
            out.push(std::mem::take(&mut word));
        }
    }
    if !word.is_empty() {
        out.push(word);
    }
    out.retain(|w| !STOP_WORDS.contains(&w.as_str()));
    out
}
