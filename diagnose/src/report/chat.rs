//! The OpenAI-compatible chat backend (vLLM or llama.cpp serving a vision-language
//! model): the grounded context (input, measurements, the grounded draft and the
//! retrieved entries) and the defect image as a data URL go to
//! `POST {base}/v1/chat/completions`; the model answers a JSON object that
//! becomes the diagnosis, which the verifier then checks. Any failure (transport,
//! timeout, HTTP status, a reply that is not that JSON) is an `Error::Backend`;
//! `diagnose_with_chat` then keeps the grounded report and flags why.

use std::time::Duration;

use serde_json::{Value, json};

use super::parts::cited;
use super::{DefectInput, Diagnosis, Method, Sentence, Trace, grounded, risk_of};
use crate::knowledge::KnowledgeBase;
use crate::retrieve::Retriever;
use crate::{Error, Result};

/// Where and how to reach the endpoint.
#[derive(Clone, Debug, PartialEq)]
pub struct ChatConfig {
    /// e.g. `http://127.0.0.1:8000` (the `/v1/chat/completions` path is appended).
    pub base_url: String,
    pub model: String,
    pub api_key: Option<String>,
    /// For the whole exchange.
    pub timeout: Duration,
}

/// The defect's image, sent inline.
#[derive(Clone, Debug, PartialEq)]
pub struct ImagePart {
    /// e.g. `image/png`.
    pub mime: String,
    pub bytes: Vec<u8>,
}

impl ImagePart {
    /// The defect's pixel box of `image` grown by `margin` pixels on each side
    /// (clipped to the frame), as PNG: what the model sees of the defect.
    pub fn png_crop(image: &image::RgbImage, pixel_box: [usize; 4], margin: usize) -> Result<Self> {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let [x0, y0, x1, y1] = pixel_box;
        let (x0, y0) = (x0.saturating_sub(margin), y0.saturating_sub(margin));
        let (x1, y1) = ((x1 + margin).min(w), (y1 + margin).min(h));
        if x1 <= x0 || y1 <= y0 {
            return Err(Error::invalid(
                "defect",
                "pixel_box",
                format!("{pixel_box:?} lies outside the {w}×{h} frame"),
            ));
        }
        let crop = image::imageops::crop_imm(
            image,
            x0 as u32,
            y0 as u32,
            (x1 - x0) as u32,
            (y1 - y0) as u32,
        )
        .to_image();
        let mut bytes = Vec::new();
        crop.write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|e| Error::invalid("defect", "image", format!("PNG encoding: {e}")))?;
        Ok(ImagePart {
            mime: "image/png".into(),
            bytes,
        })
    }
}

fn backend(reason: impl Into<String>) -> Error {
    Error::Backend {
        backend: "openai-compatible chat".into(),
        reason: reason.into(),
    }
}

/// Standard base64 with padding (for the data URL).
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let n = chunk
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, &b)| n | u32::from(b) << (16 - 8 * i));
        for i in 0..4 {
            out.push(if i <= chunk.len() {
                char::from(A[(n >> (18 - 6 * i) & 63) as usize])
            } else {
                '='
            });
        }
    }
    out
}

const INSTRUCTIONS: &str = "You are a bridge and tunnel inspection engineer. Diagnose the defect from the image, \
the measurements and the retrieved provisions. Cite only provisions from the list, by id. Answer with one JSON \
object and nothing else: {\"condition_state\": \"CS1\"|\"CS2\"|\"CS3\"|\"CS4\", \"citations\": [ids], \
\"action\": string, \"deadline_days\": integer or null, \"sentences\": [strings]}. Lengths in millimetres.";

/// The request body for `input`, with the grounded `draft` and its retrieved entries as context.
pub fn chat_request(
    cfg: &ChatConfig,
    input: &DefectInput,
    draft: &Diagnosis,
    kb: &KnowledgeBase,
    image: Option<&ImagePart>,
) -> Value {
    let entries: Vec<Value> = draft
        .retrieved
        .iter()
        .filter_map(|id| kb.get(id))
        .map(|d| json!({"id": d.id, "kind": d.kind, "standard": d.standard, "clause": d.clause, "text": d.text}))
        .collect();
    let context = json!({
        "defect": {"class": input.defect.class, "material": input.defect.material, "component": input.component,
                   "location": input.location, "exposure": input.exposure, "environment": input.environment},
        "geometry": draft.geometry,
        "retrieved": entries,
        "grounded_draft": {"condition_state": draft.condition_state_label(), "citations": draft.citation_ids(), "text": draft.text()},
    });
    let mut content = vec![json!({"type": "text", "text": context.to_string()})];
    if let Some(img) = image {
        let url = format!("data:{};base64,{}", img.mime, base64(&img.bytes));
        content.push(json!({"type": "image_url", "image_url": {"url": url}}));
    }
    json!({
        "model": cfg.model,
        "temperature": 0,
        "messages": [{"role": "system", "content": INSTRUCTIONS}, {"role": "user", "content": content}],
    })
}

/// POSTs `body` and returns the first choice's message content.
pub fn complete(cfg: &ChatConfig, body: &Value) -> Result<String> {
    let url = format!("{}/v1/chat/completions", cfg.base_url.trim_end_matches('/'));
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .timeout_global(Some(cfg.timeout))
        .http_status_as_error(false)
        .build()
        .into();
    let mut request = agent.post(&url).header("content-type", "application/json");
    if let Some(key) = &cfg.api_key {
        request = request.header("authorization", format!("Bearer {key}"));
    }
    let mut response = request
        .send(body.to_string())
        .map_err(|e| backend(format!("{url}: {e}")))?;
    let status = response.status();
    let text = response
        .body_mut()
        .read_to_string()
        .map_err(|e| backend(format!("{url}: reading the reply: {e}")))?;
    if !status.is_success() {
        return Err(backend(format!(
            "{url}: HTTP {status}: {}",
            text.chars().take(200).collect::<String>()
        )));
    }
    let reply: Value =
        serde_json::from_str(&text).map_err(|e| backend(format!("the reply is not JSON ({e})")))?;
    reply["choices"][0]["message"]["content"]
        .as_str()
        .map(str::to_string)
        .ok_or_else(|| backend("the reply has no choices[0].message.content string"))
}

/// The diagnosis in a model's `content` (a JSON object, possibly in a ``` fence).
pub fn parse_reply(
    content: &str,
    input: &DefectInput,
    kb: &KnowledgeBase,
    draft: &Diagnosis,
) -> Result<Diagnosis> {
    let body = content
        .trim()
        .trim_start_matches("```json")
        .trim_start_matches("```")
        .trim_end_matches("```");
    let v: Value = serde_json::from_str(body.trim())
        .map_err(|e| backend(format!("the model's answer is not a JSON object ({e})")))?;
    let cs = v["condition_state"]
        .as_str()
        .and_then(|s| s.strip_prefix("CS"))
        .and_then(|n| n.parse::<u8>().ok())
        .filter(|n| (1..=4).contains(n));
    let cs = cs.ok_or_else(|| backend("condition_state is missing or not CS1..CS4"))?;
    let ids = v["citations"]
        .as_array()
        .ok_or_else(|| backend("citations is missing or not a list"))?;
    let sentences = v["sentences"]
        .as_array()
        .ok_or_else(|| backend("sentences is missing or not a list"))?;
    let mut citations = Vec::new();
    for id in ids.iter().filter_map(Value::as_str) {
        match kb.get(id) {
            Some(doc) => citations.push(cited(doc)),
            // Kept so that the verifier drops it and says so.
            None => citations.push(super::CitedProvision {
                id: id.into(),
                standard: String::new(),
                clause: String::new(),
            }),
        }
    }
    let deadline_days = match &v["deadline_days"] {
        Value::Null => None,
        d => Some(
            d.as_u64()
                .ok_or_else(|| backend("deadline_days is not a whole number of days or null"))?
                as u32,
        ),
    };
    Ok(Diagnosis {
        method: Method::Chat,
        condition_state: cs,
        risk: risk_of(cs).into(),
        citations,
        action: v["action"]
            .as_str()
            .ok_or_else(|| backend("action is missing"))?
            .to_string(),
        deadline_days,
        sentences: sentences
            .iter()
            .filter_map(Value::as_str)
            .map(|s| Sentence {
                text: s.into(),
                trace: vec![Trace::Model],
            })
            .collect(),
        defect_id: input.id.clone(),
        ..draft.clone()
    })
}

/// The chat backend's diagnosis of `input`, or, when it fails, the grounded one
/// with the failure in its flags. Errors only if the grounded draft itself fails.
pub fn diagnose_with_chat(
    cfg: &ChatConfig,
    input: &DefectInput,
    kb: &KnowledgeBase,
    retriever: &dyn Retriever,
    image: Option<&ImagePart>,
) -> Result<Diagnosis> {
    let draft = grounded(input, kb, retriever, true)?;
    let body = chat_request(cfg, input, &draft, kb, image);
    match complete(cfg, &body).and_then(|content| parse_reply(&content, input, kb, &draft)) {
        Ok(report) => Ok(report),
        Err(e) => {
            let mut kept = draft;
            kept.flags.push(format!("{e}; the grounded report is kept"));
            Ok(kept)
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_pads() {
        assert_eq!(super::base64(b"Man"), "TWFu");
        assert_eq!(super::base64(b"Ma"), "TWE=");
        assert_eq!(super::base64(b"M"), "TQ==");
        assert_eq!(super::base64(b""), "");
    }
}
