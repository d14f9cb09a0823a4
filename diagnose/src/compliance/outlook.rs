//! The handback outlook: the condition index projected from the last epoch of the
//! period to the concession's end and past it by the residual life required.
//!
//! Each defect open at that epoch keeps growing along its growth fit (never
//! below its last extent, never past its element's surface; the chosen curve
//! for as long as the defect was observed, then its linear rate), and its condition
//! state moves along its element's Markov chain, estimated from the tracks (no
//! repair); surface without defects stays CS1. A handback requirement is met
//! when the projected index at the end date reaches its `min_condition_index`;
//! its residual life is met when the index stays at or above the asset's floor
//! (or, without one, the same minimum) `residual_life_years` after the end.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use twinvault_schema::record::DefectTrack;

use super::condition::{ASSET_SCOPE, Elements, floor_of, one_hot};
use super::{ComplianceInput, ComplianceOptions};
use crate::Result;
use crate::analytics::condition_index::condition_index;
use crate::analytics::growth::{self, GrowthFit};
use crate::analytics::markov::{self, MarkovOptions, TransitionModel, histories_from_tracks};
use crate::analytics::{date_of, years};

/// The projected index at one date.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProjectedPoint {
    pub date: String,
    pub index: f64,
}

/// One handback requirement checked against the projection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandbackCheck {
    pub description: String,
    /// `index at handback` or `residual life N y`.
    pub test: String,
    pub date: String,
    pub threshold: f64,
    /// `None` when there is nothing to project from.
    pub projected_index: Option<f64>,
    pub met: Option<bool>,
}

/// The outlook as a whole.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandbackOutlook {
    pub handback_date: String,
    /// The epoch the projection starts from.
    pub basis_date: Option<String>,
    pub markov_period_years: f64,
    /// Each element's chain, estimated from the tracks up to the basis epoch.
    pub transitions: Vec<TransitionModel>,
    pub projection: Vec<ProjectedPoint>,
    pub checks: Vec<HandbackCheck>,
}

/// A defect open at the basis epoch.
struct OpenDefect {
    component: String,
    element_code: String,
    state: u32,
    extent: f64,
    fit: Option<GrowthFit>,
    /// How long the defect was observed, years: how far its chosen curve is trusted.
    observed_years: f64,
}

/// The fitted extent at `at`: the chosen curve for as long past the last
/// observation as the defect was observed, then its linear rate, so an
/// exponential fit of a few epochs is not carried over decades.
pub(super) fn projected_extent(fit: &GrowthFit, observed_years: f64, at: f64) -> f64 {
    let trusted_until = fit.last.0 + observed_years;
    if at <= trusted_until {
        return fit.value_at(at);
    }
    fit.value_at(trusted_until) + fit.linear.slope.max(0.0) * (at - trusted_until)
}

/// The median interval between successive epochs, years; one year below two.
fn median_interval(epoch_years: &[f64]) -> f64 {
    let mut gaps: Vec<f64> = epoch_years.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_by(f64::total_cmp);
    gaps.get(gaps.len() / 2)
        .copied()
        .filter(|g| *g > 0.0)
        .unwrap_or(1.0)
}

struct Projector<'a> {
    elements: &'a Elements,
    open: Vec<OpenDefect>,
    models: BTreeMap<String, TransitionModel>,
    basis: f64,
    period: f64,
    weights: crate::analytics::condition_index::HealthWeights,
}

impl Projector<'_> {
    fn index_at(&self, at: f64) -> Result<f64> {
        let periods = ((at - self.basis) / self.period)
            .round()
            .clamp(0.0, 100_000.0) as u32;
        let defects: Vec<_> = self
            .open
            .iter()
            .map(|d| {
                let grown = d
                    .fit
                    .as_ref()
                    .map_or(d.extent, |f| projected_extent(f, d.observed_years, at));
                let extent = if grown.is_finite() {
                    grown.max(d.extent)
                } else {
                    d.extent
                };
                let from = one_hot(d.state);
                let shares = self
                    .models
                    .get(&d.element_code)
                    .map_or(from, |m| m.predict(&from, periods));
                (d.component.as_str(), shares, extent)
            })
            .collect();
        Ok(condition_index(
            &self.elements.conditions(defects.into_iter()),
            &self.weights,
        )?
        .index)
    }
}

/// The outlook from the last epoch on or before `to_day`.
pub(super) fn project(
    input: &ComplianceInput<'_>,
    elements: &Elements,
    epochs: &[(i64, String)],
    to_day: i64,
    opts: &ComplianceOptions,
    notes: &mut Vec<String>,
) -> Result<HandbackOutlook> {
    let c = input.concession;
    let handback = years(&c.end_date)?;
    let past: Vec<&String> = epochs
        .iter()
        .filter(|(d, _)| *d <= to_day)
        .map(|(_, e)| e)
        .collect();
    let epoch_years = past.iter().map(|e| years(e)).collect::<Result<Vec<_>>>()?;
    let period = opts
        .markov_period_years
        .unwrap_or_else(|| median_interval(&epoch_years));
    let mut outlook = HandbackOutlook {
        handback_date: c.end_date.clone(),
        basis_date: past.last().map(|e| e.to_string()),
        markov_period_years: period,
        transitions: Vec::new(),
        projection: Vec::new(),
        checks: Vec::new(),
    };
    let mut targets = Vec::new();
    let asset_floor = floor_of(c, ASSET_SCOPE);
    for h in &c.handback {
        targets.push((
            h.description.clone(),
            "index at handback".to_string(),
            handback,
            h.min_condition_index,
        ));
        if h.residual_life_years > 0.0 {
            let test = format!("residual life {} y", h.residual_life_years);
            let threshold = asset_floor.unwrap_or(h.min_condition_index);
            targets.push((
                h.description.clone(),
                test,
                handback + h.residual_life_years,
                threshold,
            ));
        }
    }
    let projector = match (past.last(), elements.list.is_empty()) {
        (Some(basis), false) => Some(projector(input.tracks, elements, basis, period, opts)?),
        _ => {
            notes.push(
                "no epoch with element surfaces to project from: no handback projection".into(),
            );
            None
        }
    };
    if let Some(p) = &projector {
        outlook.transitions = p.models.values().cloned().collect();
        let horizon = targets.iter().map(|t| t.2).fold(handback, f64::max);
        let mut at: Vec<f64> = (0..)
            .map(|i| p.basis + i as f64)
            .take_while(|y| *y < horizon)
            .take(200)
            .chain(targets.iter().map(|t| t.2))
            .collect();
        at.sort_by(f64::total_cmp);
        at.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        for y in at {
            outlook.projection.push(ProjectedPoint {
                date: date_of(y),
                index: p.index_at(y)?,
            });
        }
    }
    for (description, test, at, threshold) in targets {
        let projected_index = projector.as_ref().map(|p| p.index_at(at)).transpose()?;
        outlook.checks.push(HandbackCheck {
            description,
            test,
            date: date_of(at),
            threshold,
            met: projected_index.map(|i| i >= threshold),
            projected_index,
        });
    }
    Ok(outlook)
}

/// Years from the first to the last of `points`.
fn span_of(points: &[(f64, f64)]) -> f64 {
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.0), hi.max(p.0))
        });
    (hi - lo).max(0.0)
}

fn projector<'a>(
    tracks: &'a [DefectTrack],
    elements: &'a Elements,
    basis: &str,
    period: f64,
    opts: &ComplianceOptions,
) -> Result<Projector<'a>> {
    let code_of: BTreeMap<&str, &str> = elements
        .list
        .iter()
        .map(|e| (e.component.as_str(), e.element_code.as_str()))
        .collect();
    let upto: Vec<DefectTrack> = tracks
        .iter()
        .map(|t| {
            let mut t = t.clone();
            t.measurements.retain(|m| m.epoch_date.as_str() <= basis);
            t
        })
        .collect();
    let histories = histories_from_tracks(&upto, |c| code_of.get(c).map(|s| s.to_string()))?;
    let markov_opts = MarkovOptions {
        period_years: period,
        ..MarkovOptions::default()
    };
    let models = markov::estimate(&histories, &markov_opts)?
        .into_iter()
        .map(|m| (m.element.clone(), m))
        .collect();
    let mut open = Vec::new();
    for t in &upto {
        let Some(last) = t.measurements.last().filter(|m| m.epoch_date == basis) else {
            continue;
        };
        if !t.closed_on.is_empty() && t.closed_on.as_str() <= basis {
            continue;
        }
        let Some(code) = code_of.get(t.component_id.as_str()) else {
            continue;
        };
        let extents = t
            .measurements
            .iter()
            .map(|m| Ok((years(&m.epoch_date)?, elements.extent(m))))
            .collect::<Result<Vec<_>>>()?;
        open.push(OpenDefect {
            component: t.component_id.clone(),
            element_code: code.to_string(),
            state: last.condition_state,
            extent: elements.extent(last),
            fit: growth::fit(&extents).ok(),
            observed_years: span_of(&extents),
        });
    }
    Ok(Projector {
        elements,
        open,
        models,
        basis: years(basis)?,
        period,
        weights: opts.weights,
    })
}
