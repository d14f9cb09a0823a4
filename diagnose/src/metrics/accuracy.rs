//! Rating accuracy and citation accuracy of diagnoses against reference reports.
//!
//! Rating accuracy is the seed's "semantic matching": a diagnosis matches its
//! reference when it names the same defect class, the same condition state and
//! the same rectification deadline under the contract (none for CS1), i.e. when
//! an engineer acting on either would do the same thing by the same date.
//! Wording does not count; ROUGE-L and BLEU-4 measure that.
//!
//! Citation accuracy is the share of diagnoses whose set of cited provisions
//! (knowledge-base ids) equals the reference set exactly; micro precision and
//! recall over all citations are reported beside it.

use std::collections::BTreeSet;

use serde::Serialize;

/// What a diagnosis (or its reference) concluded, for matching.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Outcome {
    pub class: String,
    pub condition_state: String,
    pub deadline_days: Option<u32>,
    pub citations: Vec<String>,
}

/// Whether `got` semantically matches `want` (class, condition state, deadline).
pub fn semantic_match(got: &Outcome, want: &Outcome) -> bool {
    got.class == want.class
        && got.condition_state == want.condition_state
        && got.deadline_days == want.deadline_days
}

/// The share of pairs that match semantically (0–1; `NaN` when empty).
pub fn rating_accuracy(pairs: &[(Outcome, Outcome)]) -> f64 {
    let hits = pairs.iter().filter(|(g, w)| semantic_match(g, w)).count();
    hits as f64 / pairs.len() as f64
}

/// Citation accuracy with its micro precision and recall (each 0–1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CitationScore {
    /// Share of diagnoses whose cited set equals the reference's.
    pub exact_set: f64,
    pub precision: f64,
    pub recall: f64,
}

pub fn citation_score(pairs: &[(Outcome, Outcome)]) -> CitationScore {
    let (mut exact, mut cited, mut wanted, mut right) = (0usize, 0usize, 0usize, 0usize);
    for (got, want) in pairs {
        let g: BTreeSet<&String> = got.citations.iter().collect();
        let w: BTreeSet<&String> = want.citations.iter().collect();
        exact += usize::from(g == w);
        cited += g.len();
        wanted += w.len();
        right += g.intersection(&w).count();
    }
    CitationScore {
        exact_set: exact as f64 / pairs.len() as f64,
        precision: right as f64 / cited.max(1) as f64,
        recall: right as f64 / wanted.max(1) as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(cs: &str, days: Option<u32>, cites: &[&str]) -> Outcome {
        Outcome {
            class: "crack".into(),
            condition_state: cs.into(),
            deadline_days: days,
            citations: cites.iter().map(|c| c.to_string()).collect(),
        }
    }

    #[test]
    fn matching_rules() {
        let want = outcome("CS2", Some(28), &["a", "b"]);
        let pairs = vec![
            (outcome("CS2", Some(28), &["b", "a"]), want.clone()),
            (outcome("CS2", Some(14), &["a"]), want.clone()),
        ];
        assert_eq!(rating_accuracy(&pairs), 0.5);
        let c = citation_score(&pairs);
        assert_eq!((c.exact_set, c.precision, c.recall), (0.5, 1.0, 0.75));
    }
}
