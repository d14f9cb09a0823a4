//! What the report's trend and growth charts draw: per component and epoch the
//! defect count, crack length, area and worst state; per defect its measured
//! extent with the growth fit through it.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use twinvault_schema::labels::defect_class;
use twinvault_schema::record::{DefectClass, DefectTrack};

use super::{ComplianceInput, DefectCompliance};
use crate::Result;
use crate::analytics::date_of;
use crate::analytics::growth::{self, Model, Quantity};
use crate::analytics::next_state::{self, NextStateForecast};
use crate::rate::{material_and_element, table};

/// One component at one epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrendPoint {
    pub component: String,
    pub date: String,
    pub count: u32,
    pub crack_length_mm: f64,
    pub area_m2: f64,
    pub worst_condition_state: u32,
}

/// One defect's extent over the period and the growth fit through it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GrowthCurve {
    pub track_id: u64,
    pub class: String,
    pub component: String,
    /// `length_mm` for cracks, else `area_m2`.
    pub quantity: String,
    pub points: Vec<(String, f64)>,
    /// The chosen model and its rate (units, or ln units, a year); `None` below two epochs.
    pub model: Option<Model>,
    pub rate_per_year: Option<f64>,
    /// The fitted curve sampled between the first and last observation.
    pub fitted: Vec<(String, f64)>,
}

/// Per component and epoch of `epochs`, sorted by component then date.
pub(super) fn component_trends(tracks: &[DefectTrack], epochs: &[String]) -> Vec<TrendPoint> {
    let mut by: BTreeMap<(String, String), TrendPoint> = BTreeMap::new();
    for t in tracks {
        for m in t
            .measurements
            .iter()
            .filter(|m| epochs.contains(&m.epoch_date))
        {
            let p = by
                .entry((t.component_id.clone(), m.epoch_date.clone()))
                .or_insert_with(|| TrendPoint {
                    component: t.component_id.clone(),
                    date: m.epoch_date.clone(),
                    count: 0,
                    crack_length_mm: 0.0,
                    area_m2: 0.0,
                    worst_condition_state: 0,
                });
            p.count += 1;
            if t.class == DefectClass::Crack as i32 {
                p.crack_length_mm += m.length_mm;
            }
            p.area_m2 += m.area_m2;
            p.worst_condition_state = p.worst_condition_state.max(m.condition_state);
        }
    }
    by.into_values().collect()
}

/// Samples drawn along each fitted curve.
const CURVE_SAMPLES: usize = 12;

/// Every track observed in `epochs`, with its measurements up to the last of them.
pub(super) fn growth_curves(tracks: &[DefectTrack], epochs: &[String]) -> Vec<GrowthCurve> {
    let Some(last) = epochs.last() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for t in tracks {
        if !t
            .measurements
            .iter()
            .any(|m| epochs.contains(&m.epoch_date))
        {
            continue;
        }
        let crack = t.class == DefectClass::Crack as i32;
        let quantity = if crack {
            Quantity::LengthMm
        } else {
            Quantity::AreaM2
        };
        let mut upto = t.clone();
        upto.measurements.retain(|m| m.epoch_date <= *last);
        let Ok(series) = growth::series(&upto, quantity) else {
            continue;
        };
        let fit = growth::fit(&series).ok();
        let fitted = match &fit {
            Some(f) => {
                let (t0, t1) = series
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
                (0..CURVE_SAMPLES)
                    .map(|i| {
                        let y = t0 + (t1 - t0) * i as f64 / (CURVE_SAMPLES - 1) as f64;
                        (date_of(y), f.value_at(y))
                    })
                    .collect()
            }
            None => Vec::new(),
        };
        out.push(GrowthCurve {
            track_id: t.id,
            class: defect_class(t.class),
            component: t.component_id.clone(),
            quantity: if crack { "length_mm" } else { "area_m2" }.into(),
            points: upto
                .measurements
                .iter()
                .zip(&series)
                .map(|(m, p)| (m.epoch_date.clone(), p.1))
                .collect(),
            model: fit.as_ref().map(|f| f.chosen),
            rate_per_year: fit.as_ref().map(|f| f.rate()),
            fitted,
        });
    }
    out
}

/// The next-state forecast of every defect of `defects` still open at the
/// period's end, from its measurements up to then, in track order.
pub(super) fn forecasts(
    input: &ComplianceInput<'_>,
    defects: &[DefectCompliance],
) -> Result<Vec<NextStateForecast>> {
    let mut out = Vec::new();
    for d in defects.iter().filter(|d| d.rectified_on.is_none()) {
        let Some(track) = input.tracks.iter().find(|t| t.id == d.track_id) else {
            continue;
        };
        let mut upto = track.clone();
        upto.measurements
            .retain(|m| m.epoch_date.as_str() <= input.to);
        let (material, element) = material_and_element(input.components, &track.component_id);
        if let Some(f) = next_state::forecast(table(), &upto, &material, element)? {
            out.push(f);
        }
    }
    Ok(out)
}
