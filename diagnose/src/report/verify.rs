//! The verifier (seed §3.4, post-processing): every cited provision must exist in
//! the knowledge base under the standard and clause stated, be about this defect
//! class and admit its material, component and exposure, and, if it is a
//! durability limit, be breached by the measurements; the condition state must be
//! the one the rating table's thresholds give; every length must be in
//! millimetres and match a measurement or a cited threshold. It corrects what it
//! can (drops or adds citations, restates the state, action and deadline,
//! converts units) and flags every change.

use serde::Serialize;

use super::parts::{cited, closing, covers, fmt_mm, measured};
use super::{DefectInput, Diagnosis, Sentence, Trace, risk_of};
use crate::knowledge::{KnowledgeBase, holds};
use crate::rate::{rate, table};

/// What the verifier found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Verification {
    /// Citations as written, and how many of them checked out unchanged.
    pub citations_checked: usize,
    pub citations_verified: usize,
    pub corrections: Vec<String>,
}

/// Whether a limit provision `doc` is breached by the measurements of `input`.
fn breached(doc: &twinvault_schema::record::KnowledgeDoc, input: &DefectInput) -> Option<bool> {
    let limits: Vec<_> = doc
        .thresholds
        .iter()
        .filter(|t| t.condition_state == 0)
        .collect();
    if limits.is_empty() {
        return None;
    }
    Some(
        limits
            .iter()
            .any(|t| measured(&input.defect, &t.quantity).is_some_and(|v| holds(t, v))),
    )
}

/// Checks and corrects `report` in place; the corrections are also appended to its flags.
pub fn verify(report: &mut Diagnosis, input: &DefectInput, kb: &KnowledgeBase) -> Verification {
    let mut v = Verification {
        citations_checked: report.citations.len(),
        ..Verification::default()
    };
    let mut kept = Vec::new();
    for c in std::mem::take(&mut report.citations) {
        let Some(doc) = kb.get(&c.id) else {
            v.corrections
                .push(format!("dropped citation {}: no such provision", c.id));
            continue;
        };
        if !covers(doc, input) || breached(doc, input) == Some(false) {
            v.corrections.push(format!(
                "dropped citation {}: does not apply to this {} ({}, {})",
                c.id, input.defect.class, input.defect.material, input.component
            ));
            continue;
        }
        if (c.standard.as_str(), c.clause.as_str()) != (doc.standard.as_str(), doc.clause.as_str())
        {
            v.corrections.push(format!(
                "restated citation {} as {} {}",
                c.id, doc.standard, doc.clause
            ));
        } else {
            v.citations_verified += 1;
        }
        kept.push(cited(doc));
    }
    report.citations = kept;
    // The rating table is the authority on the state; its defect provision must be cited.
    if let Ok(rating) = rate(&input.defect, &[]) {
        let cs: u8 = rating.condition_state[2..]
            .parse()
            .unwrap_or(report.condition_state);
        let (class, material) = (input.defect.class.as_str(), input.defect.material.as_str());
        let defect = table()
            .provisions
            .iter()
            .find(|p| !p.rules.is_empty() && p.applies(class, material, input.defect.element));
        if let Some(doc) = defect.and_then(|p| kb.get(&p.id))
            && !report.citations.iter().any(|c| c.id == doc.id)
        {
            v.corrections
                .push(format!("added citation {}: it grades this defect", doc.id));
            report.citations.insert(0, cited(doc));
        }
        if cs != report.condition_state {
            v.corrections.push(format!(
                "condition state CS{} restated as CS{cs} ({} governs)",
                report.condition_state, rating.governed_by
            ));
            restate(report, cs, &rating.governed_by);
        }
    }
    for doc in kb.of_kind("provision") {
        if breached(doc, input) == Some(true)
            && covers(doc, input)
            && !report.citations.iter().any(|c| c.id == doc.id)
        {
            v.corrections.push(format!(
                "added citation {}: the measurements breach its limit",
                doc.id
            ));
            report.citations.push(cited(doc));
        }
    }
    check_units(report, input, kb, &mut v);
    report.flags.extend(v.corrections.iter().cloned());
    v
}

/// Replaces the state, risk, action and deadline, and their sentences.
fn restate(report: &mut Diagnosis, cs: u8, governed_by: &str) {
    let (action, days, closing_sentences) = closing(&report.class, cs);
    report.sentences.retain(|s| !s.trace.iter().any(|t| matches!(t, Trace::Rule(r) if r == "pr-01-risk" || r == "actions" || r == "pr-02-default-periods")) && !s.text.contains("condition state CS") && !s.text.contains("Condition state:"));
    report.sentences.push(Sentence {
        text: format!("The verifier rates it condition state CS{cs} from the rating thresholds ({governed_by})."),
        trace: vec![Trace::Rule("verifier".into()), Trace::Measurement(governed_by.into())],
    });
    report.sentences.extend(closing_sentences);
    report.condition_state = cs;
    report.risk = risk_of(cs).into();
    report.action = action;
    report.deadline_days = days;
}

/// Lengths in other units are converted to millimetres; a millimetre figure must
/// be a measurement or a threshold of a cited provision.
fn check_units(
    report: &mut Diagnosis,
    input: &DefectInput,
    kb: &KnowledgeBase,
    v: &mut Verification,
) {
    let mut known: Vec<f64> = report.geometry.iter().map(|m| m.value).collect();
    known.extend(
        [
            "width_mm",
            "length_mm",
            "depth_mm",
            "extent_mm",
            "spacing_mm",
        ]
        .iter()
        .filter_map(|q| measured(&input.defect, q)),
    );
    for c in &report.citations {
        known.extend(
            kb.get(&c.id)
                .into_iter()
                .flat_map(|d| d.thresholds.iter().map(|t| t.value)),
        );
    }
    for s in &mut report.sentences {
        let words: Vec<String> = s.text.split(' ').map(str::to_string).collect();
        let mut out = Vec::with_capacity(words.len());
        let mut i = 0;
        while i < words.len() {
            let number = words[i].parse::<f64>().ok();
            let unit = words
                .get(i + 1)
                .map(|u| u.trim_end_matches(['.', ',', ';', ')']));
            let factor = match unit {
                Some("cm") => Some(10.0),
                Some("in" | "inch" | "inches") => Some(25.4),
                _ => None,
            };
            match (number, factor, unit) {
                (Some(n), Some(f), Some(u)) => {
                    let tail = &words[i + 1][u.len()..];
                    v.corrections
                        .push(format!("converted {n} {u} to {} mm", fmt_mm(n * f)));
                    out.push(fmt_mm(n * f));
                    out.push(format!("mm{tail}"));
                    i += 2;
                    continue;
                }
                (Some(n), None, Some("mm"))
                    if !known
                        .iter()
                        .any(|k| (k - n).abs() <= printed_tolerance(&words[i])) =>
                {
                    v.corrections
                        .push(format!("unsupported figure {n} mm in: {}", s.text));
                }
                _ => {}
            }
            out.push(words[i].clone());
            i += 1;
        }
        s.text = out.join(" ");
    }
}

/// Half a unit of the last printed digit: `32.59` stands for any value that
/// rounds to it, so a measurement printed to two decimals is still supported.
fn printed_tolerance(word: &str) -> f64 {
    let decimals = word.split_once('.').map_or(0, |(_, frac)| frac.len());
    0.5 * 10f64.powi(-(decimals as i32)) + 1e-9
}

#[cfg(test)]
mod tests {
    use super::printed_tolerance;

    #[test]
    fn a_figure_stands_for_the_values_that_round_to_it() {
        let supported = |printed: &str, value: f64| {
            let n: f64 = printed.parse().unwrap();
            (value - n).abs() <= printed_tolerance(printed)
        };
        assert!(supported("32.59", 32.593852));
        assert!(!supported("32.59", 32.6));
        assert!(supported("2201", 2201.26));
        assert!(!supported("0.2", 0.26));
    }
}
