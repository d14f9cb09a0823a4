//! This epoch's defects associated with the asset's existing tracks by 3-D
//! overlap (`diagnose::track`), each track's last observation before the epoch
//! standing for it; growth per month over the whole stored history.

use twinvault_diagnose::DefectClass;
use twinvault_diagnose::track::{
    self, GROWING_DEPTH_MM_PER_MONTH, GROWING_LENGTH_MM_PER_MONTH, GROWING_WIDTH_MM_PER_MONTH,
    Observation, TrackState, slope,
};
use twinvault_schema::record::{self as rec, DefectTrack, Measurement, Vec3};
use twinvault_schema::time::{date_to_unix, parse_date};

/// What one observation of this epoch became.
#[derive(Debug, Clone)]
pub struct Assigned {
    pub track_id: u64,
    pub state: TrackState,
}

pub fn class_record(c: DefectClass) -> rec::DefectClass {
    match c {
        DefectClass::Crack => rec::DefectClass::Crack,
        DefectClass::Spalling => rec::DefectClass::Spalling,
        DefectClass::ExposedRebar => rec::DefectClass::ExposedRebar,
        DefectClass::Corrosion => rec::DefectClass::Corrosion,
        DefectClass::Efflorescence => rec::DefectClass::Efflorescence,
    }
}

fn class_of(c: i32) -> Option<DefectClass> {
    Some(match rec::DefectClass::try_from(c).ok()? {
        rec::DefectClass::Crack => DefectClass::Crack,
        rec::DefectClass::Spalling => DefectClass::Spalling,
        rec::DefectClass::ExposedRebar => DefectClass::ExposedRebar,
        rec::DefectClass::Corrosion => DefectClass::Corrosion,
        rec::DefectClass::Efflorescence => DefectClass::Efflorescence,
        rec::DefectClass::Unspecified => return None,
    })
}

fn v3(v: Option<&Vec3>) -> Option<[f64; 3]> {
    v.map(|v| [v.x, v.y, v.z])
}

/// Months since 1970 at `date` (30.44-day months, as growth rates use).
pub fn months(date: &str) -> anyhow::Result<f64> {
    Ok(date_to_unix(parse_date(date)?) as f64 / (30.44 * 86_400.0))
}

/// A stored track as an observation: its last measurement before `date` that
/// has a world box (tracks recorded without one cannot be matched in 3-D).
fn standing_for(t: &DefectTrack, date: &str) -> Option<Observation> {
    if !t.closed_on.is_empty() {
        return None;
    }
    let m = t
        .measurements
        .iter()
        .rev()
        .find(|m| m.epoch_date.as_str() < date)?;
    let (lo, hi) = (v3(m.bbox_min.as_ref())?, v3(m.bbox_max.as_ref())?);
    Some(Observation {
        class: class_of(t.class)?,
        component: Some(t.component_id.clone()),
        centroid: v3(m.position.as_ref()).unwrap_or(lo),
        bbox_min: lo,
        bbox_max: hi,
        length_mm: m.length_mm,
        max_width_mm: m.max_width_mm,
        depth_mm: m.depth_mm,
        pixels: 0,
        touches_border: false,
    })
}

/// Assigns each of `current` (this epoch's merged observations, on `date`) a
/// track: an existing one it overlaps, or a new id after every stored one.
pub fn associate(
    tracks: &[DefectTrack],
    current: &[Observation],
    date: &str,
) -> anyhow::Result<Vec<Assigned>> {
    let standing: Vec<(&DefectTrack, Observation)> = tracks
        .iter()
        .filter_map(|t| standing_for(t, date).map(|o| (t, o)))
        .collect();
    let epochs = [
        track::Epoch {
            months: 0.0,
            observations: standing.iter().map(|(_, o)| o.clone()).collect(),
        },
        track::Epoch {
            months: 1.0,
            observations: current.to_vec(),
        },
    ];
    let mut next_id = tracks.iter().map(|t| t.id).max().unwrap_or(0) + 1;
    let mut out: Vec<Option<Assigned>> = vec![None; current.len()];
    let now = months(date)?;
    for t in track::track(&epochs) {
        let Some(&(1, o)) = t.observations.last() else {
            continue;
        };
        let (track_id, history) = match t.observations.first() {
            Some(&(0, s)) => {
                let stored = standing[s].0;
                let before: Vec<Measurement> = stored
                    .measurements
                    .iter()
                    .filter(|m| m.epoch_date.as_str() < date)
                    .cloned()
                    .collect();
                (stored.id, before)
            }
            _ => {
                next_id += 1;
                (next_id - 1, Vec::new())
            }
        };
        let state = state_of(&history, &current[o], now)?;
        out[o] = Some(Assigned { track_id, state });
    }
    out.into_iter()
        .enumerate()
        .map(|(i, a)| a.ok_or_else(|| anyhow::anyhow!("observation {i} was not tracked")))
        .collect()
}

/// New without history; growing when any least-squares rate over the history
/// and this observation passes the track module's thresholds; else stable.
fn state_of(
    history: &[Measurement],
    now_obs: &Observation,
    now: f64,
) -> anyhow::Result<TrackState> {
    if history.is_empty() {
        return Ok(TrackState::New);
    }
    let mut xs = Vec::with_capacity(history.len() + 1);
    for m in history {
        xs.push(months(&m.epoch_date)?);
    }
    xs.push(now);
    let series = |f: fn(&Measurement) -> f64, last: f64| -> Vec<f64> {
        history.iter().map(f).chain([last]).collect()
    };
    let length = slope(&xs, &series(|m| m.length_mm, now_obs.length_mm));
    let width = slope(&xs, &series(|m| m.max_width_mm, now_obs.max_width_mm));
    let depth = slope(&xs, &series(|m| m.depth_mm, now_obs.depth_mm));
    let growing = length > GROWING_LENGTH_MM_PER_MONTH
        || width > GROWING_WIDTH_MM_PER_MONTH
        || depth > GROWING_DEPTH_MM_PER_MONTH;
    Ok(if growing {
        TrackState::Growing
    } else {
        TrackState::Stable
    })
}
