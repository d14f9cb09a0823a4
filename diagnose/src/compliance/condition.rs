//! The asset's elements as condition-state quantities at an epoch, and the
//! condition index of the asset and of each element code over the epochs,
//! each against its floor.

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};
use twinvault_schema::record::{Component, Concession, DefectTrack, Measurement};

use crate::analytics::condition_index::{ElementCondition, HealthWeights, condition_index};
use crate::analytics::markov::STATES;
use crate::{Error, Result};

/// The scope name of the whole asset's index.
pub const ASSET_SCOPE: &str = "asset";

/// The index of one scope (the asset, or an element code) at one epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConditionPoint {
    pub date: String,
    /// `asset`, or an element code.
    pub scope: String,
    pub index: f64,
    pub floor: Option<f64>,
    pub breached: bool,
}

#[derive(Clone, Debug)]
pub(super) struct Element {
    pub component: String,
    pub element_code: String,
    pub cost: f64,
    pub quantity_m2: f64,
}

/// The elements that carry a surface, and how a defect covers it.
#[derive(Clone, Debug)]
pub(super) struct Elements {
    pub list: Vec<Element>,
    crack_band_m: f64,
}

impl Elements {
    pub fn new(
        components: &[Component],
        crack_band_m: f64,
        notes: &mut Vec<String>,
    ) -> Result<Self> {
        let mut list = Vec::new();
        for c in components {
            let cost: f64 = c.replacement_cost.trim().parse().map_err(|_| {
                Error::invalid(
                    format!("component {}", c.id),
                    "replacement_cost",
                    format!("{:?} is not a decimal number", c.replacement_cost),
                )
            })?;
            if !(c.quantity_m2.is_finite() && c.quantity_m2 > 0.0) {
                notes.push(format!(
                    "component {} has no surface (quantity_m2): left out of the condition index",
                    c.id
                ));
                continue;
            }
            list.push(Element {
                component: c.id.clone(),
                element_code: c.element_code.clone(),
                cost,
                quantity_m2: c.quantity_m2,
            });
        }
        Ok(Elements { list, crack_band_m })
    }

    /// The surface a measured defect covers, m².
    pub fn extent(&self, m: &Measurement) -> f64 {
        if m.area_m2 > 0.0 {
            m.area_m2
        } else {
            m.length_mm / 1000.0 * self.crack_band_m
        }
    }

    /// Each element's quantities from the defects `(component, shares of CS1–CS4,
    /// surface)` on it; uncovered surface is CS1, and defects covering more than
    /// the element are scaled down to it.
    pub fn conditions<'a>(
        &self,
        defects: impl Iterator<Item = (&'a str, [f64; STATES], f64)> + Clone,
    ) -> Vec<ElementCondition> {
        self.list
            .iter()
            .map(|e| {
                let mut q = [0.0; STATES];
                for (_, shares, extent) in defects.clone().filter(|d| d.0 == e.component) {
                    for (qi, s) in q.iter_mut().zip(shares) {
                        *qi += s * extent;
                    }
                }
                let covered: f64 = q.iter().sum();
                if covered > e.quantity_m2 {
                    q.iter_mut().for_each(|v| *v *= e.quantity_m2 / covered);
                }
                q[0] += (e.quantity_m2 - covered).max(0.0);
                ElementCondition {
                    component: e.component.clone(),
                    element_code: e.element_code.clone(),
                    replacement_cost: e.cost,
                    quantities: q,
                }
            })
            .collect()
    }

    /// The elements as the epoch `date` observed them.
    pub fn at_epoch(&self, tracks: &[DefectTrack], date: &str) -> Vec<ElementCondition> {
        let seen = tracks.iter().filter_map(|t| {
            let m = t.measurements.iter().find(|m| m.epoch_date == date)?;
            Some((
                t.component_id.as_str(),
                one_hot(m.condition_state),
                self.extent(m),
            ))
        });
        let seen: Vec<_> = seen.collect();
        self.conditions(seen.into_iter())
    }

    /// The index of the asset and of each element code at every epoch.
    pub fn series(
        &self,
        concession: &Concession,
        tracks: &[DefectTrack],
        epochs: &[String],
        weights: &HealthWeights,
        notes: &mut Vec<String>,
    ) -> Result<Vec<ConditionPoint>> {
        if self.list.is_empty() {
            notes.push("no element has a surface: no condition index".into());
            return Ok(Vec::new());
        }
        let codes: BTreeSet<&str> = self.list.iter().map(|e| e.element_code.as_str()).collect();
        let mut out = Vec::new();
        for date in epochs {
            let all = self.at_epoch(tracks, date);
            let mut scopes = vec![(ASSET_SCOPE.to_string(), all.clone())];
            for code in &codes {
                let of_code = all
                    .iter()
                    .filter(|e| e.element_code == *code)
                    .cloned()
                    .collect();
                scopes.push((code.to_string(), of_code));
            }
            for (scope, elements) in scopes {
                let index = condition_index(&elements, weights)?.index;
                let floor = floor_of(concession, &scope);
                out.push(ConditionPoint {
                    date: date.clone(),
                    breached: floor.is_some_and(|f| index < f),
                    scope,
                    index,
                    floor,
                });
            }
        }
        Ok(out)
    }
}

/// The highest floor the concession sets on `scope` (`asset`: floors without an element code).
pub(super) fn floor_of(c: &Concession, scope: &str) -> Option<f64> {
    let code = if scope == ASSET_SCOPE { "" } else { scope };
    c.condition_floors
        .iter()
        .filter(|f| f.element_code == code)
        .map(|f| f.min_condition_index)
        .reduce(f64::max)
}

/// All of a defect in its condition state; unrated (0) counts as CS1.
pub(super) fn one_hot(state: u32) -> [f64; STATES] {
    let mut d = [0.0; STATES];
    d[(state.clamp(1, STATES as u32) - 1) as usize] = 1.0;
    d
}
