//! Tracks over the synthetic bridge's four epochs (months 0, 3, 6, 12), from
//! every frame's ground-truth instances and depth: each track must be exactly
//! one ground-truth defect, each defect one track, with the state its ground
//! truth implies.

mod common;

use std::collections::{BTreeMap, BTreeSet};

use twinvault_diagnose::quantify::{Frame, quantify_instances};
use twinvault_diagnose::track::{
    Epoch, GROWING_DEPTH_MM_PER_MONTH, GROWING_LENGTH_MM_PER_MONTH, GROWING_WIDTH_MM_PER_MONTH,
    Observation, TrackState, merge_views, slope, track,
};

#[test]
fn synthetic_defects_form_one_track_each_with_the_right_state() {
    let boxes = common::bridge_components();
    let mut epochs = Vec::new();
    // The GT id behind each merged observation, per epoch (the tracker never sees it).
    let mut gt_ids: Vec<Vec<u16>> = Vec::new();
    for month in common::MONTHS {
        let truth = common::truth(month);
        let class = |id: u32| {
            truth
                .defects
                .iter()
                .find(|d| u32::from(d.id) == id)
                .map(|d| common::class_of(d.class))
        };
        let (mut obs, mut ids) = (Vec::<Observation>::new(), Vec::new());
        for f in common::frames(month) {
            let frame = Frame {
                camera: &f.camera,
                map: &f.map,
                image: None,
            };
            for m in quantify_instances(&f.instances, &class, &|_| None, frame, boxes.as_slice()) {
                ids.push(m.instance as u16);
                obs.push(Observation::from(&m));
            }
        }
        let (merged, into) = merge_views(&obs);
        let mut behind = vec![BTreeSet::new(); merged.len()];
        for (i, &m) in into.iter().enumerate() {
            behind[m].insert(ids[i]);
        }
        for b in &behind {
            assert_eq!(
                b.len(),
                1,
                "month {month}: views of defects {b:?} merged into one"
            );
        }
        gt_ids.push(behind.iter().map(|b| *b.iter().next().unwrap()).collect());
        epochs.push(Epoch {
            months: f64::from(month),
            observations: merged,
        });
    }
    let tracks = track(&epochs);
    let mut track_of: BTreeMap<u16, u64> = BTreeMap::new();
    for t in &tracks {
        let ids: BTreeSet<u16> = t.observations.iter().map(|&(e, o)| gt_ids[e][o]).collect();
        assert_eq!(ids.len(), 1, "track {} mixes defects {ids:?}", t.id);
        let id = *ids.iter().next().unwrap();
        assert!(
            track_of.insert(id, t.id).is_none(),
            "defect {id} split over tracks"
        );
    }
    let last = *common::MONTHS.last().unwrap();
    let mut gt_series: BTreeMap<u16, Vec<(f64, f64, f64, f64)>> = BTreeMap::new();
    for month in common::MONTHS {
        for d in common::truth(month).defects {
            gt_series.entry(d.id).or_default().push((
                f64::from(month),
                d.length_mm,
                d.max_width_mm,
                d.depth_mm,
            ));
        }
    }
    assert_eq!(
        track_of.keys().copied().collect::<Vec<_>>(),
        gt_series.keys().copied().collect::<Vec<_>>()
    );
    for t in &tracks {
        let id = t
            .observations
            .iter()
            .map(|&(e, o)| gt_ids[e][o])
            .next()
            .unwrap();
        let s = &gt_series[&id];
        assert_eq!(t.observations.len(), s.len(), "defect {id}: epochs seen");
        let x: Vec<f64> = s.iter().map(|v| v.0).collect();
        let rate =
            |f: fn(&(f64, f64, f64, f64)) -> f64| slope(&x, &s.iter().map(f).collect::<Vec<_>>());
        let want = if s[0].0 == f64::from(last) {
            TrackState::New
        } else if rate(|v| v.1) > GROWING_LENGTH_MM_PER_MONTH
            || rate(|v| v.2) > GROWING_WIDTH_MM_PER_MONTH
            || rate(|v| v.3) > GROWING_DEPTH_MM_PER_MONTH
        {
            TrackState::Growing
        } else {
            TrackState::Stable
        };
        let g = t.growth.unwrap_or_default();
        println!(
            "track {} = GT defect {id} ({:?} on {:?}): {} epochs, {:?} (GT implies {want:?}); length {:.1} (GT {:.1}) mm/month, width {:.3} mm/month, depth {:.2} (GT {:.2}) mm/month",
            t.id,
            t.class,
            t.component,
            t.observations.len(),
            t.state,
            g.length_mm_per_month,
            if s.len() > 1 { rate(|v| v.1) } else { 0.0 },
            g.width_mm_per_month,
            g.depth_mm_per_month,
            if s.len() > 1 { rate(|v| v.3) } else { 0.0 },
        );
        assert_eq!(t.state, want, "defect {id}");
    }
}
