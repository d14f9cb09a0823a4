//! ROUGE-L: precision, recall and F-measure of the longest common subsequence of
//! tokens, with `rouge-score`'s default tokenizer (lower case, runs of anything
//! but `a-z0-9` split, no stemming).

use serde::Serialize;

/// ROUGE-L of one prediction against one reference.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RougeL {
    pub precision: f64,
    pub recall: f64,
    pub fmeasure: f64,
}

/// `rouge-score`'s tokens: lower case, then every run of characters outside
/// `a-z0-9` is a separator (so non-ASCII letters separate too, as in Python).
pub fn tokenize_rouge(text: &str) -> Vec<String> {
    text.to_lowercase()
        .split(|c: char| !(c.is_ascii_lowercase() || c.is_ascii_digit()))
        .filter(|t| !t.is_empty())
        .map(str::to_string)
        .collect()
}

/// Length of the longest common subsequence, in O(len(b)) memory.
fn lcs_len(a: &[String], b: &[String]) -> usize {
    let mut row = vec![0usize; b.len() + 1];
    for x in a {
        let mut diagonal = 0;
        for (j, y) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = if x == y {
                diagonal + 1
            } else {
                above.max(row[j])
            };
            diagonal = above;
        }
    }
    row[b.len()]
}

/// ROUGE-L of `prediction` against `reference` (`rouge_scorer.score(reference, prediction)`).
pub fn rouge_l(reference: &str, prediction: &str) -> RougeL {
    let (r, p) = (tokenize_rouge(reference), tokenize_rouge(prediction));
    if r.is_empty() || p.is_empty() {
        return RougeL::default();
    }
    let lcs = lcs_len(&r, &p) as f64;
    let precision = lcs / p.len() as f64;
    let recall = lcs / r.len() as f64;
    let fmeasure = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    RougeL {
        precision,
        recall,
        fmeasure,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lcs_of_known_strings() {
        let s = rouge_l("the cat sat on the mat", "the cat on a mat");
        // LCS "the cat on mat" = 4 tokens; P = 4/5, R = 4/6.
        assert!((s.precision - 0.8).abs() < 1e-12);
        assert!((s.recall - 4.0 / 6.0).abs() < 1e-12);
        assert_eq!(
            tokenize_rouge("0.45 mm, CS2 (m²)"),
            ["0", "45", "mm", "cs2", "m"]
        );
        assert_eq!(rouge_l("", "x").fmeasure, 0.0);
    }
}
