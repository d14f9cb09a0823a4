//! The grounded generator: retrieve provisions and expert cases for the fused
//! query, grade the defect with the thresholds of the retrieved provisions that
//! apply, cite the provision that graded it and every retrieved durability limit
//! the measurements breach, and write each sentence from a measurement, a
//! provision or a rule, recording which. Without geometry the measurements are
//! unknown: the condition state is taken from the nearest expert case.

use twinvault_schema::record::{KnowledgeDoc, Threshold};

use super::parts::{cited, closing, covers, describe, fmt_mm, geometry, measured, opening};
use super::{
    CitedProvision, DefectInput, Diagnosis, Method, Sentence, Trace, fused_query, risk_of,
};
use crate::Result;
use crate::knowledge::{KnowledgeBase, case_condition_state, holds};
use crate::rate::Case;
use crate::retrieve::{Query, Retriever};

/// Top-k of the seed: five provisions; three expert cases beside them.
const PROVISIONS_K: usize = 5;
const CASES_K: usize = 3;

/// The graded state of `case` under `doc` and the threshold that set it (none: CS1).
fn grade<'a>(doc: &'a KnowledgeDoc, case: &Case) -> (u8, Option<&'a Threshold>) {
    let fired = doc
        .thresholds
        .iter()
        .filter(|t| t.condition_state > 0)
        .filter(|t| measured(case, &t.quantity).is_some_and(|v| holds(t, v)))
        .max_by_key(|t| (t.condition_state, t.quantity != "present"));
    (fired.map_or(1, |t| t.condition_state.min(4) as u8), fired)
}

/// How many of `doc`'s grading thresholds `case` has a measurement for.
fn graded_measures(doc: &KnowledgeDoc, case: &Case) -> usize {
    let grading = doc.thresholds.iter().filter(|t| t.condition_state > 0);
    grading
        .filter(|t| t.quantity != "present" && measured(case, &t.quantity).is_some())
        .count()
}

/// The grounded diagnosis of `input`; `with_geometry = false` is the ablation
/// that neither queries with nor reads the measured geometry.
pub fn grounded(
    input: &DefectInput,
    kb: &KnowledgeBase,
    retriever: &dyn Retriever,
    with_geometry: bool,
) -> Result<Diagnosis> {
    let text = fused_query(input, with_geometry);
    let search = |kind: &str, k| {
        retriever.search(&Query {
            text: text.clone(),
            kind: Some(kind.into()),
            k,
        })
    };
    let (prov_hits, case_hits) = (search("provision", PROVISIONS_K)?, search("case", CASES_K)?);
    let provisions: Vec<&KnowledgeDoc> = prov_hits
        .iter()
        .filter_map(|h| kb.get(&h.id))
        .filter(|d| covers(d, input))
        .collect();
    let cases: Vec<&KnowledgeDoc> = case_hits
        .iter()
        .filter_map(|h| kb.get(&h.id))
        .filter(|d| covers(d, input))
        .collect();
    let case = &input.defect;
    let grading: Vec<&KnowledgeDoc> = provisions
        .iter()
        .copied()
        .filter(|d| d.thresholds.iter().any(|t| t.condition_state > 0))
        .collect();
    let mut sentences = opening(input, with_geometry);
    let mut citations = Vec::new();
    let cs = if with_geometry {
        // The provision that grades the defect on most of its measurements, best-ranked first.
        let rater = grading.iter().copied().max_by_key(|d| {
            (
                graded_measures(d, case),
                std::cmp::Reverse(grading.iter().position(|x| x.id == d.id)),
            )
        });
        match rater {
            Some(doc) => {
                let (cs, by) = grade(doc, case);
                citations.push(cited(doc));
                let why = match by {
                    Some(t) if t.quantity == "present" => {
                        "a recorded defect of this kind".to_string()
                    }
                    Some(t) if t.unit == "flag" => {
                        format!("{} is measurable", describe(&t.quantity))
                    }
                    Some(t) => format!(
                        "{} {} {} is {} {} {}",
                        describe(&t.quantity),
                        fmt_value(case, &t.quantity),
                        t.unit,
                        comparator_words(&t.comparator),
                        fmt_mm(t.value),
                        t.unit
                    ),
                    None => "no grading threshold is reached".to_string(),
                };
                let mut trace = vec![Trace::Provision(doc.id.clone())];
                trace.extend(
                    by.filter(|t| t.quantity != "present")
                        .map(|t| Trace::Measurement(t.quantity.clone())),
                );
                sentences.push(Sentence {
                    text: format!(
                        "{} {} rates it condition state CS{cs}: {why}.",
                        doc.standard, doc.clause
                    ),
                    trace,
                });
                cs
            }
            None => 2,
        }
    } else {
        let nearest = cases
            .iter()
            .find_map(|c| case_condition_state(c).map(|cs| (cs, c)));
        if let Some(doc) = grading.first() {
            citations.push(cited(doc));
        }
        match nearest {
            Some((cs, c)) => {
                sentences.push(Sentence { text: format!("As in the comparable expert case {} ({}), condition state CS{cs} is assigned.", c.clause, c.title), trace: vec![Trace::Case(c.id.clone())] });
                cs
            }
            None => 2,
        }
    };
    if with_geometry {
        for doc in &provisions {
            let breached = doc.thresholds.iter().find(|t| {
                t.condition_state == 0 && measured(case, &t.quantity).is_some_and(|v| holds(t, v))
            });
            let Some(t) = breached else { continue };
            if citations.iter().any(|c: &CitedProvision| c.id == doc.id) {
                continue;
            }
            citations.push(cited(doc));
            let scope = doc
                .applies_to
                .iter()
                .find(|t| t.starts_with("exposure:") || t.starts_with("environment:"))
                .map(|t| {
                    format!(
                        " ({})",
                        t.split_once(':').map_or("", |x| x.1).replace('_', " ")
                    )
                })
                .unwrap_or_default();
            sentences.push(Sentence {
                text: format!(
                    "The {} of {} {} exceeds the {} {} limit of {} {}{scope}.",
                    describe(&t.quantity),
                    fmt_value(case, &t.quantity),
                    t.unit,
                    fmt_mm(t.value),
                    t.unit,
                    doc.standard,
                    doc.clause
                ),
                trace: vec![
                    Trace::Provision(doc.id.clone()),
                    Trace::Measurement(t.quantity.clone()),
                ],
            });
        }
    }
    let (action, deadline_days, closing_sentences) = closing(&case.class, cs);
    sentences.extend(closing_sentences);
    Ok(Diagnosis {
        defect_id: input.id.clone(),
        method: if with_geometry {
            Method::Grounded
        } else {
            Method::RetrievalNoGeometry
        },
        class: case.class.clone(),
        material: case.material.clone(),
        component: input.component.clone(),
        location: input.location.clone(),
        geometry: if with_geometry {
            geometry(case)
        } else {
            Vec::new()
        },
        condition_state: cs,
        risk: risk_of(cs).into(),
        citations,
        action,
        deadline_days,
        sentences,
        retrieved: prov_hits
            .into_iter()
            .chain(case_hits)
            .map(|h| h.id)
            .collect(),
        flags: Vec::new(),
    })
}

fn fmt_value(case: &Case, quantity: &str) -> String {
    measured(case, quantity).map(fmt_mm).unwrap_or_default()
}

fn comparator_words(c: &str) -> &'static str {
    match c {
        "<" => "below",
        "<=" => "at most",
        ">" => "above",
        _ => "at least",
    }
}
