//! Corpus BLEU-4 as `sacrebleu.corpus_bleu` computes it by default: the 13a
//! tokenizer, case kept, clipped n-gram counts summed over the corpus, the
//! brevity penalty from the summed lengths, and "exp" smoothing (each order
//! with no match gets 1 / (2^k · total)). One reference per segment.

use std::collections::HashMap;

use serde::Serialize;

/// The score (0–100) and its sufficient statistics.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorpusBleu {
    pub score: f64,
    pub precisions: [f64; 4],
    pub brevity_penalty: f64,
    pub sys_len: usize,
    pub ref_len: usize,
}

/// Pass 1 of 13a: these ASCII symbols become tokens of their own.
fn is_split_symbol(c: char) -> bool {
    matches!(c, '{'..='~' | '['..='`' | ' '..='&' | '('..='+' | ':'..='@' | '/')
}

/// One `re.sub` pass of a two-character pattern, scanning like Python does:
/// after a match the scan resumes behind it, otherwise one character on.
fn two_char_pass(
    chars: &[char],
    hit: impl Fn(char, char) -> bool,
    out: impl Fn(char, char, &mut Vec<char>),
) -> Vec<char> {
    let mut result = Vec::with_capacity(chars.len() + 8);
    let mut i = 0;
    while i < chars.len() {
        if i + 1 < chars.len() && hit(chars[i], chars[i + 1]) {
            out(chars[i], chars[i + 1], &mut result);
            i += 2;
        } else {
            result.push(chars[i]);
            i += 1;
        }
    }
    result
}

/// sacrebleu's 13a tokenization of one segment.
pub fn tokenize_13a(line: &str) -> Vec<String> {
    let mut line = line
        .replace("<skipped>", "")
        .replace("-\n", "")
        .replace('\n', " ");
    if line.contains('&') {
        line = line
            .replace("&quot;", "\"")
            .replace("&amp;", "&")
            .replace("&lt;", "<")
            .replace("&gt;", ">");
    }
    let mut chars = Vec::with_capacity(line.len() + 16);
    for c in format!(" {line} ").chars() {
        if is_split_symbol(c) {
            chars.extend([' ', c, ' ']);
        } else {
            chars.push(c);
        }
    }
    let digit = |c: char| c.is_ascii_digit();
    let stop = |c: char| c == '.' || c == ',';
    chars = two_char_pass(
        &chars,
        |a, b| !digit(a) && stop(b),
        |a, b, o| o.extend([a, ' ', b, ' ']),
    );
    chars = two_char_pass(
        &chars,
        |a, b| stop(a) && !digit(b),
        |a, b, o| o.extend([' ', a, ' ', b]),
    );
    chars = two_char_pass(
        &chars,
        |a, b| digit(a) && b == '-',
        |a, b, o| o.extend([a, ' ', b, ' ']),
    );
    chars
        .into_iter()
        .collect::<String>()
        .split_whitespace()
        .map(str::to_string)
        .collect()
}

fn ngram_counts(tokens: &[String], n: usize) -> HashMap<&[String], usize> {
    let mut counts = HashMap::new();
    for gram in tokens.windows(n) {
        *counts.entry(gram).or_insert(0) += 1;
    }
    counts
}

/// Corpus BLEU-4 of `hypotheses` against one reference each (same order).
pub fn corpus_bleu(hypotheses: &[&str], references: &[&str]) -> CorpusBleu {
    let (mut correct, mut total) = ([0usize; 4], [0usize; 4]);
    let (mut sys_len, mut ref_len) = (0, 0);
    for (hyp, reference) in hypotheses.iter().zip(references) {
        let (h, r) = (tokenize_13a(hyp), tokenize_13a(reference));
        sys_len += h.len();
        ref_len += r.len();
        for n in 1..=4 {
            let ref_counts = ngram_counts(&r, n);
            for (gram, count) in ngram_counts(&h, n) {
                correct[n - 1] += count.min(ref_counts.get(gram).copied().unwrap_or(0));
            }
            total[n - 1] += h.len().saturating_sub(n - 1);
        }
    }
    let brevity_penalty = match (sys_len, ref_len) {
        (s, r) if s >= r => 1.0,
        (0, _) => 0.0,
        (s, r) => (1.0 - r as f64 / s as f64).exp(),
    };
    let mut precisions = [0.0; 4];
    if correct.iter().all(|&c| c == 0) {
        return CorpusBleu {
            score: 0.0,
            precisions,
            brevity_penalty,
            sys_len,
            ref_len,
        };
    }
    let mut smooth = 1.0;
    for n in 0..4 {
        if total[n] == 0 {
            break;
        }
        precisions[n] = if correct[n] == 0 {
            smooth *= 2.0;
            100.0 / (smooth * total[n] as f64)
        } else {
            100.0 * correct[n] as f64 / total[n] as f64
        };
    }
    // sacrebleu floors log(0) at -9999999999 rather than failing.
    let log = |p: f64| if p == 0.0 { -9_999_999_999.0 } else { p.ln() };
    let score = brevity_penalty * (precisions.iter().map(|&p| log(p)).sum::<f64>() / 4.0).exp();
    CorpusBleu {
        score,
        precisions,
        brevity_penalty,
        sys_len,
        ref_len,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thirteen_a_splits_like_sacrebleu() {
        assert_eq!(
            tokenize_13a("Width 0.45 mm, CS2 (fair); 1,200 mm long."),
            [
                "Width", "0.45", "mm", ",", "CS2", "(", "fair", ")", ";", "1,200", "mm", "long",
                "."
            ]
        );
        assert_eq!(
            tokenize_13a("pier 3-4 a.b"),
            ["pier", "3", "-", "4", "a", ".", "b"]
        );
    }

    #[test]
    fn identical_corpus_scores_100() {
        let s = corpus_bleu(
            &["the crack is 0.45 mm wide ."],
            &["the crack is 0.45 mm wide ."],
        );
        assert!((s.score - 100.0).abs() < 1e-9, "{s:?}");
    }
}
