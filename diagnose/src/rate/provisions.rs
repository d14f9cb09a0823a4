//! The provision table (`diagnose/data/provisions.json`, compiled in): code
//! provisions as structured thresholds, the default concession periods, the
//! recommended actions and the JTG/T H21-2011 scoring tables.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use serde::Deserialize;

use crate::{Error, Result};

const TABLE: &str = include_str!("../../data/provisions.json");

/// One condition-state band of a measure.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct Band {
    pub cs: u8,
    /// Upper bound of the band; `None` for the last, open band.
    #[serde(default)]
    pub max: Option<f64>,
    /// Whether `max` itself belongs to this band.
    #[serde(default)]
    pub inclusive: bool,
}

/// How one measurement maps to a condition state.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Rule {
    /// A number graded by bands in increasing order.
    Bands { measure: String, bands: Vec<Band> },
    /// A yes/no observation.
    Flag {
        measure: String,
        if_false: u8,
        if_true: u8,
    },
}

impl Rule {
    pub fn measure(&self) -> &str {
        match self {
            Rule::Bands { measure, .. } | Rule::Flag { measure, .. } => measure,
        }
    }
}

/// A value above `max` breaches the limit.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct Limit {
    pub measure: String,
    pub max: f64,
}

/// One provision.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct Provision {
    pub id: String,
    pub standard: String,
    pub clause: String,
    pub title: String,
    pub classes: Vec<String>,
    pub materials: Vec<String>,
    /// AASHTO element numbers it is limited to; empty = any element.
    #[serde(default)]
    pub elements: Vec<u32>,
    pub text: String,
    /// Condition-state rules (defect provisions).
    #[serde(default)]
    pub rules: Vec<Rule>,
    /// A durability limit (crack-width provisions).
    #[serde(default)]
    pub limit: Option<Limit>,
}

impl Provision {
    /// Whether the provision covers a defect of `class` in `material` on `element`.
    pub fn applies(&self, class: &str, material: &str, element: Option<u32>) -> bool {
        self.classes.iter().any(|c| c == class)
            && self.materials.iter().any(|m| m == material)
            && (self.elements.is_empty() || element.is_some_and(|e| self.elements.contains(&e)))
    }
}

/// A concession's periods for one defect category from a condition state on
/// (the in-memory form of the schema's `DefectCategoryRequirement`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct CategoryRequirement {
    /// A defect class, or `*` for any.
    pub category: String,
    pub from_condition_state: u8,
    /// 0 = not set.
    pub response_days: u32,
    pub rectification_days: u32,
}

impl From<&twinvault_schema::record::DefectCategoryRequirement> for CategoryRequirement {
    fn from(r: &twinvault_schema::record::DefectCategoryRequirement) -> Self {
        CategoryRequirement {
            category: r.category.clone(),
            from_condition_state: r.from_condition_state.min(4) as u8,
            response_days: r.response_days,
            rectification_days: r.rectification_days,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct DefaultConcession {
    pub requirements: Vec<CategoryRequirement>,
}

/// JTG/T H21-2011 tables.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct JtgTables {
    pub standard: String,
    /// Lowest total score Dr of classes 1 to 5.
    pub class_floors: Vec<f64>,
    /// Deductions per severity level, by the number of levels ("3", "4", "5").
    pub deductions: BTreeMap<String, Vec<f64>>,
    pub part_weights: BTreeMap<String, f64>,
}

/// The whole table.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct ProvisionTable {
    pub provisions: Vec<Provision>,
    pub default_concession: DefaultConcession,
    /// Per class, the action for CS1 to CS4.
    pub actions: BTreeMap<String, Vec<String>>,
    pub jtg_h21_2011: JtgTables,
}

/// The compiled-in table, parsed once.
pub fn table() -> &'static ProvisionTable {
    static T: OnceLock<ProvisionTable> = OnceLock::new();
    T.get_or_init(|| parse(TABLE).expect("diagnose/data/provisions.json is valid"))
}

impl ProvisionTable {
    /// The provision that grades a defect of `class` in `material` on `element`:
    /// the first applicable one with condition-state rules.
    pub fn defect_provision(
        &self,
        class: &str,
        material: &str,
        element: Option<u32>,
    ) -> Option<&Provision> {
        self.provisions
            .iter()
            .find(|p| !p.rules.is_empty() && p.applies(class, material, element))
    }
}

/// Parses a provision table (the compiled-in one, or a replacement).
pub fn parse(text: &str) -> Result<ProvisionTable> {
    serde_json::from_str(text)
        .map_err(|e| Error::invalid("provisions.json", "table", e.to_string()))
}

impl JtgTables {
    /// The technical-condition class (1 best … 5) of total score `dr` in [0, 100].
    pub fn class_of(&self, dr: f64) -> Option<u8> {
        if !(0.0..=100.0).contains(&dr) {
            return None;
        }
        let i = self.class_floors.iter().position(|&floor| dr >= floor)?;
        Some(i as u8 + 1)
    }

    /// The deduction of severity `level` (1 = none) of an indicator with `levels` levels.
    pub fn deduction(&self, levels: usize, level: usize) -> Option<f64> {
        let row = self.deductions.get(&levels.to_string())?;
        row.get(level.checked_sub(1)?).copied()
    }
}
