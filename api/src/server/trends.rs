//! Trends of an asset's defects per component and class: per epoch the count,
//! total length, worst condition state and widest defect, and growth rates
//! from `diagnose::analytics`' fits. Results are cached per asset and date
//! range until the store next changes, since every trend reads every track.

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex};

use twinvault_diagnose::analytics::growth::{self, Quantity};
use twinvault_diagnose::analytics::years;
use twinvault_schema::api::{EpochTrend, GrowthRate, Trend};
use twinvault_schema::record::DefectTrack;
use twinvault_store::{Store, StoreError};

/// Cached date ranges per server; past this the cache starts afresh.
const MAX_CACHED: usize = 256;

/// Epochs on or after `from` and on or before `to`, ISO dates ("" = open).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub(crate) struct DateRange {
    pub from: String,
    pub to: String,
}

impl DateRange {
    fn holds(&self, date: &str) -> bool {
        // ISO 8601 dates order as strings.
        (self.from.is_empty() || date >= self.from.as_str())
            && (self.to.is_empty() || date <= self.to.as_str())
    }
}

/// Per (asset, range): the audit length the tracks were read at, and every
/// group's trend in (component, class) order.
type Entries = HashMap<(String, DateRange), (u64, Arc<Vec<Trend>>)>;

#[derive(Debug, Default)]
pub(crate) struct TrendsCache {
    entries: Mutex<Entries>,
}

impl TrendsCache {
    /// The trends of `asset` in `range`, if cached at `generation`.
    pub fn get(&self, asset: &str, range: &DateRange, generation: u64) -> Option<Arc<Vec<Trend>>> {
        let key = (asset.to_string(), range.clone());
        match self.lock().get(&key) {
            Some((g, trends)) if *g == generation => Some(trends.clone()),
            _ => None,
        }
    }

    /// Reads every track of `asset` and computes its trends (blocking work),
    /// kept for `generation` unless the store changed meanwhile.
    pub fn compute(
        &self,
        store: &Store,
        asset: &str,
        range: &DateRange,
        generation: u64,
    ) -> Result<Arc<Vec<Trend>>, StoreError> {
        let tracks = store.tracks(asset)?;
        let trends = Arc::new(trends(&tracks, range));
        if store.audit_len()? == generation {
            let mut entries = self.lock();
            if entries.len() >= MAX_CACHED {
                entries.clear();
            }
            entries.insert(
                (asset.to_string(), range.clone()),
                (generation, trends.clone()),
            );
        }
        Ok(trends)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Entries> {
        // A panic elsewhere cannot leave a half-written entry: inserts are whole.
        self.entries.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[derive(Default)]
struct Group {
    epochs: BTreeMap<String, EpochTrend>,
    length_rates: Vec<f64>,
    width_rates: Vec<f64>,
}

/// The linear growth rate (units per year) of `quantity` over `track`'s
/// measurements in `range`; `None` with fewer than two epochs.
fn linear_rate(track: &DefectTrack, quantity: Quantity) -> Option<f64> {
    let points = growth::series(track, quantity).ok()?;
    growth::fit(&points).ok().map(|f| f.linear.slope)
}

/// The median, 0 of none (`tracks_fitted` then says so).
fn median_or_zero(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        0.0
    } else {
        crate::bench::median(values)
    }
}

/// Trends of `tracks` over the epochs in `range`.
pub(crate) fn trends(tracks: &[DefectTrack], range: &DateRange) -> Vec<Trend> {
    let mut groups: BTreeMap<(String, i32), Group> = BTreeMap::new();
    for track in tracks {
        let mut seen = track.clone();
        seen.measurements.retain(|m| range.holds(&m.epoch_date));
        if seen.measurements.is_empty() {
            continue;
        }
        let group = groups
            .entry((track.component_id.clone(), track.class))
            .or_default();
        for m in &seen.measurements {
            let e = group
                .epochs
                .entry(m.epoch_date.clone())
                .or_insert_with(|| EpochTrend {
                    epoch_date: m.epoch_date.clone(),
                    ..Default::default()
                });
            e.count += 1;
            e.total_length_mm += m.length_mm;
            e.worst_condition_state = e.worst_condition_state.max(m.condition_state);
            e.max_width_mm = e.max_width_mm.max(m.max_width_mm);
        }
        if let Some(r) = linear_rate(&seen, Quantity::LengthMm) {
            group.length_rates.push(r);
        }
        if let Some(r) = linear_rate(&seen, Quantity::MaxWidthMm) {
            group.width_rates.push(r);
        }
    }
    groups
        .into_iter()
        .map(|((component_id, class), mut g)| {
            let epochs: Vec<EpochTrend> = g.epochs.into_values().collect();
            let totals: Vec<(f64, f64)> = epochs
                .iter()
                .filter_map(|e| Some((years(&e.epoch_date).ok()?, e.total_length_mm)))
                .collect();
            let total = growth::fit(&totals).ok().map(|f| f.linear);
            let interval = total.as_ref().and_then(|l| l.slope_interval);
            let growth = GrowthRate {
                tracks_fitted: g.length_rates.len() as u32,
                max_length_mm_per_year: g
                    .length_rates
                    .iter()
                    .copied()
                    .reduce(f64::max)
                    .unwrap_or(0.0),
                median_length_mm_per_year: median_or_zero(&mut g.length_rates),
                median_width_mm_per_year: median_or_zero(&mut g.width_rates),
                total_length_mm_per_year: total.as_ref().map_or(0.0, |l| l.slope),
                total_length_rate_low: interval.map_or(0.0, |i| i.0),
                total_length_rate_high: interval.map_or(0.0, |i| i.1),
            };
            Trend {
                component_id,
                class,
                epochs,
                growth: Some(growth),
            }
        })
        .collect()
}
