//! Knowledge documents: code provisions and expert cases, as Markdown with YAML
//! front matter (the body is the text) or as JSON Lines (one document a line).
//! Thresholds are data next to the prose, so ratings and citations can be
//! computed and checked by code.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use twinvault_schema::record::{KnowledgeDoc, Threshold};

use crate::{IngestError, Result};

const KINDS: [&str; 2] = ["provision", "case"];
const COMPARATORS: [&str; 4] = ["<", "<=", ">", ">="];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThresholdSpec {
    quantity: String,
    comparator: String,
    value: f64,
    unit: String,
    #[serde(default)]
    condition_state: u32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DocSpec {
    id: String,
    #[serde(default = "provision")]
    kind: String,
    standard: String,
    clause: String,
    #[serde(default, alias = "applies-to")]
    applies_to: Vec<String>,
    #[serde(default)]
    thresholds: Vec<ThresholdSpec>,
    #[serde(default)]
    title: String,
    /// JSON Lines carry the text here; Markdown in the body.
    #[serde(default)]
    text: String,
}

fn provision() -> String {
    "provision".into()
}

fn validate(file: &Path, at: &str, spec: DocSpec) -> Result<KnowledgeDoc> {
    let bad =
        |field: &str, reason: String| IngestError::invalid(file, format!("{at}{field}"), reason);
    for (field, value) in [
        ("id", &spec.id),
        ("standard", &spec.standard),
        ("clause", &spec.clause),
        ("text", &spec.text),
    ] {
        if value.trim().is_empty() {
            return Err(bad(field, "is empty".into()));
        }
    }
    if !KINDS.contains(&spec.kind.as_str()) {
        return Err(bad(
            "kind",
            format!("{:?} is not one of {KINDS:?}", spec.kind),
        ));
    }
    let mut thresholds = Vec::with_capacity(spec.thresholds.len());
    for (i, t) in spec.thresholds.into_iter().enumerate() {
        let field = format!("thresholds[{i}]");
        if !COMPARATORS.contains(&t.comparator.as_str()) {
            return Err(bad(
                &field,
                format!(
                    "comparator {:?} is not one of {COMPARATORS:?}",
                    t.comparator
                ),
            ));
        }
        if !t.value.is_finite() || t.quantity.is_empty() || t.unit.is_empty() {
            return Err(bad(
                &field,
                "needs a quantity, a finite value and a unit".into(),
            ));
        }
        if t.condition_state > 4 {
            return Err(bad(
                &field,
                format!("condition state {} is outside 1..4", t.condition_state),
            ));
        }
        thresholds.push(Threshold {
            quantity: t.quantity,
            comparator: t.comparator,
            value: t.value,
            unit: t.unit,
            condition_state: t.condition_state,
        });
    }
    Ok(KnowledgeDoc {
        id: spec.id,
        kind: spec.kind,
        standard: spec.standard,
        clause: spec.clause,
        applies_to: spec.applies_to,
        thresholds,
        text: spec.text.trim().to_string(),
        title: spec.title,
    })
}

fn read_markdown(file: &Path, text: &str) -> Result<KnowledgeDoc> {
    let rest = text
        .strip_prefix("---\n")
        .or_else(|| text.strip_prefix("---\r\n"))
        .ok_or_else(|| {
            IngestError::invalid(
                file,
                "front matter",
                "the file must start with a `---` line",
            )
        })?;
    let end = rest
        .find("\n---")
        .ok_or_else(|| IngestError::invalid(file, "front matter", "has no closing `---` line"))?;
    let mut spec: DocSpec = serde_yaml::from_str(&rest[..end])
        .map_err(|e| IngestError::invalid(file, "front matter", e.to_string()))?;
    let body = rest[end + 4..].trim_start_matches(['-', '\r', '\n']);
    if spec.text.is_empty() {
        spec.text = body.to_string();
    }
    validate(file, "", spec)
}

fn read_json_lines(file: &Path, text: &str) -> Result<Vec<KnowledgeDoc>> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, line)| {
            let at = format!("line {}: ", i + 1);
            let spec: DocSpec = serde_json::from_str(line).map_err(|e| {
                IngestError::invalid(file, format!("line {}", i + 1), e.to_string())
            })?;
            validate(file, &at, spec)
        })
        .collect()
}

fn collect_files(path: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    if path.is_file() {
        out.push(path.to_path_buf());
        return Ok(());
    }
    let entries = std::fs::read_dir(path).map_err(|e| IngestError::io(path, e))?;
    let mut children: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    children.sort();
    for child in children {
        let wanted = child.extension().is_some_and(|e| e == "md" || e == "jsonl");
        if child.is_dir() || wanted {
            collect_files(&child, out)?;
        }
    }
    Ok(())
}

/// Every document in `path` (a `.md` or `.jsonl` file, or a folder of them,
/// recursively, in name order), validated, ids unique.
pub fn read_knowledge(path: &Path) -> Result<Vec<KnowledgeDoc>> {
    let mut files = Vec::new();
    collect_files(path, &mut files)?;
    let mut docs = Vec::new();
    let mut seen = BTreeSet::new();
    for file in &files {
        let text = std::fs::read_to_string(file).map_err(|e| IngestError::io(file, e))?;
        let found = match file.extension().and_then(|e| e.to_str()) {
            Some("md") => vec![read_markdown(file, &text)?],
            Some("jsonl") => read_json_lines(file, &text)?,
            _ => {
                return Err(IngestError::invalid(
                    file,
                    "file",
                    "is neither .md nor .jsonl",
                ));
            }
        };
        for doc in found {
            if !seen.insert(doc.id.clone()) {
                return Err(IngestError::invalid(
                    file,
                    "id",
                    format!("{:?} appears twice", doc.id),
                ));
            }
            docs.push(doc);
        }
    }
    if docs.is_empty() {
        return Err(IngestError::invalid(
            path,
            "documents",
            "none found (.md or .jsonl)",
        ));
    }
    Ok(docs)
}

#[cfg(test)]
mod tests {
    use super::*;

    const CRACK: &str = "---\nid: mbei-1130-cs2\nstandard: AASHTO MBEI 2019\nclause: \"1130\"\n\
applies-to: [crack, \"12\"]\nthresholds:\n  - {quantity: max_width_mm, comparator: \">\", value: 0.30, unit: mm, condition_state: 2}\n\
---\nCracks in reinforced concrete wider than 0.30 mm put the element in condition state 2.\n";

    #[test]
    fn markdown_and_json_lines() {
        let doc = read_markdown(Path::new("a.md"), CRACK).unwrap();
        assert_eq!(
            (doc.id.as_str(), doc.clause.as_str(), doc.kind.as_str()),
            ("mbei-1130-cs2", "1130", "provision")
        );
        assert_eq!(doc.applies_to, ["crack", "12"]);
        assert_eq!(doc.thresholds[0].value, 0.30);
        assert!(doc.text.starts_with("Cracks in"));

        let line = r#"{"id":"case-7","kind":"case","standard":"expert","clause":"-","text":"Spall at a drain outlet."}"#;
        let docs = read_json_lines(Path::new("b.jsonl"), line).unwrap();
        assert_eq!(docs[0].kind, "case");
    }

    #[test]
    fn refusals_name_the_field() {
        let err = read_markdown(Path::new("a.md"), &CRACK.replace("\">\"", "\"=>\"")).unwrap_err();
        assert!(err.to_string().contains("thresholds[0]"), "{err}");
        let err = read_markdown(Path::new("a.md"), "no front matter").unwrap_err();
        assert!(err.to_string().contains("front matter"), "{err}");
        let err = read_json_lines(Path::new("b.jsonl"), "{\"id\":\"x\"}").unwrap_err();
        assert!(err.to_string().contains("b.jsonl: line 1"), "{err}");
    }
}
