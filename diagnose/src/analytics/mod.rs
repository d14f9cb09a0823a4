//! Lifecycle analytics: condition-state deterioration as a Markov chain per
//! element, growth fits of measured defects with the date each reaches its next
//! condition state, and a cost-weighted condition index per asset.
//!
//! Everything here is a pure function over plain, serde-serialisable values;
//! the record adapters ([`markov::histories_from_tracks`], [`growth::series`])
//! turn stored `DefectTrack`s into those values. Time is in decimal years since
//! the Unix epoch ([`years`], [`date_of`]), so fits and predictions share one axis.
//!
//! ```
//! use twinvault_diagnose::analytics::{condition_index, growth, markov};
//!
//! // Deterioration: every element inspected yearly, half of CS1 drops to CS2.
//! let pairs = [(1, 1, 1), (1, 2, 1), (2, 2, 1)];
//! let fit = markov::estimate_pairs(&pairs, &markov::MarkovOptions::default()).unwrap();
//! assert!((fit.matrix[0][1] - 0.5).abs() < 1e-6);
//! let later = markov::predict(&fit.matrix, &[1.0, 0.0, 0.0, 0.0], 2);
//! assert!((later[0] - 0.25).abs() < 1e-6);
//!
//! // Growth: a crack widening 0.1 mm a year reaches the 1.27 mm CS3 bound.
//! let pts = [(0.0, 0.5), (1.0, 0.6), (2.0, 0.7), (3.0, 0.8)];
//! let g = growth::fit(&pts).unwrap();
//! let growth::Crossing::Predicted { years, .. } = g.crossing(1.27) else { panic!() };
//! assert!((years - 7.7).abs() < 1e-6);
//!
//! // Condition index: one element all CS1, one of twice the cost all CS4.
//! let el = |code: &str, cost: f64, q: [f64; 4]| condition_index::ElementCondition {
//!     component: code.into(), element_code: code.into(), replacement_cost: cost, quantities: q,
//! };
//! let els = [el("12", 1.0, [1.0, 0.0, 0.0, 0.0]), el("107", 2.0, [0.0, 0.0, 0.0, 1.0])];
//! let ci = condition_index::condition_index(&els, &condition_index::HealthWeights::default()).unwrap();
//! assert!((ci.index - 100.0 / 3.0).abs() < 1e-9);
//! ```

pub mod condition_index;
pub mod growth;
pub mod markov;
pub mod next_state;
pub mod records;
mod stats;

#[cfg(test)]
mod condition_index_tests;
#[cfg(test)]
mod growth_tests;
#[cfg(test)]
mod next_state_tests;

pub use stats::{LineFit, t_quantile_975};

use crate::{Error, Result};

/// Seconds in a mean Gregorian year: the time axis's unit.
const SECONDS_PER_YEAR: f64 = 365.2425 * 86_400.0;

/// Decimal years since 1970-01-01 of the ISO date `date` (`2027-04-01`).
pub fn years(date: &str) -> Result<f64> {
    let d = twinvault_schema::time::parse_date(date)
        .map_err(|e| Error::invalid("date", date, e.to_string()))?;
    Ok(twinvault_schema::time::date_to_unix(d) as f64 / SECONDS_PER_YEAR)
}

/// The ISO date (UTC) of `years` since 1970-01-01, rounded to the nearest day.
pub fn date_of(years: f64) -> String {
    let secs = (years * SECONDS_PER_YEAR / 86_400.0).round() as i64 * 86_400;
    let t = twinvault_schema::time::format_unix(secs);
    t.get(..10).unwrap_or(&t).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_round_trip_through_years() {
        for d in ["1970-01-01", "2024-02-29", "2031-12-31"] {
            assert_eq!(date_of(years(d).unwrap()), d);
        }
        let span = years("2025-01-01").unwrap() - years("2024-01-01").unwrap();
        assert!((span - 366.0 / 365.2425).abs() < 1e-12);
        assert!(years("01/04/2027").is_err());
    }
}
