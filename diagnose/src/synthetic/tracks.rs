//! Tracks over a synthetic scene's epochs, checked defect by defect: a defect's
//! track is correct when one track holds every epoch it is present in, holds
//! no other defect, and ends in the state the ground truth implies.

use std::collections::BTreeSet;

use serde::Serialize;

use super::ScoredEpoch;
use crate::track::{
    Epoch, GROWING_DEPTH_MM_PER_MONTH, GROWING_LENGTH_MM_PER_MONTH, GROWING_WIDTH_MM_PER_MONTH,
    Observation, TrackState, merge_views, slope, track,
};

/// How one ground-truth defect was tracked.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrackOutcome {
    pub truth_id: u16,
    /// The tracks holding any of its observations.
    pub tracks: Vec<u64>,
    /// Epochs its (single) track saw it in, and epochs it is present in.
    pub epochs_seen: usize,
    pub epochs_present: usize,
    /// Other defects (0 = false detections) in its track.
    pub mixed_with: Vec<u16>,
    pub state: Option<TrackState>,
    pub expected: TrackState,
    pub correct: bool,
}

/// Every defect's outcome, and the tracks of nothing but false detections.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrackScore {
    pub correct: usize,
    pub total: usize,
    pub spurious_tracks: usize,
    pub outcomes: Vec<TrackOutcome>,
}

/// The state defect `id`'s ground truth implies at the last of `epochs`: new if
/// first present then, repaired if absent then, growing if its least-squares
/// growth passes a threshold of [`crate::track`], else stable.
pub fn expected_state(epochs: &[ScoredEpoch], id: u16) -> TrackState {
    let series: Vec<(f64, [f64; 3])> = epochs
        .iter()
        .filter_map(|e| {
            let t = e.truth.iter().find(|t| t.id == id)?;
            Some((e.months, [t.length_mm, t.max_width_mm, t.depth_mm]))
        })
        .collect();
    let last = epochs.last().map_or(0.0, |e| e.months);
    match series.as_slice() {
        [] => TrackState::Repaired,
        [(m, _)] if *m == last => TrackState::New,
        s if s.last().is_some_and(|(m, _)| *m < last) => TrackState::Repaired,
        s => {
            let x: Vec<f64> = s.iter().map(|v| v.0).collect();
            let rate = |k: usize| slope(&x, &s.iter().map(|v| v.1[k]).collect::<Vec<_>>());
            let growing = rate(0) > GROWING_LENGTH_MM_PER_MONTH
                || rate(1) > GROWING_WIDTH_MM_PER_MONTH
                || rate(2) > GROWING_DEPTH_MM_PER_MONTH;
            if growing {
                TrackState::Growing
            } else {
                TrackState::Stable
            }
        }
    }
}

/// Merges each epoch's on-component detections into observations (as the
/// diagnose job does), tracks them, and scores every ground-truth defect.
pub fn track_score(epochs: &[ScoredEpoch]) -> TrackScore {
    let mut tracked = Vec::with_capacity(epochs.len());
    // The ground-truth ids behind each merged observation, per epoch.
    let mut behind: Vec<Vec<BTreeSet<u16>>> = Vec::with_capacity(epochs.len());
    for e in epochs {
        let on: Vec<_> = e
            .detections
            .iter()
            .filter(|d| d.measurement.component.is_some())
            .collect();
        let obs: Vec<Observation> = on.iter().map(|d| (&d.measurement).into()).collect();
        let (merged, into) = merge_views(&obs);
        let mut ids = vec![BTreeSet::new(); merged.len()];
        for (d, &j) in on.iter().zip(&into) {
            ids[j].insert(d.truth_id);
        }
        behind.push(ids);
        tracked.push(Epoch {
            months: e.months,
            observations: merged,
        });
    }
    let tracks = track(&tracked);
    let ids_of: Vec<BTreeSet<u16>> = tracks
        .iter()
        .map(|t| {
            t.observations
                .iter()
                .flat_map(|&(e, o)| behind[e][o].iter().copied())
                .collect()
        })
        .collect();
    let truth_ids: BTreeSet<u16> = epochs
        .iter()
        .flat_map(|e| e.truth.iter().map(|t| t.id))
        .collect();
    let mut outcomes = Vec::with_capacity(truth_ids.len());
    for id in truth_ids {
        let holding: Vec<usize> = (0..tracks.len())
            .filter(|&t| ids_of[t].contains(&id))
            .collect();
        let present = epochs
            .iter()
            .filter(|e| e.truth.iter().any(|t| t.id == id))
            .count();
        let only = (holding.len() == 1).then(|| holding[0]);
        let mixed_with: Vec<u16> = only.map_or_else(Vec::new, |t| {
            ids_of[t].iter().copied().filter(|&i| i != id).collect()
        });
        let seen = only.map_or(0, |t| tracks[t].observations.len());
        let state = only.map(|t| tracks[t].state);
        let expected = expected_state(epochs, id);
        outcomes.push(TrackOutcome {
            truth_id: id,
            tracks: holding.iter().map(|&t| tracks[t].id).collect(),
            epochs_seen: seen,
            epochs_present: present,
            correct: only.is_some()
                && mixed_with.is_empty()
                && seen == present
                && state == Some(expected),
            mixed_with,
            state,
            expected,
        });
    }
    TrackScore {
        correct: outcomes.iter().filter(|o| o.correct).count(),
        total: outcomes.len(),
        spurious_tracks: ids_of
            .iter()
            .filter(|ids| ids.iter().all(|&i| i == 0))
            .count(),
        outcomes,
    }
}
