//! Growth of one defect's measured quantity over time: a linear and an
//! exponential (log-linear) least-squares fit, the better chosen by AICc, and
//! the date the chosen curve crosses a threshold with a 95 % interval.
//!
//! Model choice compares likelihoods of the observed values themselves: the
//! linear fit assumes additive normal errors, the exponential one multiplicative
//! (log-normal) errors, whose likelihood on the original scale carries the
//! Jacobian term Σ ln y. Both have k = 3 parameters (intercept, rate, variance);
//! AICc needs n ≥ 5, plain AIC is used with 3–4 points, and 2 points take the line.
//!
//! The crossing interval varies the slope over its 95 % interval with the line
//! pivoted at the data's centroid (x̄, ȳ), where intercept and slope are
//! uncorrelated; intercept uncertainty is otherwise left out.

use serde::{Deserialize, Serialize};

pub use super::records::{Quantity, series};
use super::stats::{LineFit, ols};
use crate::{Error, Result};

/// Which curve a fit chose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Model {
    /// `y = a + b·t`; `b` in units per year.
    Linear,
    /// `y = exp(a + b·t)`; `b` is the continuous growth rate per year.
    Exponential,
}

impl Model {
    /// As tables and messages spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            Model::Linear => "linear",
            Model::Exponential => "exponential",
        }
    }
}

/// Both fits of one series and the choice between them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GrowthFit {
    pub linear: LineFit,
    /// The line of ln y over t; `None` when a value is ≤ 0 or only two points.
    pub exponential: Option<LineFit>,
    /// Information criteria (AICc with n ≥ 5, else AIC) of each model on y's scale.
    pub criterion_linear: Option<f64>,
    pub criterion_exponential: Option<f64>,
    pub chosen: Model,
    /// The last observation, `(t, y)`: predictions never fall before it.
    pub last: (f64, f64),
}

/// When a fitted curve reaches a threshold.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Crossing {
    /// An observation already reached it, first at `years`.
    Reached { years: f64 },
    /// Predicted at `years`; `earliest`/`latest` bound it at 95 % from the slope's
    /// interval. `latest` is `None` when that interval admits no growth, and
    /// both are `None` with two points (no interval exists).
    Predicted {
        years: f64,
        earliest: Option<f64>,
        latest: Option<f64>,
    },
    /// The chosen curve does not grow: it never gets there.
    Never,
}

/// Fits `points` `(years, value)`, in any order. Needs two distinct times and
/// finite values.
pub fn fit(points: &[(f64, f64)]) -> Result<GrowthFit> {
    if let Some(p) = points
        .iter()
        .find(|p| !(p.0.is_finite() && p.1.is_finite()))
    {
        return Err(Error::invalid(
            "points",
            "value",
            format!("not finite: {p:?}"),
        ));
    }
    let (t, y): (Vec<f64>, Vec<f64>) = points.iter().copied().unzip();
    let linear = ols(&t, &y).ok_or_else(|| {
        Error::invalid(
            "points",
            "years",
            format!(
                "a growth fit needs two distinct times, got {} points",
                points.len()
            ),
        )
    })?;
    let n = points.len();
    let exponential = if n >= 3 && y.iter().all(|&v| v > 0.0) {
        let ln: Vec<f64> = y.iter().map(|v| v.ln()).collect();
        ols(&t, &ln)
    } else {
        None
    };
    let criterion_linear = criterion(n, linear.residual_ss, 0.0);
    let log_sum: f64 = y.iter().filter(|&&v| v > 0.0).map(|v| v.ln()).sum();
    let criterion_exponential = exponential.and_then(|e| criterion(n, e.residual_ss, log_sum));
    let chosen = match (criterion_linear, criterion_exponential) {
        (Some(l), Some(e)) if e < l => Model::Exponential,
        _ => Model::Linear,
    };
    let last = points
        .iter()
        .copied()
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .expect("ols needs two points");
    Ok(GrowthFit {
        linear,
        exponential,
        criterion_linear,
        criterion_exponential,
        chosen,
        last,
    })
}

/// AICc (AIC below 5 points) of a normal model with `ssr` residuals on the fitted
/// scale; `log_jacobian` = Σ ln y moves a log-scale fit onto y's scale.
fn criterion(n: usize, ssr: f64, log_jacobian: f64) -> Option<f64> {
    const K: f64 = 3.0;
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    // An exact fit has no variance to take the log of: floor it, it wins anyway.
    let var = (ssr / nf).max(f64::MIN_POSITIVE);
    let minus_2ll = nf * ((2.0 * std::f64::consts::PI * var).ln() + 1.0) + 2.0 * log_jacobian;
    let aic = minus_2ll + 2.0 * K;
    Some(if nf - K - 1.0 > 0.0 {
        aic + 2.0 * K * (K + 1.0) / (nf - K - 1.0)
    } else {
        aic
    })
}

impl GrowthFit {
    /// The chosen line, in its fitted scale (ln y for the exponential).
    pub fn line(&self) -> &LineFit {
        match (self.chosen, &self.exponential) {
            (Model::Exponential, Some(e)) => e,
            _ => &self.linear,
        }
    }

    /// The growth rate of the chosen model: units a year, or per year (ln).
    pub fn rate(&self) -> f64 {
        self.line().slope
    }

    /// The chosen curve's value at `years`.
    pub fn value_at(&self, years: f64) -> f64 {
        let v = self.line().at(years);
        match self.chosen {
            Model::Linear => v,
            Model::Exponential => v.exp(),
        }
    }

    /// When the chosen curve reaches `threshold` (e.g. the next condition
    /// state's bound from the rating rules). Predictions before the last
    /// observation, which was still below, are moved up to it.
    pub fn crossing(&self, threshold: f64) -> Crossing {
        self.crossing_of(self.chosen, self.line(), threshold)
    }

    /// [`GrowthFit::crossing`] of `model` whether chosen or not; `None` when
    /// that model could not be fitted.
    pub fn crossing_with(&self, model: Model, threshold: f64) -> Option<Crossing> {
        let line = match model {
            Model::Linear => &self.linear,
            Model::Exponential => self.exponential.as_ref()?,
        };
        Some(self.crossing_of(model, line, threshold))
    }

    fn crossing_of(&self, model: Model, line: &LineFit, threshold: f64) -> Crossing {
        let (t_last, y_last) = self.last;
        if y_last >= threshold {
            return Crossing::Reached { years: t_last };
        }
        let target = match model {
            Model::Linear => threshold,
            Model::Exponential if threshold > 0.0 => threshold.ln(),
            // A positive curve is already above a non-positive threshold.
            Model::Exponential => return Crossing::Reached { years: t_last },
        };
        let at = |slope: f64| {
            (slope > 0.0).then(|| (line.x_mean + (target - line.y_mean) / slope).max(t_last))
        };
        let Some(years) = at(line.slope) else {
            return Crossing::Never;
        };
        let (earliest, latest) = match line.slope_interval {
            Some((lo, hi)) => (at(hi), at(lo)),
            None => (None, None),
        };
        Crossing::Predicted {
            years,
            earliest,
            latest,
        }
    }
}
