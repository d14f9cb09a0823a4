//! Next-state forecasts on hand-computed series against the compiled-in table.

use twinvault_schema::record::{DefectClass, DefectTrack, Measurement};

use super::next_state::{Outlook, forecast};
use super::years;
use crate::rate::table;

/// `(date, max width mm, depth mm, length mm)` per epoch.
fn track(class: DefectClass, seen: &[(&str, f64, f64, f64)]) -> DefectTrack {
    DefectTrack {
        id: 7,
        class: class as i32,
        component_id: "deck".into(),
        measurements: seen
            .iter()
            .map(|&(date, width, depth, length)| Measurement {
                track_id: 7,
                epoch_date: date.into(),
                max_width_mm: width,
                depth_mm: depth,
                length_mm: length,
                ..Default::default()
            })
            .collect(),
        ..Default::default()
    }
}

#[test]
fn a_widening_crack_reaches_cs3_where_its_line_meets_1_27_mm() {
    // 0.5, 0.6, 0.7, 0.8 mm a year apart: CS2 now, +0.1 mm/y (exact line), so
    // 1.27 mm is 4.7 years after the last epoch.
    let t = track(
        DefectClass::Crack,
        &[
            ("2030-01-01", 0.5, 0.0, 900.0),
            ("2031-01-01", 0.6, 0.0, 900.0),
            ("2032-01-01", 0.7, 0.0, 900.0),
            ("2033-01-01", 0.8, 0.0, 900.0),
        ],
    );
    let f = forecast(table(), &t, "reinforced_concrete", Some(12))
        .unwrap()
        .unwrap();
    assert_eq!((f.current_state, f.next_state), (2, 3));
    assert_eq!(f.outlook, Outlook::Predicted);
    assert_eq!(f.measure.as_deref(), Some("width_mm"));
    assert_eq!(f.threshold, Some(1.27));
    let when = years(f.date.as_deref().unwrap()).unwrap();
    let last = years("2033-01-01").unwrap();
    // The epochs are calendar years (365 or 366 days), the axis mean years: a day's slack.
    assert!(((when - last) - 4.7).abs() < 2.0 / 365.0, "{:?}", f.date);
}

#[test]
fn prestressed_concrete_uses_its_narrower_bands() {
    // 0.05 → 0.09 mm: CS1 in prestressed concrete, next bound 0.10 mm.
    let t = track(
        DefectClass::Crack,
        &[
            ("2030-01-01", 0.05, 0.0, 100.0),
            ("2032-01-01", 0.09, 0.0, 100.0),
        ],
    );
    let f = forecast(table(), &t, "prestressed_concrete", None)
        .unwrap()
        .unwrap();
    assert_eq!((f.current_state, f.next_state), (1, 2));
    assert_eq!(f.threshold, Some(0.1));
    // 0.02 mm a year from 0.09: half a year later.
    let when = years(f.date.as_deref().unwrap()).unwrap();
    assert!((when - years("2032-01-01").unwrap() - 0.5).abs() < 2.0 / 365.0);
    // Two points: no interval exists.
    assert_eq!((f.earliest.clone(), f.latest.clone()), (None, None));
}

#[test]
fn a_spall_crosses_on_whichever_of_depth_and_extent_comes_first() {
    // Depth 10 → 20 mm (25 mm in half a year); extent 100 → 110 mm (150 mm in 4 years).
    let t = track(
        DefectClass::Spalling,
        &[
            ("2030-01-01", 0.0, 10.0, 100.0),
            ("2031-01-01", 0.0, 20.0, 110.0),
        ],
    );
    let f = forecast(table(), &t, "reinforced_concrete", None)
        .unwrap()
        .unwrap();
    assert_eq!((f.current_state, f.next_state), (2, 3));
    assert_eq!(f.measure.as_deref(), Some("depth_mm"));
    assert_eq!(f.threshold, Some(25.0));
}

#[test]
fn stable_single_and_worst_rated_defects_say_why_no_date() {
    let stable = track(
        DefectClass::Crack,
        &[("2030-01-01", 0.6, 0.0, 1.0), ("2031-01-01", 0.5, 0.0, 1.0)],
    );
    let f = forecast(table(), &stable, "reinforced_concrete", None)
        .unwrap()
        .unwrap();
    assert_eq!(f.outlook, Outlook::NotGrowing);
    assert_eq!(f.date, None);

    let once = track(DefectClass::Crack, &[("2030-01-01", 0.6, 0.0, 1.0)]);
    let f = forecast(table(), &once, "reinforced_concrete", None)
        .unwrap()
        .unwrap();
    assert_eq!((f.outlook, f.current_state), (Outlook::OneEpoch, 2));

    // CS3 is the table's worst graded state: no bound above it.
    let wide = track(
        DefectClass::Crack,
        &[("2030-01-01", 1.5, 0.0, 1.0), ("2031-01-01", 2.0, 0.0, 1.0)],
    );
    let f = forecast(table(), &wide, "reinforced_concrete", None)
        .unwrap()
        .unwrap();
    assert_eq!((f.outlook, f.current_state), (Outlook::NoThreshold, 3));
    assert_eq!(f.threshold, None);
}

#[test]
fn a_defect_the_table_does_not_rate_has_no_forecast() {
    let t = track(DefectClass::Efflorescence, &[("2030-01-01", 0.0, 0.0, 1.0)]);
    assert_eq!(
        forecast(table(), &t, "reinforced_concrete", None).unwrap(),
        None
    );
}
