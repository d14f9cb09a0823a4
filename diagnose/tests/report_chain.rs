//! The report chain on the project's cases: traces, the verifier's corrections,
//! rendering, and the Table 4 rows at the goals the issue sets.

use twinvault_diagnose::knowledge::KnowledgeBase;
use twinvault_diagnose::metrics::table4_row;
use twinvault_diagnose::report::{
    Diagnosis, Method, ReportBackend, Trace, builtin_cases, diagnose, grounded, template, to_html,
    to_markdown, verify,
};
use twinvault_diagnose::retrieve::Bm25Retriever;

fn rows() -> Vec<(String, Vec<Diagnosis>)> {
    let kb = KnowledgeBase::builtin();
    let r = Bm25Retriever::new(kb);
    let cases = builtin_cases();
    let t = cases.iter().map(|c| template(&c.input)).collect();
    let n = cases
        .iter()
        .map(|c| grounded(&c.input, kb, &r, false).unwrap())
        .collect();
    let raw: Vec<Diagnosis> = cases
        .iter()
        .map(|c| grounded(&c.input, kb, &r, true).unwrap())
        .collect();
    let full = raw
        .iter()
        .zip(cases)
        .map(|(d, c)| {
            let mut d = d.clone();
            verify(&mut d, &c.input, kb);
            d
        })
        .collect();
    vec![
        ("template".into(), t),
        ("retrieval_no_geometry".into(), n),
        ("full_unverified".into(), raw),
        ("full".into(), full),
    ]
}

#[test]
fn table4_rows_meet_the_goals() {
    let cases = builtin_cases();
    let refs: Vec<(&str, _)> = cases
        .iter()
        .map(|c| (c.input.defect.class.as_str(), &c.reference))
        .collect();
    let mut full = None;
    for (name, reports) in rows() {
        let row = table4_row(&name, &reports, &refs);
        eprintln!("{row:?}");
        if name == "full" {
            full = Some(row);
        }
    }
    let full = full.unwrap();
    assert!(full.rating_accuracy >= 0.95, "{full:?}");
    assert!(full.citation_accuracy >= 0.95, "{full:?}");
}

#[test]
fn every_grounded_sentence_is_traced() {
    let kb = KnowledgeBase::builtin();
    let r = Bm25Retriever::new(kb);
    for c in builtin_cases().iter().take(30) {
        let d = diagnose(&c.input, &ReportBackend::Grounded, kb, &r, None).unwrap();
        assert_eq!(d.method, Method::Grounded);
        for s in &d.sentences {
            assert!(
                !s.trace.is_empty() && !s.trace.contains(&Trace::Model),
                "{}: {:?}",
                c.input.id,
                s
            );
        }
        for id in d.citation_ids() {
            assert!(kb.get(&id).is_some());
        }
    }
}

#[test]
fn verifier_corrects_a_wrong_state_and_a_bad_citation() {
    let kb = KnowledgeBase::builtin();
    let c = builtin_cases()
        .iter()
        .find(|c| c.reference.condition_state == "CS3" && c.input.defect.class == "crack")
        .unwrap();
    let mut d = template(&c.input);
    d.condition_state = 1;
    d.citations
        .push(twinvault_diagnose::report::CitedProvision {
            id: "en-1992-1-1-7.1n-xs9".into(),
            standard: "EN".into(),
            clause: "x".into(),
        });
    d.sentences[0].text.push_str(" It is 0.05 cm wide.");
    let v = verify(&mut d, &c.input, kb);
    assert_eq!(d.condition_state_label(), "CS3", "{:?}", v);
    assert!(
        v.corrections
            .iter()
            .any(|f| f.contains("no such provision")),
        "{v:?}"
    );
    assert!(
        v.corrections
            .iter()
            .any(|f| f.contains("converted 0.05 cm")),
        "{v:?}"
    );
    assert!(d.text().contains("0.5 mm"), "{}", d.text());
    let md = to_markdown(&[d.clone()]);
    assert!(md.contains("| condition state | CS3 |"), "{md}");
    assert!(to_html(&[d]).contains("<th>citations</th>"));
}
