//! Deadlines, deductions and floors on a hand-computed case.

use twinvault_schema::record::{
    Component, Concession, ConditionFloor, DefectCategoryRequirement, DefectClass, DefectTrack,
    HandbackRequirement, Measurement,
};

use super::*;
use crate::analytics::next_state::Outlook;

pub(super) fn requirement(
    category: &str,
    from: u32,
    days: u32,
    factor: f64,
) -> DefectCategoryRequirement {
    DefectCategoryRequirement {
        category: category.into(),
        response_days: 1,
        rectification_days: days,
        from_condition_state: from,
        deduction_factor: factor,
    }
}

pub(super) fn component(id: &str, code: &str, cost: &str, quantity_m2: f64) -> Component {
    Component {
        id: id.into(),
        element_code: code.into(),
        replacement_cost: cost.into(),
        quantity_m2,
        ..Default::default()
    }
}

/// `(date, condition state, length mm, area m²)` per epoch.
pub(super) fn track(
    id: u64,
    class: DefectClass,
    component: &str,
    seen: &[(&str, u32, f64, f64)],
) -> DefectTrack {
    DefectTrack {
        id,
        class: class as i32,
        component_id: component.into(),
        first_seen: seen[0].0.into(),
        last_seen: seen[seen.len() - 1].0.into(),
        measurements: seen
            .iter()
            .map(|&(date, cs, length_mm, area_m2)| Measurement {
                track_id: id,
                epoch_date: date.into(),
                condition_state: cs,
                length_mm,
                area_m2,
                ..Default::default()
            })
            .collect(),
        ..Default::default()
    }
}

pub(super) fn test_concession() -> Concession {
    Concession {
        id: "c-test".into(),
        start_date: "2027-01-01".into(),
        end_date: "2047-01-01".into(),
        currency: "EUR".into(),
        daily_availability_charge: 1000.0,
        defect_requirements: vec![
            requirement("crack", 3, 28, 2.0),
            requirement("crack", 2, 180, 1.0),
            requirement("efflorescence", 2, 60, 1.0),
            requirement("spalling", 3, 120, 1.5),
        ],
        condition_floors: vec![
            ConditionFloor {
                element_code: "12".into(),
                min_condition_index: 98.0,
            },
            ConditionFloor {
                element_code: "".into(),
                min_condition_index: 90.0,
            },
        ],
        handback: vec![HandbackRequirement {
            description: "no major rehabilitation".into(),
            residual_life_years: 5.0,
            min_condition_index: 80.0,
        }],
        ..Default::default()
    }
}

fn report() -> ComplianceReport {
    let components = [
        component("deck", "12", "3000", 20.0),
        component("girder", "107", "1000", 10.0),
    ];
    let tracks = [
        track(
            1,
            DefectClass::Crack,
            "deck",
            &[
                ("2027-01-01", 2, 1000.0, 0.0),
                ("2027-04-01", 3, 2500.0, 0.0),
                ("2027-07-01", 3, 3000.0, 0.0),
            ],
        ),
        track(
            2,
            DefectClass::Efflorescence,
            "deck",
            &[("2027-01-01", 2, 0.0, 0.5)],
        ),
        track(
            3,
            DefectClass::Spalling,
            "girder",
            &[("2027-04-01", 3, 0.0, 0.2)],
        ),
        track(
            4,
            DefectClass::Corrosion,
            "girder",
            &[("2027-07-01", 2, 0.0, 0.1)],
        ),
    ];
    let epochs: Vec<String> = ["2027-07-01", "2027-01-01", "2027-04-01", "2027-10-01"]
        .map(String::from)
        .into();
    let c = test_concession();
    let input = ComplianceInput {
        asset: "b",
        concession: &c,
        components: &components,
        tracks: &tracks,
        epochs: &epochs,
        from: "2027-01-01",
        to: "2027-07-01",
    };
    evaluate(&input, &ComplianceOptions::default()).unwrap()
}

#[test]
fn deadlines_rectification_and_deductions() {
    let r = report();
    assert_eq!(r.epochs, ["2027-01-01", "2027-04-01", "2027-07-01"]);
    let d = &r.defects;
    assert_eq!(d.len(), 4);
    // Crack: CS3 from 2027-04-01 + 28 d = 04-29 beats CS2's 01-01 + 180 d; still
    // open on 07-01: 63 days × 2 × 1000.
    assert_eq!(d[0].deadline.as_deref(), Some("2027-04-29"));
    assert_eq!(d[0].response_due.as_deref(), Some("2027-04-02"));
    assert_eq!(
        (d[0].status, d[0].days_overdue, d[0].deduction),
        (Status::Overdue, 63, 126_000.0)
    );
    // Efflorescence: due 01-01 + 60 d = 03-02, gone at the 04-01 epoch: 30 days late.
    assert_eq!(d[1].deadline.as_deref(), Some("2027-03-02"));
    assert_eq!(d[1].rectified_on.as_deref(), Some("2027-04-01"));
    assert_eq!(
        (d[1].status, d[1].days_overdue, d[1].deduction),
        (Status::RectifiedLate, 30, 30_000.0)
    );
    // Spalling: due 04-01 + 120 d = 07-30, gone at 07-01: in time.
    assert_eq!(d[2].deadline.as_deref(), Some("2027-07-30"));
    assert_eq!(
        (d[2].status, d[2].deduction),
        (Status::RectifiedInTime, 0.0)
    );
    // Corrosion: no requirement of its category.
    assert_eq!(
        (d[3].status, d[3].deadline.as_deref()),
        (Status::NotContractual, None)
    );
    assert_eq!(r.total_deduction, 156_000.0);
    // Forecasts: only defects open at `to`. The crack was measured without a
    // width (0 mm throughout): CS1 by width and not widening.
    let open: Vec<(u64, Outlook)> = r
        .forecasts
        .iter()
        .map(|f| (f.track_id, f.outlook))
        .collect();
    assert_eq!(open, [(1, Outlook::NotGrowing)]);
}

#[test]
fn the_period_bounds_overdue_days_and_later_evidence() {
    let mut c = test_concession();
    c.defect_requirements = vec![requirement("crack", 2, 10, 1.0)];
    c.daily_availability_charge = 10.0;
    let tracks = [track(
        1,
        DefectClass::Crack,
        "deck",
        &[("2027-01-01", 2, 100.0, 0.0)],
    )];
    let epochs = ["2027-01-01".to_string(), "2027-06-01".to_string()];
    let eval = |from, to| {
        let input = ComplianceInput {
            asset: "b",
            concession: &c,
            components: &[],
            tracks: &tracks,
            epochs: &epochs,
            from,
            to,
        };
        evaluate(&input, &ComplianceOptions::default())
            .unwrap()
            .defects
    };
    // Due 01-11; in February only February's 28 days count.
    let feb = eval("2027-02-01", "2027-03-01");
    assert_eq!(
        (feb[0].status, feb[0].days_overdue, feb[0].deduction),
        (Status::Overdue, 28, 280.0)
    );
    // The repair shows at the 06-01 epoch: late by 141 days (01-11 → 06-01).
    let year = eval("2027-01-01", "2027-12-31");
    assert_eq!(
        (year[0].status, year[0].days_overdue),
        (Status::RectifiedLate, 141)
    );
    // A period after the repair does not list it.
    assert!(eval("2027-07-01", "2027-12-31").is_empty());
}

#[test]
fn condition_index_against_its_floors() {
    let r = report();
    let at = |date: &str, scope: &str| {
        r.condition
            .iter()
            .find(|p| p.date == date && p.scope == scope)
            .unwrap()
            .clone()
    };
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
    // 01-01: deck 20 m², 0.3 (crack 1 m × 0.3 m) + 0.5 m² in CS2 → 0.96 + 0.04·⅔.
    let deck = at("2027-01-01", "12");
    assert!(close(deck.index, 98.0 + 2.0 / 3.0) && !deck.breached);
    assert!(close(at("2027-01-01", "asset").index, 99.0));
    // 04-01: the crack covers 0.75 m² in CS3 → 0.9625 + 0.0375·⅓ = 97.5 < 98.
    let deck = at("2027-04-01", "12");
    assert!(close(deck.index, 97.5) && deck.breached && deck.floor == Some(98.0));
    // The girder (0.2 of 10 m² in CS3) weighs 1000 against the deck's 3000.
    let girder = 98.0 + 2.0 / 3.0;
    assert!(close(at("2027-04-01", "107").index, girder));
    assert!(close(
        at("2027-04-01", "asset").index,
        (3.0 * 97.5 + girder) / 4.0
    ));
    assert!(close(at("2027-07-01", "12").index, 97.0));
    assert_eq!(r.floor_breaches, 2);
    assert!(!at("2027-07-01", "asset").breached);
}

#[test]
fn trends_and_growth_curves_follow_the_tracks() {
    let r = report();
    let deck: Vec<_> = r.trends.iter().filter(|t| t.component == "deck").collect();
    assert_eq!(deck.len(), 3);
    assert_eq!(
        (deck[0].count, deck[0].crack_length_mm, deck[0].area_m2),
        (2, 1000.0, 0.5)
    );
    assert_eq!(
        (
            deck[2].count,
            deck[2].crack_length_mm,
            deck[2].worst_condition_state
        ),
        (1, 3000.0, 3)
    );
    let crack = &r.growth[0];
    assert_eq!(
        (crack.quantity.as_str(), crack.points.len()),
        ("length_mm", 3)
    );
    assert!(crack.rate_per_year.unwrap() > 0.0);
    assert_eq!(crack.fitted.first().unwrap().0, "2027-01-01");
    assert_eq!(crack.fitted.last().unwrap().0, "2027-07-01");
    assert_eq!(r.growth[1].model, None);
}
