//! Scoring the chain against a synthetic scene's ground truth: each detection is
//! tied to the ground-truth instance most of its pixels lie on, then its best
//! view is measured against the defect's true size ([`errors`]) and the tracks
//! over the epochs are checked defect by defect ([`tracks`]). Shared by the
//! synthetic-scene tests and `twinvault bench diagnose`.

pub mod errors;
pub mod tracks;

use std::collections::BTreeMap;

use crate::DefectClass;
use crate::quantify::{
    ComponentLookup, DefectMeasurement, Frame, mask_instances, quantify_instances,
};
use crate::raster::to_bool;
use crate::segment::ClassMasks;

pub use errors::{MeasurementErrors, best_views, measurement_errors};
pub use tracks::{TrackOutcome, TrackScore, expected_state, track_score};

/// One ground-truth defect at one epoch (a `gt/defects.json` record).
#[derive(Clone, Debug, PartialEq)]
pub struct TruthDefect {
    /// The value of its pixels in the instance maps, the same in every epoch.
    pub id: u16,
    pub class: DefectClass,
    pub component: String,
    pub length_mm: f64,
    pub max_width_mm: f64,
    pub mean_width_mm: f64,
    pub depth_mm: f64,
}

impl From<&twinvault_ingest::synth::DefectRecord> for TruthDefect {
    fn from(d: &twinvault_ingest::synth::DefectRecord) -> Self {
        use twinvault_ingest::synth::DefectClass as Synth;
        Self {
            id: d.id,
            class: match d.class {
                Synth::Crack => DefectClass::Crack,
                Synth::Spalling => DefectClass::Spalling,
                Synth::ExposedRebar => DefectClass::ExposedRebar,
            },
            component: d.component.clone(),
            length_mm: d.length_mm,
            max_width_mm: d.max_width_mm,
            mean_width_mm: d.mean_width_mm,
            depth_mm: d.depth_mm,
        }
    }
}

/// One defect measured in one frame, with the ground-truth instance under it.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// The instance most of its pixels lie on; 0 when most lie on none.
    pub truth_id: u16,
    /// The frame's number in its epoch ([`TruthFrame::index`]).
    pub frame: usize,
    /// Whether the frame is a close-up aimed at a defect site.
    pub closeup: bool,
    pub measurement: DefectMeasurement,
}

/// One epoch: its time, its ground truth and every frame's detections.
#[derive(Clone, Debug, PartialEq)]
pub struct ScoredEpoch {
    pub months: f64,
    pub truth: Vec<TruthDefect>,
    pub detections: Vec<Detection>,
}

/// One frame as scored: where it is measured and its ground-truth instance map.
#[derive(Clone, Copy, Debug)]
pub struct TruthFrame<'a> {
    pub frame: Frame<'a>,
    /// Instance id per pixel, rows first, 0 = no defect.
    pub instances: &'a [u32],
    /// The frame's number in its epoch, so a detection can be found again.
    pub index: usize,
    pub closeup: bool,
}

/// The ground-truth instances measured as masks: what quantification alone
/// achieves, with segmentation perfect. An exposed bar's pixels count towards
/// the spall on its component.
pub fn detect_truth<C: ComponentLookup + ?Sized>(
    f: TruthFrame<'_>,
    truth: &[TruthDefect],
    components_of: &C,
) -> Vec<Detection> {
    let class = |id: u32| {
        truth
            .iter()
            .find(|d| u32::from(d.id) == id)
            .map(|d| d.class)
    };
    let parent = |id: u32| parent_spall(truth, id);
    quantify_instances(f.instances, &class, &parent, f.frame, components_of)
        .into_iter()
        .map(|m| Detection {
            truth_id: m.instance as u16,
            frame: f.index,
            closeup: f.closeup,
            measurement: m,
        })
        .collect()
}

/// The spall on the component of exposed bar `id`, if `id` is a bar.
fn parent_spall(truth: &[TruthDefect], id: u32) -> Option<u32> {
    let bar = truth
        .iter()
        .find(|d| u32::from(d.id) == id && d.class == DefectClass::ExposedRebar)?;
    truth
        .iter()
        .find(|s| s.class == DefectClass::Spalling && s.component == bar.component)
        .map(|s| u32::from(s.id))
}

/// A segmenter's masks measured (each instance of `mask_instances` one defect
/// of its mask's class), each tied to the instance most of its pixels lie on. The
/// segmenters have no bar class: a bar's pixels count as its spall's.
pub fn detect_segmented<C: ComponentLookup + ?Sized>(
    f: TruthFrame<'_>,
    truth: &[TruthDefect],
    masks: &ClassMasks,
    components_of: &C,
) -> Vec<Detection> {
    let instances: Vec<u32> = f
        .instances
        .iter()
        .map(|&i| parent_spall(truth, i).unwrap_or(i))
        .collect();
    let near = crate::quantify::edges::edge_distance_sq(f.frame.map);
    let mut out = Vec::new();
    for (mask, class) in [
        (&masks.crack, DefectClass::Crack),
        (&masks.spalling, DefectClass::Spalling),
    ] {
        let label = mask_instances(&to_bool(mask), class, f.frame.map, &near);
        let owners = majority_instances(&label, &instances);
        for m in quantify_instances(&label, &|_| Some(class), &|_| None, f.frame, components_of) {
            out.push(Detection {
                truth_id: owners.get(&m.instance).copied().unwrap_or(0),
                frame: f.index,
                closeup: f.closeup,
                measurement: m,
            });
        }
    }
    out
}

/// Per label, the instance most of its pixels lie on, background aside: a
/// segmented crack is wider than its true trace, so most of its pixels lie
/// beside it. A label that touches no instance (a false detection) is absent.
fn majority_instances(labels: &[u32], instances: &[u32]) -> BTreeMap<u32, u16> {
    let mut counts = BTreeMap::<(u32, u32), usize>::new();
    for (&l, &i) in labels.iter().zip(instances) {
        if l != 0 && i != 0 {
            *counts.entry((l, i)).or_default() += 1;
        }
    }
    let mut best = BTreeMap::<u32, (usize, std::cmp::Reverse<u32>)>::new();
    for ((l, i), n) in counts {
        let rank = (n, std::cmp::Reverse(i));
        if best.get(&l).is_none_or(|b| rank > *b) {
            best.insert(l, rank);
        }
    }
    (best.into_iter())
        .map(|(l, (_, i))| (l, u16::try_from(i.0).unwrap_or(0)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_component_takes_the_instance_under_most_of_its_pixels() {
        let labels = [1, 1, 1, 0, 2, 2, 2, 3];
        let instances = [0, 0, 7, 7, 5, 4, 0, 0];
        let owners = majority_instances(&labels, &instances);
        // Mostly background, but the one instance it touches is 7.
        assert_eq!(owners.get(&1), Some(&7));
        // A tie goes to the lower id.
        assert_eq!(owners.get(&2), Some(&4));
        assert_eq!(owners.get(&3), None);
    }
}
