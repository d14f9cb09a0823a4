//! Per defect: which requirement applies, its deadline, whether and when a later
//! epoch shows it rectified, the days overdue inside the period and the deduction.

use serde::{Deserialize, Serialize};
use twinvault_schema::labels::defect_class;
use twinvault_schema::record::{DefectCategoryRequirement, DefectTrack};

use super::{ComplianceInput, date_of_day, day, round_cents};
use crate::Result;

/// Where a defect stands at the period's end.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    RectifiedInTime,
    RectifiedLate,
    /// Unrectified past its deadline.
    Overdue,
    /// Unrectified, deadline not yet reached.
    Open,
    /// No requirement of its category applies at its condition states.
    NotContractual,
}

impl Status {
    /// As report.json, the Parquet tables and the API spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::RectifiedInTime => "rectified_in_time",
            Status::RectifiedLate => "rectified_late",
            Status::Overdue => "overdue",
            Status::Open => "open",
            Status::NotContractual => "not_contractual",
        }
    }

    /// As a person reads it.
    pub fn label(self) -> String {
        self.as_str().replace('_', " ")
    }
}

/// One defect's compliance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DefectCompliance {
    pub track_id: u64,
    /// The defect class: the requirement category it falls under.
    pub category: String,
    pub component: String,
    pub detected: String,
    pub worst_condition_state: u32,
    /// The governing requirement's threshold state and the date it was reached.
    pub from_condition_state: Option<u32>,
    pub triggered_on: Option<String>,
    pub response_due: Option<String>,
    pub deadline: Option<String>,
    pub rectified_on: Option<String>,
    pub status: Status,
    /// Days inside the period past the deadline while unrectified.
    pub days_overdue: i64,
    pub deduction_factor: f64,
    pub deduction: f64,
}

/// The governing requirement: the earliest rectification deadline among those
/// whose threshold state the defect reached. Returns it with its trigger day.
fn governing<'r>(
    track: &DefectTrack,
    requirements: &'r [DefectCategoryRequirement],
) -> Result<Option<(&'r DefectCategoryRequirement, i64)>> {
    let category = defect_class(track.class);
    let mut best: Option<(&DefectCategoryRequirement, i64)> = None;
    for r in requirements.iter().filter(|r| r.category == category) {
        let Some(m) = track
            .measurements
            .iter()
            .find(|m| m.condition_state >= r.from_condition_state.max(1))
        else {
            continue;
        };
        let trigger = day(&m.epoch_date)?;
        let due = trigger + i64::from(r.rectification_days);
        let better = best.is_none_or(|(b, t)| {
            let best_due = t + i64::from(b.rectification_days);
            due < best_due || (due == best_due && r.deduction_factor > b.deduction_factor)
        });
        if better {
            best = Some((r, trigger));
        }
    }
    Ok(best)
}

/// The day evidence shows `track` rectified: `closed_on`, else the first epoch
/// after its last sighting; `None` when that lies after `to` or never came.
fn rectified_day(track: &DefectTrack, epochs: &[(i64, String)], to: i64) -> Result<Option<i64>> {
    let found = if track.closed_on.is_empty() {
        let last = day(&track.last_seen)?;
        epochs.iter().map(|(d, _)| *d).find(|d| *d > last)
    } else {
        Some(day(&track.closed_on)?)
    };
    Ok(found.filter(|d| *d <= to))
}

/// Every track alive during `from ..= to` (detected by `to`, not rectified before
/// `from`), by track id.
pub(super) fn assess(
    input: &ComplianceInput<'_>,
    epochs: &[(i64, String)],
    from: i64,
    to: i64,
) -> Result<Vec<DefectCompliance>> {
    let c = input.concession;
    let mut out = Vec::new();
    for t in input.tracks {
        let first = t
            .measurements
            .first()
            .map_or(t.first_seen.as_str(), |m| &m.epoch_date);
        if first.is_empty() || day(first)? > to {
            continue;
        }
        let rectified = rectified_day(t, epochs, to)?;
        if rectified.is_some_and(|r| r < from) {
            continue;
        }
        let worst = t
            .measurements
            .iter()
            .map(|m| m.condition_state)
            .max()
            .unwrap_or(0);
        let mut row = DefectCompliance {
            track_id: t.id,
            category: defect_class(t.class),
            component: t.component_id.clone(),
            detected: first.to_string(),
            worst_condition_state: worst,
            from_condition_state: None,
            triggered_on: None,
            response_due: None,
            deadline: None,
            rectified_on: rectified.map(date_of_day),
            status: Status::NotContractual,
            days_overdue: 0,
            deduction_factor: 0.0,
            deduction: 0.0,
        };
        if let Some((r, trigger)) = governing(t, &c.defect_requirements)? {
            let deadline = trigger + i64::from(r.rectification_days);
            let end = rectified.unwrap_or(to).min(to);
            let days_overdue = (end - deadline.max(from)).max(0);
            row.status = match rectified {
                Some(d) if d <= deadline => Status::RectifiedInTime,
                Some(_) => Status::RectifiedLate,
                None if deadline < to => Status::Overdue,
                None => Status::Open,
            };
            row.from_condition_state = Some(r.from_condition_state);
            row.triggered_on = Some(date_of_day(trigger));
            row.response_due = Some(date_of_day(trigger + i64::from(r.response_days)));
            row.deadline = Some(date_of_day(deadline));
            row.days_overdue = days_overdue;
            row.deduction_factor = r.deduction_factor;
            row.deduction =
                round_cents(days_overdue as f64 * r.deduction_factor * c.daily_availability_charge);
        }
        out.push(row);
    }
    out.sort_by_key(|d| d.track_id);
    Ok(out)
}
