//! The rule-template baseline of Table 4: no retrieval and no knowledge base; one
//! fixed rule and one fixed citation per defect class (the reinforced-concrete
//! crack bands for every crack, whatever the material), the measured geometry
//! filled into fixed sentences.

use super::parts::{closing, geometry, opening};
use super::{CitedProvision, DefectInput, Diagnosis, Method, Sentence, Trace, risk_of};

/// The template diagnosis of `input`.
pub fn template(input: &DefectInput) -> Diagnosis {
    let d = &input.defect;
    let (cs, defect) = match d.class.as_str() {
        "crack" => {
            let w = d.width_mm.unwrap_or(0.0);
            (
                if w < 0.30 {
                    1
                } else if w <= 1.27 {
                    2
                } else {
                    3
                },
                "1130",
            )
        }
        "spalling" => {
            let deep =
                d.depth_mm.is_some_and(|v| v > 25.0) || d.extent_mm.is_some_and(|v| v > 150.0);
            (if deep { 3 } else { 2 }, "1080")
        }
        "exposed_rebar" => (if d.section_loss == Some(true) { 3 } else { 2 }, "1090"),
        _ => (if d.section_loss == Some(true) { 3 } else { 2 }, "1000"),
    };
    let mut sentences = opening(input, true);
    sentences.push(Sentence {
        text: format!("Condition state: CS{cs} (AASHTO MBEI Defect {defect})."),
        trace: vec![Trace::Rule("template".into())],
    });
    let (action, deadline_days, closing_sentences) = closing(&d.class, cs);
    sentences.extend(closing_sentences);
    Diagnosis {
        defect_id: input.id.clone(),
        method: Method::Template,
        class: d.class.clone(),
        material: d.material.clone(),
        component: input.component.clone(),
        location: input.location.clone(),
        geometry: geometry(d),
        condition_state: cs,
        risk: risk_of(cs).into(),
        citations: vec![CitedProvision {
            id: format!("aashto-mbei-{defect}"),
            standard: "AASHTO MBEI".into(),
            clause: format!("Defect {defect}"),
        }],
        action,
        deadline_days,
        sentences,
        retrieved: Vec::new(),
        flags: Vec::new(),
    }
}
