//! A defect to report on (the measured case plus where it is and its exposure),
//! and the project's report cases with their reference reports
//! (`diagnose/data/report_cases/cases.jsonl`, written by
//! `tools/diagnose/gen_report_cases.py`).

use std::sync::OnceLock;

use serde_json::Value;

use crate::knowledge::json_lines;
use crate::rate::Case;
use crate::{Error, Result};

const CASES: &str = include_str!("../../data/report_cases/cases.jsonl");

/// One measured defect with its context.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DefectInput {
    pub id: String,
    pub defect: Case,
    /// deck, girder, pier, abutment, tunnel_lining, culvert_barrel, bearing, …
    pub component: String,
    /// Free text: span, face, ring, distance.
    pub location: String,
    /// EN 1992-1-1 exposure class (`XD3`), when the asset's code is EN.
    pub exposure: Option<String>,
    /// ACI 224R environment (`de_icing`) or GB 50010 class (`gb_mild`).
    pub environment: Option<String>,
}

/// What the reference report concluded, and its text.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    pub condition_state: String,
    pub citations: Vec<String>,
    pub deadline_days: Option<u32>,
    pub text: String,
}

/// A defect and its reference report.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportCase {
    pub input: DefectInput,
    pub reference: Reference,
}

fn text_field(
    map: &serde_json::Map<String, Value>,
    key: &str,
    input: &str,
) -> Result<Option<String>> {
    match map.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::String(s)) => Ok(Some(s.clone())),
        Some(other) => Err(Error::invalid(
            input,
            key,
            format!("{other} is not a string"),
        )),
    }
}

impl DefectInput {
    /// From a JSON object: `id`, `defect` (the `report diagnosis --case` keys),
    /// `component`, `location`, `exposure`, `environment`; other keys are ignored.
    pub fn from_value(value: &Value, input: &str) -> Result<Self> {
        let map = value
            .as_object()
            .ok_or_else(|| Error::invalid(input, "json", "is not a JSON object"))?;
        let defect = map
            .get("defect")
            .ok_or_else(|| Error::invalid(input, "defect", "is missing"))?;
        let defect = Case::from_json(&defect.to_string(), &format!("{input}: defect"))?;
        Ok(DefectInput {
            id: text_field(map, "id", input)?.unwrap_or_default(),
            defect,
            component: text_field(map, "component", input)?.unwrap_or_else(|| "unspecified".into()),
            location: text_field(map, "location", input)?.unwrap_or_default(),
            exposure: text_field(map, "exposure", input)?,
            environment: text_field(map, "environment", input)?,
        })
    }
}

fn reference(value: &Value, input: &str) -> Result<Reference> {
    let bad = |field: &str| {
        Error::invalid(
            input,
            format!("reference.{field}"),
            "is missing or mistyped",
        )
    };
    let cs = value["condition_state"]
        .as_str()
        .ok_or_else(|| bad("condition_state"))?;
    let citations = value["citations"]
        .as_array()
        .ok_or_else(|| bad("citations"))?;
    Ok(Reference {
        condition_state: cs.to_string(),
        citations: citations
            .iter()
            .filter_map(|c| c.as_str().map(str::to_string))
            .collect(),
        deadline_days: value["deadline_days"].as_u64().map(|d| d as u32),
        text: value["text"]
            .as_str()
            .ok_or_else(|| bad("text"))?
            .to_string(),
    })
}

/// Report cases from JSON Lines (`input` names the file in errors).
pub fn parse_cases(text: &str, input: &str) -> Result<Vec<ReportCase>> {
    let lines: Vec<(String, Value)> = json_lines(text, input)?;
    lines
        .into_iter()
        .map(|(at, value)| {
            Ok(ReportCase {
                input: DefectInput::from_value(&value, &at)?,
                reference: reference(&value["reference"], &at)?,
            })
        })
        .collect()
}

/// The project's report cases, parsed once.
pub fn builtin_cases() -> &'static [ReportCase] {
    static C: OnceLock<Vec<ReportCase>> = OnceLock::new();
    C.get_or_init(|| {
        parse_cases(CASES, "report_cases/cases.jsonl").expect("report cases are valid")
    })
}
