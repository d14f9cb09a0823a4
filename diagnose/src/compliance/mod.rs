//! Contract compliance of one asset over a period, as a pure function of the
//! concession's requirements, the asset's elements and its defect tracks.
//!
//! The rules (all data of the `Concession` record):
//!
//! * **Deadline.** A requirement (category, from condition state) applies from the
//!   first epoch at which the defect was at or above that state; its deadline is
//!   that date + `rectification_days` (`response_days` gives the make-safe date,
//!   reported but not assessed: epochs cannot show a make-safe). When several
//!   apply, the earliest deadline governs, with its requirement's factor.
//! * **Rectified.** A track's `closed_on`, else the first later epoch of the asset
//!   that no longer observes it — the date evidence shows the repair. Evidence
//!   after the period's end does not count: the report is as of `to`.
//! * **Deduction.** Each day inside the period that a defect stays unrectified
//!   past its deadline costs `deduction_factor × daily_availability_charge`
//!   (contracts count the asset unavailable at typically 1–2× the charge),
//!   rounded to cents.
//! * **Condition index.** Per epoch, each element's surface (`quantity_m2`) is
//!   split into condition states: a defect covers its area, or for a crack its
//!   length × `crack_band_m`; the rest counts as CS1. The index and element
//!   scores are [`condition_index`](crate::analytics::condition_index); floors
//!   with an empty element code bound the whole asset's index.
//! * **Handback outlook.** See [`outlook`].

mod condition;
mod deadlines;
pub mod outlook;
pub mod spec;
mod trends;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_outlook;
#[cfg(test)]
mod tests_spec;

use serde::{Deserialize, Serialize};
use twinvault_schema::record::{Component, Concession, DefectTrack};

use crate::analytics::condition_index::HealthWeights;
use crate::analytics::next_state::NextStateForecast;
use crate::{Error, Result};

pub use condition::ConditionPoint;
pub use deadlines::{DefectCompliance, Status};
pub use outlook::{HandbackCheck, HandbackOutlook, ProjectedPoint};
pub use trends::{GrowthCurve, TrendPoint};

/// Everything the evaluation reads; nothing else.
#[derive(Debug, Clone, Copy)]
pub struct ComplianceInput<'a> {
    pub asset: &'a str,
    pub concession: &'a Concession,
    /// The asset's elements, with replacement cost and surface.
    pub components: &'a [Component],
    /// The asset's defect tracks with their measurements.
    pub tracks: &'a [DefectTrack],
    /// Every inspection epoch date of the asset (any order).
    pub epochs: &'a [String],
    /// The period, ISO dates, both inclusive.
    pub from: &'a str,
    pub to: &'a str,
}

/// Assumptions of the evaluation that are not the contract's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ComplianceOptions {
    /// Width of deck surface a crack is taken to affect, metres.
    pub crack_band_m: f64,
    pub weights: HealthWeights,
    /// Step of the Markov chain; `None`: the median interval between epochs.
    pub markov_period_years: Option<f64>,
}

impl Default for ComplianceOptions {
    fn default() -> Self {
        ComplianceOptions {
            crack_band_m: 0.3,
            weights: HealthWeights::default(),
            markov_period_years: None,
        }
    }
}

/// The report: every number the HTML, JSON and Parquet outputs show.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComplianceReport {
    pub asset: String,
    pub concession: String,
    pub from: String,
    pub to: String,
    pub currency: String,
    pub daily_availability_charge: f64,
    /// Epochs inside the period, in date order.
    pub epochs: Vec<String>,
    pub defects: Vec<DefectCompliance>,
    pub total_deduction: f64,
    pub trends: Vec<TrendPoint>,
    pub growth: Vec<GrowthCurve>,
    /// When each defect still open at `to` reaches its next condition state.
    pub forecasts: Vec<NextStateForecast>,
    pub condition: Vec<ConditionPoint>,
    /// Condition points below their floor.
    pub floor_breaches: usize,
    pub handback: HandbackOutlook,
    pub options: ComplianceOptions,
    /// What the evaluation left out, and why.
    pub notes: Vec<String>,
}

/// Days since 1970-01-01 of the ISO date `date`.
pub(crate) fn day(date: &str) -> Result<i64> {
    let d = twinvault_schema::time::parse_date(date)
        .map_err(|e| Error::invalid("date", date, e.to_string()))?;
    Ok(twinvault_schema::time::date_to_unix(d).div_euclid(86_400))
}

/// The ISO date `days` after 1970-01-01.
pub(crate) fn date_of_day(days: i64) -> String {
    let t = twinvault_schema::time::format_unix(days * 86_400);
    t.get(..10).unwrap_or(&t).to_string()
}

/// Evaluates the concession's requirements over `input.from ..= input.to`.
pub fn evaluate(input: &ComplianceInput<'_>, opts: &ComplianceOptions) -> Result<ComplianceReport> {
    let c = input.concession;
    spec::validate(c, &format!("concession {}", c.id))?;
    let (from, to) = (
        day(input.from).map_err(|_| {
            Error::invalid(
                "period",
                "from",
                format!("{:?} is not YYYY-MM-DD", input.from),
            )
        })?,
        day(input.to).map_err(|_| {
            Error::invalid("period", "to", format!("{:?} is not YYYY-MM-DD", input.to))
        })?,
    );
    if to < from {
        return Err(Error::invalid("period", "to", "lies before from"));
    }
    if !(opts.crack_band_m.is_finite() && opts.crack_band_m > 0.0) {
        return Err(Error::invalid("options", "crack_band_m", "must be > 0"));
    }
    let mut all_epochs = input
        .epochs
        .iter()
        .map(|e| Ok((day(e)?, e.clone())))
        .collect::<Result<Vec<_>>>()?;
    all_epochs.sort();
    all_epochs.dedup();
    let epochs: Vec<String> = all_epochs
        .iter()
        .filter(|(d, _)| (from..=to).contains(d))
        .map(|(_, e)| e.clone())
        .collect();
    let mut notes = Vec::new();
    let defects = deadlines::assess(input, &all_epochs, from, to)?;
    let total_deduction = round_cents(defects.iter().map(|d| d.deduction).sum());
    let elements = condition::Elements::new(input.components, opts.crack_band_m, &mut notes)?;
    let condition = elements.series(c, input.tracks, &epochs, &opts.weights, &mut notes)?;
    let handback = outlook::project(input, &elements, &all_epochs, to, opts, &mut notes)?;
    Ok(ComplianceReport {
        asset: input.asset.to_string(),
        concession: c.id.clone(),
        from: input.from.to_string(),
        to: input.to.to_string(),
        currency: c.currency.clone(),
        daily_availability_charge: c.daily_availability_charge,
        trends: trends::component_trends(input.tracks, &epochs),
        growth: trends::growth_curves(input.tracks, &epochs),
        forecasts: trends::forecasts(input, &defects)?,
        floor_breaches: condition.iter().filter(|p| p.breached).count(),
        epochs,
        defects,
        total_deduction,
        condition,
        handback,
        options: *opts,
        notes,
    })
}

pub(crate) fn round_cents(v: f64) -> f64 {
    // `+ 0.0` turns the −0.0 of an empty sum into 0.
    (v * 100.0).round() / 100.0 + 0.0
}
