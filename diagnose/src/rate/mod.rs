//! Rating one measured defect: its AASHTO MBEI condition state from the
//! provision table's thresholds, the provisions cited (the defect provision
//! that set the state, and every durability limit the measurement breaches),
//! the recommended action, and the deadline under the concession.
//!
//! There is no CS4 threshold in the table: MBEI's CS4 means "warrants a
//! structural review", which FACTS.md gives no number for, so a rating never
//! reaches CS4 from measurements alone.

mod case;
pub mod provisions;

use serde::Serialize;
use twinvault_schema::record::Component;

pub use case::{CASE_CLASSES, Case, MATERIALS};
pub use provisions::{CategoryRequirement, Provision, ProvisionTable, Rule, table};

use crate::{Error, Result};

/// A provision as the standard names it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Citation {
    pub standard: String,
    pub clause: String,
}

/// The result of rating a case.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rating {
    /// "CS1" … "CS4".
    pub condition_state: String,
    pub citations: Vec<Citation>,
    pub action: String,
    /// Days to rectify under the concession; `None` when no period applies.
    pub deadline_days: Option<u32>,
    /// Days to respond (make safe), when the concession sets one.
    pub response_days: Option<u32>,
    /// The measurement that set the condition state.
    pub governed_by: String,
}

/// The condition state `rule` gives `case`, if the case has its measurement.
fn grade(rule: &Rule, case: &Case) -> Option<u8> {
    match rule {
        Rule::Bands { measure, bands } => {
            let v = case.number(measure)?;
            bands
                .iter()
                .find(|b| match b.max {
                    None => true,
                    Some(m) if b.inclusive => v <= m,
                    Some(m) => v < m,
                })
                .map(|b| b.cs)
        }
        Rule::Flag {
            if_false, if_true, ..
        } => Some(if case.section_loss.unwrap_or(false) {
            *if_true
        } else {
            *if_false
        }),
    }
}

/// Rates `case` with the compiled-in table and `requirements` (the concession's;
/// the table's default periods when empty).
pub fn rate(case: &Case, requirements: &[CategoryRequirement]) -> Result<Rating> {
    rate_with(table(), case, requirements)
}

/// Rates `case` against `table`.
pub fn rate_with(
    table: &ProvisionTable,
    case: &Case,
    requirements: &[CategoryRequirement],
) -> Result<Rating> {
    let (class, material) = (case.class.as_str(), case.material.as_str());
    let applicable: Vec<&Provision> = table
        .provisions
        .iter()
        .filter(|p| p.applies(class, material, case.element))
        .collect();
    let defect = table
        .defect_provision(class, material, case.element)
        .ok_or_else(|| {
            Error::invalid(
                "case",
                "material",
                format!("no provision in the table rates {class} on {material}"),
            )
        })?;
    let graded: Vec<(u8, &str)> = defect
        .rules
        .iter()
        .filter_map(|r| grade(r, case).map(|cs| (cs, r.measure())))
        .collect();
    let &(cs, governed_by) = graded.iter().max_by_key(|g| g.0).ok_or_else(|| {
        let needs: Vec<&str> = defect.rules.iter().map(Rule::measure).collect();
        Error::invalid(
            "case",
            needs.join(" or "),
            format!("{} needs one of these measurements", defect.clause),
        )
    })?;
    let mut citations = vec![Citation {
        standard: defect.standard.clone(),
        clause: defect.clause.clone(),
    }];
    for p in &applicable {
        let Some(limit) = &p.limit else { continue };
        let breached = case.number(&limit.measure).is_some_and(|v| v > limit.max);
        let cited = citations
            .iter()
            .any(|c| c.standard == p.standard && c.clause == p.clause);
        if breached && !cited {
            citations.push(Citation {
                standard: p.standard.clone(),
                clause: p.clause.clone(),
            });
        }
    }
    let action = table
        .actions
        .get(class)
        .and_then(|a| a.get(usize::from(cs) - 1))
        .cloned()
        .unwrap_or_else(|| format!("Act on a CS{cs} {class} as the inspection manual directs."));
    let reqs = if requirements.is_empty() {
        &table.default_concession.requirements[..]
    } else {
        requirements
    };
    let period = deadline(reqs, class, cs);
    Ok(Rating {
        condition_state: format!("CS{cs}"),
        citations,
        action,
        deadline_days: period.map(|r| r.rectification_days),
        response_days: period.map(|r| r.response_days).filter(|&d| d > 0),
        governed_by: governed_by.to_string(),
    })
}

/// The material (as [`MATERIALS`] spell it; reinforced concrete when not
/// recorded or not one of them) and AASHTO element number of component `id`.
pub fn material_and_element(components: &[Component], id: &str) -> (String, Option<u32>) {
    let c = components.iter().find(|c| c.id == id);
    let material = c
        .map(|c| c.material.trim().replace([' ', '-'], "_").to_lowercase())
        .filter(|m| MATERIALS.contains(&m.as_str()))
        .unwrap_or_else(|| "reinforced_concrete".into());
    (material, c.and_then(|c| c.element_code.parse().ok()))
}

/// The requirement that governs a CS `cs` defect of `class`: of those for the
/// class (or `*`) that apply from `cs` or better, the one with the highest
/// starting state; one naming the class beats `*` at the same state.
pub fn deadline<'a>(
    reqs: &'a [CategoryRequirement],
    class: &str,
    cs: u8,
) -> Option<&'a CategoryRequirement> {
    reqs.iter()
        .filter(|r| (r.category == class || r.category == "*") && r.from_condition_state <= cs)
        .max_by_key(|r| (r.from_condition_state, r.category == class))
}
