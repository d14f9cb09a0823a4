//! Concession files and records refused with the file, field and reason named.

use super::tests::{component, requirement, test_concession};
use super::*;

#[test]
fn bad_input_names_its_field() {
    let mut c = test_concession();
    c.defect_requirements.push(requirement("rust", 2, 10, 1.0));
    let err = spec::validate(&c, "c.json").unwrap_err().to_string();
    assert!(
        err.contains("c.json: defect_requirements[4].category: \"rust\""),
        "{err}"
    );
    let text = r#"{"id":"c","start_date":"2027-01-01","end_date":"2026-01-01","currency":"EUR","daily_availability_charge":1}"#;
    let err = spec::ConcessionSpec::from_json(text, "c.json")
        .unwrap_err()
        .to_string();
    assert!(err.starts_with("c.json: end_date: must lie after"), "{err}");
    let err = spec::ConcessionSpec::from_json(r#"{"id":"c","colour":1}"#, "c.json")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("c.json: json: unknown field `colour`"),
        "{err}"
    );
    let ok = r#"{"id":"c","start_date":"2027-01-01","end_date":"2052-01-01","currency":"EUR",
        "daily_availability_charge":4000,
        "defect_requirements":[{"category":"crack","from_condition_state":3,"response_days":1,
        "rectification_days":28,"deduction_factor":2}],
        "condition_floors":[{"min_condition_index":60}],
        "handback":[{"description":"no major works","residual_life_years":10,"min_condition_index":70}]}"#;
    let c = spec::ConcessionSpec::from_json(ok, "c.json").unwrap();
    assert_eq!(
        (
            c.defect_requirements[0].rectification_days,
            c.condition_floors[0].element_code.as_str()
        ),
        (28, "")
    );
    let components = [component("deck", "12", "lots", 1.0)];
    let input = ComplianceInput {
        asset: "b",
        concession: &c,
        components: &components,
        tracks: &[],
        epochs: &[],
        from: "2027-01-01",
        to: "2027-13-01",
    };
    let err = evaluate(&input, &ComplianceOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("period: to:"), "{err}");
    let input = ComplianceInput {
        to: "2027-12-01",
        ..input
    };
    let err = evaluate(&input, &ComplianceOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("component deck: replacement_cost: \"lots\""),
        "{err}"
    );
}
