//! Building blocks every generator shares: what is measured, which provisions
//! cover a defect, the opening sentences (what, where, how big) and the closing
//! ones (risk, action, deadline), each with its trace.

use twinvault_schema::record::KnowledgeDoc;

use super::{CitedProvision, DefectInput, Measure, Sentence, Trace, risk_of};
use crate::knowledge::{Applicability, tag_values};
use crate::rate::{Case, deadline, table};

/// The value of `quantity` measured on `case`; `present` is 1 for any recorded defect.
pub fn measured(case: &Case, quantity: &str) -> Option<f64> {
    match quantity {
        "present" => Some(1.0),
        "section_loss" => case.section_loss.map(|b| f64::from(u8::from(b))),
        q => case.number(q),
    }
}

pub(crate) fn applicability(input: &DefectInput) -> Applicability<'_> {
    Applicability {
        class: &input.defect.class,
        material: &input.defect.material,
        component: Some(&input.component),
        exposure: input.exposure.as_deref(),
        environment: input.environment.as_deref(),
    }
}

/// Whether `doc` is about this defect: tagged with its class and admitting it.
pub(crate) fn covers(doc: &KnowledgeDoc, input: &DefectInput) -> bool {
    tag_values(doc, "class").any(|c| c == input.defect.class) && applicability(input).admits(doc)
}

pub(crate) fn cited(doc: &KnowledgeDoc) -> CitedProvision {
    CitedProvision {
        id: doc.id.clone(),
        standard: doc.standard.clone(),
        clause: doc.clause.clone(),
    }
}

pub(crate) fn geometry(case: &Case) -> Vec<Measure> {
    let mut out: Vec<Measure> = [
        "width_mm",
        "length_mm",
        "depth_mm",
        "extent_mm",
        "spacing_mm",
    ]
    .into_iter()
    .filter_map(|n| {
        case.number(n).map(|v| Measure {
            name: n.into(),
            value: v,
            unit: "mm".into(),
        })
    })
    .collect();
    if let Some(b) = case.section_loss {
        out.push(Measure {
            name: "section_loss".into(),
            value: f64::from(u8::from(b)),
            unit: "flag".into(),
        });
    }
    out
}

/// Words for a measurement in prose.
pub(crate) fn describe(name: &str) -> &'static str {
    match name {
        "width_mm" => "maximum width",
        "length_mm" => "length",
        "depth_mm" => "depth",
        "extent_mm" => "extent",
        "spacing_mm" => "crack spacing",
        "section_loss" => "section loss",
        _ => "presence",
    }
}

pub(crate) fn fmt_mm(v: f64) -> String {
    let s = format!("{v:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The sentences on action, risk and deadline, shared by every generator.
pub(crate) fn closing(class: &str, cs: u8) -> (String, Option<u32>, Vec<Sentence>) {
    let t = table();
    let action = t
        .actions
        .get(class)
        .and_then(|a| a.get(usize::from(cs) - 1))
        .cloned()
        .unwrap_or_default();
    let days =
        deadline(&t.default_concession.requirements, class, cs).map(|r| r.rectification_days);
    let rule = |id: &str| vec![Trace::Rule(id.into())];
    let mut s = vec![
        Sentence {
            text: format!("Risk is {} at condition state CS{cs}.", risk_of(cs)),
            trace: rule("pr-01-risk"),
        },
        Sentence {
            text: format!("Recommended action: {action}"),
            trace: rule("actions"),
        },
    ];
    s.push(match days {
        Some(d) => Sentence {
            text: format!("Under the concession the defect is to be rectified within {d} days."),
            trace: rule("pr-02-default-periods"),
        },
        None => Sentence {
            text: "No rectification period applies under the concession.".into(),
            trace: rule("pr-02-default-periods"),
        },
    });
    (action, days, s)
}

/// The opening sentences: what, where, and (with geometry) how big.
pub(crate) fn opening(input: &DefectInput, with_geometry: bool) -> Vec<Sentence> {
    let d = &input.defect;
    let mut s = vec![Sentence {
        text: format!(
            "{} on the {} of {}, {}.",
            capitalised(&d.class.replace('_', " ")),
            input.component.replace('_', " "),
            d.material.replace('_', " "),
            input.location
        ),
        trace: ["class", "component", "material", "location"]
            .map(|f| Trace::Input(f.into()))
            .to_vec(),
    }];
    let geo: Vec<Measure> = geometry(d).into_iter().filter(|m| m.unit == "mm").collect();
    if with_geometry && !geo.is_empty() {
        let parts: Vec<String> = geo
            .iter()
            .map(|m| format!("{} {} mm", describe(&m.name), fmt_mm(m.value)))
            .collect();
        s.push(Sentence {
            text: format!("Measured on the twin: {}.", parts.join(", ")),
            trace: geo
                .iter()
                .map(|m| Trace::Measurement(m.name.clone()))
                .collect(),
        });
    }
    if with_geometry && let Some(loss) = d.section_loss {
        let text = if loss {
            "A loss of section is measurable."
        } else {
            "No loss of section is measurable."
        };
        s.push(Sentence {
            text: text.into(),
            trace: vec![Trace::Measurement("section_loss".into())],
        });
    }
    s
}

fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}
