//! Diagnosis reports (seed §3.4): per defect, where it is, what was measured, its
//! condition state and risk, the provisions cited (with identifiers), the action
//! and the deadline under the contract. Written by the grounded generator (the
//! default: deterministic, every sentence carries the measurements, provisions or
//! rules it came from) or by an OpenAI-compatible chat endpoint; then checked and
//! corrected by the verifier; rendered as Markdown or HTML.
//!
//! `template` is the no-retrieval baseline of the seed's Table 4.

mod chat;
mod grounded;
mod input;
mod parts;
mod query;
mod render;
mod template;
mod verify;

use serde::Serialize;

pub use chat::{ChatConfig, ImagePart, chat_request, complete, diagnose_with_chat, parse_reply};
pub use grounded::grounded;
pub use input::{DefectInput, Reference, ReportCase, builtin_cases, parse_cases};
pub use parts::measured;
pub use query::fused_query;
pub use render::{to_html, to_markdown};
pub use template::template;
pub use verify::{Verification, verify};

use crate::knowledge::KnowledgeBase;
use crate::retrieve::Retriever;
use crate::{Error, Result};

/// How a diagnosis was written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// A fixed template per class, no retrieval (Table 4's rule-template baseline).
    Template,
    /// Retrieval with a query and a prompt that lack the measured geometry.
    RetrievalNoGeometry,
    /// The full grounded chain: geometry, retrieval, thresholds.
    Grounded,
    /// An OpenAI-compatible chat endpoint given the grounded context.
    Chat,
}

/// What a sentence rests on.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", content = "ref", rename_all = "snake_case")]
pub enum Trace {
    /// A field of the defect input (component, location, class).
    Input(String),
    /// A measurement (`width_mm`, `section_loss`, …).
    Measurement(String),
    /// A knowledge-base provision, by id.
    Provision(String),
    /// A knowledge-base expert case, by id.
    Case(String),
    /// A project rule or table of the rating data (`pr-01-risk`, `actions`).
    Rule(String),
    /// Written by a chat model; verified only as far as the verifier checks.
    Model,
}

/// One sentence of the report and what it is traceable to.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Sentence {
    pub text: String,
    pub trace: Vec<Trace>,
}

/// A cited provision, as the knowledge base and the standard name it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct CitedProvision {
    pub id: String,
    pub standard: String,
    pub clause: String,
}

/// One measured quantity as reported.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Measure {
    pub name: String,
    pub value: f64,
    pub unit: String,
}

/// The structured diagnosis of one defect.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Diagnosis {
    pub defect_id: String,
    pub method: Method,
    pub class: String,
    pub material: String,
    pub component: String,
    pub location: String,
    pub geometry: Vec<Measure>,
    /// 1 (CS1) … 4 (CS4).
    pub condition_state: u8,
    pub risk: String,
    pub citations: Vec<CitedProvision>,
    pub action: String,
    /// Days to rectify under the contract; `None` when no period applies (CS1).
    pub deadline_days: Option<u32>,
    pub sentences: Vec<Sentence>,
    /// Knowledge entries retrieved for it, best first (provisions, then cases).
    pub retrieved: Vec<String>,
    /// What the verifier or a failed backend noted.
    pub flags: Vec<String>,
}

impl Diagnosis {
    /// The report's prose: its sentences joined.
    pub fn text(&self) -> String {
        let parts: Vec<&str> = self.sentences.iter().map(|s| s.text.as_str()).collect();
        parts.join(" ")
    }

    pub fn condition_state_label(&self) -> String {
        format!("CS{}", self.condition_state)
    }

    pub fn citation_ids(&self) -> Vec<String> {
        self.citations.iter().map(|c| c.id.clone()).collect()
    }
}

/// Risk as the project states it from the condition state (rule PR-01).
pub fn risk_of(cs: u8) -> &'static str {
    match cs {
        0 | 1 => "low",
        2 => "moderate",
        3 => "high",
        _ => "severe",
    }
}

/// Which writer a report uses, chosen by configuration.
#[derive(Clone, Debug, PartialEq)]
pub enum ReportBackend {
    Grounded,
    Chat(ChatConfig),
}

impl ReportBackend {
    /// From configuration values looked up by name (the environment, in the CLI):
    /// `TWINVAULT_REPORT_BACKEND` = `grounded` (default) or `openai`, then
    /// `TWINVAULT_CHAT_URL` (base URL, required), `TWINVAULT_CHAT_MODEL`,
    /// `TWINVAULT_CHAT_TIMEOUT_S` (default 60) and `TWINVAULT_CHAT_API_KEY`.
    pub fn from_lookup(get: impl Fn(&str) -> Option<String>) -> Result<Self> {
        let bad =
            |field: &str, reason: String| Error::invalid("report configuration", field, reason);
        match get("TWINVAULT_REPORT_BACKEND")
            .as_deref()
            .unwrap_or("grounded")
        {
            "grounded" => Ok(ReportBackend::Grounded),
            "openai" => {
                let base_url = get("TWINVAULT_CHAT_URL").ok_or_else(|| {
                    bad(
                        "TWINVAULT_CHAT_URL",
                        "is required for the openai backend".into(),
                    )
                })?;
                let timeout_s: f64 = match get("TWINVAULT_CHAT_TIMEOUT_S") {
                    None => 60.0,
                    Some(t) => t.parse().ok().filter(|s: &f64| *s > 0.0).ok_or_else(|| {
                        bad(
                            "TWINVAULT_CHAT_TIMEOUT_S",
                            format!("{t:?} is not a positive number of seconds"),
                        )
                    })?,
                };
                Ok(ReportBackend::Chat(ChatConfig {
                    base_url,
                    model: get("TWINVAULT_CHAT_MODEL")
                        .unwrap_or_else(|| "qwen2.5-vl-7b-instruct".into()),
                    api_key: get("TWINVAULT_CHAT_API_KEY"),
                    timeout: std::time::Duration::from_secs_f64(timeout_s),
                }))
            }
            other => Err(bad(
                "TWINVAULT_REPORT_BACKEND",
                format!("{other:?} is not grounded or openai"),
            )),
        }
    }
}

/// The verified diagnosis of `input` by `backend`; a chat failure keeps the
/// grounded report and says why in its flags.
pub fn diagnose(
    input: &DefectInput,
    backend: &ReportBackend,
    kb: &KnowledgeBase,
    retriever: &dyn Retriever,
    image: Option<&ImagePart>,
) -> Result<Diagnosis> {
    let mut report = match backend {
        ReportBackend::Grounded => grounded(input, kb, retriever, true)?,
        ReportBackend::Chat(cfg) => diagnose_with_chat(cfg, input, kb, retriever, image)?,
    };
    verify(&mut report, input, kb);
    Ok(report)
}
