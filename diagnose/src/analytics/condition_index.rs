//! A condition index per asset in the manner of the Bridge Health Index: each
//! element's condition-state distribution weighted by health weights per
//! state, averaged over elements by replacement cost, × 100.
//!
//! Source: Caltrans' Bridge Health Index (Shepard & Johnson, 2001), where an
//! element's current value is Σ (quantity in state i × weight i) × unit cost
//! and the index is the ratio of current to total value. The weights fall
//! linearly from 1 (best) to 0 (worst): for four states 1, ⅔, ⅓, 0 — our
//! assumption for MBEI's CS1–CS4; a concession can pass its own.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::markov::{Distribution, STATES, TransitionModel};
use crate::{Error, Result};

/// Health weight of each condition state, CS1 … CS4.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HealthWeights(pub [f64; STATES]);

impl Default for HealthWeights {
    /// Linear weights (n − i)/(n − 1), i = 1 … n: 1, 0.67, 0.33, 0.
    fn default() -> Self {
        let last = (STATES - 1) as f64;
        HealthWeights(std::array::from_fn(|i| (last - i as f64) / last))
    }
}

/// One element (component) of an asset at one inspection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ElementCondition {
    pub component: String,
    /// AASHTO element number, which picks the Markov model in projections.
    pub element_code: String,
    /// Replacement cost in the concession's currency.
    pub replacement_cost: f64,
    /// Quantity (area, length, each) in CS1 … CS4; only the shares matter.
    pub quantities: Distribution,
}

/// One element's share of the index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ElementScore {
    pub component: String,
    /// Σ share_i × weight_i, 0 … 1.
    pub health: f64,
    pub replacement_cost: f64,
}

/// The index of one asset at one time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConditionIndex {
    /// 0 (all worst) … 100 (all best).
    pub index: f64,
    pub total_cost: f64,
    pub elements: Vec<ElementScore>,
    /// Components with no inspected quantity, left out of the index.
    pub uninspected: Vec<String>,
}

/// The index of `elements` under `weights`. Elements without quantity are left
/// out; at least one element must carry a positive cost.
pub fn condition_index(
    elements: &[ElementCondition],
    weights: &HealthWeights,
) -> Result<ConditionIndex> {
    let (mut scores, mut uninspected) = (Vec::new(), Vec::new());
    for e in elements {
        let bad = |v: f64| !(v.is_finite() && v >= 0.0);
        if bad(e.replacement_cost) {
            return Err(Error::invalid(
                &e.component,
                "replacement_cost",
                "must be finite and ≥ 0",
            ));
        }
        if e.quantities.iter().any(|&q| bad(q)) {
            return Err(Error::invalid(
                &e.component,
                "quantities",
                "must be finite and ≥ 0",
            ));
        }
        let total: f64 = e.quantities.iter().sum();
        if total == 0.0 {
            uninspected.push(e.component.clone());
            continue;
        }
        let health = (0..STATES)
            .map(|i| e.quantities[i] / total * weights.0[i])
            .sum();
        scores.push(ElementScore {
            component: e.component.clone(),
            health,
            replacement_cost: e.replacement_cost,
        });
    }
    let total_cost: f64 = scores.iter().map(|s| s.replacement_cost).sum();
    if total_cost <= 0.0 {
        return Err(Error::invalid(
            "elements",
            "replacement_cost",
            "no inspected element has a positive replacement cost",
        ));
    }
    let value: f64 = scores.iter().map(|s| s.health * s.replacement_cost).sum();
    Ok(ConditionIndex {
        index: 100.0 * value / total_cost,
        total_cost,
        elements: scores,
        uninspected,
    })
}

/// An asset's elements at one epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochCondition {
    /// ISO date of the epoch.
    pub date: String,
    pub elements: Vec<ElementCondition>,
}

/// The index at one epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IndexPoint {
    pub date: String,
    pub index: f64,
}

/// One index per epoch, in the order given.
pub fn index_series(epochs: &[EpochCondition], weights: &HealthWeights) -> Result<Vec<IndexPoint>> {
    epochs
        .iter()
        .map(|e| {
            Ok(IndexPoint {
                date: e.date.clone(),
                index: condition_index(&e.elements, weights)?.index,
            })
        })
        .collect()
}

/// The index `periods` Markov periods after `elements`, each element's
/// distribution carried forward by its element code's model; an element with
/// no model stays as it is (the chain's default for rows without data).
pub fn projected_index(
    elements: &[ElementCondition],
    models: &[TransitionModel],
    periods: u32,
    weights: &HealthWeights,
) -> Result<ConditionIndex> {
    let by_code: BTreeMap<&str, &TransitionModel> =
        models.iter().map(|m| (m.element.as_str(), m)).collect();
    let later: Vec<ElementCondition> = elements
        .iter()
        .map(|e| {
            let mut e = e.clone();
            if let Some(m) = by_code.get(e.element_code.as_str()) {
                e.quantities = m.predict(&e.quantities, periods);
            }
            e
        })
        .collect();
    condition_index(&later, weights)
}
