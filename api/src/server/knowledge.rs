//! The Knowledge service: top-k code provisions and expert cases for a defect
//! description, over the knowledge base loaded once at server start (the store's
//! ingested documents, else the bundled ones) behind a `Retriever` trait object:
//! BM25 by default, or MiniLM cosine from the store's LanceDB table, alone or
//! fused with BM25. Embedding and LanceDB searches run on the blocking pool, so
//! they do not stall the server's async workers; BM25 answers in place.

use std::sync::Arc;

use tonic::{Request, Response, Status};
use twinvault_diagnose::knowledge::{KnowledgeBase, tag_values};
use twinvault_diagnose::rate::Case;
use twinvault_diagnose::report::{DefectInput, fused_query};
use twinvault_diagnose::retrieve::{Query, Retriever, terms};
use twinvault_schema::api::knowledge_server::Knowledge;
use twinvault_schema::api::{KnowledgeHit, SearchRequest, SearchResponse};
use twinvault_schema::record::{DefectClass, KnowledgeDoc};
use twinvault_store::Store;

pub use crate::knowledge::KnowledgeBackend;
use crate::knowledge::{self, store_knowledge};

use super::Shared;
use super::auth::{Action, Caller};
use super::status::{from_diagnose, invalid};

/// Most entries one search returns.
pub const MAX_K: u32 = 50;

/// The knowledge base and the retriever over it, shared by every handler.
#[derive(Debug)]
pub(crate) struct KnowledgeIndex {
    pub kb: KnowledgeBase,
    pub retriever: Box<dyn Retriever>,
    /// The retriever embeds or calls LanceDB: searches go to the blocking pool.
    /// BM25 is in memory and answers on the async worker, which keeps p99 low.
    pub blocking: bool,
}

impl KnowledgeIndex {
    /// The store's knowledge ([`store_knowledge`]) searched by `backend`.
    pub fn load(store: &Store, backend: KnowledgeBackend) -> anyhow::Result<Arc<Self>> {
        let kb = store_knowledge(store)?;
        let retriever = knowledge::retriever(store, &kb, backend)?;
        Ok(Arc::new(KnowledgeIndex {
            kb,
            retriever,
            blocking: backend.is_dense(),
        }))
    }
}

/// The diagnose spelling (`exposed_rebar`) of a proto class; `None` for
/// UNSPECIFIED, INVALID_ARGUMENT for a number that is no class.
pub(crate) fn class_name(class: i32) -> Result<Option<String>, Status> {
    match DefectClass::try_from(class) {
        Ok(DefectClass::Unspecified) => Ok(None),
        Ok(_) => Ok(Some(twinvault_schema::labels::defect_class(class))),
        Err(_) => Err(invalid("class", format!("{class}: not a defect class"))),
    }
}

/// Whether `doc` is tagged for `value` under `key`, or not limited by that key.
fn fits(doc: &KnowledgeDoc, key: &str, value: &str) -> bool {
    value.is_empty() || {
        let mut tagged = tag_values(doc, key).peekable();
        tagged.peek().is_none() || tagged.any(|t| t == value)
    }
}

fn measured(field: &str, value: Option<f64>) -> Result<Option<f64>, Status> {
    match value {
        Some(v) if !(v.is_finite() && v >= 0.0) => Err(invalid(field, format!("{v}: not ≥ 0"))),
        v => Ok(v),
    }
}

#[derive(Debug, Clone)]
pub struct KnowledgeService(pub(crate) Shared);

#[tonic::async_trait]
impl Knowledge for KnowledgeService {
    async fn search(
        &self,
        request: Request<SearchRequest>,
    ) -> Result<Response<SearchResponse>, Status> {
        Caller::of(&request)?.may(Action::Read)?;
        let req = request.into_inner();
        if !(1..=MAX_K).contains(&req.k) {
            return Err(invalid("k", format!("{}: not in 1..={MAX_K}", req.k)));
        }
        let kind = match req.kind.as_str() {
            "" => None,
            "provision" | "case" => Some(req.kind.clone()),
            other => return Err(invalid("kind", format!("{other:?}: not provision or case"))),
        };
        let class = class_name(req.class)?.unwrap_or_default();
        // The report generator's query fusion, so searches match what reports cite.
        let input = DefectInput {
            defect: Case {
                class: class.clone(),
                material: req.material.clone(),
                width_mm: measured("width_mm", req.width_mm)?,
                length_mm: measured("length_mm", req.length_mm)?,
                depth_mm: measured("depth_mm", req.depth_mm)?,
                ..Case::default()
            },
            component: req.component.clone(),
            location: req.query.clone(),
            ..DefectInput::default()
        };
        let text = fused_query(&input, true);
        if terms(&text).is_empty() {
            return Err(invalid("query", "empty: give words or structured fields"));
        }
        let index = self.0.knowledge.clone();
        let filtered = !(class.is_empty() && req.material.is_empty() && req.component.is_empty());
        // Filters drop entries after ranking, so rank the whole base first.
        let k = if filtered {
            index.kb.docs().len()
        } else {
            req.k as usize
        };
        let query = Query {
            text: text.clone(),
            kind,
            k,
        };
        let hits = if index.blocking {
            let searcher = index.clone();
            tokio::task::spawn_blocking(move || searcher.retriever.search(&query))
                .await
                .map_err(|e| Status::internal(format!("knowledge search: {e}")))?
        } else {
            index.retriever.search(&query)
        }
        .map_err(from_diagnose)?;
        let hits = hits
            .into_iter()
            .filter_map(|h| index.kb.get(&h.id).map(|d| (h, d)))
            .filter(|(_, d)| {
                fits(d, "class", &class)
                    && fits(d, "material", &req.material)
                    && fits(d, "component", &req.component)
            })
            .take(req.k as usize)
            .map(|(h, d)| KnowledgeHit {
                id: h.id,
                kind: d.kind.clone(),
                standard: d.standard.clone(),
                clause: d.clause.clone(),
                title: d.title.clone(),
                score: h.score,
            })
            .collect();
        Ok(Response::new(SearchResponse {
            hits,
            retriever: index.retriever.name().to_string(),
            query_text: text,
        }))
    }
}
