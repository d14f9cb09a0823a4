//! When each defect reaches its next condition state: the growth fit of every
//! measure that grades it (the provision table's bands) run to the bound of the
//! next state, the earliest crossing governing.
//!
//! The current state is the table's grade of the last measured values, so the
//! bound and the state come from the same thresholds. Measures whose state falls
//! as the value grows (crack spacing) and yes/no observations (section loss) are
//! not forecast: growth in one measured quantity cannot move them.

use serde::{Deserialize, Serialize};
use twinvault_schema::labels::defect_class;
use twinvault_schema::record::{DefectClass, DefectTrack};

use super::date_of;
use super::growth::{self, Crossing, GrowthFit, Model, Quantity};
use crate::Result;
use crate::rate::provisions::{Band, ProvisionTable, Rule};

/// What the forecast of one defect found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outlook {
    /// A growth fit crosses the next state's bound at `date`.
    Predicted,
    /// The last observation is already at the bound (it sits on the boundary).
    Reached,
    /// Every fitted measure shrinks or holds: the defect never gets there.
    NotGrowing,
    /// No measured quantity grades a state above the current one.
    NoThreshold,
    /// One epoch only: nothing to fit.
    OneEpoch,
}

impl Outlook {
    pub fn as_str(self) -> &'static str {
        match self {
            Outlook::Predicted => "predicted",
            Outlook::Reached => "reached",
            Outlook::NotGrowing => "not_growing",
            Outlook::NoThreshold => "no_threshold",
            Outlook::OneEpoch => "one_epoch",
        }
    }
}

/// One defect's forecast.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NextStateForecast {
    pub track_id: u64,
    pub class: String,
    pub component: String,
    /// The table's grade of the last measured values, 1–4.
    pub current_state: u8,
    pub next_state: u8,
    pub outlook: Outlook,
    /// The measure whose crossing governs (`width_mm`, `depth_mm`, …), its bound
    /// and last value; `None` without a threshold.
    pub measure: Option<String>,
    pub threshold: Option<f64>,
    pub last_value: Option<f64>,
    pub model: Option<Model>,
    /// Of the chosen model: units a year, or per year for the exponential.
    pub rate_per_year: Option<f64>,
    /// ISO dates: the predicted crossing and its 95 % bounds (when they exist).
    pub date: Option<String>,
    pub earliest: Option<String>,
    pub latest: Option<String>,
}

/// The track's series of the quantity stored for `measure`, if any.
fn quantity_of(class: DefectClass, measure: &str) -> Option<Quantity> {
    match measure {
        "width_mm" => Some(Quantity::MaxWidthMm),
        "length_mm" => Some(Quantity::LengthMm),
        "depth_mm" => Some(Quantity::DepthMm),
        // A spall's extent is stored as its length across (see the diagnose job).
        "extent_mm" if class == DefectClass::Spalling => Some(Quantity::LengthMm),
        _ => None,
    }
}

/// The band `v` falls in.
fn band_of(bands: &[Band], v: f64) -> Option<&Band> {
    bands.iter().find(|b| match b.max {
        None => true,
        Some(m) if b.inclusive => v <= m,
        Some(m) => v < m,
    })
}

/// The value past which `bands` gives a state of at least `target`, when the
/// state rises with the value.
fn bound_for(bands: &[Band], target: u8) -> Option<f64> {
    let rising = bands.windows(2).all(|w| w[0].cs <= w[1].cs);
    let first = bands.iter().position(|b| b.cs >= target)?;
    if !rising || first == 0 {
        return None;
    }
    bands[first - 1].max
}

/// One grading measure of the track: its bands and fitted series.
struct Graded<'a> {
    measure: &'a str,
    bands: &'a [Band],
    last: f64,
    fit: Option<GrowthFit>,
}

/// The forecast of `track` (its measurements as far as they count: the caller
/// trims them to the report's date) on an element of `material` and `element`
/// number; `None` when the table rates no such defect or it holds no measure.
pub fn forecast(
    table: &ProvisionTable,
    track: &DefectTrack,
    material: &str,
    element: Option<u32>,
) -> Result<Option<NextStateForecast>> {
    let class = DefectClass::try_from(track.class).unwrap_or(DefectClass::Unspecified);
    let name = defect_class(track.class);
    let Some(provision) = table.defect_provision(&name, material, element) else {
        return Ok(None);
    };
    let mut graded = Vec::new();
    for rule in &provision.rules {
        let Rule::Bands { measure, bands } = rule else {
            continue;
        };
        let Some(q) = quantity_of(class, measure) else {
            continue;
        };
        let series = growth::series(track, q)?;
        let Some(&(_, last)) = series.last() else {
            continue;
        };
        let fit = (series.len() >= 2)
            .then(|| growth::fit(&series).ok())
            .flatten();
        graded.push(Graded {
            measure,
            bands,
            last,
            fit,
        });
    }
    let Some(current) = graded
        .iter()
        .filter_map(|g| band_of(g.bands, g.last).map(|b| b.cs))
        .max()
    else {
        return Ok(None);
    };
    let next = current + 1;
    let mut out = NextStateForecast {
        track_id: track.id,
        class: name,
        component: track.component_id.clone(),
        current_state: current,
        next_state: next,
        outlook: Outlook::NoThreshold,
        measure: None,
        threshold: None,
        last_value: None,
        model: None,
        rate_per_year: None,
        date: None,
        earliest: None,
        latest: None,
    };
    // Each measure with a bound for the next state, and the earliest crossing.
    let bounded: Vec<(&Graded<'_>, f64)> = graded
        .iter()
        .filter_map(|g| Some((g, bound_for(g.bands, next)?)))
        .collect();
    let mut best: Option<(f64, &Graded<'_>, f64, Crossing)> = None;
    for &(g, bound) in &bounded {
        let Some(fit) = &g.fit else { continue };
        let crossing = fit.crossing(bound);
        let at = match crossing {
            Crossing::Reached { years } | Crossing::Predicted { years, .. } => years,
            Crossing::Never => continue,
        };
        if best.as_ref().is_none_or(|b| at < b.0) {
            best = Some((at, g, bound, crossing));
        }
    }
    let Some(&(first, first_bound)) = bounded.first() else {
        return Ok(Some(out));
    };
    let Some((at, g, bound, crossing)) = best else {
        out.outlook = if bounded.iter().any(|(g, _)| g.fit.is_some()) {
            Outlook::NotGrowing
        } else {
            Outlook::OneEpoch
        };
        out.measure = Some(first.measure.to_string());
        out.threshold = Some(first_bound);
        out.last_value = Some(first.last);
        return Ok(Some(out));
    };
    let fit = g.fit.as_ref().expect("a crossing comes from a fit");
    out.measure = Some(g.measure.to_string());
    out.threshold = Some(bound);
    out.last_value = Some(g.last);
    out.model = Some(fit.chosen);
    out.rate_per_year = Some(fit.rate());
    out.date = Some(date_of(at));
    match crossing {
        Crossing::Reached { .. } => out.outlook = Outlook::Reached,
        Crossing::Predicted {
            earliest, latest, ..
        } => {
            out.outlook = Outlook::Predicted;
            out.earliest = earliest.map(date_of);
            out.latest = latest.map(date_of);
        }
        Crossing::Never => unreachable!("never-crossings are skipped above"),
    }
    Ok(Some(out))
}
