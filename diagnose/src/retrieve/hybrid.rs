//! Hybrid retrieval: reciprocal-rank fusion (Cormack et al. 2009) of any
//! retrievers, typically BM25 and the embedding cosine. Each entry scores
//! Σ 1 / (k₀ + rank) over the rankings it appears in (rank from 1, k₀ = 60), so
//! the backends' incomparable scores never mix, only their orders.

use std::collections::HashMap;

use super::{Hit, Query, Retriever};
use crate::Result;

/// The fusion constant of the original paper: damps the weight of the top ranks.
pub const RRF_K: f64 = 60.0;
/// How deep each backend's ranking is read before fusing, at least.
const DEPTH: usize = 50;

/// Reciprocal-rank fusion of several retrievers.
#[derive(Debug)]
pub struct HybridRetriever {
    parts: Vec<Box<dyn Retriever>>,
}

impl HybridRetriever {
    /// Fuses the rankings of `parts` (e.g. `Bm25Retriever` and `EmbeddingRetriever`).
    pub fn new(parts: Vec<Box<dyn Retriever>>) -> Self {
        HybridRetriever { parts }
    }
}

/// The fused ranking of `rankings` (each best first), cut to `k`; ties broken by id.
pub fn reciprocal_rank_fusion(rankings: &[Vec<Hit>], k: usize) -> Vec<Hit> {
    let mut scores: HashMap<&str, f64> = HashMap::new();
    for ranking in rankings {
        for (rank, hit) in ranking.iter().enumerate() {
            *scores.entry(hit.id.as_str()).or_insert(0.0) += 1.0 / (RRF_K + rank as f64 + 1.0);
        }
    }
    let mut hits: Vec<Hit> = scores
        .into_iter()
        .map(|(id, score)| Hit {
            id: id.to_string(),
            score,
        })
        .collect();
    hits.sort_by(|a, b| b.score.total_cmp(&a.score).then_with(|| a.id.cmp(&b.id)));
    hits.truncate(k);
    hits
}

impl Retriever for HybridRetriever {
    fn name(&self) -> &'static str {
        "hybrid-rrf"
    }

    fn search(&self, query: &Query) -> Result<Vec<Hit>> {
        let deep = Query {
            k: query.k.max(DEPTH),
            ..query.clone()
        };
        let rankings = self
            .parts
            .iter()
            .map(|p| p.search(&deep))
            .collect::<Result<Vec<_>>>()?;
        Ok(reciprocal_rank_fusion(&rankings, query.k))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ranking(ids: &[&str]) -> Vec<Hit> {
        let hit = |(i, id): (usize, &&str)| Hit {
            id: id.to_string(),
            score: 10.0 - i as f64,
        };
        ids.iter().enumerate().map(hit).collect()
    }

    #[test]
    fn an_entry_both_rankings_agree_on_wins() {
        let fused =
            reciprocal_rank_fusion(&[ranking(&["a", "b", "c"]), ranking(&["c", "b", "d"])], 3);
        let ids: Vec<&str> = fused.iter().map(|h| h.id.as_str()).collect();
        // c (first and third: 1/61 + 1/63) just beats b (second twice: 2/62); a is first once.
        assert_eq!(ids, ["c", "b", "a"], "{fused:?}");
        assert!((fused[1].score - 2.0 / 62.0).abs() < 1e-12);
    }
}
