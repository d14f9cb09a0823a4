//! The Rust ROUGE-L and BLEU-4 against values `rouge-score` and `sacrebleu`
//! produced once on a fixed sample (tools/diagnose/text_metrics_fixture.py).

use serde_json::Value;
use twinvault_diagnose::metrics::{corpus_bleu, rouge_l, tokenize_13a};

const FIXTURE: &str = include_str!("fixtures/text_metrics.json");

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() < 1e-9, "{what}: rust {a} vs python {b}");
}

#[test]
fn rouge_l_matches_rouge_score() {
    let f: Value = serde_json::from_str(FIXTURE).unwrap();
    for pair in f["pairs"].as_array().unwrap() {
        let s = rouge_l(
            pair["reference"].as_str().unwrap(),
            pair["hypothesis"].as_str().unwrap(),
        );
        let want = &pair["rouge_l"];
        let what = pair["hypothesis"].as_str().unwrap();
        close(s.precision, want["precision"].as_f64().unwrap(), what);
        close(s.recall, want["recall"].as_f64().unwrap(), what);
        close(s.fmeasure, want["fmeasure"].as_f64().unwrap(), what);
    }
}

#[test]
fn corpus_bleu_matches_sacrebleu() {
    let f: Value = serde_json::from_str(FIXTURE).unwrap();
    let pairs = f["pairs"].as_array().unwrap();
    let hyps: Vec<&str> = pairs
        .iter()
        .map(|p| p["hypothesis"].as_str().unwrap())
        .collect();
    let refs: Vec<&str> = pairs
        .iter()
        .map(|p| p["reference"].as_str().unwrap())
        .collect();
    for (key, n) in [("corpus_bleu", hyps.len()), ("corpus_bleu_first_3", 3)] {
        let want = &f[key];
        let got = corpus_bleu(&hyps[..n], &refs[..n]);
        assert_eq!(
            got.sys_len as u64,
            want["sys_len"].as_u64().unwrap(),
            "{key}"
        );
        assert_eq!(
            got.ref_len as u64,
            want["ref_len"].as_u64().unwrap(),
            "{key}"
        );
        for (i, p) in want["precisions"].as_array().unwrap().iter().enumerate() {
            close(got.precisions[i], p.as_f64().unwrap(), key);
        }
        close(got.brevity_penalty, want["bp"].as_f64().unwrap(), key);
        close(got.score, want["score"].as_f64().unwrap(), key);
    }
}

#[test]
fn thirteen_a_tokens_match_sacrebleu() {
    let f: Value = serde_json::from_str(FIXTURE).unwrap();
    for case in f["tokenize_13a"].as_array().unwrap() {
        let want: Vec<&str> = case["tokens"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_str().unwrap())
            .collect();
        assert_eq!(tokenize_13a(case["text"].as_str().unwrap()), want);
    }
}
