//! The knowledge base a store answers from (its ingested documents, else the
//! bundled ones) and the retriever over it: BM25 in memory, MiniLM cosine top-k
//! from the store's LanceDB table (equation 20), or both fused by rank. The
//! diagnose job and the Knowledge service choose the same way.

use twinvault_diagnose::knowledge::KnowledgeBase;
use twinvault_diagnose::retrieve::{
    Bm25Retriever, HybridRetriever, LanceRetriever, MiniLmEmbedder, Retriever, lance_dir,
};
use twinvault_store::Store;

/// Which retriever finds the provisions and cases.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum KnowledgeBackend {
    /// Exact BM25 over the loaded base: no model, no table.
    #[default]
    Bm25,
    /// MiniLM cosine from the store's LanceDB knowledge table.
    Lance,
    /// BM25 and the LanceDB cosine fused by reciprocal rank.
    Hybrid,
}

impl KnowledgeBackend {
    /// Its retriever's name, as the retriever gives it.
    pub fn name(self) -> &'static str {
        match self {
            KnowledgeBackend::Bm25 => "bm25",
            KnowledgeBackend::Lance => "minilm-lance",
            KnowledgeBackend::Hybrid => "hybrid-rrf",
        }
    }

    /// Whether its searches embed or call LanceDB (slow next to BM25).
    pub fn is_dense(self) -> bool {
        self != KnowledgeBackend::Bm25
    }
}

/// The store's ingested documents when there are any, else the bundled base.
pub fn store_knowledge(store: &Store) -> anyhow::Result<KnowledgeBase> {
    let ids = store.knowledge_ids()?;
    if ids.is_empty() {
        return Ok(KnowledgeBase::builtin().clone());
    }
    let docs = (ids.iter())
        .filter_map(|id| store.knowledge_doc(id).transpose())
        .collect::<Result<Vec<_>, _>>()?;
    Ok(KnowledgeBase::new(docs)?)
}

/// The retriever `backend` over `kb`, whose dense part reads the store's table.
pub fn retriever(
    store: &Store,
    kb: &KnowledgeBase,
    backend: KnowledgeBackend,
) -> anyhow::Result<Box<dyn Retriever>> {
    Ok(match backend {
        KnowledgeBackend::Bm25 => Box::new(Bm25Retriever::new(kb)),
        KnowledgeBackend::Lance => Box::new(lance_retriever(store)?),
        KnowledgeBackend::Hybrid => Box::new(HybridRetriever::new(vec![
            Box::new(Bm25Retriever::new(kb)),
            Box::new(lance_retriever(store)?),
        ])),
    })
}

/// The MiniLM retriever over the store's LanceDB table, which `ingest kb` fills.
fn lance_retriever(store: &Store) -> anyhow::Result<LanceRetriever> {
    let dir = lance_dir(store.root());
    let embedder = MiniLmEmbedder::builtin()?;
    LanceRetriever::open(&dir, embedder)?.ok_or_else(|| {
        anyhow::anyhow!(
            "{}: no LanceDB knowledge table; run `twinvault ingest kb` first",
            dir.display()
        )
    })
}
