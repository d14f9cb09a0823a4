//! Adapters from stored records (`DefectTrack` with its measurements) to the
//! plain series the analytics take.

use serde::{Deserialize, Serialize};
use twinvault_schema::record::DefectTrack;

use super::markov::{Inspection, STATES, StateHistory};
use crate::{Error, Result};

/// Histories of stored tracks: the element of each track from `element_of`
/// (component id → AASHTO element number; tracks it maps to `None` are left
/// out), one inspection per rated measurement (condition state 0, unrated, is
/// left out), with its condition state and epoch date.
pub fn histories_from_tracks(
    tracks: &[DefectTrack],
    element_of: impl Fn(&str) -> Option<String>,
) -> Result<Vec<StateHistory>> {
    let mut out = Vec::new();
    for t in tracks {
        let Some(element) = element_of(&t.component_id) else {
            continue;
        };
        let inspections = t
            .measurements
            .iter()
            .filter(|m| m.condition_state != 0)
            .map(|m| {
                let state = u8::try_from(m.condition_state)
                    .ok()
                    .filter(|s| (1..=STATES as u8).contains(s))
                    .ok_or_else(|| {
                        Error::invalid(
                            format!("track {}", t.id),
                            "condition_state",
                            format!("{} is not 1–4", m.condition_state),
                        )
                    })?;
                Ok(Inspection {
                    years: super::years(&m.epoch_date)?,
                    state,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        out.push(StateHistory {
            element,
            unit: format!("track {}", t.id),
            inspections,
        });
    }
    Ok(out)
}

/// Which measured quantity of a stored track to follow.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    LengthMm,
    MaxWidthMm,
    MeanWidthMm,
    AreaM2,
    DepthMm,
    VolumeM3,
}

/// The `(years, value)` series of `quantity` over a stored track's measurements.
pub fn series(track: &DefectTrack, quantity: Quantity) -> Result<Vec<(f64, f64)>> {
    track
        .measurements
        .iter()
        .map(|m| {
            let v = match quantity {
                Quantity::LengthMm => m.length_mm,
                Quantity::MaxWidthMm => m.max_width_mm,
                Quantity::MeanWidthMm => m.mean_width_mm,
                Quantity::AreaM2 => m.area_m2,
                Quantity::DepthMm => m.depth_mm,
                Quantity::VolumeM3 => m.volume_m3,
            };
            Ok((super::years(&m.epoch_date)?, v))
        })
        .collect()
}
