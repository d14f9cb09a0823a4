//! One row of the seed's Table 4: a method's diagnoses scored against the
//! reference reports (ROUGE-L and BLEU-4 in percent, as the seed prints them;
//! accuracies as shares 0–1).

use serde::Serialize;

use super::{Outcome, citation_score, corpus_bleu, rating_accuracy, rouge_l};
use crate::report::{Diagnosis, Reference};

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Table4Row {
    pub method: String,
    pub cases: usize,
    /// Mean ROUGE-L F-measure, percent.
    pub rouge_l: f64,
    /// Corpus BLEU-4, percent.
    pub bleu_4: f64,
    pub rating_accuracy: f64,
    pub citation_accuracy: f64,
    pub citation_precision: f64,
    pub citation_recall: f64,
}

fn outcome_of(d: &Diagnosis) -> Outcome {
    Outcome {
        class: d.class.clone(),
        condition_state: d.condition_state_label(),
        deadline_days: d.deadline_days,
        citations: d.citation_ids(),
    }
}

fn outcome_of_reference(class: &str, r: &Reference) -> Outcome {
    Outcome {
        class: class.into(),
        condition_state: r.condition_state.clone(),
        deadline_days: r.deadline_days,
        citations: r.citations.clone(),
    }
}

/// Scores `reports` against `references` (same order; the class is the input's).
pub fn table4_row(
    method: &str,
    reports: &[Diagnosis],
    references: &[(&str, &Reference)],
) -> Table4Row {
    let pairs: Vec<(Outcome, Outcome)> = reports
        .iter()
        .zip(references)
        .map(|(d, (class, r))| (outcome_of(d), outcome_of_reference(class, r)))
        .collect();
    let texts: Vec<String> = reports.iter().map(Diagnosis::text).collect();
    let hyps: Vec<&str> = texts.iter().map(String::as_str).collect();
    let refs: Vec<&str> = references.iter().map(|(_, r)| r.text.as_str()).collect();
    let rouge: f64 = hyps
        .iter()
        .zip(&refs)
        .map(|(h, r)| rouge_l(r, h).fmeasure)
        .sum::<f64>()
        / hyps.len().max(1) as f64;
    let cites = citation_score(&pairs);
    Table4Row {
        method: method.into(),
        cases: reports.len(),
        rouge_l: 100.0 * rouge,
        bleu_4: corpus_bleu(&hyps, &refs).score,
        rating_accuracy: rating_accuracy(&pairs),
        citation_accuracy: cites.exact_set,
        citation_precision: cites.precision,
        citation_recall: cites.recall,
    }
}
