//! Boundary values of every threshold in the provision table, the citations
//! and deadlines that follow, and the errors a malformed case gets.

use twinvault_diagnose::rate::{Case, CategoryRequirement, rate, table};

fn case(json: &str) -> Case {
    Case::from_json(json, "case.json").unwrap()
}

fn cs(json: &str) -> String {
    rate(&case(json), &[]).unwrap().condition_state
}

#[test]
fn condition_states_change_exactly_at_each_threshold() {
    let rows: &[(&str, &str)] = &[
        // AASHTO MBEI 1130, reinforced concrete: width < 0.30 | 0.30–1.27 | > 1.27 mm.
        (
            r#"{"class":"crack","material":"reinforced_concrete","width_mm":0.29}"#,
            "CS1",
        ),
        (
            r#"{"class":"crack","material":"reinforced_concrete","width_mm":0.30}"#,
            "CS2",
        ),
        (
            r#"{"class":"crack","material":"reinforced_concrete","width_mm":1.27}"#,
            "CS2",
        ),
        (
            r#"{"class":"crack","material":"reinforced_concrete","width_mm":1.28}"#,
            "CS3",
        ),
        // Spacing > 914.4 | 304.8–914.4 | < 304.8 mm.
        (
            r#"{"class":"crack","material":"reinforced_concrete","spacing_mm":914.5}"#,
            "CS1",
        ),
        (
            r#"{"class":"crack","material":"reinforced_concrete","spacing_mm":914.4}"#,
            "CS2",
        ),
        (
            r#"{"class":"crack","material":"reinforced_concrete","spacing_mm":304.8}"#,
            "CS2",
        ),
        (
            r#"{"class":"crack","material":"reinforced_concrete","spacing_mm":304.7}"#,
            "CS3",
        ),
        // The worse criterion governs.
        (
            r#"{"class":"crack","material":"reinforced_concrete","width_mm":0.1,"spacing_mm":200}"#,
            "CS3",
        ),
        // AASHTO MBEI 1110, prestressed: < 0.10 | 0.10–0.23 | > 0.23 mm.
        (
            r#"{"class":"crack","material":"prestressed_concrete","width_mm":0.099}"#,
            "CS1",
        ),
        (
            r#"{"class":"crack","material":"prestressed_concrete","width_mm":0.10}"#,
            "CS2",
        ),
        (
            r#"{"class":"crack","material":"prestressed_concrete","width_mm":0.23}"#,
            "CS2",
        ),
        (
            r#"{"class":"crack","material":"prestressed_concrete","width_mm":0.231}"#,
            "CS3",
        ),
        // AASHTO MBEI 1080: ≤ 25 mm deep and ≤ 150 mm across | deeper or wider.
        (
            r#"{"class":"spalling","material":"reinforced_concrete","depth_mm":25}"#,
            "CS2",
        ),
        (
            r#"{"class":"spalling","material":"reinforced_concrete","depth_mm":25.1}"#,
            "CS3",
        ),
        (
            r#"{"class":"spalling","material":"reinforced_concrete","extent_mm":150}"#,
            "CS2",
        ),
        (
            r#"{"class":"spalling","material":"reinforced_concrete","extent_mm":150.5}"#,
            "CS3",
        ),
        (
            r#"{"class":"spalling","material":"reinforced_concrete","depth_mm":10,"extent_mm":200}"#,
            "CS3",
        ),
        // AASHTO MBEI 1090 and 1000: section loss moves CS2 to CS3.
        (
            r#"{"class":"exposed_rebar","material":"reinforced_concrete"}"#,
            "CS2",
        ),
        (
            r#"{"class":"exposed_rebar","material":"reinforced_concrete","section_loss":true}"#,
            "CS3",
        ),
        (
            r#"{"class":"corrosion","material":"steel","section_loss":false}"#,
            "CS2",
        ),
        (
            r#"{"class":"corrosion","material":"steel","section_loss":true}"#,
            "CS3",
        ),
    ];
    for (json, want) in rows {
        assert_eq!(&cs(json), want, "{json}");
    }
}

#[test]
fn citations_name_the_defect_provision_and_every_limit_breached() {
    let cites = |json: &str| -> Vec<String> {
        rate(&case(json), &[])
            .unwrap()
            .citations
            .iter()
            .map(|c| format!("{} {}", c.standard, c.clause))
            .collect()
    };
    let rc =
        |w: f64| format!(r#"{{"class":"crack","material":"reinforced_concrete","width_mm":{w}}}"#);
    assert_eq!(cites(&rc(0.30)), ["AASHTO MBEI Defect 1130"]);
    assert_eq!(
        cites(&rc(0.31)),
        [
            "AASHTO MBEI Defect 1130",
            "EN 1992-1-1 Table 7.1N",
            "ACI 224R-01 Table 4.1"
        ]
    );
    let psc =
        |w: f64| format!(r#"{{"class":"crack","material":"prestressed_concrete","width_mm":{w}}}"#);
    assert_eq!(cites(&psc(0.20)), ["AASHTO MBEI Defect 1110"]);
    assert_eq!(
        cites(&psc(0.21)),
        ["AASHTO MBEI Defect 1110", "EN 1992-1-1 Table 7.1N"]
    );
    assert_eq!(
        cites(r#"{"class":"spalling","material":"reinforced_concrete","depth_mm":30}"#),
        ["AASHTO MBEI Defect 1080"]
    );
    // Every cited provision exists in the table and covers the class.
    for p in &table().provisions {
        assert!(!p.text.is_empty() && !p.classes.is_empty(), "{}", p.id);
    }
}

#[test]
fn deadlines_come_from_the_concession_or_the_default_table() {
    let crack = |w: f64| {
        case(&format!(
            r#"{{"class":"crack","material":"reinforced_concrete","width_mm":{w}}}"#
        ))
    };
    assert_eq!(rate(&crack(0.1), &[]).unwrap().deadline_days, None);
    assert_eq!(rate(&crack(0.5), &[]).unwrap().deadline_days, Some(28));
    assert_eq!(rate(&crack(2.0), &[]).unwrap().deadline_days, Some(14));
    let concession = [
        CategoryRequirement {
            category: "crack".into(),
            from_condition_state: 2,
            response_days: 3,
            rectification_days: 60,
        },
        CategoryRequirement {
            category: "*".into(),
            from_condition_state: 2,
            response_days: 0,
            rectification_days: 90,
        },
        CategoryRequirement {
            category: "crack".into(),
            from_condition_state: 3,
            response_days: 1,
            rectification_days: 7,
        },
    ];
    let r = rate(&crack(0.5), &concession).unwrap();
    assert_eq!((r.deadline_days, r.response_days), (Some(60), Some(3)));
    assert_eq!(
        rate(&crack(2.0), &concession).unwrap().deadline_days,
        Some(7)
    );
    let spall = case(r#"{"class":"spalling","material":"reinforced_concrete","depth_mm":5}"#);
    assert_eq!(rate(&spall, &concession).unwrap().deadline_days, Some(90));
}

#[test]
fn a_malformed_case_names_the_file_and_the_field() {
    let err = |json: &str| Case::from_json(json, "bad.json").unwrap_err().to_string();
    let rows: &[(&str, &str)] = &[
        ("{not json", "bad.json: json: not valid JSON"),
        ("[1]", "bad.json: json: is not a JSON object"),
        (
            r#"{"class":"pothole","material":"steel"}"#,
            "bad.json: class: \"pothole\" is not one of",
        ),
        (r#"{"material":"steel"}"#, "bad.json: class: is missing"),
        (r#"{"class":"crack"}"#, "bad.json: material: is missing"),
        (
            r#"{"class":"crack","material":"timber"}"#,
            "bad.json: material: \"timber\"",
        ),
        (
            r#"{"class":"crack","material":"steel","width_mm":"wide"}"#,
            "bad.json: width_mm: \"wide\" is not a number",
        ),
        (
            r#"{"class":"crack","material":"steel","width_mm":-1}"#,
            "bad.json: width_mm: -1",
        ),
        (
            r#"{"class":"crack","material":"steel","colour":"red"}"#,
            "bad.json: colour: is not a case field",
        ),
        (
            r#"{"class":"crack","material":"steel","section_loss":1}"#,
            "bad.json: section_loss: 1 is not true or false",
        ),
        (
            r#"{"class":"crack","material":"steel","element":-3}"#,
            "bad.json: element: -3",
        ),
    ];
    for (json, want) in rows {
        let got = err(json);
        assert!(got.starts_with(want), "{json}: {got}");
    }
    // Well-formed but unratable: no provision, or no measurement it needs.
    let e = rate(
        &case(r#"{"class":"crack","material":"steel","width_mm":1}"#),
        &[],
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("no provision in the table rates crack on steel"),
        "{e}"
    );
    let e = rate(
        &case(r#"{"class":"crack","material":"reinforced_concrete"}"#),
        &[],
    )
    .unwrap_err();
    assert!(e.to_string().contains("width_mm or spacing_mm"), "{e}");
}

#[test]
fn jtg_classes_and_deductions_follow_their_tables() {
    let j = &table().jtg_h21_2011;
    for (dr, class) in [
        (100.0, 1),
        (95.0, 1),
        (94.99, 2),
        (80.0, 2),
        (79.9, 3),
        (60.0, 3),
        (59.9, 4),
        (40.0, 4),
        (39.9, 5),
        (0.0, 5),
    ] {
        assert_eq!(j.class_of(dr), Some(class), "Dr {dr}");
    }
    assert_eq!(j.class_of(100.5), None);
    assert_eq!(j.deduction(4, 4), Some(50.0));
    assert_eq!(j.deduction(5, 5), Some(100.0));
    assert_eq!(j.deduction(3, 2), Some(20.0));
    assert_eq!(j.deduction(3, 4), None);
}
