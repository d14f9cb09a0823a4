//! Text and diagnosis metrics of the seed's Table 4: ROUGE-L (F-measure over the
//! longest common subsequence, as Google's `rouge-score` computes it), corpus
//! BLEU-4 (as `sacrebleu` computes it with its default 13a tokenizer and
//! exponential smoothing), rating accuracy (semantic matching) and citation
//! accuracy. `tests/fixtures/text_metrics.json` holds values the Python packages
//! produced once (`tools/diagnose/text_metrics_fixture.py`); the tests compare.

mod accuracy;
mod bleu;
mod rouge;
mod table;

pub use accuracy::{CitationScore, Outcome, citation_score, rating_accuracy, semantic_match};
pub use bleu::{CorpusBleu, corpus_bleu, tokenize_13a};
pub use rouge::{RougeL, rouge_l, tokenize_rouge};
pub use table::{Table4Row, table4_row};
