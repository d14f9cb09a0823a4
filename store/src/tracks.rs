//! Defect tracks: one physical defect followed across epochs. A commit folds each
//! defect of its epoch into the track's record, which keeps the measurements with
//! it, so a track's history is one lookup.

use twinvault_schema::record::{Defect, DefectSet, DefectTrack, Measurement};
use twinvault_schema::{SchemaError, decode_record};

/// A defect as seen at one epoch.
#[derive(Debug, Clone)]
pub(crate) struct Observation {
    defect: Defect,
    epoch_date: String,
}

impl Observation {
    pub(crate) fn track_id(&self) -> u64 {
        self.defect.track_id
    }

    fn measurement(&self) -> Measurement {
        let mut m = self.defect.measurement.clone().unwrap_or_default();
        m.track_id = self.defect.track_id;
        m.epoch_date = self.epoch_date.clone();
        m
    }
}

/// The observations a defect set makes.
pub(crate) fn observations(set: &DefectSet) -> Vec<Observation> {
    set.defects
        .iter()
        .map(|d| Observation {
            defect: d.clone(),
            epoch_date: set.epoch_date.clone(),
        })
        .collect()
}

/// The track after `seen`: a new track, or `existing` with the measurement of that
/// epoch added (or replaced, when the epoch is diagnosed again).
pub(crate) fn observe(
    existing: Option<&[u8]>,
    asset_id: &[u8],
    seen: &Observation,
) -> Result<DefectTrack, SchemaError> {
    let mut track = match existing {
        Some(bytes) => decode_record::<DefectTrack>(bytes)?,
        None => DefectTrack {
            id: seen.track_id(),
            asset_id: asset_id.to_vec(),
            class: seen.defect.class,
            component_id: seen.defect.component_id.clone(),
            first_seen: seen.epoch_date.clone(),
            last_seen: seen.epoch_date.clone(),
            ..Default::default()
        },
    };
    // ISO dates compare as strings.
    if seen.epoch_date < track.first_seen {
        track.first_seen = seen.epoch_date.clone();
    }
    if seen.epoch_date > track.last_seen {
        track.last_seen = seen.epoch_date.clone();
    }
    let m = seen.measurement();
    match track
        .measurements
        .binary_search_by(|x| x.epoch_date.as_str().cmp(&m.epoch_date))
    {
        Ok(i) => track.measurements[i] = m,
        Err(i) => track.measurements.insert(i, m),
    }
    Ok(track)
}

#[cfg(test)]
mod tests {
    use super::*;
    use twinvault_schema::encode_record;

    fn seen(date: &str, length_mm: f64) -> Observation {
        Observation {
            defect: Defect {
                track_id: 9,
                measurement: Some(Measurement {
                    length_mm,
                    ..Default::default()
                }),
                ..Default::default()
            },
            epoch_date: date.into(),
        }
    }

    #[test]
    fn observations_stay_in_epoch_order_and_rediagnosis_replaces() {
        let t = observe(None, &[1; 16], &seen("2028-01-01", 10.0)).unwrap();
        let t = observe(Some(&encode_record(&t)), &[1; 16], &seen("2027-01-01", 5.0)).unwrap();
        let t = observe(
            Some(&encode_record(&t)),
            &[1; 16],
            &seen("2028-01-01", 12.0),
        )
        .unwrap();
        let dates: Vec<&str> = t
            .measurements
            .iter()
            .map(|m| m.epoch_date.as_str())
            .collect();
        assert_eq!(dates, ["2027-01-01", "2028-01-01"]);
        assert_eq!(t.measurements[1].length_mm, 12.0);
        assert_eq!(
            (t.first_seen.as_str(), t.last_seen.as_str()),
            ("2027-01-01", "2028-01-01")
        );
        assert!(observe(Some(b"junk"), &[1; 16], &seen("2029-01-01", 1.0)).is_err());
    }
}
