//! Exact Okapi BM25 over the knowledge base: every entry is scored against the
//! query (no approximation), k1 = 1.2, b = 0.75, idf = ln(1 + (N − n + 0.5)/(n + 0.5)).
//! An entry's indexed text is its title, standard, clause, tags and prose.

use std::collections::HashMap;

use super::{Hit, Query, Retriever, terms};
use crate::Result;
use crate::knowledge::KnowledgeBase;

const K1: f64 = 1.2;
const B: f64 = 0.75;

#[derive(Debug)]
struct Entry {
    id: String,
    kind: String,
    /// Term frequencies.
    tf: HashMap<String, u32>,
    len: f64,
}

/// BM25 over a snapshot of a knowledge base.
#[derive(Debug)]
pub struct Bm25Retriever {
    entries: Vec<Entry>,
    /// Per kind filter (`None` = all), document frequency of each term and mean length.
    stats: HashMap<Option<String>, (HashMap<String, u32>, f64, usize)>,
}

impl Bm25Retriever {
    pub fn new(kb: &KnowledgeBase) -> Self {
        let entries: Vec<Entry> = kb
            .docs()
            .iter()
            .map(|d| {
                let text = format!(
                    "{} {} {} {} {}",
                    d.title,
                    d.standard,
                    d.clause,
                    d.applies_to.join(" "),
                    d.text
                );
                let words = terms(&text);
                let mut tf = HashMap::new();
                for w in &words {
                    *tf.entry(w.clone()).or_insert(0) += 1;
                }
                Entry {
                    id: d.id.clone(),
                    kind: d.kind.clone(),
                    tf,
                    len: words.len() as f64,
                }
            })
            .collect();
        let mut kinds: Vec<Option<String>> = vec![None];
        for e in &entries {
            if !kinds.contains(&Some(e.kind.clone())) {
                kinds.push(Some(e.kind.clone()));
            }
        }
        let stats = kinds
            .into_iter()
            .map(|kind| {
                let members: Vec<&Entry> = entries
                    .iter()
                    .filter(|e| kind.as_ref().is_none_or(|k| &e.kind == k))
                    .collect();
                let mut df: HashMap<String, u32> = HashMap::new();
                for e in &members {
                    for t in e.tf.keys() {
                        *df.entry(t.clone()).or_insert(0) += 1;
                    }
                }
                let mean = members.iter().map(|e| e.len).sum::<f64>() / members.len().max(1) as f64;
                (kind, (df, mean, members.len()))
            })
            .collect();
        Bm25Retriever { entries, stats }
    }
}

impl Retriever for Bm25Retriever {
    fn name(&self) -> &'static str {
        "bm25"
    }

    fn search(&self, query: &Query) -> Result<Vec<Hit>> {
        let Some((df, mean_len, n)) = self.stats.get(&query.kind) else {
            return Ok(Vec::new());
        };
        let n = *n as f64;
        let words = terms(&query.text);
        let idf: Vec<(&String, f64)> = words
            .iter()
            .map(|w| {
                let d = f64::from(df.get(w).copied().unwrap_or(0));
                (w, (1.0 + (n - d + 0.5) / (d + 0.5)).ln())
            })
            .collect();
        let mut hits: Vec<Hit> = self
            .entries
            .iter()
            .filter(|e| query.kind.as_ref().is_none_or(|k| &e.kind == k))
            .filter_map(|e| {
                let score: f64 = idf
                    .iter()
                    .map(|(w, idf)| {
                        let f = f64::from(e.tf.get(*w).copied().unwrap_or(0));
                        idf * f * (K1 + 1.0) / (f + K1 * (1.0 - B + B * e.len / mean_len))
                    })
                    .sum();
                (score > 0.0).then(|| Hit {
                    id: e.id.clone(),
                    score,
                })
            })
            .collect();
        hits.sort_by(|a, b| b.score.total_cmp(&a.score).then_with(|| a.id.cmp(&b.id)));
        hits.truncate(query.k);
        Ok(hits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prestressed_crack_query_finds_defect_1110() {
        let r = Bm25Retriever::new(KnowledgeBase::builtin());
        let q = Query {
            text: "crack prestressed concrete girder width".into(),
            kind: Some("provision".into()),
            k: 5,
        };
        let hits = r.search(&q).unwrap();
        assert!(hits.iter().any(|h| h.id == "aashto-mbei-1110"), "{hits:?}");
        assert!(hits.windows(2).all(|w| w[0].score >= w[1].score));
        assert_eq!(
            terms("Table 7.1N, 0.30 mm; XD3."),
            ["table", "7.1n", "0.30", "mm", "xd3"]
        );
    }
}
