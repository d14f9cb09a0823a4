//! Defects associated across epochs into tracks by 3-D overlap, with growth
//! rates from a least-squares line and a state as of the latest epoch.
//!
//! Association, epoch by epoch in time order: an observation continues the
//! track whose last observation is of the same class and whose world box,
//! grown by [`MARGIN_M`], meets the observation's box; among several, the
//! nearest centroid wins (greedy, nearest pairs first). An observation that
//! continues no track starts one. Several views of one defect in one epoch are
//! merged first ([`merge_views`]). A track is assumed looked at in every epoch
//! after its first: one missing from an epoch is closed as repaired.

use serde::Serialize;

use crate::DefectClass;
use crate::quantify::{DefectMeasurement, V3};

/// How far apart (metres) two boxes may be and still be one defect: a few
/// pixel footprints of a route view, less than the spacing of distinct defects.
pub const MARGIN_M: f64 = 0.05;

/// Rates above these (per month) make a track growing; below all, stable.
/// Length: 1 mm/month is about a pixel footprint of a close-up per quarter;
/// width: 0.01 mm/month (0.12 mm a year, a band of the MBEI crack table);
/// depth: 1 mm/month (a spall deepening past the 25 mm CS3 bound within two years).
pub const GROWING_LENGTH_MM_PER_MONTH: f64 = 1.0;
pub const GROWING_WIDTH_MM_PER_MONTH: f64 = 0.01;
pub const GROWING_DEPTH_MM_PER_MONTH: f64 = 1.0;

/// One defect seen in one epoch.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Observation {
    pub class: DefectClass,
    pub component: Option<String>,
    pub centroid: V3,
    pub bbox_min: V3,
    pub bbox_max: V3,
    pub length_mm: f64,
    pub max_width_mm: f64,
    pub depth_mm: f64,
    /// How many pixels measured it (merging keeps the best-seen view's values).
    pub pixels: usize,
    /// Whether its view cut it off at the image edge.
    pub touches_border: bool,
}

impl From<&DefectMeasurement> for Observation {
    fn from(m: &DefectMeasurement) -> Self {
        Observation {
            class: m.class,
            component: m.component.clone(),
            centroid: m.centroid,
            bbox_min: m.bbox_min,
            bbox_max: m.bbox_max,
            length_mm: m.length_mm,
            max_width_mm: m.max_width_mm,
            depth_mm: m.depth_mm,
            pixels: m.pixels,
            touches_border: m.touches_border,
        }
    }
}

/// An epoch's observations at its time (months since any fixed origin).
#[derive(Clone, Debug, PartialEq)]
pub struct Epoch {
    pub months: f64,
    pub observations: Vec<Observation>,
}

/// A track's state as of the latest epoch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackState {
    New,
    Growing,
    Stable,
    Repaired,
}

/// Least-squares growth, per month; `None` with fewer than two epochs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Growth {
    pub length_mm_per_month: f64,
    pub width_mm_per_month: f64,
    pub depth_mm_per_month: f64,
}

/// One physical defect over time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Track {
    /// 1, 2, … in order of first appearance.
    pub id: u64,
    pub class: DefectClass,
    pub component: Option<String>,
    /// `(epoch index, observation index)` in the input, in epoch order.
    pub observations: Vec<(usize, usize)>,
    pub growth: Option<Growth>,
    pub state: TrackState,
}

fn boxes_meet(a: &Observation, b: &Observation, margin: f64) -> bool {
    (0..3)
        .all(|k| a.bbox_min[k] - margin <= b.bbox_max[k] && b.bbox_min[k] - margin <= a.bbox_max[k])
}

fn distance(a: V3, b: V3) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// Merges the views of one defect within an epoch: observations of one class
/// whose boxes meet become one, with the union of their boxes and the
/// measurements of the view that saw it whole with the most pixels. Returns the
/// merged observations and, for each input, the index of the one it went into.
pub fn merge_views(obs: &[Observation]) -> (Vec<Observation>, Vec<usize>) {
    let rank = |o: &Observation| (!o.touches_border, o.pixels);
    let mut out: Vec<Observation> = Vec::new();
    let mut into = Vec::with_capacity(obs.len());
    for o in obs {
        let Some(i) = out
            .iter()
            .position(|m| m.class == o.class && boxes_meet(m, o, MARGIN_M))
        else {
            into.push(out.len());
            out.push(o.clone());
            continue;
        };
        into.push(i);
        let m = &mut out[i];
        let (lo, hi) = (m.bbox_min, m.bbox_max);
        if rank(o) > rank(m) {
            *m = o.clone();
        }
        for k in 0..3 {
            m.bbox_min[k] = lo[k].min(o.bbox_min[k]);
            m.bbox_max[k] = hi[k].max(o.bbox_max[k]);
        }
    }
    (out, into)
}

/// The least-squares slope of `y` over `x`.
pub fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx > 0.0 { sxy / sxx } else { 0.0 }
}

/// Associates the observations of `epochs` (in time order) into tracks.
pub fn track(epochs: &[Epoch]) -> Vec<Track> {
    let mut tracks: Vec<Track> = Vec::new();
    let mut open: Vec<bool> = Vec::new();
    for (e, epoch) in epochs.iter().enumerate() {
        let obs = &epoch.observations;
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (t, tr) in tracks.iter().enumerate().filter(|(t, _)| open[*t]) {
            let &(le, lo) = tr.observations.last().expect("a track has an observation");
            let last = &epochs[le].observations[lo];
            for (o, ob) in obs.iter().enumerate() {
                if ob.class == tr.class && boxes_meet(last, ob, MARGIN_M) {
                    pairs.push((distance(last.centroid, ob.centroid), t, o));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut t_used, mut o_used) = (vec![false; tracks.len()], vec![false; obs.len()]);
        for (_, t, o) in pairs {
            if !t_used[t] && !o_used[o] {
                (t_used[t], o_used[o]) = (true, true);
                tracks[t].observations.push((e, o));
            }
        }
        for (t, used) in t_used.iter().enumerate() {
            // Seen before, not now: rectified between the two epochs.
            if open[t] && !used {
                open[t] = false;
            }
        }
        for (o, ob) in obs.iter().enumerate().filter(|(o, _)| !o_used[*o]) {
            tracks.push(Track {
                id: tracks.len() as u64 + 1,
                class: ob.class,
                component: ob.component.clone(),
                observations: vec![(e, o)],
                growth: None,
                state: TrackState::New,
            });
            open.push(true);
        }
    }
    let last = epochs.len().saturating_sub(1);
    for (t, tr) in tracks.iter_mut().enumerate() {
        let xs: Vec<f64> = tr
            .observations
            .iter()
            .map(|&(e, _)| epochs[e].months)
            .collect();
        let get = |f: fn(&Observation) -> f64| -> Vec<f64> {
            tr.observations
                .iter()
                .map(|&(e, o)| f(&epochs[e].observations[o]))
                .collect()
        };
        if xs.len() >= 2 {
            tr.growth = Some(Growth {
                length_mm_per_month: slope(&xs, &get(|o| o.length_mm)),
                width_mm_per_month: slope(&xs, &get(|o| o.max_width_mm)),
                depth_mm_per_month: slope(&xs, &get(|o| o.depth_mm)),
            });
        }
        tr.state = state_of(tr, open[t], last);
    }
    tracks
}

fn state_of(tr: &Track, open: bool, last_epoch: usize) -> TrackState {
    if !open {
        return TrackState::Repaired;
    }
    if tr.observations[0].0 == last_epoch {
        return TrackState::New;
    }
    let g = tr.growth.unwrap_or_default();
    if g.length_mm_per_month > GROWING_LENGTH_MM_PER_MONTH
        || g.width_mm_per_month > GROWING_WIDTH_MM_PER_MONTH
        || g.depth_mm_per_month > GROWING_DEPTH_MM_PER_MONTH
    {
        TrackState::Growing
    } else {
        TrackState::Stable
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(class: DefectClass, x: f64, length_mm: f64) -> Observation {
        Observation {
            class,
            component: Some("girder_1".into()),
            centroid: [x, 0.0, 0.0],
            bbox_min: [x - 0.1, -0.01, -0.01],
            bbox_max: [x + 0.1, 0.01, 0.01],
            length_mm,
            max_width_mm: 0.3,
            depth_mm: 0.0,
            pixels: 100,
            touches_border: false,
        }
    }

    #[test]
    fn tracks_follow_overlap_and_classify_their_state() {
        let crack = DefectClass::Crack;
        let epochs: Vec<Epoch> = [0.0, 3.0, 6.0]
            .iter()
            .enumerate()
            .map(|(e, &months)| {
                let mut o = vec![
                    // Grows 10 mm a month.
                    obs(crack, 0.0, 300.0 + 10.0 * months),
                    // Does not change.
                    obs(crack, 2.0, 200.0),
                ];
                if e < 2 {
                    // Rectified before the last epoch.
                    o.push(obs(crack, 4.0, 150.0));
                }
                if e == 2 {
                    o.push(obs(crack, 6.0, 100.0));
                    // Same place as the growing crack, another class: its own track.
                    o.push(obs(DefectClass::Spalling, 0.0, 90.0));
                }
                Epoch {
                    months,
                    observations: o,
                }
            })
            .collect();
        let t = track(&epochs);
        let states: Vec<TrackState> = t.iter().map(|t| t.state).collect();
        use TrackState::*;
        assert_eq!(states, [Growing, Stable, Repaired, New, New]);
        let g = t[0].growth.unwrap();
        assert!((g.length_mm_per_month - 10.0).abs() < 1e-9);
        assert_eq!(t[0].observations, [(0, 0), (1, 0), (2, 0)]);
        assert_eq!(t[2].observations.len(), 2);
        assert!((slope(&[0.0, 1.0, 2.0], &[1.0, 3.0, 5.0]) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn two_views_of_one_defect_merge_and_distinct_defects_do_not() {
        let mut a = obs(DefectClass::Crack, 0.0, 300.0);
        a.touches_border = true;
        let b = obs(DefectClass::Crack, 0.05, 310.0);
        let c = obs(DefectClass::Crack, 3.0, 100.0);
        let (merged, into) = merge_views(&[a, b, c]);
        assert_eq!(into, [0, 0, 1]);
        assert_eq!(merged[0].length_mm, 310.0, "the whole view's values win");
        assert!(
            (merged[0].bbox_min[0] + 0.1).abs() < 1e-12,
            "boxes are united"
        );
    }
}
