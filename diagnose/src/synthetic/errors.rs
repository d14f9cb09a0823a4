//! Each ground-truth defect's best view (whole in the frame, most pixels, of
//! its class) against its true size: the worst crack length, width and spall
//! depth errors over every epoch, and the defects no view found.

use serde::Serialize;

use super::{Detection, ScoredEpoch, TruthDefect};
use crate::DefectClass;

/// The worst errors over the best views of every epoch's defects.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MeasurementErrors {
    /// Cracks whose best view saw them whole (the ones length is scored on).
    pub cracks: usize,
    /// Of those, the ones whose best view is a close-up.
    pub closeup_cracks: usize,
    pub spalls: usize,
    pub crack_length_error_pct_max: f64,
    pub crack_width_error_mm_max: f64,
    pub crack_width_error_mm_max_closeups: f64,
    pub crack_mean_width_error_mm_max: f64,
    pub spall_depth_error_mm_max: f64,
    /// `(months, id)` of cracks and spalls no view of their class found.
    pub missed: Vec<(f64, u16)>,
    /// `(months, id)` of defects whose best view lies on another component.
    pub misplaced: Vec<(f64, u16)>,
}

/// Every ground-truth defect of `epoch` with its best view of its own class,
/// if any: whole in the frame before cut, then most pixels, the first of equals.
pub fn best_views(epoch: &ScoredEpoch) -> Vec<(&TruthDefect, Option<&Detection>)> {
    let rank = |d: &Detection| (!d.measurement.touches_border, d.measurement.pixels);
    epoch
        .truth
        .iter()
        .map(|t| {
            let mut best: Option<&Detection> = None;
            for d in &epoch.detections {
                let own = d.truth_id == t.id && d.measurement.class == t.class;
                if own && best.is_none_or(|b| rank(d) > rank(b)) {
                    best = Some(d);
                }
            }
            (t, best)
        })
        .collect()
}

/// The worst errors of the best views over `epochs`. Exposed bars are not
/// scored (their truth is the cover over the bar, not a measured size).
pub fn measurement_errors(epochs: &[ScoredEpoch]) -> MeasurementErrors {
    let mut e = MeasurementErrors::default();
    for epoch in epochs {
        for (t, best) in best_views(epoch) {
            if t.class == DefectClass::ExposedRebar {
                continue;
            }
            let Some(d) = best else {
                e.missed.push((epoch.months, t.id));
                continue;
            };
            let m = &d.measurement;
            if m.component.as_deref() != Some(t.component.as_str()) {
                e.misplaced.push((epoch.months, t.id));
            }
            match t.class {
                DefectClass::Crack if !m.touches_border => {
                    e.cracks += 1;
                    let len_pct = (m.length_mm - t.length_mm).abs() / t.length_mm * 100.0;
                    let width = (m.max_width_mm - t.max_width_mm).abs();
                    e.crack_length_error_pct_max = e.crack_length_error_pct_max.max(len_pct);
                    e.crack_width_error_mm_max = e.crack_width_error_mm_max.max(width);
                    e.crack_mean_width_error_mm_max = e
                        .crack_mean_width_error_mm_max
                        .max((m.mean_width_mm - t.mean_width_mm).abs());
                    if d.closeup {
                        e.closeup_cracks += 1;
                        e.crack_width_error_mm_max_closeups =
                            e.crack_width_error_mm_max_closeups.max(width);
                    }
                }
                DefectClass::Spalling => {
                    e.spalls += 1;
                    e.spall_depth_error_mm_max = e
                        .spall_depth_error_mm_max
                        .max((m.depth_mm - t.depth_mm).abs());
                }
                _ => {}
            }
        }
    }
    e
}
