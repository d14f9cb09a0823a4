//! Sentence embeddings with all-MiniLM-L6-v2 (int8 ONNX, `diagnose/models/minilm`,
//! exported by `tools/embed/export_minilm.py`) run through ONNX Runtime: the
//! `tokenizers` crate reads the model's `tokenizer.json`, texts are truncated to
//! 256 tokens and padded per batch, and the embedding is the sentence-transformers
//! one — the mean of the last hidden state over the attention mask, L2-normalised.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ort::session::Session;
use ort::value::Tensor;
use tokenizers::{PaddingParams, PaddingStrategy, Tokenizer, TruncationParams};

use crate::onnx_runtime::environment;
use crate::{Error, Result};

/// Tokens per text at most (sentence-transformers' `max_seq_length` for this model).
pub const MAX_TOKENS: usize = 256;
/// Texts per ONNX Runtime call. One: the int8 model quantises activations with one
/// scale per tensor, so padding and batch-mates would shift a text's embedding
/// (measured: cosine 0.989 between one text in two different batches).
const BATCH: usize = 1;
/// The model's files in the source tree.
pub const MODEL_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/minilm");

/// What this backend's errors are reported as.
const BACKEND: &str = "embedding (all-MiniLM-L6-v2 on ONNX Runtime)";

fn backend_error(reason: impl Into<String>) -> Error {
    crate::onnx_runtime::backend_error(BACKEND, reason)
}

/// all-MiniLM-L6-v2 ready to embed text.
pub struct MiniLmEmbedder {
    tokenizer: Tokenizer,
    // ONNX Runtime's run takes `&mut`; the lock lets a shared retriever embed queries.
    session: Mutex<Session>,
    dir: PathBuf,
}

impl std::fmt::Debug for MiniLmEmbedder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MiniLmEmbedder")
            .field("dir", &self.dir)
            .finish()
    }
}

impl MiniLmEmbedder {
    /// The model from `TWINVAULT_MINILM_DIR`, else the source tree's [`MODEL_DIR`].
    pub fn builtin() -> Result<Self> {
        let dir = std::env::var_os("TWINVAULT_MINILM_DIR")
            .map_or_else(|| PathBuf::from(MODEL_DIR), PathBuf::from);
        Self::load(&dir)
    }

    /// The model in `dir` (`model.int8.onnx` and `tokenizer.json`).
    pub fn load(dir: &Path) -> Result<Self> {
        let (model, vocab) = (dir.join("model.int8.onnx"), dir.join("tokenizer.json"));
        for f in [&model, &vocab] {
            if !f.is_file() {
                return Err(backend_error(format!(
                    "{} is missing; it is committed with the source, or made by \
                     `python tools/embed/export_minilm.py` (see its header)",
                    f.display()
                )));
            }
        }
        let mut tokenizer = Tokenizer::from_file(&vocab)
            .map_err(|e| backend_error(format!("{}: {e}", vocab.display())))?;
        tokenizer
            .with_truncation(Some(TruncationParams {
                max_length: MAX_TOKENS,
                ..TruncationParams::default()
            }))
            .map_err(|e| backend_error(format!("truncation: {e}")))?;
        // Pad to the longest text of a batch; the mask keeps padding out of the mean.
        tokenizer.with_padding(Some(PaddingParams {
            strategy: PaddingStrategy::BatchLongest,
            ..PaddingParams::default()
        }));
        let env = environment(BACKEND)?;
        let session = Session::builder(env)
            .and_then(|mut b| b.commit_from_file(&model))
            .map_err(|e| backend_error(format!("{}: {e}", model.display())))?;
        Ok(MiniLmEmbedder {
            tokenizer,
            session: Mutex::new(session),
            dir: dir.to_path_buf(),
        })
    }

    /// Unit-length embeddings of `texts`, in order.
    pub fn embed(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>> {
        let mut out = Vec::with_capacity(texts.len());
        for chunk in texts.chunks(BATCH) {
            out.extend(self.embed_batch(chunk)?);
        }
        Ok(out)
    }

    /// The embedding of one text.
    pub fn embed_one(&self, text: &str) -> Result<Vec<f32>> {
        Ok(self.embed_batch(&[text])?.remove(0))
    }

    fn embed_batch(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>> {
        if texts.is_empty() {
            return Ok(Vec::new());
        }
        let encodings = self
            .tokenizer
            .encode_batch(texts.to_vec(), true)
            .map_err(|e| backend_error(format!("tokenizing: {e}")))?;
        let (batch, seq) = (encodings.len(), encodings[0].get_ids().len());
        let flat = |f: fn(&tokenizers::Encoding) -> &[u32]| -> Vec<i64> {
            encodings
                .iter()
                .flat_map(|e| f(e).iter().map(|&v| i64::from(v)))
                .collect()
        };
        let mask = flat(tokenizers::Encoding::get_attention_mask);
        let columns = [
            ("input_ids", flat(tokenizers::Encoding::get_ids)),
            ("attention_mask", mask.clone()),
            ("token_type_ids", flat(tokenizers::Encoding::get_type_ids)),
        ];
        let mut session = self
            .session
            .lock()
            .map_err(|_| backend_error("a previous run panicked"))?;
        let wanted: Vec<String> = session
            .inputs()
            .iter()
            .map(|i| i.name().to_string())
            .collect();
        let mut inputs = Vec::with_capacity(wanted.len());
        for name in &wanted {
            let Some((_, values)) = columns.iter().find(|(n, _)| n == name) else {
                return Err(backend_error(format!(
                    "the model wants an unknown input {name:?}"
                )));
            };
            let tensor = Tensor::from_array(([batch, seq], values.clone()))
                .map_err(|e| backend_error(format!("input {name}: {e}")))?;
            inputs.push((name.clone(), tensor));
        }
        let outputs = session
            .run(inputs)
            .map_err(|e| backend_error(format!("running the model: {e}")))?;
        let (shape, hidden) = outputs["last_hidden_state"]
            .try_extract_tensor::<f32>()
            .map_err(|e| backend_error(format!("last_hidden_state: {e}")))?;
        let dim = shape.last().copied().unwrap_or(0) as usize;
        if shape.len() != 3 || dim == 0 || hidden.len() != batch * seq * dim {
            return Err(backend_error(format!(
                "last_hidden_state has shape {shape:?}"
            )));
        }
        Ok((0..batch)
            .map(|b| {
                mean_pool(
                    &hidden[b * seq * dim..(b + 1) * seq * dim],
                    &mask[b * seq..(b + 1) * seq],
                    dim,
                )
            })
            .collect())
    }
}

/// The mean of the token vectors `mask` keeps, L2-normalised.
fn mean_pool(hidden: &[f32], mask: &[i64], dim: usize) -> Vec<f32> {
    let mut sum = vec![0f32; dim];
    let mut kept = 0f32;
    for (token, &m) in hidden.chunks(dim).zip(mask) {
        if m != 0 {
            sum.iter_mut().zip(token).for_each(|(s, t)| *s += t);
            kept += 1.0;
        }
    }
    sum.iter_mut().for_each(|s| *s /= kept.max(1e-9));
    normalise(sum)
}

/// `v` scaled to unit length (a zero vector stays zero).
pub fn normalise(mut v: Vec<f32>) -> Vec<f32> {
    let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if norm > 0.0 {
        v.iter_mut().for_each(|x| *x /= norm);
    }
    v
}

/// The cosine of two vectors (their dot product when both have unit length).
pub fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let norms =
        a.iter().map(|x| x * x).sum::<f32>().sqrt() * b.iter().map(|x| x * x).sum::<f32>().sqrt();
    if norms > 0.0 { dot / norms } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_pooling_skips_masked_tokens_and_normalises() {
        let hidden = [3.0, 0.0, 1.0, 4.0, 100.0, 100.0];
        let v = mean_pool(&hidden, &[1, 1, 0], 2);
        // Mean of (3,0) and (1,4) is (2,2); the padded (100,100) is ignored.
        assert!(
            (v[0] - v[1]).abs() < 1e-6 && (v[0] - 0.5f32.sqrt()).abs() < 1e-6,
            "{v:?}"
        );
        assert!((cosine(&[1.0, 0.0], &[2.0, 0.0]) - 1.0).abs() < 1e-6);
    }
}
