//! The knowledge base and the report cases written for the project: counts,
//! unique ids, every citation resolvable, the files readable by `twinvault ingest
//! kb`, and the recorded condition states agreeing with the rating table.

use std::collections::BTreeSet;
use std::path::Path;

use twinvault_diagnose::knowledge::{KnowledgeBase, case_cites, case_condition_state, tag_values};
use twinvault_diagnose::rate::{Case, rate};
use twinvault_diagnose::report::builtin_cases;

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/knowledge");

#[test]
fn counts_ids_and_citations() {
    let kb = KnowledgeBase::builtin();
    let provisions: Vec<_> = kb.of_kind("provision").collect();
    let cases: Vec<_> = kb.of_kind("case").collect();
    assert!(provisions.len() >= 60, "{} provisions", provisions.len());
    assert!(cases.len() >= 40, "{} cases", cases.len());
    let ids: BTreeSet<&str> = kb.docs().iter().map(|d| d.id.as_str()).collect();
    assert_eq!(ids.len(), kb.docs().len(), "ids are unique");
    for case in &cases {
        let cites = case_cites(case);
        assert!(!cites.is_empty(), "{} cites nothing", case.id);
        for id in cites {
            let doc = kb
                .get(id)
                .unwrap_or_else(|| panic!("{} cites unknown {id}", case.id));
            assert_eq!(doc.kind, "provision", "{} cites a case", case.id);
        }
        assert!(
            case_condition_state(case).is_some(),
            "{} has no cs: tag",
            case.id
        );
    }
    // Numbers not in FACTS.md are marked as the project's own rules.
    for p in &provisions {
        if p.id.starts_with("pr-") {
            assert_eq!(p.standard, "twinvault project rule", "{}", p.id);
        }
    }
}

#[test]
fn ingest_reads_the_files() {
    let docs = twinvault_ingest::knowledge::read_knowledge(Path::new(DIR)).unwrap();
    assert_eq!(docs.len(), KnowledgeBase::builtin().docs().len());
}

/// A case document's measurements as a rating case.
fn as_case(doc: &twinvault_schema::record::KnowledgeDoc) -> Case {
    let one = |k: &str| tag_values(doc, k).next().map(str::to_string);
    let num = |k: &str| one(k).and_then(|v| v.parse().ok());
    Case {
        class: one("class").unwrap(),
        material: one("material").unwrap(),
        width_mm: num("width_mm"),
        length_mm: num("length_mm"),
        depth_mm: num("depth_mm"),
        extent_mm: num("extent_mm"),
        spacing_mm: num("spacing_mm"),
        section_loss: one("section_loss").map(|v| v == "true"),
        ..Case::default()
    }
}

#[test]
fn expert_case_states_follow_the_rating_table() {
    for doc in KnowledgeBase::builtin().of_kind("case") {
        let case = as_case(doc);
        if case.class == "spalling" && case.depth_mm.is_none() && case.extent_mm.is_none() {
            continue;
        }
        let rating = rate(&case, &[]).unwrap_or_else(|e| panic!("{}: {e}", doc.id));
        assert_eq!(
            rating.condition_state,
            format!("CS{}", case_condition_state(doc).unwrap()),
            "{}",
            doc.id
        );
    }
}

#[test]
fn report_cases_agree_with_the_rating_table() {
    let cases = builtin_cases();
    assert!(cases.len() >= 100, "{} report cases", cases.len());
    let kb = KnowledgeBase::builtin();
    for c in cases {
        let rating = rate(&c.input.defect, &[]).unwrap();
        assert_eq!(
            rating.condition_state, c.reference.condition_state,
            "{}",
            c.input.id
        );
        assert_eq!(
            rating.deadline_days, c.reference.deadline_days,
            "{}",
            c.input.id
        );
        for id in &c.reference.citations {
            assert!(kb.get(id).is_some(), "{} cites unknown {id}", c.input.id);
        }
    }
}
