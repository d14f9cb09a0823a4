//! The knowledge base the reports cite: code provisions and expert cases as
//! `KnowledgeDoc` records (the stored form `twinvault ingest kb` writes), with the
//! project's own copy compiled in from `diagnose/data/knowledge/*.jsonl`.
//!
//! `applies_to` holds `key:value` tags: `class:`, `material:`, `component:`,
//! `exposure:` (EN 1992-1-1 class), `environment:` (ACI 224R / GB 50010) and
//! `topic:`; expert cases add `cs:`, `cites:` and their measurements
//! (`width_mm:0.45`). A provision with no tag of a key applies to any value of it.
//! A threshold with `condition_state` 1–4 grades ("at least CSn when the
//! comparison holds"); one with 0 is a durability limit ("breached when it holds").

mod tags;

use std::collections::HashMap;
use std::sync::OnceLock;

use serde::Deserialize;
use twinvault_schema::record::{KnowledgeDoc, Threshold};

pub use tags::{Applicability, case_cites, case_condition_state, holds, tag_values};

use crate::{Error, Result};

const PROVISIONS: &str = include_str!("../../data/knowledge/provisions.jsonl");
const CASES: &str = include_str!("../../data/knowledge/cases.jsonl");

/// Provisions and expert cases, indexed by id.
#[derive(Clone, Debug, Default)]
pub struct KnowledgeBase {
    docs: Vec<KnowledgeDoc>,
    by_id: HashMap<String, usize>,
}

impl KnowledgeBase {
    /// A base over `docs`; ids must be unique.
    pub fn new(docs: Vec<KnowledgeDoc>) -> Result<Self> {
        let mut by_id = HashMap::with_capacity(docs.len());
        for (i, doc) in docs.iter().enumerate() {
            if by_id.insert(doc.id.clone(), i).is_some() {
                return Err(Error::invalid(
                    "knowledge",
                    "id",
                    format!("{:?} appears twice", doc.id),
                ));
            }
        }
        Ok(KnowledgeBase { docs, by_id })
    }

    /// The project's compiled-in knowledge base, parsed once.
    pub fn builtin() -> &'static KnowledgeBase {
        static KB: OnceLock<KnowledgeBase> = OnceLock::new();
        KB.get_or_init(|| {
            let mut docs =
                parse_jsonl(PROVISIONS, "provisions.jsonl").expect("provisions.jsonl is valid");
            docs.extend(parse_jsonl(CASES, "cases.jsonl").expect("cases.jsonl is valid"));
            KnowledgeBase::new(docs).expect("knowledge ids are unique")
        })
    }

    pub fn docs(&self) -> &[KnowledgeDoc] {
        &self.docs
    }

    pub fn get(&self, id: &str) -> Option<&KnowledgeDoc> {
        self.by_id.get(id).map(|&i| &self.docs[i])
    }

    /// Documents of `kind` ("provision" or "case").
    pub fn of_kind<'a>(&'a self, kind: &'a str) -> impl Iterator<Item = &'a KnowledgeDoc> + 'a {
        self.docs.iter().filter(move |d| d.kind == kind)
    }
}

#[derive(Deserialize)]
struct Line {
    id: String,
    kind: String,
    standard: String,
    clause: String,
    #[serde(default)]
    title: String,
    #[serde(default)]
    applies_to: Vec<String>,
    #[serde(default)]
    thresholds: Vec<LineThreshold>,
    text: String,
}

#[derive(Deserialize)]
struct LineThreshold {
    quantity: String,
    comparator: String,
    value: f64,
    unit: String,
    #[serde(default)]
    condition_state: u32,
}

/// The non-blank lines of JSON Lines `text`, each parsed; errors and the
/// returned labels say `input: line N`.
pub(crate) fn json_lines<T: serde::de::DeserializeOwned>(
    text: &str,
    input: &str,
) -> Result<Vec<(String, T)>> {
    let lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    lines
        .map(|(i, l)| {
            let at = format!("{input}: line {}", i + 1);
            let value =
                serde_json::from_str(l).map_err(|e| Error::invalid(&at, "json", e.to_string()))?;
            Ok((at, value))
        })
        .collect()
}

/// Documents from JSON Lines text (the `twinvault ingest kb` format; ingest
/// validates it fully, this reads the project's own copy).
pub fn parse_jsonl(text: &str, input: &str) -> Result<Vec<KnowledgeDoc>> {
    let lines: Vec<(String, Line)> = json_lines(text, input)?;
    let docs = lines.into_iter().map(|(_, line)| KnowledgeDoc {
        id: line.id,
        kind: line.kind,
        standard: line.standard,
        clause: line.clause,
        applies_to: line.applies_to,
        thresholds: line
            .thresholds
            .into_iter()
            .map(LineThreshold::into_record)
            .collect(),
        text: line.text,
        title: line.title,
    });
    Ok(docs.collect())
}

impl LineThreshold {
    fn into_record(self) -> Threshold {
        let LineThreshold {
            quantity,
            comparator,
            value,
            unit,
            condition_state,
        } = self;
        Threshold {
            quantity,
            comparator,
            value,
            unit,
            condition_state,
        }
    }
}
