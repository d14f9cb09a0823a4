//! The concession as a person writes it (JSON) and the checks every concession
//! record passes before it is stored or evaluated.

use serde::Deserialize;
use twinvault_schema::record::{
    Concession, ConditionFloor, DefectCategoryRequirement, HandbackRequirement, Party,
};

use super::day;
use crate::{DEFECT_CLASSES, Error, Result};

/// `concession.json`: the fields of the `Concession` record; unknown fields are refused.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConcessionSpec {
    pub id: String,
    pub start_date: String,
    pub end_date: String,
    pub currency: String,
    pub daily_availability_charge: f64,
    #[serde(default)]
    pub parties: Vec<PartySpec>,
    #[serde(default)]
    pub defect_requirements: Vec<RequirementSpec>,
    #[serde(default)]
    pub condition_floors: Vec<FloorSpec>,
    #[serde(default)]
    pub handback: Vec<HandbackSpec>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartySpec {
    pub name: String,
    pub role: String,
    /// ed25519 public key, hex (optional).
    #[serde(default)]
    pub public_key: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RequirementSpec {
    pub category: String,
    pub from_condition_state: u32,
    pub response_days: u32,
    pub rectification_days: u32,
    pub deduction_factor: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorSpec {
    /// Empty or absent: the whole asset.
    #[serde(default)]
    pub element_code: String,
    pub min_condition_index: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandbackSpec {
    pub description: String,
    #[serde(default)]
    pub residual_life_years: f64,
    pub min_condition_index: f64,
}

impl ConcessionSpec {
    /// Parses and checks `text` (the file `input`) into a record.
    pub fn from_json(text: &str, input: &str) -> Result<Concession> {
        let spec: ConcessionSpec =
            serde_json::from_str(text).map_err(|e| Error::invalid(input, "json", e.to_string()))?;
        let mut parties = Vec::new();
        for (i, p) in spec.parties.iter().enumerate() {
            let public_key = hex::decode(&p.public_key).map_err(|e| {
                Error::invalid(input, format!("parties[{i}].public_key"), e.to_string())
            })?;
            parties.push(Party {
                name: p.name.clone(),
                role: p.role.clone(),
                public_key,
            });
        }
        let record = Concession {
            id: spec.id,
            parties,
            start_date: spec.start_date,
            end_date: spec.end_date,
            defect_requirements: spec
                .defect_requirements
                .into_iter()
                .map(|r| DefectCategoryRequirement {
                    category: r.category,
                    response_days: r.response_days,
                    rectification_days: r.rectification_days,
                    from_condition_state: r.from_condition_state,
                    deduction_factor: r.deduction_factor,
                })
                .collect(),
            condition_floors: spec
                .condition_floors
                .into_iter()
                .map(|f| ConditionFloor {
                    element_code: f.element_code,
                    min_condition_index: f.min_condition_index,
                })
                .collect(),
            handback: spec
                .handback
                .into_iter()
                .map(|h| HandbackRequirement {
                    description: h.description,
                    residual_life_years: h.residual_life_years,
                    min_condition_index: h.min_condition_index,
                })
                .collect(),
            daily_availability_charge: spec.daily_availability_charge,
            currency: spec.currency,
        };
        validate(&record, input)?;
        Ok(record)
    }
}

fn index_ok(v: f64) -> bool {
    v.is_finite() && (0.0..=100.0).contains(&v)
}

/// Checks a concession record; errors name `input`, the field and the reason.
pub fn validate(c: &Concession, input: &str) -> Result<()> {
    let bad = |field: String, reason: String| Err(Error::invalid(input, field, reason));
    if c.id.is_empty() || c.id.len() > 128 || c.id.contains(char::is_whitespace) {
        return bad(
            "id".into(),
            format!("{:?}: use 1-128 characters without spaces", c.id),
        );
    }
    let start = day(&c.start_date).map_err(|_| {
        Error::invalid(
            input,
            "start_date",
            format!("{:?} is not YYYY-MM-DD", c.start_date),
        )
    })?;
    let end = day(&c.end_date).map_err(|_| {
        Error::invalid(
            input,
            "end_date",
            format!("{:?} is not YYYY-MM-DD", c.end_date),
        )
    })?;
    if end <= start {
        return bad("end_date".into(), "must lie after start_date".into());
    }
    if c.currency.len() != 3 || !c.currency.chars().all(|ch| ch.is_ascii_uppercase()) {
        return bad(
            "currency".into(),
            format!("{:?}: use an ISO 4217 code such as EUR", c.currency),
        );
    }
    if !(c.daily_availability_charge.is_finite() && c.daily_availability_charge >= 0.0) {
        return bad(
            "daily_availability_charge".into(),
            "must be finite and ≥ 0".into(),
        );
    }
    for (i, p) in c.parties.iter().enumerate() {
        if !["authority", "concessionaire", "auditor"].contains(&p.role.as_str()) {
            return bad(
                format!("parties[{i}].role"),
                format!(
                    "{:?}: expected authority, concessionaire or auditor",
                    p.role
                ),
            );
        }
        if !(p.public_key.is_empty() || p.public_key.len() == 32) {
            return bad(
                format!("parties[{i}].public_key"),
                "must be 32 bytes".into(),
            );
        }
    }
    for (i, r) in c.defect_requirements.iter().enumerate() {
        let field = |f: &str| format!("defect_requirements[{i}].{f}");
        if !DEFECT_CLASSES.contains(&r.category.as_str()) {
            return bad(
                field("category"),
                format!(
                    "{:?} is not one of {}",
                    r.category,
                    DEFECT_CLASSES.join(", ")
                ),
            );
        }
        if !(1..=4).contains(&r.from_condition_state) {
            return bad(
                field("from_condition_state"),
                format!("{} is not 1–4", r.from_condition_state),
            );
        }
        if r.rectification_days == 0 || r.rectification_days < r.response_days {
            return bad(
                field("rectification_days"),
                format!(
                    "{} must be > 0 and ≥ response_days ({})",
                    r.rectification_days, r.response_days
                ),
            );
        }
        if !(r.deduction_factor.is_finite() && r.deduction_factor >= 0.0) {
            return bad(field("deduction_factor"), "must be finite and ≥ 0".into());
        }
        let twin = c.defect_requirements[..i].iter().position(|o| {
            o.category == r.category && o.from_condition_state == r.from_condition_state
        });
        if let Some(j) = twin {
            return bad(
                field("category"),
                format!(
                    "{} from CS{} is already required by defect_requirements[{j}]",
                    r.category, r.from_condition_state
                ),
            );
        }
    }
    for (i, f) in c.condition_floors.iter().enumerate() {
        if !index_ok(f.min_condition_index) {
            return bad(
                format!("condition_floors[{i}].min_condition_index"),
                "must be 0–100".into(),
            );
        }
    }
    for (i, h) in c.handback.iter().enumerate() {
        if !index_ok(h.min_condition_index) {
            return bad(
                format!("handback[{i}].min_condition_index"),
                "must be 0–100".into(),
            );
        }
        if !(h.residual_life_years.is_finite() && h.residual_life_years >= 0.0) {
            return bad(
                format!("handback[{i}].residual_life_years"),
                "must be ≥ 0".into(),
            );
        }
    }
    Ok(())
}
