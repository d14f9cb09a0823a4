//! The handback outlook on hand-computed cases: Markov states, growth and clamping.

use twinvault_schema::record::{Concession, ConditionFloor, DefectClass, HandbackRequirement};

use super::tests::{component, requirement, track};
use super::*;

fn concession(min_at_handback: f64) -> Concession {
    Concession {
        id: "c-test".into(),
        start_date: "2027-01-01".into(),
        end_date: "2030-01-01".into(),
        currency: "EUR".into(),
        daily_availability_charge: 1.0,
        defect_requirements: vec![requirement("crack", 3, 28, 1.0)],
        condition_floors: vec![ConditionFloor {
            element_code: "".into(),
            min_condition_index: 97.0,
        }],
        handback: vec![HandbackRequirement {
            description: "handback survey".into(),
            residual_life_years: 5.0,
            min_condition_index: min_at_handback,
        }],
        ..Default::default()
    }
}

fn outlook(c: &Concession, tracks: &[DefectTrack], quantity_m2: f64) -> HandbackOutlook {
    let components = [component("deck", "12", "1", quantity_m2)];
    let epochs = ["2027-01-01".to_string(), "2028-01-01".to_string()];
    let input = ComplianceInput {
        asset: "b",
        concession: c,
        components: &components,
        tracks,
        epochs: &epochs,
        from: "2027-01-01",
        to: "2028-12-31",
    };
    evaluate(&input, &ComplianceOptions::default())
        .unwrap()
        .handback
}

#[test]
fn markov_states_carry_open_defects_to_handback_and_past_it() {
    // Yearly epochs: one CS2 → CS3 and one CS2 → CS2, so the deck's CS2 row is
    // [0, ½, ½, 0]; CS3 has no evidence and stays. Extents are constant.
    let tracks = [
        track(
            1,
            DefectClass::Crack,
            "deck",
            &[
                ("2027-01-01", 2, 1000.0, 0.0),
                ("2028-01-01", 3, 1000.0, 0.0),
            ],
        ),
        track(
            2,
            DefectClass::Spalling,
            "deck",
            &[("2027-01-01", 2, 0.0, 0.1), ("2028-01-01", 2, 0.0, 0.1)],
        ),
    ];
    let c = concession(97.5);
    let o = outlook(&c, &tracks, 10.0);
    assert_eq!(o.basis_date.as_deref(), Some("2028-01-01"));
    assert!((o.markov_period_years - 365.0 / 365.2425).abs() < 1e-9);
    // Two periods to 2030-01-01: the spall is ¼ CS2, ¾ CS3; the crack (0.3 m²) CS3.
    // Deck: 9.6 CS1, 0.025 CS2, 0.375 CS3 of 10 m² → 0.96 + 0.0025·⅔ + 0.0375·⅓.
    let at_handback = 100.0 * (0.96 + 0.0025 * 2.0 / 3.0 + 0.0375 / 3.0);
    let h = &o.checks[0];
    assert_eq!(
        (h.test.as_str(), h.date.as_str()),
        ("index at handback", "2030-01-01")
    );
    assert!((h.projected_index.unwrap() - at_handback).abs() < 1e-9);
    assert_eq!((h.threshold, h.met), (97.5, Some(false)));
    // Seven periods to 2035-01-01: the spall is ½⁷ CS2; against the asset floor 97.
    let cs2 = 0.1 * 0.5f64.powi(7);
    let residual = 100.0 * (0.96 + cs2 / 10.0 * 2.0 / 3.0 + (0.4 - cs2) / 10.0 / 3.0);
    let r = &o.checks[1];
    assert_eq!(
        (r.test.as_str(), r.date.as_str()),
        ("residual life 5 y", "2035-01-01")
    );
    assert!((r.projected_index.unwrap() - residual).abs() < 1e-9);
    assert_eq!((r.threshold, r.met), (97.0, Some(true)));
    // The chart's series runs yearly from the basis and holds both targets.
    assert_eq!(o.projection.first().unwrap().date, "2028-01-01");
    assert!(o.projection.iter().any(|p| p.date == "2035-01-01"));
    assert!(
        o.projection
            .windows(2)
            .all(|w| w[0].index >= w[1].index - 1e-12)
    );
}

#[test]
fn growth_is_clamped_to_the_element_and_no_epoch_means_no_projection() {
    // A CS3 crack 0.3 → 0.9 m² in a year on a 1 m² deck outgrows it by handback:
    // the whole deck in CS3 is an index of ⅓.
    let tracks = [track(
        1,
        DefectClass::Crack,
        "deck",
        &[
            ("2027-01-01", 3, 1000.0, 0.0),
            ("2028-01-01", 3, 3000.0, 0.0),
        ],
    )];
    let c = concession(50.0);
    let o = outlook(&c, &tracks, 1.0);
    assert!((o.checks[0].projected_index.unwrap() - 100.0 / 3.0).abs() < 1e-9);
    assert_eq!(o.checks[0].met, Some(false));
    // The basis index itself: 0.1 CS1 + 0.9 CS3.
    assert!((o.projection[0].index - 100.0 * (0.1 + 0.9 / 3.0)).abs() < 1e-9);

    let input = ComplianceInput {
        asset: "b",
        concession: &c,
        components: &[],
        tracks: &[],
        epochs: &[],
        from: "2027-01-01",
        to: "2028-01-01",
    };
    let r = evaluate(&input, &ComplianceOptions::default()).unwrap();
    assert_eq!(
        (r.handback.checks.len(), r.handback.checks[0].met),
        (2, None)
    );
    assert!(r.notes.iter().any(|n| n.contains("no handback projection")));
}

#[test]
fn an_exponential_fit_is_carried_only_as_far_as_it_was_observed_then_linearly() {
    use crate::analytics::growth;
    // Doubling every half year, observed for one year (three epochs).
    let points = [(0.0, 100.0), (0.5, 200.0), (1.0, 400.0)];
    let fit = growth::fit(&points).unwrap();
    assert_eq!(fit.chosen, growth::Model::Exponential);
    let trusted = super::outlook::projected_extent(&fit, 1.0, 2.0);
    assert!((trusted - 1600.0).abs() < 1e-6, "{trusted}");
    // Ten years on: 1600 at year 2, then the linear slope (300 a year) for 8 years.
    let later = super::outlook::projected_extent(&fit, 1.0, 10.0);
    let expected = 1600.0 + fit.linear.slope * 8.0;
    assert!((fit.linear.slope - 300.0).abs() < 1e-9);
    assert!((later - expected).abs() < 1e-6, "{later} vs {expected}");
}
