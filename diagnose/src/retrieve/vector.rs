//! Exact dense retrieval (seed equation 20): every knowledge entry is embedded
//! once when the retriever is built, the fused query is embedded per search, and
//! entries are ranked by the cosine between the two vectors — no approximate
//! index, since the base holds a few hundred entries at most.

use twinvault_schema::record::KnowledgeDoc;

use super::embed::{MiniLmEmbedder, cosine};
use super::lance_index::KnowledgeTable;
use super::{Hit, Query, Retriever};
use crate::Result;
use crate::knowledge::KnowledgeBase;

#[derive(Debug)]
struct Entry {
    id: String,
    kind: String,
    vector: Vec<f32>,
}

/// Cosine top-k over sentence embeddings of a knowledge base snapshot.
#[derive(Debug)]
pub struct EmbeddingRetriever {
    embedder: MiniLmEmbedder,
    entries: Vec<Entry>,
}

/// The text an entry is embedded from: what it is about, then what it says.
pub fn entry_text(doc: &KnowledgeDoc) -> String {
    // Tag values ("crack", "girder", "XD3") name what the entry applies to in the
    // query's words: recall@5 0.683 without them, 0.728 with (0.679 with the keys too).
    // Cited ids and condition states of cases are not words a query would share.
    let tags: Vec<String> = doc
        .applies_to
        .iter()
        .filter_map(|t| t.split_once(':'))
        .filter(|(key, _)| !matches!(*key, "cites" | "cs"))
        .map(|(_, value)| value.replace('_', " "))
        .collect();
    format!(
        "{}. {} {}. {} {}",
        doc.title,
        doc.standard,
        doc.clause,
        tags.join(" "),
        doc.text
    )
}

impl EmbeddingRetriever {
    /// Embeds every entry of `kb` with `embedder`.
    pub fn new(kb: &KnowledgeBase, embedder: MiniLmEmbedder) -> Result<Self> {
        let texts: Vec<String> = kb.docs().iter().map(entry_text).collect();
        let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
        let vectors = embedder.embed(&refs)?;
        let entries = kb
            .docs()
            .iter()
            .zip(vectors)
            .map(|(d, vector)| Entry {
                id: d.id.clone(),
                kind: d.kind.clone(),
                vector,
            })
            .collect();
        Ok(EmbeddingRetriever { embedder, entries })
    }

    /// Over the documents and vectors of a LanceDB knowledge table: nothing is re-embedded.
    pub fn from_table(table: &KnowledgeTable, embedder: MiniLmEmbedder) -> Result<Self> {
        let entries = table
            .documents()?
            .into_iter()
            .map(|(d, vector)| Entry {
                id: d.id,
                kind: d.kind,
                vector,
            })
            .collect();
        Ok(EmbeddingRetriever { embedder, entries })
    }

    /// Over the compiled-in knowledge base with the source tree's model.
    pub fn builtin() -> Result<Self> {
        Self::new(KnowledgeBase::builtin(), MiniLmEmbedder::builtin()?)
    }

    pub fn embedder(&self) -> &MiniLmEmbedder {
        &self.embedder
    }
}

impl Retriever for EmbeddingRetriever {
    fn name(&self) -> &'static str {
        "minilm-cosine"
    }

    fn search(&self, query: &Query) -> Result<Vec<Hit>> {
        let q = self.embedder.embed_one(&query.text)?;
        let mut hits: Vec<Hit> = self
            .entries
            .iter()
            .filter(|e| query.kind.as_ref().is_none_or(|k| &e.kind == k))
            .map(|e| Hit {
                id: e.id.clone(),
                score: f64::from(cosine(&q, &e.vector)),
            })
            .collect();
        hits.sort_by(|a, b| b.score.total_cmp(&a.score).then_with(|| a.id.cmp(&b.id)));
        hits.truncate(query.k);
        Ok(hits)
    }
}
